"""The sampled-data implementation model (DESIGN.md 2.3): where the duty cycle matters.

Per axis, the controller runs at t_k = k t_s on a plant discretised exactly under a
zero-order hold:

- plant (m + H_m) ẍ = F_c − (C_m + b) ẋ − G_m x; F_e = −(H_m ẍ + C_m ẋ + G_m x) measured at
  t_k⁻ (state at t_k, input of the previous interval) and used d samples late;
- impedance phase (first N_i = round((1 − α)N) samples of each period, N = δ/t_s):
  v = H_d⁻¹(F̂ − C_d ẋ − K_d x + K'_d x0), F_c = m̂ v − F̂, a = v + L_v(ẋ − ẋd) + L_p(x − xd);
- admittance phase: a = H_d⁻¹(F̂ − C_d ẋd − K_d xd + K'_d x0) (31),
  v = a − L_v(ẋ − ẋd) − L_p(x − xd) (33), F_c = m̂ v − F̂;
- desired trajectory by semi-implicit Euler: ẋd⁺ = ẋd + t_s a, xd⁺ = xd + t_s ẋd⁺;
- reference x0 = V_r z, ż = U_r z, sampled exactly; ideal x_ref the exact solution of (38).

The closed loop is linear and N-periodic. With the augmented state
X = [x, ẋ, xd, ẋd, F_c,k−1, F_e,k−1 … F_e,k−d, z, x_ref, ẋ_ref] it is X_{k+1} = G_k X_k with
G_k ∈ {G_imp, G_adm}. Two evaluators compute the same numbers:

- :func:`simulate_loop`, a plain sample-by-sample loop written like controller code (the
  reference);
- :func:`evaluate_batch`, exact and fast: the per-sample maps, one period map Ψ and the N
  error rows of a period, batched over environments and duty cycles; J2 = ½ t_s Σ_p y_pᵀ W y_p
  with y_p = Ψ^p X_0 and W the Gram matrix of the error rows (no ODE solver). All of it runs
  in *tracking coordinates* (x − xd and x − x_ref as states, :func:`tracking_transform`). In
  the original coordinates the inner-loop term L_p (x − xd), L_p = 10⁶, and the error
  x − x_ref are differences of O(1) numbers: powers of Ψ and quadratic forms cancel there
  (Σ|y|ᵀ|W||y| is ~10⁵ times yᵀWy on the paper's gains; squaring Ψ puts J2 off by ~1e-9).
  In tracking coordinates it is at most ~3 over the default map (both tested), so the
  evaluator may sum four periods per quadratic form and build the states by doubling
  (batched matrix–matrix products); it agrees with a 40-digit propagation to ~1e-13 (tested).

Stability of the implementation is ρ of the N-step period map of the homogeneous loop (the
[x, ẋ, xd, ẋd, F_c, F_e-history] block of Ψ), with the verdict of
:func:`hiac_design.stage2.switched.classify`; the fast evaluator certifies most verdicts from
Ψ^m, a by-product of the doubling, and computes eigenvalues only where that is not decisive.
J2 of an unstable loop is reported as None.

n-DOF: with diagonal matrices the axes are independent; J2 sums and ρ is the maximum over axes.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import scipy.linalg as sla

from .._linalg import expm_batch, similarity_unimodular
from .._validate import as_count, as_scalar
from ..config import Config, samples_per
from ..exceptions import ParameterError
from ..params import Target
from .switched import DEFAULT_TOL, Verdict, classify

__all__ = [
    "IMPLEMENTATION_SWEEPABLE",
    "AxisModel",
    "Evaluation",
    "LoopResult",
    "axis_models",
    "evaluate",
    "evaluate_batch",
    "loop_period_map",
    "period_map_homogeneous",
    "simulate_loop",
    "snap_alpha",
    "spectral_radius_batch",
    "sweep_implementation",
]


@dataclass(frozen=True)
class AxisModel:
    """One axis of the implementation model: every number DESIGN.md 2.3 needs."""

    m: float          # robot inertia
    mhat: float       # inertia estimate m̂
    b: float          # viscous friction
    Hm: float
    Cm: float
    Gm: float
    Hd: float
    Cd: float
    Kd: float
    Kd_ref: float     # K'_d
    Lp: float
    Lv: float
    ts: float
    d: int            # force delay in samples
    N: int            # samples per switching period
    Ur: np.ndarray
    Vr: np.ndarray    # this axis' row of V_r
    z0: np.ndarray
    x_init: float = 0.0
    integrator: str = "semi-implicit-euler"

    def __post_init__(self) -> None:
        if self.m + self.Hm <= 0:
            raise ParameterError("m + H_m must be > 0", parameter="implementation.robot_inertia")
        if self.Hd <= 0:
            raise ParameterError("must be > 0", parameter="target.inertia")
        if self.d < 0:
            raise ParameterError("must be >= 0", parameter="implementation.force_delay_samples")
        if self.mhat <= 0:
            raise ParameterError("must be > 0", parameter="implementation.inertia_estimate")

    @property
    def state_dim(self) -> int:
        """Dimension of the homogeneous loop state [x, ẋ, xd, ẋd, F_c,k−1, d force samples]."""
        return 5 + self.d

    def with_(self, **changes) -> AxisModel:
        return replace(self, **changes)


def _diag_axis(a: np.ndarray, i: int, name: str) -> float:
    off = a - np.diag(np.diag(a))
    if np.any(off != 0):
        raise ParameterError("must be diagonal for the per-axis implementation model",
                             parameter=name)
    return float(a[i, i])


def axis_models(cfg: Config, target: Target, *, environment_stiffness: float | None = None
                ) -> list[AxisModel]:
    """The implementation model of every axis from a configuration and a target (27)."""
    im, env, il, ref = cfg.implementation, cfg.environment, cfg.inner_loop, cfg.reference
    N = samples_per(cfg.switching.period, im.sample_time, name="switching.period")
    out = []
    for i in range(cfg.n):
        Gm = (_diag_axis(env.stiffness, i, "environment.stiffness")
              if environment_stiffness is None else float(environment_stiffness))
        out.append(AxisModel(
            m=im.robot_inertia, mhat=im.inertia_estimate, b=im.viscous_friction,
            Hm=_diag_axis(env.inertia, i, "environment.inertia"),
            Cm=_diag_axis(env.damping, i, "environment.damping"), Gm=Gm,
            Hd=_diag_axis(target.inertia, i, "target.inertia"),
            Cd=_diag_axis(target.damping, i, "target.damping"),
            Kd=_diag_axis(target.stiffness, i, "target.stiffness"),
            Kd_ref=_diag_axis(target.reference_stiffness, i, "target.reference_stiffness"),
            Lp=_diag_axis(il.Lp, i, "inner_loop.Lp"), Lv=_diag_axis(il.Lv, i, "inner_loop.Lv"),
            ts=im.sample_time, d=im.force_delay_samples, N=N, Ur=ref.U, Vr=ref.V[i],
            z0=ref.z0, x_init=im.x_init, integrator=im.desired_integrator))
    return out


def snap_alpha(alpha: float, N: int) -> tuple[float, int]:
    """Snap α to the grid j/N; return (snapped α, N_i = number of impedance samples)."""
    a = as_scalar(alpha, name="switching.duty_cycle", low=0.0, high=1.0)
    j = round(a * N)
    return j / N, N - j


# --- the reference: a plain sample-by-sample loop ----------------------------------------


@dataclass(frozen=True, eq=False)
class LoopResult:
    t: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    J2: float
    alpha: float


@dataclass
class _LoopState:
    """What the controller and the plant hold between samples."""

    x: float
    xdot: float
    xd: float
    xd_dot: float
    Fc_prev: float
    history: list[float]  # F_e,k−1 … F_e,k−d (newest first)


class _Loop:
    """The controller of DESIGN.md 2.3 written as it runs on a robot, one sample at a time."""

    def __init__(self, axis: AxisModel, *, coulomb: float = 0.0, noise_std: float = 0.0,
                 seed: int = 0, substeps: int = 20) -> None:
        self.axis, self.coulomb, self.noise_std = axis, coulomb, noise_std
        self.substeps = substeps
        self.rng = np.random.default_rng(seed)
        M = axis.m + axis.Hm
        aug = np.zeros((3, 3))
        aug[0, 1] = 1.0
        aug[1, 0], aug[1, 1], aug[1, 2] = -axis.Gm / M, -(axis.Cm + axis.b) / M, 1.0 / M
        E = sla.expm(aug * axis.ts)  # exact zero-order-hold map of the plant
        self.Ad, self.Bd = E[:2, :2], E[:2, 2]

    def measure_force(self, st: _LoopState) -> float:
        """F_e(t_k⁻): the state at t_k with the acceleration of the interval that ended."""
        a = self.axis
        acc = (st.Fc_prev - (a.Cm + a.b) * st.xdot - a.Gm * st.x
               - self.coulomb * np.sign(st.xdot)) / (a.m + a.Hm)
        Fe = -(a.Hm * acc + a.Cm * st.xdot + a.Gm * st.x)
        if self.noise_std:
            Fe += self.noise_std * self.rng.standard_normal()
        return Fe

    def step(self, st: _LoopState, Fe: float, x0: float, impedance: bool) -> _LoopState:
        """One controller sample and one plant interval."""
        a = self.axis
        F_hat = st.history[-1] if a.d else Fe  # F_e,k−d
        if impedance:  # impedance control (28)-(30); desired trajectory follows by (37)
            v = (F_hat - a.Cd * st.xdot - a.Kd * st.x + a.Kd_ref * x0) / a.Hd
            acc_d = v + a.Lv * (st.xdot - st.xd_dot) + a.Lp * (st.x - st.xd)
        else:  # admittance control: outer loop (31), inner loop (33)
            acc_d = (F_hat - a.Cd * st.xd_dot - a.Kd * st.xd + a.Kd_ref * x0) / a.Hd
            v = acc_d - a.Lv * (st.xdot - st.xd_dot) - a.Lp * (st.x - st.xd)
        Fc = a.mhat * v - F_hat  # computed-torque law, gravity and Coriolis cancelled per axis
        if self.coulomb:
            x, xdot = _rk4_plant(st.x, st.xdot, Fc, a, self.coulomb, self.substeps)
        else:
            x, xdot = self.Ad @ np.array([st.x, st.xdot]) + self.Bd * Fc
        if a.integrator == "semi-implicit-euler":
            xd_dot = st.xd_dot + a.ts * acc_d
            xd = st.xd + a.ts * xd_dot
        else:
            xd, xd_dot = st.xd + a.ts * st.xd_dot, st.xd_dot + a.ts * acc_d
        history = ([Fe, *st.history[:-1]]) if a.d else []
        return _LoopState(float(x), float(xdot), xd, xd_dot, Fc, history)


def _reference_map(axis: AxisModel) -> np.ndarray:
    """Exact one-sample map of [x_ref, ẋ_ref, z]: (38) driven by the exosystem."""
    q = axis.Ur.shape[0]
    Ht = axis.Hd + axis.Hm
    ref = np.zeros((2 + q, 2 + q))
    ref[0, 1] = 1.0
    ref[1, 0], ref[1, 1] = -(axis.Kd + axis.Gm) / Ht, -(axis.Cd + axis.Cm) / Ht
    ref[1, 2:] = axis.Kd_ref * axis.Vr / Ht
    ref[2:, 2:] = axis.Ur
    return sla.expm(ref * axis.ts)


def simulate_loop(axis: AxisModel, alpha: float, horizon: float, *,
                  coulomb: float = 0.0, noise_std: float = 0.0, seed: int = 0,
                  substeps: int = 20) -> LoopResult:
    """Run the controller sample by sample, the way it runs on the robot (the reference).

    With ``coulomb == 0`` the plant is advanced by its exact zero-order-hold map; with Coulomb
    friction f_c·sign(ẋ) (DESIGN.md 2.4) by ``substeps`` RK4 steps per sample.
    ``noise_std`` adds seeded Gaussian noise to the measured force.
    """
    alpha, Ni = snap_alpha(alpha, axis.N)
    K = samples_per(horizon, axis.ts, name="cost.horizon")
    loop = _Loop(axis, coulomb=coulomb, noise_std=noise_std, seed=seed, substeps=substeps)
    Eref = _reference_map(axis)
    st = _LoopState(axis.x_init, 0.0, axis.x_init, 0.0, 0.0, [])
    refstate = np.concatenate([[axis.x_init, 0.0], axis.z0])
    xs, xrefs = np.empty(K), np.empty(K)
    J2 = 0.0
    for k in range(K):
        Fe = loop.measure_force(st)
        if k == 0:  # force samples before k = 0 equal F_e,0
            st.history = [Fe] * axis.d
        x0 = float(axis.Vr @ refstate[2:])
        xs[k], xrefs[k] = st.x, refstate[0]
        J2 += 0.5 * axis.ts * (st.x - refstate[0]) ** 2  # cost (60) on samples
        st = loop.step(st, Fe, x0, impedance=k % axis.N < Ni)
        refstate = Eref @ refstate
    return LoopResult(np.arange(K) * axis.ts, xs, xrefs, J2, alpha)


def loop_period_map(axis: AxisModel, alpha: float) -> np.ndarray:
    """The homogeneous N-step period map, column by column, from the sample-by-sample loop.

    Column j is the state after one period started from the j-th unit state with x0 = 0;
    the map is linear, so this is exact (a brute-force reference for the fast evaluator).
    """
    _, Ni = snap_alpha(alpha, axis.N)
    loop = _Loop(axis)
    S = axis.state_dim
    cols = []
    for j in range(S):
        u = np.eye(S)[j]
        st = _LoopState(u[0], u[1], u[2], u[3], u[4], list(u[5:]))
        for k in range(axis.N):
            st = loop.step(st, loop.measure_force(st), 0.0, impedance=k < Ni)
        cols.append([st.x, st.xdot, st.xd, st.xd_dot, st.Fc_prev, *st.history])
    return np.array(cols).T


def _rk4_plant(x, xdot, Fc, axis: AxisModel, coulomb: float, substeps: int):
    M = axis.m + axis.Hm
    h = axis.ts / substeps

    def f(p, v):
        return v, (Fc - (axis.Cm + axis.b) * v - axis.Gm * p - coulomb * np.sign(v)) / M

    for _ in range(substeps):
        k1 = f(x, xdot)
        k2 = f(x + 0.5 * h * k1[0], xdot + 0.5 * h * k1[1])
        k3 = f(x + 0.5 * h * k2[0], xdot + 0.5 * h * k2[1])
        k4 = f(x + h * k3[0], xdot + h * k3[1])
        x += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        xdot += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return x, xdot


# --- the fast exact evaluator ---------------------------------------------------------------


def _stack(axes: list[AxisModel], name: str) -> np.ndarray:
    return np.array([getattr(a, name) for a in axes], dtype=float)


def sample_maps(axes: list[AxisModel]) -> tuple[np.ndarray, np.ndarray, int]:
    """Per-sample maps G_imp, G_adm (B, D, D) of the augmented state, and the loop size S.

    All axes must share d, N, t_s and the reference dimension.
    """
    a0 = axes[0]
    d, q, ts = a0.d, a0.Ur.shape[0], a0.ts
    for a in axes:
        if (a.d, a.N, a.ts, a.Ur.shape[0], a.integrator) != (d, a0.N, ts, q, a0.integrator):
            raise ParameterError("a batch must share d, N, t_s and the reference",
                                 parameter="batch")
    B = len(axes)
    S = 5 + d
    D = S + q + 2
    iz, ir = S, S + q  # offsets of z and of [x_ref, ẋ_ref]
    g = {k: _stack(axes, k) for k in ("m", "mhat", "b", "Hm", "Cm", "Gm", "Hd", "Cd", "Kd",
                                      "Kd_ref", "Lp", "Lv")}
    M = g["m"] + g["Hm"]
    # Exact ZOH of the plant, batched.
    aug = np.zeros((B, 3, 3))
    aug[:, 0, 1] = 1.0
    aug[:, 1, 0] = -g["Gm"] / M
    aug[:, 1, 1] = -(g["Cm"] + g["b"]) / M
    aug[:, 1, 2] = 1.0 / M
    E = expm_batch(aug * ts)
    Ad, Bd = E[:, :2, :2], E[:, :2, 2]
    # Exact map of [x_ref, ẋ_ref, z] (38) and of z.
    Ht = g["Hd"] + g["Hm"]
    R = np.zeros((B, 2 + q, 2 + q))
    R[:, 0, 1] = 1.0
    R[:, 1, 0] = -(g["Kd"] + g["Gm"]) / Ht
    R[:, 1, 1] = -(g["Cd"] + g["Cm"]) / Ht
    R[:, 1, 2:] = (g["Kd_ref"] / Ht)[:, None] * np.stack([a.Vr for a in axes])
    R[:, 2:, 2:] = np.stack([a.Ur for a in axes])
    Eref = expm_batch(R * ts)

    def row() -> np.ndarray:
        return np.zeros((B, D))

    X, XD, XDD, XDDOT, FC = 0, 1, 2, 3, 4
    # F_e,k as a row over X.
    fe = row()
    fe[:, X] = -g["Gm"] + g["Hm"] * g["Gm"] / M
    fe[:, XD] = -g["Cm"] + g["Hm"] * (g["Cm"] + g["b"]) / M
    fe[:, FC] = -g["Hm"] / M
    fhat = fe.copy() if d == 0 else row()
    if d:
        fhat[:, 5 + d - 1] = 1.0  # F_e,k−d is the oldest history entry
    x0 = row()
    x0[:, iz:iz + q] = np.stack([a.Vr for a in axes])

    def unit(j: int) -> np.ndarray:
        r = row()
        r[:, j] = 1.0
        return r

    col = lambda v: v[:, None]  # noqa: E731
    ex, exd, exdd, exddot = unit(X), unit(XD), unit(XDD), unit(XDDOT)

    def build(v: np.ndarray, a: np.ndarray) -> np.ndarray:
        G = np.zeros((B, D, D))
        fc = col(g["mhat"]) * v - fhat
        # plant
        G[:, X] = Ad[:, 0, 0, None] * ex + Ad[:, 0, 1, None] * exd + Bd[:, 0, None] * fc
        G[:, XD] = Ad[:, 1, 0, None] * ex + Ad[:, 1, 1, None] * exd + Bd[:, 1, None] * fc
        # desired trajectory
        xddot_next = exddot + ts * a
        G[:, XDDOT] = xddot_next
        if a0.integrator == "semi-implicit-euler":
            G[:, XDD] = exdd + ts * xddot_next
        else:
            G[:, XDD] = exdd + ts * exddot
        G[:, FC] = fc
        if d:  # history shifts: newest F_e,k first
            G[:, 5] = fe
            for j in range(1, d):
                G[:, 5 + j, 5 + j - 1] = 1.0
        G[:, ir:ir + 2, ir:ir + 2] = Eref[:, :2, :2]
        G[:, ir:ir + 2, iz:iz + q] = Eref[:, :2, 2:]
        G[:, iz:iz + q, iz:iz + q] = Eref[:, 2:, 2:]
        return G

    Hd = col(g["Hd"])
    v_imp = (fhat - col(g["Cd"]) * exd - col(g["Kd"]) * ex + col(g["Kd_ref"]) * x0) / Hd
    a_imp = v_imp + col(g["Lv"]) * (exd - exddot) + col(g["Lp"]) * (ex - exdd)
    a_adm = (fhat - col(g["Cd"]) * exddot - col(g["Kd"]) * exdd + col(g["Kd_ref"]) * x0) / Hd
    v_adm = a_adm - col(g["Lv"]) * (exd - exddot) - col(g["Lp"]) * (ex - exdd)
    return build(v_imp, a_imp), build(v_adm, a_adm), S


def initial_state(axes: list[AxisModel]) -> np.ndarray:
    """X_0: x = x_init, ẋ = 0, xd = x, ẋd = 0, F_c,−1 = 0, history = F_e,0, z0, x_ref = x."""
    a0 = axes[0]
    g = {k: _stack(axes, k) for k in ("m", "Hm", "Gm", "x_init")}
    x = g["x_init"]
    fe0 = -(g["Gm"] - g["Hm"] * g["Gm"] / (g["m"] + g["Hm"])) * x
    z0 = np.stack([a.z0 for a in axes])
    zero = np.zeros_like(x)
    return np.column_stack([x, zero, x, zero, zero, *([fe0] * a0.d), z0, x, zero])


def _map_chunks(work, size: int, *, min_chunk: int = 256) -> None:
    """Run ``work(lo, hi)`` over [0, size) in one chunk per core, on threads."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    cores = max(1, min(os.cpu_count() or 1, size // min_chunk))
    if cores == 1:
        work(0, size)
        return
    edges = np.linspace(0, size, cores + 1).astype(int)
    with ThreadPoolExecutor(cores) as ex:
        for f in [ex.submit(work, lo, hi) for lo, hi in itertools.pairwise(edges)]:
            f.result()


