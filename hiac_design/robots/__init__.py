"""Robots in the loop: the robot interface, the two-link arm, URDF robots, their axis model.

The two-link arm is Section 4's; URDF robots run through Pinocchio (the Franka Panda of
Section 5); the per-axis implementation model is taken from a robot (docs/models.md,
section 4)."""

from .base import AxisParameters, Robot, axis_parameters
from .two_link import TwoLinkArm, derive_two_link, printed_63
from .urdf import UrdfRobot  # Pinocchio is imported when a URDF robot is built, not here

__all__ = ["AxisParameters", "Robot", "TwoLinkArm", "UrdfRobot", "axis_parameters",
           "derive_two_link", "printed_63"]
