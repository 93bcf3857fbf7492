"""The configuration's own sections: the switching, the implementation model's settings per
axis, the cost's horizon, the duty-cycle map's grid, a bag's topics.

No engine takes these: :func:`hiac_design.design.resolve` translates them into what the
engines take (the per-axis models, the grids). Errors name the dotted key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .._validate import as_count, as_scalar, as_vector
from ..compute import Compute
from ..exceptions import ParameterError
from ..measurements import MEASUREMENT_KEYS, check_measurements, describe
from ..params import CONVENTIONS, check_conventions
from .schema import Section

__all__ = ["ComputeSettings"]

# the [implementation] keys a per-axis implementation model takes, under the same names
AXIS_KEYS = ("sample_time", "force_delay_samples", "robot_inertia", "inertia_estimate",
             "viscous_friction", "desired_integrator", "x_init", "plant", "force_sampling",
             "controller_substeps", *MEASUREMENT_KEYS)


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)  # a frozen dataclass normalising its own fields


@dataclass(frozen=True, eq=False)
class Switching(Section):
    """Switching period δ and duty cycle α of (35); α may be ``"optimal"`` (from the map).

    Parameters
    ----------
    period : the switching period δ (s).
    duty_cycle : α ∈ [0, 1], or "optimal" (α* of the duty-cycle map).
    """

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


@dataclass(frozen=True, eq=False)
class Implementation(Section):
    """The sampled-data implementation model (docs/models.md), per axis.

    Parameters
    ----------
    sample_time : t_s (s).
    force_delay_samples : d, the force's delay in samples.
    robot_inertia : m along the axis (kg).
    inertia_estimate : m̂, the controller's estimate of it.
    viscous_friction : b (N s/m), any sign (a redundant robot's friction projected on one axis).
    coulomb_friction : f_c (N), the nonlinear loop's only.
    force_noise_std : σ_F (N), the nonlinear loop's only.
    desired_integrator : "semi-implicit-euler" or "explicit-euler".
    x_init : the initial position (m).
    plant : "zoh", "semi-implicit-euler" or "rk4".
    force_sampling : "before-command" or "after-command".
    controller_substeps : M: the controller runs every t_s / M.
    disturbance_force : a force on the axis the controller does not compensate (N; a robot's gravity
        error).
    force_filter : the force filter's coefficient a ∈ (0, 1] (None: no filter).
    force_filter_cutoff : or its cutoff (Hz), as libfranka's first-order low-pass.
    velocity_measurement : what the controller reads as the velocity: "sample" (ẋ_k exact, an
        idealisation), "backward-difference" ((x_k − x_k−1)/t_s, Franka's dq) or
        "filtered-difference" (that through a first-order low-pass).
    velocity_filter_cutoff : the low-pass's cutoff (Hz), "filtered-difference" only.
    force_measurement : "sample" (F_e(t_k) exact, an idealisation) or "antialias" (the sensor's
        own low-pass before the sampler).
    force_antialias_order : 1 or 2.
    force_antialias_cutoff : the sensor's cutoff (Hz).
    force_antialias_damping : ζ of a second-order sensor.
    """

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
    # what the controller reads (docs/models.md, measurements): "sample" is an idealisation
    velocity_measurement: str = "sample"
    velocity_filter_cutoff: float | None = None
    force_measurement: str = "sample"
    force_antialias_order: int = 2
    force_antialias_cutoff: float | None = None
    force_antialias_damping: float = 0.7071067811865476

    def __post_init__(self) -> None:
        k = self.key
        _set(self, "sample_time",
             as_scalar(self.sample_time, name=k("sample_time"), low=0.0, low_open=True))
        for name in ("velocity_filter_cutoff", "force_antialias_cutoff"):
            if getattr(self, name) is not None:
                _set(self, name, as_scalar(getattr(self, name), name=k(name), low=0.0,
                                           low_open=True))
        _set(self, "force_antialias_damping", as_scalar(
            self.force_antialias_damping, name=k("force_antialias_damping"), low=0.0,
            low_open=True))
        check_measurements(**{m: getattr(self, m) for m in MEASUREMENT_KEYS},
                           plant=self.plant, force_sampling=self.force_sampling,
                           names={m: k(m) for m in (*MEASUREMENT_KEYS, "force_sampling")})
        if self.force_filter is not None and self.force_filter_cutoff is not None:
            raise ParameterError("give force_filter (the coefficient a) or force_filter_cutoff "
                                 "(Hz), not both", parameter=k("force_filter_cutoff"))
        if self.force_filter is not None:
            _set(self, "force_filter", as_scalar(self.force_filter, name=k("force_filter"),
                                                 low=0.0, low_open=True, high=1.0))
        # the digital filters run at the sample rate (the analogue anti-alias filter may lie
        # anywhere): the velocity low-pass below Nyquist; the force filter as libfranka's,
        # which filters below kMaxCutoffFrequency = 1000 Hz at its 1 kHz rate and not at all
        # from there on (franka/lowpass_filter.h): below 1/t_s
        ts = self.sample_time
        for name, limit, what in (
                ("velocity_filter_cutoff", 0.5 / ts, "the Nyquist frequency"),
                ("force_filter_cutoff", 1.0 / ts, "libfranka's kMaxCutoffFrequency (1000 Hz "
                 "at its 1 kHz rate; 1/t_s here), from which it applies no filter")):
            if getattr(self, name) is not None:
                _set(self, name, as_scalar(getattr(self, name), name=k(name), low=0.0,
                                           low_open=True))
                if getattr(self, name) >= limit:
                    raise ParameterError(
                        f"{getattr(self, name):g} Hz is at or above {what}: {limit:g} Hz at "
                        f"sample_time = {ts:g} s; give a cutoff below it (or leave the key out "
                        "for no filter)", parameter=k(name))
        _set(self, "disturbance_force", as_scalar(self.disturbance_force,
                                                  name=k("disturbance_force")))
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
        _set(self, "x_init", as_scalar(self.x_init, name=k("x_init")))
        _set(self, "controller_substeps",
             as_count(self.controller_substeps, name=k("controller_substeps"), low=1))
        check_conventions(
            {"force_sampling": self.force_sampling, "plant": self.plant,
             "desired_integrator": self.desired_integrator},
            force_delay_samples=self.force_delay_samples,
            names={c: k(c) for c in CONVENTIONS})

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
                "force_filter": self.filter_coefficient, **self.measurement}

    @property
    def measurement(self) -> dict[str, object]:
        """The measurement model (:func:`hiac_design.measurements.describe`)."""
        return describe(self)

    @property
    def axis_arguments(self) -> dict[str, object]:
        """The keys a per-axis implementation model takes, by their own names (the model's
        fields are these keys); ``force_filter`` is the coefficient a, from
        ``force_filter_cutoff`` where that is given. The nonlinear loop's ``coulomb_friction``
        and ``force_noise_std`` and the ``disturbance_force`` (a state of the reference)
        reach their engines under their own names too."""
        out = {k: getattr(self, k) for k in AXIS_KEYS}
        out["force_filter"] = self.filter_coefficient
        return out


@dataclass(frozen=True, eq=False)
class Cost(Section):
    """Horizon t_f − t_u of the implementation cost (60).

    Parameters
    ----------
    horizon : t_f − t_u of (60), s.
    """

    section: ClassVar[str] = "cost"
    horizon: float = 2.0

    def __post_init__(self) -> None:
        _set(self, "horizon",
             as_scalar(self.horizon, name=self.key("horizon"), low=0.0, low_open=True))


@dataclass(frozen=True, eq=False)
class DutyMapSettings(Section):
    """Grid of desired stiffness k_d* for the duty-cycle map (Section 3.5).

    Parameters
    ----------
    start, stop : the range of k_d* (N/m).
    points : the number of grid points.
    """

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


MAX_CANDIDATES = 1 << 14  # Sobol points of one design: about 80 min of the default's judge


def check_candidates(n: int, *, parameter: str) -> int:
    """A design's sample size: a whole number in [1, :data:`MAX_CANDIDATES`], refused by
    ``parameter`` (the key or the flag) before any candidate is judged."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"must be a whole number >= 1, got {n!r}", parameter=parameter)
    if n > MAX_CANDIDATES:
        raise ParameterError(f"= {n} candidates is more than the search needs; give at most "
                             f"{MAX_CANDIDATES}", parameter=parameter)
    return n


@dataclass(frozen=True, eq=False)
class DesignSettings(Section):
    """``[design]``: what ``hiac-design design`` searches (:mod:`hiac_design.gain_design`).

    Parameters
    ----------
    fixed : the dotted keys of tunable parameters kept at their configured values
        (``["switching.period", "target.stiffness"]``).
    bounds : dotted key → [low, high], the range searched (``{"inner_loop.Lp" = [1e3, 1e6]}``;
        ``switching.duty_cycle`` limits the duty cycles chosen).
    candidates : the Sobol sample's size (a power of two at least this).
    refine : the local stage's evaluations at most (0: the global stage alone).
    seed : the sample's scrambling seed.
    """

    section: ClassVar[str] = "design"
    fixed: tuple = ()
    bounds: dict = field(default_factory=dict)
    candidates: int = 128
    refine: int = 160
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.fixed, str) or not all(isinstance(k, str) for k in self.fixed):
            raise ParameterError("must be a list of dotted keys such as "
                                 '["switching.period"]', parameter=self.key("fixed"))
        _set(self, "fixed", tuple(dict.fromkeys(self.fixed)))
        if not isinstance(self.bounds, dict):
            raise ParameterError('must be a table of dotted key = [low, high], such as '
                                 '{ "inner_loop.Lp" = [1e3, 1e6] }', parameter=self.key("bounds"))
        out = {}
        for k, v in self.bounds.items():
            r = as_vector(v, name=self.key(f"bounds.{k}"), size=2)
            out[str(k)] = (float(r[0]), float(r[1]))
            if k in self.fixed:
                raise ParameterError(f"{k} is both fixed and bounded: give one",
                                     parameter=self.key(f"bounds.{k}"))
        _set(self, "bounds", out)
        for name, low in (("candidates", 1), ("refine", 0), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ParameterError(f"must be a whole number >= {low}, got {v!r}",
                                     parameter=self.key(name))
        check_candidates(self.candidates, parameter=self.key("candidates"))

    def to_dict(self) -> dict[str, object]:
        return {**({"fixed": list(self.fixed)} if self.fixed else {}),
                **({"bounds": {k: list(v) for k, v in self.bounds.items()}}
                   if self.bounds else {}),
                "candidates": self.candidates, "seed": self.seed}


@dataclass(frozen=True, eq=False)
class LogSettings(Section):
    """``[log]``: the topics of a ROS 2 bag that ``--samples`` reads (docs/logs.md).

    ``joint_states`` (sensor_msgs/JointState: x, ẋ on the task axis by the robot's forward
    kinematics and Jacobian), ``wrench`` (geometry_msgs/WrenchStamped: the force on the task
    axis) and ``command`` (stage 1's input u: a geometry_msgs/WrenchStamped task wrench, or
    joint efforts as std_msgs/Float64MultiArray or a JointState's effort, mapped through
    J⁻ᵀ); without ``command``, u comes from the wrench by (18), u = F_e − H_d ẍ.
    Which input stage 1 learns from is ``[adaptation] input_source``'s (docs/logs.md).
    ``joint_velocity``: "logged" (the JointState's velocity field; a log without it is
    refused) or "from-positions" (central differences of the positions on their stamps: under
    a held command they err by h/4 of each jump of the acceleration, about 1 % of K on the
    arm at 0.2 ms, and the report says so).
    """

    section: ClassVar[str] = "log"
    joint_states: str = "/joint_states"
    wrench: str | None = None
    command: str | None = None
    joint_velocity: str = "logged"

    def __post_init__(self) -> None:
        if self.joint_velocity not in ("logged", "from-positions"):
            raise ParameterError(f'must be "logged" or "from-positions", got '
                                 f"{self.joint_velocity!r}", parameter=self.key("joint_velocity"))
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


@dataclass(frozen=True, eq=False)
class ComputeSettings(Section, Compute):
    """``[compute]``: where the cells of a command run, the engines' own
    :class:`~hiac_design.compute.Compute` (its fields are the keys: declared there, once); the
    flags ``--scheduler``, ``--workers``, ``--chunk-size`` win over these.

    Parameters
    ----------
    scheduler : "local" (a LocalCluster on this machine), a scheduler's address
        (``tcp://host:8786``), or absent / "none": this process.
    workers : the processes of a "local" cluster.
    chunk_size : cells per task.
    """

    section: ClassVar[str] = "compute"

    def __post_init__(self) -> None:
        from ..exceptions import HiacError

        keys = {"--scheduler": "scheduler", "--workers": "workers", "--chunk-size": "chunk_size"}
        if self.scheduler is not None and not isinstance(self.scheduler, str):
            raise ParameterError(f"must be a string (local, none or tcp://host:port), got "
                                 f"{self.scheduler!r}", parameter=self.key("scheduler"))
        try:
            super().__post_init__()  # Compute's checks, once
        except HiacError as exc:  # Compute names the flags; here the keys are at fault
            raise exc.renamed(self.key(keys.get(exc.parameter, "scheduler"))) from None

    def compute(self) -> Compute:
        """The :class:`~hiac_design.compute.Compute` of this section."""
        return Compute(scheduler=self.scheduler, workers=self.workers,
                       chunk_size=self.chunk_size)
