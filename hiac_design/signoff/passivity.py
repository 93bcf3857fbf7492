"""The sign-off's passivity check (``[signoff] passivity = true``; off by default).

Stability over the stiffness range holds for one environment family; passivity of the port
(:mod:`hiac_design.stage2.passivity`) would make it hold for every passive environment. The
implementation model reads the velocity and the force as instantaneous samples, and such a
port is not passive (its margin does not exist); the check says so with the passive
environment that destabilises the loop.
"""

from __future__ import annotations

from ..design import Design
from .checks import Check, not_applicable

__all__ = ["NAME", "passivity_checks"]

NAME = "passivity of the port (stable with every passive environment)"
WHY = ("Stability over the stiffness range covers mass–spring–damper environments of that "
       "range only; a passive port is stable with every passive environment (Colgate).")


def passivity_checks(design: Design, figures: list) -> list[Check]:
    from ..stage2.passivity import implementation_port

    if not design.config.signoff.passivity:
        return [not_applicable(NAME, WHY, "not asked for ([signoff] passivity = false, the "
                                          "default)")]
    if not design.has_stable_alpha:
        return [not_applicable(NAME, WHY, "no stable duty cycle to assess it at")]
    results = [implementation_port(a, alpha=design.alpha) for a in design.axes]
    worst = next((r for r in results if not r.passive), results[0])
    remedy = ("" if worst.passive else
              "model the measurement the robot really has (a velocity by position "
              "differences, a force through its sensor's anti-aliasing filter) before "
              "asking for passivity; until then the stiffness-range certificate is the "
              "applicable test, and the destabilising stiffness bounds the environments")
    return [Check(NAME, worst.passive, worst.margin, "margin b − max b_req(ω) > 0", WHY,
                  status="pass" if worst.passive else
                  ("marginal" if worst.verdict == "marginal" else "fail"),
                  detail=worst.reason, remedy=remedy)]
