"""Design, not only verify: HIAC gains that pass the sign-off over its box (DESIGN 2.18).

systune for this problem. The free parameters are the controller's tunable ones
(:mod:`hiac_design.tunables`: the duty cycle α, the switching period δ in whole samples, the
inner loop L_p, L_v and, where the file fixes a ``[target]``, its C_d, K_d, K'_d at the
user's H_d), narrowed by ``[design] fixed`` and ``bounds``. The goals are the sign-off's
own checks, over the same box with the same semantics (:func:`judge`):

- **hard** (never traded): the sampled implementation model stable over the stiffness range
  at the chosen α, the box stable at every corner x the range's ends and on its interior grid
  (the sign-off's :func:`~hiac_design.stage2.robust.box_stability` grid), the nominal model
  (52) stable where the controller switches, and the decay rate where ``[signoff]
  min_decay_rate`` asks for one; each "stable" is ρ < 1 − tol, so marginal never passes;
- **soft**: the worst of the performance checks, each normalised by its limit (the target's
  cost gap, J2(α) against α*, α* over the box): a value ≤ 1 passes them all.

The duty cycle is not a search dimension: every candidate is evaluated at every α = j/N at
once (the period maps are batched over α), and takes the α with the least soft goal among
those that meet every hard one. The search has two stages:

- **global**: a scrambled Sobol sample of the other parameters (scipy.stats.qmc, seeded;
  the configured point included; on a cluster one task per candidate). Where the target is
  searched, the target-optimality goal is computed first from the target alone
  (:func:`~hiac_design._search.target_screen`, microseconds: no period map), on a pool
  2**SCREEN_BITS times the sample, and the sample is the pool's points that goal lets pass,
  in the pool's order: a candidate it fails cannot pass, and on the embedded default 94 % of
  the cube fails it;
- **local**: Hooke–Jeeves pattern searches (:mod:`hiac_design._search`) from the
  best distinct candidates in turn, then from the best found at a finer step; a point the
  target goal alone shows cannot improve on the current one is not judged.

Two hard goals cost too much for every candidate: the robot's checks (its own period map at
every pose, where ``[robot]`` is configured) and passivity (where ``[signoff] passivity =
true``). They are the sign-off's own providers (:data:`COSTLY`), run on a shortlist — the
best candidates in the search's order, each distinct — until one passes them
(:func:`costly_goals`); a candidate that fails one is not the design. The certificates are
not searched: the result is signed off by the sign-off itself (``hiac-design design`` runs
it on the file it writes), and a design is called passing only when that sign-off passes.

When none passes, :func:`hiac_design.narrowing.narrowing` finds, for each interval of the box
alone, the widest range for which a design passes: what must be measured better.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from dataclasses import replace as _replace

import numpy as np

from .config import Config
from .stage2.switched import DEFAULT_TOL, Verdict, classify
from .tunables import DUTY_CYCLE, config_change, configured_values, search_space

__all__ = ["COSTLY", "GainDesign", "Judgement", "costly_goals", "costly_providers",
           "design_gains", "judge"]

# the sign-off's limits (signoff/checks.py), the normalisers of the soft goal
TARGET_GAP_LIMIT = 0.10
ALPHA_J2_LIMIT = 0.10
# the sign-off's providers too costly for every candidate, run on a shortlist (module notes)
COSTLY = ("robot", "passivity")
SHORTLIST = 4  # distinct candidates that pass the other goals, tried in the search's order
# the search (design_gains): the target goal screens a Sobol pool 2**SCREEN_BITS times the
# sample; the local stage spends PER_START evaluations per start, on START_SHARE of its
# budget, down to COARSE_STEP of the unit cube, the rest from the best down to FINE_STEP
SCREEN_BITS = 4
PER_START = 40
START_SHARE = 0.7
COARSE_STEP = 0.025
FINE_STEP = 0.01


_SOFT_CAP = 1e6      # a soft goal past this (or inf) ranks as this
_HARD_MISSED = 1e7   # the least objective of a candidate that misses a hard goal


@dataclass(frozen=True)
class Judgement:
    """One candidate judged by the sign-off's goals (see the module notes).

    Attributes
    ----------
    values : the candidate's keys (dotted) and values, the chosen duty cycle included.
    alpha : the duty cycle chosen (None: no α meets every hard goal).
    feasible : every hard goal met at ``alpha``.
    margin : 1 − the largest ρ of the hard goals at ``alpha`` (at the best α if none is
        feasible: how far the candidate is from it).
    soft : the worst performance check over its limit at ``alpha`` (inf: none applies there).
    goals : each performance check's value over its limit at ``alpha``.
    binding : the goal that decides: the worst performance check, or the hard goal missed.
    reason : why a candidate could not be evaluated (an invalid configuration), else "".
    costly : the costly goal it missed (:func:`costly_goals`: "robot: …"), where it was
        shortlisted and missed one, else "".
    """

    values: dict
    alpha: float | None
    feasible: bool
    margin: float
    soft: float
    goals: dict = field(default_factory=dict)
    binding: str = ""
    reason: str = ""
    costly: str = ""

    @property
    def passes(self) -> bool:
        return self.feasible and self.soft <= 1.0 and not self.costly

    @property
    def objective(self) -> float:
        """What the search minimises: among designs that pass every goal the least ρ (−margin,
        in [−1, 0): once every check passes, the most stable one); else the soft goal where
        the hard ones hold (> 1, at most :data:`_SOFT_CAP`), else :data:`_HARD_MISSED` plus
        how far the hard ones are missed: above every soft goal, however bad (hard goals
        are never traded for soft ones; a feasible candidate 14× over a performance limit
        still ranks before one that misses stability by 10⁻⁴)."""
        if self.passes:
            return -self.margin
        if self.feasible:
            return min(self.soft, _SOFT_CAP)
        return _HARD_MISSED + (min(max(0.0, -self.margin), _SOFT_CAP)
                               if np.isfinite(self.margin) else _SOFT_CAP)


def _rho_grid(models, alphas) -> np.ndarray:
    """ρ of many axes at every α, batched by what a batch must share."""
    from .stage2.implementation import spectral_radius_batch

    out = np.empty((len(models), len(alphas)))
    groups: dict[tuple, list[int]] = {}
    for i, a in enumerate(models):
        groups.setdefault(a.batch_key, []).append(i)
    for idx in groups.values():
        out[idx] = spectral_radius_batch([models[i] for i in idx], alphas)
    return out


def judge(cfg: Config, values: Mapping[str, float] | None = None, *,
          tol: float = DEFAULT_TOL) -> Judgement:
    """``cfg`` with ``values`` (dotted keys) judged by the sign-off's goals at every duty
    cycle j/N, and the duty cycle chosen (see the module notes)."""
    # a candidate far from stable overflows in its period maps: that is its verdict (ρ = inf,
    # not stable), never a warning on the user's terminal
    with np.errstate(all="ignore"):
        return _judge(cfg, values, tol=tol)


def _allowed_alphas(cfg: Config, d, grid: np.ndarray) -> np.ndarray:
    """The duty cycles of ``grid`` this design may run: a controller that does not switch
    its one; a fixed duty cycle its own; ``[design] bounds`` theirs; else every one."""
    fixed_alpha = cfg.design is not None and DUTY_CYCLE in cfg.design.fixed
    if not d.switches:
        return np.abs(grid - d.alpha_snapped) < 1e-12
    if fixed_alpha or (cfg.design is not None and DUTY_CYCLE in cfg.design.bounds):
        a_lo, a_hi = ((d.alpha_snapped, d.alpha_snapped) if fixed_alpha
                      else cfg.design.bounds[DUTY_CYCLE])
        return (grid >= a_lo - 1e-12) & (grid <= a_hi + 1e-12)
    return np.ones(grid.size, dtype=bool)


def _judge(cfg: Config, values, *, tol: float) -> Judgement:
    from .design import resolve
    from .exceptions import HiacError
    from .stage2.robust import box_points, box_sensitivity

    values = dict(values or {})
    try:
        c = cfg.with_keys(config_change(cfg, {k: v for k, v in values.items()
                                              if k != DUTY_CYCLE}))
        d = resolve(c)
        axes = list(d.axes)
    except HiacError as exc:
        return Judgement(values, None, False, -math.inf, math.inf, reason=str(exc))
    N = axes[0].N
    grid = np.arange(N + 1) / N
    lo, hi = d.stiffness_range
    ks = d.stiffness_grid("stiffness_sweep")
    hard = {"sampled implementation stability": _rho_grid(
        [a.with_(Gm=float(k)) for a in axes for k in ks], grid).max(axis=0)}
    box = d.box
    if not box.empty:  # the corners, then the grid inside, each at the α still stable only
        _, corners, _, inside = box_points(axes, box, stiffness=(lo, hi))  # the sign-off's
        worst = hard["sampled implementation stability"].copy()
        for models in (corners, inside):
            live = np.flatnonzero([classify(float(r), tol=tol) is Verdict.STABLE
                                   for r in worst])
            if live.size:
                worst[live] = np.maximum(worst[live],
                                         _rho_grid(models, grid[live]).max(axis=0))
        hard["sampled stability over the uncertainty box"] = worst
    if d.switches:
        from .stage2.regions import sweep_nominal

        nom = sweep_nominal(d.target, d.environment, d.inner_loop, grids={"Gm": ks},
                            alpha=0.5, delta=d.period)  # (52) does not depend on α
        hard["nominal stability (52)"] = np.full(N + 1, float(nom.spectral_radius.max()))
    need = cfg.signoff.min_decay_rate
    rho = np.max(np.vstack(list(hard.values())), axis=0)
    ok = np.array([classify(float(r), tol=tol) is Verdict.STABLE for r in rho])
    if need is not None:  # −ln ρ/δ of the implementation model at least the rate asked
        with np.errstate(divide="ignore"):
            sigma = -np.log(hard["sampled implementation stability"]) / d.period
        ok &= sigma >= need
    allowed = _allowed_alphas(cfg, d, grid)
    ok &= allowed
    goals = {}
    if not ok.any():  # no α meets the hard goals: the soft ones do not decide anything
        # the least ρ among the duty cycles it may run (a non-switching controller's own α:
        # never one it cannot run, which its file would refuse)
        j = int(np.flatnonzero(allowed)[np.argmin(rho[allowed])])
        return Judgement({**values, DUTY_CYCLE: float(grid[j])}, None, False,
                         float(1.0 - rho[j]), math.inf, {},
                         max(hard, key=lambda g: hard[g][j]))
    if cfg.target is not None:
        goals["target optimality"] = np.full(N + 1, _target_gap(c, d) / TARGET_GAP_LIMIT)
    if d.switches:
        J = np.asarray(d.alpha_choice.J2_raw, dtype=float).sum(axis=0)
        st = np.asarray(d.alpha_choice.stable, dtype=bool)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            best = np.min(J[st]) if st.any() else np.nan
            goals["chosen α against α*"] = np.where(st, J / best - 1, np.inf) / ALPHA_J2_LIMIT
        if not box.empty:
            sens = [box_sensitivity(a, box, horizon=d.horizon) for a in axes]
            goals["α* robust over the uncertainty box"] = np.max(
                [s.worst_by_alpha for s in sens], axis=0) / ALPHA_J2_LIMIT
    soft = (np.max(np.vstack(list(goals.values())), axis=0) if goals
            else np.zeros(N + 1))
    soft = np.where(np.isfinite(soft), soft, np.inf)
    # the least soft goal, then the least sum of the goals, then the least ρ
    total = np.sum(np.vstack(list(goals.values())), axis=0) if goals else np.zeros(N + 1)
    j = int(np.flatnonzero(ok)[np.lexsort((rho[ok], total[ok], soft[ok]))[0]])
    a = float(grid[j])
    return Judgement({**values, DUTY_CYCLE: a}, a, True, float(1.0 - rho[j]), float(soft[j]),
                     {g: float(v[j]) for g, v in goals.items()},
                     max(goals, key=lambda g: goals[g][j]) if goals else "")


def _target_gap(cfg: Config, d) -> float:
    """J1(fixed target)/J1(LQR) − 1, as the sign-off's target-optimality check."""
    from ._search import cost_gap

    return cost_gap(d.lqr, cfg.adaptation, cfg.target)


