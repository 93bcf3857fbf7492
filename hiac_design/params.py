"""The parameters of the HIAC method that the engines take: frozen, validated on construction.

These are the method's own objects (the environment (6), the stage-1 weights and reference
generator (13)–(24), the target impedance (27), the inner loop (33), the stage-2 reference),
built in a notebook as readily as from a configuration. An error raised while one is built
names the argument of its constructor (``inertia``); the configuration, which builds them
from TOML, names the key instead (``environment.inertia``, :mod:`hiac_design.config`). An
error raised later, when an engine uses a field, names it as the engine's argument and the
field (``adaptation.V``). Matrices are n x n for an n-DOF robot; a scalar is the 1-DOF case.
Arrays are stored read-only.

The implementation conventions (:data:`CONVENTIONS`) and their one rule
(:func:`check_conventions`) are stated here, once, for every engine that takes them.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ._validate import as_choice, as_count, as_matrix, as_scalar, as_vector, freeze
from .exceptions import ParameterError, ShapeError

__all__ = ["BOX_FIELDS", "CONTACTS", "CONVENTIONS", "DISCRETE_BOX", "DOWNSTREAM",
           "ESTIMATORS", "INPUT_SOURCES", "REALISTIC_MEASUREMENT", "REALISTIC_SENSOR_CUTOFF",
           "UncertaintyBox", "check_conventions"]


CONTACTS = ("attached", "unilateral")  # how a robot meets the environment (robot runs)

# The implementation conventions (docs/models.md), the first value of each the default.
CONVENTIONS: dict[str, tuple[str, ...]] = {
    "force_sampling": ("before-command", "after-command"),
    "plant": ("zoh", "semi-implicit-euler", "rk4"),
    "desired_integrator": ("semi-implicit-euler", "explicit-euler"),
}

def check_conventions(conventions: dict[str, str], *, force_delay_samples: int,
                      names: dict[str, str] | None = None) -> None:
    """The conventions' values and their one rule, for every engine and the configuration.

    Parameters
    ----------
    conventions : values by their key in :data:`CONVENTIONS` (any of ``force_sampling``,
        ``plant``, ``desired_integrator``).
    force_delay_samples : d, the force's delay in samples.
    names : what an error calls each key (default: the key itself), e.g.
        ``{"force_sampling": "implementation.force_sampling"}``.

    Raises
    ------
    ParameterError
        A value is not one of its convention's, or ``"after-command"`` is asked with d = 0:
        with no delay the force sampled after the command is an input of that same command
        (an algebraic loop).

    Examples
    --------
    >>> check_conventions({"force_sampling": "after-command"}, force_delay_samples=0)
    Traceback (most recent call last):
    ...
    hiac_design.exceptions.ParameterError: force_sampling: = "after-command" needs ...
    """
    names = names or {}
    for key, value in conventions.items():
        if value not in CONVENTIONS[key]:
            raise ParameterError(f"must be one of {', '.join(CONVENTIONS[key])}, got "
                                 f"{value!r}", parameter=names.get(key, key))
    if conventions.get("force_sampling") == "after-command" and force_delay_samples == 0:
        raise ParameterError(
            '= "after-command" needs force_delay_samples >= 1: with no delay the force '
            "sampled after the command is an input of that same command (an algebraic "
            'loop); use "before-command" or a delay',
            parameter=names.get("force_sampling", "force_sampling"))



def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)  # a frozen dataclass normalising its own fields


class _Parameters:
    """Mixin: the argument name an engine takes the object by, for errors raised on use."""

    argument: ClassVar[str] = ""

    def required(self, name: str) -> np.ndarray:
        """A field that may be left out (``None``) until an engine uses it: its value, or a
        ParameterError naming it (``adaptation.V``) for the computation that needs it."""
        v = getattr(self, name)
        if v is None:
            raise ParameterError(
                "must be given: this computation uses it and it was left out (an n-DOF "
                "configuration has no default for it); give an n-row matrix",
                parameter=f"{self.argument}.{name}")
        return v


@dataclass(frozen=True, eq=False)
class Environment(_Parameters):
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

    argument: ClassVar[str] = "environment"
    inertia: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    contact: str | None = None

    def __post_init__(self) -> None:
        H = as_matrix(self.inertia, name="inertia", definite="psd")
        n = H.shape[0]
        _set(self, "inertia", H)
        for name in ("damping", "stiffness"):  # any matrix: the algebra holds for every one
            _set(self, name, as_matrix(getattr(self, name), name=name, shape=(n, n)))
        if self.contact is not None and self.contact not in CONTACTS:
            raise ParameterError(f"must be one of {', '.join(CONTACTS)}, got {self.contact!r}",
                                 parameter="contact")

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.inertia.shape[0]

    def with_stiffness(self, stiffness: object) -> Environment:
        """The same environment with another stiffness G_m."""
        return Environment(self.inertia, self.damping, stiffness, self.contact)


@dataclass(frozen=True, eq=False)
class Exploration(_Parameters):
    """Exploration signal v_j(t) = Σ_i amplitudes[j, i] sin(frequencies[j, i] t) of Algorithm 1.

    A 1-D list is one input channel (1-DOF).

    Parameters
    ----------
    amplitudes : amplitudes[j, i] of v_j (a 1-D list: one channel).
    frequencies : frequencies[j, i] (rad/s, > 0), the same shape.
    """

    argument: ClassVar[str] = "exploration"
    amplitudes: np.ndarray
    frequencies: np.ndarray

    def __post_init__(self) -> None:
        # A 1-D list is one input channel: make it a 1 x q row.
        amps = [self.amplitudes] if np.ndim(self.amplitudes) == 1 else self.amplitudes
        freqs = [self.frequencies] if np.ndim(self.frequencies) == 1 else self.frequencies
        a = as_matrix(amps, name="amplitudes")
        w = as_matrix(freqs, name="frequencies", shape=a.shape)
        if np.any(w <= 0):
            raise ParameterError("must be strictly positive (rad/s)",
                                 parameter="frequencies")
        _set(self, "amplitudes", a)
        _set(self, "frequencies", w)


# Algorithm 1's Θ-solve (15) and, on a robot, where the data's input comes from.
ESTIMATORS = ("least-squares", "instrumental")
INPUT_SOURCES = ("measured", "commanded")


@dataclass(frozen=True, eq=False)
class Adaptation(_Parameters):
    """Stage-1 weights and reference generator, (13)–(24), and Algorithm 1's settings.

    Parameters
    ----------
    virtual_inertia : H_d of (18), symmetric positive definite.
    Q1, Q2 : weights of (23), symmetric positive semidefinite.
    R : weight of F_ev in (23), symmetric positive definite.
    U, V : the reference generator (21), ż = U z, x0 = V z; U is p x p, V is n x p with VᵀV
        invertible (needed by K'_d = K3 (VᵀV)⁻¹Vᵀ of (27)). ``V = None``: not given (an
        n-DOF configuration); the commands of stage 1 then refuse (:meth:`_Parameters.required`).
    K0 : initial stabilising gain of Algorithm 1, n x m with m = 2n + p.
    Y0 : initial Y (a scalar means Y0·I).
    threshold : ε of Algorithm 1.
    transition_time : T_s of (17).
    interval : t_j − t_(j−1) of (13).
    intervals : l, the number of intervals of (13).
    exploration : the exploration signal v.
    z0 : z(0) of (21) during the adaptation experiment (default 1 in every component).
    estimator : the Θ-solve of (15), one of :data:`ESTIMATORS` (see :func:`~.stage1.adp.learn`).
    input_source : on a robot, the input of the data (13), one of :data:`INPUT_SOURCES`: F_ev
        measured by (18), or the command (see :mod:`~.robots.adaptation`).
    align_delay : whether the measured input reads the force the known delay later.
    """

    argument: ClassVar[str] = "adaptation"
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
    estimator: str = "least-squares"
    input_source: str = "measured"
    align_delay: bool = True

    def __post_init__(self) -> None:
        for key, allowed in (("estimator", ESTIMATORS), ("input_source", INPUT_SOURCES),
                             ("align_delay", (True, False))):
            as_choice(getattr(self, key), allowed, name=key)
        Hd = as_matrix(self.virtual_inertia, name="virtual_inertia", definite="pd")
        n = Hd.shape[0]
        _set(self, "virtual_inertia", Hd)
        _set(self, "Q1", as_matrix(self.Q1, name="Q1", shape=(n, n), definite="psd"))
        _set(self, "Q2", as_matrix(self.Q2, name="Q2", shape=(n, n), definite="psd"))
        _set(self, "R", as_matrix(self.R, name="R", shape=(n, n), definite="pd"))
        if not (np.any(self.Q1) or np.any(self.Q2)):
            # Q = 0 in (24): the optimal target is K = 0 (no impedance at all) and Algorithm
            # 1's Y_k are not positive definite. One rule, stated once, here.
            raise ParameterError("and Q1 are both zero: the cost (24) then weighs nothing, "
                                 "the optimal target is K = 0; give a positive weight",
                                 parameter="Q2")
        U = as_matrix(self.U, name="U", square=True)
        p = U.shape[0]
        _set(self, "U", U)
        V = None if self.V is None else as_matrix(self.V, name="V", shape=(n, p))
        if V is not None and np.linalg.matrix_rank(V) < p:  # VᵀV invertible ⇔ rank V = p
            raise ParameterError(
                f"VᵀV must be invertible for K'_d = K3 (VᵀV)⁻¹Vᵀ of (27), but V ({n}x{p}) has "
                f"rank {np.linalg.matrix_rank(V)} < p = {p}; use a reference generator with "
                "p <= n independent columns", parameter="V")
        _set(self, "V", V)
        m = 2 * n + p
        if self.K0 is not None:
            _set(self, "K0", as_matrix(self.K0, name="K0", shape=(n, m)))
        Y0 = self.Y0 if isinstance(self.Y0, bool | str | dict) else np.asarray(self.Y0,
                                                                              dtype=object)
        if np.ndim(Y0) == 0:
            _set(self, "Y0", as_scalar(self.Y0, name="Y0") * np.eye(m))
            _set(self, "Y0", freeze(self.Y0))
        else:
            _set(self, "Y0", as_matrix(self.Y0, name="Y0", shape=(m, m), symmetric=True))
        for key in ("threshold", "transition_time", "interval"):  # each > 0
            _set(self, key, as_scalar(getattr(self, key), name=key, low=0.0, low_open=True))
        _set(self, "intervals", as_count(self.intervals, name="intervals", low=1))
        # z(0) of (21) during the adaptation experiment: z ≡ 0 would leave the z-directions
        # unexcited and the rank condition (14) unmet, so the default is z(0) = 1.
        if self.z0 is None:
            z0 = freeze(np.ones(p))
        elif np.ndim(self.z0) == 0:
            z0 = freeze(np.full(p, as_scalar(self.z0, name="z0")))
        else:
            z0 = as_vector(self.z0, name="z0", size=p)
        _set(self, "z0", z0)
        if self.exploration is not None and not isinstance(self.exploration, Exploration):
            raise ParameterError("must be an Exploration", parameter="exploration")
        if self.exploration is not None and self.exploration.amplitudes.shape[0] != n:
            raise ShapeError(
                f"has {self.exploration.amplitudes.shape[0]} channel(s) but the input F_ev has "
                f"n = {n}; give one row of amplitudes per input", parameter="exploration")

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


@dataclass(frozen=True, eq=False)
class Target(_Parameters):
    """Second-order target impedance (27): F_e = H_d ẍ + C_d ẋ + K_d x − K'_d x0.

    Parameters
    ----------
    inertia : H_d, symmetric positive definite.
    damping : C_d.
    stiffness : K_d.
    reference_stiffness : K'_d.
    """

    argument: ClassVar[str] = "target"
    inertia: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    reference_stiffness: np.ndarray

    def __post_init__(self) -> None:
        H = as_matrix(self.inertia, name="inertia", definite="pd")
        n = H.shape[0]
        _set(self, "inertia", H)
        for name in ("damping", "stiffness", "reference_stiffness"):
            _set(self, name, as_matrix(getattr(self, name), name=name, shape=(n, n)))

    @property
    def n(self) -> int:
        return self.inertia.shape[0]


@dataclass(frozen=True, eq=False)
class InnerLoop(_Parameters):
    """Admittance inner-loop gains L_p, L_v of (33), symmetric positive definite.

    Parameters
    ----------
    Lp : L_p, symmetric positive definite.
    Lv : L_v, symmetric positive definite.
    """

    argument: ClassVar[str] = "inner_loop"
    Lp: np.ndarray
    Lv: np.ndarray

    def __post_init__(self) -> None:
        Lp = as_matrix(self.Lp, name="Lp", definite="pd")
        n = Lp.shape[0]
        _set(self, "Lp", Lp)
        _set(self, "Lv", as_matrix(self.Lv, name="Lv", shape=(n, n), definite="pd"))

    @property
    def n(self) -> int:
        return self.Lp.shape[0]


@dataclass(frozen=True, eq=False)
class Reference(_Parameters):
    """Stage-2 reference x0(t) = V z(t), ż = U z, z(0) = z0 (an exosystem, like (21)).

    ``V = None``: not given (an n-DOF configuration); stage 2 then refuses
    (:meth:`_Parameters.required`), stage 1 does not need it.

    Parameters
    ----------
    U : U of ż = U z, q x q.
    V : V of x0 = V z, n x q (None: not given; stage 2 then refuses).
    z0 : z(0).
    """

    argument: ClassVar[str] = "reference"
    U: np.ndarray = field(default_factory=lambda: np.array(
        [[0.0, 0.0, 0.0], [0.0, 0.0, 8.0], [0.0, -8.0, 0.0]]))
    V: np.ndarray | None = field(default_factory=lambda: np.array([[1.0, 1.0, 0.0]]))
    z0: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        U = as_matrix(self.U, name="U", square=True)
        q = U.shape[0]
        _set(self, "U", U)
        if self.V is not None:
            _set(self, "V", as_matrix(self.V, name="V", shape=(None, q)))
        _set(self, "z0", as_vector(self.z0, name="z0", size=q))

    @property
    def n(self) -> int | None:
        """The number of axes V maps to (None when V is not given)."""
        return None if self.V is None else self.V.shape[0]


# The uncertainty box: each quantity of the per-axis model that may be uncertain, by the key
# that names it, with the AxisModel field it sets, its unit, the lowest value a configured
# range may take (None: > 0; -inf: any) and whether it counts samples. The one list: the
# box, the [signoff] keys, the sign-off's tables and the robot's per-pose box read it.
BOX_FIELDS: dict[str, tuple[str, str, float | None, bool]] = {
    "force_delay_samples": ("force_delay_samples", "samples", 0.0, True),
    "inertia_estimate_ratio": ("inertia_estimate", "1", None, False),
    "robot_inertia": ("robot_inertia", "kg", None, False),
    "viscous_friction": ("viscous_friction", "N·s/m", 0.0, False),
    "environment_inertia": ("Hm", "kg", 0.0, False),
    "environment_damping": ("Cm", "N·s/m", 0.0, False),
    "force_sampling": ("force_sampling", "", None, False),   # a list of conventions
    "disturbance_force": ("Wz", "N", -np.inf, False),
    "measurement": ("measurement", "", None, False),          # a list of measurement models
}
# The controllers whose loop can be signed (docs/controllers.md), and the joint loop
# downstream of ros2_controllers' admittance rule.
DOWNSTREAM = ("pd", "inverse-dynamics")
# The box's discrete quantities (lists of named cases, not intervals) and their values.
# "realistic" is what a robot reads: the backward difference of positions and the force
# through a second-order anti-aliasing filter at the sensor's cutoff (REALISTIC_MEASUREMENT).
DISCRETE_BOX: dict[str, tuple[str, ...]] = {
    "force_sampling": CONVENTIONS["force_sampling"],
    "measurement": ("configured", "realistic"),
}
# the realistic measurement; the sensor's cutoff is [implementation] force_antialias_cutoff
# where it is set, else this (Hz)
REALISTIC_MEASUREMENT = {"velocity_measurement": "backward-difference",
                         "force_measurement": "antialias", "force_antialias_order": 2}
REALISTIC_SENSOR_CUTOFF = 500.0


@dataclass(frozen=True)
class UncertaintyBox(_Parameters):
    """Intervals (low, high) of the per-axis model's uncertain quantities
    (:data:`BOX_FIELDS`); ``force_sampling`` a tuple of conventions. ``None`` keeps the
    nominal value.

    Parameters
    ----------
    force_delay_samples : [min, max] of the delay d, whole samples.
    inertia_estimate_ratio : [min, max] of m̂/m.
    robot_inertia : [min, max] of m (kg).
    viscous_friction : [min, max] of b (N·s/m).
    environment_inertia : [min, max] of H_m (kg).
    environment_damping : [min, max] of C_m (N·s/m).
    force_sampling : the force-sampling conventions to cover.
    disturbance_force : [min, max] of an uncompensated force (N).
    measurement : the measurement models to cover: "configured" (``[implementation]``'s) and
        "realistic" (:data:`REALISTIC_MEASUREMENT`).
    """

    argument: ClassVar[str] = "box"
    force_delay_samples: tuple[int, int] | None = None
    inertia_estimate_ratio: tuple[float, float] | None = None
    robot_inertia: tuple[float, float] | None = None
    viscous_friction: tuple[float, float] | None = None
    environment_inertia: tuple[float, float] | None = None
    environment_damping: tuple[float, float] | None = None
    force_sampling: tuple[str, ...] | None = None
    disturbance_force: tuple[float, float] | None = None
    measurement: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        for name, (_, _, _, whole) in BOX_FIELDS.items():
            value = getattr(self, name)
            if value is None:
                continue
            if name in DISCRETE_BOX:
                allowed = DISCRETE_BOX[name]
                if isinstance(value, str) or not len(value) or any(
                        f not in allowed for f in value):
                    raise ParameterError(f"must be a non-empty list of {', '.join(allowed)}",
                                         parameter=name)
                _set(self, name, tuple(dict.fromkeys(value)))
                continue
            r = as_vector(value, name=name, size=2)
            a = as_scalar(float(r[0]), name=name)
            b = as_scalar(float(r[1]), name=name, low=a)
            if whole:
                if a != int(a) or b != int(b):
                    raise ParameterError("must be whole numbers of samples [min, max]",
                                         parameter=name)
                a, b = int(a), int(b)
            _set(self, name, (a, b))

    @property
    def ranges(self) -> dict[str, tuple]:
        """The quantities that are uncertain, by key."""
        return {k: getattr(self, k) for k in BOX_FIELDS if getattr(self, k) is not None}

    @property
    def empty(self) -> bool:
        return not self.ranges

    def levels(self, key: str, interior: int) -> list:
        """The values of one quantity on the grid: both ends, ``interior`` points between."""
        r = self.ranges[key]
        if key in DISCRETE_BOX:
            return list(r)
        if key == "force_delay_samples":
            lo, hi = int(r[0]), int(r[1])
            return list(range(lo, hi + 1)) if hi - lo <= interior + 1 else \
                sorted({round(v) for v in np.linspace(lo, hi, interior + 2)})
        return list(np.linspace(r[0], r[1], interior + 2)) if r[1] > r[0] else [r[0]]

    def corners(self) -> list[dict]:
        """Every corner of the box: each quantity at one of its ends."""
        keys = list(self.ranges)
        ends = [list(self.ranges[k]) if k in DISCRETE_BOX else sorted(set(self.ranges[k]))
                for k in keys]
        return [dict(zip(keys, c, strict=True)) for c in itertools.product(*ends)]

    def grid(self, interior: int) -> list[dict]:
        """Every point of the grid of :meth:`levels`."""
        keys = list(self.ranges)
        return [dict(zip(keys, c, strict=True))
                for c in itertools.product(*[self.levels(k, interior) for k in keys])]
