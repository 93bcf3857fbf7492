"""The robot commands of the command line: ``axis``, ``simulate --robot``, ``validate``,
``adp --robot``. Each builds one :class:`~hiac_design.robots.setup.RobotSetup` and runs it from
the design's per-axis model, so every convention reaches every run."""

from __future__ import annotations

import argparse

import numpy as np

from ..compute import cluster
from ..config import Config
from ..engines import BOTH, engine_names
from ..exceptions import ParameterError
from .arguments import parse_stiffness
from .common import EXIT_FAILED, EXIT_OK, _bars, _design, _emit, _fmt, compute_of, target_keys

__all__ = ["adapt_robot", "cmd_axis", "cmd_simulate_robot", "cmd_validate", "robot_design"]


def robot_design(args: argparse.Namespace, cfg: Config, **kw):
    """The command's design with its robot (:attr:`Design.robot
    <hiac_design.design.Design.robot>`): ``[robot]``, the arm of Table I without one, or
    ``--robot`` of another kind with that kind's defaults; ``--engine``, ``--contact`` and
    ``--approach`` over their keys, through the design's one override path."""
    keys: dict[str, object] = {"robot.kind": getattr(args, "robot", None) or (
        cfg.robot.kind if cfg.robot is not None else "two-link")}
    if getattr(args, "engine", None):
        keys["robot.engine"] = args.engine
    if getattr(args, "contact", None):
        keys["environment.contact"] = args.contact
    if getattr(args, "approach", None):
        keys["robot.approach"] = dict(zip(("distance", "speed"), args.approach, strict=True))
    return _design(cfg, overrides=keys, **kw)


def _one_axis(design, what: str):
    if design.n != 1:
        raise ParameterError("the robot's environment acts along one task axis: give a 1-DOF "
                             f"configuration for {what}", parameter="environment")
    return design.axes[0]


def cmd_simulate_robot(args: argparse.Namespace, cfg: Config) -> int:
    """Stage 2 on the robot of [robot] (or the arm of Table I) at the configured target."""
    from .._outputs import check_file

    for flag, path in (("--netcdf", args.netcdf), ("--csv", args.csv)):
        if path:
            check_file(path, flag=flag)
    design = robot_design(args, cfg, alpha=args.alpha)
    setup = design.robot
    ax = _one_axis(design, "simulate --robot")
    seed = setup.seed if args.seed is None else args.seed
    with cluster(compute_of(args, cfg), progress=_bars()) as (_, where):  # one task
        runs = setup.simulate(ax, alphas=[design.alpha], horizon=design.horizon, noise=True,
                              seed=seed, progress=f"{setup.name} run")
    # the verdict is the robot's own period map's; the run checks what it cannot see
    stable_run = bool(runs.stable[0])
    if not design.controller.spec.robot_period_map:  # the time run's verdict alone
        return _emit_run_only(args, design, setup, ax, runs, seed, where, stable_run)
    fl = setup.floquet(ax, alphas=[design.alpha])
    verdict = fl.verdict_names()[0]
    stable = verdict == "stable" and stable_run
    rho = float(fl.spectral_radius[0])
    period = ax.N * ax.ts
    from ..robots.simulate import run_can_see, window_growth

    growth = float(window_growth(rho, period))
    visible = bool(run_can_see(rho, period))
    run_note = _run_note(fl, stable_run=stable_run, growth=growth, visible=visible)
    _write_run_files(args, runs, setup)
    limits, contact = runs.limits[0], runs.contact[0]
    usable = bool(runs.usable[0])
    usable = usable and stable
    engines = _both_engines(setup, ax, design, runs, seed) if setup.engine == BOTH else None
    tkeys, tline = target_keys(args, design)
    if engines is not None:
        usable = usable and engines["agree"]
    payload = {"J2": float(runs.J2[0]) if stable else float("nan"), "stable": stable,
               "usable": usable, "spectral_radius_robot": rho, "verdict_robot": verdict,
               "margin_robot": 1.0 - rho, "stable_run": stable_run,
               "run_can_decide": bool(visible), "run_note": run_note,
               "robot_period_map": {"route": fl.route, "tolerance": fl.tolerance,
                                    "left_out": list(fl.left_out),
                                    "multipliers": fl.to_dict()["multipliers"][0],
                                    "split": fl.split[0]},
               "alpha": float(runs.alpha[0]),
               "t": runs.t, "x": runs.x[0, :, runs.axis], "x_ref": runs.x_ref[0],
               "force": runs.force[0], "contact_report": contact, "limits": limits,
               **setup.describe(), "environment_stiffness": ax.Gm,
               "noise_std": setup.noise_std, "seed": seed, "conventions": design.conventions,
               "engines": engines, "compute": where.to_dict(), **tkeys}
    J2 = format(float(runs.J2[0]), ".6g") if stable else "none (not stable)"
    onset = ("" if contact["contact"] == "attached" else
             "; no contact" if contact["onset"] is None else
             f"; contact at {contact['onset']:g} s, {contact['losses']} loss(es) after it")
    beyond = ("; NOT USABLE, beyond the robot's limits: " + "; ".join(limits["exceeded"])
              if limits["exceeded"] else "")
    engine = (", then ".join(engine_names()) if setup.engine == BOTH else setup.engine)
    _emit(args, payload, f"{setup.name} ({engine}), {setup.frame} along "
                         f"{setup.task_axis}, stage 2 at α = {runs.alpha[0]:g}, k_e = "
                         f"{ax.Gm:g} N/m: {verdict.upper()} by the robot's period map "
                         f"(ρ_robot = {rho:.6g} per period, {fl.route}); J2 = {J2}, peak "
                         f"force {contact['peak_force'] or 0:.4g} N{onset}{beyond}\n"
                         f"  {run_note}" + ("" if engines is None else
                                            "\n  " + engines["text"]) + "\n" + tline
                         + "\n" + where.line())
    return EXIT_OK if usable else EXIT_FAILED

