"""Controller-gain sign-off: every check a reviewer needs before gains go onto a robot.

- :mod:`.checks` — the checks (stage 1, ADP, stage 2, the uncertainty box);
- :mod:`.report` — the report object, ``run_signoff`` and the written report;
- :mod:`.export` — the signed gains and their exports (JSON, ROS 2 YAML).
"""

from .checks import (
    ADP_LIMIT,
    ALPHA_J2_LIMIT,
    ARE_LIMIT,
    GRID_POINTS,
    TARGET_GAP_LIMIT,
    Check,
    not_applicable,
)
from .export import gains, ros2_parameters
from .report import SignoffReport, run_signoff

__all__ = ["ADP_LIMIT", "ALPHA_J2_LIMIT", "ARE_LIMIT", "GRID_POINTS", "TARGET_GAP_LIMIT",
           "Check", "SignoffReport", "gains", "not_applicable", "ros2_parameters",
           "run_signoff"]
