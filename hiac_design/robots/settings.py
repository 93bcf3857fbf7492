"""The ``[robot]`` section of a configuration: which robot is in the loop, and its parameters.

``kind = "two-link"``: the arm of Section 4 (Table I defaults for every key left out).
``kind = "urdf"``: a robot from a URDF description (``model`` or ``path``, ``frame``, ``q0``,
``axis``, ``task``) — read and validated here; the rigid-body library behind it is not part
of this release, so commands that need it say so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import as_count, as_scalar, as_vector
from ..exceptions import NotApplicableError, ParameterError
from ..params import _Section

__all__ = ["KINDS", "RobotSettings"]

KINDS = ("two-link", "urdf")
_TWO_LINK = ("link_masses", "estimated_link_masses", "link_lengths", "joint_viscous_friction",
             "joint_coulomb_friction", "start")
_URDF = ("model", "path", "frame", "q0", "task")


@dataclass(frozen=True, eq=False)
class RobotSettings(_Section):
    """``[robot]``: see the module notes. ``None`` means "the robot's default"."""

    section: ClassVar[str] = "robot"
    kind: str = "two-link"
    link_masses: tuple[float, float] | None = None
    estimated_link_masses: tuple[float, float] | None = None
    link_lengths: tuple[float, float] | None = None
    joint_viscous_friction: float | None = None
    joint_coulomb_friction: float | None = None
    start: tuple[float, float] = (-0.9, 0.5)
    noise_std: float = 0.1
    seed: int = 0
    axis: str | None = None
    model: str | None = None
    path: str | None = None
    frame: str | None = None
    q0: tuple[float, ...] | None = None
    task: str = "position"

    def __post_init__(self) -> None:
        k = self.key
        if self.kind not in KINDS:
            raise ParameterError(f"must be one of {', '.join(KINDS)}, got {self.kind!r}",
                                 parameter=k("kind"))
        other = _URDF if self.kind == "two-link" else _TWO_LINK
        for name in other:
            if name != "start" and getattr(self, name) is not None and \
                    getattr(self, name) != "position":
                raise ParameterError(f"is a key of kind = "
                                     f"\"{'urdf' if self.kind == 'two-link' else 'two-link'}\""
                                     f", not of {self.kind!r}", parameter=k(name))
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

    def build(self):
        """The robot object (:class:`~hiac_design.robots.two_link.TwoLinkArm`)."""
        from .two_link import TwoLinkArm

        if self.kind == "urdf":
            raise NotApplicableError(
                "URDF robots need a rigid-body dynamics library that this release does not "
                "ship yet; use kind = \"two-link\"", parameter="robot.kind")
        kw = {n: getattr(self, n) for n in ("link_masses", "estimated_link_masses",
                                           "link_lengths", "joint_viscous_friction",
                                           "joint_coulomb_friction")
              if getattr(self, n) is not None}
        return TwoLinkArm(**kw)

    def configuration(self, robot) -> np.ndarray:
        """q0: the configured joint angles, or the start point by inverse kinematics."""
        if self.q0 is not None:
            return np.asarray(self.q0, dtype=float)
        return robot.inverse_kinematics(self.start)

    @property
    def task_axis(self) -> str:
        return self.axis or ("X" if self.kind == "two-link" else "z")
