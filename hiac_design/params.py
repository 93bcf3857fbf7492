"""Parameter objects of the HIAC method: frozen, validated on construction.

Each class mirrors one section of the TOML configuration (docs/reference/configuration.md)
and names its fields by the configuration keys, so an error message can give the dotted key
(``adaptation.R``) the user has to fix. Matrices are n x n for an n-DOF robot; a scalar is the
1-DOF case. Arrays are stored read-only. Cross-section conditions (matching dimensions,
H_t = H_m + H_d positive definite, δ a multiple of t_s) are checked by ``Config``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import ClassVar

import numpy as np

from ._validate import as_count, as_matrix, as_scalar, as_vector, freeze
from .exceptions import ParameterError, ShapeError

__all__ = ["Adaptation", "Cost", "DutyMapSettings", "Environment", "Exploration",
           "Implementation", "InnerLoop", "LogSettings", "Reference", "Switching", "Target"]


CONTACTS = ("attached", "unilateral")  # how a robot meets the environment (robot runs)


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


class _Section:
    """Mixin: the configuration section a parameter object stands for."""

    section: ClassVar[str] = ""

    def key(self, name: str) -> str:
        return f"{self.section}.{name}" if self.section else name

    def required(self, name: str) -> np.ndarray:
        """A field that an n-DOF configuration may leave out (``None``) until a command uses
        it: its value, or a ParameterError naming the key for the command that needs it."""
        v = getattr(self, name)
        if v is None:
            raise ParameterError(
                "must be given: this command uses it and the embedded default is 1-DOF (it "
                "has no n-DOF meaning); give an n-row matrix", parameter=self.key(name))
        return v

    def to_dict(self) -> dict[str, object]:
        """The section as plain Python values (matrices as nested lists), TOML-ready."""
        out: dict[str, object] = {}
        for f in fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            if isinstance(v, _Section):
                out[f.name] = v.to_dict()
            elif isinstance(v, np.ndarray):
                # A 1 x 1 matrix is written as the scalar it came from (1-DOF).
                out[f.name] = float(v[0, 0]) if v.shape == (1, 1) else v.tolist()
            elif v is not None:
                out[f.name] = v
        return out


@dataclass(frozen=True, eq=False)
class Environment(_Section):
    """Mass–spring–damper environment (6): H_m ẍ + C_m ẋ + G_m x = −F_e.

    Parameters
    ----------
    inertia : H_m, symmetric positive semidefinite (an axis may be massless, as in (64)).
    damping : C_m, n x n.
    stiffness : G_m, n x n (a configuration asks both to be passive: see ``Config``).
    contact : how a robot in the loop meets it: "attached" (bilateral, from the start: the
        linear models' case; the default, ``None``) or "unilateral" (it pushes, never pulls;
        robot runs only).
    """

    section: ClassVar[str] = "environment"
    inertia: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    contact: str | None = None

    def __post_init__(self) -> None:
        H = as_matrix(self.inertia, name=self.key("inertia"), definite="psd")
        n = H.shape[0]
        _set(self, "inertia", H)
        for name in ("damping", "stiffness"):  # any matrix: the algebra holds for every one
            _set(self, name, as_matrix(getattr(self, name), name=self.key(name), shape=(n, n)))
        if self.contact is not None and self.contact not in CONTACTS:
            raise ParameterError(f"must be one of {', '.join(CONTACTS)}, got {self.contact!r}",
                                 parameter=self.key("contact"))

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.inertia.shape[0]

    def with_stiffness(self, stiffness: object) -> Environment:
        """The same environment with another stiffness G_m."""
        return Environment(self.inertia, self.damping, stiffness, self.contact)


@dataclass(frozen=True, eq=False)
class Exploration(_Section):
    """Exploration signal v_j(t) = Σ_i amplitudes[j, i] sin(frequencies[j, i] t) of Algorithm 1.

    A 1-D list is one input channel (1-DOF).
    """

    section: ClassVar[str] = "adaptation.exploration"
    amplitudes: np.ndarray
    frequencies: np.ndarray

    def __post_init__(self) -> None:
        # A 1-D list is one input channel: make it a 1 x q row.
        amps = [self.amplitudes] if np.ndim(self.amplitudes) == 1 else self.amplitudes
        freqs = [self.frequencies] if np.ndim(self.frequencies) == 1 else self.frequencies
        a = as_matrix(amps, name=self.key("amplitudes"))
        w = as_matrix(freqs, name=self.key("frequencies"), shape=a.shape)
        if np.any(w <= 0):
            raise ParameterError("must be strictly positive (rad/s)",
                                 parameter=self.key("frequencies"))
        _set(self, "amplitudes", a)
        _set(self, "frequencies", w)

    def to_dict(self) -> dict[str, object]:
        squeeze = self.amplitudes.shape[0] == 1
        return {
            "amplitudes": (self.amplitudes[0] if squeeze else self.amplitudes).tolist(),
            "frequencies": (self.frequencies[0] if squeeze else self.frequencies).tolist(),
        }


@dataclass(frozen=True, eq=False)
class Adaptation(_Section):
    """Stage-1 weights and reference generator, (13)–(24), and Algorithm 1's settings.

    Parameters
    ----------
    virtual_inertia : H_d of (18), symmetric positive definite.
    Q1, Q2 : weights of (23), symmetric positive semidefinite.
    R : weight of F_ev in (23), symmetric positive definite.
    U, V : the reference generator (21), ż = U z, x0 = V z; U is p x p, V is n x p with VᵀV
        invertible (needed by K'_d = K3 (VᵀV)⁻¹Vᵀ of (27)). ``V = None``: not given (an
        n-DOF configuration); the commands of stage 1 then refuse (:meth:`required`).
    K0 : initial stabilising gain of Algorithm 1, n x m with m = 2n + p.
    Y0 : initial Y (a scalar means Y0·I).
    threshold : ε of Algorithm 1.
    transition_time : T_s of (17).
    interval : t_j − t_(j−1) of (13).
    intervals : l, the number of intervals of (13).
    exploration : the exploration signal v.
    z0 : z(0) of (21) during the adaptation experiment (default 1 in every component).
    """

    section: ClassVar[str] = "adaptation"
    virtual_inertia: np.ndarray
    Q1: np.ndarray
    Q2: np.ndarray
    R: np.ndarray
    U: np.ndarray
    V: np.ndarray | None
    K0: np.ndarray | None = None
    Y0: np.ndarray | float = 10.0
    threshold: float = 1e-3
    transition_time: float = 2.0
    interval: float = 0.01
    intervals: int = 200
    exploration: Exploration | None = None
    z0: np.ndarray | float | None = None

    def __post_init__(self) -> None:
        k = self.key
        Hd = as_matrix(self.virtual_inertia, name=k("virtual_inertia"), definite="pd")
        n = Hd.shape[0]
        _set(self, "virtual_inertia", Hd)
        _set(self, "Q1", as_matrix(self.Q1, name=k("Q1"), shape=(n, n), definite="psd"))
        _set(self, "Q2", as_matrix(self.Q2, name=k("Q2"), shape=(n, n), definite="psd"))
        _set(self, "R", as_matrix(self.R, name=k("R"), shape=(n, n), definite="pd"))
        if not (np.any(self.Q1) or np.any(self.Q2)):
            # Q = 0 in (24): the optimal target is K = 0 (no impedance at all) and Algorithm
            # 1's Y_k are not positive definite. One rule, stated once, here.
            raise ParameterError("and Q1 are both zero: the cost (24) then weighs nothing, "
                                 "the optimal target is K = 0; give a positive weight",
                                 parameter=k("Q2"))
        U = as_matrix(self.U, name=k("U"), square=True)
        p = U.shape[0]
        _set(self, "U", U)
        V = None if self.V is None else as_matrix(self.V, name=k("V"), shape=(n, p))
        if V is not None and np.linalg.matrix_rank(V) < p:  # VᵀV invertible ⇔ rank V = p
            raise ParameterError(
                f"VᵀV must be invertible for K'_d = K3 (VᵀV)⁻¹Vᵀ of (27), but V ({n}x{p}) has "
                f"rank {np.linalg.matrix_rank(V)} < p = {p}; use a reference generator with "
                "p <= n independent columns", parameter=k("V"))
        _set(self, "V", V)
        m = 2 * n + p
        if self.K0 is not None:
            _set(self, "K0", as_matrix(self.K0, name=k("K0"), shape=(n, m)))
        Y0 = self.Y0 if isinstance(self.Y0, bool | str | dict) else np.asarray(self.Y0,
                                                                              dtype=object)
        if np.ndim(Y0) == 0:
            _set(self, "Y0", as_scalar(self.Y0, name=k("Y0")) * np.eye(m))
            _set(self, "Y0", freeze(self.Y0))
        else:
            _set(self, "Y0", as_matrix(self.Y0, name=k("Y0"), shape=(m, m), symmetric=True))
        _set(self, "threshold",
             as_scalar(self.threshold, name=k("threshold"), low=0.0, low_open=True))
        _set(self, "transition_time",
             as_scalar(self.transition_time, name=k("transition_time"), low=0.0,
                       low_open=True))
        _set(self, "interval",
             as_scalar(self.interval, name=k("interval"), low=0.0, low_open=True))
        _set(self, "intervals", as_count(self.intervals, name=k("intervals"), low=1))
        # z(0) of (21) during the adaptation experiment: z ≡ 0 would leave the z-directions
        # unexcited and the rank condition (14) unmet, so the default is z(0) = 1.
        if self.z0 is None:
            z0 = freeze(np.ones(p))
        elif np.ndim(self.z0) == 0:
            z0 = freeze(np.full(p, as_scalar(self.z0, name=k("z0"))))
        else:
            z0 = as_vector(self.z0, name=k("z0"), size=p)
        _set(self, "z0", z0)
        if self.exploration is not None and not isinstance(self.exploration, Exploration):
            raise ParameterError("must be an Exploration", parameter=k("exploration"))
        if self.exploration is not None and self.exploration.amplitudes.shape[0] != n:
            raise ShapeError(
                f"has {self.exploration.amplitudes.shape[0]} channel(s) but the input F_ev has "
                f"n = {n}; give one row of amplitudes per input", parameter=k("exploration"))

    @property
    def n(self) -> int:
        return self.virtual_inertia.shape[0]

    @property
    def p(self) -> int:
        """Dimension of the reference generator state z (21)."""
        return self.U.shape[0]

    @property
    def m(self) -> int:
        """Dimension of ξ = [ẋ, x, z]: m = 2n + p."""
        return 2 * self.n + self.p

    def to_dict(self) -> dict[str, object]:
        out = super().to_dict()
        Y0 = np.asarray(self.Y0)
        if np.allclose(Y0, Y0[0, 0] * np.eye(Y0.shape[0])):
            out["Y0"] = float(Y0[0, 0])
        return out


@dataclass(frozen=True, eq=False)
class Target(_Section):
    """Second-order target impedance (27): F_e = H_d ẍ + C_d ẋ + K_d x − K'_d x0."""

    section: ClassVar[str] = "target"
    inertia: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    reference_stiffness: np.ndarray

    def __post_init__(self) -> None:
        H = as_matrix(self.inertia, name=self.key("inertia"), definite="pd")
        n = H.shape[0]
        _set(self, "inertia", H)
        for name in ("damping", "stiffness", "reference_stiffness"):
            _set(self, name, as_matrix(getattr(self, name), name=self.key(name), shape=(n, n)))

    @property
    def n(self) -> int:
        return self.inertia.shape[0]


