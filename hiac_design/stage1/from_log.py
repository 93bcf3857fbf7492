"""The paper's pipeline from a robot log: learn the target (Algorithm 1) from logged samples,
read the environment stiffness off it by (61), and say how sure that reading is.

A log is a CSV file with one header line and the columns ``t, xdot…, x…, z…, u…``: time,
the stage-1 state ξ = [ẋ, x, z] (n + n + p columns) and the input F_ev (n columns), sampled
uniformly while the robot runs u = −K0 ξ + v with the configured K0 and an exploration
signal. :func:`learn_from_log` forms the data (13) by quadrature, runs the iteration
(15)–(16), maps the learned K to the target (26)–(27), and applies (61) to the learned K_d
(its matrix form F2 for n > 1). How far the data let that be trusted is :mod:`.trust`'s
assessment (residual, condition, the two halves, a seeded bootstrap over the intervals). The
comparison with the LQR target of the configured environment is reported too — meaningful
when the configured environment is the one the robot touched.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._deprecation import regrouped
from ..exceptions import ParameterError
from ..params import Adaptation, Environment
from .adp import AdpResult, learn
from .data import data_from_samples
from .logs import load_samples_csv
from .lqr import TargetImpedance, lqr_target, target_from_gain
from .model import stage1_model
from .trust import Trust, assess, sampling_bias

__all__ = ["LogBiases", "LogLearning", "learn_from_log", "learn_from_samples", "log_header"]


def log_header(n: int, p: int) -> str:
    """The header line of a log: ``t, xdot…, x…, z…, u…`` (one name per column)."""
    names = (["t"] + [f"xdot{i + 1}" for i in range(n)] + [f"x{i + 1}" for i in range(n)]
             + [f"z{i + 1}" for i in range(p)] + [f"u{i + 1}" for i in range(n)])
    if n == 1:
        names = [s[:-1] if s[-1] == "1" and s[0] != "z" else s for s in names]
    return ", ".join(names)


@dataclass(frozen=True, eq=False)
class LogLearning:
    """What a log teaches: the learned gain and target, the environment stiffness by (61),
    how far the data let both be trusted (:class:`~.trust.Trust`), and the comparison with
    the configured environment's LQR."""

    result: AdpResult
    target: TargetImpedance
    trust: Trust
    K_lqr: np.ndarray
    relative_error: float                      # ‖K − K_lqr‖/‖K_lqr‖ (configured environment)
    samples: int
    sample_time: float
    span: tuple[float, float] = (0.0, 0.0)     # first and last time stamp [s]
    K_other: np.ndarray | None = None          # K from the log's other input, where it has one
    other_source: str = ""                     # what that input is

    @property
    def input_disagreement(self) -> float | None:
        """‖K_other − K‖/‖K‖ (None: no other input; inf: it could not be learned)."""
        if not self.other_source:
            return None
        if self.K_other is None:
            return float("inf")
        return float(np.linalg.norm(self.K_other - self.result.K)
                     / np.linalg.norm(self.result.K))

    @property
    def environment_stiffness(self) -> np.ndarray:
        """k_e by (61) (its matrix form F2) on the learned K_d."""
        return self.trust.environment_stiffness

    @property
    def environment_stiffness_spread(self) -> np.ndarray:
        """5 % and 95 % bootstrap quantiles of k_e, per entry."""
        return self.trust.environment_stiffness_spread

    @property
    def K_spread(self) -> np.ndarray:
        """5 % and 95 % bootstrap quantiles of K."""
        return self.trust.K_spread

    @property
    def bootstrap_failures(self) -> int:
        return self.trust.bootstrap_failures

    def spread(self) -> dict[str, float]:
        """The spreads of :attr:`Trust.spread` (k_e, K and the two halves of the data)."""
        return self.trust.spread


def learn_from_log(environment: Environment, adaptation: Adaptation, path: str | Path, *,
                   method: str = "simpson", bootstrap: int = 100,
                   seed: int = 0) -> LogLearning:
    """Algorithm 1 on a logged experiment, the target (27) and the stiffness by (61).

    ``environment`` is used only for the comparison with its LQR target; the learning uses
    the log, ``adaptation``'s weights, K0, interval and threshold.
    """
    ad = adaptation
    if ad.K0 is None:
        raise ParameterError("learning from a log needs the K0 the log was recorded with",
                             parameter="adaptation.K0")
    model = stage1_model(environment, ad)
    m, r = model.m, model.n
    t, xi, u = load_samples_csv(path, m=m, r=r,
                                names=log_header(model.n, m - 2 * model.n).split(", "))
    if t.size < 3:
        raise ParameterError(f"{path} holds {t.size} samples; a log needs many intervals",
                             parameter="--samples")
    return learn_from_samples(environment, ad, t, xi, u, method=method, bootstrap=bootstrap,
                              seed=seed)