def _powers(G: np.ndarray, upto: int) -> np.ndarray:
    """G^j for j = 0..upto (batched)."""
    B, D, _ = G.shape
    P = np.empty((upto + 1, B, D, D))
    P[0] = np.eye(D)
    for j in range(upto):
        np.matmul(G, P[j], out=P[j + 1])
    return P


def tracking_transform(d: int, q: int) -> np.ndarray:
    """T from the augmented state of :func:`sample_maps` to the *tracking coordinates*.

    [x, ẋ, xd, ẋd, F_c,k−1, F_e history, z, x_ref, ẋ_ref] becomes
    [x, ẋ, x − xd, ẋ − ẋd, F_c,k−1, F_e history, z, x − x_ref, ẋ − ẋ_ref]. The inner-loop gain
    L_p (10⁶ by default) multiplies x − xd, and J2 sums (x − x_ref)²; in the original
    coordinates both are differences of O(1) numbers, and products of the period map
    (Ψ², Ψ⁴, …) commit those cancellations again (~1e-9 relative on J2). In these coordinates
    the small quantities are states of their own. T is integer and an involution (T² = I).
    """
    S = 5 + d
    D = S + q + 2
    T = np.eye(D)
    T[2, 0] = T[3, 1] = 1.0
    T[2, 2] = T[3, 3] = -1.0
    ie = S + q
    T[ie, 0] = T[ie + 1, 1] = 1.0
    T[ie, ie] = T[ie + 1, ie + 1] = -1.0
    return T


