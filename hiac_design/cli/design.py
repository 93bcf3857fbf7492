"""``hiac-design design``: gains that pass the sign-off over the box, or what to measure.

The search is :mod:`hiac_design.gain_design`'s; this command writes what it found and signs
it off with the sign-off itself, so that "designed" means "signed off":

- ``OUT/config.toml``: the user's file (or the embedded default's text) with only the
  designed keys changed, its comments kept;
- the sign-off of that file in OUT (report.html, report.json, the gains and the controller
  files; the report's own complete configuration is replaced by the user's file, which
  reproduces the same report);
- ``OUT/design.json`` (the search: every candidate's goals, the best, the spread) and
  ``OUT/design_tradeoff.png`` (the soft goal against the stability margin).

Exit 0 when the design passes and its sign-off passes; 1 when none passes (the best found,
the goal that binds, and per box quantity the widest range for which a design passes) or the
sign-off does not confirm it; 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..config import Config, apply_change, toml_lines
from ..config.sections import DesignSettings
from .common import EXIT_FAILED, EXIT_OK, _bars, _emit, compute_of

__all__ = ["cmd_design"]


def _source_text(args: argparse.Namespace) -> str:
    """The text the design changes: the user's file, or the embedded default's."""
    if args.config:
        return Path(args.config).read_text(encoding="utf-8")
    from ..config.loader import default_text

    return default_text()


def cmd_design(args: argparse.Namespace, cfg: Config) -> int:
    """Search the tunable parameters, write the designed file and sign it off."""
    from .._json import to_jsonable
    from .._outputs import check_folder
    from ..config import parse_config
    from ..gain_design import design_gains
    from ..narrowing import narrowing
    from ..signoff import run_signoff
    from ..tunables import search_space

    out = Path(args.output)
    check_folder(out, flag="--output")
    from ..design import resolve

    search_space(cfg)  # bad bounds, fixed keys and an empty space refused before any work
    resolve(cfg).box  # noqa: B018 (a box that cannot be assessed is refused here, by its key)
    candidates, refine, seed = _budget(args, cfg.design or DesignSettings())
    from ..compute import cluster

    with cluster(compute_of(args, cfg), robot=cfg.robot is not None,
                 progress=_bars()) as (_, where):
        found = design_gains(cfg, candidates=candidates, refine=refine, seed=seed,
                             progress=_bars())
    best = found.best
    from ..tunables import config_change

    current = cfg.to_dict()
    change = {k: v for k, v in config_change(cfg, found.change).items()
              if current.get(k.split(".")[0], {}).get(k.split(".", 1)[1]) != v}
    text = apply_change(_source_text(args), change)
    designed = parse_config(text)
    report = run_signoff(designed, progress=_bars())
    signed = report.passed
    narrowed = None
    if not best.passes and not best.costly:  # the box is what a narrowing can change
        narrowed = narrowing(cfg, found)
    payload = {
        "passed": bool(best.passes and signed), "designed": best.passes,
        "signed_off": signed, "change": change, "toml": toml_lines(change),
        "alpha": best.alpha, "margin": best.margin, "soft": best.soft,
        "goals": best.goals, "binding": best.binding, "search": found.summary(),
        "signoff": {"verdict": report.verdict, "headline": report.headline},
        "narrowing": narrowed, "not_assessed": _not_assessed(cfg, report),
        "output": str(out),
        "compute": where.to_dict() if where.scheduler else None,
        "candidates": [{"values": c.values, "alpha": c.alpha, "feasible": c.feasible,
                        "margin": c.margin, "soft": c.soft, "binding": c.binding}
                       for c in found.candidates]}
    import io

    import matplotlib.pyplot as plt

    from .._outputs import write_folder

    fig = found.plot().figure
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    files = report.files(node_name="hiac_controller")
    # the user's file with the designed keys: it reproduces the report (it is what was signed)
    files["config.toml"] = text.encode()
    files["design.json"] = (json.dumps(to_jsonable(payload), indent=2, sort_keys=True)
                            + "\n").encode()
    files["design_tradeoff.png"] = png.getvalue()
    write_folder(out, files)  # atomic: a failed run leaves the previous folder
    lines = _lines(cfg, found, change, out, report, narrowed, payload["not_assessed"])
    _emit(args, payload, "\n".join(lines))
    return EXIT_OK if best.passes and signed else EXIT_FAILED


def _budget(args: argparse.Namespace, settings: DesignSettings) -> tuple[int, int, int]:
    """``(candidates, refine, seed)``: each flag where given (checked as its key is), else
    ``[design]``'s value."""
    from ..config.sections import check_candidates
    from ..exceptions import ParameterError

    if args.candidates is not None:  # the flag as the key: never 0 taken as the default
        check_candidates(args.candidates, parameter="--candidates")
    for flag in ("seed", "refine"):
        if (v := getattr(args, flag)) is not None and v < 0:
            raise ParameterError(f"must be a whole number >= 0, got {v}",
                                 parameter=f"--{flag}")
    return tuple(getattr(settings, n) if getattr(args, n) is None else getattr(args, n)
                 for n in ("candidates", "refine", "seed"))


