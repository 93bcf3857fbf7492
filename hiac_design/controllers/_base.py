"""The one protocol every controller kind implements (docs/architecture.md, "A new
controller").

A controller is what runs on the axis once per update: from the measured position and
velocity, its own state (the desired trajectory x_d, ẋ_d of the loop's state layout) and the
force it reads, the plant's input F_c; then its state one update on. The exact evaluator's
per-sample maps (:func:`~hiac_design.stage2.implementation.maps.sample_maps`) call it with
*rows* (every quantity a linear form over the loop's state, batched), the sample-by-sample
reference loop (:mod:`~hiac_design.stage2.implementation.loop`) with numbers: the same
arithmetic, so the two stay independent only in what surrounds the controller (the schedule,
the delay line, the hold, the plant). Everything else a kind differs in — the duty cycle it
runs at, the conventions it accepts, what it changes on the axis model, how it starts, the
robots' task controller, its parameter file, its tunable parameters — is a class attribute
or a method here, so that nothing outside the registry branches on a kind's name.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from ..exceptions import NotApplicableError, ParameterError

__all__ = []


@dataclass(frozen=True)
class Export:
    """One controller's parameter file.

    Attributes
    ----------
    writer : "module:function" of the function that writes the file's text.
    file : its name beside a sign-off report.
    node : the node name it writes by default (``--ros-node`` overrides it).
    signs : the ``[controller] kind`` whose passed sign-off signs this file off (None:
        never signed off: its controller's loop is not one the sign-off judges).
    options : which of :data:`hiac_design.exports.OPTIONS` it takes.
    required : whether a sign-off fails when it cannot be written (the HIAC node's file);
        another export the gains cannot be carried into is reported, not raised.
    summary : one line for ``--to``'s help and the docs.
    renamed : whether the sign-off's ``--ros-node`` renames its node (the HIAC node's only:
        the controllers people run keep their own names).
    """

    writer: str
    file: str
    node: str
    signs: str | None = None
    options: tuple[str, ...] = ()
    required: bool = False
    summary: str = ""
    renamed: bool = False


class Reference(Protocol):
    """The reference x0 as the caller evaluates it: a number (the reference loop) or a row
    over the loop's state (the per-sample maps)."""

    def x0(self, t: float) -> Any:
        """x0 at t_k + t."""

    def rate(self, t: float, power: int) -> Any:
        """d^power x0 / dt^power at t_k + t."""

    def zero(self) -> Any:
        """A zero of the caller's kind (0.0, or a zero row)."""


@dataclass(frozen=True, eq=False)
class TaskSpec:
    """What a robots' task controller is built from (:meth:`Controller.task_controller`):
    one batch of runs on a robot.

    Attributes
    ----------
    runs : the runs R of the batch.
    N, Ni : samples per switching period; the impedance samples of each run (R,).
    target : (H_d, C_d, K_d, K'_d), each (R,).
    Lp, Lv : the inner loop's (or the joint loop's) gains.
    x0 : ``x0(k, s)``, the reference at t_k + s h on every task axis, (1 or R, task axes).
    x0_rate : ``x0_rate(k, s, power)``, its derivative of that power (None: a constant x0).
    Eref, ref0 : the ideal trajectory (38) per sample (R, m, m) and its state at t_0 (R, m);
        its first state is x_ref, the trajectory the runs are judged against.
    h : the controller's update period t_s / M.
    nt, axis : the robot's task axes and the one the environment acts along.
    axis_model : the :class:`~hiac_design.stage2.implementation.AxisModel` of the runs (a
        kind's own gains: the admittance rule's ``pinv_factor``, ``joint_damping``,
        ``downstream``).
    other_axes : what the controller runs on the other task axes
        (:meth:`Controller.other_axes`, the setup's), or None (the design's axis).
    """

    runs: int
    N: int
    Ni: Any
    target: tuple
    Lp: float
    Lv: float
    x0: Callable
    Eref: Any
    ref0: Any
    h: float
    nt: int = 2
    axis: int = 0
    x0_rate: Callable | None = None
    axis_model: Any = None
    other_axes: tuple | None = None

    def rate(self, k: int, s: int, power: int):
        """d^power x0/dt^power at t_k + s h (0 for a constant reference)."""
        return 0.0 if self.x0_rate is None else self.x0_rate(k, s, power)


class ReferenceTask:
    """What the robots' task controllers share: the ideal trajectory x_ref of (38) they are
    judged against (:meth:`expected`), their state (``p``, ``pv``: the loop's x_d, ẋ_d, which
    the robot's period map reads and sets) and the target per run (``hd``, ``cd``, ``kd``,
    ``kdr``, each (R, 1)).

    ``output`` says how the robot's loop (:func:`hiac_design.robots.loop.run_robot`) turns a
    command into torque: "acceleration", a task acceleration v through the computed torque of
    the estimated model (with its −ĴᵀF̂ term when ``cancels_force``), or "force", a task force
    F applied as ĴᵀF with Coriolis and gravity compensated.
    """

    output: ClassVar[str] = "acceleration"
    cancels_force: ClassVar[bool] = True

    def __init__(self, spec: TaskSpec):
        self.spec = spec
        self.ref = spec.ref0
        self.hd, self.cd, self.kd, self.kdr = (np.asarray(v, dtype=float)[:, None]
                                               for v in spec.target)
        self.p = np.zeros((spec.runs, spec.nt))   # x_d (or the offset) from the start point
        self.pv = np.zeros((spec.runs, spec.nt))

    def expected(self, k: int) -> np.ndarray:
        """x_ref of (38) at t_k on the environment's axis (0 on the others); then advance it."""
        xr = self.ref[:, 0].copy()
        self.ref = np.einsum("rij,rj->ri", self.spec.Eref, self.ref)
        out = np.zeros((len(xr), self.spec.nt))
        out[:, self.spec.axis] = xr
        return out


class Controller(ABC):
    """One controller kind (registered once: :func:`hiac_design.controllers.register`).

    Attributes
    ----------
    kind : its ``[controller] kind`` (and ``AxisModel.controller``) value.
    summary : one line for the docs.
    fixed_alpha : None when it switches (HIAC: the duty cycle is a design variable), else
        the one duty cycle its loop is (1: pure admittance, 0: pure impedance).
    plants : the ``[implementation] plant`` values its loop is modelled with (None: every
        one of :data:`hiac_design.params.CONVENTIONS`).
    substeps : whether it may run M > 1 times per sample (``controller_substeps``).
    settings_keys : the ``[controller]`` keys it reads besides ``kind`` and ``downstream``.
    no_reference_stiffness : True when it has no K'_d of its own (K'_d = K_d on its axes).
    filter_from_zero : True when its force filter starts at 0 (not at the force at rest).
    has_port : whether the passivity port (:mod:`hiac_design.stage2.port`) models it.
    robot_period_map : whether the robot's period map (:mod:`hiac_design.robots.floquet`)
        runs it (by central differences: its state is at most two values per task axis,
        the loop's x_d and ẋ_d slots).
    robot_period_map_ad : whether the two-link arm's algorithmically differentiated period
        map (:mod:`hiac_design.robots.floquet_ad`, which writes the HIAC law) runs it.
    export : its parameter file (:class:`hiac_design.exports.Export`).
    design : "module:Class" of its design object (:mod:`hiac_design.tunables`), or None when
        ``hiac-design design`` does not search it.
    """

    kind: ClassVar[str]
    summary: ClassVar[str] = ""
    fixed_alpha: ClassVar[float | None] = None
    plants: ClassVar[tuple[str, ...] | None] = None
    substeps: ClassVar[bool] = True
    settings_keys: ClassVar[tuple[str, ...]] = ()
    no_reference_stiffness: ClassVar[bool] = False
    filter_from_zero: ClassVar[bool] = False
    has_port: ClassVar[bool] = False
    robot_period_map: ClassVar[bool] = False
    robot_period_map_ad: ClassVar[bool] = False
    export: ClassVar[Any]
    design: ClassVar[str | None] = None

    # --- one update ------------------------------------------------------------------------
    @abstractmethod
    def command(self, g, ref: Reference, t: float, h: float, x, xm, xd, xd_dot, F_hat,
                impedance):
        """(F_c, memo): the plant's input at t_k + t, and what :meth:`advance` needs.

        ``g`` maps the axis' gains by symbol (H_d, C_d, K_d, K'_d, L_p, L_v, m̂, the
        admittance rule's ``pinv_factor``, ``joint_damping``, ``downstream``, the desired
        integrator); ``x``, ``xm`` the position and the velocity it reads; ``xd``, ``xd_dot``
        its state; ``F_hat`` the force it reads; ``impedance`` the phase (HIAC's schedule).
        A kind that accepts the "rk4" plant returns its desired acceleration as ``memo``
        (the whole loop is then integrated as one ODE).
        """

    @abstractmethod
    def advance(self, g, ref: Reference, t: float, h: float, xd, xd_dot, memo):
        """(x_d, ẋ_d) one update of h on, from :meth:`command`'s ``memo``."""

    def start(self, x_init, x0, x0_dot, zero):
        """(x_d, ẋ_d) at t = 0: by default at the start position, at rest."""
        return x_init, zero

    # --- what it accepts and changes ----------------------------------------------------------
    def check_axis(self, axis) -> None:
        """Refuse an axis model whose conventions this loop is not modelled with."""
        if self.plants is not None and axis.plant not in self.plants:
            raise ParameterError(f"the {self.kind} loop is modelled with the "
                                 + " or ".join(f'"{p}"' for p in self.plants) + " plant",
                                 parameter="plant")
        if not self.substeps and axis.substeps != 1:
            raise ParameterError(f"the {self.kind} controller runs once per update of the "
                                 "controller manager: set sample_time to its period and "
                                 "controller_substeps = 1", parameter="controller_substeps")

    def rule(self, design) -> dict | None:
        """Numbers the controller reads from its own file (None: it reads none)."""
        return None

    def axis_changes(self, settings, implementation, rule) -> dict:
        """What it changes in every axis model (``AxisModel`` fields) besides its kind."""
        return {}

    def pose_changes(self, design, q) -> dict:
        """What it changes in the axis model at another configuration ``q`` of the task's
        poses (``AxisModel`` fields; the robot's m, m̂, b aside), e.g. a gain it computes from
        the robot's Jacobian at every update."""
        return {}

    def other_axes(self, settings, setup, *, sensor_frame=None, q=None) -> tuple | None:
        """What it runs on each task axis of the robot (``setup``) but the environment's, at
        the configuration ``q`` (default q0): per axis its ``AxisModel`` changes (gains of
        its own ``Hd``, ``Cd``, ``Kd``, ``Kd_ref``; its kinematics' ``pinv_factor`` there)
        and whether the force enters there (``selected``), or None (the design's axis); None
        when it runs the design's axis on every task axis. Every kind runs on every task axis
        (the robots and the coupled model alike). ``sensor_frame``: ``[robot]
        sensor_frame``."""
        return None

    def check_task(self, names) -> None:
        """Refuse a robot's task axes ``names`` it is not modelled on (every kind runs on
        translational and rotational axes unless it says otherwise)."""
        return None

    def unmodelled_axes(self, settings, names) -> dict[str, bool]:
        """The Cartesian axes ("x" … "rz") it runs on that are not among the robot's task axes
        ``names`` (no model here has them: a position task has no rotational axes), each
        with whether its file selects it (the force enters there); none for a kind that runs
        on the task axes only."""
        return {}

    def describe(self, settings, axis) -> dict:
        """Which controller runs and how (``conventions.controller`` of every output)."""
        return {"kind": self.kind, "downstream": settings.downstream}

    def export_context(self, design) -> dict:
        """What its parameter file needs besides the gains (the sign-off's ``ctx["rule"]``)."""
        return {}

    def task_controller(self, spec: TaskSpec):
        """The robots' batched task controller (:class:`hiac_design.robots.loop.TaskController`,
        usually a :class:`ReferenceTask`) of this kind for the runs of ``spec``; a kind the
        robots do not run refuses."""
        raise NotApplicableError(f"the robots do not run the {self.kind} controller; it is "
                                 "modelled on the linear axis model only (cost, region, "
                                 "signoff)", parameter="controller")

    @property
    def runs_on_robots(self) -> bool:
        """Whether :meth:`task_controller` is this kind's own."""
        return type(self).task_controller is not Controller.task_controller
