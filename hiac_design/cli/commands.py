"""The commands of the command line that are not the robots' or the control stack's: ``lqr``,
``stiffness``, ``signoff``, ``region``, ``cost``, ``duty-map``, ``simulate``, ``adp``,
``certify``, ``tune``. Each takes the parsed arguments and the configuration and returns its
exit code (docs/reference/cli.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config
from ..exceptions import HiacError, ParameterError
from .arguments import parse_range, parse_stiffness
from .common import (
    EXIT_FAILED,
    EXIT_OK,
    _bars,
    _check_alpha,
    _design,
    _emit,
    _fmt,
    compute_of,
    target_keys,
)

__all__ = ["cmd_adp", "cmd_certify", "cmd_cost", "cmd_duty_map", "cmd_lqr", "cmd_region",
           "cmd_signoff", "cmd_simulate", "cmd_stiffness", "cmd_tune"]

# Files a sign-off report writes besides its figures and the exports (checked before any work).
REPORT_FILES = ("report.json", "report.html", "gains.json", "config.toml")


# --- commands -------------------------------------------------------------------------------

def cmd_lqr(args: argparse.Namespace, cfg: Config) -> int:
    from ..stage1.lqr import lqr_target

    res = lqr_target(cfg.environment, cfg.adaptation)  # no design needed: stage 1 only
    t = res.target
    payload = res.to_dict()
    text = (f"LQR-optimal target impedance (27)\n  K = {_fmt(res.K)}\n"
            f"  H_d = {_fmt(t.inertia)}\n  C_d = {_fmt(t.damping)}\n  K_d = {_fmt(t.stiffness)}\n"
            f"  K'_d = K3 (VᵀV)⁻¹Vᵀ = {_fmt(t.reference_stiffness)}   "
            f"(K3 = {_fmt(t.K3)}: the x0 coefficient the paper's tables print)\n"
            f"  ARE residual {res.are.residual:.3e} (relative {res.are.relative_residual:.3e})")
    _emit(args, payload, text)
    return EXIT_OK


def cmd_stiffness(args: argparse.Namespace, cfg: Config) -> int:
    from ..stage1.stiffness import desired_stiffness, environment_stiffness

    if cfg.n != 1 and (args.Q2 is None or args.R is None):
        raise ParameterError("the scalar formula (61) is 1-DOF; give --Q2 and --R",
                             parameter="stiffness")
    Q2 = args.Q2 if args.Q2 is not None else float(cfg.adaptation.Q2[0, 0])
    R = args.R if args.R is not None else float(cfg.adaptation.R[0, 0])
    # the formula names its arguments; a value given by a flag is blamed on the flag
    flags = {"desired_stiffness": "--desired", "environment_stiffness": "--environment",
             **({"Q2": "--Q2"} if args.Q2 is not None else {}),
             **({"R": "--R"} if args.R is not None else {})}
    try:
        if args.desired is not None:
            kd = args.desired
            ke = environment_stiffness(kd, Q2=Q2, R=R)
        else:
            ke = args.environment
            if not ke >= 0:  # a negative spring is not a passive environment
                raise ParameterError(f"must be >= 0 N/m (a passive environment), got {ke:g}",
                                     parameter="--environment")
            kd = desired_stiffness(ke, Q2=Q2, R=R)
    except HiacError as exc:
        if exc.parameter not in flags:
            raise
        raise exc.renamed(flags[exc.parameter]) from None
    payload = {"environment_stiffness": ke, "desired_stiffness": kd, "Q2": Q2, "R": R}
    text = f"k_d* = {kd:.10g}  <->  k_e = {ke:.10g}   (61), Q2 = {Q2:g}, R = {R:g}"
    _emit(args, payload, text)
    return EXIT_OK


def cmd_signoff(args: argparse.Namespace, cfg: Config) -> int:
    from .._outputs import check_folder, report_lock
    from ..exports import EXPORTS
    from ..signoff import run_signoff
    from ..signoff.export import check_node_name

    check_folder(args.output, flag="--output",
                 files=(*REPORT_FILES, *(e.file for e in EXPORTS.values())))
    check_node_name(args.ros_node)  # before the work, not after it
    with report_lock(args.output):  # a second run into the same folder refuses now
        # with a log: the paper's pipeline (learn the target, k_e by (61), α*), in run_signoff
        import dataclasses

        from ..compute import cluster
        from ..config import section_sources

        with cluster(compute_of(args, cfg), robot=cfg.robot is not None,
                     progress=_bars()) as (_, where):
            report = run_signoff(cfg, log=args.samples, progress=_bars())
        # where it ran, when not in this process (a report run here stays deterministic:
        # no wall time in it)
        report = dataclasses.replace(report, sources=section_sources(args.config),
                                     compute=where.to_dict() if where.scheduler else None)
        pj, ph = report.write(args.output, node_name=args.ros_node)
    payload = {**report.to_json(), "report_json": str(pj), "report_html": str(ph)}
    g = report.gains  # the target that was signed: its values and where it came from
    where = (f"learned from {args.samples}" if args.samples else
             "LQR-optimal (27)" if g["target"] != "configured [target]" else
             f"[target] of {args.config or 'the embedded default'}")
    lines = [report.headline,
             f"target: {where}: H_d = {_fmt(g['inertia'])}, C_d = {_fmt(g['damping'])}, "
             f"K_d = {_fmt(g['stiffness'])}, K'_d = {_fmt(g['reference_stiffness'])}"]
    from ..config import toml_lines

    def as_toml(text: str | None) -> list[str]:  # a change's TOML lines, indented
        return [f"           {t}" for t in (text or "").splitlines()]

    if report.recommendation:  # one duty cycle, reconciling the checks that name one
        lines.append(f"recommended: {report.recommendation['text']}")
        if report.recommendation.get("toml"):
            lines += ["         in TOML:", *as_toml(report.recommendation["toml"])]
    for c in report.checks:
        lines.append(f"{c.status.upper():8s} [{c.kind}] {c.name}: "
                     f"{_value_text(c.value)} (limit {c.limit})")
        if c.applicable and not c.passed and c.remedy:
            lines.append(f"         what to change: {c.remedy}")
            if c.change:  # the exact lines that make this check's own change
                lines += ["         in TOML" + (" (this check alone)" if "see the "
                                                 "recommendation" in c.remedy else "") + ":",
                          *as_toml(toml_lines(c.change))]
    from .._outputs import MANIFEST

    v = report.verdict
    written = (Path(args.output) / MANIFEST).read_text().split()
    required = report.passed if args.require == "both" else v["stability"] == "pass"
    payload.update(files=written, require=args.require, required_passed=required)
    text = "\n".join([*lines, f"sign-off {'PASSED' if report.passed else 'NOT PASSED'} "
                       f"(stability {v['stability']}, performance {v['performance']}); "
                       f"wrote {str(args.output).rstrip('/')}/: {', '.join(written)}"])
    _emit(args, payload, text)
    return EXIT_OK if required else EXIT_FAILED


def _value_text(value) -> str:
    """A check's value as a line shows it: "-" where it does not exist, yes or no for a
    yes-or-no check, else four significant digits."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return format(value, ".4g")