def _not_assessed(cfg: Config, report) -> dict[str, str]:
    """The costly goals (the robot, passivity) whose every check could not judge this
    controller (not applicable), with why: a goal that ran but assessed nothing."""
    from ..gain_design import costly_providers

    out = {}
    for p in costly_providers(cfg):
        mine = [c for c in report.checks if c.covers == p.covers]
        if mine and not any(c.applicable for c in mine):
            out[p.stage] = mine[0].detail
    return out


def _lines(cfg: Config, found, change: dict, out: Path, report, narrowed,
           not_assessed: dict[str, str]) -> list[str]:
    """What ``design`` prints: the search, the design, its sign-off or what to measure."""
    from ..gain_design import costly_providers
    from ..narrowing import NOT_THE_BOX
    from ..tunables import designable

    best, signed, seed = found.best, report.passed, found.seed
    s = found.summary()
    kind = designable(cfg)
    name = cfg.controller.kind if cfg.controller is not None else "hiac"
    lines = [f"design ({name}): {s['candidates']} candidates (seed {seed}), {s['feasible']} "
             f"meet every hard goal, {s['passing']} pass every goal"]
    if kind.own_keys:  # the controller's own keys, as its file writes them
        lines.append("the controller's keys: " + ", ".join(
            f"{k} = {v:.6g}" + ("" if k in {t.key for t in found.space} else " (kept)")
            for k, v in found.change.items() if k != "switching.duty_cycle"))
    lines.append("designed: " + (", ".join(f"{k} = {v:g}" for k, v in change.items())
                                 or "the configured values (nothing to change)"))
    if found.shortlist:  # the robot's checks and passivity, on the best candidates only
        providers = costly_providers(cfg)
        ran = " and ".join(f"the {p.stage} checks" for p in providers)
        lines.append(f"{ran} ran on {len(found.shortlist)} of the best candidates: "
                     + ("the design is the first that passes" if not best.costly else
                        f"none passes; the best misses {best.costly}"))
        for stage, why in not_assessed.items():
            lines.append(f"the {stage} was not assessed: {why}")
    if best.feasible:
        lines.append(f"hard goals met at α = {best.alpha:g} (margin {best.margin:.3g}); "
                     f"worst performance check {best.soft:.3g} of its limit ({best.binding})")
        if kind.switches and best.alpha in (0.0, 1.0):  # what that means for the switching
            lines.append("note: α = " + ("0 is pure impedance control (the admittance phase "
                                         "never runs)" if best.alpha == 0.0 else
                                         "1 is pure admittance control (the impedance phase "
                                         "never runs)")
                         + ": over this box the switching buys nothing the goals measure")
    else:
        lines.append(f"no candidate meets every hard goal; the nearest misses "
                     f"{best.binding} (margin {best.margin:.3g})")
    if best.passes:
        lines.append(f"sign-off of {out}/config.toml: "
                     + ("PASSED" if signed else "NOT PASSED: " + report.headline))
    elif best.costly:  # the box's narrowing does not move the robot's checks or passivity
        lines.append(f"no design within the bounds passes {best.costly.split(':')[0]}'s "
                     "checks on the shortlist; the box's narrowing would not change them "
                     "(they are judged at the nominal values)")
    elif best.binding in NOT_THE_BOX:  # measuring the box better cannot move it
        lines.append(f"no design within the bounds passes, and the goal that binds "
                     f"({best.binding}) does not depend on the uncertainty box: measuring it "
                     "better does not help; widen [design] bounds or free a fixed key")
    else:
        lines.append("no design within the bounds passes; what must be measured better "
                     "(each quantity alone, the others kept):")
        for n in narrowed or []:
            lines.append(
                f"  measure {n['key']} to [{n['range'][0]:g}, {n['range'][1]:g}] (today "
                f"[{n['today'][0]:g}, {n['today'][1]:g}]) and a design signs off"
                if n["range"] else f"  {n['key']}: cannot be narrowed ({n['why']})"
                if n.get("why") else f"  {n['key']}: no narrowing alone lets a design pass")
        if not narrowed:
            lines.append("  the box has no interval to narrow")
    lines.append(f"wrote {out}/: config.toml, design.json, design_tradeoff.png and the "
                 "sign-off of config.toml")
    return lines
