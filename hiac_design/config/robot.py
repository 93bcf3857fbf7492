"""The ``[robot]`` section of a configuration: which robot is in the loop, and its parameters.

``kind = "two-link"``: the arm of Section 4 (Table I defaults for every key left out).
``kind = "urdf"``: a robot from a URDF description through Pinocchio
(:mod:`hiac_design.robots.urdf`): ``model`` (a packaged robot: "panda") or ``path``,
``frame`` (default: the packaged robot's end-effector point, for the Panda the tool-centre
point between the fingertips, ``panda_hand_tcp``), ``q0`` or ``position`` (the frame's
position, by inverse kinematics from the ready pose; default: the ready pose), ``axis``
(default "z"), ``task``, ``mass_scale`` of the estimated model (0.95) or ``estimated_path``
(a second URDF), and the joint friction (default: the URDF's damping, no Coulomb friction).

Any robot: ``gravity`` — what the torque interface compensates gravity with: "estimated" (the
controller's model, as the paper's simulation; the arm's default) or "exact" (the robot's own
model, as Franka's torque interface; the URDF default); ``poses`` — where the per-axis model is
taken along the task: a list of positions of the frame, or ``{ from, to, points }`` (default:
the start pose and the poses the ideal trajectory of the configured reference visits);
``engine`` — the plant: "native" (the default), "mujoco"
(:mod:`hiac_design.robots.mujoco_engine`) or "both"
(the sign-off's approach runs on each and compares them; every other run is native);
``approach = { distance, speed }`` — with ``[environment] contact = "unilateral"``, every run
starts ``distance`` m before the surface moving toward it at ``speed`` m/s.
The arm's limits (a URDF gives its own): ``torque_limits`` (N·m) and ``velocity_limits``
(rad/s), one per joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import as_count, as_scalar, as_vector, check_work
from ..engines import engine_names
from ..exceptions import ParameterError
from .schema import Section

__all__ = ["KINDS"]

KINDS = ("two-link", "urdf")
_TWO_LINK = ("link_masses", "estimated_link_masses", "link_lengths", "start", "torque_limits",
             "velocity_limits")
_URDF = ("model", "path", "frame", "q0", "task", "position", "mass_scale", "estimated_path",
         "sensor_frame", "sensor_name")
GRAVITY = ("estimated", "exact")


def _check_urdf(path: str, key: str) -> None:
    """A URDF file before the library sees it: it exists, is well-formed XML, and its root
    is <robot> (the library would print its own parser errors and raise a bare ValueError)."""
    import xml.etree.ElementTree as ET
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"{path!r} is not a file; give the path of a URDF", parameter=key)
    try:
        root = ET.parse(p).getroot()
    except (ET.ParseError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path!r} is not well-formed XML ({exc}); give a URDF",
                             parameter=key) from None
    except OSError as exc:
        raise ParameterError(f"{path!r} cannot be read ({exc.strerror or exc})",
                             parameter=key) from None
    if root.tag != "robot" or root.find("link") is None:
        raise ParameterError(f"{path!r} is not a URDF (its root is <{root.tag}>, not a "
                             "<robot> with links)", parameter=key)


# A lower bound of what one pose costs the sign-off (its per-axis model, the robot's period
# maps and its time runs there; measured 1.1 s a pose over 200 poses on the two-link arm).
POSE_SECONDS = 0.5


@dataclass(frozen=True, eq=False)
class RobotSettings(Section):
    """``[robot]``: see the module notes. ``None`` means "the robot's default".

    Parameters
    ----------
    kind : "two-link" (the arm of Section 4) or "urdf".
    link_masses : the arm's link masses (kg; Table I when None).
    estimated_link_masses : the controller's estimates of them.
    link_lengths : the arm's link lengths (m).
    joint_viscous_friction : N·m·s/rad per joint (a URDF: its damping when None).
    joint_coulomb_friction : N·m per joint (None: none).
    start : the arm's start point (m; (−0.9, 0.5) when None).
    noise_std : the force sensor's noise σ (N).
    seed : the noise's seed.
    axis : the task axis the environment acts along ("X" for the arm, "z" for a URDF by default).
    model : a packaged robot ("panda").
    path : or a URDF file.
    frame : the end-effector frame (default: the packaged robot's).
    q0 : the start configuration (rad).
    task : "position" (the frame's translation: x, y, z) or "pose" (its rotation too: rx, ry,
        rz, from the ready pose's orientation).
    position : or the frame's start position (m), by inverse kinematics.
    mass_scale : the estimated model's mass scale (0.95 when None).
    estimated_path : or a second URDF as the estimated model.
    gravity : what the torque interface compensates gravity with: "estimated" or "exact".
    poses : where the per-axis model is taken: a tuple of positions, or {"from", "to", "points"}.
    engine : the plant: "native", "mujoco" or "both" (None: native).
    approach : {"distance", "speed"} of an approach onto a unilateral contact (m, m/s).
    torque_limits : the arm's torque limits (N·m per joint).
    velocity_limits : the arm's velocity limits (rad/s per joint).
    sensor_frame : a URDF robot's force/torque sensor link (the admittance controller's
        ``ft_sensor.frame.id``).
    sensor_name : the F/T sensor's name in the robot's ros2_control description (the
        admittance controller's ``ft_sensor.name``: it reads ``<name>/force.x`` …); never
        guessed from the link.
    """

    section: ClassVar[str] = "robot"
    kind: str = "two-link"
    link_masses: tuple[float, float] | None = None
    estimated_link_masses: tuple[float, float] | None = None
    link_lengths: tuple[float, float] | None = None
    joint_viscous_friction: float | None = None
    joint_coulomb_friction: float | None = None
    start: tuple[float, float] | None = None  # two-link: (−0.9, 0.5) when not given
    noise_std: float = 0.1
    seed: int = 0
    axis: str | None = None
    model: str | None = None
    path: str | None = None
    frame: str | None = None
    q0: tuple[float, ...] | None = None
    task: str = "position"
    position: tuple[float, float, float] | None = None
    mass_scale: float | None = None
    estimated_path: str | None = None
    gravity: str | None = None
    poses: object = None   # a tuple of positions, or {"from", "to", "points"}
    engine: str | None = None        # None: "native"
    approach: object = None          # {"distance", "speed"}: see the module notes
    torque_limits: tuple[float, float] | None = None
    velocity_limits: tuple[float, float] | None = None
    sensor_frame: str | None = None  # the F/T sensor's link (the controllers' exports)
    sensor_name: str | None = None   # its name in ros2_control (ft_sensor.name)

    def __post_init__(self) -> None:
        k = self.key
        if self.kind not in KINDS:
            raise ParameterError(f"must be one of {', '.join(KINDS)}, got {self.kind!r}",
                                 parameter=k("kind"))
        other = _URDF if self.kind == "two-link" else _TWO_LINK
        for name in other:
            if getattr(self, name) is not None and getattr(self, name) != "position":
                raise ParameterError(f"is a key of kind = "
                                     f"\"{'urdf' if self.kind == 'two-link' else 'two-link'}\""
                                     f", not of {self.kind!r}", parameter=k(name))
        if self.kind == "two-link" and self.start is None:
            object.__setattr__(self, "start", (-0.9, 0.5))
        if self.kind == "urdf" and self.model is None and self.path is None:
            object.__setattr__(self, "model", "panda")
        for name in ("model", "path", "frame", "axis", "estimated_path", "task", "sensor_frame",
                     "sensor_name"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, str):
                raise ParameterError(f"must be a string, got {v!r}", parameter=k(name))
        if self.model is not None and self.path is not None:
            raise ParameterError("give model or path, not both", parameter=k("path"))
        for name in ("path", "estimated_path"):
            if getattr(self, name) is not None:
                _check_urdf(getattr(self, name), k(name))
        if self.position is not None:
            object.__setattr__(self, "position", tuple(float(x) for x in as_vector(
                self.position, name=k("position"), size=3)))
        if self.mass_scale is not None:
            object.__setattr__(self, "mass_scale", as_scalar(self.mass_scale,
                                                             name=k("mass_scale"), low=0.0,
                                                             low_open=True))
        for name in ("link_masses", "estimated_link_masses", "link_lengths", "start"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, tuple(float(x) for x in
                                                     as_vector(v, name=k(name), size=2)))
        for name in ("joint_viscous_friction", "joint_coulomb_friction", "noise_std"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, as_scalar(v, name=k(name), low=0.0))
        object.__setattr__(self, "seed", as_count(self.seed, name=k("seed"), low=0))
        if self.task not in ("position", "pose"):
            raise ParameterError('must be "position" or "pose"', parameter=k("task"))
        if self.q0 is not None:
            object.__setattr__(self, "q0", tuple(float(x) for x in
                                                 as_vector(self.q0, name=k("q0"))))
        if self.gravity is None:
            object.__setattr__(self, "gravity", "estimated" if self.kind == "two-link"
                               else "exact")
        if self.gravity not in GRAVITY:
            raise ParameterError(f"must be one of {', '.join(GRAVITY)} (what the torque "
                                 f"interface compensates gravity with), got {self.gravity!r}",
                                 parameter=k("gravity"))
        if self.poses is not None:
            object.__setattr__(self, "poses", self._parse_poses(self.poses))
        engines = engine_names(both=True)  # the registry's, read now: a new engine counts
        if self.engine is not None and self.engine not in engines:
            raise ParameterError(f"must be one of {', '.join(engines)}, got {self.engine!r}",
                                 parameter=k("engine"))
        if self.approach is not None:
            ap = self.approach
            if not isinstance(ap, dict) or set(ap) != {"distance", "speed"}:
                raise ParameterError("must be { distance = D, speed = V } (m, m/s)",
                                     parameter=k("approach"))
            object.__setattr__(self, "approach", {
                name: as_scalar(ap[name], name=f"{k('approach')}.{name}", low=0.0)
                for name in ("distance", "speed")})
        for name in ("torque_limits", "velocity_limits"):
            v = getattr(self, name)
            if v is not None:
                lim = as_vector(v, name=k(name), size=2)
                if not np.all(lim > 0):
                    raise ParameterError("must be > 0 for each joint", parameter=k(name))
                object.__setattr__(self, name, tuple(float(x) for x in lim))

    @property
    def approach_pair(self) -> tuple[float, float] | None:
        """(distance, speed) of the approach, or None."""
        return None if self.approach is None else (self.approach["distance"],
                                                   self.approach["speed"])

    @property
    def position_size(self) -> int:
        return 2 if self.kind == "two-link" else 3

    def _parse_poses(self, poses) -> object:
        """A tuple of positions, or a dict {from, to, points} with float tuples; as many as
        the sign-off can check in the work limit (:data:`POSE_SECONDS` each)."""
        k, n = self.key("poses"), self.position_size
        count = poses.get("points") if isinstance(poses, dict) else (
            len(poses) if hasattr(poses, "__len__") else 0)
        if isinstance(count, int | float) and np.isfinite(count):
            check_work(seconds=float(count) * POSE_SECONDS, what=f"{count:g} poses (each a "
                       "cell of every robot check of the sign-off)", parameter=k)
        if isinstance(poses, dict):
            if set(poses) != {"from", "to", "points"}:
                raise ParameterError("must be a list of positions or { from = [...], to = "
                                     "[...], points = N }", parameter=k)
            return {"from": tuple(float(x) for x in as_vector(poses["from"], name=f"{k}.from",
                                                              size=n)),
                    "to": tuple(float(x) for x in as_vector(poses["to"], name=f"{k}.to",
                                                            size=n)),
                    "points": as_count(poses["points"], name=f"{k}.points", low=1)}
        if isinstance(poses, str) or not hasattr(poses, "__len__") or not len(poses):
            raise ParameterError(f"must be a non-empty list of positions ({n} coordinates "
                                 "each, m) or { from, to, points }", parameter=k)
        return tuple(tuple(float(x) for x in as_vector(p, name=f"{k}[{i}]", size=n))
                     for i, p in enumerate(poses))

    def pose_positions(self) -> np.ndarray | None:
        """The configured poses as an array (P, n), or None (the default poses)."""
        if self.poses is None:
            return None
        if isinstance(self.poses, dict):
            t = np.linspace(0.0, 1.0, self.poses["points"])[:, None]
            a, b = np.asarray(self.poses["from"]), np.asarray(self.poses["to"])
            return a + t * (b - a)
        return np.asarray(self.poses, dtype=float)

    @property
    def task_axis(self) -> str:
        return self.axis or ("X" if self.kind == "two-link" else "z")