def _run_note(fl, *, stable_run: bool, growth: float, visible: bool) -> str:
    """What the time run adds to the robot's period map's verdict (``fl``, one cell)."""
    from ..robots.simulate import GROWTH, WINDOW

    verdict = fl.verdict_names()[0]
    if verdict == "undecided":
        return "the robot's period map gives no verdict: " + fl.reasons()[0]
    if verdict == "stable" and not stable_run:
        return ("the time run grows or diverges where ρ_robot says stable: what the "
                "linearisation leaves out decides it (" + ("; ".join(fl.left_out) or
                                                         "amplitude, limits") + ")")
    if verdict != "stable" and stable_run:
        return (f"the time run's test passed, but it cannot see a growth of "
                f"{growth:.3g}x per {WINDOW:g} s (it needs "
                f"{GROWTH:g}x): ρ_robot decides" if not visible else
                "the time run stayed bounded where ρ_robot says unstable (its amplitude "
                "or friction limits it): ρ_robot decides")
    return "the time run agrees"


def _write_run_files(args: argparse.Namespace, runs, setup) -> None:
    """The run's --netcdf (with the robot's description) and --csv files, where asked."""
    if args.netcdf:
        ds = runs.to_dataset()
        ds.attrs.update({k: str(v) for k, v in setup.describe().items()})
        ds.to_netcdf(args.netcdf, engine="netcdf4")
    if args.csv:
        cols = np.column_stack([runs.t, runs.x[0], runs.x_ref[0], runs.force[0],
                                runs.torque[0]])
        header = (["t"] + [f"x_{a}" for a in runs.task_axes] + ["x_ref", "F_e"]
                  + [f"tau{j + 1}" for j in range(runs.torque.shape[2])])
        np.savetxt(args.csv, cols, delimiter=",", comments="", header=", ".join(header))



