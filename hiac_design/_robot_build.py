"""A robot from the ``[robot]`` settings: the one place the configuration becomes a robot.

The robot wing (:mod:`hiac_design.robots`) never reads a setting: this module reads
``[robot]`` — the kind and description, the frame, the start configuration (by inverse
kinematics of ``position`` on the branch of ``q0``), the task axis, gravity, noise, the engine,
the approach and the task's poses — and builds the :class:`~hiac_design.robots.setup.RobotSetup`
every robot command runs. :attr:`hiac_design.design.Design.robot` calls it; a command that
names another robot kind (``--robot``) calls it with that kind's defaults.
"""

from __future__ import annotations

import numpy as np

from .exceptions import ParameterError
from .robots.setup import RobotSetup

__all__ = ["build_robot"]


def build_robot(settings, *, contact: str | None = None) -> RobotSetup:
    """The robot of ``[robot]`` settings; ``contact``: the environment's
    (``[environment] contact``, default attached).

    Parameters
    ----------
    settings : a :class:`hiac_design.config.RobotSettings` (``RobotSettings()``: the arm
        of Table I).
    contact : "attached" or "unilateral" (None: attached).

    Returns
    -------
    RobotSetup
        The robot built once, its start configuration q0 and its task axis.
    """
    if settings is None:
        raise ParameterError("give the [robot] settings (RobotSettings(): the arm of "
                             "Table I)", parameter="robot")
    robot = _build(settings)
    axis = _axis_index(settings, robot)
    q0 = _configuration(settings, robot)
    if settings.kind == "two-link":
        branch = ("elbow q2 < 0" if q0[1] < 0 else "elbow q2 >= 0") + (
            " (q0 as configured)" if settings.q0 is not None else
            f" (inverse kinematics of the start point {list(settings.start)})")
    elif settings.position is not None:
        branch = f"inverse kinematics of {list(settings.position)} m: {robot.last_ik}"
    else:
        branch = "q0 as configured" if settings.q0 is not None else "the ready pose"
    poses = settings.pose_positions()
    return RobotSetup(robot, np.asarray(q0, dtype=float), axis, settings.gravity,
                      float(settings.noise_std), int(settings.seed), branch,
                      settings.model if settings.kind == "urdf" else None,
                      None if poses is None else tuple(map(tuple, np.asarray(poses).tolist())),
                      settings.engine or "native", contact or "attached",
                      settings.approach_pair)


def _build(settings):
    """The robot of ``[robot]`` settings: a :class:`~hiac_design.robots.two_link.TwoLinkArm` or a
    :class:`~hiac_design.robots.urdf.UrdfRobot`."""
    if settings.kind == "urdf":
        from .robots.urdf import UrdfRobot

        kw = {"task": settings.task,
              "joint_coulomb_friction": settings.joint_coulomb_friction or 0.0,
              "joint_viscous_friction": settings.joint_viscous_friction,
              "estimated_path": settings.estimated_path}
        if settings.mass_scale is not None:
            kw["mass_scale"] = settings.mass_scale
        if settings.frame is not None:
            kw["frame"] = settings.frame
        if settings.model is not None:
            return UrdfRobot.packaged(settings.model, **kw)
        if settings.frame is None:
            raise ParameterError("names the end-effector frame of the URDF; give it",
                                 parameter="robot.frame")
        return UrdfRobot(path=settings.path, **kw)
    from .robots.two_link import TwoLinkArm

    kw = {n: getattr(settings, n) for n in ("link_masses", "estimated_link_masses",
                                       "link_lengths", "joint_viscous_friction",
                                       "joint_coulomb_friction", "torque_limits",
                                       "velocity_limits")
          if getattr(settings, n) is not None}
    return TwoLinkArm(**kw)


def _configuration(settings, robot) -> np.ndarray:
    """q0: the start point (the frame's ``position``) by inverse kinematics on the branch
    of ``q0`` when both are given, else the configured joint angles, else (URDF) the
    packaged robot's ready pose."""
    if settings.kind == "urdf" and settings.position is not None:
        seed = None if settings.q0 is None else _q0(settings, robot)
        return robot.inverse_kinematics(settings.position, q_start=seed)
    if settings.q0 is not None:
        return _q0(settings, robot)
    if settings.kind == "urdf":
        if robot.q_ready is None:
            raise ParameterError("give q0 or position for this URDF",
                                 parameter="robot.q0")
        return np.asarray(robot.q_ready, dtype=float)
    return robot.inverse_kinematics(settings.start)


def _q0(settings, robot) -> np.ndarray:
    q = np.asarray(settings.q0, dtype=float)
    if q.shape != (robot.dof,):
        raise ParameterError(f"needs {robot.dof} joint angles, got {q.size}",
                             parameter="robot.q0")
    limits = getattr(robot, "joint_limits", None)  # a URDF's (the arm has none)
    if callable(limits):
        limits = limits()
    if limits is not None:
        lo, hi = (np.asarray(v, dtype=float) for v in limits)
        out = np.flatnonzero((q < lo) | (q > hi))
        if out.size:
            i = int(out[0])
            raise ParameterError(f"q0[{i}] = {q[i]:g} rad is beyond the joint's limits "
                                 f"[{lo[i]:g}, {hi[i]:g}]", parameter="robot.q0")
    return q


def _axis_index(settings, robot) -> int:
    """The index of the task axis among the robot's task axes."""
    if settings.task_axis not in robot.task_axes:
        raise ParameterError(f"must be one of {', '.join(robot.task_axes)}, got "
                             f"{settings.task_axis!r}", parameter="robot.axis")
    if settings.task_axis in ("rx", "ry", "rz"):
        raise ParameterError(f"= {settings.task_axis!r} is a rotation: the environment's force "
                             "acts along a translational axis (x, y or z)",
                             parameter="robot.axis")
    return robot.task_axes.index(settings.task_axis)
