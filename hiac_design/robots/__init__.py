"""Robots in the loop: the robot interface, the two-link arm of Section 4, and the per-axis
implementation model taken from a robot (docs/models.md)."""

from .base import AxisParameters, Robot, axis_parameters
from .two_link import TwoLinkArm, derive_two_link, printed_63

__all__ = ["AxisParameters", "Robot", "TwoLinkArm", "axis_parameters", "derive_two_link",
           "printed_63"]