def _emit_run_only(args, design, setup, ax, runs, seed, where, stable_run: bool) -> int:
    """``simulate --robot`` of a controller the robot's period map does not run: the time
    run's verdict, the period map's said not applicable (never a number it did not give)."""
    usable = bool(runs.usable[0]) and stable_run
    tkeys, tline = target_keys(args, design)
    why = (f"not applicable: the robot's period map does not run the "
           f"{design.controller.kind} controller; the time run's test decides")
    contact = runs.contact[0]
    payload = {"J2": float(runs.J2[0]) if stable_run else float("nan"), "stable": stable_run,
               "usable": usable, "spectral_radius_robot": None,
               "verdict_robot": "not applicable", "stable_run": stable_run,
               "run_note": why, "robot_period_map": None, "alpha": float(runs.alpha[0]),
               "t": runs.t, "x": runs.x[0, :, runs.axis], "x_ref": runs.x_ref[0],
               "force": runs.force[0], "contact_report": contact, "limits": runs.limits[0],
               **setup.describe(), "environment_stiffness": ax.Gm,
               "noise_std": setup.noise_std, "seed": seed, "conventions": design.conventions,
               "compute": where.to_dict(), **tkeys}
    J2 = format(float(runs.J2[0]), ".6g") if stable_run else "none (not stable)"
    _emit(args, payload, f"{setup.name} ({setup.engine}), {setup.frame} along "
                         f"{setup.task_axis}, {design.controller.kind} at α = "
                         f"{runs.alpha[0]:g}, k_e = {ax.Gm:g} N/m: "
                         f"{'STABLE' if stable_run else 'NOT STABLE'} by the time run; J2 = "
                         f"{J2}\n  {why}\n{tline}\n{where.line()}")
    return EXIT_OK if usable else EXIT_FAILED


def _both_engines(setup, ax, design, first, seed) -> dict:
    """``[robot] engine = "both"``: the same run on every other registered engine beside the
    first's (``first``, already run), each compared with it as the sign-off's approach check
    compares them (onset, losses, peak force within ENGINE_FORCE_RTOL) and by J2 (within the
    same tolerance): each engine's numbers, and whether they agree. The period map and the
    first line are the first engine's."""
    from ..signoff.robot import ENGINE_FORCE_RTOL

    name, *others = engine_names()
    runs = {name: first, **{e: setup.with_(engine=e).simulate(
        ax, alphas=[design.alpha], horizon=design.horizon, noise=True, seed=seed,
        progress=f"{setup.name} run ({e})") for e in others}}
    rows, problems = {}, []
    for e, r in runs.items():
        c = r.contact[0]
        rows[e] = {"J2": float(r.J2[0]) if r.stable[0] else None,
                   "stable_run": bool(r.stable[0]), "usable": bool(r.usable[0]),
                   "peak_force": c["peak_force"], "onset": c["onset"], "losses": c["losses"]}
    a = rows[name]
    for e in others:
        b, which = rows[e], "" if len(others) == 1 else f" ({name} and {e})"
        if a["stable_run"] != b["stable_run"]:
            problems.append("one run is stable, the other not" + which)
        for key in ("J2", "peak_force"):
            x, y = a[key] or 0.0, b[key] or 0.0
            if abs(x - y) > ENGINE_FORCE_RTOL * max(abs(x), abs(y), 1e-300):
                problems.append(f"{key} differs by more than {ENGINE_FORCE_RTOL:.0%}" + which)
        if (a["onset"], a["losses"]) != (b["onset"], b["losses"]):
            problems.append("the contact's onset or losses differ" + which)

    def fmt(v):
        return "none" if v is None else f"{v:.6g}"

    text = ("engines: " + "; ".join(f"{e} J2 = {fmt(r['J2'])}, peak force "
                                    f"{fmt(r['peak_force'])} N" for e, r in rows.items())
            + ": " + ("they agree" if not problems else
                      "they DISAGREE (" + "; ".join(problems) + ")"))
    return {**rows, "agree": not problems, "problems": problems,
            "tolerance": ENGINE_FORCE_RTOL, "text": text}