@dataclass(frozen=True, eq=False)
class GainDesign:
    """The design's result: the best candidate, every candidate evaluated, the search's
    honesty (how many, how many met the hard goals, the spread of the soft goal).

    ``.plot()`` draws the trade-off: the soft goal against the stability margin of every
    candidate that met the hard goals, the result marked.
    """

    best: Judgement
    candidates: tuple          # every Judgement, in the order evaluated
    space: tuple               # the Tunables searched
    fixed: dict                # the configured values of what was not searched
    seed: int
    shortlist: tuple = ()      # the Judgements the costly goals ran on, in order
    screened: int = 0          # Sobol points the target goal alone left out (not judged)

    @property
    def passed(self) -> bool:
        return self.best.passes

    @property
    def change(self) -> dict:
        """The designed keys and values (what ``OUT/config.toml`` changes)."""
        return dict(self.best.values)

    @property
    def feasible(self) -> int:
        return sum(c.feasible for c in self.candidates)

    def summary(self) -> dict:
        soft = np.array([c.soft for c in self.candidates if c.feasible])
        return {"candidates": len(self.candidates), "screened_out": self.screened,
                "feasible": self.feasible,
                "passing": sum(c.passes for c in self.candidates),
                "best_soft": self.best.soft if self.best.feasible else None,
                "soft_quartiles": (np.quantile(soft[np.isfinite(soft)], [0.25, 0.5, 0.75])
                                   .tolist() if np.isfinite(soft).any() else None),
                "binding": self.best.binding, "seed": self.seed,
                "costly_goals": [{"values": j.values, "passed": not j.costly,
                                  "missed": j.costly or None} for j in self.shortlist],
                "space": [{"key": t.key, "low": t.low, "high": t.high,
                           "scale": "log" if t.log else "linear"} for t in self.space]}

    def plot(self, *, ax=None):
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
        ok = [c for c in self.candidates if c.feasible and np.isfinite(c.soft)]
        if ok:
            ax.scatter([c.margin for c in ok], [c.soft for c in ok], s=12, alpha=0.6,
                       label=f"{len(ok)} candidates meeting every hard goal")
        if self.best.feasible and np.isfinite(self.best.soft):
            ax.scatter([self.best.margin], [self.best.soft], marker="*", s=160, color="C3",
                       label="the design", zorder=3)
        ax.axhline(1.0, color="r", ls=":", label="soft goal met (≤ 1)")
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xlabel("stability margin 1 − max ρ (the hard goals)")
        ax.set_ylabel("worst performance check / its limit")
        ax.set_title(f"{len(self.candidates)} candidates, seed {self.seed}", fontsize=9)
        ax.legend(fontsize=7)
        return ax


