"""The sign-off's passivity check (``[signoff] passivity = true``; off by default).

Stability over the stiffness range holds for one environment family; passivity of the port
(:mod:`hiac_design.stage2.passivity`) would make it hold for every passive environment. The
port is decided under the configured measurements: with a velocity or force read as an
instantaneous sample no margin exists, and the check says so and names the keys to set.
Where passivity fails, the check states what is certified instead: the boundary stiffness
of the environment family over its damping (:func:`family_text`).
"""

from __future__ import annotations

from ..design import Design
from .checks import Check, not_applicable
from .remedies import Remedy

__all__ = ["NAME", "family_text", "passivity_checks", "passivity_remedy"]

NAME = "passivity of the port (stable with every passive environment)"
WHY = ("Stability over the stiffness range covers mass–spring–damper environments of that "
       "range only; a passive port is stable with every passive environment (Colgate).")


def family_text(axis, alpha: float) -> str:
    """The certified family in one line: k_crit over the environment's damping at α, with
    the configured environment mass."""
    import numpy as np

    from ..stage2.passivity import certified_family

    C = sorted({0.0, float(axis.Cm), 10.0 * max(axis.Cm, 1.0), 100.0 * max(axis.Cm, 1.0)})
    k = certified_family(axis, alphas=[alpha], damping=C, mass=[axis.Hm])["k_crit"].values
    cells = ", ".join(f"C_m = {c:g}: " + ("none up to 1e8" if np.isnan(v) else
                                          "unstable with no spring" if v == 0 else
                                          f"{v:.4g} N/m")
                      for c, v in zip(C, k[0, :, 0], strict=True))
    return (f"certified instead: every spring below k_crit at α = {alpha:g} (H_m = "
            f"{axis.Hm:g} kg): {cells}")


def passivity_remedy(result) -> Remedy:
    """What to change when the port is not passive, from why it is not."""
    ideal = result.extra.get("idealised") or []
    if ideal:
        reads = {"velocity_measurement": "backward-difference",
                 "force_measurement": "antialias"}
        return Remedy("set [implementation] " + " and ".join(ideal) + " to what the robot "
                      'reads (Franka\'s dq is "backward-difference"; an F/T sensor is '
                      '"antialias" with its cutoff): with instantaneous samples no margin '
                      "exists", tuple((f"implementation.{k}", reads[k]) for k in ideal
                                      if k in reads))
    if result.required_damping is not None:
        without = result.extra.get("required_damping_without_force_feedback", float("nan"))
        return Remedy(f"the port needs b* = {result.required_damping:.4g} N·s/m of physical "
                      f"damping (b = {result.damping:g}); without the force's path "
                      f"{without:.4g}: lower the force's gain m̂/H_d − 1 or its filter's "
                      "cutoff, or rely on the certified family")
    return Remedy("no damping makes this duty cycle's port passive; the certified family "
                  "bounds the environments (measure the stiffest contact the task meets)")


def passivity_checks(design: Design, figures: list, tables: list) -> list[Check]:
    from ..stage2.passivity import implementation_port

    if not design.config.signoff.passivity:
        return [not_applicable(NAME, WHY, "not asked for ([signoff] passivity = false, the "
                                          "default)")]
    if not design.has_stable_alpha:
        return [not_applicable(NAME, WHY, "no stable duty cycle to assess it at")]
    if not design.switches:
        return [not_applicable(NAME, WHY, "the port is modelled for the HIAC controller, not "
                                          f"{design.controller.kind!r}")]
    results = [implementation_port(a, alpha=design.alpha) for a in design.axes]
    i = next((j for j, r in enumerate(results) if not r.passive), 0)
    worst = results[i]
    detail = worst.reason
    if not worst.passive:
        detail += ". " + family_text(design.axes[i], worst.extra["alpha"])
    return [Check(NAME, worst.passive, worst.margin, "margin b − b* > 0 (b* the least "
                  "physical damping for a passive port)", WHY,
                  status="pass" if worst.passive else
                  ("marginal" if worst.verdict == "marginal" else "fail"),
                  detail=detail, remedy="" if worst.passive else passivity_remedy(worst))]
