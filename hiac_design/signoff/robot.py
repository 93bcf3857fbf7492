"""The sign-off's robot checks: does the linear model the verdicts rest on agree with the robot?

With a ``[robot]`` section, the stability check decides every cell — every pose of the task x
every environment of the signed range (its ends and the configured one) x every duty cycle
j/N — on the robot by ρ_robot of the robot's own period map (:mod:`hiac_design.robots.floquet`)
and puts it beside the linear per-axis model's ρ with the robot's m, m̂, b and f at that pose:
it passes when their verdicts are equal on every cell and the design's α is stable on the
robot everywhere, and names the worst cell. The α* check runs the configured environment on
the robot in the time domain over every α (the target, conventions and α of the design,
through the one robot entry point :class:`~hiac_design.robots.setup.RobotSetup`): α* of the
robot's runs within one grid step of the linear model's. The robot's time response at the
chosen α is a figure; the per-axis model over the task's poses is a table.

The third check runs an approach (``[robot] approach``, else 5 mm at 2 cm/s) onto the stiffest
environment of the range with a unilateral contact, and fails on a bounce (a loss of contact
after onset while the reference presses: one while it moves away from the surface is a
retraction it commands, reported, not failed), no contact, a torque, speed or position limit
exceeded, or — with ``[robot] engine = "both"`` — another engine's run disagreeing with the
first's (native, then MuJoCo: the registry's order); its
force and position are a
figure.
"""

from __future__ import annotations

import numpy as np

from ..compute import current_executor, submit
from ..design import Design
from ..engines import BOTH, engine_names
from .checks import Check, not_applicable, robot_cells, with_pose
from .coupled import coupled_check, not_assessed

__all__ = ["approach_runs", "contact_check", "robot_checks", "robot_response"]

NAME = "robot: the linear model's stability verdicts hold on it"
NAME_ALPHA = "robot: the linear model's α* holds on it"
WHY = ("Every stability verdict rests on the one-axis linear model; the robot it stands for "
       "must be stable (or not) at the same duty cycles.")
WHY_ALPHA = ("α* is chosen on the linear model; on the robot it must be within one grid step "
             "of the robot's own.")


NAME_CONTACT = "robot: an approach onto the stiffest environment keeps contact and limits"
WHY_CONTACT = ("The linear model starts in contact and never leaves it; a robot reaches the "
               "surface and may bounce, chatter or leave it, or exceed a joint's torque or "
               "speed on the way: does it, on the stiffest environment it is signed for?")
# the approach run when [robot] approach is not given: 5 mm before the surface at 2 cm/s
DEFAULT_APPROACH = (0.005, 0.02)
# engines agree when onset and losses are equal and peak forces within this (relative)
ENGINE_FORCE_RTOL = 0.05


def _na(reason: str) -> list[Check]:
    return [not_applicable(NAME, WHY, reason), not_assessed(reason),
            not_applicable(NAME_ALPHA, WHY_ALPHA, reason, kind="performance"),
            not_applicable(NAME_CONTACT, WHY_CONTACT, reason)]


class _Later:
    """``fn(*args, **kw)``: on the enclosing cluster it starts at once, as one task, and runs
    beside the other checks; in this process when its result is asked for."""

    def __init__(self, fn, *args, **kw):
        ex = current_executor()
        self._call = (fn, args, kw)
        self._future = None if ex is None else submit(ex, fn, *args, **kw)

    def result(self):
        if self._future is not None:
            return self._future.result()
        fn, args, kw = self._call
        return fn(*args, **kw)


def approach_runs(design: Design) -> dict:
    """The approach onto the stiffest environment of the range, unilateral contact, at the
    design's α, noise off: one run per engine asked for (``[robot] engine = "both"``: every
    registered engine), each a :class:`_Later` (``.result()``: its RobotRuns)."""
    setup = design.robot
    approach = setup.approach or DEFAULT_APPROACH
    engines = engine_names() if setup.engine == BOTH else (setup.engine,)
    k = float(design.stiffness_range[1])
    return {e: _Later(setup.with_(engine=e, contact="unilateral", approach=approach).simulate,
                      design.axes[0], stiffness=[k], alphas=[design.alpha_snapped],
                      horizon=design.horizon) for e in engines}


