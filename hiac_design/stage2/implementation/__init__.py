"""The implementation model (docs/models.md): the sampled-data loop where the duty cycle matters.

- :mod:`.model` — one axis (:class:`AxisModel`), the schedule (:func:`snap_alpha`) and the
  per-sample maps;
- :mod:`.loop` — the reference: the controller run sample by sample;
- :mod:`.evaluator` — the fast exact evaluator: period maps, J2 (60) and ρ;
- :mod:`.sweep` — stability sweeps over α, δ, gains, stiffness, delay and inertia estimate;
- :mod:`.coupled` — several task axes of one robot as one loop (the apparent-mass matrix).

Every function here takes axis models, never a configuration: a configuration becomes axis
models in :func:`hiac_design.design.resolve`.
"""

from .coupled import (
    CoupledAxes,
    CoupledResult,
    coupled_period_map,
    coupled_sample_maps,
    coupled_stability,
)
from .evaluator import (
    CostResult,
    Evaluation,
    evaluate,
    evaluate_batch,
    period_map_homogeneous,
    period_maps,
    spectral_radii,
    spectral_radius_batch,
)
from .layout import initial_state, reference_generator, reference_map, tracking_transform
from .loop import LoopResult, loop_period_map, simulate_loop
from .maps import sample_maps
from .model import AxisModel, alpha_index, snap_alpha
from .sweep import IMPLEMENTATION_SWEEPABLE, sweep_implementation

__all__ = ["IMPLEMENTATION_SWEEPABLE", "alpha_index", "initial_state", "period_map_homogeneous",
           "reference_generator", "reference_map", "sample_maps", "spectral_radius_batch",
           "tracking_transform"]
