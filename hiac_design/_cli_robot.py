"""The robot commands of the command line: ``axis``, ``simulate --robot``, ``validate``."""

from __future__ import annotations

import argparse

from ._cli_common import EXIT_FAILED, EXIT_OK, _design, _emit, _fmt
from .config import Config
from .exceptions import ParameterError

__all__ = ["adapt_robot", "cmd_axis", "cmd_simulate_robot", "cmd_validate"]


def _robot(args: argparse.Namespace, cfg: Config):
    """The [robot] settings (the arm of Table I without one; ``--robot`` of another kind
    takes that kind's defaults) and the robot they build."""
    from .robots.settings import RobotSettings

    settings = cfg.robot or RobotSettings()
    if args.robot and args.robot != settings.kind:
        settings = RobotSettings(kind=args.robot)
    return settings, settings.build()


def cmd_simulate_robot(args: argparse.Namespace, cfg: Config) -> int:
    """Stage 2 on the robot of [robot] (or the arm of Table I) at the configured target."""
    from ._outputs import check_file
    from .robots.simulate import default_substeps, simulate_robot

    for flag, path in (("--netcdf", args.netcdf), ("--csv", args.csv)):
        if path:
            check_file(path, flag=flag)
    settings, robot = _robot(args, cfg)
    design = _design(cfg, alpha=args.alpha)
    if design.n != 1:
        raise ParameterError("the robot's environment acts along one task axis: give a 1-DOF "
                             "configuration for it", parameter="environment")
    ax = design.axes[0]
    im = cfg.implementation
    runs = simulate_robot(
        robot, stiffness=[ax.Gm], alphas=[design.alpha], target=(ax.Hd, ax.Cd, ax.Kd, ax.Kd_ref),
        Lp=ax.Lp, Lv=ax.Lv, environment_inertia=ax.Hm, environment_damping=ax.Cm,
        sample_time=im.sample_time, period=design.period,
        force_delay_samples=im.force_delay_samples, horizon=design.horizon,
        reference=(ax.Ur, ax.Vr, ax.z0), start=settings.start, noise_std=settings.noise_std,
        seed=args.seed or settings.seed, q0=settings.configuration(robot),
        axis=settings.axis_index(robot), controller_substeps=im.controller_substeps,
        force_sampling=im.force_sampling,
        substeps=default_substeps(robot, im.controller_substeps))
    stable = bool(runs.stable[0])
    if args.netcdf:
        runs.to_dataset().to_netcdf(args.netcdf, engine="netcdf4")
    if args.csv:
        import numpy as np

        cols = np.column_stack([runs.t, runs.x[0], runs.x_ref[0], runs.force[0],
                                runs.torque[0]])
        header = (["t"] + [f"x_{a}" for a in runs.task_axes] + ["x_ref", "F_e"]
                  + [f"tau{j + 1}" for j in range(runs.torque.shape[2])])
        np.savetxt(args.csv, cols, delimiter=",", comments="", header=", ".join(header))
    payload = {"J2": float(runs.J2[0]), "stable": stable, "alpha": float(runs.alpha[0]),
               "t": runs.t, "x": runs.x[0, :, runs.axis], "x_ref": runs.x_ref[0],
               "robot": settings.kind, "environment_stiffness": ax.Gm,
               "noise_std": settings.noise_std, "seed": args.seed or settings.seed}
    J2 = format(float(runs.J2[0]), ".6g") if stable else "diverges (unstable)"
    _emit(args, payload, f"{settings.kind} robot, stage 2 at α = {runs.alpha[0]:g}, "
                         f"k_e = {ax.Gm:g} N/m: J2 = {J2}")
    return EXIT_OK if stable else EXIT_FAILED


