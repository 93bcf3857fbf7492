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

import operator
from dataclasses import dataclass, fields, replace

import numpy as np

from ..._validate import as_scalar
from ...controllers import controller_of
from ...exceptions import ParameterError
from ...measurements import check_measurements, describe, idealised
from ...params import DOWNSTREAM, check_conventions

__all__ = []



@dataclass(frozen=True)
class AxisModel:
    """One axis of the implementation model (docs/models.md): every number it needs.

    Built from a configuration by :func:`hiac_design.design.resolve` (or directly, in a
    notebook); every engine of stage 2 takes these, never a configuration.

    Parameters
    ----------
    robot_inertia : m, the robot's inertia along the axis (kg).
    inertia_estimate : m̂, the controller's estimate of it.
    viscous_friction : b, the viscous friction (N s/m).
    Hm, Cm, Gm : the environment (6): H_m, C_m, G_m.
    Hd, Cd, Kd : the target impedance (27): H_d, C_d, K_d.
    Kd_ref : K'_d of (27).
    Lp, Lv : the inner loop's gains (33).
    sample_time : t_s (s).
    force_delay_samples : d, the force's delay in samples.
    N : samples per switching period, δ / t_s.
    Ur : U_r of the stage-2 reference ż = U_r z.
    Vr : this axis' row of V_r (x0 = V_r z).
    z0 : z(0) of the reference.
    x_init : the axis' initial position (m).
    desired_integrator : the desired trajectory's integrator (zoh and Euler plants):
        "semi-implicit-euler" or "explicit-euler".
    force_sampling : "before-command" or "after-command" (params.CONVENTIONS).
    controller_substeps : M: the controller runs every t_s / M.
    plant : "zoh", "semi-implicit-euler" or "rk4".
    Wz : weights of a force the controller does not compensate, F = F_c + W_z z, on constant states
        of z (None: none).
    force_filter : the coefficient a of the force filter y_k = a F̂_k + (1 − a) y_(k−1) (1: none).
    velocity_measurement, velocity_filter_cutoff : the velocity the controller reads
        (:mod:`hiac_design.measurements`): the sample, the backward difference, or that
        through a first-order low-pass of this cutoff (Hz).
    force_measurement, force_antialias_order, force_antialias_cutoff, force_antialias_damping :
        the force as its sample, or through the sensor's low-pass (order 1 or 2, Hz, ζ).
    controller : the controller that runs: "hiac", "ros2-admittance" (ros2_controllers'
        admittance rule as written, :func:`hiac_design.controllers.ros2_admittance_law`) or
        "cartesian-impedance" (:func:`hiac_design.controllers.cartesian_impedance_law`): a
        kind of the registry :data:`hiac_design.controllers.CONTROLLERS`.
    downstream : the joint loop after the admittance rule: "pd" or "inverse-dynamics".
    joint_damping : the rule's ``admittance.joint_damping`` (1/s).
    pinv_factor : the gain along the axis of the rule's damped pseudo-inverse, in (0, 1].
    """

    robot_inertia: float       # m
    inertia_estimate: float    # m̂
    viscous_friction: float    # b
    Hm: float
    Cm: float
    Gm: float
    Hd: float
    Cd: float
    Kd: float
    Kd_ref: float     # K'_d
    Lp: float
    Lv: float
    sample_time: float         # t_s
    force_delay_samples: int   # d
    N: int            # samples per switching period
    Ur: np.ndarray
    Vr: np.ndarray    # this axis' row of V_r
    z0: np.ndarray
    x_init: float = 0.0
    desired_integrator: str = "semi-implicit-euler"   # the desired trajectory's (zoh/Euler)
    force_sampling: str = "before-command"    # conventions: see CONVENTIONS
    controller_substeps: int = 1               # M: controller runs every t_s / M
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
    # the controller that runs (hiac_design.controllers): the paper's HIAC, or
    # ros2_controllers' admittance rule as written (its joint loop downstream, the joints'
    # damping, the damped pseudo-inverse's gain along the axis), or Franka's Cartesian
    # impedance example
    controller: str = "hiac"
    downstream: str = "pd"
    joint_damping: float = 0.0
    pinv_factor: float = 1.0

    def __post_init__(self) -> None:
        # errors name this object's fields: those of [implementation] are its keys, so a
        # design names the key by its section (Design.axes)
        for check in _CHECKS:
            getattr(self, check)()
        self._check_controller()

    def _check_reference(self) -> None:
        if self.Wz is not None:
            Wz = np.asarray(self.Wz, dtype=float)
            if Wz.shape != (self.Ur.shape[0],) or not np.all(np.isfinite(Wz)):
                raise ParameterError(f"needs one finite weight per reference state "
                                     f"({self.Ur.shape[0]})", parameter="Wz")
            if np.any(self.Ur[Wz != 0] != 0):
                raise ParameterError("may only weight constant states of the reference (the "
                                     "plant's input is held over each sample)", parameter="Wz")

    def _check_substeps(self) -> None:
        M = self.controller_substeps
        if isinstance(M, bool) or int(M) != M or M < 1:
            raise ParameterError("must be a whole number >= 1", parameter="controller_substeps")
        if M > MAX_SUBSTEPS:  # the maps are built substep by substep, in Python
            raise ParameterError(f"= {M} controller runs per sample is more than "
                                 f"{MAX_SUBSTEPS}: a controller that fast is a shorter "
                                 "sample_time", parameter="controller_substeps")

    def _check_conventions(self) -> None:
        if self.d < 0:
            raise ParameterError("must be >= 0", parameter="force_delay_samples")
        check_conventions({"force_sampling": self.force_sampling, "plant": self.plant,
                           "desired_integrator": self.integrator}, force_delay_samples=self.d)

    def _check_filter(self) -> None:
        a = self.force_filter
        if isinstance(a, bool) or not np.isfinite(a) or not 0.0 < a <= 1.0:
            raise ParameterError(f"must be in (0, 1] (1: no filter), got {a!r}",
                                 parameter="force_filter")

    def _check_measurement(self) -> None:
        check_measurements(
            velocity_measurement=self.velocity_measurement,
            velocity_filter_cutoff=self.velocity_filter_cutoff,
            force_measurement=self.force_measurement,
            force_antialias_order=self.force_antialias_order,
            force_antialias_cutoff=self.force_antialias_cutoff,
            force_antialias_damping=self.force_antialias_damping, plant=self.plant,
            force_sampling=self.force_sampling)

    def _check_scalars(self) -> None:
        """The inertias' and the target inertia's signs."""
        if self.m + self.Hm <= 0:
            raise ParameterError("m + H_m must be > 0", parameter="robot_inertia")
        if self.Hd <= 0:
            raise ParameterError("must be > 0", parameter="Hd")
        if self.mhat <= 0:
            raise ParameterError("must be > 0", parameter="inertia_estimate")

    def _check_controller(self) -> None:
        ctrl = controller_of(self.controller)
        if self.downstream not in DOWNSTREAM:
            raise ParameterError(f"must be one of {', '.join(DOWNSTREAM)}, got "
                                 f"{self.downstream!r}", parameter="downstream")
        ctrl.check_axis(self)  # the conventions its loop is modelled with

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
                self.sensor_states, self.controller, self.downstream)

    @property
    def state_dim(self) -> int:
        """Dimension of the homogeneous loop state [x, ẋ, xd, ẋd, F_c,k−1, d force samples,
        the filter's output y_k−1 where there is a filter, the measurements' states
        (:attr:`offsets`)]."""
        return self.offsets["end"]

    def with_(self, **changes) -> AxisModel:
        """This axis with ``changes`` (fields), checked as a new one is: every check that
        reads a changed field (:data:`_CHECKS`) and the controller's, not the others, whose
        answers stay (the box's and the design's inner loops make ~10^5 of these)."""
        if not changes.keys() <= _FIELDS:
            return replace(self, **changes)  # its TypeError names the unknown field
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__, **changes)
        for check, reads in _CHECKS.items():
            if not reads.isdisjoint(changes):
                getattr(new, check)()
        new._check_controller()
        return new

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