# Cheap certificates on Ψ_S^m (m = 2^s >= 256) that decide most verdicts without eigenvalues:
# ρ^m <= ‖Ψ_S^m‖_F, and |tr Ψ_S^m| = |Σ λ^m| <= S ρ^m. A factor of 2 either way keeps the
# certified cells far from the boundary, where rounding in Ψ^m cannot matter.
_UNDECIDED = 2
_CERTIFICATE_POWER = 256
_SUPER_PERIOD = 4  # periods summed by one quadratic form (see _period_sums)


def _super_period(periods: int) -> int:
    """m, the periods one quadratic form sums: _SUPER_PERIOD, or less for short horizons."""
    m = 1
    while m < _SUPER_PERIOD and 2 * m <= periods:
        m *= 2
    return m


def _certify(Pm: np.ndarray, m: int, tol: float) -> np.ndarray:
    S = Pm.shape[-1]
    with np.errstate(over="ignore", invalid="ignore"):
        fro = np.sqrt(np.einsum("cij,cij->c", Pm, Pm))
        tr = np.abs(np.trace(Pm, axis1=1, axis2=2))
        out = np.full(len(Pm), _UNDECIDED, dtype=np.int8)
        out[fro <= 0.5 * (1 - tol) ** m] = Verdict.STABLE      # ρ <= 0.5^(1/m) (1 − tol)
        # ρ >= 2^(1/m) (1 + tol); an overflowed power proves nothing and goes to eigenvalues
        out[np.isfinite(Pm).all(axis=(1, 2)) & (tr >= 2 * S * (1 + tol) ** m)] = Verdict.UNSTABLE
    return out


