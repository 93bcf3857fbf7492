"""The reference: the controller of the implementation model run sample by sample.

Written the way the controller code runs on a robot (one sample at a time, plain floats), so
that it shares no arithmetic with :mod:`.evaluator`; every fast number is tested against it.
With Coulomb friction and force noise it is also the nonlinear cross-check (docs/models.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..._deprecation import legacy_keywords
from ..._validate import check_memory, samples_per
from ...controllers import controller_of
from ...exceptions import ParameterError
from .layout import reference_map
from .model import AxisModel, snap_alpha

__all__ = []


@dataclass(frozen=True, eq=False)
class LoopResult:
    """One run of the sample-by-sample loop (:func:`simulate_loop`).

    Attributes
    ----------
    t : the sample times t_k (s).
    x : the position at t_k.
    x_ref : the ideal trajectory (38) at t_k.
    J2 : J2 (60) of the run.
    alpha : α snapped to j/N.
    """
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
    filtered: float = 0.0  # the force filter's last output y_k−1 (used only with a filter)
    x_prev: float = 0.0    # the position at the controller's last instant (differences)
    v_filtered: float = 0.0  # the velocity filter's last output (filtered differences)
    sensor: tuple[float, ...] = ()  # the force sensor's filter states (antialias)


class _Ref:
    """The reference at the sample of z_k, as numbers (:class:`hiac_design.controllers.
    Reference`)."""

    def __init__(self, loop: _Loop, z: np.ndarray) -> None:
        self.loop, self.z = loop, z

    def x0(self, t: float) -> float:
        return self.loop.x0(self.z, t)

    def rate(self, t: float, power: int) -> float:
        return self.loop.x0_rate(self.z, t, power)

    def zero(self) -> float:
        return 0.0


class _Loop:
    """The controller of the implementation model as it runs on a robot, one sample at a time.

    Conventions (docs/models.md): ``axis.force_sampling`` (is F_e,k read before or after the
    command of t_k takes effect), ``axis.substeps`` (M: controller, desired trajectory and
    hold every h = t_s/M; the force is read and delayed on the t_s grid) and ``axis.plant``
    (exact hold, semi-implicit Euler, or the whole loop by RK4 with step h).
    """

    def __init__(self, axis: AxisModel, *, coulomb: float = 0.0, noise_std: float = 0.0,
                 seed: int = 0, rk4_steps: int = 20) -> None:
        self.axis, self.coulomb, self.noise_std = axis, coulomb, noise_std
        self.rk4_steps = rk4_steps  # RK4 steps of the plant per h (with Coulomb friction only)
        self.rng = np.random.default_rng(seed)
        self.M = int(axis.substeps)
        self.h = axis.ts / self.M
        Mt = axis.m + axis.Hm
        aug = np.zeros((3, 3))
        aug[0, 1] = 1.0
        aug[1, 0], aug[1, 1], aug[1, 2] = -axis.Gm / Mt, -(axis.Cm + axis.b) / Mt, 1.0 / Mt
        E = sla.expm(aug * self.h)  # exact zero-order-hold map of the plant over h
        self.Ad, self.Bd = E[:2, :2], E[:2, 2]
        self._Ez: dict[float, np.ndarray] = {}
        self.ns = axis.sensor_states
        if self.ns:  # the sensor's filter, driven by F_e (written out here, not shared)
            w = 2.0 * np.pi * axis.force_antialias_cutoff
            cx = -axis.Gm + axis.Hm * axis.Gm / Mt
            cv = -axis.Cm + axis.Hm * (axis.Cm + axis.b) / Mt
            cu = -axis.Hm / Mt
            n = 3 + self.ns
            A = np.zeros((n, n))
            A[:2, :2], A[:2, -1] = aug[:2, :2], aug[:2, 2]
            fe = np.zeros(n)
            fe[[0, 1, n - 1]] = cx, cv, cu
            if self.ns == 1:
                A[2] = w * fe
                A[2, 2] -= w
            else:
                zeta = axis.force_antialias_damping
                A[2, 3] = w  # s1' = ω s2, s2 = s1'/ω in newtons
                A[3] = w * fe
                A[3, 2] -= w
                A[3, 3] -= 2 * zeta * w
            self.sensor_A = A
            Es = sla.expm(A * self.h)
            self.As, self.Bs = Es[:-1, :-1], Es[:-1, -1]
        if axis.velocity_measurement == "filtered-difference":
            self.beta = float(np.exp(-2.0 * np.pi * axis.velocity_filter_cutoff * self.h))
        self.ctrl = controller_of(axis.controller)
        self.gains = {"Hd": axis.Hd, "Cd": axis.Cd, "Kd": axis.Kd, "Kd_ref": axis.Kd_ref,
                      "Lp": axis.Lp, "Lv": axis.Lv, "mhat": axis.mhat,
                      "pinv_factor": axis.pinv_factor, "joint_damping": axis.joint_damping,
                      "downstream": axis.downstream, "integrator": axis.integrator}

    def x0(self, z: np.ndarray, tau: float) -> float:
        """x0(t_k + τ) = V_r e^{U_r τ} z_k."""
        if tau == 0.0:
            return float(self.axis.Vr @ z)
        if tau not in self._Ez:  # the row V_r e^{U_r τ}, once per offset
            self._Ez[tau] = self.axis.Vr @ sla.expm(self.axis.Ur * tau)
        return float(self._Ez[tau] @ z)

    def x0_rate(self, z: np.ndarray, tau: float, power: int) -> float:
        """d^power x0 / dt^power at t_k + τ: V_r U_r^power e^{U_r τ} z_k."""
        key = (tau, power)
        if key not in self._Ez:  # the row, once per offset and order (as x0's)
            Ur = self.axis.Ur
            self._Ez[key] = self.axis.Vr @ np.linalg.matrix_power(Ur, power) @ sla.expm(Ur * tau)
        return float(self._Ez[key] @ z)

    def dist(self, z: np.ndarray) -> float:
        """The plant's input from the exosystem, W_z z (a force not compensated)."""
        return 0.0 if self.axis.Wz is None else float(np.asarray(self.axis.Wz) @ z)

    def measure_force(self, x: float, xdot: float, Fc: float) -> float:
        """F_e with the state (x, ẋ) and the acceleration the input Fc gives."""
        a = self.axis
        acc = (Fc - (a.Cm + a.b) * xdot - a.Gm * x
               - self.coulomb * np.sign(xdot)) / (a.m + a.Hm)
        Fe = -(a.Hm * acc + a.Cm * xdot + a.Gm * x)
        if self.noise_std:
            Fe += self.noise_std * self.rng.standard_normal()
        return Fe

    def sample_force(self, st: _LoopState, Fc_prev: float) -> float:
        """F_e,k as the controller reads it before the command of t_k: the sensor filter's
        output (antialias), or F_e with the state at t_k and the last input."""
        if not self.ns:
            return self.measure_force(st.x, st.xdot, Fc_prev)
        Fe = st.sensor[0]
        if self.noise_std:
            Fe += self.noise_std * self.rng.standard_normal()
        return Fe

    def velocity(self, x: float, xdot: float, x_prev: float, v_filtered: float):
        """(the velocity the controller reads, the velocity filter's new output)."""
        kind = self.axis.velocity_measurement
        if kind == "sample":
            return xdot, v_filtered
        diff = (x - x_prev) / self.h
        if kind == "backward-difference":
            return diff, v_filtered
        v = self.beta * v_filtered + (1.0 - self.beta) * diff
        return v, v

    def law(self, ref, x, xdot, xd, xd_dot, F_hat, tau: float, impedance: bool):
        """(F_c, memo) of the axis' controller at t_k + τ (:meth:`Controller.command`)."""
        return self.ctrl.command(self.gains, ref, tau, self.h, x, xdot, xd, xd_dot, F_hat,
                                 impedance)

    def step(self, st: _LoopState, Fe: float | None, z: np.ndarray,
             impedance: bool) -> _LoopState:
        """One controller sample (M controller evaluations) and one plant interval t_s.

        ``Fe`` is F_e,k when it was read before the command ("before-command"); with
        "after-command" it is None and read here, after the command of t_k.
        """
        a, h = self.axis, self.h
        w = self.dist(z)  # held over the sample (constant states of z only)
        F_hat = st.history[-1] if a.d else Fe  # F_e,k−d
        if a.force_filter < 1.0:  # the first-order filter on the delayed force
            F_hat = a.force_filter * F_hat + (1.0 - a.force_filter) * st.filtered
        x, xdot, xd, xd_dot = st.x, st.xdot, st.xd, st.xd_dot
        x_prev, v_f, sensor = st.x_prev, st.v_filtered, np.array(st.sensor, dtype=float)
        Fc_first = Fc = 0.0
        ref = _Ref(self, z)
        for s in range(self.M):
            t = s * h
            if a.plant == "rk4":
                def f(x, xdot, xd, xd_dot, tau, F_hat=F_hat):
                    fc, acc_d = self.law(ref, x, xdot, xd, xd_dot, F_hat, tau, impedance)
                    acc = (fc + w - (a.Cm + a.b) * xdot - a.Gm * x
                           - self.coulomb * np.sign(xdot)) / (a.m + a.Hm)
                    return xdot, acc, xd_dot, acc_d

                y = (x, xdot, xd, xd_dot)
                k1 = f(*y, t)
                k2 = f(*(u + 0.5 * h * k for u, k in zip(y, k1, strict=True)), t + h / 2)
                k3 = f(*(u + 0.5 * h * k for u, k in zip(y, k2, strict=True)), t + h / 2)
                k4 = f(*(u + h * k for u, k in zip(y, k3, strict=True)), t + h)
                if s == 0:
                    Fc_first = self.law(ref, x, xdot, xd, xd_dot, F_hat, t, impedance)[0]
                x, xdot, xd, xd_dot = (float(u + h / 6 * (c1 + 2 * c2 + 2 * c3 + c4))
                                       for u, c1, c2, c3, c4 in zip(y, k1, k2, k3, k4,
                                                                    strict=True))
                Fc = self.law(ref, x, xdot, xd, xd_dot, F_hat, t + h, impedance)[0]
                continue
            xm, v_f = self.velocity(x, xdot, x_prev, v_f)
            Fc, memo = self.law(ref, x, xm, xd, xd_dot, F_hat, t, impedance)
            x_prev = x
            if s == 0:
                Fc_first = Fc
            if self.ns:  # plant and sensor together
                if self.coulomb:
                    x, xdot, sensor = _rk4_sensor(x, xdot, sensor, Fc + w, self,
                                                  self.rk4_steps, h)
                else:
                    y = self.As @ np.r_[x, xdot, sensor] + self.Bs * (Fc + w)
                    x, xdot, sensor = float(y[0]), float(y[1]), y[2:]
            elif a.plant == "semi-implicit-euler":
                xdot = xdot + h * (Fc + w - (a.Cm + a.b) * xdot - a.Gm * x
                                   - self.coulomb * np.sign(xdot)) / (a.m + a.Hm)
                x = x + h * xdot
            elif self.coulomb:
                x, xdot = _rk4_plant(x, xdot, Fc + w, a, self.coulomb, self.rk4_steps, h)
            else:
                x, xdot = self.Ad @ np.array([x, xdot]) + self.Bd * (Fc + w)
            xd, xd_dot = self.ctrl.advance(self.gains, ref, t, h, xd, xd_dot, memo)
        if a.force_sampling == "after-command":
            Fe = self.measure_force(st.x, st.xdot, Fc_first + w)  # state at t_k, command of t_k
        history = ([Fe, *st.history[:-1]]) if a.d else []
        return _LoopState(float(x), float(xdot), xd, xd_dot, Fc, history, float(F_hat),
                          float(x_prev), float(v_f), tuple(float(v) for v in sensor))


