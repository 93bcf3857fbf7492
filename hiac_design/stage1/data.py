"""The data (13) of Algorithm 1: simulated exactly, sampled as a robot logs them, or formed
from logged samples by quadrature.

Exact integrals. The exploration v_j(t) = Σ_i a_ji sin(ω_ji t) is itself the output of a
harmonic exosystem, so the whole experiment is an autonomous linear system Ẋ = F X. Over an
interval of length h from X_s, ∫ X Xᵀ dt = e^{Fh} G₁₂ with G = expm([[−F, X_s X_sᵀ],
[0, Fᵀ]] h) (Van Loan, 1978): matrix exponentials only, no ODE solver.

Conventions: ⊗ is ``numpy.kron`` (ξ⊗u has entry i·r + j equal to ξ_i u_j), vec stacks
columns (Fortran order), ξ̄ = [ξ₁², ξ₁ξ₂, …, ξ_m²] and Ŷ = [Y₁₁, 2Y₁₂, …, Y_mm] (13).

References
----------
.. [1] C. F. Van Loan, "Computing integrals involving the matrix exponential",
   IEEE Trans. Automatic Control 23(3), 1978.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.integrate as si
import scipy.linalg as sla

from .._deprecation import regrouped
from .._validate import as_count, as_matrix, as_scalar, as_vector, check_work
from ..exceptions import NotStabilizingError, ParameterError
from ..params import Exploration

__all__ = []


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
    """The data of (13) over l intervals.

    Attributes
    ----------
    delta_xx : δ_xx of (13), (l, m(m+1)/2): the differences of the quadratic basis of x between the
        interval boundaries.
    I_xx : I_xx of (13), (l, m²): the integrals of x ⊗ x over each interval.
    I_xu : I_xu of (13), (l, m r): the integrals of x ⊗ u over each interval.
    t : the interval boundaries t_0 … t_l (s).
    m : the dimension of the state ξ = [ẋ, x, z].
    r : the dimension of the input u.
    instruments : for each interval j, the data of intervals j − 2 and j − 3 (δ_ξξ, the
        distinct entries of I_ξξ, I_ξu; NaN for j < 3): the instruments of the instrumental
        estimator (:func:`~.adp.learn`). Formed from the rows as given (consecutive intervals)
        when not passed; a subset of the intervals keeps its rows' own.
    """

    delta_xx: np.ndarray   # (l, m(m+1)/2)
    I_xx: np.ndarray       # (l, m²)
    I_xu: np.ndarray       # (l, m r)
    t: np.ndarray          # interval boundaries t_0 … t_l
    m: int
    r: int
    instruments: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.instruments is None:
            object.__setattr__(self, "instruments", _lagged(self))

    def subset(self, idx) -> AdpData:
        """The data of the intervals ``idx`` (any order, repeats allowed), each with its own
        instruments."""
        idx = np.asarray(idx, dtype=int)
        return AdpData(self.delta_xx[idx], self.I_xx[idx], self.I_xu[idx], self.t, self.m,
                       self.r, self.instruments[idx])

    @property
    def rank(self) -> int:
        """Numerical rank of [I_ξξ, I_ξu] (14)."""
        M = np.hstack([self.I_xx, self.I_xu])
        s = np.linalg.svd(M, compute_uv=False)
        # numpy's default rank tolerance (σ_max · max(shape) · eps) times 1e3: the data are
        # integrals of a simulation or of quadrature, accurate to ~1e-13 relative, not eps.
        return int(np.sum(s > s[0] * max(M.shape) * np.finfo(float).eps * 1e3)) if s.size else 0


# The instruments of interval j: the data of intervals j − 2 and j − 3. White noise on the
# samples of ξ enters interval j's data through the samples of [t_j, t_j+1] only; interval
# j − 1 shares the sample at t_j, so the nearest independent one is j − 2.
INSTRUMENT_LAGS = (2, 3)


def _lagged(data: AdpData) -> np.ndarray:
    ell, m = data.I_xx.shape[0], data.m
    iu = np.triu_indices(m)
    raw = np.hstack([data.delta_xx, data.I_xx.reshape(ell, m, m)[:, iu[0], iu[1]], data.I_xu])
    out = np.full((ell, len(INSTRUMENT_LAGS) * raw.shape[1]), np.nan)
    for k, lag in enumerate(INSTRUMENT_LAGS):
        out[lag:, k * raw.shape[1]:(k + 1) * raw.shape[1]] = raw[:ell - lag]
    return out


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


def _experiment(A, B, K0, x0, exploration):
    if not isinstance(exploration, Exploration):
        raise ParameterError(f"must be an Exploration(amplitudes, frequencies), got "
                             f"{type(exploration).__name__}", parameter="exploration")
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
    Fo, Cv, o0 = _exploration_matrices(exploration.amplitudes, exploration.frequencies, r)
    D = m + Fo.shape[0]
    F = np.zeros((D, D))
    F[:m, :m] = A - B @ K0
    F[:m, m:] = B @ Cv
    F[m:, m:] = Fo
    L = np.hstack([-K0, Cv])  # u = −K0 ξ + v = L X
    X0 = np.concatenate([x0, o0])
    return F, L, X0, m, r


def _exploration(exploration, *, amplitudes, frequencies) -> Exploration:
    return Exploration(amplitudes, frequencies)


@regrouped("exploration", ("amplitudes", "frequencies"), _exploration,
           hint="exploration=Exploration(amplitudes, frequencies)")
def simulate_data(A, B, K0, x0, *, exploration: Exploration, interval: float,
                  intervals: int) -> AdpData:
    """Run u = −K0 ξ + v from ξ(0) = x0 and return the data (13), integrals exact.

    Parameters
    ----------
    A, B : the (simulated) system; only used to generate data.
    K0 : r x m initial gain; A − B K0 must be Hurwitz.
    x0 : ξ(0).
    exploration : v_j(t) = Σ_i amplitudes[j, i] sin(frequencies[j, i] t)
        (:class:`~hiac_design.params.Exploration`; 0.1's ``amplitudes=``, ``frequencies=``
        warn and still work).
    interval : t_j − t_(j−1).
    intervals : l, the number of intervals of (13).

    Returns
    -------
    AdpData
        The data (13) of the experiment, its integrals computed exactly.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import simulate_data, stage1_model
    >>> ad = cfg.adaptation; model = stage1_model(cfg.environment, ad)
    >>> data = simulate_data(model.A, model.B, ad.K0, np.r_[0.0, 0.0, ad.z0],
    ...     exploration=ad.exploration, interval=0.01, intervals=20)
    >>> data.delta_xx.shape
    (20, 6)
    """
    h = as_scalar(interval, name="interval", low=0.0, low_open=True)
    ell = as_count(intervals, name="intervals", low=1)
    m0 = np.shape(A)[0]
    # the data rows (ξ⊗ξ, ξ⊗u, ξ̄) and the experiment's states, ~30 µs an interval
    check_work(nbytes=ell * 8 * 4 * (2 * m0 * m0 + 2 * m0), seconds=ell * 3e-5,
               what=f"Algorithm 1's data of {ell} intervals", parameter="adaptation.intervals")
    F, L, X, m, r = _experiment(A, B, K0, x0, exploration)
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


@regrouped("exploration", ("amplitudes", "frequencies"), _exploration,
           hint="exploration=Exploration(amplitudes, frequencies)")
def sample_experiment(A, B, K0, x0, *, exploration: Exploration, duration: float,
                      sample_time: float, xi_noise: float = 0.0, u_noise: float = 0.0,
                      seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact samples (t, ξ, u) of the experiment, with optional seeded Gaussian noise on the
    measured ξ and u — what a robot's 1 kHz log of the same experiment would hold.

    Parameters
    ----------
    A, B : the (simulated) system of (22).
    K0 : the initial stabilising gain, r x m.
    x0 : ξ(0).
    exploration : the exploration v_j(t) = Σ_i amplitudes[j, i] sin(frequencies[j, i] t)
        (:class:`~hiac_design.params.Exploration`; 0.1's ``amplitudes=``, ``frequencies=``
        warn and still work).
    duration : the experiment's length (s).
    sample_time : the log's sample time (s).
    xi_noise : the standard deviation of the noise on ξ.
    u_noise : the standard deviation of the noise on u.
    seed : the noise's seed.

    Returns
    -------
    tuple of numpy.ndarray
        (t, ξ, u): the sample times, the states (samples, m), the inputs (samples, r).

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import sample_experiment, stage1_model
    >>> ad = cfg.adaptation; model = stage1_model(cfg.environment, ad)
    >>> t, xi, u = sample_experiment(model.A, model.B, ad.K0, np.r_[0.0, 0.0, ad.z0],
    ...     exploration=ad.exploration, duration=0.1, sample_time=0.001)
    >>> t.shape, xi.shape, u.shape
    ((101,), (101, 3), (101, 1))
    """
    F, L, X0, _m, _r = _experiment(A, B, K0, x0, exploration)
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

    Parameters
    ----------
    t : the sample times (s), evenly spaced.
    xi : the state ξ = [ẋ, x, z] at each sample, (samples, m).
    u : the input u at each sample, (samples, r).
    interval : t_j − t_(j−1) of (13), a multiple of the sample step.
    method : "simpson", "trapezoid" or "held" (see above).

    Returns
    -------
    AdpData
        The data (13) over the whole intervals the samples cover.

    Examples
    --------
    >>> from hiac_design import data_from_samples
    >>> t = np.arange(0, 0.2001, 0.001)
    >>> xi = np.column_stack([np.cos(t), np.sin(t)]); u = np.sin(3 * t)[:, None]
    >>> data = data_from_samples(t, xi, u, interval=0.01)
    >>> data.I_xx.shape, data.I_xu.shape
    ((20, 4), (20, 2))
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


def held_input_data(xi: np.ndarray, u: np.ndarray, *, ts: float, step: int) -> AdpData:
    """The data (13) from samples of a run whose input u_k is held over [t_k, t_k+1)
    (:func:`data_from_samples` with ``method="held"``), whole intervals of ``step`` samples
    only (a robot run's data, :mod:`hiac_design.robots.adaptation`)."""
    ell = (xi.shape[0] - 1) // step
    n = ell * step + 1  # whole intervals only
    return data_from_samples(np.arange(n) * ts, xi[:n], np.asarray(u, dtype=float)[:n],
                             interval=step * ts, method="held")
