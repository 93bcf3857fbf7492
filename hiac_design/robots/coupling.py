"""The robot's task axes together: the apparent-mass matrix and its estimate at a pose.

:func:`~.base.axis_parameters` reduces the robot to one axis e: m = 1/(eᵀ Λ⁻¹ e),
m̂ = m eᵀ Λ⁻¹ Λ̂ e, b = m eᵀ J H⁻¹ c_v J̄ e. On a set S of task axes the same law gives, with
the restriction (·)_SS to their rows and columns (docs/models.md, section 4.1),

    M = ((Λ⁻¹)_SS)⁻¹,   M̂ = M (Λ⁻¹ Λ̂)_SS,   B = M (J H⁻¹ c_v J̄)_SS,

the matrices of the coupled implementation model
(:class:`hiac_design.stage2.implementation.CoupledAxes`). For S = {e} they are m, m̂, b. The
axes outside S are taken free of command and force (as the one-axis reduction takes them).

:func:`coupled_axes` puts a design's axis on every task axis of the robot as its loop runs
there (:mod:`.loop`): the controller and its gains on each axis (the admittance rule's file's
own on the other axes, selected or not), the environment on the task axis only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError
from .base import task_terms

__all__ = []  # the flat API (hiac_design) lists its public names


@dataclass(frozen=True, eq=False)
class TaskCoupling:
    """M, M̂ and B on some task axes at one pose (see the module notes).

    Parameters
    ----------
    names : the task axes, in the matrices' order.
    mass : M = ((Λ⁻¹)_SS)⁻¹, the apparent-mass matrix (kg; kg·m between a translation and a
        rotation, kg·m² between rotations).
    mass_estimate : M̂ = M (Λ⁻¹ Λ̂)_SS.
    friction : B = M (J H⁻¹ c_v J̄)_SS (N·s/m).
    q : the pose (joint angles).
    """

    names: tuple[str, ...]
    mass: np.ndarray
    mass_estimate: np.ndarray
    friction: np.ndarray
    q: tuple[float, ...]

    def to_dict(self) -> dict:
        return {"axes": list(self.names), "mass": self.mass.tolist(),
                "mass_estimate": self.mass_estimate.tolist(),
                "friction": self.friction.tolist(), "q": list(self.q)}


def task_coupling(robot, q, *, axes=None) -> TaskCoupling:
    """M, M̂, B of ``robot`` on the task ``axes`` (default: all of ``robot.task_axes``) at q.

    Parameters
    ----------
    robot : a :class:`~.base.Robot`.
    q : array_like, shape (dof,)
        The pose.
    axes : sequence of str, optional
        Task axes, each one of ``robot.task_axes`` (in any order, no repeats).

    Returns
    -------
    TaskCoupling
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.dof,) or not np.all(np.isfinite(q)):
        raise ParameterError(f"must be {robot.dof} finite joint angles, got {q.tolist()}",
                             parameter="q")
    names = tuple(robot.task_axes if axes is None else axes)
    unknown = [a for a in names if a not in robot.task_axes]
    if unknown or len(set(names)) != len(names) or not names:
        raise ParameterError(f"must be distinct task axes among {', '.join(robot.task_axes)}, "
                             f"got {list(names)}", parameter="axes")
    idx = [robot.task_axes.index(a) for a in names]
    HiJt, Lam_inv, Lam_h, Jbar = task_terms(robot, q)
    sel = np.ix_(idx, idx)
    M = np.linalg.inv(Lam_inv[sel])
    M = 0.5 * (M + M.T)  # symmetric to round-off: make it exactly so
    return TaskCoupling(names, M, M @ (Lam_inv @ Lam_h)[sel],
                        M @ (HiJt.T @ robot.viscous_friction() @ Jbar)[sel],
                        tuple(float(v) for v in q))


def coupled_axes(setup, axis_model, *, q=None, others=None):
    """The design's axis on every task axis of the robot, as the robot's loop runs it.

    The environment (H_m, C_m, G_m) acts on the setup's task axis only; the controller runs
    on every axis, with the design's gains or — the admittance rule — with its file's own M,
    D, K on each other axis (``setup.other_axes``; the rule runs there whether the file
    selects the axis or not: selection masks only the force, and the force is the
    environment's, on its own axis).

    Parameters
    ----------
    setup : the robot (:class:`~.setup.RobotSetup`): its task axis is the environment's.
    axis_model : the design's :class:`~hiac_design.stage2.implementation.AxisModel` (its
        controller, gains, environment and measurements; its m, m̂, b are not read).
    q : the pose (default: the setup's q0).
    others : what the controller runs on the other axes at ``q``
        (:meth:`~hiac_design.controllers.Controller.other_axes`; default the setup's, at q0).

    Returns
    -------
    CoupledAxes
    """
    from ..stage2.implementation.coupled import CoupledAxes

    q = setup.q0 if q is None else q
    c = task_coupling(setup.robot, q)
    free = axis_model.with_(Hm=0.0, Cm=0.0, Gm=0.0)
    own = (setup.other_axes if others is None else others) or (None,) * len(c.names)
    axes = [axis_model if i == setup.axis else
            free if own[i] is None else free.with_(**gain_changes(own[i]))
            for i in range(len(c.names))]
    return CoupledAxes(tuple(axes), c.mass, c.mass_estimate, c.friction, names=c.names)


def gain_changes(own: dict) -> dict:
    """The ``AxisModel`` changes of what a controller runs on an axis (its H_d, C_d, K_d,
    K'_d, its kinematics' gain there; not whether the force enters there)."""
    return {k: own[k] for k in ("Hd", "Cd", "Kd", "Kd_ref", "pinv_factor") if k in own}
