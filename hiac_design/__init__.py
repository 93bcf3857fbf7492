"""hiac_design — design and verification of hybrid impedance and admittance control (HIAC).

Stage 1 (:mod:`hiac_design.stage1`): the optimal target impedance by LQR or ADP.
Stage 2 (:mod:`hiac_design.stage2`): its switched implementation, stability and duty cycle.
"""

from .config import Config, default_config, load_config, parse_config
from .exceptions import (
    ConfigError,
    ConvergenceError,
    HiacError,
    NotApplicableError,
    NotStabilizingError,
    ParameterError,
    RankConditionError,
    ShapeError,
    SolverError,
)
from .params import (
    Adaptation,
    Cost,
    DutyMapSettings,
    Environment,
    Exploration,
    Implementation,
    InnerLoop,
    Reference,
    Signoff,
    Switching,
    Target,
)
from .stage1.lqr import LqrResult, TargetImpedance, lqr_target, solve_are, target_from_gain
from .stage1.model import Stage1Model, stage1_model
from .stage1.stiffness import (
    desired_stiffness,
    environment_stiffness,
    environment_stiffness_matrix,
)

__version__ = "0.1.0"

__all__ = [
    "Adaptation", "Config", "ConfigError", "ConvergenceError", "Cost", "DutyMapSettings",
    "Environment", "Exploration", "HiacError", "Implementation", "InnerLoop", "LqrResult",
    "NotApplicableError", "NotStabilizingError", "ParameterError", "RankConditionError",
    "Reference", "ShapeError", "Signoff", "SolverError", "Stage1Model", "Switching", "Target",
    "TargetImpedance", "__version__", "default_config", "desired_stiffness",
    "environment_stiffness", "environment_stiffness_matrix", "load_config", "lqr_target",
    "parse_config", "solve_are", "stage1_model", "target_from_gain",
]
