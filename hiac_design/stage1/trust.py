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
  stiffness k_e read off K_d by (61);
- the biases the toolbox knows, which no resampling sees (DESIGN 2.16–2.17): the force's
  sampling (:func:`sampling_bias`: a spring force read a fraction s of a sample from each
  hold's middle is a damping s k_e t_s, an O(k_e t_s) shift of K), and where a second input
  exists (a log's command beside the (18) input of its own wrench) the K the other input
  gives (:attr:`Trust.extra`).

:attr:`Trust.spread` is each of these widths relative to the estimate; above
:data:`SPREAD_LIMIT` (5 %) the result is *not trustworthy*. A resample or a half that cannot be
learned at all counts as an unbounded spread. :attr:`Trust.K_interval` is each component ±
its bootstrap 5–95 % width, widened by the known bias, so that it brackets the unbiased
gain; :attr:`Trust.bound` the error it allows, relative to ‖K‖.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_count
from ..exceptions import HiacError
from ..params import Adaptation, Environment
from .adp import AdpData, AdpResult, learn
from .lqr import lqr_target
from .stiffness import environment_stiffness, environment_stiffness_matrix

__all__ = ["SPREAD_LIMIT", "Trust", "assess", "known_bias", "sampling_bias",
           "stiffness_of_gain"]

SPREAD_LIMIT = 0.05


def stiffness_of_gain(K: np.ndarray, adaptation: Adaptation, n: int) -> np.ndarray:
    """k_e by (61) from the K_d = −K₂ of a gain (its matrix form F2 for n > 1)."""
    Kd = -np.asarray(K, dtype=float)[:, n:2 * n]
    if Kd.shape == (1, 1):
        return np.array([[environment_stiffness(float(Kd[0, 0]),
                                                Q2=float(adaptation.Q2[0, 0]),
                                                R=float(adaptation.R[0, 0]))]])
    return environment_stiffness_matrix(Kd, Q2=adaptation.Q2, R=adaptation.R)


def sampling_bias(K: np.ndarray, adaptation: Adaptation, *, offset: float,
                  sample_time: float, inertia: float, damping: float) -> np.ndarray:
    """The shift of a learned 1-DOF K that the force's sampling causes (see the notes).

    The data's input reads the environment's force ``offset`` samples after each hold's
    middle (+½: at its end, −½: at its start); for the spring, the dominant term in a stiff
    environment, that is k_e x(t + offset t_s) ≈ k_e x + offset k_e t_s ẋ: the data are
    those of an environment with the damping C_m + offset k̂_e t_s. Returns
    K*(H_m, C_m + offset k̂_e t_s, k̂_e) − K*(H_m, C_m, k̂_e), k̂_e by (61) from ``K`` and
    H_m, C_m the configured environment's (``inertia``, ``damping``): the learned K less
    this is the gain of the environment the robot met, to first order in t_s.
    """
    ke = float(stiffness_of_gain(K, adaptation, 1)[0, 0])
    c = float(damping) + float(offset) * ke * float(sample_time)
    if not np.isfinite(ke) or ke <= 0 or c < 0:
        return np.full_like(np.asarray(K, dtype=float), np.nan)
    true = lqr_target(Environment(inertia=inertia, damping=damping, stiffness=ke),
                      adaptation).K
    seen = lqr_target(Environment(inertia=inertia, damping=c, stiffness=ke), adaptation).K
    return seen - true


def known_bias(K: np.ndarray, adaptation: Adaptation, sampling: dict | None) -> dict:
    """:func:`assess`'s ``bias`` and ``bias_source`` for a robot run's measured input:
    ``sampling`` = {"offset" (samples from each hold's middle), "sample_time", "inertia",
    "damping" (the configured environment's H_m, C_m)}; nothing for the commanded input
    (None)."""
    if sampling is None:
        return {}
    s = sampling
    return {"bias": sampling_bias(K, adaptation, offset=s["offset"],
                                  sample_time=s["sample_time"], inertia=s["inertia"],
                                  damping=s["damping"]),
            "bias_source": f"the force read {s['offset']:+g} sample from each hold's "
                           "middle: a spring read late acts as damping"}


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
    bias: np.ndarray | None = None           # the known shift of K (sampling_bias), or None
    extra: dict = field(default_factory=dict)  # further known biases, relative (name → value)
    bias_source: str = ""                    # what the bias is, in words

    @property
    def K_interval(self) -> np.ndarray:
        """Per component, K ± its bootstrap 5–95 % width (about ±3.3 σ of a normal spread:
        the 90 % quantile interval alone misses the truth one time in ten by construction),
        widened by the known bias toward the unbiased gain K − bias: (2, *K.shape)."""
        w = self.K_spread[1] - self.K_spread[0]
        lo, hi = self.K - w, self.K + w
        if self.bias is None or not np.all(np.isfinite(self.bias)):
            return np.array([lo, hi])
        return np.array([np.minimum(lo, lo - self.bias), np.maximum(hi, hi - self.bias)])

    @property
    def bound(self) -> float:
        """The error of K the data and the known biases allow, relative to ‖K‖: the
        bootstrap width of K plus each known bias (inf where one is unbounded)."""
        s = self.spread
        return float(s["K"] + s.get("force_sampling", 0.0)
                     + sum(s[k] for k in self.extra))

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
        if self.bias is not None:  # a bias no resampling sees (an unknown one: unbounded)
            out["force_sampling"] = float(np.linalg.norm(self.bias)) / nK
        out.update(self.extra)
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
        known = ("; known bias " + ", ".join(
            f"{k} {v:.3g}" for k, v in self.spread.items()
            if k == "force_sampling" or k in self.extra)
            + (f" ({self.bias_source})" if self.bias_source else "")
            + f": K within {self.bound:.3g} of the unbiased gain") \
            if self.bias is not None or self.extra else ""
        return (f"{head}: the widest spread is {name} {value:.3g} (limit {SPREAD_LIMIT:g}); "
                f"least-squares residual {self.relative_residual:.3g}, regressor condition "
                f"{self.condition:.3g}, {self.intervals} intervals{known}")

    def to_dict(self) -> dict:
        a, b = self.K_halves
        return {"trustworthy": self.trustworthy, "verdict": self.verdict,
                "spread": self.spread, "limit": SPREAD_LIMIT,
                "relative_residual": self.relative_residual, "condition": self.condition,
                "K_even_intervals": a, "K_odd_intervals": b, "K_spread": self.K_spread,
                "K_interval": self.K_interval, "bound": self.bound, "bias": self.bias,
                "bias_source": self.bias_source or None,
                "environment_stiffness_spread": self.environment_stiffness_spread,
                "bootstrap": self.bootstrap, "bootstrap_failures": self.bootstrap_failures,
                "intervals": self.intervals}


def assess(data: AdpData, result: AdpResult, adaptation: Adaptation, Q, *, n: int,
           bootstrap: int = 100, seed: int = 0, bias: np.ndarray | None = None,
           extra: dict | None = None, bias_source: str = "") -> Trust:
    """How far ``result`` (learned from ``data`` with ``adaptation``'s R, K0, threshold and
    Y0 and the weight ``Q`` (24)) can be trusted; ``n`` the degrees of freedom (K_d's
    columns). Every resample is learned from K0 as the result was. ``bias``: the known shift
    of K (:func:`sampling_bias`), ``extra``: further known biases (name → relative size),
    ``bias_source``: what they are, in words."""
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
                 ell, None if bias is None else np.asarray(bias, dtype=float),
                 dict(extra or {}), bias_source)