def contact_check(design: Design, figures: list, started: dict | None = None) -> Check:
    """The approach check (see :data:`WHY_CONTACT`): it fails on a loss of contact after
    onset, no contact at all, a limit exceeded, an unstable run, or engines that disagree.
    ``started``: the :func:`approach_runs` already under way."""
    runs = {e: r.result() for e, r in (started or approach_runs(design)).items()}
    setup = design.robot
    k = float(design.stiffness_range[1])
    problems, parts = [], []
    for e, r in runs.items():
        c, lim = r.contact[0], r.limits[0]
        if not r.stable[0]:
            problems.append(f"{e}: the run is unstable")
        if c["onset"] is None:
            problems.append(f"{e}: no contact within {design.horizon:g} s")
        elif c["bounces"]:
            problems.append(f"{e}: {c['bounces']} loss(es) of contact while "
                            "the reference presses (first at "
                            f"{c['first_bounce']:g} s): it bounces")
        problems += [f"{e}: {x}" for x in lim["exceeded"]]
        ratios = [v for v in (lim["torque_ratio"] or []) + (lim["velocity_ratio"] or [])
                  if v is not None]  # a joint with no finite sample has no ratio
        onset = "no contact" if c["onset"] is None else f"onset {c['onset']:g} s"
        if c["retractions"]:  # commanded: the reference leaves the surface
            onset += (f", the reference leaves contact {c['retractions']} time(s) (first at "
                      f"{c['first_retraction']:g} s: a retraction the reference commands, "
                      "not a bounce)")
        parts.append(f"{e}: {onset}, {c['bounces']} bounce(s), peak force "
                     f"{c['peak_force'] or 0:.4g} N, "
                     + (f"largest torque/speed ratio to its limit {max(ratios):.3g}" if ratios
                        else "the robot states no torque or speed limits"))
    first, *others = runs  # every other engine against the first (the registry's order)
    a = runs[first].contact[0]
    for e in others:
        b = runs[e].contact[0]
        fa, fb = a["peak_force"] or 0.0, b["peak_force"] or 0.0
        if (a["onset"] != b["onset"] or a["losses"] != b["losses"]
                or abs(fa - fb) > ENGINE_FORCE_RTOL * max(fa, fb, 1e-12)):
            problems.append("the engines disagree (onset, losses or peak force beyond "
                            f"{ENGINE_FORCE_RTOL:.0%}"
                            + ("" if len(others) == 1 else f": {first} and {e}") + ")")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 4.6),
                                      layout="constrained")
    for e, r in runs.items():
        top.plot(r.t, r.force[0], label=e)
        bottom.plot(r.t, r.x[0, :, r.axis] * 1e3, label=e)
    top.set_ylabel("F_e [N]")
    bottom.set_ylabel(f"{setup.task_axis} from the contact pose [mm]")
    bottom.set_xlabel("t [s]")
    top.legend(fontsize=7)
    d, v = setup.approach or DEFAULT_APPROACH
    top.set_title(f"approach onto k_e = {k:g} N/m from {d * 1e3:g} mm at {v * 1e3:g} mm/s, "
                  f"α = {design.alpha_snapped:g}", fontsize=9)
    figures.append(("robot_approach.png", "the approach: force and position against time",
                    fig))
    where = ("[robot] approach" if setup.approach else
             f"the default approach ({d * 1e3:g} mm at {v * 1e3:g} mm/s)")
    return Check(NAME_CONTACT, not problems, float(len(problems)),
                 "contact kept after onset, within every limit, engines agree", WHY_CONTACT,
                 detail=f"unilateral contact, {where}, k_e = {k:g} N/m: " + "; ".join(parts)
                        + ("; " + "; ".join(problems) if problems else ""),
                 remedy="" if not problems else
                 "slow the approach ([robot] approach), add target damping, or lower the "
                 "stiffness range it is signed for; a limit exceeded needs a smaller reference")


def robot_response(design: Design) -> _Later:
    """The robot's run at the design's α (with the configured noise and seed); ``.result()``:
    its RobotRuns."""
    return _Later(design.robot.simulate, design.axes[0], alphas=[design.alpha_snapped],
                  horizon=design.horizon, noise=True)


def _response_figure(design: Design, response: _Later, figures: list) -> None:
    """The robot's run at the design's α, a figure."""
    setup, axis = design.robot, design.axes[0]
    ax = response.result().plot()
    ax.set_title(f"the {setup.name} at α = {design.alpha_snapped:g}, k_e = {axis.Gm:g} N/m "
                 f"(noise σ = {setup.noise_std:g}, seed {setup.seed})", fontsize=9)
    figures.append(("robot_response.png", f"{setup.task_axis} − x_ref of the {setup.name} "
                    f"({setup.frame}) in the time domain at the chosen α", ax.figure))