@dataclass(frozen=True, eq=False)
class InnerLoop(_Section):
    """Admittance inner-loop gains L_p, L_v of (33), symmetric positive definite."""

    section: ClassVar[str] = "inner_loop"
    Lp: np.ndarray
    Lv: np.ndarray

    def __post_init__(self) -> None:
        Lp = as_matrix(self.Lp, name=self.key("Lp"), definite="pd")
        n = Lp.shape[0]
        _set(self, "Lp", Lp)
        _set(self, "Lv", as_matrix(self.Lv, name=self.key("Lv"), shape=(n, n), definite="pd"))

    @property
    def n(self) -> int:
        return self.Lp.shape[0]


@dataclass(frozen=True, eq=False)
class Switching(_Section):
    """Switching period δ and duty cycle α of (35); α may be ``"optimal"`` (from the map)."""

    section: ClassVar[str] = "switching"
    period: float = 0.02
    duty_cycle: float | str = 0.5

    def __post_init__(self) -> None:
        _set(self, "period",
             as_scalar(self.period, name=self.key("period"), low=0.0, low_open=True))
        if isinstance(self.duty_cycle, str):
            if self.duty_cycle != "optimal":
                raise ParameterError(
                    f"must be a number in [0, 1] or \"optimal\", got {self.duty_cycle!r}",
                    parameter=self.key("duty_cycle"))
        else:
            _set(self, "duty_cycle",
                 as_scalar(self.duty_cycle, name=self.key("duty_cycle"), low=0.0, high=1.0))


