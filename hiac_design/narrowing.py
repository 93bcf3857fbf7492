"""What must be measured better: the uncertainty box narrowed one quantity at a time.

When no design passes (:func:`hiac_design.gain_design.design_gains`), :func:`narrowing`
finds, for each interval of the box alone, the widest range about its middle (bisection on
its half-width, the others kept) for which a design passes: "measure viscous_friction to
[0.33, 0.47] (today [0.2, 0.8]) and a design signs off". Where the goal that binds is one
the box does not enter (:data:`NOT_THE_BOX`: the target's optimality, the nominal model's
goals), no narrowing can help, and each quantity says so without a bisection.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from .config import Config
from .gain_design import GainDesign, Judgement, design_gains, judge
from .params import DISCRETE_BOX

__all__ = ["BOX_GOALS", "NOT_THE_BOX", "narrowing"]

# the goals the uncertainty box enters (a narrowing can only help where one of them binds)
BOX_GOALS = frozenset(("sampled stability over the uncertainty box",
                       "α* robust over the uncertainty box"))
# ... and the goals it does not: judged at the nominal values whatever the box
NOT_THE_BOX = frozenset(("target optimality", "chosen α against α*",
                         "sampled implementation stability", "nominal stability (52)"))


def _with_box_range(cfg: Config, key: str, rng: list) -> Config:
    """``cfg`` with ``[signoff] key = rng`` (a box quantity's range: the others kept)."""
    from .config import config_from_dict

    data = cfg.to_dict()
    data["signoff"][key] = list(rng)
    return config_from_dict(data)


def narrowing(cfg: Config, design: GainDesign, *, steps: int = 5, refine: int = 30,
              evaluate: Callable[[Config, dict], Judgement] | None = None
              ) -> list[dict]:
    """For each interval of the box alone, the widest range about its middle (bisection on
    its half-width, ``steps`` halvings, the others kept) for which a design passes — a
    refinement from ``design``'s best at each width. Returns one dict per quantity:
    {key, today, range (None: no width passes), design (the values that pass there)}."""
    from .design import resolve
    from .exceptions import HiacError

    evaluate = evaluate or judge
    d = resolve(cfg)
    out = []
    binding = design.best.binding
    blind = binding in NOT_THE_BOX  # a goal the box does not enter: nothing to bisect
    for key, (lo, hi) in d.box.ranges.items():
        if key in DISCRETE_BOX or hi <= lo:
            continue
        if blind:
            out.append({"key": key, "today": [lo, hi], "range": None, "design": None,
                        "why": f"the goal that binds ({binding}) does not depend on the box: "
                               "no narrowing of it helps"})
            continue
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        whole = key == "force_delay_samples"

        def at(f: float, key=key, mid=mid, half=half, whole=whole):
            a, b = mid - f * half, mid + f * half
            if whole:
                a, b = math.ceil(a - 1e-9), math.floor(b + 1e-9)
            try:
                narrowed = _with_box_range(cfg, key, [a, b])
            except HiacError as exc:  # a range [signoff] does not take (a negative friction)
                return (a, b), Judgement(dict(design.best.values), None, False, -math.inf,
                                         math.inf, reason=str(exc))
            got = design_gains(narrowed, candidates=1, refine=refine, seed=design.seed,
                               start=design.best.values,
                               evaluate=evaluate) if design.space else None
            best = got.best if got is not None else evaluate(narrowed, design.best.values)
            return (a, b), best

        good, f_lo, f_hi = None, 0.0, 1.0
        for _ in range(steps):
            f = 0.5 * (f_lo + f_hi)
            rng, best = at(f)
            if best.passes:
                good, f_lo = (rng, best), f
            else:
                f_hi = f
        if good is None:  # the nominal value itself
            rng, best = at(0.0)
            good = (rng, best) if best.passes else None
        out.append({"key": key, "today": [lo, hi],
                    "range": None if good is None else list(good[0]),
                    "design": None if good is None else good[1].values,
                    "why": None if good is not None else (best.reason or None)})
    return out