def _input_info(adaptation, axis_model) -> dict[str, object]:
    """Where the data's input came from (the report states it)."""
    from ..robots.adaptation import input_shift

    ad = adaptation
    if ad.input_source == "commanded":
        return {"source": "commanded", "align_delay": ad.align_delay, "force_shift": None,
                "text": "u of (13): the command u = −K ξ + v"}
    shift = input_shift(ad, force_delay_samples=axis_model.d,
                        force_sampling=axis_model.force_sampling)
    return {"source": "measured", "align_delay": ad.align_delay, "force_shift": shift,
            "force_filter_inverted": axis_model.force_filter < 1.0,
            "text": f"u of (13) by (18): the measured force {shift} sample(s) later, less "
                    "H_d times the acceleration over each hold"}


def adapt_robot(args: argparse.Namespace, cfg: Config) -> int:
    """Algorithm 1 online on the robot in the configured environment (``adp --robot``)."""
    from ..robots.adaptation import exploration_time

    design = robot_design(args, cfg)
    setup = design.robot
    env, ad = cfg.environment, cfg.adaptation
    if env.stiffness.shape != (1, 1):
        raise ParameterError("the robot's environment acts along one task axis: give a 1-DOF "
                             "configuration for it", parameter="environment")
    if args.horizon is not None and not (np.isfinite(args.horizon) and args.horizon > 0):
        raise ParameterError(f"must be a finite number of seconds > 0, got {args.horizon!r}",
                             parameter="--horizon")
    horizon = (args.horizon if args.horizon is not None
               else exploration_time(ad, design.axes[0].ts) + ad.transition_time + 2.0)
    r = setup.adapt(ad, env, design.axes[0], horizon=horizon,
                    progress=f"Algorithm 1 on the {setup.name}")
    res = r.results[0]
    trust = r.trust(0)
    payload = {**setup.describe(), "environment_stiffness": float(r.stiffness[0]),
               "learned": res is not None, "reason": r.reasons[0] or None,
               "K": res.K if res is not None else None, "K_lqr": r.K_lqr,
               "relative_error": float(r.relative_error[0]) if res is not None else None,
               "iterations": list(res.iterations) if res is not None else [],
               "rank": res.rank if res is not None else None, "t_l": r.t_l[0],
               "transition_time": r.transition_time, "horizon": horizon,
               "max_excursion": float(abs(r.x[0]).max()),
               "target": r.target(0), "noise_std": setup.noise_std, "seed": setup.seed,
               "trust": None if trust is None else trust.to_dict(), "effects": None,
               "failure": r.failures[0].value if r.failures[0] is not None else None,
               "estimator": res.estimator_info() if res is not None else
               {"name": ad.estimator},
               "input": _input_info(ad, design.axes[0])}
    if res is None:
        text = (f"Algorithm 1 on the {setup.name}, k_e = {r.stiffness[0]:g} N/m: no "
                f"result — {r.reasons[0]}")
    else:
        text = (f"Algorithm 1 on the {setup.name}, k_e = {r.stiffness[0]:g} N/m: "
                f"exploration until t_l = {r.t_l[0]:g} s, {len(res.iterations) - 1} "
                f"iterations, rank {res.rank}\n  K     = {_fmt(res.K)}\n  K_lqr = "
                f"{_fmt(r.K_lqr)}\n  ‖K − K*‖/‖K*‖ = {r.relative_error[0]:.3e}\n  "
                f"{trust.verdict}\n  {payload['input']['text']}; {ad.estimator} estimator")
    # what breaks it, measured one effect at a time (not where the robot left its reach)
    from ..robots.adaptation import LearningFailure

    learning_failed = res is None and r.failures[0] in (LearningFailure.LEARNING,
                                                        LearningFailure.DATA)
    if args.effects or learning_failed or (res is not None and not trust.trustworthy):
        from ..robots.stage1_effects import effects_one_at_a_time, largest

        effects = effects_one_at_a_time(setup, ad, env, design.axes[0], horizon=horizon,
                                        progress=_bars())
        worst = largest(effects)
        payload["effects"] = effects
        payload["largest_contributor"] = worst["effect"]
        rows = "\n".join(
            f"    {e['effect']:45s} error "
            + ("—" if e["relative_error"] is None else f"{e['relative_error']:.3g}")
            + ", spread " + ("—" if e["spread"] is None else f"{e['spread']:.3g}")
            for e in effects)
        head = ("NO RESULT" if res is None else "trustworthy" if trust.trustworthy
                else "NOT TRUSTWORTHY")
        text += (f"\n  {head}; measured one effect at a time (error to K*, spread):\n{rows}"
                 f"\n  largest contributor: {worst['effect']}")
    _emit(args, payload, text)
    return EXIT_OK if res is not None and trust.trustworthy else EXIT_FAILED


