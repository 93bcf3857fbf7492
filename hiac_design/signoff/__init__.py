"""Controller-gain sign-off: every check a reviewer needs before gains go onto a robot.

- :mod:`.checks` — the checks (stage 1, ADP, stage 2, the uncertainty box);
- :mod:`.report` — the report object, ``run_signoff`` and the written report;
- :mod:`.export` — the signed gains;
- :mod:`.controllers` — their files for the controllers people run (the toolbox's HIAC node,
  ros2_controllers' admittance_controller, a Franka-style Cartesian impedance controller).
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
from .controllers import export_file
from .export import gains
from .report import SignoffReport, run_signoff

__all__ = ["ADP_LIMIT", "ALPHA_J2_LIMIT", "ARE_LIMIT", "GRID_POINTS", "TARGET_GAP_LIMIT",
           "export_file", "gains", "not_applicable"]
