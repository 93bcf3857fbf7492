"""How far a learned K can be trusted, from its data alone (no K* needed).

Algorithm 1 solves the least squares (13)/(15) on intervals of logged or measured data. What
the data themselves say about the result:

- the relative residual ‖Θ x − Ξ‖/‖Ξ‖ of the last least squares: near 0 when the data fit
  the linear stage-1 model, large when something the model lacks (noise, friction, a delay)
  is in them;
- the condition number of the (column-equilibrated) regressor Θ: the excitation;
- K learned on each half of the data: the even and the odd intervals (both span the whole
  record; contiguous halves would also test stationarity, but the first half holds the start
  transient, which carries most of the excitation, and on the arm the second half alone is
  often not learnable at all);
- a seeded bootstrap over the intervals: the 5–95 % spread of K and of the environment
  stiffness k_e read off K_d by (61).

:attr:`Trust.spread` is each of these widths relative to the estimate; above
:data:`SPREAD_LIMIT` (5 %) the result is *not trustworthy*. A resample or a half that cannot be
learned at all counts as an unbounded spread.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_count
from ..exceptions import HiacError
from ..params import Adaptation
from .adp import AdpData, AdpResult, learn
from .stiffness import environment_stiffness, environment_stiffness_matrix

__all__ = ["SPREAD_LIMIT", "Trust", "assess", "stiffness_of_gain"]

SPREAD_LIMIT = 0.05


def stiffness_of_gain(K: np.ndarray, adaptation: Adaptation, n: int) -> np.ndarray:
    """k_e by (61) from the K_d = −K₂ of a gain (its matrix form F2 for n > 1)."""
    Kd = -np.asarray(K, dtype=float)[:, n:2 * n]
    if Kd.shape == (1, 1):
        return np.array([[environment_stiffness(float(Kd[0, 0]),
                                                Q2=float(adaptation.Q2[0, 0]),
                                                R=float(adaptation.R[0, 0]))]])
    return environment_stiffness_matrix(Kd, Q2=adaptation.Q2, R=adaptation.R)


@dataclass(frozen=True, eq=False)
class Trust:
    """What the data say about a learned K (see the module notes)."""

    K: np.ndarray
    environment_stiffness: np.ndarray        # (61) on the learned K_d
    relative_residual: float                 # of the last least squares (15)
    condition: float                         # of the last regressor Θ (equilibrated)
    K_halves: tuple                          # K on the even and on the odd intervals (or None)
    K_spread: np.ndarray                     # 5 % and 95 % bootstrap quantiles of K
    environment_stiffness_spread: np.ndarray  # the same for k_e
    bootstrap: int
    bootstrap_failures: int
    intervals: int

    @property
    def spread(self) -> dict[str, float]:
        """Widths relative to the estimate: the bootstrap 5–95 % width of K (largest entry
        over ‖K‖) and of k_e (per entry over |k_e|), and ‖K_even − K_odd‖/‖K‖ (inf where a
        half or too many resamples could not be learned)."""
        nK = float(np.linalg.norm(self.K))
        ke = np.abs(self.environment_stiffness)
        w = self.environment_stiffness_spread[1] - self.environment_stiffness_spread[0]
        out = {"K": float(np.max(self.K_spread[1] - self.K_spread[0])) / nK,
               "environment_stiffness": float(np.max(w / np.maximum(ke, 1e-300)))}
        a, b = self.K_halves
        out["halves"] = (float(np.linalg.norm(a - b)) / nK if a is not None and b is not None
                         else float("inf"))
        if self.bootstrap_failures > 0.05 * self.bootstrap:
            out["K"] = out["environment_stiffness"] = float("inf")
        return {k: (v if np.isfinite(v) else float("inf")) for k, v in out.items()}

    @property
    def worst(self) -> float:
        return max(self.spread.values())

    @property
    def trustworthy(self) -> bool:
        return self.worst <= SPREAD_LIMIT

    @property
    def verdict(self) -> str:
        """One line: trustworthy or not, and the widest spread."""
        name, value = max(self.spread.items(), key=lambda kv: kv[1])
        head = "trustworthy" if self.trustworthy else "not trustworthy"
        return (f"{head}: the widest spread is {name} {value:.3g} (limit {SPREAD_LIMIT:g}); "
                f"least-squares residual {self.relative_residual:.3g}, regressor condition "
                f"{self.condition:.3g}, {self.intervals} intervals")

    def to_dict(self) -> dict:
        a, b = self.K_halves
        return {"trustworthy": self.trustworthy, "verdict": self.verdict,
                "spread": self.spread, "limit": SPREAD_LIMIT,
                "relative_residual": self.relative_residual, "condition": self.condition,
                "K_even_intervals": a, "K_odd_intervals": b, "K_spread": self.K_spread,
                "environment_stiffness_spread": self.environment_stiffness_spread,
                "bootstrap": self.bootstrap, "bootstrap_failures": self.bootstrap_failures,
                "intervals": self.intervals}


def assess(data: AdpData, result: AdpResult, adaptation: Adaptation, Q, *, n: int,
           bootstrap: int = 100, seed: int = 0) -> Trust:
    """How far ``result`` (learned from ``data`` with ``adaptation``'s R, K0, threshold and
    Y0 and the weight ``Q`` (24)) can be trusted; ``n`` the degrees of freedom (K_d's
    columns). Every resample is learned from K0 as the result was."""
    ad = adaptation
    B = as_count(bootstrap, name="bootstrap", low=0)

    def fit(idx):
        try:
            return learn(data.subset(idx), Q, ad.R, ad.K0, threshold=ad.threshold,
                         Y0=ad.Y0, estimator=ad.estimator).K
        except HiacError:
            return None

    ell = data.I_xx.shape[0]
    halves = (fit(np.arange(0, ell, 2)), fit(np.arange(1, ell, 2)))
    rng = np.random.default_rng(seed)
    K_draws, ke_draws, failures = [], [], 0
    for _ in range(B):
        Kb = fit(rng.integers(0, ell, ell))
        if Kb is None:
            failures += 1
            continue
        K_draws.append(Kb)
        ke_draws.append(stiffness_of_gain(Kb, ad, n))
    ke = stiffness_of_gain(result.K, ad, n)
    K_spread = (np.quantile(np.array(K_draws), [0.05, 0.95], axis=0) if K_draws
                else np.full((2, *result.K.shape), np.nan))
    ke_spread = (np.quantile(np.array(ke_draws), [0.05, 0.95], axis=0) if ke_draws
                 else np.full((2, *ke.shape), np.nan))
    return Trust(result.K, ke, float(result.relative_residual[-1]),
                 float(result.theta_condition[-1]), halves, K_spread, ke_spread, B, failures,
                 ell)
