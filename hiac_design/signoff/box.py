"""The sign-off's checks over the uncertainty box: stability, certificates, α*'s sensitivity.

Sampled stability at its corners and inside, the discrete Lyapunov certificate at its
corners, and the sensitivity of α* (is the duty cycle chosen on the nominal model still
near-optimal at every corner?).
"""

from __future__ import annotations

import numpy as np

from ..design import Design
from .checks import ALPHA_J2_LIMIT, Check, not_applicable
from .remedies import Remedy

__all__ = ["BOX_LMI_CORNERS", "box_checks"]


# Corners above which the box's LMI certificate is not attempted (one SDP per corner and
# stiffness; the stability check still evaluates every corner).
BOX_LMI_CORNERS = 16


def box_checks(design: Design, figures: list, tables: list) -> list[Check]:
    """The uncertainty box of [signoff]: stability at its corners and inside, the LMI
    certificate at its corners, and the sensitivity of α*."""
    box = design.box
    if not design.has_stable_alpha:
        box = type(box)()  # nothing to evaluate over the box without a duty cycle
    if box.empty:
        why = "The per-axis model is not known exactly on a robot; the gains must hold over it."
        reason = ('[signoff] box = "none": the nominal model only'
                  if design.config.signoff.box_source == "none"
                  else "no stable duty cycle to evaluate the box at")
        return [not_applicable("sampled stability over the uncertainty box", why, reason),
                not_applicable("α* robust over the uncertainty box", why, reason,
                               kind="performance")]
    from ..stage2.robust import box_stability
    from ..stage2.switched import Verdict, classify

    status = {Verdict.STABLE: "pass", Verdict.MARGINAL: "marginal", Verdict.UNSTABLE: "fail"}
    lo, hi = design.stiffness_range
    st = box_stability(design.axes, box, alpha=design.alpha, stiffness=(lo, hi))
    worst = max(st.worst_rho, st.interior_worst_rho)
    v = classify(worst)
    where = _where
    remedy, stable_alpha = ((Remedy(""), None) if v is Verdict.STABLE else
                            _box_remedy(design, box, st, where))
    out = [Check(
        "sampled stability over the uncertainty box", v is Verdict.STABLE, 1.0 - worst,
        "margin 1 − max ρ > √eps at every corner and grid point",
        "The per-axis model's delay, inertia, friction and force-sampling convention are not "
        "known exactly on a robot; the gains must hold over the whole box.", status=status[v],
        detail=f"α = {design.alpha:g}; worst corner ρ = {st.worst_rho:.6g} at "
               f"{where(st.worst_corner)} ({len(st.corners)} corners x stiffness ends); inside "
               f"the box max ρ = {st.interior_worst_rho:.6g} at {where(st.interior_worst_point)}"
               f" ({st.interior_points} grid points: evidence between the corners, not proof)",
        remedy=remedy, alpha=stable_alpha)]
    out.append(_box_certificate(design, box))
    if not design.switches:
        out.append(not_applicable("α* robust over the uncertainty box", "The duty cycle is "
                                  "HIAC's knob.", design.no_switching, kind="performance"))
        return out
    out.append(_box_alpha_robust(design, box, figures, tables))
    return out


def _where(p: dict) -> str:
    """A box point as ``key = value, ...``."""
    return ", ".join(f"{k} = {val:g}" if isinstance(val, float | int) else f"{k} = {val}"
                     for k, val in p.items())


def _box_certificate(design: Design, box) -> Check:
    """The discrete Lyapunov certificate at each corner of the box (evidence)."""
    from ..stage2.certify import certify_implementation
    from ..stage2.robust import apply_point

    lo, hi = design.stiffness_range
    corners = box.corners()
    if len(corners) > BOX_LMI_CORNERS:
        return not_applicable(
            "discrete Lyapunov certificate over the box's corners", "A certificate at each "
            "corner of the box.", f"{len(corners)} corners > {BOX_LMI_CORNERS}: not attempted "
            "(one SDP per corner and stiffness); the stability check evaluates every corner")
    models = [apply_point(a, c) for a in design.axes for c in corners]
    labels = [(f"axis {i}, " if design.n > 1 else "") + f"corner {j + 1} ({_where(c)})"
              for i in range(design.n) for j, c in enumerate(corners)]
    cert = certify_implementation(models, alpha=design.alpha, stiffness=(lo, hi),
                                  points=design.grids.box_certificate,
                                  labels=labels)
    return Check(
        "discrete Lyapunov certificate over the box's corners", cert.certified,
        cert.margin, "‖P^½ Ψ P^-½‖ < 1 at every corner x stiffness grid point, verified",
        "A certificate at each corner of the box (5 stiffnesses each); between corners it "
        "is evidence only.", detail=cert.reason,
        remedy="a certificate is sufficient, not necessary: the corner and grid check "
               "decides stability; a narrower box or range may admit one", evidence=True)