def cmd_region(args: argparse.Namespace, cfg: Config) -> int:
    from .._outputs import check_file

    for flag, path in (("--netcdf", args.netcdf), ("--plot", args.plot)):
        if path:
            check_file(path, flag=flag)
    alpha = parse_range(args.alpha or "0:1:21", name="--alpha", low=0.0, high=1.0)
    design = _design(cfg)
    # the default δ grid is the design's; the implementation model's δ are multiples of t_s
    delta = (design.delta_grid(f"region_{args.model}") if not args.delta
             else parse_range(args.delta, name="--delta", positive=True))
    if args.model == "implementation":
        delta = design.snap_delta(delta)
    from .._validate import check_work

    check_work(nbytes=24.0 * alpha.size * delta.size, seconds=3e-6 * alpha.size * delta.size,
               what=f"a region of {alpha.size} x {delta.size} points", parameter="--alpha/--delta")
    from ..compute import cluster

    with cluster(compute_of(args, cfg), robot=False, progress=_bars()) as (_, where):
        res = _region(args.model, design, cfg, alpha, delta)
    ds = res.dataset
    if args.netcdf:
        res.to_netcdf(args.netcdf)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ax = res.plot(x="delta", y="alpha") if len(alpha) > 1 and len(delta) > 1 else None
        if ax is None:
            raise ParameterError("--plot needs at least two values of α and of δ",
                                 parameter="--plot")
        ax.figure.savefig(args.plot, dpi=110)
        plt.close(ax.figure)
    payload = {"model": args.model, "alpha": ds["alpha"].values, "delta": ds["delta"].values,
               "spectral_radius": ds["spectral_radius"].values, "stable": ds["stable"].values,
               "verdict": ds["verdict"].values, "margin": ds["margin"].values,
               "method": ds.attrs.get("method"),
               **({"conventions": design.conventions} if args.model == "implementation"
                  else {}), "compute": where.to_dict()}
    n_st = int(ds["stable"].sum())
    text = (f"{args.model} model: {n_st} of {ds['stable'].size} (α, δ) points stable; "
            f"ρ in [{float(ds['spectral_radius'].min()):.6g}, "
            f"{float(ds['spectral_radius'].max()):.6g}]")
    tkeys, tline = target_keys(args, design)
    _emit(args, {**payload, **tkeys}, text + "\n" + tline + "\n" + where.line())
    return EXIT_OK


