"""ADP engine (Algorithm 1, Jiang & Jiang 2012): the public entry point.

The implementation lives in :mod:`hiac_design.stage1.adp`; this module re-exports it so that
``hiac_design.adp.simulate_data`` and ``hiac_design.adp.learn`` read as the method does.
"""

from .stage1.adp import (
    AdpData,
    AdpResult,
    ImpedanceAdaptation,
    adapt_impedance,
    data_from_samples,
    learn,
    load_samples_csv,
    required_rank,
    sample_experiment,
    simulate_data,
    transition_gain,
    transition_is_hurwitz,
    transition_noise,
)
from .stage1.adp_study import adp_error_study

__all__ = [
    "AdpData", "AdpResult", "ImpedanceAdaptation", "adapt_impedance", "adp_error_study",
    "data_from_samples",
    "learn", "load_samples_csv", "required_rank", "sample_experiment", "simulate_data",
    "transition_gain", "transition_is_hurwitz", "transition_noise",
]
