"""Adaptive dynamic programming: Algorithm 1 of the paper, (13)–(17), after Jiang & Jiang.

A general engine for any LTI system ξ̇ = Aξ + Bu with unknown A, B:

1. collect, under u = −K0 ξ + v, the data (13) over l intervals: δ_ξξ, I_ξξ = ∫ ξ⊗ξ,
   I_ξu = ∫ ξ⊗u (:func:`simulate_data` computes them exactly for a known model;
   :func:`data_from_samples` by quadrature from logged samples, as on a robot);
2. check the rank condition (14);
3. iterate (15)–(16) until ‖Y_k − Y_{k−1}‖ <= ε (:func:`learn`).

Exact integrals. The exploration v_j(t) = Σ_i a_ji sin(ω_ji t) is itself the output of a
harmonic exosystem, so the whole experiment is an autonomous linear system Ẋ = F X. Over an
interval of length h from X_s, ∫ X Xᵀ dt = e^{Fh} G₁₂ with G = expm([[−F, X_s X_sᵀ],
[0, Fᵀ]] h) (Van Loan, 1978): matrix exponentials only, no ODE solver.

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
import scipy.integrate as si
import scipy.linalg as sla

from .._validate import as_count, as_matrix, as_scalar, as_vector, check_work
from ..exceptions import ConvergenceError, NotStabilizingError, ParameterError, RankConditionError
from ..params import Adaptation, Environment
from .logs import load_samples_csv

__all__ = [
    "AdpData",
    "AdpResult",
    "ImpedanceAdaptation",
    "adapt_impedance",
    "data_from_samples",
    "learn",
    "load_samples_csv",
    "required_rank",
    "sample_experiment",
    "simulate_data",
    "transition_gain",
    "transition_is_hurwitz",
    "transition_noise",
]


def required_rank(m: int, r: int) -> int:
    """The rank (14) needs: m(m+1)/2 + m r."""
    return m * (m + 1) // 2 + m * r


def _xbar(xi: np.ndarray) -> np.ndarray:
    """ξ̄ = [ξ₁², ξ₁ξ₂, …, ξ_m²] for each row of xi (l, m)."""
    m = xi.shape[-1]
    iu = np.triu_indices(m)
    return xi[..., iu[0]] * xi[..., iu[1]]


def _yhat_to_matrix(yhat: np.ndarray, m: int) -> np.ndarray:
    iu = np.triu_indices(m)
    Y = np.zeros((m, m))
    Y[iu] = yhat
    off = iu[0] != iu[1]
    Y[iu[0][off], iu[1][off]] /= 2.0
    return Y + np.triu(Y, 1).T


@dataclass(frozen=True, eq=False)
class AdpData:
    """The data of (13) over l intervals."""

    delta_xx: np.ndarray   # (l, m(m+1)/2)
    I_xx: np.ndarray       # (l, m²)
    I_xu: np.ndarray       # (l, m r)
    t: np.ndarray          # interval boundaries t_0 … t_l
    m: int
    r: int

    @property
    def rank(self) -> int:
        """Numerical rank of [I_ξξ, I_ξu] (14)."""
        M = np.hstack([self.I_xx, self.I_xu])
        s = np.linalg.svd(M, compute_uv=False)
        # numpy's default rank tolerance (σ_max · max(shape) · eps) times 1e3: the data are
        # integrals of a simulation or of quadrature, accurate to ~1e-13 relative, not eps.
        return int(np.sum(s > s[0] * max(M.shape) * np.finfo(float).eps * 1e3)) if s.size else 0


def _exploration_matrices(amplitudes, frequencies, r: int):
    a = np.atleast_2d(np.asarray(amplitudes, dtype=float))
    w = np.atleast_2d(np.asarray(frequencies, dtype=float))
    if a.shape[0] != r:
        raise ParameterError(f"needs one row per input ({r}), got {a.shape[0]}",
                             parameter="amplitudes")
    as_matrix(a, name="amplitudes")
    as_matrix(w, name="frequencies", shape=a.shape)
    if np.any(w <= 0):
        raise ParameterError("must be > 0 (rad/s)", parameter="frequencies")
    q = a.size
    # oscillator states [s, c] per term: ṡ = ω c, ċ = −ω s; v_j = Σ a_ji s_ji
    Fo = np.zeros((2 * q, 2 * q))
    Cv = np.zeros((r, 2 * q))
    for k, (j, i) in enumerate(np.ndindex(a.shape)):
        Fo[2 * k, 2 * k + 1] = w[j, i]
        Fo[2 * k + 1, 2 * k] = -w[j, i]
        Cv[j, 2 * k] = a[j, i]
    o0 = np.tile([0.0, 1.0], q)
    return Fo, Cv, o0


def _experiment(A, B, K0, x0, amplitudes, frequencies):
    A = as_matrix(A, name="A", square=True)
    m = A.shape[0]
    B = as_matrix(B, name="B", shape=(m, None))
    r = B.shape[1]
    K0 = as_matrix(K0, name="K0", shape=(r, m))
    x0 = as_vector(x0, name="x0", size=m)
    if np.max(np.linalg.eigvals(A - B @ K0).real) >= 0:
        raise NotStabilizingError(
            "A − B K0 is not Hurwitz (max Re λ = "
            f"{np.max(np.linalg.eigvals(A - B @ K0).real):.4g}); Algorithm 1 needs an initial "
            "gain that stabilises the system", parameter="K0")
    Fo, Cv, o0 = _exploration_matrices(amplitudes, frequencies, r)
    D = m + Fo.shape[0]
    F = np.zeros((D, D))
    F[:m, :m] = A - B @ K0
    F[:m, m:] = B @ Cv
    F[m:, m:] = Fo
    L = np.hstack([-K0, Cv])  # u = −K0 ξ + v = L X
    X0 = np.concatenate([x0, o0])
    return F, L, X0, m, r


def simulate_data(A, B, K0, x0, *, amplitudes, frequencies, interval: float,
                  intervals: int) -> AdpData:
    """Run u = −K0 ξ + v from ξ(0) = x0 and return the data (13), integrals exact.

    Parameters
    ----------
    A, B : the (simulated) system; only used to generate data.
    K0 : r x m initial gain; A − B K0 must be Hurwitz.
    amplitudes, frequencies : v_j(t) = Σ_i amplitudes[j, i] sin(frequencies[j, i] t); 1-D
        arrays mean one input channel.
    interval : t_j − t_(j−1); intervals : l.
    """
    h = as_scalar(interval, name="interval", low=0.0, low_open=True)
    ell = as_count(intervals, name="intervals", low=1)
    m0 = np.shape(A)[0]
    # the data rows (ξ⊗ξ, ξ⊗u, ξ̄) and the experiment's states, ~30 µs an interval
    check_work(nbytes=ell * 8 * 4 * (2 * m0 * m0 + 2 * m0), seconds=ell * 3e-5,
               what=f"Algorithm 1's data of {ell} intervals", parameter="adaptation.intervals")
    F, L, X, m, r = _experiment(A, B, K0, x0, amplitudes, frequencies)
    D = F.shape[0]
    eFh = sla.expm(F * h)
    xi_b = [X[:m]]
    Ixx, Ixu = [], []
    Pm = np.eye(D)[:m]
    big = np.zeros((2 * D, 2 * D))
    big[:D, :D] = -F * h
    big[D:, D:] = F.T * h
    for _ in range(ell):
        big[:D, D:] = np.outer(X, X) * h
        G = sla.expm(big)
        W = eFh @ G[:D, D:]  # ∫_interval X Xᵀ dt (Van Loan)
        Ixx.append((Pm @ W @ Pm.T).reshape(-1))
        Ixu.append((Pm @ W @ L.T).reshape(-1))
        X = eFh @ X
        xi_b.append(X[:m])
    xi_b = np.array(xi_b)
    xb = _xbar(xi_b)
    return AdpData(np.diff(xb, axis=0), np.array(Ixx), np.array(Ixu),
                   np.arange(ell + 1) * h, m, r)


def sample_experiment(A, B, K0, x0, *, amplitudes, frequencies, duration: float,
                      sample_time: float, xi_noise: float = 0.0, u_noise: float = 0.0,
                      seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact samples (t, ξ, u) of the experiment, with optional seeded Gaussian noise on the
    measured ξ and u — what a robot's 1 kHz log of the same experiment would hold."""
    F, L, X0, _m, _r = _experiment(A, B, K0, x0, amplitudes, frequencies)
    ts = as_scalar(sample_time, name="sample_time", low=0.0, low_open=True)
    n = round(as_scalar(duration, name="duration", low=0.0, low_open=True) / ts)
    Phi = sla.expm(F * ts)
    X = np.empty((n + 1, F.shape[0]))
    X[0] = X0
    for k in range(n):
        X[k + 1] = Phi @ X[k]
    xi, u = X[:, :_m].copy(), X @ L.T
    rng = np.random.default_rng(seed)
    if xi_noise:
        xi += xi_noise * rng.standard_normal(xi.shape)
    if u_noise:
        u += u_noise * rng.standard_normal(u.shape)
    return np.arange(n + 1) * ts, xi, u


