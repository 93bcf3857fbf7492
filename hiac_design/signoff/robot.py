"""The sign-off's robot check: does the linear model the verdicts rest on agree with the robot?

With a ``[robot]`` section the sign-off runs the configured environment on the robot in the
time domain over every duty cycle j/N (the target, conventions and α of the design, through
the one robot entry point :class:`~hiac_design.robots.setup.RobotSetup`) and puts it beside
the linear per-axis model with the robot's m, m̂, b and f: the check passes when α* of both
are within one grid step and their stability verdicts are equal at every α a run of the
horizon can decide (see :mod:`hiac_design.robots.validate`). The robot's time response at
the chosen α is a figure; the per-axis model over the task's poses is a table.
"""

from __future__ import annotations

import numpy as np

from ..design import Design
from .checks import Check, not_applicable

__all__ = ["robot_checks", "robot_response"]

NAME = "robot: the linear model's stability verdicts hold on it"
NAME_ALPHA = "robot: the linear model's α* holds on it"
WHY = ("Every stability verdict rests on the one-axis linear model; the robot it stands for "
       "must be stable (or not) at the same duty cycles.")
WHY_ALPHA = ("α* is chosen on the linear model; on the robot it must be within one grid step "
             "of the robot's own.")


def _na(reason: str) -> list[Check]:
    return [not_applicable(NAME, WHY, reason),
            not_applicable(NAME_ALPHA, WHY_ALPHA, reason, kind="performance")]


def robot_response(design: Design):
    """The robot's run at the design's α (with the configured noise and seed)."""
    return design.robot.simulate(design.axes[0], alphas=[design.alpha_snapped],
                                 horizon=design.horizon, noise=True)


def robot_checks(design: Design, figures: list, tables: list | None = None) -> list[Check]:
    setup = design.robot
    if setup is None:
        return _na("the configuration has no [robot] section")
    if design.n != 1:
        return _na("the robot's environment acts along one task axis: a 1-DOF configuration "
                   "is needed")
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
    alpha = design.alpha_snapped
    axis = design.axes[0]
    v = validate_linear_model(setup, axis, design.environment, design.adaptation,
                              stiffness=[axis.Gm], horizon=design.horizon,
                              target=design.target, progress="sign-off: the robot check")
    a_lin, a_rob = float(v.alpha_opt_linear[0]), float(v.alpha_opt_robot[0])
    step = 1.0 / axis.N
    agree = bool(np.all(v.verdicts_agree))
    close = bool(np.isfinite(a_lin) and np.isfinite(a_rob) and abs(a_lin - a_rob) <= step + 1e-12)
    runs = robot_response(design)
    ax = runs.plot()
    ax.set_title(f"the {setup.name} at α = {alpha:g}, k_e = {axis.Gm:g} N/m (noise σ = "
                 f"{setup.noise_std:g}, seed {setup.seed})", fontsize=9)
    figures.append(("robot_response.png", f"{setup.task_axis} − x_ref of the {setup.name} "
                    f"({setup.frame}) in the time domain at the chosen α", ax.figure))
    bad = [f"{a:g}" for a, ok in zip(v.alpha, v.verdicts_agree[0], strict=True) if not ok]
    slow = [f"{a:g}" for a, ok in zip(v.alpha, v.decidable[0], strict=True) if not ok]
    model = (f"the robot's axis ({setup.frame} along {setup.task_axis}, {setup.branch}): m "
             f"= {v.axis.robot_inertia:.4g} kg (apparent), m̂ = {v.axis.inertia_estimate:.4g} "
             f"kg, b = {v.axis.viscous_friction:.4g} N·s/m, f = "
             f"{v.axis.disturbance_force:.4g} N (gravity: {setup.gravity})")
    undecided = (f"; undecided by a {design.horizon:g} s run (linear ρ in [1, 10^(δ/0.5 s)), "
                 f"growth too slow to see): α = {', '.join(slow)}" if slow else "")
    refine = ("the per-axis model does not stand for this robot here: take [implementation] "
              "from hiac-design axis, sign over the robot's poses (box = \"robot\"), and "
              "compare with hiac-design validate")
    rob = (f"set [switching] duty_cycle = {a_rob:g}, the robot's α*, if the robot's run is "
           "trusted over the model" if np.isfinite(a_rob) else refine)
    return [Check(NAME, agree, float(len(bad)), "equal verdicts at every decidable α", WHY,
                  detail=(f"verdicts differ at α = {', '.join(bad)}" if bad
                          else "verdicts agree at every decidable α") + undecided
                         + f"; {model}", remedy=refine),
            Check(NAME_ALPHA, close, abs(a_lin - a_rob) if close else None,
                  "|α*_linear − α*_robot| <= one grid step", WHY_ALPHA, kind="performance",
                  detail=f"α* linear {a_lin:g}, robot {a_rob:g} (grid step {step:g})",
                  remedy=rob)]
