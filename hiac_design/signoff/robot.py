"""The sign-off's robot check: does the linear model the verdicts rest on agree with the robot?

With a ``[robot]`` section the sign-off runs the configured environment on the robot in the
time domain over every duty cycle j/N (the target and α of the design) and puts it beside the
linear per-axis model with the robot's m, m̂ and b: the check passes when α* of both are
within one grid step and their stability verdicts are equal at every α a run of the horizon
can decide (see :mod:`hiac_design.robots.validate`). The robot's time response at the chosen
α is a figure.
"""

from __future__ import annotations

import numpy as np

from ..design import Design
from .checks import Check, not_applicable

__all__ = ["robot_checks"]

NAME = "linear model agrees with the robot"
WHY = ("Every verdict rests on the one-axis linear model; it must match the robot it stands "
       "for (α* within one grid step, the same stability verdict at every α).")


def robot_checks(design: Design, figures: list) -> list[Check]:
    settings = design.config.robot
    if settings is None:
        return [not_applicable(NAME, WHY, "the configuration has no [robot] section")]
    if design.n != 1:
        return [not_applicable(NAME, WHY, "the robot's environment acts along one task axis: "
                               "a 1-DOF configuration is needed")]
    from ..robots.simulate import default_substeps, simulate_robot
    from ..robots.validate import validate_linear_model

    if not design.has_stable_alpha:
        return [not_applicable(NAME, WHY, "no stable duty cycle to run the robot at")]
    alpha = design.alpha_snapped
    robot = settings.build()
    q0, task_axis = settings.configuration(robot), settings.task_axis
    axis = design.axes[0]
    v = validate_linear_model(robot, axis, design.environment, design.adaptation,
                              start=settings.start, q0=q0, task_axis=task_axis,
                              stiffness=[axis.Gm], horizon=design.horizon,
                              target=design.target, substeps=default_substeps(robot, 1))
    a_lin, a_rob = float(v.alpha_opt_linear[0]), float(v.alpha_opt_robot[0])
    step = 1.0 / axis.N
    agree = bool(np.all(v.verdicts_agree))
    close = bool(np.isfinite(a_lin) and np.isfinite(a_rob) and abs(a_lin - a_rob) <= step + 1e-12)
    runs = simulate_robot(
        robot, stiffness=[axis.Gm], alphas=[alpha], q0=q0,
        axis=robot.task_axes.index(task_axis), substeps=default_substeps(robot, 1),
        target=(axis.Hd, axis.Cd, axis.Kd, axis.Kd_ref), Lp=axis.Lp, Lv=axis.Lv,
        environment_inertia=axis.Hm, environment_damping=axis.Cm, sample_time=axis.ts,
        period=design.period, force_delay_samples=axis.d, horizon=design.horizon,
        reference=(axis.Ur, axis.Vr, axis.z0), start=settings.start,
        noise_std=settings.noise_std, seed=settings.seed)
    ax = runs.plot()
    ax.set_title(f"the {settings.kind} robot at α = {alpha:g}, k_e = {axis.Gm:g} N/m (noise σ = "
                 f"{settings.noise_std:g}, seed {settings.seed})", fontsize=9)
    figures.append(("robot_response.png", f"{task_axis} − x_ref of the {settings.kind} robot "
                    "in the time domain at the chosen α", ax.figure))
    bad = [f"{a:g}" for a, ok in zip(v.alpha, v.verdicts_agree[0], strict=True) if not ok]
    slow = [f"{a:g}" for a, ok in zip(v.alpha, v.decidable[0], strict=True) if not ok]
    return [Check(NAME, agree and close, abs(a_lin - a_rob) if close else None,
                  "|α*_linear − α*_robot| <= one grid step and equal verdicts at every α", WHY,
                  detail=f"α* linear {a_lin:g}, robot {a_rob:g} (grid step {step:g}); "
                         f"the robot's axis: m = {v.axis.robot_inertia:.4g} kg, m̂ = "
                         f"{v.axis.inertia_estimate:.4g} kg, b = {v.axis.viscous_friction:.4g} "
                         "N·s/m" + (f"; verdicts differ at α = {', '.join(bad)}" if bad
                                    else "; verdicts agree at every decidable α")
                         + (f"; undecided by a {design.horizon:g} s run (linear ρ in [1, "
                            f"10^(δ/0.5 s)), growth too slow to see): α = {', '.join(slow)}"
                            if slow else ""))]