def data_from_samples(t, xi, u, *, interval: float, method: str = "simpson") -> AdpData:
    """The data (13) from logged samples by quadrature (``"trapezoid"``, ``"simpson"``, or
    ``"held"``: u_k held over [t_k, t_k+1), as a controller commands it — then
    ∫ ξ ⊗ u dt = Σ_k u_k ∫ ξ dt over each hold, ∫ ξ dt by the trapezoid; Simpson on the
    samples of u would smear each held value over two intervals).

    The interval boundaries must fall on samples (interval a multiple of the sample step).
    """
    t = as_vector(t, name="t")
    xi = np.asarray(xi, dtype=float)
    u = np.asarray(u, dtype=float)
    if xi.ndim == 1:
        xi = xi[:, None]
    if u.ndim == 1:
        u = u[:, None]
    if xi.shape[0] != t.size or u.shape[0] != t.size:
        raise ParameterError("t, xi and u need the same number of samples", parameter="xi")
    if not (np.all(np.isfinite(xi)) and np.all(np.isfinite(u))):
        raise ParameterError("contains non-finite samples", parameter="xi")
    if method not in ("trapezoid", "simpson", "held"):
        raise ParameterError("must be 'trapezoid', 'simpson' or 'held'", parameter="method")
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-9 * dt.mean():
        raise ParameterError("samples must be uniformly spaced in time", parameter="t")
    step = round(as_scalar(interval, name="interval", low=0.0, low_open=True) / dt[0])
    if step < 2 or abs(step * dt[0] - interval) > 1e-9 * interval:
        raise ParameterError(f"= {interval:g} s must be a multiple (>= 2) of the sample step "
                             f"{dt[0]:g} s", parameter="interval")
    m, r = xi.shape[1], u.shape[1]
    ell = (t.size - 1) // step
    if ell < 1:
        raise ParameterError(f"spans {t[-1] - t[0]:g} s, less than one interval of {interval:g} s "
                             "of (13); give a longer log", parameter="t")
    idx = np.arange(ell + 1) * step
    # Values so large that their products overflow are refused below, not warned about.
    with np.errstate(over="ignore", invalid="ignore"):
        xx = np.einsum("ki,kj->kij", xi, xi).reshape(t.size, -1)
        dxbar = np.diff(_xbar(xi[idx]), axis=0)
        if method == "held":
            n, h = ell * step, dt[:, None]
            hold_xx = 0.5 * (xx[:-1] + xx[1:]) * h                       # ∫ ξ⊗ξ over each hold
            hold_xu = np.einsum("ki,kj->kij", 0.5 * (xi[:-1] + xi[1:]) * h,
                                u[:-1]).reshape(t.size - 1, -1)         # u_k ∫ ξ over each hold
            Ixx = hold_xx[:n].reshape(ell, step, -1).sum(axis=1)
            Ixu = hold_xu[:n].reshape(ell, step, -1).sum(axis=1)
        else:
            quad = si.simpson if method == "simpson" else si.trapezoid
            xu = np.einsum("ki,kj->kij", xi, u).reshape(t.size, -1)
            spans = [slice(j * step, (j + 1) * step + 1) for j in range(ell)]
            Ixx = np.array([quad(xx[sl], x=t[sl], axis=0) for sl in spans])
            Ixu = np.array([quad(xu[sl], x=t[sl], axis=0) for sl in spans])
    if not (np.isfinite(dxbar).all() and np.isfinite(Ixx).all() and np.isfinite(Ixu).all()):
        big = float(max(np.abs(xi).max(), np.abs(u).max()))
        raise ParameterError(f"reaches {big:.3g}: the products of (13) overflow; give the "
                             "samples in SI units (a real log is many orders smaller)",
                             parameter="xi")
    return AdpData(dxbar, Ixx, Ixu, t[idx], m, r)