def _region(model: str, design, cfg: Config, alpha, delta):
    """The (α, δ) region of one model (on the enclosing cluster block's workers, if any)."""
    quiet = None if _bars() else False  # --quiet: no bar, whatever the sweep's size
    if model == "implementation":
        from ..stage2.implementation import sweep_implementation

        return sweep_implementation(design.axes, grids={"alpha": alpha, "delta": delta},
                                    progress=quiet)
    from ..stage2.regions import sweep_nominal

    return sweep_nominal(design.target, cfg.environment, cfg.inner_loop,
                         grids={"alpha": alpha, "delta": delta}, progress=quiet)


def cmd_cost(args: argparse.Namespace, cfg: Config) -> int:
    from ..stage2.implementation import evaluate
    from .arguments import parse_stiffness

    _check_alpha(args.alpha)
    # every flag checked before any work
    ks = (parse_stiffness(args.environment_stiffness)
          if args.environment_stiffness is not None else None)
    design = _design(cfg, alpha=args.alpha)
    r = evaluate(design.axes, design.alpha, horizon=design.horizon)
    tkeys, tline = target_keys(args, design)
    payload = {**r.to_dict(), **_alpha_choice_keys(design), "conventions": design.conventions,
               **tkeys}
    snapped = "" if abs(r.alpha - r.alpha_requested) < 1e-12 else \
        f" (snapped from {r.alpha_requested:g})"
    J2 = "diverges (null)" if np.isnan(r.J2) else format(r.J2, ".6g")
    text = (f"α = {r.alpha:g}{snapped}: J2 = {J2}, ρ = {r.spectral_radius:.6g} "
            f"({r.verdict.name.lower()})\n{tline}")
    stable = r.stable
    if ks is not None:
        from ..stage2.implementation import evaluate_batch

        cells = [a.with_(Gm=float(k)) for k in ks for a in design.axes]
        b = evaluate_batch(cells, np.array([design.alpha]), horizon=design.horizon)
        n = design.n
        rho = b.spectral_radius[:, 0].reshape(ks.size, n).max(axis=1)
        J = b.J2[:, 0].reshape(ks.size, n).sum(axis=1)
        ok = b.verdict[:, 0].reshape(ks.size, n).min(axis=1)
        payload["environments"] = [
            {"stiffness": float(k), "spectral_radius": float(p),
             "J2": None if not np.isfinite(j) else float(j),
             "verdict": {1: "stable", 0: "marginal", -1: "unstable"}[int(v)]}
            for k, p, j, v in zip(ks, rho, J, ok, strict=True)]
        worst = int(np.argmax(rho))
        text += (f"\nover {ks.size} environments {ks.min():g}–{ks.max():g} N/m: largest ρ = "
                 f"{rho[worst]:.6g} at k_e = {ks[worst]:g} N/m")
        stable = stable and bool(np.all(ok == 1))
    _emit(args, payload, text)
    return EXIT_OK if stable else EXIT_FAILED  # an unstable loop's cost is not usable


