"""The per-sample maps of the implementation model (docs/models.md): one sample of the
controller, its hold and its plant as a linear map of the augmented state.

The closed loop is linear and N-periodic: X_{k+1} = G_k X_k with G_k ∈ {G_imp, G_adm}, for
the axis' controller (the paper's HIAC, ros2_controllers' admittance rule, Franka's Cartesian
impedance) under its conventions and measurements (:class:`.model.AxisModel`).
"""

from __future__ import annotations

import numpy as np

from ..._linalg import expm_batch
from ..._validate import check_memory
from ...controllers import controller_of
from ...exceptions import ParameterError
from .layout import plant_generator, reference_generator
from .model import AxisModel

__all__ = []


class _Rows:
    """The reference as rows over X_k (:class:`hiac_design.controllers.Reference`)."""

    def __init__(self, x0_at, x0_rate, shape):
        self.x0, self._rate, self._shape = x0_at, x0_rate, shape

    def rate(self, t: float, power: int) -> np.ndarray:
        return self._rate(t, power)

    def zero(self) -> np.ndarray:
        return np.zeros(self._shape)


def _stack(axes: list[AxisModel], name: str) -> np.ndarray:
    return np.array([getattr(a, name) for a in axes], dtype=float)


def sample_maps(axes: list[AxisModel]) -> tuple[np.ndarray, np.ndarray, int]:
    """Per-sample maps G_imp, G_adm (B, D, D) of the augmented state, and the loop size S.

    One sample t_k → t_{k+1} of the controller under the axes' conventions (docs/models.md):
    the force measured before or after the command of t_k, the controller run M times per
    sample (every h = t_s/M, with x0 at the substep times and F̂ held), and the plant
    advanced exactly (``"zoh"``), by semi-implicit Euler, or — the whole loop — by RK4 with
    step h. Each quantity is a row over X_k (the state at t_k), so a sample is built by
    row operations on batched (B, D) arrays; the result is exact for every convention (all
    are linear). All axes must share d, N, t_s, the reference dimension and the conventions.
    """
    a0 = axes[0]
    d, q, ts, M = a0.d, a0.Ur.shape[0], a0.ts, int(a0.substeps)
    for a in axes:
        if a.batch_key != a0.batch_key:
            raise ParameterError("a batch must share d, N, t_s, the reference and the "
                                 "conventions (a force filter or none)", parameter="batch")
    B = len(axes)
    nf, nv, ns = a0.filter_states, a0.velocity_states, a0.sensor_states
    off = a0.offsets
    S = off["end"]
    D = S + q + 2
    check_memory(2 * B * D * D * 8 * 4, what="the per-sample maps",
                 parameter="d")
    iz, ir = S, S + q  # offsets of z and of [x_ref, ẋ_ref]
    h = ts / M
    g = {k: _stack(axes, k)[:, None] for k in ("m", "mhat", "b", "Hm", "Cm", "Gm", "Hd", "Cd",
                                               "Kd", "Kd_ref", "Lp", "Lv", "force_filter")}
    Mt = g["m"] + g["Hm"]
    Ur = np.stack([a.Ur for a in axes])
    Vr = np.stack([a.Vr for a in axes])
    # Exact map of [x_ref, ẋ_ref, z] (38) over t_s.
    R = reference_generator(**{k: g[k][:, 0] for k in ("Hd", "Cd", "Kd", "Kd_ref", "Gm", "Cm",
                                                      "Hm")}, Ur=Ur, Vr=Vr)
    Eref = expm_batch(R * ts)

    def unit(j: int) -> np.ndarray:
        r = np.zeros((B, D))
        r[:, j] = 1.0
        return r

    X, XD, XDD, XDDOT, FC = 0, 1, 2, 3, 4
    x_rows = [unit(X), unit(XD), unit(XDD), unit(XDDOT)]  # x, ẋ, xd, ẋd as rows over X_k
    x0_cache: dict[float, np.ndarray] = {}

    def x0_at(tau: float) -> np.ndarray:
        """x0(t_k + τ) = V_r e^{U_r τ} z_k as a row over X_k (exact)."""
        if tau not in x0_cache:
            r = np.zeros((B, D))
            Ez = Eref[:, 2:, 2:] if tau == ts else expm_batch(Ur * tau)
            r[:, iz:iz + q] = np.einsum("bq,bqr->br", Vr, Ez)
            x0_cache[tau] = r
        return x0_cache[tau]

    def x0_rate(tau: float, power: int) -> np.ndarray:
        """d^power x0 / dt^power at t_k + τ, V_r U_r^power e^{U_r τ} z_k, as a row."""
        key = (tau, power)
        if key not in x0_cache:
            r = np.zeros((B, D))
            Ez = expm_batch(Ur * tau) if tau else np.broadcast_to(np.eye(q), Ur.shape)
            UE = np.linalg.matrix_power(Ur, power) @ Ez
            r[:, iz:iz + q] = np.einsum("bq,bqr->br", Vr, UE)
            x0_cache[key] = r
        return x0_cache[key]

    ctrl = controller_of(a0.controller)
    gains = {**g, "pinv_factor": _stack(axes, "pinv_factor")[:, None],
             "joint_damping": _stack(axes, "joint_damping")[:, None],
             "downstream": a0.downstream, "integrator": a0.integrator}
    ref = _Rows(x0_at, x0_rate, (B, D))

    # the plant's input from the exosystem, W_z z (constant over a sample: see AxisModel)
    wz = np.zeros((B, D))
    for i, a in enumerate(axes):
        if a.Wz is not None:
            wz[i, iz:iz + q] = a.Wz

    def force(x: np.ndarray, xv: np.ndarray, fc: np.ndarray) -> np.ndarray:
        """F_e = −(H_m ẍ + C_m ẋ + G_m x) with ẍ from the plant under input fc (+ W_z z)."""
        fc = fc + wz
        return ((-g["Gm"] + g["Hm"] * g["Gm"] / Mt) * x
                + (-g["Cm"] + g["Hm"] * (g["Cm"] + g["b"]) / Mt) * xv - g["Hm"] / Mt * fc)

    # the force sampled at t_k: the sensor filter's output, or F_e with the state at t_k and
    # the input of t_{k−1}
    f_before = unit(off["sensor"]) if ns else force(x_rows[0], x_rows[1], unit(FC))
    # F̂_k = F_e,k−d: the oldest history entry; with no delay the force just measured.
    fhat = f_before if d == 0 else unit(5 + d - 1)
    if nf:  # the controller sees the filter's output y_k = a F̂_k + (1 − a) y_k−1
        fhat = g["force_filter"] * fhat + (1.0 - g["force_filter"]) * unit(off["filter"])

    def law(x, xv, p, pv, tau, impedance: bool):
        """The controller at one evaluation: (F_c, its desired acceleration: "rk4" only)."""
        return ctrl.command(gains, ref, tau, h, x, xv, p, pv, fhat, impedance)

    if a0.plant == "zoh":  # exact ZOH of the plant (and the force sensor's filter) over h
        E = expm_batch(plant_generator(axes) * h)
        Ad, Bd = E[:, :-1, :-1, None], E[:, :-1, -1, None]
    if nv == 2:  # the velocity filter w = β w⁻ + (1 − β)(x − x⁻)/h, β = e^{−2π f_c h}
        beta = np.exp(-2.0 * np.pi * _stack(axes, "velocity_filter_cutoff") * h)[:, None]

    def measured(x, xv, xprev, w):
        """The velocity the controller reads (and the velocity filter's new output)."""
        if nv == 0:
            return xv, w
        diff = (x - xprev) / h
        if nv == 1:
            return diff, w
        w = beta * w + (1.0 - beta) * diff
        return w, w

    def build(impedance: bool) -> np.ndarray:
        x, xv, p, pv = x_rows
        xprev = unit(off["velocity"]) if nv else None
        w = unit(off["velocity"] + 1) if nv == 2 else None
        sens = [unit(off["sensor"] + j) for j in range(ns)]
        fc_first = fc_last = None
        for s in range(M):
            t = s * h
            if a0.plant == "rk4":  # the whole loop, state [x, ẋ, xd, ẋd], classical RK4

                def f(y, tau):
                    fc, acc = law(*y, tau, impedance)
                    return (y[1], (fc + wz - (g["Cm"] + g["b"]) * y[1] - g["Gm"] * y[0]) / Mt,
                            y[3], acc)

                y = (x, xv, p, pv)
                k1 = f(y, t)
                k2 = f(tuple(a + 0.5 * h * k for a, k in zip(y, k1, strict=True)), t + h / 2)
                k3 = f(tuple(a + 0.5 * h * k for a, k in zip(y, k2, strict=True)), t + h / 2)
                k4 = f(tuple(a + h * k for a, k in zip(y, k3, strict=True)), t + h)
                if s == 0:
                    fc_first = law(x, xv, p, pv, t, impedance)[0]
                x, xv, p, pv = (a + h / 6 * (c1 + 2 * c2 + 2 * c3 + c4) for a, c1, c2, c3, c4
                                in zip(y, k1, k2, k3, k4, strict=True))
                # the input held for the next force sample: the law at the end of the step
                fc_last = law(x, xv, p, pv, t + h, impedance)[0]
                continue
            xm, w = measured(x, xv, xprev, w)
            fc, memo = law(x, xm, p, pv, t, impedance)
            xprev = x
            if s == 0:
                fc_first = fc
            fc_last = fc
            if a0.plant == "zoh":
                y = [x, xv, *sens]
                y = [sum(Ad[:, i, j] * y[j] for j in range(len(y))) + Bd[:, i] * (fc + wz)
                     for i in range(len(y))]
                x, xv, sens = y[0], y[1], y[2:]
            else:  # semi-implicit Euler of the plant
                xv = xv + h * (fc + wz - (g["Cm"] + g["b"]) * xv - g["Gm"] * x) / Mt
                x = x + h * xv
            p, pv = ctrl.advance(gains, ref, t, h, p, pv, memo)
        G = np.zeros((B, D, D))
        G[:, X], G[:, XD], G[:, XDD], G[:, XDDOT], G[:, FC] = x, xv, p, pv, fc_last
        if d:  # history shifts: newest F_e,k first
            G[:, 5] = (f_before if a0.force_sampling == "before-command"
                       else force(x_rows[0], x_rows[1], fc_first))  # after the command of t_k
            for j in range(1, d):
                G[:, 5 + j, 5 + j - 1] = 1.0
        if nf:
            G[:, off["filter"]] = fhat
        if nv:
            G[:, off["velocity"]] = xprev
        if nv == 2:
            G[:, off["velocity"] + 1] = w
        for j, r in enumerate(sens):
            G[:, off["sensor"] + j] = r
        G[:, ir:ir + 2, ir:ir + 2] = Eref[:, :2, :2]
        G[:, ir:ir + 2, iz:iz + q] = Eref[:, :2, 2:]
        G[:, iz:iz + q, iz:iz + q] = Eref[:, 2:, 2:]
        return G

    return build(True), build(False), S
