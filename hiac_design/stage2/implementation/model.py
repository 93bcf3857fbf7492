"""The implementation model (docs/models.md): one axis, its schedule and its per-sample maps.

Per axis, the controller runs at t_k = k t_s on a plant discretised exactly under a
zero-order hold:

- plant (m + H_m) ẍ = F_c − (C_m + b) ẋ − G_m x; F_e = −(H_m ẍ + C_m ẋ + G_m x) measured at
  t_k⁻ (state at t_k, input of the previous interval) and used d samples late;
- impedance phase (first N_i samples of each period of N = δ/t_s, :func:`snap_alpha`):
  v = H_d⁻¹(F̂ − C_d ẋ − K_d x + K'_d x0), F_c = m̂ v − F̂, a = v + L_v(ẋ − ẋd) + L_p(x − xd);
- admittance phase: a = H_d⁻¹(F̂ − C_d ẋd − K_d xd + K'_d x0) (31),
  v = a − L_v(ẋ − ẋd) − L_p(x − xd) (33), F_c = m̂ v − F̂;
- desired trajectory by semi-implicit Euler: ẋd⁺ = ẋd + t_s a, xd⁺ = xd + t_s ẋd⁺;
- reference x0 = V_r z, ż = U_r z, sampled exactly; ideal x_ref the exact solution of (38).

The closed loop is linear and N-periodic. With the augmented state
X = [x, ẋ, xd, ẋd, F_c,k−1, F_e,k−1 … F_e,k−d, (y_k−1), z, x_ref, ẋ_ref] it is X_{k+1} = G_k X_k
with G_k ∈ {G_imp, G_adm} (:func:`sample_maps`); y is the force filter's output where there is
one (F̂ is then y_k = a F_e,k−d + (1 − a) y_k−1); the first S = 5 + d (+ 1) entries are the
homogeneous loop whose period map decides stability. :mod:`.loop` runs the same controller sample by
sample (the reference), :mod:`.evaluator` computes J2 and ρ from these maps (fast, exact).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..._linalg import expm_batch
from ..._validate import as_scalar, check_memory
from ...exceptions import ParameterError
from ...measurements import check_measurements, describe, idealised
from ...params import CONVENTIONS, check_conventions
from .law import control_law
from .layout import plant_generator, reference_generator

__all__ = [
    "CONVENTIONS",
    "AxisModel",
    "alpha_index",
    "sample_maps",
    "snap_alpha",
]



@dataclass(frozen=True)
class AxisModel:
    """One axis of the implementation model (docs/models.md): every number it needs.

    Built from a configuration by :func:`hiac_design.design.resolve` (or directly, in a
    notebook); every engine of stage 2 takes these, never a configuration.

    Parameters
    ----------
    m : the robot's inertia along the axis (kg).
    mhat : the controller's estimate m̂ of it.
    b : the viscous friction (N s/m).
    Hm, Cm, Gm : the environment (6): H_m, C_m, G_m.
    Hd, Cd, Kd : the target impedance (27): H_d, C_d, K_d.
    Kd_ref : K'_d of (27).
    Lp, Lv : the inner loop's gains (33).
    ts : the sample time t_s (s).
    d : the force's delay in samples.
    N : samples per switching period, δ / t_s.
    Ur : U_r of the stage-2 reference ż = U_r z.
    Vr : this axis' row of V_r (x0 = V_r z).
    z0 : z(0) of the reference.
    x_init : the axis' initial position (m).
    integrator : the desired trajectory's integrator (zoh and Euler plants): "semi-implicit-euler"
        or "explicit-euler".
    force_sampling : "before-command" or "after-command" (params.CONVENTIONS).
    substeps : M: the controller runs every t_s / M.
    plant : "zoh", "semi-implicit-euler" or "rk4".
    Wz : weights of a force the controller does not compensate, F = F_c + W_z z, on constant states
        of z (None: none).
    force_filter : the coefficient a of the force filter y_k = a F̂_k + (1 − a) y_(k−1) (1: none).
    velocity_measurement, velocity_filter_cutoff : the velocity the controller reads
        (:mod:`hiac_design.measurements`): the sample, the backward difference, or that
        through a first-order low-pass of this cutoff (Hz).
    force_measurement, force_antialias_order, force_antialias_cutoff, force_antialias_damping :
        the force as its sample, or through the sensor's low-pass (order 1 or 2, Hz, ζ).
    """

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
    integrator: str = "semi-implicit-euler"   # the desired trajectory's (zoh/Euler plants)
    force_sampling: str = "before-command"    # conventions: see CONVENTIONS
    substeps: int = 1                          # M: controller runs every t_s / M
    plant: str = "zoh"
    # plant input from the exosystem, F = F_c + W_z z: a force the controller does not
    # compensate (a constant one is a constant state of z; see with_constant_force)
    Wz: np.ndarray | None = None
    # first-order force filter y_k = a F̂_k + (1 − a) y_k−1 on the delayed force (a = 1: none;
    # ros2_controllers' ft_sensor.filter_coefficient, libfranka's low-pass by its cutoff)
    force_filter: float = 1.0
    # what the controller reads (params.MEASUREMENTS; docs/models.md): the velocity as the
    # sample ẋ_k (an idealisation), the backward difference of positions, or that difference
    # low-passed; the force as the sample F_e(t_k) or through the sensor's anti-aliasing filter
    velocity_measurement: str = "sample"
    velocity_filter_cutoff: float | None = None
    force_measurement: str = "sample"
    force_antialias_order: int = 2
    force_antialias_cutoff: float | None = None
    force_antialias_damping: float = 0.7071067811865476

    def __post_init__(self) -> None:
        # errors name this object's fields; design.resolve blames them on the configuration
        # key each comes from (AXIS_KEYS there)
        if self.Wz is not None:
            Wz = np.asarray(self.Wz, dtype=float)
            if Wz.shape != (self.Ur.shape[0],) or not np.all(np.isfinite(Wz)):
                raise ParameterError(f"needs one finite weight per reference state "
                                     f"({self.Ur.shape[0]})", parameter="Wz")
            if np.any(self.Ur[Wz != 0] != 0):
                raise ParameterError("may only weight constant states of the reference (the "
                                     "plant's input is held over each sample)", parameter="Wz")
        if isinstance(self.substeps, bool) or int(self.substeps) != self.substeps \
                or self.substeps < 1:
            raise ParameterError("must be a whole number >= 1", parameter="substeps")
        if self.d < 0:
            raise ParameterError("must be >= 0", parameter="d")
        check_conventions({"force_sampling": self.force_sampling, "plant": self.plant,
                           "desired_integrator": self.integrator}, force_delay_samples=self.d,
                          names={"desired_integrator": "integrator"})
        if self.m + self.Hm <= 0:
            raise ParameterError("m + H_m must be > 0", parameter="m")
        if self.Hd <= 0:
            raise ParameterError("must be > 0", parameter="Hd")
        if self.mhat <= 0:
            raise ParameterError("must be > 0", parameter="mhat")
        a = self.force_filter
        if isinstance(a, bool) or not np.isfinite(a) or not 0.0 < a <= 1.0:
            raise ParameterError(f"must be in (0, 1] (1: no filter), got {a!r}",
                                 parameter="force_filter")
        check_measurements(
            velocity_measurement=self.velocity_measurement,
            velocity_filter_cutoff=self.velocity_filter_cutoff,
            force_measurement=self.force_measurement,
            force_antialias_order=self.force_antialias_order,
            force_antialias_cutoff=self.force_antialias_cutoff,
            force_antialias_damping=self.force_antialias_damping, plant=self.plant,
            force_sampling=self.force_sampling)

    @property
    def velocity_states(self) -> int:
        """States the velocity measurement adds: the position at the controller's previous
        instant (differences), and the low-pass's last output (filtered differences)."""
        return {"sample": 0, "backward-difference": 1,
                "filtered-difference": 2}[self.velocity_measurement]

    @property
    def sensor_states(self) -> int:
        """States the force sensor's anti-aliasing filter adds (its order), 0 for a sample."""
        return int(self.force_antialias_order) if self.force_measurement == "antialias" else 0

    @property
    def measurement(self) -> dict[str, object]:
        """The measurement model, as every output names it (``idealised`` among its keys)."""
        return describe(self)

    @property
    def idealised(self) -> list[str]:
        """The measurements read as exact samples (an idealisation every output names)."""
        return idealised(self)

    @property
    def offsets(self) -> dict[str, int]:
        """Where each part of the homogeneous loop state starts: the force history, the force
        filter's output, the previous position and velocity filter, the sensor's states."""
        hist = 5
        filt = hist + self.d
        vel = filt + self.filter_states
        sens = vel + self.velocity_states
        return {"history": hist, "filter": filt, "velocity": vel, "sensor": sens,
                "end": sens + self.sensor_states}

    @property
    def filter_states(self) -> int:
        """1 with a force filter (its output y_k−1 is a state of the loop), else 0."""
        return int(self.force_filter < 1.0)

    @property
    def batch_key(self) -> tuple:
        """What axes batched into one :func:`sample_maps` call must share: d, N, t_s, the
        reference's dimension, the conventions and whether there is a force filter."""
        return (self.d, self.N, self.ts, self.Ur.shape[0], self.integrator, self.force_sampling,
                self.substeps, self.plant, self.filter_states, self.velocity_measurement,
                self.sensor_states)

    @property
    def state_dim(self) -> int:
        """Dimension of the homogeneous loop state [x, ẋ, xd, ẋd, F_c,k−1, d force samples,
        the filter's output y_k−1 where there is a filter, the measurements' states
        (:attr:`offsets`)]."""
        return self.offsets["end"]

    def with_(self, **changes) -> AxisModel:
        return replace(self, **changes)

    def with_constant_force(self, force: float) -> AxisModel:
        """This axis with a constant force on the plant that the controller does not
        compensate (for a robot, the gravity-estimate error along the axis): a constant
        state w = 1 appended to the reference's exosystem, entering the plant with weight
        ``force`` (N). Exact in the fast evaluator (w is held like the input)."""
        q = self.Ur.shape[0]
        Ur = np.zeros((q + 1, q + 1))
        Ur[:q, :q] = self.Ur
        Wz = np.zeros(q) if self.Wz is None else np.asarray(self.Wz, dtype=float)
        return replace(self, Ur=Ur, Vr=np.r_[self.Vr, 0.0], z0=np.r_[self.z0, 1.0],
                       Wz=np.r_[Wz, float(force)])

    def with_disturbance(self, force: float) -> AxisModel:
        """This axis with the constant uncompensated force set to ``force`` (N): the weight
        of the constant state :meth:`with_constant_force` appended, or a new one."""
        if self.Wz is None:
            return self.with_constant_force(force)
        q = self.Ur.shape[0]
        if not (self.z0[q - 1] == 1.0 and not np.any(self.Ur[q - 1]) and not np.any(
                self.Ur[:, q - 1]) and self.Vr[q - 1] == 0.0):
            return self.with_constant_force(force - self.disturbance)
        Wz = np.asarray(self.Wz, dtype=float).copy()
        Wz[-1] = 0.0
        Wz[-1] = float(force) - float(Wz @ self.z0)
        return replace(self, Wz=Wz)

    @property
    def disturbance(self) -> float:
        """The constant force on the plant at t = 0 (W_z z0), N."""
        return 0.0 if self.Wz is None else float(np.asarray(self.Wz) @ self.z0)