def _alpha_choice_keys(design) -> dict[str, Any]:
    """When α is "optimal": the common α* and every axis' α* (the n-DOF policy)."""
    if not design.alpha_is_optimal:
        return {}
    return {"alpha_opt": design.alpha_choice.alpha_opt,
            "alpha_opt_per_axis": design.alpha_choice.alpha_opt_per_axis}


def cmd_duty_map(args: argparse.Namespace, cfg: Config) -> int:
    from ..compute import cluster

    design = _design(cfg)
    with cluster(compute_of(args, cfg), robot=False, progress=_bars()) as (_, where):
        dm = design.duty_map()  # chunks of environments on a cluster
    payload = {**dm.to_dict(), "conventions": design.conventions,  # NaN J2 become null
               "compute": where.to_dict() if where.scheduler else None}
    lines = [f"k_d* = {kd:8.3f}  k_e = {ke:9.3f}  α* = {a:.3g}" for kd, ke, a in
             zip(dm.desired_stiffness, dm.environment_stiffness, dm.alpha_opt, strict=True)]
    _emit(args, payload, "\n".join(lines) + "\n" + where.line())
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace, cfg: Config) -> int:
    from ..stage2.implementation import evaluate, simulate_loop

    _check_alpha(args.alpha)
    if args.seed is not None and args.seed < 0:
        raise ParameterError(f"must be >= 0, got {args.seed}", parameter="--seed")
    if args.robot:
        from .robot import cmd_simulate_robot  # the robots' commands: only when run

        return cmd_simulate_robot(args, cfg)
    for flag, path in (("--csv", args.csv), ("--netcdf", args.netcdf), ("--engine", args.engine),
                       ("--contact", args.contact), ("--approach", args.approach),
                       ("--scheduler", args.scheduler), ("--workers", args.workers),
                       ("--chunk-size", args.chunk_size)):
        if path:  # the one-axis loop has none of these: say so rather than ignore the flag
            raise ParameterError("is for a robot run: add --robot two-link or --robot urdf",
                                 parameter=flag)
    design = _design(cfg, alpha=args.alpha)
    axis = design.one_axis("simulate")
    args.seed = 0 if args.seed is None else args.seed
    dist = design.loop_disturbances
    res = simulate_loop(axis, design.alpha, horizon=design.horizon, **dist, seed=args.seed)
    # the loop's linear part decides stability; a run that diverges has no cost
    lin = evaluate(axis, design.alpha, horizon=design.horizon)
    stable = lin.stable and bool(np.all(np.isfinite(res.x)))
    payload = {"alpha": res.alpha, "J2": res.J2 if stable else None,
               "J2_raw": res.J2, "stable": stable, "verdict": lin.verdict.name.lower(),
               "spectral_radius": lin.spectral_radius,
               "t": res.t, "x": res.x, "x_ref": res.x_ref, "seed": args.seed,
               **dist,
               "conventions": design.conventions}
    tkeys, tline = target_keys(args, design)
    payload.update(tkeys)
    J2 = format(res.J2, ".6g") if stable else "diverges (the loop is not stable)"
    text = (f"nonlinear loop, α = {res.alpha:g}, f_c = {dist['coulomb_friction']:g}"
            f" N, σ_F = {dist['force_noise_std']:g} N, seed {args.seed}: J2 = {J2}\n{tline}")
    _emit(args, payload, text)
    return EXIT_OK if stable else EXIT_FAILED


def _learned(args: argparse.Namespace, cfg: Config):
    from ..signoff.log import learn_log

    return learn_log(cfg, args.samples)