def _judged(u, *, cfg: Config, space, evaluate) -> Judgement:
    """One candidate of the unit cube judged (a cluster's task)."""
    return evaluate(cfg, {t.key: t.value(x) for t, x in zip(space, u, strict=True)})


def _shortlisted(cfg: Config, ranked: list, costly) -> tuple[Judgement, tuple]:
    """The best of ``ranked`` that also meets the costly goals (module notes), and the
    shortlist they ran on; the first of it where none of :data:`SHORTLIST` does."""
    tried: list[Judgement] = []
    for j in ranked:
        if not j.passes or len(tried) >= SHORTLIST:
            break
        if any(j.values == t.values for t in tried):
            continue
        ok, why = costly(cfg, j.values)
        tried.append(j if ok else _replace(j, costly=why))
        if ok:
            return j, tuple(tried)
    return (tried[0] if tried else ranked[0]), tuple(tried)


def design_gains(cfg: Config, *, candidates: int = 128, refine: int = 160, seed: int = 0,
                 progress: bool = False, start: Mapping[str, float] | None = None,
                 evaluate: Callable[[Config, dict], Judgement] | None = None,
                 costly: Callable[[Config, dict], tuple[bool, str]] | None = None
                 ) -> GainDesign:
    """Search ``cfg``'s free parameters for gains that pass its sign-off (module notes).

    Parameters
    ----------
    cfg : the configuration (its ``[design]`` narrows the search).
    candidates : the global stage's Sobol sample (rounded up to a power of two), beside the
        configured point.
    refine : the local stage's evaluations at most: Hooke–Jeeves pattern searches
        (:func:`~hiac_design._search.pattern_search`) from the best distinct
        candidates in turn, PER_START each, then from the best found at a fine step.
    seed : the Sobol sample's scrambling seed.
    progress : a progress bar on stderr.
    start : a point to start from beside the configured one (a previous design's values).
    evaluate : the judge (default :func:`judge`).
    costly : the costly goals (default :func:`costly_goals`), run on the shortlist.

    Returns
    -------
    GainDesign
    """
    from ._progress import bar as tqdm
    from ._search import screened_sample, target_screen
    from .compute import current_executor, each
    from .config.sections import check_candidates

    check_candidates(candidates, parameter="candidates")  # bounded before any judge runs
    evaluate = evaluate or judge
    space = search_space(cfg)
    configured = configured_values(cfg, space)
    screen = target_screen(cfg, space, limit=TARGET_GAP_LIMIT) if space else None
    seen: list[Judgement] = []
    bar = tqdm(total=0, desc="design", unit="candidate", disable=not progress, leave=False)

    def run(u) -> Judgement:
        j = _judged(u, cfg=cfg, space=space, evaluate=evaluate)
        seen.append(j)
        bar.update(1)
        return j

    def unit(values) -> np.ndarray:
        return np.array([t.unit(min(max(float(values.get(t.key, configured[t.key])), t.low),
                                    t.high)) for t in space])

    run(unit(configured))
    if start is not None:
        run(unit(start))
    screened = 0
    if space:
        bits = max(1, math.ceil(math.log2(max(candidates, 1))))
        points, screened = screened_sample(space, bits=bits, seed=seed, screen=screen,
                                           extra_bits=SCREEN_BITS)
        if current_executor() is None:
            for u in points:
                run(u)
        else:  # a cluster: one task per candidate, in the sample's order
            for j in each(_judged, list(points), cfg=cfg, space=space, evaluate=evaluate):
                seen.append(j)
                bar.update(1)

        def skip(u, current: float) -> bool:  # cannot improve: the target goal alone says so
            return current < _HARD_MISSED and screen(
                {t.key: t.value(x) for t, x in zip(space, u, strict=True)}) > max(current, 1.0)

        _local_stage(lambda u: run(u).objective, unit, seen, refine=int(refine),
                     skip=skip if screen is not None else None)
    bar.close()
    ranked = sorted(seen, key=lambda j: (j.objective, j.soft))  # stable: the first evaluated
    if costly is None and not costly_providers(cfg):
        best, shortlist = ranked[0], ()
    else:
        best, shortlist = _shortlisted(cfg, ranked, costly or costly_goals)
    return GainDesign(best, tuple(seen), tuple(space),
                      {k: v for k, v in configured.items()
                       if k not in {t.key for t in space}},
                      int(seed), shortlist, screened)