# Relative slack for "(1 − α)N is a half-integer": α typed as a decimal (0.35) times N is a
# whole or half number only to a few ulps.
_HALF_RTOL = 1e-9


def snap_alpha(alpha: float, N: int) -> tuple[float, int]:
    """The schedule: N_i = round((1 − α)N), halves rounded up, impedance samples per period.

    Returns (snapped α = (N − N_i)/N, N_i). "Halves rounded up" is the schedule's rule (the
    impedance phase gets the odd sample): N = 7, α = 0.5 gives N_i = 4 and α = 3/7. Python's
    ``round`` (halves to even) is not that rule. Values within a few ulps of a half count as
    the half.

    Parameters
    ----------
    alpha : the duty cycle α ∈ [0, 1].
    N : samples per switching period.

    Returns
    -------
    tuple
        (the snapped α = (N − N_i)/N, N_i).

    Examples
    --------
    >>> from hiac_design import snap_alpha
    >>> snap_alpha(0.5, 7)
    (0.42857142857142855, 4)
    >>> snap_alpha(0.33, 20)
    (0.35, 13)
    """
    a = as_scalar(alpha, name="alpha", low=0.0, high=1.0)
    n_imp = (1.0 - a) * N
    Ni = int(np.floor(n_imp + 0.5 + _HALF_RTOL * max(1.0, n_imp)))
    Ni = min(max(Ni, 0), N)
    return (N - Ni) / N, Ni