def cmd_validate(args: argparse.Namespace, cfg: Config) -> int:
    """The linear per-axis model against the robot; exit 1 where they disagree."""

    from .._outputs import check_file
    from ..robots.validate import validate_linear_model

    if args.plot:
        check_file(args.plot, flag="--plot")
    design = robot_design(args, cfg)
    setup = design.robot
    axis = design.one_axis("validate")
    if args.environment_stiffness:
        ks = parse_stiffness(args.environment_stiffness).tolist()
    else:
        ks = design.validation_stiffness(setup.kind)
    with cluster(compute_of(args, cfg), progress=_bars()) as (_, where):
        try:
            v = validate_linear_model(setup, axis, cfg.environment, cfg.adaptation,
                                      stiffness=ks, horizon=design.horizon, target=cfg.target,
                                      progress=f"validate on the {setup.name}")
        except ParameterError as exc:  # too many environments: the flag's, where it set them
            if exc.parameter == "stiffness" and args.environment_stiffness:
                raise exc.renamed("--environment-stiffness") from None
            raise
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ax = v.plot()
        ax.figure.savefig(args.plot, dpi=110)
        plt.close(ax.figure)
    bad = v.disagreements()
    payload = {"environments": v.environments(), **setup.describe(),
               "robot_inertia": v.axis.robot_inertia, "inertia_estimate":
               v.axis.inertia_estimate, "viscous_friction": v.axis.viscous_friction,
               "disturbance_force": v.axis.disturbance_force, "agree": not bad,
               "disagreements": bad, "run_notes": v.notes(),
               "robot_period_map": {"route": v.floquet.route,
                                    "tolerance": v.floquet.tolerance,
                                    "left_out": list(v.floquet.left_out)},
               "conventions": design.conventions, "compute": where.to_dict()}
    from ..robots.validate import RHO_RTOL

    far = v.rho_outliers()
    payload.update({"rho_tolerance": RHO_RTOL, "rho_agree": not far, "rho_outliers": far})
    lines = _validate_lines(design, v, payload, bad, far)
    tkeys, tline = target_keys(args, design)
    _emit(args, {**payload, **tkeys}, "\n".join([*lines, tline]) + "\n" + where.line())
    return EXIT_OK if not bad else EXIT_FAILED


