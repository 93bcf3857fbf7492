"""The control laws' old home: they live with their controllers now
(:mod:`hiac_design.controllers`); the old names warn and are removed in 0.3.0."""

from __future__ import annotations

from ..._deprecation import moved

__all__: list[str] = []

__getattr__ = moved(__name__, ("cartesian_impedance_law", "control_law",
                               "ros2_admittance_law"), "hiac_design.controllers")
