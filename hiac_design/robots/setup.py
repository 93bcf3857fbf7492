"""One entry point for a robot in the loop: a robot built once, run from a design.

:class:`RobotSetup` holds what every robot command needs — the robot, its start configuration
q0, the task axis the environment acts along, the frame and what gravity is compensated with —
and runs it from the per-axis implementation model of a design (:meth:`RobotSetup.simulate`,
stage 2; :meth:`RobotSetup.adapt`, stage 1): the sample time, the switching period, the force
delay, the inner loop, the reference and every convention come from that one
:class:`~hiac_design.stage2.implementation.AxisModel`, so ``simulate --robot``, ``validate``,
``adp --robot`` and the sign-off's robot check run the same loop.

:meth:`RobotSetup.poses` takes the per-axis model at every pose of the task (docs/models.md,
section 4.1): the configured ``[robot] poses``, or the start pose and the poses the ideal
trajectory (38) of the configured reference visits along the axis; each by inverse kinematics
continued from its neighbour (one branch), with its distance to the joint limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..compute import current_executor, old_executor_keywords
from ..controllers import controller_of
from ..engines import BOTH, engine_names
from ..exceptions import ParameterError
from .base import AxisParameters, axis_parameters
from .simulate import RobotRuns, Runs, simulate_robot
from .start import default_rk4_steps

__all__ = ["DEFAULT_POSE_POINTS", "RobotPoses", "RobotSetup"]

DEFAULT_POSE_POINTS = 5  # poses along the ideal trajectory's range (besides the start pose)
# the per-axis quantities a pose changes, and the [signoff] box key each fills
POSE_BOX = {"robot_inertia": "robot_inertia", "inertia_estimate_ratio": "inertia_estimate_ratio",
            "viscous_friction": "viscous_friction", "disturbance_force": "disturbance_force"}
# run-seconds of a URDF robot from which a progress bar is shown (below: silent)
PROGRESS_WORK = 20.0


@dataclass(frozen=True, eq=False)
class RobotPoses:
    """The per-axis model at every pose of the task; ``source`` says where the poses came from."""

    poses: tuple[AxisParameters, ...]
    source: str
    branch: str

    def values(self, key: str) -> np.ndarray:
        return np.array([getattr(p, key) for p in self.poses], dtype=float)

    @property
    def ranges(self) -> dict[str, tuple[float, float]]:
        """(min, max) over the poses of m, m̂/m, b and f."""
        return {k: (float(self.values(k).min()), float(self.values(k).max())) for k in POSE_BOX}

    def box(self) -> dict[str, tuple[float, float]]:
        """The ``[signoff]`` box keys these ranges fill."""
        return {POSE_BOX[k]: r for k, r in self.ranges.items()}

    @property
    def nearest_joint_limit(self) -> float | None:
        d = [p.joint_limit_distance for p in self.poses if p.joint_limit_distance is not None]
        return float(min(d)) if d else None

    def to_dict(self) -> dict[str, object]:
        return {"source": self.source, "branch": self.branch,
                "poses": [p.to_dict() for p in self.poses],
                "ranges": {k: list(v) for k, v in self.ranges.items()},
                "nearest_joint_limit": self.nearest_joint_limit}


@dataclass(frozen=True, eq=False)
class RobotSetup:
    """A configured robot: see the module notes. The design builds it from ``[robot]``
    (:attr:`hiac_design.design.Design.robot`); :meth:`of` from a robot object."""

    robot: object
    q0: np.ndarray
    axis: int = 0                 # index of the task axis among robot.task_axes
    gravity: str = "estimated"    # what the torque interface compensates gravity with
    noise_std: float = 0.0        # force and Jacobian noise of runs with noise=True
    seed: int = 0
    branch: str = ""              # how q0 was chosen (the inverse-kinematics branch)
    model: str | None = None      # the packaged description's name (e.g. "panda"), if any
    pose_positions: tuple | None = None  # [robot] poses, resolved: ((x, y, z), ...) or None
    engine: str = "native"        # the plant: "native" or "mujoco" (.mujoco_engine)
    contact: str = "attached"     # "attached" or "unilateral" ([environment] contact)
    approach: tuple[float, float] | None = None  # (distance, speed): see loop.run_robot
    rk4_steps: int | None = None  # the plant's RK4 steps per t_s (None: default_rk4_steps)
    # what the controller runs on the other task axes (Controller.other_axes: per task axis
    # its own gains, its pseudo-inverse's gain, whether the force enters; None: the design's
    # axis), at q0; None: the design's axis on every one
    other_axes: tuple | None = None

    def plant_steps(self, controller_substeps: int) -> int:
        """The plant's RK4 steps per t_s: ``rk4_steps`` where given, else
        :func:`~.start.default_rk4_steps` for this robot and the controller's M steps."""
        return int(self.rk4_steps or default_rk4_steps(self.robot, int(controller_substeps)))

    @property
    def plant(self) -> str:
        """The engine a run uses: ``engine``, the first registered (native) for "both" (only
        the sign-off's approach check and ``simulate --robot`` run every engine)."""
        return engine_names()[0] if self.engine == BOTH else self.engine

    def with_(self, **changes) -> RobotSetup:
        """A copy with some fields changed (a command's --engine, --contact, --approach)."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    @classmethod
    def of(cls, robot, *, q0=None, start=(-0.9, 0.5), task_axis: str | None = None,
           gravity: str = "estimated", noise_std: float = 0.0, seed: int = 0) -> RobotSetup:
        """A setup from a robot object (notebooks, tests): q0 default ``start`` by inverse
        kinematics, the task axis default the robot's first."""
        task_axis = task_axis or robot.task_axes[0]
        if task_axis not in robot.task_axes:
            raise ParameterError(f"must be one of {', '.join(robot.task_axes)}, got "
                                 f"{task_axis!r}", parameter="robot.axis")
        q = robot.inverse_kinematics(start) if q0 is None else q0
        return cls(robot, np.asarray(q, dtype=float), robot.task_axes.index(task_axis),
                   gravity, float(noise_std), int(seed),
                   "q0 as given" if q0 is not None else f"inverse kinematics of {list(start)}")

    @classmethod
    def from_settings(cls, settings, *, contact: str | None = None) -> RobotSetup:
        """Deprecated: :func:`hiac_design.design.robot_of` (the robot wing reads no
        settings); it warns and is removed in the release :data:`REMOVED_IN` names."""
        import warnings

        import hiac_design  # the public API's lazy door (PEP 562), never a layer above

        from .._deprecation import REMOVED_IN

        warnings.warn("RobotSetup.from_settings is deprecated and is removed in "
                      f"{REMOVED_IN}; use hiac_design.design.robot_of",
                      FutureWarning, stacklevel=2)
        # the old name asks the public API for the design layer's builder at call time only
        # (the robot wing imports no module above it); it goes with the name
        return hiac_design.robot_of(settings, contact=contact)

    # --- what the robot is ---------------------------------------------------------------

    @property
    def kind(self) -> str:
        from .two_link import TwoLinkArm

        return "two-link" if isinstance(self.robot, TwoLinkArm) else "urdf"

    @property
    def name(self) -> str:
        """A name for reports: "two-link arm", or the URDF's model name (e.g. "panda")."""
        if self.kind == "two-link":
            return "two-link arm"
        return self.model or "URDF robot"

    @property
    def task_axis(self) -> str:
        return self.robot.task_axes[self.axis]

    @property
    def frame(self) -> str:
        return str(getattr(self.robot, "frame", "end effector"))

    @property
    def base_frame(self) -> str | None:
        """The URDF's root link (the controller's base frame); None for the two-link arm,
        which has no description."""
        return getattr(self.robot, "base_frame", None)

    @property
    def start_position(self) -> np.ndarray:
        """Where the frame is at q0 (m; a pose task's rotation is not part of it)."""
        return np.asarray(self.robot.position(self.q0), dtype=float)[:3]

    def describe(self) -> dict[str, object]:
        """What every output says about the robot."""
        return {"robot": self.kind, "name": self.name, "frame": self.frame,
                "axis": self.task_axis, "gravity": self.gravity, "q0": self.q0.tolist(),
                "position": self.start_position.tolist(), "branch": self.branch,
                "engine": self.engine, "contact": self.contact,
                "approach": None if self.approach is None else
                {"distance": self.approach[0], "speed": self.approach[1]}}

    # --- the per-axis model ----------------------------------------------------------------

    def axis_parameters(self, q=None) -> AxisParameters:
        """m, m̂, b and f along the task axis at q (default: q0)."""
        return axis_parameters(self.robot, self.q0 if q is None else q, axis=self.task_axis,
                               gravity=self.gravity)

    def _ik(self, position, seed) -> np.ndarray:
        if self.kind == "two-link":
            return self.robot.inverse_kinematics(position, q_start=seed)
        return self.robot.inverse_kinematics(position, q_start=seed, restarts=0) \
            if _near(self.robot, seed, position) else \
            self.robot.inverse_kinematics(position, q_start=seed)

    def poses(self, axis_model=None, *, horizon: float | None = None,
              points: int = DEFAULT_POSE_POINTS) -> RobotPoses:
        """The per-axis model at every pose (see the module notes). Without ``[robot] poses``
        the ideal trajectory of ``axis_model`` (its environment, target and reference) over
        ``horizon`` gives the range of positions along the axis."""
        p0 = self.start_position  # a pose task's orientation stays the start's (IK)
        if self.pose_positions is not None:
            positions = np.asarray(self.pose_positions, dtype=float)
            source = "[robot] poses"
        elif axis_model is not None and horizon is not None:
            lo, hi = ideal_range(axis_model, horizon)
            offsets = np.unique(np.r_[0.0, np.linspace(lo, hi, points)])
            positions = p0 + offsets[:, None] * np.eye(p0.size)[self.axis]
            others = len(offsets) - 1  # the start pose may be one of the range's points
            source = (f"the start pose and {others} other pose{'s' * (others != 1)} over the "
                      f"range [{lo:.4g}, {hi:.4g}] m the ideal trajectory (38) visits along "
                      f"{self.task_axis}")
        else:
            positions = p0[None, :]
            source = "the start pose"
        positions = np.atleast_2d(np.asarray(positions, dtype=float))
        if positions.shape[1] != p0.size:
            raise ParameterError(f"needs {p0.size} coordinates per position",
                                 parameter="robot.poses")
        # continuation: solve in order of distance from the start pose, each seeded by the
        # solved pose nearest to it (one inverse-kinematics branch along the task)
        order = np.argsort(np.linalg.norm(positions - p0, axis=1))
        solved: list[tuple[np.ndarray, np.ndarray]] = [(p0, self.q0)]
        qs: dict[int, np.ndarray] = {}
        for i in order:
            seed = min(solved, key=lambda s: float(np.linalg.norm(s[0] - positions[i])))[1]
            try:
                q = (self.q0 if np.allclose(positions[i], p0, atol=1e-12)
                     else self._ik(positions[i], seed))
            except ParameterError as exc:
                raise ParameterError(f"the pose {positions[i].round(6).tolist()} m is not "
                                     f"reachable ({exc}); give [robot] poses inside the "
                                     "workspace", parameter="robot.poses") from None
            qs[int(i)] = q
            solved.append((positions[i], q))
        params = tuple(self.axis_parameters(qs[i]) for i in range(len(positions)))
        return RobotPoses(params, source, self.branch)

    # --- running it ------------------------------------------------------------------------

    @old_executor_keywords
    def simulate(self, axis_model, *, stiffness=None, alphas, targets=None, horizon: float,
                 noise: bool = False, seed: int | None = None,
                 progress: str | None = None) -> RobotRuns:
        """Stage 2 on the robot with every setting of ``axis_model`` (docs/models.md, 2):
        one run per (stiffness, α) pair (broadcast), at the axis' own target unless
        ``targets`` = (H_d, C_d, K_d, K'_d) gives one per run. ``noise``: the configured
        force and Jacobian noise (else none); ``seed`` (default: the configured one);
        ``progress``: a label for a progress bar on stderr when the run is long. On the
        executor of an enclosing :func:`hiac_design.compute.executing` block, if any."""
        a = axis_model
        k = [a.Gm] if stiffness is None else stiffness
        runs = Runs(k, alphas, horizon, targets, noise, seed)
        count = runs.cells()[0].size
        here = current_executor() is None
        if progress is not None and here and self.kind != "two-link" \
                and count * horizon < PROGRESS_WORK:
            progress = None
        return simulate_robot(self, a, runs, progress=progress if here else None)

    def floquet(self, axis_model, *, stiffness=None, alphas, targets=None,
                route: str | None = None, q0=None, jit: str | None = None):
        """ρ_robot of every (stiffness, α) cell (broadcast) from the robot's own period map
        (:mod:`.floquet`), with the settings of ``axis_model`` and its target unless
        ``targets`` = (H_d, C_d, K_d, K'_d) gives one per cell; at q0 (default: the setup's)
        — another pose of the task. ``route``: "ad" (the two-link arm's native plant, the
        default there) or "fd" (central differences on the runner; every other robot and
        MuJoCo); ``jit``: the AD route's compilation (None: by the batch's size)."""
        from .floquet import RobotLoop, robot_floquet

        a = axis_model
        setup = self if q0 is None else self.with_(q0=np.asarray(q0, dtype=float))
        loop = RobotLoop.of(setup, a)
        if route is None:
            route = ("ad" if self.kind == "two-link" and loop.engine == "native"
                     and not loop.velocity_states
                     and controller_of(a.controller).robot_period_map_ad else "fd")
        k = [a.Gm] if stiffness is None else stiffness
        target = targets if targets is not None else (a.Hd, a.Cd, a.Kd, a.Kd_ref)
        return robot_floquet(loop, stiffness=k, alphas=alphas, targets=target, route=route,
                             jit=jit)

    def adapt(self, adaptation, environment, axis_model, *, horizon: float,
              seed: int | None = None, progress: str | None = None):
        """Algorithm 1 online on the robot (:func:`~.adaptation.adapt_on_robot`) with the
        sample time, delay and conventions of ``axis_model`` in ``environment`` (1-DOF)."""
        from .adaptation import adapt_on_robot

        env = environment
        a = axis_model.with_(Hm=float(env.inertia[0, 0]), Cm=float(env.damping[0, 0]))
        setup = self if seed is None else self.with_(seed=int(seed))
        return adapt_on_robot(setup, a, adaptation, stiffness=[float(env.stiffness[0, 0])],
                              horizon=horizon, progress=progress)


def _near(robot, seed, position, tol: float = 0.05) -> bool:
    """Is the frame at ``seed`` within ``tol`` m of ``position`` (continuation, no restarts)?"""
    return float(np.linalg.norm(np.asarray(robot.position(seed))[:3]
                                - np.asarray(position, dtype=float))) < tol


def ideal_range(axis_model, horizon: float, *, samples: int = 400) -> tuple[float, float]:
    """(min, max) of the ideal trajectory x_ref of (38) over ``horizon`` (from x(0) = 0)."""
    from ..stage2.implementation import reference_generator

    a = axis_model
    A = reference_generator(Hd=a.Hd, Cd=a.Cd, Kd=a.Kd, Kd_ref=a.Kd_ref, Gm=a.Gm, Cm=a.Cm,
                            Hm=a.Hm, Ur=a.Ur, Vr=a.Vr)[0]
    E = sla.expm(A * (horizon / samples))
    s = np.r_[0.0, 0.0, np.asarray(a.z0, dtype=float)]
    xs = [0.0]
    for _ in range(samples):
        s = E @ s
        xs.append(float(s[0]))
    return float(min(xs)), float(max(xs))