def _log_payload(lg) -> dict[str, Any]:
    ke = lg.environment_stiffness
    one = ke.shape == (1, 1)
    return {"K": lg.result.K, "K_lqr": lg.K_lqr, "relative_error": lg.relative_error,
            "iterations": list(lg.result.iterations), "rank": lg.result.rank,
            "target": lg.target.to_dict(), "theta_condition": lg.result.theta_condition,
            "environment_stiffness": float(ke[0, 0]) if one else ke,
            "environment_stiffness_spread": (lg.environment_stiffness_spread[:, 0, 0] if one
                                             else lg.environment_stiffness_spread),
            "bootstrap_failures": lg.bootstrap_failures, "samples": lg.samples,
            "sample_time": lg.sample_time, "trust": lg.trust.to_dict(),
            "estimator": lg.result.estimator_info(),
            "other_input": ({"source": lg.other_source, "K": lg.K_other,
                             "relative_difference": lg.input_disagreement}
                            if lg.other_source else None)}


def cmd_adp(args: argparse.Namespace, cfg: Config) -> int:
    from ..stage1.adp import adapt_impedance

    if args.robot:
        from .robot import adapt_robot  # the robots' commands: only when run

        return adapt_robot(args, cfg)
    if args.effects:
        raise ParameterError("measures the effects of a robot run: add --robot",
                             parameter="--effects")
    if args.engine:  # the learning from a log or the linear model has no plant
        raise ParameterError("chooses the plant of a robot run: add --robot",
                             parameter="--engine")
    if args.horizon is not None:  # the log's and the linear model's spans are their own
        raise ParameterError("is the length of a robot run: add --robot",
                             parameter="--horizon")
    if args.samples:
        lg, src = _learned(args, cfg)
        payload = {**_log_payload(lg), "log": str(args.samples), "log_source": src}
        ke = payload["environment_stiffness"]
        lo, hi = payload["environment_stiffness_spread"] if np.ndim(ke) == 0 else (None, None)
        text = (f"ADP (Algorithm 1) on {lg.samples} logged samples at {lg.sample_time:g} s: "
                f"{len(lg.result.iterations) - 1} iterations, rank {lg.result.rank}\n"
                f"  K     = {_fmt(lg.result.K)}\n  target (27): C_d = "
                f"{_fmt(lg.target.damping)}, K_d = {_fmt(lg.target.stiffness)}, K'_d = "
                f"{_fmt(lg.target.reference_stiffness)}\n  environment stiffness by (61): "
                + (f"{ke:.6g} N/m (bootstrap 5–95 %: {lo:.6g} … {hi:.6g})" if lo is not None
                   else _fmt(ke))
                + f"\n  against the configured environment's LQR: ‖K − K*‖/‖K*‖ = "
                  f"{lg.relative_error:.3e}\n  {lg.trust.verdict}")
        text += f"\n  input: {(src or {}).get('u_source', 'the log')}"
        if lg.other_source:  # the log's other input, learned too: how far they agree
            dis = lg.input_disagreement
            text += (f"\n  beside it, {lg.other_source}: ‖K_other − K‖/‖K‖ = "
                     + (f"{dis:.3g}" if np.isfinite(dis) else "nothing learned"))
        for note in (src or {}).get("notes", []):  # what the reader did the log did not say
            text += f"\n  log: {note}"
        _emit(args, payload, text)
        return EXIT_OK if lg.trust.trustworthy else EXIT_FAILED

    from ..stage1.model import stage1_model
    from ..stage1.trust import assess

    res = adapt_impedance(cfg.environment, cfg.adaptation)
    trust = assess(res.data, res.result, cfg.adaptation,
                   stage1_model(cfg.environment, cfg.adaptation).Q, n=cfg.n)
    payload = {**res.to_dict(), "trust": trust.to_dict()}
    text = (f"ADP (Algorithm 1): {len(res.result.iterations) - 1} iterations, rank "
            f"{res.result.rank}\n  K     = {_fmt(res.result.K)}\n  K_lqr = {_fmt(res.K_lqr)}\n"
            f"  ‖K − K*‖/‖K*‖ = {res.relative_error:.3e}; transition Hurwitz: "
            f"{res.transition_hurwitz}\n  {trust.verdict}")
    _emit(args, payload, text)
    return EXIT_OK if trust.trustworthy else EXIT_FAILED