def robot_checks(design: Design, figures: list, tables: list) -> list[Check]:
    setup = design.robot
    if setup is None:
        return _na("the configuration has no [robot] section")
    if design.n != 1:
        return _na("the robot's environment acts along one task axis: a 1-DOF configuration "
                   "is needed")
    if not design.controller.spec.robot_period_map:
        return _na(f"the robot's period map does not run the {design.controller.kind} "
                   "controller: it is assessed on the linear axis model only")
    from ..robots.validate import validate_linear_model

    if tables is not None:
        poses = design.robot_poses
        tables.append({
            "title": f"The per-axis model of the {setup.name} ({setup.frame} along "
                     f"{setup.task_axis}, gravity compensated with the {setup.gravity} model) "
                     f"at {len(poses.poses)} poses: {poses.source}",
            "columns": ["position [m]", "m [kg]", "m̂/m", "b [N·s/m]", "f [N]",
                        "nearest joint limit"],
            "rows": [[", ".join(f"{v:.4g}" for v in p.position), f"{p.robot_inertia:.4g}",
                      f"{p.inertia_estimate_ratio:.4g}", f"{p.viscous_friction:.4g}",
                      f"{p.disturbance_force:.4g}",
                      "—" if p.joint_limit_distance is None else f"{p.joint_limit_distance:.3g}"]
                     for p in poses.poses]})
    if not design.has_stable_alpha:
        return _na("no stable duty cycle to run the robot at")
    axis = design.axes[0]
    # on a cluster everything starts at once, the longest first (the validation: its runs
    # and its period maps, one task), then the single runs, then the period maps of every
    # pose (in stability_check); each is collected when its check needs it
    cluster = current_executor() is not None
    validation = (_Later(validate_linear_model, setup, axis, design.environment,
                         design.adaptation, stiffness=[axis.Gm], horizon=design.horizon,
                         target=design.target,
                         progress=None if cluster else "sign-off: the robot check")
                  if design.switches else None)
    response, approach = robot_response(design), approach_runs(design)
    stability = stability_check(design)
    coupled = coupled_check(design)
    if validation is None:  # its α is fixed: no α* to compare, the rest as for HIAC
        _response_figure(design, response, figures)
        return [stability, coupled, not_applicable(
                    NAME_ALPHA, WHY_ALPHA, f"the {design.controller.kind} controller does not "
                    f"switch: its duty cycle is fixed at {design.alpha_snapped:g}",
                    kind="performance"),
                contact_check(design, figures, approach)]
    v = validation.result()
    a_lin, a_rob = float(v.alpha_opt_linear[0]), float(v.alpha_opt_robot[0])
    step = 1.0 / axis.N
    close = bool(np.isfinite(a_lin) and np.isfinite(a_rob) and abs(a_lin - a_rob) <= step + 1e-12)
    _response_figure(design, response, figures)
    refine = ("the per-axis model does not stand for this robot here: take [implementation] "
              "from hiac-design axis, sign over the robot's poses (box = \"robot\"), and "
              "compare with hiac-design validate")
    from .remedies import Remedy

    rob = (Remedy(f"set [switching] duty_cycle = {a_rob:g}, the robot's α*, if the robot's "
                  "run is trusted over the model (this check compares the two α*, which the "
                  "chosen α does not move: it stays until the model is refined)",
                  (("switching.duty_cycle", float(a_rob)),)) if np.isfinite(a_rob)
           else refine)
    why_alpha = ""
    bad = v.disagreements()
    if bad and not close:
        why_alpha = "; " + bad[-1]
    return [stability, coupled,
            Check(NAME_ALPHA, close, abs(a_lin - a_rob) if np.isfinite(a_lin - a_rob) else None,
                  "|α*_linear − α*_robot| <= one grid step", WHY_ALPHA, kind="performance",
                  detail=f"α* linear {a_lin:g}, robot {a_rob:g} (grid step {step:g}; the "
                         f"robot's from its runs' J2 at k_e = {axis.Gm:g} N/m){why_alpha}",
                  remedy=rob, alpha=float(a_rob) if np.isfinite(a_rob) else None),
            contact_check(design, figures, approach)]