def alpha_index(alpha: float, N: int) -> int:
    """j of the snapped α = j/N on the grid 0, 1/N, …, 1: N − N_i of :func:`snap_alpha`.

    Parameters
    ----------
    alpha : the duty cycle α ∈ [0, 1].
    N : samples per switching period.

    Returns
    -------
    int
        The index j of α on the grid j/N.

    Examples
    --------
    >>> alpha_index(0.35, 20)
    7
    """
    return N - snap_alpha(alpha, N)[1]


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

    def law(x, xv, p, pv, x0, impedance: bool):
        """The controller at one evaluation: (F_c, desired acceleration a)."""
        v, acc = control_law(x, xv, p, pv, fhat, x0, impedance=impedance, Hd=g["Hd"],
                             Cd=g["Cd"], Kd=g["Kd"], Kd_ref=g["Kd_ref"], Lp=g["Lp"],
                             Lv=g["Lv"])
        return g["mhat"] * v - fhat, acc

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
                    fc, acc = law(*y, x0_at(tau), impedance)
                    return (y[1], (fc + wz - (g["Cm"] + g["b"]) * y[1] - g["Gm"] * y[0]) / Mt,
                            y[3], acc)

                y = (x, xv, p, pv)
                k1 = f(y, t)
                k2 = f(tuple(a + 0.5 * h * k for a, k in zip(y, k1, strict=True)), t + h / 2)
                k3 = f(tuple(a + 0.5 * h * k for a, k in zip(y, k2, strict=True)), t + h / 2)
                k4 = f(tuple(a + h * k for a, k in zip(y, k3, strict=True)), t + h)
                if s == 0:
                    fc_first = law(x, xv, p, pv, x0_at(t), impedance)[0]
                x, xv, p, pv = (a + h / 6 * (c1 + 2 * c2 + 2 * c3 + c4) for a, c1, c2, c3, c4
                                in zip(y, k1, k2, k3, k4, strict=True))
                # the input held for the next force sample: the law at the end of the step
                fc_last = law(x, xv, p, pv, x0_at(t + h), impedance)[0]
                continue
            xm, w = measured(x, xv, xprev, w)
            fc, acc = law(x, xm, p, pv, x0_at(t), impedance)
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
            if a0.integrator == "semi-implicit-euler":
                pv = pv + h * acc
                p = p + h * pv
            else:
                p, pv = p + h * pv, pv + h * acc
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


# Cheap certificates on Ψ_S^m (m = 2^s >= 256) that decide most verdicts without eigenvalues:
# ρ^m <= ‖Ψ_S^m‖_F, and |tr Ψ_S^m| = |Σ λ^m| <= S ρ^m. A factor of 2 either way keeps the
# certified cells far from the boundary, where rounding in Ψ^m cannot matter.
