"""Stage 2 of HIAC on the two-link arm, in the time domain: switching impedance and admittance
control at a duty cycle, with the robot, its friction and the environment in the loop.

The robot and the environment (docs/models.md, section 4 and the paper's (62)–(64)): the
environment is along X only, in permanent contact, its mass riding on the end effector:

    (H + H_m J_Xᵀ J_X) q̈ = τ + τ_f − C q̇ − G − J_Xᵀ (H_m J̇_X q̇ + C_m Ẋ + G_m (X − X_c)),

F_e,X = −(H_m Ẍ + C_m Ẋ + G_m (X − X_c)), F_e,Y = 0, task coordinates x = [X − X_c, Y − Y_c]
from the start point (X_c, Y_c) where the environment is at rest; q(0) by inverse
kinematics, q̇(0) = 0, no torque before the first sample.

The controller runs every t_s: it reads F̂_k = [F_e,X(t_{k−d}⁻) + n, n] (the force at t⁻ with
the torque of the interval that ended; samples before k = 0 equal F_e,0), applies the laws of
the implementation model per task axis (impedance in the first N_i samples of each period,
admittance after; same target on X and Y, x0 = [V_r z, 0]), integrates the desired trajectory
by semi-implicit Euler, and commands the computed torque of the estimated model with the noisy
Jacobian Ĵ = J + N: τ = Ĥ Ĵ⁻¹ (v − J̇ q̇) + Ĉ q̇ + Ĝ − Ĵᵀ F̂. The torque is held over t_s and the
plant integrated by classical RK4 with ``substeps`` steps per t_s. Noise (σ per entry, drawn
anew every t_s) is seeded.

Many runs (environments x duty cycles x seeds) advance together: every state is an array
over runs. A run that diverges (a non-finite state, a tracking error above 1 m) or whose
tracking error grows
over the last 0.5 s (ten times the 0.5 s before; a horizon of at least 1 s) is reported
unstable, with no cost (NaN), never as a huge J2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .._validate import samples_per
from ..exceptions import ParameterError
from .two_link import TwoLinkArm

__all__ = ["RobotRuns", "simulate_two_link"]

_BOUND = 1.0  # m: a tracking error this large is a divergence on a 1.6 m arm
_WINDOW = 0.5  # s: the window of the growing-oscillation test
_GROWTH = 10.0  # an envelope this much larger than the window before it is growing


@dataclass(frozen=True, eq=False)
class RobotRuns:
    """Trajectories of many runs: ``J2`` (NaN where unstable), ``stable`` and the samples."""

    stiffness: np.ndarray
    alpha: np.ndarray
    J2: np.ndarray
    stable: np.ndarray
    t: np.ndarray
    x: np.ndarray          # (runs, K, 2) task position from the start point
    x_ref: np.ndarray      # (runs, K) ideal X trajectory of (38)
    force: np.ndarray      # (runs, K) F_e,X at the samples
    torque: np.ndarray     # (runs, K, 2) torque held over each interval
    q: np.ndarray          # (runs, K, 2)
    qd: np.ndarray         # (runs, K, 2)
    details: dict = field(default_factory=dict)

    def to_dataset(self):
        """The runs as a labelled :class:`xarray.Dataset` (netCDF- and CSV-ready)."""
        import xarray as xr

        return xr.Dataset(
            {"x": (("run", "t", "task"), self.x), "x_ref": (("run", "t"), self.x_ref),
             "force": (("run", "t"), self.force), "torque": (("run", "t", "joint"), self.torque),
             "J2": ("run", self.J2), "stable": ("run", self.stable)},
            coords={"run": np.arange(len(self.J2)), "t": self.t, "task": ["X", "Y"],
                    "joint": [1, 2], "environment_stiffness": ("run", self.stiffness),
                    "alpha": ("run", self.alpha)},
            attrs={k: str(v) for k, v in self.details.items()})

    def plot(self, *, ax=None):
        """X − x_ref over time for every run (unstable runs dashed)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
        for i in range(len(self.J2)):
            e = self.x[i, :, 0] - self.x_ref[i]
            ax.plot(self.t, e, ls="-" if self.stable[i] else "--",
                    label=f"k_e = {self.stiffness[i]:g}, α = {self.alpha[i]:g}"
                          + ("" if self.stable[i] else " (unstable)"))
        ax.set_xlabel("t [s]")
        ax.set_ylabel("X − x_ref [m]")
        ax.legend(fontsize=7)
        return ax