# The equations' symbols of the fields named as [implementation]'s keys, in one table: each
# is a read-only property of AxisModel (``axis.m`` is ``axis.robot_inertia``), never a field of
# its own, so a quantity has one value and one key (docs/models.md names both).
SYMBOLS = {"m": "robot_inertia", "mhat": "inertia_estimate", "b": "viscous_friction",
           "ts": "sample_time", "d": "force_delay_samples", "substeps": "controller_substeps",
           "integrator": "desired_integrator"}
for _symbol, _field in SYMBOLS.items():
    setattr(AxisModel, _symbol, property(operator.attrgetter(_field),
                                         doc=f"{_symbol}: :attr:`{_field}` (:data:`SYMBOLS`)."))
del _symbol, _field

# controller runs per sample above which the per-sample maps (built one run at a time) would
# take minutes: a controller that fast is a shorter sample time
MAX_SUBSTEPS = 10_000
# AxisModel's checks, in the order a new one runs them (then the controller's, which reads
# what its kind needs), each with the fields it reads: AxisModel.with_ re-runs those that read
# a changed field; a field no check reads (the gains, G_m, N, the reference's V_r, z0) needs
# only the controller's
_CHECKS = {
    "_check_reference": frozenset({"Wz", "Ur"}),
    "_check_substeps": frozenset({"controller_substeps"}),
    "_check_conventions": frozenset({"force_delay_samples", "force_sampling", "plant",
                                     "desired_integrator"}),
    "_check_scalars": frozenset({"robot_inertia", "Hm", "Hd", "inertia_estimate"}),
    "_check_filter": frozenset({"force_filter"}),
    "_check_measurement": frozenset({"velocity_measurement", "velocity_filter_cutoff",
                                     "force_measurement", "force_antialias_order",
                                     "force_antialias_cutoff", "force_antialias_damping",
                                     "plant", "force_sampling"}),
}
_FIELDS = frozenset(f.name for f in fields(AxisModel))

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