def _validate_lines(design, v, payload: dict, bad: list, far: list) -> list[str]:
    """What ``validate`` says: per environment, α* (or the one α of a controller that does
    not switch), the verdicts and ρ; then what the robot's verdicts leave out, and the
    agreement."""
    from ..robots.validate import RHO_RTOL

    setup = design.robot
    def rho_line(e) -> str:
        worst = float(np.nanmax(np.abs(e["spectral_radius_relative_difference"])))
        return (f"ρ_robot/ρ − 1 within ±{RHO_RTOL:g}: largest {worst:.2g}" if worst <= RHO_RTOL
                else
                f"ρ_robot/ρ − 1 up to ±{worst:.2g}, beyond the tolerance ±{RHO_RTOL:g}")
    def alpha_part(e) -> str:  # a controller that does not switch has no α* to compare
        if not design.switches:
            return (f"α = {design.alpha_snapped:g} (the {design.controller.kind} controller "
                    "does not switch)")
        return f"α* linear {e['alpha_opt_linear']:g}, {setup.name} {e['alpha_opt_robot']:g}"

    lines = [f"k_e = {e['environment_stiffness']:g} N/m: {alpha_part(e)}; verdicts agree: "
             f"{'yes' if e['verdicts_agree'] else 'no'} ({rho_line(e)})"
             for e in payload["environments"]]
    lines.append(f"the robot's verdicts: ρ_robot of its own period map ({v.floquet.route}); "
                 + ("; ".join(v.floquet.left_out) if v.floquet.left_out else
                    "nothing left out"))
    lines += [f"note: {n}" for n in v.notes()]
    step = f"{v.alpha_step:g}"
    if bad:
        lines.append("DISAGREE: " + "; ".join(bad)
                     + (f"; ρ beyond ±{RHO_RTOL:g}: " + "; ".join(far) if far else ""))
    alpha_star = f", α* within one grid step ({step})" if design.switches else ""
    if not bad and not far:
        lines.append(f"the linear model agrees with the robot: every stability verdict "
                     f"equal{alpha_star}, ρ_robot/ρ − 1 within ±{RHO_RTOL:g} on every cell")
    elif not bad:  # the verdicts agree; ρ does not, and the cells are named
        lines.append(f"the verdicts agree (every stability verdict equal{alpha_star}); ρ does "
                     f"NOT agree within ±{RHO_RTOL:g}: " + "; ".join(far))
    return lines


def cmd_axis(args: argparse.Namespace, cfg: Config) -> int:
    """The per-axis model at every pose of the task, and its ranges."""
    from ..robots.coupling import task_coupling

    design = robot_design(args, cfg)
    setup = design.robot
    if args.axis:
        if args.axis not in setup.robot.task_axes:
            raise ParameterError(f"must be one of {', '.join(setup.robot.task_axes)}, got "
                                 f"{args.axis!r}", parameter="--axis")
        # the same setup along another axis (its engine, contact and approach kept)
        setup = setup.with_(axis=setup.robot.task_axes.index(args.axis))
    ax = setup.axis_parameters()
    design = design if cfg.environment.stiffness.shape == (1, 1) else None
    poses = setup.poses(design.axes[0] if design is not None else None,
                        horizon=design.horizon if design is not None else None)
    coupling = task_coupling(setup.robot, setup.q0)
    payload = {**ax.to_dict(), **setup.describe(), "q0": list(ax.q0),
               "poses": poses.to_dict(), "implementation_toml": ax.implementation_toml(),
               "coupling": coupling.to_dict()}
    r = poses.ranges
    text = (f"{setup.name}, {setup.frame} along {ax.axis} at q0 = "
            f"{[round(v, 4) for v in ax.q0]} (at {setup.start_position.round(4).tolist()} m; "
            f"{setup.branch}; gravity compensated with the {setup.gravity} model):\n"
            + ax.implementation_toml()
            + f"over {len(poses.poses)} poses ({poses.source}):\n"
            + "\n".join(f"  {k} in [{lo:.4g}, {hi:.4g}]" for k, (lo, hi) in r.items())
            + (f"\n  nearest joint limit {poses.nearest_joint_limit:.3g} rad"
               if poses.nearest_joint_limit is not None else "")
            + _coupling_text(coupling))
    _emit(args, payload, text)
    return EXIT_OK


def _coupling_text(c) -> str:
    """The task axes' apparent-mass matrix and its estimate at q0 (docs/models.md, 4.5)."""
    if len(c.names) < 2:
        return ""
    rows = "\n".join(f"    {n:>3} " + " ".join(f"{v:10.4g}" for v in row) + "   "
                     + " ".join(f"{v:10.4g}" for v in est)
                     for n, row, est in zip(c.names, c.mass, c.mass_estimate, strict=True))
    units = ("kg; kg·m between a translation and a rotation, kg·m² between rotations"
             if any(n in ("rx", "ry", "rz") for n in c.names) else "kg")
    return (f"\nthe task axes coupled at q0 ({', '.join(c.names)}): M = ((Λ⁻¹)_SS)⁻¹ [{units}], "
            f"then M̂ = M (Λ⁻¹ Λ̂)_SS\n{rows}")