def _solve2(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched 2 x 2 solves A x = b (runs, 2, 2), (runs, 2)."""
    return np.linalg.solve(A, b[..., None])[..., 0]


def _acceleration(arm: TwoLinkArm, q, qd, tau, Hm, Cm, Gm, Xc):
    """q̈ of the arm with the environment mass riding on the end effector (batched)."""
    H = arm.inertia(q)
    C = arm.coriolis(q, qd)
    G = arm.gravity(q)
    J = arm.jacobian(q)
    JX = J[:, 0, :]
    jdq = arm.jdot_qdot(q, qd)[:, 0]
    X = arm.position(q)[:, 0]
    Xd = np.einsum("ri,ri->r", JX, qd)
    M = H + Hm[:, None, None] * np.einsum("ri,rj->rij", JX, JX)
    rhs = (tau + arm.friction(qd) - np.einsum("rij,rj->ri", C, qd) - G
           - JX * (Hm * jdq + Cm * Xd + Gm * (X - Xc))[:, None])
    return _solve2(M, rhs)


def simulate_two_link(arm: TwoLinkArm, *, stiffness, alphas, target: tuple[float, ...],
                      Lp: float, Lv: float, environment_inertia: float,
                      environment_damping: float, sample_time: float, period: float,
                      force_delay_samples: int, horizon: float, reference,
                      start=(-0.9, 0.5), noise_std: float = 0.0, seed: int = 0,
                      substeps: int = 10) -> RobotRuns:
    """Stage 2 on the arm for every (stiffness, α) pair (see the module notes).

    Parameters
    ----------
    stiffness, alphas : array_like
        One environment stiffness k_e and one duty cycle per run (broadcast together).
    target : (H_d, C_d, K_d, K'_d)
        The target impedance (27) of each task axis: numbers (every run), or arrays with
        one value per run.
    reference : (U_r, V_r row, z0)
        The exosystem of x0 on X (x0 on Y is 0).
    """
    from ..stage2.implementation import snap_alpha

    k, a = np.broadcast_arrays(np.asarray(stiffness, dtype=float),
                               np.asarray(alphas, dtype=float))
    k, a = k.ravel(), a.ravel()
    R = k.size
    ts = float(sample_time)
    N = samples_per(period, ts, name="switching.period")
    K = samples_per(horizon, ts, name="cost.horizon")
    if horizon < 2 * _WINDOW - 1e-12:
        raise ParameterError(f"= {horizon:g} s is too short to tell a growing oscillation from "
                             f"a transient (the test compares the last {_WINDOW:g} s with the "
                             f"{_WINDOW:g} s before); give at least {2 * _WINDOW:g} s",
                             parameter="cost.horizon")
    d = int(force_delay_samples)
    if d < 0:
        raise ParameterError("must be >= 0", parameter="implementation.force_delay_samples")
    # the target of each run (one for all, or one per run)
    Hd, Cd, Kd, Kdr = (np.broadcast_to(np.asarray(v, dtype=float), (R,)).copy()
                       for v in target)
    Ni = np.array([snap_alpha(v, N)[1] for v in a])
    alpha = np.array([snap_alpha(v, N)[0] for v in a])
    Ur, Vr, z0 = (np.asarray(v, dtype=float) for v in reference)
    rng = np.random.default_rng(seed)
    Xc, Yc = (float(v) for v in start)
    Hm = np.full(R, float(environment_inertia))
    Cm = np.full(R, float(environment_damping))
    # ideal trajectory (38) on X with G_m = k_e, exact per sample, and the exosystem
    qz = Ur.shape[0]
    Eref = np.empty((R, 2 + qz, 2 + qz))
    for i in range(R):
        Ht = Hd[i] + Hm[i]
        A = np.zeros((2 + qz, 2 + qz))
        A[0, 1] = 1.0
        A[1, 0], A[1, 1] = -(Kd[i] + k[i]) / Ht, -(Cd[i] + Cm[i]) / Ht
        A[1, 2:] = Kdr[i] * Vr / Ht
        A[2:, 2:] = Ur
        Eref[i] = sla.expm(A * ts)
    ref = np.tile(np.concatenate([[0.0, 0.0], z0]), (R, 1))
    q = np.tile(arm.inverse_kinematics([Xc, Yc]), (R, 1))
    qd = np.zeros((R, 2))
    p = np.zeros((R, 2))    # desired trajectory x_d (task, from the start point)
    pv = np.zeros((R, 2))
    tau = np.zeros((R, 2))  # no torque before the first sample
    h = ts / substeps
    xs, xr, fs, taus, qs, qds = (np.empty((R, K, 2)), np.empty((R, K)), np.empty((R, K)),
                                 np.empty((R, K, 2)), np.empty((R, K, 2)), np.empty((R, K, 2)))
    history = None
    alive = np.ones(R, dtype=bool)
    hd, cd, kd, kdr = (v[:, None] for v in (Hd, Cd, Kd, Kdr))
    with np.errstate(all="ignore"):
        for step in range(K):
            pos = arm.position(q) - np.array([Xc, Yc])
            J = arm.jacobian(q)
            xdot = np.einsum("rij,rj->ri", J, qd)
            jdq = arm.jdot_qdot(q, qd)
            qdd = _acceleration(arm, q, qd, tau, Hm, Cm, k, Xc)
            Xdd = np.einsum("ri,ri->r", J[:, 0], qdd) + jdq[:, 0]
            Fe = -(Hm * Xdd + Cm * xdot[:, 0] + k * pos[:, 0])  # F_e,X(t_k⁻)
            if history is None:
                history = np.tile(Fe[:, None], (1, max(d, 1)))
            F_meas = history[:, -1] if d else Fe
            F_hat = np.column_stack([F_meas + noise_std * rng.standard_normal(R),
                                     noise_std * rng.standard_normal(R)])
            if d:
                history = np.column_stack([Fe, history[:, :-1]])
            xs[:, step], xr[:, step], fs[:, step] = pos, ref[:, 0], Fe
            qs[:, step], qds[:, step] = q, qd
            x0 = np.column_stack([ref[:, 2:] @ Vr, np.zeros(R)])
            imp = (step % N < Ni)[:, None]
            v_i = (F_hat - cd * xdot - kd * pos + kdr * x0) / hd
            a_i = v_i + Lv * (xdot - pv) + Lp * (pos - p)
            a_a = (F_hat - cd * pv - kd * p + kdr * x0) / hd
            v_a = a_a - Lv * (xdot - pv) - Lp * (pos - p)
            v, acc = np.where(imp, v_i, v_a), np.where(imp, a_i, a_a)
            Jn = J + noise_std * rng.standard_normal((R, 2, 2))
            Hh = arm.inertia(q, estimated=True)
            Ch = arm.coriolis(q, qd, estimated=True)
            Gh = arm.gravity(q, estimated=True)
            tau = (np.einsum("rij,rj->ri", Hh, _solve2(Jn, v - jdq))
                   + np.einsum("rij,rj->ri", Ch, qd) + Gh
                   - np.einsum("rji,rj->ri", Jn, F_hat))
            taus[:, step] = tau
            pv = pv + ts * acc
            p = p + ts * pv
            for _ in range(substeps):  # RK4, torque held
                k1q, k1v = qd, _acceleration(arm, q, qd, tau, Hm, Cm, k, Xc)
                k2q = qd + 0.5 * h * k1v
                k2v = _acceleration(arm, q + 0.5 * h * k1q, k2q, tau, Hm, Cm, k, Xc)
                k3q = qd + 0.5 * h * k2v
                k3v = _acceleration(arm, q + 0.5 * h * k2q, k3q, tau, Hm, Cm, k, Xc)
                k4q = qd + h * k3v
                k4v = _acceleration(arm, q + h * k3q, k4q, tau, Hm, Cm, k, Xc)
                q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
                qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            ref = np.einsum("rij,rj->ri", Eref, ref)
            # diverged: a non-finite state, or a tracking error (X against x_ref, Y against 0)
            # beyond any motion the task asks for
            err_now = np.abs(np.column_stack([pos[:, 0] - xr[:, step], pos[:, 1]]))
            bad = ~np.all(np.isfinite(q), axis=1) | (err_now.max(axis=1) > _BOUND)
            alive &= ~bad
            if not alive.any():
                xs[:, step + 1:], xr[:, step + 1:] = np.nan, np.nan
                break
            # freeze diverged runs so they cannot overflow the batch
            q = np.where(alive[:, None], q, qs[:, step])
            qd = np.where(alive[:, None], qd, 0.0)
    t = np.arange(K) * ts
    err = xs[:, :, 0] - xr
    W = round(_WINDOW / ts)  # the last 0.5 s against the 0.5 s before
    growing = np.zeros(R, dtype=bool)
    if K >= 2 * W:
        with np.errstate(invalid="ignore"):  # a diverged run's windows are NaN: unstable
            last = np.max(np.abs(err[:, -W:]), axis=1)
            before = np.max(np.abs(err[:, -2 * W:-W]), axis=1)
        growing = ~(last <= _GROWTH * before + 1e-9)
    stable = alive & ~growing & np.all(np.isfinite(err), axis=1)
    J2 = np.where(stable, 0.5 * ts * np.nansum(err**2, axis=1), np.nan)
    return RobotRuns(k, alpha, J2, stable, t, xs, xr, fs, taus, qs, qds,
                     {"sample_time": ts, "period": period, "force_delay_samples": d,
                      "substeps": substeps, "noise_std": noise_std, "seed": seed,
                      "start": (Xc, Yc)})
