"""ADP engine (Algorithm 1, Jiang & Jiang 2012): the public entry point.

The implementation lives in :mod:`hiac_design.stage1.adp`; this module re-exports it so that
``hiac_design.adp.simulate_data`` and ``hiac_design.adp.learn`` read as the method does.
"""

# the first release's names, which hiac_design lists (hiac_design.learn, ...); the three below
# are listed here
from .stage1.adp import (
    AdpResult,
    ImpedanceAdaptation,
    adapt_impedance,
    learn,
    transition_gain,
    transition_is_hurwitz,
    transition_noise,
)
from .stage1.adp_study import adp_error_study
from .stage1.data import AdpData, data_from_samples, required_rank, sample_experiment, simulate_data
from .stage1.logs import load_samples_csv

__all__ = ["required_rank", "transition_gain", "transition_noise"]