def simulate_loop(axis: AxisModel, alpha: float, *, horizon: float,
                  coulomb_friction: float | None = None, force_noise_std: float | None = None,
                  seed: int = 0, rk4_steps: int | None = None, **legacy) -> LoopResult:
    """Run the controller sample by sample, the way it runs on the robot (the reference).

    The conventions are the axis'. With ``coulomb_friction == 0`` an exact-hold plant is advanced by
    its exact map; with Coulomb friction f_c·sign(ẋ) (the nonlinear cross-check) by
    ``rk4_steps`` RK4 steps per controller interval. ``force_noise_std`` adds seeded Gaussian noise
    to the measured force. Force samples before k = 0 equal the force at rest before the
    first command, F_e(0⁻) with F_c = 0, and so does the force filter's past output.

    Parameters
    ----------
    axis : the implementation model of one axis.
    alpha : the duty cycle (snapped to j/N).
    horizon : the run's length (s), a multiple of t_s.
    coulomb_friction : Coulomb friction f_c (N; ``[implementation]``'s key, default 0).
    force_noise_std : the standard deviation σ_F of the measured force's noise (N, default 0).
    seed : the noise's seed.
    rk4_steps : RK4 steps per controller interval (with Coulomb friction; default 20).
    **legacy : the old names ``coulomb``, ``noise_std`` and ``substeps`` (of ``rk4_steps``),
        deprecated: they warn and are removed in 0.3.0.

    Returns
    -------
    LoopResult
        The trajectory, the ideal one and J2 (60).

    Examples
    --------
    >>> from hiac_design import default_config, resolve
    >>> axis = resolve(default_config()).axes[0]
    >>> from hiac_design import evaluate, simulate_loop
    >>> run = simulate_loop(axis, 0.5, horizon=0.2)
    >>> bool(abs(run.J2 / evaluate(axis, 0.5, horizon=0.2).J2 - 1) < 1e-9)
    True
    """
    alpha, Ni = snap_alpha(alpha, axis.N)
    K = samples_per(horizon, axis.ts, name="horizon")
    check_memory(2 * 8 * K, what="the recorded trajectory", parameter="horizon")
    if K * max(1, axis.substeps) > 20_000_000:  # about an hour of a plain Python loop
        raise ParameterError(f"= {horizon:g} s is {K} samples; the sample-by-sample loop "
                             "runs about 10⁴ samples a second: shorten it",
                             parameter="horizon")
    given = {"coulomb_friction": coulomb_friction, "force_noise_std": force_noise_std,
             "rk4_steps": rk4_steps}
    given.update(legacy_keywords(legacy, {"coulomb": "coulomb_friction",
                                          "noise_std": "force_noise_std",
                                          "substeps": "rk4_steps"}, given,
                                 where="simulate_loop"))
    value = {k: v for k, v in given.items() if v is not None}
    loop = _Loop(axis, coulomb=value.get("coulomb_friction", 0.0),
                 noise_std=value.get("force_noise_std", 0.0), seed=seed,
                 rk4_steps=value.get("rk4_steps", 20))
    Eref = reference_map(axis)
    before = axis.force_sampling == "before-command"
    # at rest: the previous position is x_init, the sensor has settled on the force at rest
    rest = loop.measure_force(axis.x_init, 0.0, loop.dist(axis.z0)) if loop.ns else 0.0
    xd0, xd_dot0 = loop.ctrl.start(axis.x_init, loop.x0(axis.z0, 0.0),
                                   loop.x0_rate(axis.z0, 0.0, 1), 0.0)
    st = _LoopState(axis.x_init, 0.0, xd0, xd_dot0, 0.0, [], x_prev=axis.x_init,
                    sensor=(rest, 0.0)[:loop.ns])
    refstate = np.concatenate([[axis.x_init, 0.0], axis.z0])
    xs, xrefs = np.empty(K), np.empty(K)
    J2 = 0.0
    for k in range(K):
        Fe = (loop.sample_force(st, st.Fc_prev + loop.dist(refstate[2:]))
              if before or k == 0 else None)
        if k == 0:  # force samples before k = 0: the force at rest, no command yet
            st.history = [Fe] * axis.d
            # the force filter has seen the force at rest; the admittance rule's starts at 0
            st.filtered = 0.0 if loop.ctrl.filter_from_zero else Fe
            Fe = Fe if before else None
        xs[k], xrefs[k] = st.x, refstate[0]
        J2 += 0.5 * axis.ts * (st.x - refstate[0]) ** 2  # cost (60) on samples
        st = loop.step(st, Fe, refstate[2:], impedance=k % axis.N < Ni)
        refstate = Eref @ refstate
    return LoopResult(np.arange(K) * axis.ts, xs, xrefs, J2, alpha)