def _box_alpha_robust(design: Design, box, figures: list, tables: list) -> Check:
    """α* over the box: the J2 penalty of running the chosen α at every corner."""
    from ..stage2.robust import box_sensitivity

    sens = [box_sensitivity(a, box, horizon=design.horizon) for a in design.axes]
    a_run = design.alpha_snapped  # what runs is judged: the chosen α at every corner
    worst_pen = max(s.penalty_at(a_run) for s in sens)
    tables.extend(_sensitivity_tables(sens, a_run))
    figures.append(("box_sensitivity.png", "α* over the uncertainty box: α* per corner, and "
                    f"the J2 penalty of running the chosen α = {a_run:g} there (bars: what the "
                    "check judges) and of keeping the nominal α* (dots)",
                    _sensitivity_figure(sens, a_run)))
    return Check(
        "α* robust over the uncertainty box", worst_pen <= ALPHA_J2_LIMIT, worst_pen,
        f"J2(chosen α)/J2(corner α*) − 1 <= {ALPHA_J2_LIMIT:g} at every corner",
        "If α* moves across the box, the duty cycle chosen for the nominal model wastes cost "
        "(or stability) on the real robot: is α* robust or fragile here?",
        kind="performance", remedy=_robust_remedy(sens, a_run), alpha=_most_robust(sens),
        detail=f"chosen α = {a_run:g}; nominal α* = "
               + ", ".join(f"{s.alpha_nominal:g}" for s in sens)
               + "; corner α* from " + ", ".join(
                   f"{np.nanmin(s.alpha_opt):g} to {np.nanmax(s.alpha_opt):g}"
                   if np.isfinite(s.alpha_opt).any() else "none (no corner has a stable α)"
                   for s in sens)
               + "; " + ", ".join(f"dα*/d{k} = {val:.3g}" for s in sens
                                  for k, val in s.derivative.items()))


def _sensitivity_tables(sens, a_run: float) -> list[dict]:
    """The report's two tables of α*'s sensitivity: per corner, and per quantity."""
    tables: list[dict] = []
    rows = []
    for i, s in enumerate(sens):
        chosen = s.corner_penalty_at(a_run)
        for j, (c, a, pen) in enumerate(zip(s.corners, s.alpha_opt, s.penalty, strict=True)):
            rows.append({"axis": i, "corner": j + 1, **c, "alpha_opt": a,  # corners from 1
                         "J2_penalty_of_chosen_alpha": (float(chosen[j]) if np.isfinite(chosen[j])
                                                        else None),
                         "J2_penalty_of_nominal_alpha": pen if np.isfinite(pen) else None,
                         "nominal_alpha_stable": bool(np.isfinite(pen))})
    tables.append({"title": f"Sensitivity of α* over the uncertainty box: α* at each corner, "
                            f"the J2 penalty of running the chosen α = {a_run:g} there (what "
                            "the check judges) and of keeping the nominal α* (none: that α is "
                            "not stable at that corner)",
                   "columns": list(rows[0]), "rows": rows, "labels": {
                       "alpha_opt": "α* at the corner",
                       "J2_penalty_of_chosen_alpha": "J2 penalty of the chosen α",
                       "J2_penalty_of_nominal_alpha": "J2 penalty of the nominal α*",
                       "nominal_alpha_stable": "nominal α* stable there"}})
    tables.append({"title": "dα*/d(quantity) across the box (others nominal)",
                   "columns": ["axis", "quantity", "alpha_opt_low", "alpha_opt_high",
                               "d_alpha_opt_per_unit"],
                   "rows": [{"axis": i, "quantity": k, "alpha_opt_low": s.ends[k][0],
                             "alpha_opt_high": s.ends[k][1],
                             "d_alpha_opt_per_unit": s.derivative[k]}
                            for i, s in enumerate(sens) for k in s.derivative],
                   "labels": {"alpha_opt_low": "α* at its low end",
                              "alpha_opt_high": "α* at its high end",
                              "d_alpha_opt_per_unit": "dα*/d(quantity) per unit"}})
    return tables


