"""Adaptive dynamic programming: Algorithm 1 of the paper, (13)–(17), after Jiang & Jiang.

A general engine for any LTI system ξ̇ = Aξ + Bu with unknown A, B:

1. collect, under u = −K0 ξ + v, the data (13) over l intervals: δ_ξξ, I_ξξ = ∫ ξ⊗ξ,
   I_ξu = ∫ ξ⊗u (:func:`simulate_data` computes them exactly for a known model;
   :func:`data_from_samples` by quadrature from logged samples, as on a robot);
2. check the rank condition (14);
3. iterate (15)–(16) until ‖Y_k − Y_{k−1}‖ <= ε (:func:`learn`).

The data (13) live in :mod:`.data` (exact integrals by Van Loan's method); this module
learns from them.

Conventions: ⊗ is ``numpy.kron`` (ξ⊗u has entry i·r + j equal to ξ_i u_j), vec stacks
columns (Fortran order), ξ̄ = [ξ₁², ξ₁ξ₂, …, ξ_m²] and Ŷ = [Y₁₁, 2Y₁₂, …, Y_mm] (13).

References
----------
.. [1] Y. Jiang, Z.-P. Jiang, "Computational adaptive optimal control for continuous-time
   linear systems with completely unknown dynamics", Automatica 48(10), 2699–2704, 2012.
.. [2] C. F. Van Loan, "Computing integrals involving the matrix exponential",
   IEEE Trans. Automatic Control 23(3), 1978.
.. [3] D. Ye et al., Robotica 2023, Algorithm 1, eqs. (13)–(17).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .._validate import as_matrix, as_scalar
from ..exceptions import ConvergenceError, NotStabilizingError, ParameterError, RankConditionError
from ..params import ESTIMATORS, Adaptation, Environment
from .data import AdpData, _yhat_to_matrix, required_rank, simulate_data

__all__ = []


@dataclass(frozen=True, eq=False)
class AdpResult:
    """Outcome of the iteration (15)–(16).

    Attributes
    ----------
    K : the last gain K_k of the iteration.
    Y : the last Y_k (the value matrix of (16)).
    iterations : K_0, K_1, …, K_k.
    Ys : Y_0, …, Y_(k−1).
    theta_condition : cond(Θ_k) of the least-squares problem of (15) per iteration.
    rank : the rank of [I_xx, I_xu] (the condition (14)).
    converged : whether ‖Y_k − Y_(k−1)‖ fell below the threshold ε.
    residual_norm : ‖Θ x − Ξ‖ of (15) per iteration.
    relative_residual : ‖Θ x − Ξ‖/‖Ξ‖ per iteration.
    estimator : the Θ-solve used ("least-squares" or "instrumental", see :func:`learn`).
    intervals_used : the intervals the solve used (the instrumental one leaves the first three
        out).
    """

    K: np.ndarray
    Y: np.ndarray
    iterations: list[np.ndarray]        # K_0, K_1, …, K_k
    Ys: list[np.ndarray]                # Y_0, …, Y_(k−1)
    theta_condition: list[float]        # cond(Θ_k) per iteration
    rank: int
    converged: bool
    residual_norm: list[float] = field(default_factory=list)
    relative_residual: list[float] = field(default_factory=list)  # ‖Θ x − Ξ‖/‖Ξ‖ per iteration
    estimator: str = "least-squares"
    intervals_used: int = 0

    def estimator_info(self) -> dict[str, object]:
        """What the Θ-solve was: the estimator, its instruments (None for least squares) and
        the intervals it used."""
        return {"name": self.estimator, "intervals_used": self.intervals_used,
                "instruments": None if self.estimator == "least-squares" else
                "the data (13) of intervals j − 2 and j − 3 (δ_ξξ, I_ξξ, I_ξu)"}


# The share of the input's correlation with ξ that the exploration v = u + K0 ξ must carry.
# The rank (14) can be met by sensor noise alone (u = −K0 ξ + noise); then Algorithm 1
# returns K ≈ 0 without a word. The paper's experiment gives ~0.4, noise of 0.01–0.1 N with no
# exploration 1e-5–1e-4.
EXCITATION_MIN = 1e-3

# Directions of the (column-equilibrated) instruments below this share of the largest are
# round-off, not instruments: the lagged data hold near-copies (δ_ξξ against I_ξξ).
INSTRUMENT_RCOND = 1e-10


def learn(data: AdpData, Q, R, K0, *, threshold: float = 1e-3, max_iterations: int = 50,
          Y0=None, name: str = "exploration",
          estimator: str = "least-squares") -> AdpResult:
    """Iterate (15)–(16) from K0 on the data of (13) until ‖Y_k − Y_{k−1}‖ <= threshold.

    Each iteration solves Θ_k [Ŷ; vec(K_k+1)] = Ξ_k over the intervals. ``estimator``
    "least-squares" solves it in the least-squares sense (Algorithm 1). "instrumental" is
    two-stage least squares with the data of intervals j − 2 and j − 3 as the instruments of
    interval j (:attr:`AdpData.instruments`; the first three intervals are left out): Θ_k
    projected on the instruments, Θ̂_k, then Θ̂_k x = Ξ_k in the least-squares sense. White
    noise on the samples of ξ makes Θ_k noisy and least squares biased (errors in variables);
    the lagged data are free of that interval's noise but correlated with its signal, so the
    instrumental estimate is consistent. On exact data both give the same K.

    Parameters
    ----------
    data : the data (13).
    Q : the state weight Q of (24), m x m.
    R : the input weight R of (23), r x r.
    K0 : the initial stabilising gain, r x m.
    threshold : ε: stop when ‖Y_k − Y_(k−1)‖ <= ε.
    max_iterations : the iterations allowed.
    Y0 : the Y the first step's change is measured from (a scalar: that multiple of I; None: the
        first step never stops the iteration).
    name : the parameter an error blames (the exploration that excites the data).
    estimator : "least-squares" or "instrumental" (above).

    Returns
    -------
    AdpResult
        The gain K and Y of the last iteration, every iterate, the rank and the residuals.

    Raises
    ------
    RankConditionError
        [I_ξξ, I_ξu] misses the rank (14); the message says how much excitation is missing.
    ConvergenceError
        No convergence within ``max_iterations``, or a Y_k that is not positive definite
        (K0 not stabilising, or data too poor).

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import learn, simulate_data, stage1_model
    >>> ad = cfg.adaptation; model = stage1_model(cfg.environment, ad)
    >>> data = simulate_data(model.A, model.B, ad.K0, np.r_[0.0, 0.0, ad.z0],
    ...     exploration=ad.exploration, interval=ad.interval, intervals=ad.intervals)
    >>> res = learn(data, model.Q, model.R, ad.K0)
    >>> res.converged, res.rank
    (True, 9)
    """
    m, r = data.m, data.r
    Q = as_matrix(Q, name="Q", shape=(m, m), definite="psd")
    R = as_matrix(R, name="R", shape=(r, r), definite="pd")
    K = as_matrix(K0, name="K0", shape=(r, m))
    eps = as_scalar(threshold, name="threshold", low=0.0, low_open=True)
    if estimator not in ESTIMATORS:
        raise ParameterError(f"must be one of {', '.join(ESTIMATORS)}, got {estimator!r}",
                             parameter="estimator")
    rank = _excited(data, K, name=name)
    Y_prev = (np.asarray(Y0, dtype=float) * (np.eye(m) if np.ndim(Y0) == 0 else 1.0)
              if Y0 is not None else None)
    Ks, Ys, conds, res, rel = [K.copy()], [], [], [], []
    Im = np.eye(m)
    rows, Z = _instruments(data, estimator, m=m, r=r, name=name)
    for _ in range(max_iterations):
        Theta = np.hstack([data.delta_xx,
                           -2 * data.I_xx @ np.kron(Im, K.T @ R) - 2 * data.I_xu @ np.kron(Im, R)])
        Xi = -data.I_xx @ (Q + K.T @ R @ K).reshape(-1, order="F")
        Theta, Xi = Theta[rows], Xi[rows]
        # Column equilibration: Θ mixes ξ̄ differences with integrals whose scales differ by
        # orders of magnitude; scaling its columns to unit norm improves the least squares.
        scale = np.linalg.norm(Theta, axis=0)
        scale[scale == 0] = 1.0
        fit, target = Theta / scale, Xi
        if Z is not None:  # two-stage least squares: min ‖P_Z (Θ x − Ξ)‖, P_Z = Z Z⁺
            fit, target = Z.T @ fit, Z.T @ Xi
        sol, _, _, sv = np.linalg.lstsq(fit, target, rcond=None)
        sol = sol / scale
        conds.append(float(sv[0] / sv[-1]))
        res.append(float(np.linalg.norm(Theta @ sol - Xi)))
        rel.append(res[-1] / max(float(np.linalg.norm(Xi)), 1e-300))
        nb = m * (m + 1) // 2
        Y = _yhat_to_matrix(sol[:nb], m)
        K = sol[nb:].reshape(r, m, order="F")
        if np.linalg.eigvalsh(Y).min() <= 0:
            raise ConvergenceError(
                "an iterate Y_k is not positive definite: K0 does not stabilise the system "
                "or the data are too noisy", parameter="K0")
        Ys.append(Y)
        Ks.append(K.copy())
        if Y_prev is not None and np.linalg.norm(Y - Y_prev) <= eps:
            return AdpResult(K, Y, Ks, Ys, conds, rank, True, res, rel, estimator, rows.size)
        Y_prev = Y
    raise ConvergenceError(f"no convergence to ‖Y_k − Y_k−1‖ <= {eps:g} in {max_iterations} "
                           "iterations", parameter="threshold")


def _excited(data: AdpData, K0: np.ndarray, *, name: str) -> int:
    """The data's rank, refused (naming ``name``) below the rank condition (14) or where it
    is met only through noise (the exploration's share of the input's correlation)."""
    m, r = data.m, data.r
    need = required_rank(m, r)
    rank = data.rank
    if rank < need:
        raise RankConditionError(
            f"rank([I_ξξ, I_ξu]) = {rank} < {need} = m(m+1)/2 + m r (14): the data miss "
            f"{need - rank} independent direction(s); add exploration frequencies, more "
            f"intervals (have {data.I_xx.shape[0]}) or a richer initial state",
            parameter=name)
    ell = data.I_xx.shape[0]
    I_xv = data.I_xu + (data.I_xx.reshape(ell, m, m) @ K0.T).reshape(ell, m * r)
    share = float(np.linalg.norm(I_xv) / max(np.linalg.norm(data.I_xu), 1e-300))
    if share < EXCITATION_MIN:
        raise RankConditionError(
            f"the data meet the rank (14) only through noise: the exploration v = u + K0 ξ "
            f"carries {share:.2g} of the input's correlation with ξ (need >= "
            f"{EXCITATION_MIN:g}); raise the exploration amplitude at least "
            f"{EXCITATION_MIN / share:.0f}x", parameter=name)
    return rank


def _instruments(data: AdpData, estimator: str, *, m: int, r: int, name: str):
    """(the intervals used, the equilibrated instruments or None) of an estimator."""
    ell = data.I_xx.shape[0]
    if estimator == "least-squares":
        return np.arange(ell), None
    rows = np.flatnonzero(np.all(np.isfinite(data.instruments), axis=1))
    Z = data.instruments[rows]
    # an orthonormal basis of the instruments' span (P_Z = U Uᵀ): exact data then give the
    # exact solution whatever the instruments' own conditioning
    U, s, _ = np.linalg.svd(Z / np.maximum(np.linalg.norm(Z, axis=0), 1e-300),
                            full_matrices=False)
    keep = s > s[0] * INSTRUMENT_RCOND if s.size else s.astype(bool)
    need = required_rank(m, r)
    if rows.size < 2 * need or keep.sum() < need:
        raise RankConditionError(
            f"the instrumental estimator has {rows.size} intervals with instruments (the data "
            f"of intervals j − 2 and j − 3) of rank {int(keep.sum())}; it needs at least "
            f"{2 * need} of rank {need}: give more intervals", parameter=name)
    return rows, U[:, keep]


def transition_gain(t, *, K0, Kk, t_l: float, T_s: float) -> np.ndarray:
    """K'_k(t) of (17): from K0 at t_l to K_k at t_l + T_s (K_k afterwards)."""
    t = np.clip((np.asarray(t, dtype=float) - t_l) / T_s, 0.0, 1.0)
    s = np.sin(-np.pi / 2 + t * np.pi)
    K0, Kk = np.asarray(K0, dtype=float), np.asarray(Kk, dtype=float)
    return (Kk + K0) / 2 + (Kk - K0) / 2 * s[..., None, None]