@dataclass(frozen=True, eq=False)
class LogBiases:
    """What a log's recording says of its own biases, for :func:`learn_from_samples`.

    Attributes
    ----------
    force_offset : where the input's force is read, in samples from each hold's middle (+½
        for (18) from the wrench at each hold's end); None: not known.
    other_input : the log's other input on the same samples (its command beside (18), or
        (18) beside the command learned from); None: it has one.
    other_source : what the other input is, for the report.
    """

    force_offset: float | None = None
    other_input: np.ndarray | None = None
    other_source: str = ""


def _biases(biases, **old) -> LogBiases:
    return LogBiases(**old)


@regrouped("biases", ("force_offset", "other_input", "other_source"), _biases,
           hint="biases=LogBiases(force_offset=..., other_input=..., other_source=...)")
def learn_from_samples(environment: Environment, adaptation: Adaptation, t, xi, u, *,
                       method: str = "simpson", bootstrap: int = 100, seed: int = 0,
                       biases: LogBiases | None = None) -> LogLearning:
    """:func:`learn_from_log` on samples already read (a robot log's, by
    :func:`~hiac_design.robots.logs.read_robot_log`; ``method="held"`` for a held command).

    The known biases (:class:`LogBiases`, a robot log's ``biases``) enter the trust
    (:mod:`.trust`): ``force_offset`` gives the force-sampling bias with ``environment``'s
    H_m and C_m; ``other_input`` is learned too, and ‖K_other − K‖/‖K‖ is reported —
    counted in the spread where the input learned from is the command (it is trusted only as
    far as the environment met it), stated beside it where it is (18). 0.1's keywords
    ``force_offset``, ``other_input`` and ``other_source`` warn (DeprecationWarning) and
    still work.
    """
    known = biases or LogBiases()
    force_offset, other_input, other_source = (known.force_offset, known.other_input,
                                               known.other_source)
    ad = adaptation
    if ad.K0 is None:
        raise ParameterError("learning from a log needs the K0 the log was recorded with",
                             parameter="adaptation.K0")
    model = stage1_model(environment, ad)
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        raise ParameterError(f"the log holds {t.size} samples; a log needs many intervals",
                             parameter="--samples")
    try:
        data = data_from_samples(t, xi, u, interval=ad.interval, method=method)
    except ParameterError as exc:  # the samples are the log's: name the log, not t or xi
        if exc.parameter not in ("t", "xi"):
            raise
        raise exc.renamed("--samples", prefix="the log ") from None
    res = learn(data, model.Q, model.R, ad.K0, threshold=ad.threshold, Y0=ad.Y0,
                name="--samples", estimator=ad.estimator)
    target = target_from_gain(res.K, virtual_inertia=ad.virtual_inertia, V=ad.required("V"))
    bias, extra, why = None, {}, []
    if force_offset is not None and model.n == 1:
        bias = sampling_bias(res.K, ad, offset=force_offset, sample_time=float(t[1] - t[0]),
                             inertia=float(environment.inertia[0, 0]),
                             damping=float(environment.damping[0, 0]))
        why.append(f"the force read {force_offset:+g} sample from each hold's middle")
    other = None
    if other_input is not None:
        other = _other_gain(t, xi, other_input, ad, model, method=method)
        diff = (float(np.linalg.norm(other - res.K) / np.linalg.norm(res.K))
                if other is not None else float("inf"))
        if force_offset is None:  # learned from the command: as good as (18) agrees
            extra["input"] = diff
            why.append(f"K from the command against K from {other_source}")
    trust = assess(data, res, ad, model.Q, n=model.n, bootstrap=bootstrap, seed=seed,
                   bias=bias, extra=extra, bias_source="; ".join(why))
    K_lqr = lqr_target(environment, ad).K
    rel = float(np.linalg.norm(res.K - K_lqr) / np.linalg.norm(K_lqr))
    return LogLearning(res, target, trust, K_lqr, rel,
                       int(t.size), float(t[1] - t[0]), (float(t[0]), float(t[-1])),
                       other, other_source)


def _other_gain(t, xi, u, adaptation, model, *, method: str):
    """K learned from the log's other input, on the first ``len(u)`` samples (None where it
    cannot be learned)."""
    from ..exceptions import HiacError

    k = len(u)
    try:
        d = data_from_samples(t[:k], xi[:k], u, interval=adaptation.interval, method=method)
        return learn(d, model.Q, model.R, adaptation.K0, threshold=adaptation.threshold,
                     Y0=adaptation.Y0, estimator=adaptation.estimator).K
    except HiacError:
        return None