def _box_remedy(design: Design, box, st, where) -> tuple[Remedy, float | None]:
    """The duty cycle nearest the chosen one that is stable at every corner and grid point of
    the box (and it); failing that, the worst corner, whose quantities to narrow (no α)."""
    from ..stage2.robust import box_stability
    from ..stage2.switched import Verdict, classify

    N = design.axes[0].N
    grid = np.arange(N + 1) / N
    for a in sorted(grid, key=lambda a: (abs(a - design.alpha_snapped), a)):
        if abs(a - design.alpha_snapped) < 0.5 / N:
            continue  # the chosen α: it failed
        s = box_stability(design.axes, box, alpha=float(a), stiffness=design.stiffness_range)
        worst = max(s.worst_rho, s.interior_worst_rho)
        if classify(worst) is Verdict.STABLE:
            return Remedy(f"set [switching] duty_cycle = {a:g}, the duty cycle nearest the "
                          f"chosen one stable over the whole box (worst ρ = {worst:.6g})",
                          (("switching.duty_cycle", float(a)),), expect=1.0 - worst), float(a)
    if (st.worst_corner or {}).get("measurement") == "realistic":
        from ..stage2.robust import apply_point
        from .remedies import inner_loop_remedy

        axes = [apply_point(a, st.worst_corner) for a in design.axes]
        inner = inner_loop_remedy(design, axes, alpha=design.alpha_snapped,
                                  what="under that measurement")
        return Remedy("no duty cycle is stable over the whole box; its worst corner reads the "
                      "realistic measurement (a position difference for the velocity, a "
                      "filtered force): " + inner.text, inner.change), None
    return Remedy(f"no duty cycle is stable over the whole box; its worst corner is "
                  f"{where(st.worst_corner)}: narrow those [signoff] ranges (measure the "
                  f"quantity; a key narrows its own quantity only, the rest of the box "
                  f"stays) or retune the inner loop (hiac-design tune)"), None


def _most_robust(sens) -> float | None:
    """The duty cycle whose worst corner penalty is least (None: none is stable at every
    corner)."""
    worst = np.max([s.worst_by_alpha for s in sens], axis=0)
    j = int(np.argmin(worst))
    return float(sens[0].alpha_grid[j]) if np.isfinite(worst[j]) else None


def _robust_remedy(sens, chosen: float) -> Remedy:
    """The duty cycle whose worst corner penalty (over every axis: they share one schedule)
    is least, and whether it is within the limit; its expectation: that worst penalty."""
    worst = np.max([s.worst_by_alpha for s in sens], axis=0)
    grid = sens[0].alpha_grid
    j = int(np.argmin(worst))
    if not np.isfinite(worst[j]):
        return Remedy("no duty cycle is stable at every corner of the box: narrow the box "
                      "(measure its quantities) or retune the inner loop")
    a = float(grid[j])
    change = () if abs(a - chosen) < 1e-9 else (("switching.duty_cycle", a),)
    if worst[j] <= ALPHA_J2_LIMIT:
        return Remedy(f"set [switching] duty_cycle = {a:g}: the most robust α, within "
                      f"{worst[j]:.3g} of every corner's α* cost", change,
                      expect=float(worst[j]))
    # the quantity that moves α* the most across its range (in α, not per unit: the
    # derivatives have each quantity's own unit)
    k = max(((q, abs(hi - lo)) for s in sens for q, (lo, hi) in s.ends.items()
             if np.isfinite(lo) and np.isfinite(hi)), key=lambda t: t[1], default=(None, 0))[0]
    text = (f"the most robust α is {a:g}" + ("" if change else " (the chosen one)")
            + f" (worst corner penalty {worst[j]:.3g}), and no α is within "
            f"{ALPHA_J2_LIMIT:g} of every corner: "
            + (f"narrow {k}, the quantity α* is most sensitive to (measure it: [signoff] "
               f"{k} = [min, max] narrows it alone, the rest of the box stays)" if k
               else "narrow the box"))
    return Remedy(text, change, expect=float(worst[j]))


def _sensitivity_figure(sens, alpha: float):
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
    for i, s in enumerate(sens):
        idx = np.arange(1, len(s.corners) + 1)  # corners numbered from 1, as the tables
        ax1.plot(idx, s.alpha_opt, "o", label=f"axis {i}: α* at each corner")
        ax1.axhline(s.alpha_nominal, ls="--", color=f"C{i}", label=f"axis {i}: nominal α*")
        chosen = s.corner_penalty_at(alpha)
        ax2.bar(idx + 0.4 * i, np.where(np.isfinite(chosen), chosen, np.nan), width=0.4,
                label=f"axis {i}: the chosen α = {alpha:g}")
        pen = np.where(np.isfinite(s.penalty), s.penalty, np.nan)
        ax2.plot(idx + 0.4 * i, pen, "o", color="k", ms=4, label=f"axis {i}: the nominal α*")
        bad = ~np.isfinite(chosen)
        if bad.any():
            ax2.plot(idx[bad] + 0.4 * i, np.zeros(bad.sum()), "rx", ms=9,
                     label="the chosen α not stable")
    ax2.axhline(ALPHA_J2_LIMIT, color="r", ls=":", label=f"limit {ALPHA_J2_LIMIT:g}")
    ax1.set_xlabel("corner of the box")
    ax1.set_ylabel("α* [1]")
    ax1.set_ylim(-0.05, 1.05)
    ax2.set_xlabel("corner of the box")
    ax2.set_ylabel("J2(α)/J2(α* there) − 1")
    for ax in (ax1, ax2):
        ax.legend(fontsize=7)
    return fig