def loop_period_map(axis: AxisModel, alpha: float) -> np.ndarray:
    """The homogeneous N-step period map, column by column, from the sample-by-sample loop.

    Column j is the state after one period started from the j-th unit state with x0 = 0;
    the map is linear, so this is exact (a brute-force reference for the fast evaluator).

    Parameters
    ----------
    axis : the implementation model of one axis.
    alpha : the duty cycle (snapped to j/N).

    Returns
    -------
    numpy.ndarray
        The period map (S, S) in the loop's coordinates, as period_maps gives it.

    Examples
    --------
    >>> from hiac_design import default_config, resolve
    >>> axis = resolve(default_config()).axes[0]
    >>> from hiac_design import loop_period_map, period_maps
    >>> np.allclose(loop_period_map(axis, 0.5), period_maps(axis, [0.5])[0, 0], atol=1e-9)
    True
    """
    _, Ni = snap_alpha(alpha, axis.N)
    loop = _Loop(axis)
    S = axis.state_dim
    z = np.zeros(axis.Ur.shape[0])
    before = axis.force_sampling == "before-command"
    cols = []
    o = axis.offsets
    nv = axis.velocity_states
    for j in range(S):
        u = np.eye(S)[j]
        d = axis.d
        st = _LoopState(u[0], u[1], u[2], u[3], u[4], list(u[5:5 + d]),
                        float(u[o["filter"]]) if axis.filter_states else 0.0,
                        float(u[o["velocity"]]) if nv else 0.0,
                        float(u[o["velocity"] + 1]) if nv == 2 else 0.0,
                        tuple(u[o["sensor"]:o["end"]]))
        for k in range(axis.N):
            Fe = loop.sample_force(st, st.Fc_prev) if before else None
            st = loop.step(st, Fe, z, impedance=k < Ni)
        cols.append([st.x, st.xdot, st.xd, st.xd_dot, st.Fc_prev, *st.history,
                     *([st.filtered] if axis.filter_states else []),
                     *[st.x_prev, st.v_filtered][:nv], *st.sensor])
    return np.array(cols).T


