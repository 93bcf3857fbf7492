"""The reference: the controller of the implementation model run sample by sample.

Written the way the controller code runs on a robot (one sample at a time, plain floats), so
that it shares no arithmetic with :mod:`.evaluator`; every fast number is tested against it.
With Coulomb friction and force noise it is also the nonlinear cross-check (docs/models.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..._validate import samples_per
from .model import AxisModel, reference_map, snap_alpha

__all__ = ["LoopResult", "loop_period_map", "simulate_loop"]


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
    """The controller of the implementation model as it runs on a robot, one sample at a time."""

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


def simulate_loop(axis: AxisModel, alpha: float, horizon: float, *,
                  coulomb: float = 0.0, noise_std: float = 0.0, seed: int = 0,
                  substeps: int = 20) -> LoopResult:
    """Run the controller sample by sample, the way it runs on the robot (the reference).

    With ``coulomb == 0`` the plant is advanced by its exact zero-order-hold map; with Coulomb
    friction f_c·sign(ẋ) (the nonlinear cross-check) by ``substeps`` RK4 steps per sample.
    ``noise_std`` adds seeded Gaussian noise to the measured force.
    """
    alpha, Ni = snap_alpha(alpha, axis.N)
    K = samples_per(horizon, axis.ts, name="cost.horizon")
    loop = _Loop(axis, coulomb=coulomb, noise_std=noise_std, seed=seed, substeps=substeps)
    Eref = reference_map(axis)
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