INTEGRATORS = ("semi-implicit-euler", "explicit-euler")
# Implementation conventions (docs/models.md), the first value of each the default.
FORCE_SAMPLING = ("before-command", "after-command")
PLANTS = ("zoh", "semi-implicit-euler", "rk4")


@dataclass(frozen=True, eq=False)
class Implementation(_Section):
    """The sampled-data implementation model (docs/models.md), per axis."""

    section: ClassVar[str] = "implementation"
    sample_time: float = 1e-3
    force_delay_samples: int = 6
    robot_inertia: float = 1.0
    inertia_estimate: float = 0.95
    viscous_friction: float = 0.4
    coulomb_friction: float = 0.1
    force_noise_std: float = 0.1
    desired_integrator: str = "semi-implicit-euler"
    x_init: float = 0.0
    plant: str = "zoh"
    force_sampling: str = "before-command"
    controller_substeps: int = 1
    disturbance_force: float = 0.0   # N on the axis, not compensated (a robot's gravity error)
    # the force filter y_k = a F_k + (1 − a) y_k−1: its coefficient a, or its cutoff in Hz
    force_filter: float | None = None
    force_filter_cutoff: float | None = None

    def __post_init__(self) -> None:
        k = self.key
        if self.force_filter is not None and self.force_filter_cutoff is not None:
            raise ParameterError("give force_filter (the coefficient a) or force_filter_cutoff "
                                 "(Hz), not both", parameter=k("force_filter_cutoff"))
        if self.force_filter is not None:
            _set(self, "force_filter", as_scalar(self.force_filter, name=k("force_filter"),
                                                 low=0.0, low_open=True, high=1.0))
        if self.force_filter_cutoff is not None:
            _set(self, "force_filter_cutoff", as_scalar(
                self.force_filter_cutoff, name=k("force_filter_cutoff"), low=0.0, low_open=True))
        _set(self, "disturbance_force", as_scalar(self.disturbance_force,
                                                  name=k("disturbance_force")))
        _set(self, "sample_time",
             as_scalar(self.sample_time, name=k("sample_time"), low=0.0, low_open=True))
        _set(self, "force_delay_samples",
             as_count(self.force_delay_samples, name=k("force_delay_samples"), low=0))
        _set(self, "robot_inertia",
             as_scalar(self.robot_inertia, name=k("robot_inertia"), low=0.0, low_open=True))
        _set(self, "inertia_estimate",
             as_scalar(self.inertia_estimate, name=k("inertia_estimate"), low=0.0,
                       low_open=True))
        # b: any sign (a redundant robot's friction projected on one axis; docs/models.md 4)
        _set(self, "viscous_friction", as_scalar(self.viscous_friction, name=k("viscous_friction")))
        for name in ("coulomb_friction", "force_noise_std"):
            _set(self, name, as_scalar(getattr(self, name), name=k(name), low=0.0))
        if self.desired_integrator not in INTEGRATORS:
            raise ParameterError(
                f"must be one of {', '.join(INTEGRATORS)}; got {self.desired_integrator!r}",
                parameter=k("desired_integrator"))
        _set(self, "x_init", as_scalar(self.x_init, name=k("x_init")))
        for name, allowed in (("plant", PLANTS), ("force_sampling", FORCE_SAMPLING)):
            if getattr(self, name) not in allowed:
                raise ParameterError(f"must be one of {', '.join(allowed)}; got "
                                     f"{getattr(self, name)!r}", parameter=k(name))
        _set(self, "controller_substeps",
             as_count(self.controller_substeps, name=k("controller_substeps"), low=1))
        if self.force_sampling == "after-command" and self.force_delay_samples == 0:
            raise ParameterError(
                '= "after-command" needs force_delay_samples >= 1: with no delay the force '
                "sampled after the command is an input of that same command (an algebraic "
                'loop); use "before-command" or a delay', parameter=k("force_sampling"))

    @property
    def filter_coefficient(self) -> float:
        """The force filter's a: ``force_filter``, or t_s / (t_s + 1/(2π f_c)) from
        ``force_filter_cutoff`` (libfranka's first-order low-pass); 1 (no filter) by default."""
        if self.force_filter_cutoff is not None:
            ts = self.sample_time
            return ts / (ts + 1.0 / (2.0 * np.pi * self.force_filter_cutoff))
        return 1.0 if self.force_filter is None else float(self.force_filter)

    @property
    def conventions(self) -> dict[str, object]:
        """The conventions every implementation-model number depends on (echoed in outputs)."""
        return {"force_sampling": self.force_sampling,
                "controller_substeps": self.controller_substeps, "plant": self.plant,
                "desired_integrator": self.desired_integrator,
                "force_filter": self.filter_coefficient}