def _period_sums(PsiT: np.ndarray, RowsT: np.ndarray, y0: np.ndarray, periods: int, rem: int,
                 S: int, tol: float, Yt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Σ_k e_k² over the horizon, and the certified verdicts (or _UNDECIDED), for a chunk.

    In tracking coordinates a period's squared errors are a well-conditioned quadratic form,
    Σ_k e_{p,k}² = y_pᵀ W y_p with W = Rowsᵀ Rows (Σ |y|ᵀ|W||y| stays within ~3 yᵀ W y on the
    paper's gains; in the original coordinates it is ~10⁵ times, see the module notes). So
    four periods are summed at once, W₄ = Σ_{i<4} (Ψ^i)ᵀ W Ψ^i, and only every fourth
    period-start state y_{4q} = Ψ^{4q} y_0 is formed, by doubling
    (Yᵀ[k:2k] = Yᵀ[:k] (Ψ^{4k})ᵀ): every product is a batched matrix–matrix product.
    Works on transposes (``PsiT`` = Ψᵀ, ``RowsT`` = Rowsᵀ) so that states are contiguous
    rows; ``Yt`` is a work buffer of at least (c, P // m + 1, D), reused across chunks.
    """
    c = len(PsiT)
    Yt = Yt[:c]
    # (Transposed operands are copied: BLAS is several times faster on contiguous ones.)
    W = RowsT @ np.ascontiguousarray(np.swapaxes(RowsT, 1, 2))
    Wm, Pm, m = W, PsiT, 1  # Wm = Σ_{i<m} (Ψ^i)ᵀ W Ψ^i, Pm = (Ψ^m)ᵀ
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(_super_period(periods).bit_length() - 1):
            Wm = Wm + (Pm @ Wm) @ np.ascontiguousarray(np.swapaxes(Pm, 1, 2))
            Pm, m = Pm @ Pm, 2 * m
        Q, r = divmod(periods, m)
        need = Q + (1 if (r or rem) else 0)  # y_0, y_m, …, and y_{Qm} if anything follows
        Yt[:, 0] = y0
        Pk, mk, k = Pm, m, 1  # Pk = (Ψ^mk)ᵀ
        while k < need:
            n = min(k, need - k)
            np.matmul(Yt[:, :n], Pk, out=Yt[:, k:k + n])
            k += n
            if k < need:
                Pk, mk = Pk @ Pk, 2 * mk
        Y = Yt[:, :Q]
        J = np.einsum("cqd,cqd->c", Y @ Wm, Y)
        if r or rem:
            y = Yt[:, Q]
            for _ in range(r):  # the periods after the last full group of m
                J += np.einsum("cd,cde,ce->c", y, W, y)
                y = np.einsum("cd,cde->ce", y, PsiT)
            if rem:  # the samples of the last, partial period
                e = np.einsum("cd,cdn->cn", y, RowsT[:, :, :rem])
                J += np.einsum("cn,cn->c", e, e)
        P_S = Pk[:, :S, :S]
        while mk < _CERTIFICATE_POWER:
            P_S, mk = P_S @ P_S, 2 * mk
    return J, _certify(P_S, mk, tol)


def _spectral_radii(M: np.ndarray) -> np.ndarray:
    """max |eig| of a stack, on threads (LAPACK releases the GIL)."""
    out = np.empty(len(M))

    def work(lo: int, hi: int) -> None:
        out[lo:hi] = np.abs(np.linalg.eigvals(M[lo:hi])).max(axis=-1)

    _map_chunks(work, len(M))
    return out


@dataclass(frozen=True, eq=False)
class Evaluation:
    """J2 (60) and the stability verdict of the implementation model over axes x duty cycles.

    ``J2[b, j]`` is NaN where the loop is unstable (``J2_raw`` keeps the finite-horizon sum
    for diagnostics); ``alpha`` is snapped. ``spectral_radius`` (exact, by eigenvalues of
    ``period_maps``) is computed on first access: the verdicts do not need it (see
    :func:`evaluate_batch`).
    """

    alpha: np.ndarray
    J2: np.ndarray
    verdict: np.ndarray
    J2_raw: np.ndarray
    period_maps: np.ndarray = field(repr=False)  # (axes, alphas, S, S), tracking coordinates

    @cached_property
    def spectral_radius(self) -> np.ndarray:
        B, A, S, _ = self.period_maps.shape
        return _spectral_radii(self.period_maps.reshape(B * A, S, S)).reshape(B, A)


def evaluate_batch(axes: list[AxisModel], alphas, horizon: float, *,
                   tol: float = DEFAULT_TOL, envs_per_chunk: int = 12,
                   cells_per_kernel: int = 64) -> Evaluation:
    """Exact J2 and verdicts for every axis in ``axes`` and every α in ``alphas`` (fast).

    Per-sample maps G_imp, G_adm in tracking coordinates (:func:`tracking_transform`,
    changed without rounding by :func:`~hiac_design._linalg.similarity_unimodular`); per α the
    period map Ψ = G_adm^{N_a} G_imp^{N_i} and the N error rows of a period (row ε of G_imp^k
    for k < N_i, of G_adm^{k−N_i} G_imp^{N_i} after); then J2 = ½ t_s Σ_p ‖Rows Ψ^p y_0‖²
    (:func:`_period_sums`). Environments go ``envs_per_chunk`` at a time (x every α) and the
    sums ``cells_per_kernel`` cells at a time, so the work stays in cache; one thread (many
    small BLAS products do not scale over threads). Everything is built transposed (powers of
    Gᵀ are the transposed powers) so that states are contiguous. Against an
    extended-precision propagation of the same per-sample maps the sums agree to ~1e-13
    relative (tested).

    Verdicts: Ψ_S^m (m >= 256, a by-product of the doubling) certifies ρ <= 0.5^{1/m}(1 − tol)
    or ρ >= 2^{1/m}(1 + tol) for most cells; the rest are classified from the eigenvalues of
    Ψ_S. Both imply the verdict :func:`~hiac_design.stage2.switched.classify` gives from the
    exact ρ (tested on whole maps).

    Parameters
    ----------
    axes : list of AxisModel
        Axes sharing d, N, t_s and the reference (e.g. one per environment of a map).
    alphas : array_like
        Duty cycles; snapped to j/N (the snapped values are returned).
    horizon : float
        Cost horizon; a multiple of t_s.
    tol : float
        Verdict tolerance (>= √eps).
    envs_per_chunk : int
        Axes handled together (times every α).
    cells_per_kernel : int
        Cells summed together by :func:`_period_sums`.
    """
    a0 = axes[0]
    N = a0.N
    K = samples_per(horizon, a0.ts, name="cost.horizon")
    classify(0.0, tol=tol)  # validates tol before any work
    envs_per_chunk = as_count(envs_per_chunk, name="envs_per_chunk", low=1)
    cells_per_kernel = as_count(cells_per_kernel, name="cells_per_kernel", low=1)
    snapped = [snap_alpha(a, N) for a in np.atleast_1d(alphas)]
    G_imp, G_adm, S = sample_maps(axes)
    B, D, _ = G_imp.shape
    A = len(snapped)
    q = a0.Ur.shape[0]
    T = tracking_transform(a0.d, q)
    ie = S + q  # ε = x − x_ref
    # (BLAS is several times faster on contiguous operands; the copies keep every product so.)
    GT_imp = np.swapaxes(similarity_unimodular(G_imp, T), 1, 2).copy()
    GT_adm = np.swapaxes(similarity_unimodular(G_adm, T), 1, 2).copy()
    y0 = initial_state(axes) @ T.T
    periods, rem = divmod(K, N)
    J = np.empty((A, B))
    hint = np.empty((A, B), dtype=np.int8)
    maps = np.empty((A, B, S, S))
    # Work buffers, reused by every chunk (fresh pages cost more than the arithmetic here).
    nb_max = min(envs_per_chunk, B)
    Yt = np.empty((cells_per_kernel, periods // _super_period(periods) + 1, D))
    PsiT, RowsT = np.empty((A, nb_max, D, D)), np.empty((A, nb_max, D, N))
    for b0 in range(0, B, envs_per_chunk):  # chunks of environments x every α, in cache
        b1 = min(b0 + envs_per_chunk, B)
        nb = b1 - b0
        PT_imp, PT_adm = _powers(GT_imp[b0:b1], N), _powers(GT_adm[b0:b1], N)  # (G^j)ᵀ
        C_imp = np.ascontiguousarray(np.moveaxis(PT_imp[:N, :, :, ie], 0, -1))  # row ε of G^k
        C_adm = np.ascontiguousarray(np.moveaxis(PT_adm[:N, :, :, ie], 0, -1))
        Ps, Rs = PsiT[:, :nb], RowsT[:, :nb]
        for j, (_, ni) in enumerate(snapped):
            np.matmul(PT_imp[ni], PT_adm[N - ni], out=Ps[j])
            Rs[j, :, :, :ni] = C_imp[:, :, :ni]
            Rs[j, :, :, ni:] = PT_imp[ni] @ C_adm[:, :, :N - ni]
        Ps2, Rs2 = Ps.reshape(A * nb, D, D), Rs.reshape(A * nb, D, N)
        y2 = np.tile(y0[b0:b1], (A, 1))
        Jc, hc = np.empty(A * nb), np.empty(A * nb, dtype=np.int8)
        for c0 in range(0, A * nb, cells_per_kernel):
            c1 = min(c0 + cells_per_kernel, A * nb)
            Jc[c0:c1], hc[c0:c1] = _period_sums(Ps2[c0:c1], Rs2[c0:c1], y2[c0:c1],
                                                periods, rem, S, tol, Yt)
        J[:, b0:b1], hint[:, b0:b1] = Jc.reshape(A, nb), hc.reshape(A, nb)
        maps[:, b0:b1] = np.swapaxes(Ps[:, :, :S, :S], 2, 3)
    todo = hint == _UNDECIDED
    if todo.any():
        hint[todo] = classify(_spectral_radii(maps[todo]), tol=tol)
    verdict, maps = hint.T, np.swapaxes(maps, 0, 1)
    J2 = 0.5 * a0.ts * J.T
    J2_ok = np.where(verdict == Verdict.UNSTABLE, np.nan, J2)
    return Evaluation(np.array([s[0] for s in snapped]), J2_ok, verdict, J2, maps)


def evaluate(cfg: Config, target: Target, alpha: float, *, environment_stiffness=None,
             tol: float = DEFAULT_TOL) -> tuple[float, float | None, float, Verdict]:
    """(snapped α, J2 or None if unstable, ρ, verdict) of the configured implementation."""
    axes = axis_models(cfg, target, environment_stiffness=environment_stiffness)
    ev = evaluate_batch(axes, [alpha], cfg.cost.horizon, tol=tol)
    rho = float(ev.spectral_radius.max())
    verdict = classify(rho, tol=tol)
    J2 = None if verdict is Verdict.UNSTABLE else float(np.sum(ev.J2_raw))
    return float(ev.alpha[0]), J2, rho, verdict


def period_map_homogeneous(axis: AxisModel, alpha: float) -> np.ndarray:
    """The N-step period map of the homogeneous loop (for certificates and inspection)."""
    _, Ni = snap_alpha(alpha, axis.N)
    G_imp, G_adm, S = sample_maps([axis])
    Gi, Ga = G_imp[0, :S, :S], G_adm[0, :S, :S]
    return np.linalg.matrix_power(Ga, axis.N - Ni) @ np.linalg.matrix_power(Gi, Ni)


def spectral_radius_batch(axes: list[AxisModel], alphas) -> np.ndarray:
    """ρ of the homogeneous period map for each axis x α (no cost computed)."""
    N = axes[0].N
    G_imp, G_adm, S = sample_maps(axes)
    Gi, Ga = G_imp[:, :S, :S], G_adm[:, :S, :S]
    out = np.empty((len(axes), len(np.atleast_1d(alphas))))
    for j, a in enumerate(np.atleast_1d(alphas)):
        _, Ni = snap_alpha(a, N)
        Psi = _mpow(Ga, N - Ni) @ _mpow(Gi, Ni)
        out[:, j] = np.abs(np.linalg.eigvals(Psi)).max(axis=1)
    return out


def _mpow(G: np.ndarray, k: int) -> np.ndarray:
    return np.linalg.matrix_power(G, k) if k else np.broadcast_to(np.eye(G.shape[-1]), G.shape)



IMPLEMENTATION_SWEEPABLE = ("alpha", "delta", "Lp", "Lv", "ke", "d", "mhat_ratio")


def sweep_implementation(cfg: Config, *, grids, target: Target | None = None,
                         tol: float = DEFAULT_TOL, axes: list[int] | None = None):
    """ρ of the implementation model's period map on the product of ``grids``.

    Sweepable: α, δ (a multiple of t_s), L_p, L_v, k_e (environment stiffness), d (force delay)
    and m̂/m; a swept value applies to every axis. For an n-DOF configuration (diagonal
    matrices, independent axes) ρ is the maximum over ``axes`` (default: all). Returns a
    :class:`~hiac_design.stage2.regions.RegionResult`.
    """
    for k in grids:
        if k not in IMPLEMENTATION_SWEEPABLE:
            raise ParameterError(f"cannot be swept; sweepable: "
                                 f"{', '.join(IMPLEMENTATION_SWEEPABLE)}", parameter=k)
    from ..stage1.lqr import configured_target
    from .duty_map import configured_alpha  # (duty_map imports this module)

    if target is None:
        target = configured_target(cfg)
    all_axes = axis_models(cfg, target)
    chosen = list(range(len(all_axes))) if axes is None else list(axes)
    for i in chosen:
        if not 0 <= i < len(all_axes):
            raise ParameterError(f"axis {i} does not exist (the configuration has "
                                 f"{len(all_axes)})", parameter="axes")
    a0 = configured_alpha(cfg, target)
    results = [_sweep_axis(all_axes[i], grids, tol, a0) for i in chosen]
    res = results[0]
    if len(results) > 1:
        rho = np.max([r.spectral_radius.values for r in results], axis=0)
        verdict = np.asarray(classify(rho, tol=tol), dtype=np.int8)
        ds = res.dataset.copy()
        ds["spectral_radius"].values = rho
        ds["margin"].values = 1.0 - rho
        ds["verdict"].values = verdict
        ds["stable"].values = verdict == Verdict.STABLE
        ds.attrs["axes"] = f"maximum over axes {chosen}"
        res = type(res)(ds)
    return res


def _sweep_axis(base: AxisModel, grids, tol: float, alpha_default: float):
    import itertools

    import xarray as xr

    from .regions import LABELS, UNITS, RegionResult

    dims = tuple(grids)
    coords = {k: np.atleast_1d(np.asarray(grids[k], dtype=float)) for k in dims}
    for k, v in coords.items():
        if not np.all(np.isfinite(v)):
            raise ParameterError("values must be finite", parameter=k)
    if "alpha" in coords and (coords["alpha"].min() < 0 or coords["alpha"].max() > 1):
        raise ParameterError("values must lie in [0, 1]", parameter="alpha")
    if "d" in coords and (coords["d"].min() < 0 or np.any(coords["d"] % 1)):
        raise ParameterError("values must be integers >= 0", parameter="d")
    for k in ("Lp", "Lv", "mhat_ratio"):
        if k in coords and coords[k].min() <= 0:
            raise ParameterError("values must be > 0", parameter=k)
    Ns = {}
    if "delta" in coords:
        for dl in coords["delta"]:
            if dl <= 0:
                raise ParameterError("values must be > 0 s", parameter="delta")
            Ns[float(dl)] = samples_per(float(dl), base.ts, name="delta")
    shape = tuple(len(coords[k]) for k in dims)
    rho = np.empty(shape)
    alpha_snapped = {}
    outer = [k for k in dims if k in ("delta", "d")]
    inner = [k for k in dims if k not in ("delta", "d", "alpha")]
    alphas = coords.get("alpha", np.array([alpha_default]))
    for okey in itertools.product(*[range(len(coords[k])) for k in outer]):
        ov = {k: coords[k][i] for k, i in zip(outer, okey, strict=True)}
        changes = {}
        if "delta" in ov:
            changes["N"] = Ns[float(ov["delta"])]
        if "d" in ov:
            changes["d"] = int(ov["d"])
        ikeys = list(itertools.product(*[range(len(coords[k])) for k in inner]))
        axes = []
        for ikey in ikeys:
            ch = dict(changes)
            for k, i in zip(inner, ikey, strict=True):
                val = float(coords[k][i])
                if k == "ke":
                    ch["Gm"] = val
                elif k == "mhat_ratio":
                    ch["mhat"] = val * base.m
                else:
                    ch[k] = val
            axes.append(base.with_(**ch))
        r = spectral_radius_batch(axes, alphas)  # (len(ikeys), len(alphas))
        N = axes[0].N
        for a in alphas:
            alpha_snapped[(float(a), N)] = snap_alpha(a, N)[0]
        for row, ikey in zip(r, ikeys, strict=True):
            for j, _ in enumerate(alphas):
                idx = []
                for k in dims:
                    if k in outer:
                        idx.append(okey[outer.index(k)])
                    elif k == "alpha":
                        idx.append(j)
                    else:
                        idx.append(ikey[inner.index(k)])
                rho[tuple(idx)] = row[j]
    verdict = classify(rho, tol=tol)
    verdict = np.asarray(verdict, dtype=np.int8)
    ds = xr.Dataset(
        {"spectral_radius": (dims, rho, {"long_name": "spectral radius of the N-step "
                                         "period map (implementation model)"}),
         "margin": (dims, 1.0 - rho),
         "verdict": (dims, verdict, {"flag_values": [-1, 0, 1],
                                     "flag_meanings": "unstable marginal stable"}),
         "stable": (dims, verdict == Verdict.STABLE)},
        coords={k: (k, coords[k], {"units": UNITS.get(k, ""), "long_name": LABELS.get(k, k)})
                for k in dims},
        attrs={"model": "implementation", "method": "period map", "tol": tol,
               "fixed_ts": base.ts, "fixed_d": base.d, "fixed_ke": base.Gm,
               "fixed_Lp": base.Lp, "fixed_Lv": base.Lv, "fixed_mhat": base.mhat,
               **({"fixed_delta": base.N * base.ts} if "delta" not in dims else {})},
    )
    if "alpha" in dims and any(abs(k[0] - v) > 1e-12 for k, v in alpha_snapped.items()):
        ds.attrs["alpha_snapped"] = "alpha values were snapped to the grid j/N"
    return RegionResult(ds)