def _local_stage(objective, unit, seen: list, *, refine: int, skip) -> None:
    """The local stage (module notes): Hooke–Jeeves pattern searches from the best distinct
    candidates of ``seen`` in turn, PER_START evaluations each down to COARSE_STEP, on
    START_SHARE of ``refine``; then from the best found down to FINE_STEP with the rest.
    Every evaluation goes through ``objective``, which appends to ``seen``."""
    from ._search import pattern_search

    left, tried = refine, []
    for j in sorted(seen, key=lambda j: j.objective):  # the best distinct starts in turn
        if left <= refine * (1 - START_SHARE) or left <= 0:
            break
        if any(j.values == t for t in tried):
            continue
        tried.append(j.values)
        left -= pattern_search(objective, unit(j.values), budget=min(PER_START, left),
                               min_step=COARSE_STEP, skip=skip)[2]
    if left > 0:  # then from the best found, at a fine step
        best = min(seen, key=lambda j: j.objective)
        pattern_search(objective, unit(best.values), budget=left, step=COARSE_STEP,
                       min_step=FINE_STEP, skip=skip)


def costly_providers(cfg: Config) -> list:
    """The sign-off's providers of :data:`COSTLY` that apply to ``cfg``."""
    from .signoff.providers import PROVIDERS

    wanted = {"robot": cfg.robot is not None, "passivity": bool(cfg.signoff.passivity)}
    return [p for p in PROVIDERS if p.stage in COSTLY and wanted[p.stage]]


def costly_goals(cfg: Config, values: Mapping[str, float]) -> tuple[bool, str]:
    """The sign-off's providers of :data:`COSTLY` that apply to ``cfg`` (a ``[robot]``
    section; ``[signoff] passivity = true``), run on ``cfg`` with ``values``: (every check of
    theirs passes, the first that does not: its provider and name). A check counts as the
    report counts it: where it applies, "not verified" (a certificate not found) aside."""
    from .design import resolve

    stages = costly_providers(cfg)
    if not stages:
        return True, ""
    d = resolve(cfg.with_keys(config_change(cfg, dict(values))))
    for provider in stages:
        for c in provider.run(d).checks:
            if c.applicable and c.status not in ("pass", "not verified"):
                return False, f"{provider.stage}: {c.name} ({c.status})"
    return True, ""