@dataclass(frozen=True, eq=False)
class Reference(_Section):
    """Stage-2 reference x0(t) = V z(t), ż = U z, z(0) = z0 (an exosystem, like (21)).

    ``V = None``: not given (an n-DOF configuration); stage 2 then refuses
    (:meth:`required`), stage 1 does not need it.
    """

    section: ClassVar[str] = "reference"
    U: np.ndarray = field(default_factory=lambda: np.array(
        [[0.0, 0.0, 0.0], [0.0, 0.0, 8.0], [0.0, -8.0, 0.0]]))
    V: np.ndarray | None = field(default_factory=lambda: np.array([[1.0, 1.0, 0.0]]))
    z0: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        U = as_matrix(self.U, name=self.key("U"), square=True)
        q = U.shape[0]
        _set(self, "U", U)
        if self.V is not None:
            _set(self, "V", as_matrix(self.V, name=self.key("V"), shape=(None, q)))
        _set(self, "z0", as_vector(self.z0, name=self.key("z0"), size=q))

    @property
    def n(self) -> int | None:
        """The number of axes V maps to (None when V is not given)."""
        return None if self.V is None else self.V.shape[0]


@dataclass(frozen=True, eq=False)
class Cost(_Section):
    """Horizon t_f − t_u of the implementation cost (60)."""

    section: ClassVar[str] = "cost"
    horizon: float = 2.0

    def __post_init__(self) -> None:
        _set(self, "horizon",
             as_scalar(self.horizon, name=self.key("horizon"), low=0.0, low_open=True))