def _rk4_sensor(x, xdot, sensor, Fc, loop: _Loop, rk4_steps: int, interval: float):
    """Plant and force sensor by RK4 with Coulomb friction (the nonlinear cross-check)."""
    A, ns = loop.sensor_A, loop.ns
    M = loop.axis.m + loop.axis.Hm
    # the sensor's driven row and its gain on F_e (ω for either order: s2 = s1'/ω)
    row, gain = (2, -A[2, 2]) if ns == 1 else (3, -A[3, 2])
    h = interval / rk4_steps

    def f(y):
        dy = A[:-1, :-1] @ y + A[:-1, -1] * Fc
        fric = loop.coulomb * np.sign(y[1]) / M
        dy[1] -= fric
        dy[row] += gain * loop.axis.Hm * fric  # F_e = −H_m ẍ − …: friction's part of ẍ
        return dy

    y = np.r_[x, xdot, sensor]
    for _ in range(rk4_steps):
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return float(y[0]), float(y[1]), y[2:]


def _rk4_plant(x, xdot, Fc, axis: AxisModel, coulomb: float, rk4_steps: int, interval: float):
    M = axis.m + axis.Hm
    h = interval / rk4_steps

    def f(p, v):
        return v, (Fc - (axis.Cm + axis.b) * v - axis.Gm * p - coulomb * np.sign(v)) / M

    for _ in range(rk4_steps):
        k1 = f(x, xdot)
        k2 = f(x + 0.5 * h * k1[0], xdot + 0.5 * h * k1[1])
        k3 = f(x + 0.5 * h * k2[0], xdot + 0.5 * h * k2[1])
        k4 = f(x + h * k3[0], xdot + h * k3[1])
        x += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        xdot += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return x, xdot