def transition_noise(t, *, v_tl, t_l: float, T_s: float) -> np.ndarray:
    """v'(t) of (17): from v(t_l) at t_l to 0 at t_l + T_s (shape t.shape + v_tl.shape)."""
    tau = np.clip((np.asarray(t, dtype=float) - t_l) / T_s, 0.0, 1.0)
    weight = 0.5 - 0.5 * np.sin(-np.pi / 2 + tau * np.pi)
    return np.multiply.outer(weight, np.asarray(v_tl, dtype=float))


def transition_is_hurwitz(A, B, K0, Kk) -> tuple[bool, np.ndarray]:
    """Exact test that A − B K'(t) stays Hurwitz along the whole transition (17).

    K'(t) runs over the segment K0 + θ (K_k − K0), θ ∈ [0, 1]. With M(θ) = M0 + θ M1, an
    eigenvalue crosses the imaginary axis only where the Kronecker sum M(θ) ⊕ M(θ) is
    singular (λ_i + λ_j = 0), i.e. at a real generalised eigenvalue θ of the pencil
    (M0 ⊕ M0, −(M1 ⊕ M1)). Returns (Hurwitz all along, the crossing candidates in [0, 1]).

    Parameters
    ----------
    A, B : the system of (22).
    K0 : the gain the transition starts from.
    Kk : the gain it ends at.

    Returns
    -------
    tuple
        (whether A − B K'(t) is Hurwitz all along, the crossing candidates θ in [0, 1]).

    Examples
    --------
    >>> from hiac_design import transition_is_hurwitz
    >>> A = np.array([[0.0, 1.0], [-1.0, -1.0]]); B = np.array([[0.0], [1.0]])
    >>> ok, _ = transition_is_hurwitz(A, B, np.zeros((1, 2)), np.array([[1.0, 1.0]]))
    >>> ok
    True
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    M0 = A - B @ np.asarray(K0, dtype=float)
    M1 = -B @ (np.asarray(Kk, dtype=float) - np.asarray(K0, dtype=float))
    m = A.shape[0]
    I = np.eye(m)
    S0 = np.kron(M0, I) + np.kron(I, M0)
    S1 = np.kron(M1, I) + np.kron(I, M1)
    theta = sla.eigvals(S0, -S1)
    theta = theta[np.isfinite(theta)]
    real = theta[np.abs(theta.imag) <= 1e-9 * np.maximum(1.0, np.abs(theta))].real
    inside = np.sort(real[(real >= 0) & (real <= 1)])
    start_ok = np.max(np.linalg.eigvals(M0).real) < 0
    end_ok = np.max(np.linalg.eigvals(M0 + M1).real) < 0
    # Between candidates the eigenvalues cannot cross; check one point in each gap.
    pts = np.concatenate([[0.0], inside, [1.0]])
    mids = 0.5 * (pts[:-1] + pts[1:])
    ok = start_ok and end_ok and all(np.max(np.linalg.eigvals(M0 + s * M1).real) < 0
                                     for s in mids)
    return bool(ok), inside


# --- the HIAC use: impedance adaptation with virtual inertia (18)–(27) --------------------


@dataclass(frozen=True, eq=False)
class ImpedanceAdaptation:
    """Algorithm 1 on the virtual-inertia system (18)–(22), verified against the ARE.

    Attributes
    ----------
    result : the iteration's outcome (15)–(16).
    K_lqr : the ARE's gain K* (12), the reference.
    relative_error : ‖K − K*‖/‖K*‖.
    kleinman_error : max over k of ‖K_k(ADP) − K_k(Kleinman)‖/‖K_k‖: Algorithm 1 against Kleinman's
        model-based iteration from the same K_0.
    target : the target impedance (27) of the learned K.
    transition_hurwitz : whether A − B K'(t) is Hurwitz along the whole transition (17).
    data : the data of (13) it learned from.
    """

    result: AdpResult
    K_lqr: np.ndarray
    relative_error: float
    kleinman_error: float        # max over k of ‖K_k(ADP) − K_k(Kleinman)‖/‖K_k‖
    target: object               # TargetImpedance (27) of the learned K
    transition_hurwitz: bool     # A − B K'(t) Hurwitz along the whole transition (17)
    data: AdpData

    def to_dict(self) -> dict[str, object]:
        """The learned K beside K*, the iterates, the rank, the target and the checks."""
        r = self.result
        return {"K": r.K, "K_lqr": self.K_lqr, "relative_error": self.relative_error,
                "iterations": list(r.iterations), "rank": r.rank,
                "target": self.target.to_dict(), "kleinman_error": self.kleinman_error,
                "transition_hurwitz": self.transition_hurwitz,
                "theta_condition": r.theta_condition, "estimator": r.estimator_info()}

    def plot_convergence(self, ax=None):
        """‖K_k − K*‖ per iteration (like Fig. 16 of the paper), log scale."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4), layout="constrained")
        errs = [np.linalg.norm(K - self.K_lqr) for K in self.result.iterations]
        ax.semilogy(range(len(errs)), errs, "o-")
        ax.set_xlabel("iteration k")
        ax.set_ylabel("‖K_k − K*‖ [N·s/m, N/m]")
        ax.set_title("ADP (Algorithm 1) against the ARE", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        return ax


def adapt_impedance(environment: Environment, adaptation: Adaptation, *,
                    data: AdpData | None = None) -> ImpedanceAdaptation:
    """Run Algorithm 1 on an environment and check it against the ARE.

    With ``data`` None, the experiment of (13) is simulated exactly from ξ(0) = [0, 0, z0]
    with the configured K0, exploration, interval and number of intervals.

    Parameters
    ----------
    environment : the environment (6) the experiment runs on.
    adaptation : the stage-1 weights, reference generator, K0, exploration and Algorithm 1's
        settings.
    data : the data (13) to learn from (None: the experiment simulated exactly).

    Returns
    -------
    ImpedanceAdaptation
        The learned gain and target, beside the ARE's gain K*, with their relative error and
        Kleinman's iteration from the same K_0.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import adapt_impedance
    >>> res = adapt_impedance(cfg.environment, cfg.adaptation)
    >>> bool(res.relative_error < 1e-12), res.result.converged  # exact data: round-off
    (True, True)
    """
    from .lqr import kleinman_step, lqr_target, target_from_gain
    from .model import stage1_model

    ad = adaptation
    if ad.K0 is None or ad.exploration is None:
        raise ParameterError("Algorithm 1 needs K0 and an exploration signal",
                             parameter="adaptation.K0")
    model = stage1_model(environment, ad)
    if np.max(np.linalg.eigvals(model.A - model.B @ ad.K0).real) >= 0:
        raise NotStabilizingError("does not stabilise the stage-1 system (22): A − B K0 has "
                                  "an eigenvalue in the closed right half-plane; choose a "
                                  "stabilising initial gain", parameter="adaptation.K0")
    if data is None:
        x0 = np.concatenate([np.zeros(2 * model.n), ad.z0])
        data = simulate_data(model.A, model.B, ad.K0, x0, exploration=ad.exploration,
                             interval=ad.interval, intervals=ad.intervals)
    res = learn(data, model.Q, model.R, ad.K0, threshold=ad.threshold, Y0=ad.Y0,
                name="adaptation.exploration", estimator=ad.estimator)
    lqr = lqr_target(environment, ad)
    rel = float(np.linalg.norm(res.K - lqr.K) / np.linalg.norm(lqr.K))
    K, kerr = ad.K0, 0.0
    for Kk in res.iterations[1:]:
        _, K = kleinman_step(model.A, model.B, model.Q, model.R, K)
        kerr = max(kerr, float(np.linalg.norm(Kk - K) / np.linalg.norm(K)))
    ok, _ = transition_is_hurwitz(model.A, model.B, ad.K0, res.K)
    target = target_from_gain(res.K, virtual_inertia=ad.virtual_inertia, V=ad.required("V"))
    return ImpedanceAdaptation(res, lqr.K, rel, kerr, target, ok, data)
