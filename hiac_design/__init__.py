"""hiac_design — design and verification of hybrid impedance and admittance control (HIAC).

The public API, flat: every name in ``__all__`` is importable from ``hiac_design``.

- Configuration and the resolved design: :func:`load_config`, :func:`resolve` →
  :class:`Design` (the target, α, per-axis models, stiffness grid, n-DOF policy).
- Stage 1 (:mod:`hiac_design.stage1`): the stage-1 model (22)–(24), the LQR-optimal target
  (27), the stiffness formula (61), ADP (Algorithm 1).
- Stage 2 (:mod:`hiac_design.stage2`): the switched error system (49)–(53), the
  implementation model, sweeps, the duty-cycle map, certificates and tuning.
- Sign-off: :func:`run_signoff`.

Names are loaded on first use (PEP 562), so ``import hiac_design`` and the light commands
stay fast; the heavy libraries (cvxpy, casadi, xarray, matplotlib) load with the engines
that need them.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# name -> module that defines it (relative to this package)
_EXPORTS: dict[str, str] = {}
for _module, _names in {
    ".config": "Config Cost DutyMapSettings Implementation RobotSettings Signoff Switching "
               "config_from_dict default_config load_config parse_config",
    ".design": "Design axis_models resolve robot_of",
    ".exceptions": "ConfigError ConvergenceError HiacError NotApplicableError "
                   "NotStabilizingError ParameterError RankConditionError ShapeError "
                   "SolverError",
    ".params": "Adaptation Environment Exploration InnerLoop Reference Target",
    ".stage1.model": "Stage1Model stage1_model",
    ".stage1.lqr": "AreSolution LqrResult TargetImpedance lqr_target solve_are "
                   "target_from_gain",
    ".stage1.stiffness": "desired_stiffness environment_stiffness environment_stiffness_matrix",
    ".stage1.adp_study": "adp_error_study",
    ".stage1.data": "AdpData data_from_samples sample_experiment simulate_data",
    ".stage1.adp": "AdpResult ImpedanceAdaptation adapt_impedance learn transition_is_hurwitz",
    ".stage1.logs": "load_samples_csv",
    ".stage2.switched": "DiscreteEquivalent SwitchedSystem Verdict classify "
                        "discrete_equivalent period_map switched_system",
    ".stage2.sweeps": "SweepResult stiffness_grid",
    ".stage2.regions": "sweep_nominal",
    ".stage2.implementation": "AxisModel CostResult Evaluation LoopResult evaluate "
                              "evaluate_batch loop_period_map period_maps simulate_loop "
                              "snap_alpha spectral_radii sweep_implementation",
    ".stage2.implementation.coupled": "CoupledAxes CoupledResult coupled_period_map "
                                      "coupled_sample_maps coupled_stability",
    ".robots.coupling": "TaskCoupling coupled_axes task_coupling",
    ".stage2.duty_map": "DutyCycleChoice DutyMap NonlinearDutyCycles duty_map lqr_axes "
                        "nonlinear_duty_cycles optimal_alpha",
    ".stage2.certify": "Certificate certify_implementation certify_nominal",
    ".stage2.tune": "TuneResult TuneSearch tune_inner_loop tune_with_period worst_case",
    ".signoff": "Check SignoffReport run_signoff",
}.items():
    for _name in _names.split():
        _EXPORTS[_name] = _module
del _module, _names, _name

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    if name == "RegionResult":  # the first release's name of SweepResult, kept for a release
        import warnings

        from ._deprecation import REMOVED_IN

        warnings.warn(f"hiac_design.RegionResult is deprecated and is removed in {REMOVED_IN}; "
                      "use SweepResult", DeprecationWarning, stacklevel=2)
        name = "SweepResult"
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'hiac_design' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