def adapt_robot(args: argparse.Namespace, cfg: Config) -> int:
    """Algorithm 1 online on the robot in the configured environment (``adp --robot``)."""
    from .robots.adaptation import adapt_on_robot, exploration_time
    from .robots.simulate import default_substeps

    settings, robot = _robot(args, cfg)
    env, ad, im = cfg.environment, cfg.adaptation, cfg.implementation
    if env.stiffness.shape != (1, 1):
        raise ParameterError("the robot's environment acts along one task axis: give a 1-DOF "
                             "configuration for it", parameter="environment")
    horizon = (args.horizon if args.horizon is not None
               else exploration_time(ad, im.sample_time) + ad.transition_time + 2.0)
    r = adapt_on_robot(robot, ad, stiffness=[float(env.stiffness[0, 0])],
                       environment_inertia=float(env.inertia[0, 0]),
                       environment_damping=float(env.damping[0, 0]),
                       sample_time=im.sample_time,
                       force_delay_samples=im.force_delay_samples, horizon=horizon,
                       start=settings.start, q0=settings.configuration(robot),
                       axis=settings.axis_index(robot), noise_std=settings.noise_std,
                       seed=settings.seed, controller_substeps=im.controller_substeps,
                       force_sampling=im.force_sampling,
                       substeps=default_substeps(robot, im.controller_substeps))
    res = r.results[0]
    payload = {"robot": settings.kind, "environment_stiffness": float(r.stiffness[0]),
               "learned": res is not None, "reason": r.reasons[0] or None,
               "K": res.K if res is not None else None, "K_lqr": r.K_lqr,
               "relative_error": float(r.relative_error[0]) if res is not None else None,
               "iterations": list(res.iterations) if res is not None else [],
               "rank": res.rank if res is not None else None, "t_l": r.t_l[0],
               "transition_time": r.transition_time, "horizon": horizon,
               "max_excursion": float(abs(r.x[0]).max()),
               "target": r.target(0), "noise_std": settings.noise_std,
               "seed": settings.seed}
    if res is None:
        text = (f"Algorithm 1 on the {settings.kind} robot, k_e = {r.stiffness[0]:g} N/m: no "
                f"result — {r.reasons[0]}")
    else:
        text = (f"Algorithm 1 on the {settings.kind} robot, k_e = {r.stiffness[0]:g} N/m: "
                f"exploration until t_l = {r.t_l[0]:g} s, {len(res.iterations) - 1} "
                f"iterations, rank {res.rank}\n  K     = {_fmt(res.K)}\n  K_lqr = "
                f"{_fmt(r.K_lqr)}\n  ‖K − K*‖/‖K*‖ = {r.relative_error[0]:.3e}")
    _emit(args, payload, text)
    return EXIT_OK if res is not None else EXIT_FAILED


def cmd_validate(args: argparse.Namespace, cfg: Config) -> int:
    import numpy as np

    from ._outputs import check_file
    from .robots.simulate import default_substeps
    from .robots.validate import validate_linear_model

    if args.plot:
        check_file(args.plot, flag="--plot")
    settings, robot = _robot(args, cfg)
    design = _design(cfg)
    axis = design.one_axis("validate")
    if args.environment_stiffness:
        try:
            ks = [float(v) for v in args.environment_stiffness.split(",")]
        except ValueError:
            raise ParameterError("must be comma-separated numbers (N/m), e.g. 500,1500",
                                 parameter="--environment-stiffness") from None
        if not all(np.isfinite(k) and k >= 0 for k in ks):
            raise ParameterError("must be finite and >= 0 (N/m)",
                                 parameter="--environment-stiffness")
    else:
        ks = [20.0, 150.0, 1000.0] if settings.kind == "two-link" else [axis.Gm]
    v = validate_linear_model(robot, axis, cfg.environment, cfg.adaptation, stiffness=ks,
                              start=settings.start, q0=settings.configuration(robot),
                              task_axis=settings.task_axis, horizon=design.horizon,
                              target=cfg.target,
                              substeps=default_substeps(robot, 1))
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ax = v.plot()
        ax.figure.savefig(args.plot, dpi=110)
        plt.close(ax.figure)
    payload = {"environments": v.environments(), "robot": settings.kind,
               "robot_inertia": v.axis.robot_inertia, "inertia_estimate":
               v.axis.inertia_estimate, "viscous_friction": v.axis.viscous_friction,
               "conventions": design.conventions}
    lines = [f"k_e = {e['environment_stiffness']:g} N/m: α* linear {e['alpha_opt_linear']:g}, "
             f"arm {e['alpha_opt_robot']:g}; verdicts agree: {e['verdicts_agree']}"
             for e in payload["environments"]]
    _emit(args, payload, "\n".join(lines))
    return EXIT_OK


def cmd_axis(args: argparse.Namespace, cfg: Config) -> int:
    from .robots import axis_parameters

    settings, robot = _robot(args, cfg)
    if not args.axis:
        settings.axis_index(robot)  # names robot.axis when the configured one is wrong
    q0 = settings.configuration(robot)
    ax = axis_parameters(robot, q0, axis=args.axis or settings.task_axis)
    payload = {"robot_inertia": ax.robot_inertia, "inertia_estimate": ax.inertia_estimate,
               "viscous_friction": ax.viscous_friction, "q0": list(ax.q0),
               "frame": getattr(robot, "frame", "end effector (X, Y)"), "axis": ax.axis,
               "robot": settings.kind,
               "position": robot.position(q0), "implementation_toml": ax.implementation_toml()}
    text = (f"{settings.kind} along {ax.axis} at q0 = {[round(v, 4) for v in ax.q0]} "
            f"(end effector at {robot.position(q0).round(4).tolist()} m):\n"
            + ax.implementation_toml())
    _emit(args, payload, text)
    return EXIT_OK