@dataclass(frozen=True, eq=False)
class AdpResult:
    """Outcome of the iteration (15)–(16)."""

    K: np.ndarray
    Y: np.ndarray
    iterations: list[np.ndarray]        # K_0, K_1, …, K_k
    Ys: list[np.ndarray]                # Y_0, …, Y_(k−1)
    theta_condition: list[float]        # cond(Θ_k) per iteration
    rank: int
    converged: bool
    residual_norm: list[float] = field(default_factory=list)
    relative_residual: list[float] = field(default_factory=list)  # ‖Θ x − Ξ‖/‖Ξ‖ per iteration


# The share of the input's correlation with ξ that the exploration v = u + K0 ξ must carry.
# The rank (14) can be met by sensor noise alone (u = −K0 ξ + noise); then Algorithm 1
# returns K ≈ 0 without a word. The paper's experiment gives ~0.4, noise of 0.01–0.1 N with no
# exploration 1e-5–1e-4.
EXCITATION_MIN = 1e-3


def learn(data: AdpData, Q, R, K0, *, threshold: float = 1e-3, max_iterations: int = 50,
          Y0=None, name: str = "exploration") -> AdpResult:
    """Iterate (15)–(16) from K0 on the data of (13) until ‖Y_k − Y_{k−1}‖ <= threshold.

    Raises
    ------
    RankConditionError
        [I_ξξ, I_ξu] misses the rank (14); the message says how much excitation is missing.
    ConvergenceError
        No convergence within ``max_iterations``, or a Y_k that is not positive definite
        (K0 not stabilising, or data too poor).
    """
    m, r = data.m, data.r
    Q = as_matrix(Q, name="Q", shape=(m, m), definite="psd")
    R = as_matrix(R, name="R", shape=(r, r), definite="pd")
    K = as_matrix(K0, name="K0", shape=(r, m))
    eps = as_scalar(threshold, name="threshold", low=0.0, low_open=True)
    need = required_rank(m, r)
    rank = data.rank
    if rank < need:
        raise RankConditionError(
            f"rank([I_ξξ, I_ξu]) = {rank} < {need} = m(m+1)/2 + m r (14): the data miss "
            f"{need - rank} independent direction(s); add exploration frequencies, more "
            f"intervals (have {data.I_xx.shape[0]}) or a richer initial state",
            parameter=name)
    ell = data.I_xx.shape[0]
    I_xv = data.I_xu + (data.I_xx.reshape(ell, m, m) @ K.T).reshape(ell, m * r)
    share = float(np.linalg.norm(I_xv) / max(np.linalg.norm(data.I_xu), 1e-300))
    if share < EXCITATION_MIN:
        raise RankConditionError(
            f"the data meet the rank (14) only through noise: the exploration v = u + K0 ξ "
            f"carries {share:.2g} of the input's correlation with ξ (need >= "
            f"{EXCITATION_MIN:g}); raise the exploration amplitude at least "
            f"{EXCITATION_MIN / share:.0f}x", parameter=name)
    Y_prev = (np.asarray(Y0, dtype=float) * (np.eye(m) if np.ndim(Y0) == 0 else 1.0)
              if Y0 is not None else None)
    Ks, Ys, conds, res, rel = [K.copy()], [], [], [], []
    Im = np.eye(m)
    for _ in range(max_iterations):
        Theta = np.hstack([data.delta_xx,
                           -2 * data.I_xx @ np.kron(Im, K.T @ R) - 2 * data.I_xu @ np.kron(Im, R)])
        Xi = -data.I_xx @ (Q + K.T @ R @ K).reshape(-1, order="F")
        # Column equilibration: Θ mixes ξ̄ differences with integrals whose scales differ by
        # orders of magnitude; scaling its columns to unit norm improves the least squares.
        scale = np.linalg.norm(Theta, axis=0)
        scale[scale == 0] = 1.0
        sol, _, _, sv = np.linalg.lstsq(Theta / scale, Xi, rcond=None)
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
            return AdpResult(K, Y, Ks, Ys, conds, rank, True, res, rel)
        Y_prev = Y
    raise ConvergenceError(f"no convergence to ‖Y_k − Y_k−1‖ <= {eps:g} in {max_iterations} "
                           "iterations", parameter="threshold")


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
    """Algorithm 1 on the virtual-inertia system (18)–(22), verified against the ARE."""

    result: AdpResult
    K_lqr: np.ndarray
    relative_error: float
    kleinman_error: float        # max over k of ‖K_k(ADP) − K_k(Kleinman)‖/‖K_k‖
    target: object               # TargetImpedance (27) of the learned K
    transition_hurwitz: bool     # A − B K'(t) Hurwitz along the whole transition (17)
    data: AdpData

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
        data = simulate_data(model.A, model.B, ad.K0, x0,
                             amplitudes=ad.exploration.amplitudes,
                             frequencies=ad.exploration.frequencies,
                             interval=ad.interval, intervals=ad.intervals)
    res = learn(data, model.Q, model.R, ad.K0, threshold=ad.threshold, Y0=ad.Y0,
                name="adaptation.exploration")
    lqr = lqr_target(environment, ad)
    rel = float(np.linalg.norm(res.K - lqr.K) / np.linalg.norm(lqr.K))
    K, kerr = ad.K0, 0.0
    for Kk in res.iterations[1:]:
        _, K = kleinman_step(model.A, model.B, model.Q, model.R, K)
        kerr = max(kerr, float(np.linalg.norm(Kk - K) / np.linalg.norm(K)))
    ok, _ = transition_is_hurwitz(model.A, model.B, ad.K0, res.K)
    target = target_from_gain(res.K, virtual_inertia=ad.virtual_inertia, V=ad.required("V"))
    return ImpedanceAdaptation(res, lqr.K, rel, kerr, target, ok, data)