def cmd_certify(args: argparse.Namespace, cfg: Config) -> int:
    from ..stage2.certify import certify_implementation, certify_nominal

    k = _stiffness_interval(args)
    design = _design(cfg, stiffness=k)
    k = design.stiffness_range
    if args.model == "nominal":
        cert = certify_nominal(design.target, cfg.environment, cfg.inner_loop, stiffness=k)
        extra = {}
    else:
        cert = certify_implementation(design.axes, alpha=design.alpha, stiffness=k)
        extra = {"alpha": design.alpha, **_alpha_choice_keys(design),
                 "conventions": design.conventions}
    payload = {**cert.to_dict(), "environment_stiffness": list(k), "model": args.model, **extra}
    text = (f"{'CERTIFIED' if cert.certified else 'NOT CERTIFIED'} ({cert.method}) for "
            f"G_m ∈ [{k[0]:g}, {k[1]:g}] N/m: {cert.reason}\n  proves: {cert.proves}\n"
            f"  does not prove: {cert.does_not_prove}")
    tkeys, tline = target_keys(args, design)
    _emit(args, {**payload, **tkeys}, text + "\n" + tline)
    return EXIT_OK if cert.certified else EXIT_FAILED


def cmd_tune(args: argparse.Namespace, cfg: Config) -> int:
    from ..stage2.tune import tune_inner_loop

    k = _stiffness_interval(args)
    for flag, v, low in (("--design-points", args.design_points, 1),
                         ("--check-points", args.check_points, 1), ("--coarse", args.coarse, 0)):
        if v < low:
            raise ParameterError(f"must be >= {low}, got {v}", parameter=flag)
    design = _design(cfg, stiffness=k)
    k = design.stiffness_range
    axis = design.one_axis("tuning")
    from ..stage2.tune import TuneSearch

    search = TuneSearch(design_points=args.design_points, check_points=args.check_points,
                        coarse=args.coarse)
    kw = {"stiffness": k, "search": search, "horizon": design.horizon, "progress": _bars()}
    periods = None
    if args.periods:
        try:
            periods = [float(v) for v in args.periods.split(",")]
        except ValueError as exc:
            raise ParameterError("expected comma-separated periods, e.g. 0.01,0.02,0.04",
                                 parameter="--periods") from exc
    from ..compute import cluster

    # on a cluster: the coarse start's candidates (and each period's tuning) one task each
    with cluster(compute_of(args, cfg), robot=False, progress=_bars()) as (_, where):
        if periods:
            from ..stage2.tune import tune_with_period

            r = tune_with_period(cfg.environment, cfg.adaptation, axis, periods=periods, **kw)
        else:
            r = tune_inner_loop(cfg.environment, cfg.adaptation, axis, **kw)
    payload = {**r.to_dict(), "conventions": design.conventions,
               "compute": where.to_dict() if where.scheduler else None}
    text = (f"tuned L_p = {r.Lp:.6g}, L_v = {r.Lv:.6g} at δ = {r.period:g} s (solver: "
            f"{r.ipopt_status}); worst-case J2 "
            f"over k_e ∈ [{k[0]:g}, {k[1]:g}] = {r.worst_J2:.4g} vs {r.baseline_worst_J2:.4g} "
            f"for L_p = 1e6, L_v = 500 ({r.improvement:.3g}x); all stable: {r.all_stable}")
    tkeys, tline = target_keys(args, design)
    _emit(args, {**payload, **tkeys}, text + "\n" + tline + "\n" + where.line())
    ok = r.usable  # gains from a solver run that did not succeed are not tuned gains
    if not ok:
        sys.stderr.write(f"hiac-design tune: result not usable: {r.ipopt_status}"
                         f"{'' if r.all_stable else '; not every environment is stable'}\n")
    return EXIT_OK if ok else EXIT_FAILED


def _stiffness_interval(args: argparse.Namespace) -> tuple[float, float] | None:
    """The interval ``--environment-stiffness`` spans (None: the configured one)."""
    if not args.environment_stiffness:
        return None
    k = parse_stiffness(args.environment_stiffness)
    return float(k.min()), float(k.max())