@dataclass(frozen=True, eq=False)
class DutyMapSettings(_Section):
    """Grid of desired stiffness k_d* for the duty-cycle map (Section 3.5)."""

    section: ClassVar[str] = "duty_map"
    start: float = 10.0
    stop: float = 170.0
    points: int = 161

    def __post_init__(self) -> None:
        k = "duty_map.desired_stiffness"
        _set(self, "start", as_scalar(self.start, name=f"{k}.start", low=0.0, low_open=True))
        _set(self, "stop", as_scalar(self.stop, name=f"{k}.stop", low=self.start))
        _set(self, "points", as_count(self.points, name=f"{k}.points", low=1))

    @property
    def desired_stiffness(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.points)

    def to_dict(self) -> dict[str, object]:
        return {"desired_stiffness": {"start": self.start, "stop": self.stop,
                                      "points": self.points}}


@dataclass(frozen=True, eq=False)
class LogSettings(_Section):
    """``[log]``: the topics of a ROS 2 bag that ``--samples`` reads (docs/logs.md).

    ``joint_states`` (sensor_msgs/JointState: x, ẋ on the task axis by the robot's forward
    kinematics and Jacobian), ``wrench`` (geometry_msgs/WrenchStamped: the force on the task
    axis) and ``command`` (stage 1's input u: a geometry_msgs/WrenchStamped task wrench, or
    joint efforts as std_msgs/Float64MultiArray or a JointState's effort, mapped through
    J⁻ᵀ); without ``command``, u comes from the wrench by (18), u = F_e − H_d ẍ.
    """

    section: ClassVar[str] = "log"
    joint_states: str = "/joint_states"
    wrench: str | None = None
    command: str | None = None

    def __post_init__(self) -> None:
        for name in ("joint_states", "wrench", "command"):
            v = getattr(self, name)
            if v is None:
                continue
            if not isinstance(v, str) or not v.startswith("/") or any(c.isspace() for c in v):
                raise ParameterError(f"must be a ROS 2 topic name such as \"/joint_states\", "
                                     f"got {v!r}", parameter=self.key(name))
        if self.wrench is None and self.command is None:
            raise ParameterError("give the command topic (stage 1's u) or the wrench topic "
                                 "(u by (18))", parameter=self.key("command"))
