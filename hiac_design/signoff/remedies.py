"""What to change when a sign-off check fails: the nearest passing value of the deciding key.

A failed check is only useful to a reviewer if it says what would make it pass. Each function
here computes that from the implementation model — the duty cycle nearest the chosen one that
is stable over the whole stiffness range, the widest range the chosen gains are stable over,
the switching period nearest the configured one with a stable duty cycle, the decay rate the
best duty cycle reaches — and returns it as one sentence naming the TOML key. Where no value
of the deciding key passes, the sentence says so and names what would have to change instead.

The stability margin of the sampled loop is ρ per switching period δ; as a decay rate it is
σ = −ln ρ / δ (s⁻¹), a time constant 1/σ: ρ = 0.982 at δ = 0.02 s is σ = 0.91 s⁻¹, 1.1 s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..design import Design

__all__ = ["Remedy", "decay_rate", "duty_cycle_remedy", "inner_loop_remedy", "nearest",
           "no_alpha_remedy", "reconcile_alpha", "restoring_gains", "widest_range"]


@dataclass(frozen=True)
class Remedy:
    """What to change when a check fails: the sentence, the configuration change that makes
    it and, where the remedy computes it, the check's value after the change.

    Attributes
    ----------
    text : the sentence, naming the TOML key.
    change : ``(dotted key, value)`` pairs (value None: remove the key or section); empty
        where the remedy names no single change (measure a quantity, retune).
    expect : the check's value once the change is made (None: not computed).
    """

    text: str
    change: tuple = ()
    expect: float | None = None


def decay_rate(rho: float, period: float) -> float:
    """σ = −ln ρ / δ (s⁻¹): how fast the slowest mode of the sampled loop dies out (≤ 0 for
    ρ ≥ 1: it does not)."""
    return float(-np.log(rho) / period) if rho > 0 else float("inf")


def nearest(grid: np.ndarray, ok: np.ndarray, value: float) -> float | None:
    """The value of ``grid`` where ``ok`` nearest ``value`` (None when none is ok)."""
    if not np.any(ok):
        return None
    cand = np.asarray(grid, dtype=float)[np.asarray(ok, dtype=bool)]
    return float(cand[np.argmin(np.abs(cand - value))])


def widest_range(ks: np.ndarray, ok: np.ndarray) -> tuple[float, float] | None:
    """The widest contiguous run of grid stiffnesses where ``ok`` (None when none is)."""
    best, start = None, None
    for i, good in enumerate([*map(bool, ok), False]):
        if good and start is None:
            start = i
        elif not good and start is not None:
            lo, hi = float(ks[start]), float(ks[i - 1])
            if best is None or hi - lo > best[1] - best[0]:
                best = (lo, hi)
            start = None
    return best


def _alpha_sweep(design: Design, ks: np.ndarray):
    """ρ (worst stiffness of the range, worst axis) at every duty cycle j/N, and stability
    per (stiffness, duty cycle): one sweep serves every remedy below."""
    from ..stage2.implementation import sweep_implementation

    N = design.axes[0].N
    grid = np.arange(N + 1) / N
    res = sweep_implementation(design.axes, grids={"Gm": ks, "alpha": grid})
    rho = np.asarray(res.spectral_radius.max("Gm").values, dtype=float)
    stable = np.asarray(res.dataset["stable"].transpose("Gm", "alpha").values, dtype=bool)
    return grid, rho, stable


def duty_cycle_remedy(design: Design, ks: np.ndarray, *, min_decay: float | None = None
                      ) -> Remedy:
    """The duty cycle nearest the chosen one that is stable over the range (and, with
    ``min_decay``, decays at least that fast); failing that, the widest stiffness range the
    chosen α is stable over. Its expectation: the margin 1 − ρ at that α (the decay rate
    with ``min_decay``)."""
    grid, rho, stable_k = _alpha_sweep(design, ks)
    stable = stable_k.all(axis=0)
    delta = design.period
    sigma = np.array([decay_rate(r, delta) for r in rho])
    ok = stable if min_decay is None else stable & (sigma >= min_decay)
    a = nearest(grid, ok, design.alpha_snapped)
    if a is not None:
        j = int(np.argmin(np.abs(grid - a)))
        return Remedy(f"set [switching] duty_cycle = {a:g}, the duty cycle nearest the chosen "
                      f"one that passes over the whole range (max ρ = {rho[j]:.6g}, decay "
                      f"rate {sigma[j]:.3g} s⁻¹)", (("switching.duty_cycle", a),),
                      expect=float(sigma[j] if min_decay is not None else 1.0 - rho[j]))
    if min_decay is not None and stable.any():
        j = int(np.argmax(np.where(stable, sigma, -np.inf)))
        return Remedy(f"no duty cycle at δ = {delta:g} s decays at {min_decay:g} s⁻¹ over the "
                      f"whole range; the fastest is α = {grid[j]:g} ({sigma[j]:.3g} s⁻¹): lower "
                      f"[signoff] min_decay_rate, shorten [switching] period or retune the "
                      f"inner loop (hiac-design tune)")
    # the chosen α's own column of the same sweep: where in the range it is stable
    w = widest_range(ks, stable_k[:, int(np.argmin(np.abs(grid - design.alpha_snapped)))])
    if w is None:
        return Remedy(f"no duty cycle is stable over the range and α = "
                      f"{design.alpha_snapped:g} is stable nowhere in it: shorten [switching] "
                      f"period or retune the inner loop (hiac-design tune)")
    return Remedy(f"no duty cycle at δ = {design.period:g} s is stable over the whole range; "
                  f"α = {design.alpha_snapped:g} is stable over [{w[0]:.4g}, {w[1]:.4g}] N/m: "
                  f"sign [signoff] environment_stiffness = [{w[0]:.4g}, {w[1]:.4g}], or "
                  f"shorten [switching] period",
                  (("signoff.environment_stiffness", [w[0], w[1]]),))


def no_alpha_remedy(design: Design) -> Remedy:
    """The switching period nearest the configured one at which some duty cycle is stable at
    the configured environment."""
    from ..stage2.implementation import sweep_implementation

    deltas = design.delta_grid("implementation")
    res = sweep_implementation(design.axes, grids={"delta": deltas,
                                                   "alpha": design.alpha_grid()})
    ok = np.asarray(res.dataset["stable"].any("alpha").values, dtype=bool)
    d = nearest(deltas, ok, design.period)
    if d is None:
        return Remedy(f"no duty cycle is stable at any δ from {deltas[0]:g} to {deltas[-1]:g} "
                      f"s: retune the inner loop (hiac-design tune) or change the target")
    return Remedy(f"set [switching] period = {d:g}: the period nearest {design.period:g} s at "
                  f"which a duty cycle is stable at the configured environment",
                  (("switching.period", float(d)),))


def restoring_gains(axes, *, alpha: float, stiffness: tuple[float, float],
                    points: int = 25) -> tuple[float, float, float] | None:
    """(L_p, L_v, worst ρ): the stiffest inner loop (33) stable at ``alpha`` over the
    stiffness range for every axis, under the axes' own measurement model; None if none is.

    Candidates: L_p on a log grid from the configured value down to 1e2, each with L_v
    critically damped (2√L_p), at ζ = 0.7 (1.4√L_p), and at the configured L_v/√L_p. Where a
    measured velocity breaks the configured inner loop (L_v = L_p t_s/2 is the boundary with
    an exact sample, past it with a backward difference), this is what restores it.
    """
    from ..stage2.implementation import spectral_radius_batch
    from ..stage2.switched import Verdict, classify

    a0 = axes[0]
    ks = np.geomspace(max(stiffness[0], 1e-9), max(stiffness[1], 1e-9), 5)
    ratio = a0.Lv / np.sqrt(a0.Lp) if a0.Lp > 0 else 2.0
    for Lp in np.geomspace(a0.Lp, 1e2, points):
        for Lv in sorted({2.0 * np.sqrt(Lp), 1.4 * np.sqrt(Lp), ratio * np.sqrt(Lp)},
                         reverse=True):
            cells = [a.with_(Lp=float(Lp), Lv=float(Lv), Gm=float(k)) for a in axes
                     for k in ks]
            rho = float(np.max(spectral_radius_batch(cells, [alpha])))
            if classify(rho) is Verdict.STABLE:
                return float(Lp), float(Lv), rho
    return None


def inner_loop_remedy(design: Design, axes, *, alpha: float, what: str) -> Remedy:
    """One sentence: the inner-loop gains that restore stability at ``alpha`` for ``axes``
    (e.g. the box's realistic-measurement corner), or that none on the grid does."""
    got = restoring_gains(axes, alpha=alpha, stiffness=design.stiffness_range)
    if got is None:
        return Remedy(f"no inner loop from L_p = {axes[0].Lp:g} down to 100 is stable at α = "
                      f"{alpha:g} {what}: lower α")
    Lp, Lv, rho = got
    return Remedy(f"set [inner_loop] Lp = {Lp:.4g}, Lv = {Lv:.4g}: the stiffest inner loop "
                  f"stable at α = {alpha:g} {what} (worst ρ = {rho:.6g} over the stiffness "
                  f"range)", (("inner_loop.Lp", Lp), ("inner_loop.Lv", Lv)))


# the checks that name a duty cycle, in the order their α is preferred: stability over the
# box first (a recommendation must be stable), then the α robust over the box (it hedges what
# the model does not know), then the robot's own α*, then the nominal map's α*
ALPHA_ORDER = ("sampled stability over the uncertainty box",
               "α* robust over the uncertainty box",
               "robot: the linear model's α* holds on it",
               "chosen α against the duty-cycle map's α*")


def reconcile_alpha(checks: list, chosen: float | None) -> tuple[list, dict | None]:
    """One recommended duty cycle from the checks that fail naming one (``Check.alpha``),
    by :data:`ALPHA_ORDER`; those checks' remedies then point to it, their own α kept as
    evidence. Returns (the checks, the recommendation or None)."""
    from dataclasses import replace

    naming = {c.name: c for c in checks
              if c.alpha is not None and c.applicable and c.status in ("fail", "marginal")}
    if not naming:
        return checks, None
    first = next((n for n in ALPHA_ORDER if n in naming), next(iter(naming)))
    a = naming[first].alpha
    why = {ALPHA_ORDER[0]: "the duty cycle nearest the chosen one stable over the whole box",
           ALPHA_ORDER[1]: "the α whose worst cost penalty over the uncertainty box is least",
           ALPHA_ORDER[2]: "the robot's own α*",
           ALPHA_ORDER[3]: "α* of the duty-cycle map"}.get(first, first)
    keep = chosen is not None and abs(a - chosen) < 1e-9
    change = () if keep else (("switching.duty_cycle", a),)
    from ..config import toml_lines

    rec = {"duty_cycle": a, "from": first, "reason": why,
           "chosen": chosen, "change": dict(change) or None,
           "toml": toml_lines(change) or None,
           "reconciles": [{"check": n, "alpha": c.alpha} for n, c in naming.items()]}
    rec["text"] = ((f"keep [switching] duty_cycle = {a:g} (the chosen one)" if keep else
                    f"set [switching] duty_cycle = {a:g}") + f": {why}; it reconciles "
                   + "; ".join(f"{n} (α = {c.alpha:g})" for n, c in naming.items()))

    def pointer(c) -> str:
        # a check's own advice that is not a duty cycle (narrow a quantity) is kept
        own = "" if "duty_cycle =" in c.remedy else f"; {c.remedy}"
        return (f"see the recommendation (duty cycle {a:g}, {why}); this check alone would "
                f"choose α = {c.alpha:g}{own}")

    out = [replace(c, remedy=pointer(c)) if c.name in naming else c for c in checks]
    return out, rec