def robot_stability_map(design: Design) -> dict:
    """ρ of the linear model and ρ_robot of the robot's own period map on every cell: every
    pose of the task x every environment of the signed range (its ends and the configured
    one) x every duty cycle j/N, at the design's target and settings."""
    from ..stage2.implementation import evaluate_batch
    from ..stage2.switched import Verdict, classify

    setup, axis = design.robot, design.axes[0]
    ks, alphas = robot_cells(design)
    rows = []

    from .._progress import bar as tqdm

    poses = design.robot_poses.poses
    cells = {"stiffness": np.repeat(ks, alphas.size), "alphas": np.tile(alphas, ks.size)}
    executor = current_executor()
    # each pose is a batch of period maps (seconds on a URDF robot): one task per pose on a
    # cluster, joined in the poses' order; a bar on a terminal, lines in a log
    # what the controller computes at each pose (the admittance rule's pseudo-inverse gain)
    at = [axis.with_(**design.controller.spec.pose_changes(design, p.q0)) for p in poses]
    maps = ([submit(executor, setup.floquet, at[i], q0=p.q0, cells=ks.size * alphas.size,
                    **cells) for i, p in enumerate(poses)] if executor is not None else None)
    # on a cluster its own bar counts the cells
    for i, pose in enumerate(tqdm(poses, desc="sign-off: the robot's period maps",
                                  unit="pose", leave=False,
                                  disable=maps is not None)):
        base = with_pose(at[i], pose)
        if pose.disturbance_force or base.Wz is not None:
            base = base.with_disturbance(pose.disturbance_force)
        lin = evaluate_batch([base.with_(Gm=float(k)) for k in ks], alphas,
                             horizon=design.horizon)
        fl = (maps[i].result() if maps is not None
              else setup.floquet(at[i], q0=pose.q0, **cells))
        rows.append({"pose": pose, "pinv_factor": at[i].pinv_factor,
                     "linear": lin.spectral_radius,
                     "stable_linear": lin.verdict == Verdict.STABLE,
                     "robot": fl.spectral_radius.reshape(ks.size, alphas.size),
                     "stable_robot": (np.atleast_1d(classify(fl.spectral_radius,
                                                             tol=fl.tolerance))
                                      == Verdict.STABLE).reshape(ks.size, alphas.size),
                     "floquet": fl})
    return {"stiffness": ks, "alpha": alphas, "rows": rows}


def stability_check(design: Design) -> Check:
    """The robot's stability verdicts against the linear model's on every cell of
    :func:`robot_stability_map`; it fails where they differ, or where the design's α is not
    stable on the robot at some pose or environment. The worst cell is named."""
    setup = design.robot
    m = robot_stability_map(design)
    ks, alphas, rows = m["stiffness"], m["alpha"], m["rows"]
    j = int(np.argmin(np.abs(alphas - design.alpha_snapped)))
    bad, worst, rel = [], None, 0.0
    for r in rows:
        pos = ", ".join(f"{v:.4g}" for v in r["pose"].position)
        for i, k in enumerate(ks):
            for jj in np.flatnonzero(r["stable_linear"][i] != r["stable_robot"][i]):
                bad.append(f"pose ({pos}) m, k_e = {k:g} N/m, α = {alphas[jj]:g}: linear "
                           f"ρ {r['linear'][i, jj]:.5g}, robot ρ {r['robot'][i, jj]:.5g}")
            rho = float(r["robot"][i, j])
            if worst is None or not rho <= worst[0]:
                worst = (rho, pos, float(k))
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = max(rel, float(np.nanmax(np.abs(r["robot"] / r["linear"] - 1))))
    fl = rows[0]["floquet"]
    tol = fl.tolerance
    design_ok = worst is not None and worst[0] < 1 - tol
    cells = len(rows) * ks.size * alphas.size
    left = ("; left to the time runs: " + "; ".join(fl.left_out)) if fl.left_out else ""
    ap = setup.axis_parameters()  # at the start pose
    model = (f"the robot's axis at the start pose ({setup.frame} along {setup.task_axis}, "
             f"{setup.branch}): m "
             f"= {ap.robot_inertia:.4g} kg (apparent), m̂ = {ap.inertia_estimate:.4g} "
             f"kg, b = {ap.viscous_friction:.4g} N·s/m, f = "
             f"{ap.disturbance_force:.4g} N (gravity: {setup.gravity})")
    detail = (f"{cells} cells ({len(rows)} poses x {ks.size} environments "
              f"[{', '.join(f'{k:g}' for k in ks)}] N/m x {alphas.size} α), each decided by "
              f"ρ_robot of the robot's own period map ({fl.route}) beside the linear model's ρ "
              f"at that pose: " + (f"verdicts differ at {len(bad)}: " + "; ".join(bad[:5])
                                   + ("; …" if len(bad) > 5 else "") if bad else
                                   "verdicts agree on every cell")
              + f"; at the design's α = {alphas[j]:g} the worst cell is pose ({worst[1]}) m, "
                f"k_e = {worst[2]:g} N/m: ρ_robot = {worst[0]:.6g} (margin "
                f"{1 - worst[0]:.3g}); largest |ρ_robot/ρ − 1| {rel:.2g}{left}; {model}")
    refine = ("the per-axis model does not stand for this robot here: take [implementation] "
              "from hiac-design axis, sign over the robot's poses (box = \"robot\"), and "
              "compare with hiac-design validate")
    if not design_ok:
        refine = (f"the design's α is not stable on the robot at pose ({worst[1]}) m, k_e = "
                  f"{worst[2]:g} N/m: choose an α stable on every cell, or narrow the range "
                  "it is signed for; " + refine)
    return Check(NAME, not bad and design_ok, float(len(bad)),
                 "equal verdicts on every cell, and the design's α stable on the robot "
                 "everywhere", WHY, detail=detail, remedy=refine)
