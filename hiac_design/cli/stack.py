"""The command line's commands for the control stack: ``export`` (the controllers' parameter
files) and ``passivity`` (the port the environment sees)."""

from __future__ import annotations

import argparse

from ..config import Config
from .common import EXIT_FAILED, EXIT_OK, _bars, _check_alpha, _design, _emit, target_keys

__all__ = ["cmd_export", "cmd_passivity"]


def cmd_export(args: argparse.Namespace, cfg: Config) -> int:
    """Sign the configuration off and write the file of one controller (exit 1: written, but
    the gains are not signed off for that controller's loop)."""
    from .._outputs import check_file, report_lock
    from ..signoff.export import check_node_name

    out = check_file(args.output, flag="--output")
    if args.ros_node is not None:
        check_node_name(args.ros_node)
    with report_lock(out):  # a second export into the same file refuses now
        return _export(args, cfg, out)


def _export(args: argparse.Namespace, cfg: Config, out) -> int:
    from .._outputs import write_file
    from ..exports import EXPORTS
    from ..signoff import run_signoff
    from ..signoff.controllers import export_file, signed_off

    how = {"node_name": args.ros_node, "base": args.base, "target": args.target,
           "release": args.release}
    if args.samples is None:  # what the controller cannot carry is known before the work
        from ..signoff.controllers import controller_context
        from ..signoff.export import gains

        design = _design(cfg)
        export_file(args.to, {**gains(design), "verdict": None, "signed_off": False},
                    controller_context(design), **how)
    report = run_signoff(cfg, log=args.samples, progress=_bars())
    signed = report.signed_gains
    diff: list[str] = []
    text = export_file(args.to, signed, report.controller, **how, diff=diff)
    is_signed = signed_off(args.to, signed)
    write_file(out, text)
    payload = {"to": args.to, "file": str(out), "signed_off": is_signed,
               "verdict": report.verdict, "headline": report.headline,
               "controller": report.controller, "kinds": list(EXPORTS),
               "base": args.base, "diff": diff[0] if diff else None}
    failing = [c for c in report.checks if c.status in ("fail", "marginal")]
    payload["failed_checks"] = [{"name": c.name, "kind": c.kind, "remedy": c.remedy}
                                for c in failing]
    lines = [report.headline]
    if report.recommendation:
        lines.append(f"  recommended: {report.recommendation['text']}")
    for c in failing:  # why the file is not signed off, and what to change
        lines.append(f"  {c.status.upper()} [{c.kind}] {c.name}"
                     + (f"\n    what to change: {c.remedy}" if c.remedy else ""))
    _emit(args, payload, "\n".join(lines) + "\n" + (diff[0] if diff else "")
          + f"wrote {out} ({args.to}): {'signed off' if is_signed else 'NOT signed off'}")
    return EXIT_OK if is_signed else EXIT_FAILED


def cmd_passivity(args: argparse.Namespace, cfg: Config) -> int:
    """Passivity of the implementation model's port at one duty cycle (exit 1: not passive),
    under the configured measurements; where it fails, the certified environment family."""
    from ..signoff.passivity import family_text, passivity_remedy
    from ..stage2.passivity import implementation_port

    _check_alpha(args.alpha)
    design = _design(cfg)
    alpha = design.alpha if args.alpha is None else args.alpha
    from .._progress import bar, stage

    # the port of each axis, then (where one is not passive) its environment family and the
    # remedy: seconds each, so the wait is shown
    steps = bar(total=len(design.axes), desc="passivity", unit="step", leave=False,
                disable=not _bars())
    results = []
    stage(steps, "the port of each axis")
    for a in design.axes:
        results.append(implementation_port(a, alpha=alpha))
        steps.update()
    i = next((j for j, r in enumerate(results) if not r.passive), 0)
    worst = results[i]
    lines = [f"{worst.verdict.upper()} at α = {worst.extra['alpha']:g}: {worst.reason}"]
    payload = {**worst.to_dict(), "axes": [r.to_dict() for r in results],
               "conventions": design.conventions}
    if not worst.passive:
        steps.total += 2
        stage(steps, "the environment family")
        fam = family_text(design.axes[i], worst.extra["alpha"])
        steps.update()
        payload["certified_family"] = fam
        stage(steps, "the remedy")
        remedy = passivity_remedy(worst)
        steps.update()
        payload["remedy"] = remedy.text
        lines += [fam, "what to change: " + payload["remedy"]]
        if remedy.change:  # the exact lines that make the change
            from ..config import toml_lines

            payload["change"] = dict(remedy.change)
            lines += ["in TOML:", toml_lines(remedy.change)]
    steps.close()
    tkeys, tline = target_keys(args, design)
    _emit(args, {**payload, **tkeys}, "\n".join([*lines, tline]))
    return EXIT_OK if all(r.passive for r in results) else EXIT_FAILED
