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
    for a in axes:
        if a.batch_key != a0.batch_key:
            raise ParameterError("a batch must share d, N, t_s, the reference and the "
                                 "conventions (a force filter or none)", parameter="batch")
    sample = _Sample(axes)
    return sample.build(True), sample.build(False), sample.S


# the first rows of the augmented state: x, ẋ, x_d, ẋ_d and the held input F_c
X, XD, XDD, XDDOT, FC = 0, 1, 2, 3, 4


class _Sample:
    """One sample of a batch of axes, as rows over X_k (the closures of :func:`sample_maps`
    as one object: its reference rows, its force, its controller and its plant)."""

    # the axes' states side by side (:mod:`.coupled`): axis i's columns start at i D
    joint = False

    def __init__(self, axes: list[AxisModel]):
        a0 = self.a0 = axes[0]
        self.d, self.q, self.ts, self.M = a0.d, a0.Ur.shape[0], a0.ts, int(a0.substeps)
        B = self.B = len(axes)
        self.nf, self.nv, self.ns = a0.filter_states, a0.velocity_states, a0.sensor_states
        self.off = a0.offsets
        self.S = self.off["end"]
        D = self.D = self.S + self.q + 2
        # a row is over this axis' state, or (joint) over all axes' states side by side
        self.width = B * D if self.joint else D
        self.rows = np.arange(B)
        self.col0 = self.rows * D if self.joint else np.zeros(B, dtype=int)
        check_memory(2 * B * D * self.width * 8 * 4, what="the per-sample maps",
                     parameter="d")
        self.iz, self.ir = self.S, self.S + self.q  # offsets of z and of [x_ref, ẋ_ref]
        self.h = self.ts / self.M
        g = self.g = {k: _stack(axes, k)[:, None] for k in (
            "m", "mhat", "b", "Hm", "Cm", "Gm", "Hd", "Cd", "Kd", "Kd_ref", "Lp", "Lv",
            "force_filter")}
        self.Mt = g["m"] + g["Hm"]
        self.Ur = np.stack([a.Ur for a in axes])
        self.Vr = np.stack([a.Vr for a in axes])
        # Exact map of [x_ref, ẋ_ref, z] (38) over t_s.
        R = reference_generator(**{k: g[k][:, 0] for k in ("Hd", "Cd", "Kd", "Kd_ref", "Gm",
                                                          "Cm", "Hm")}, Ur=self.Ur, Vr=self.Vr)
        self.Eref = expm_batch(R * self.ts)
        self.x_rows = [self.unit(X), self.unit(XD), self.unit(XDD), self.unit(XDDOT)]
        self._x0: dict = {}
        self.ctrl = controller_of(a0.controller)
        self.gains = {**g, "pinv_factor": _stack(axes, "pinv_factor")[:, None],
                      "joint_damping": _stack(axes, "joint_damping")[:, None],
                      "downstream": a0.downstream, "integrator": a0.integrator}
        self.ref = _Rows(self.x0_at, self.x0_rate, (B, self.width))
        # the plant's input from the exosystem, W_z z (constant over a sample: see AxisModel)
        self.wz = np.zeros((B, self.width))
        for i, a in enumerate(axes):
            if a.Wz is not None:
                self.wz[i, self.col0[i] + self.iz:self.col0[i] + self.iz + self.q] = a.Wz
        # the force sampled at t_k: the sensor filter's output, or F_e with the state at t_k
        # and the input of t_{k−1}
        self.f_before = (self.unit(self.off["sensor"]) if self.ns else
                         self.force(self.x_rows[0], self.x_rows[1], self.unit(FC)))
        # F̂_k = F_e,k−d: the oldest history entry; with no delay the force just measured.
        fhat = self.f_before if self.d == 0 else self.unit(5 + self.d - 1)
        if self.nf:  # the controller sees the filter's output y_k = a F̂_k + (1 − a) y_k−1
            fhat = (g["force_filter"] * fhat
                    + (1.0 - g["force_filter"]) * self.unit(self.off["filter"]))
        self.fhat = fhat
        if a0.plant == "zoh":  # exact ZOH of the plant (and the force sensor's filter) over h
            E = expm_batch(plant_generator(axes) * self.h)
            self.Ad, self.Bd = E[:, :-1, :-1, None], E[:, :-1, -1, None]
        if self.nv == 2:  # the velocity filter w = β w⁻ + (1 − β)(x − x⁻)/h, β = e^{−2π f_c h}
            self.beta = np.exp(-2.0 * np.pi * _stack(axes, "velocity_filter_cutoff")
                               * self.h)[:, None]

    def unit(self, j: int) -> np.ndarray:
        r = np.zeros((self.B, self.width))
        r[self.rows, self.col0 + j] = 1.0
        return r

    def _cols(self, start: int, count: int) -> np.ndarray:
        """(B, count) column indices of each axis' entries ``start`` … ``start + count − 1``."""
        return self.col0[:, None] + start + np.arange(count)[None, :]

    def x0_at(self, tau: float) -> np.ndarray:
        """x0(t_k + τ) = V_r e^{U_r τ} z_k as a row over X_k (exact)."""
        if tau not in self._x0:
            r = np.zeros((self.B, self.width))
            Ez = self.Eref[:, 2:, 2:] if tau == self.ts else expm_batch(self.Ur * tau)
            r[self.rows[:, None], self._cols(self.iz, self.q)] = np.einsum("bq,bqr->br", self.Vr,
                                                                      Ez)
            self._x0[tau] = r
        return self._x0[tau]

    def x0_rate(self, tau: float, power: int) -> np.ndarray:
        """d^power x0 / dt^power at t_k + τ, V_r U_r^power e^{U_r τ} z_k, as a row."""
        key = (tau, power)
        if key not in self._x0:
            r = np.zeros((self.B, self.width))
            Ez = (expm_batch(self.Ur * tau) if tau
                  else np.broadcast_to(np.eye(self.q), self.Ur.shape))
            UE = np.linalg.matrix_power(self.Ur, power) @ Ez
            r[self.rows[:, None], self._cols(self.iz, self.q)] = np.einsum("bq,bqr->br", self.Vr,
                                                                      UE)
            self._x0[key] = r
        return self._x0[key]

    def force(self, x: np.ndarray, xv: np.ndarray, fc: np.ndarray) -> np.ndarray:
        """F_e = −(H_m ẍ + C_m ẋ + G_m x) with ẍ from the plant under input fc (+ W_z z)."""
        g, Mt = self.g, self.Mt
        fc = fc + self.wz
        return ((-g["Gm"] + g["Hm"] * g["Gm"] / Mt) * x
                + (-g["Cm"] + g["Hm"] * (g["Cm"] + g["b"]) / Mt) * xv - g["Hm"] / Mt * fc)

    def law(self, x, xv, p, pv, tau, impedance: bool):
        """The controller at one evaluation: (F_c, its desired acceleration: "rk4" only)."""
        return self.ctrl.command(self.gains, self.ref, tau, self.h, x, xv, p, pv, self.fhat,
                                 impedance)

    def measured(self, x, xv, xprev, w):
        """The velocity the controller reads (and the velocity filter's new output)."""
        if self.nv == 0:
            return xv, w
        diff = (x - xprev) / self.h
        if self.nv == 1:
            return diff, w
        w = self.beta * w + (1.0 - self.beta) * diff
        return w, w

    def accel(self, x, xv, fc):
        """ẍ of the plant under the input fc (+ W_z z)."""
        g = self.g
        return (fc + self.wz - (g["Cm"] + g["b"]) * xv - g["Gm"] * x) / self.Mt

    def plant_step(self, x, xv, sens, fc):
        """The plant (and the force sensor's filter) over h under the held input fc."""
        if self.a0.plant == "zoh":
            y = [x, xv, *sens]
            y = [sum(self.Ad[:, i, j] * y[j] for j in range(len(y)))
                 + self.Bd[:, i] * (fc + self.wz) for i in range(len(y))]
            return y[0], y[1], y[2:]
        # semi-implicit Euler of the plant
        g, h = self.g, self.h
        xv = xv + h * (fc + self.wz - (g["Cm"] + g["b"]) * xv - g["Gm"] * x) / self.Mt
        return x + h * xv, xv, sens

    def rk4(self, y, t: float, impedance: bool):
        """One classical RK4 step of h of the whole loop, state [x, ẋ, xd, ẋd]."""
        h = self.h

        def f(y, tau):
            fc, acc = self.law(*y, tau, impedance)
            return (y[1], self.accel(y[0], y[1], fc), y[3], acc)

        k1 = f(y, t)
        k2 = f(tuple(a + 0.5 * h * k for a, k in zip(y, k1, strict=True)), t + h / 2)
        k3 = f(tuple(a + 0.5 * h * k for a, k in zip(y, k2, strict=True)), t + h / 2)
        k4 = f(tuple(a + h * k for a, k in zip(y, k3, strict=True)), t + h)
        return tuple(a + h / 6 * (c1 + 2 * c2 + 2 * c3 + c4) for a, c1, c2, c3, c4
                     in zip(y, k1, k2, k3, k4, strict=True))

    def build(self, impedance: bool) -> np.ndarray:
        """The sample's map G (B, D, D) in the impedance (True) or admittance phase."""
        h, off, nv, a0 = self.h, self.off, self.nv, self.a0
        x, xv, p, pv = self.x_rows
        xprev = self.unit(off["velocity"]) if nv else None
        w = self.unit(off["velocity"] + 1) if nv == 2 else None
        sens = [self.unit(off["sensor"] + j) for j in range(self.ns)]
        fc_first = fc_last = None
        for s in range(self.M):
            t = s * h
            if a0.plant == "rk4":
                if s == 0:
                    fc_first = self.law(x, xv, p, pv, t, impedance)[0]
                x, xv, p, pv = self.rk4((x, xv, p, pv), t, impedance)
                # the input held for the next force sample: the law at the end of the step
                fc_last = self.law(x, xv, p, pv, t + h, impedance)[0]
                continue
            xm, w = self.measured(x, xv, xprev, w)
            fc, memo = self.law(x, xm, p, pv, t, impedance)
            xprev = x
            if s == 0:
                fc_first = fc
            fc_last = fc
            x, xv, sens = self.plant_step(x, xv, sens, fc)
            p, pv = self.advance(t, p, pv, memo)
        return self._assembled(x, xv, p, pv, fc_first, fc_last, xprev, w, sens)

    def advance(self, t, p, pv, memo):
        """The controller's state at the next update."""
        return self.ctrl.advance(self.gains, self.ref, t, self.h, p, pv, memo)

    def _assembled(self, x, xv, p, pv, fc_first, fc_last, xprev, w, sens) -> np.ndarray:
        """G from the rows of the state at t_{k+1}, the history, filters and reference."""
        d, off, nv, iz, ir, q, Eref = (self.d, self.off, self.nv, self.iz, self.ir, self.q,
                                       self.Eref)
        G = np.zeros((self.B, self.D, self.width))
        G[:, X], G[:, XD], G[:, XDD], G[:, XDDOT], G[:, FC] = x, xv, p, pv, fc_last
        if d:  # history shifts: newest F_e,k first
            G[:, 5] = (self.f_before if self.a0.force_sampling == "before-command"
                       else self.force(self.x_rows[0], self.x_rows[1], fc_first))
            for j in range(1, d):
                G[self.rows, 5 + j, self.col0 + 5 + j - 1] = 1.0
        if self.nf:
            G[:, off["filter"]] = self.fhat
        if nv:
            G[:, off["velocity"]] = xprev
        if nv == 2:
            G[:, off["velocity"] + 1] = w
        for j, r in enumerate(sens):
            G[:, off["sensor"] + j] = r
        rows, cz, cr = self.rows[:, None, None], self._cols(iz, q), self._cols(ir, 2)
        G[rows, np.arange(ir, ir + 2)[None, :, None], cr[:, None, :]] = Eref[:, :2, :2]
        G[rows, np.arange(ir, ir + 2)[None, :, None], cz[:, None, :]] = Eref[:, :2, 2:]
        G[rows, np.arange(iz, iz + q)[None, :, None], cz[:, None, :]] = Eref[:, 2:, 2:]
        return G
