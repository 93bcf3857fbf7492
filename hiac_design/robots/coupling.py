"""The robot's task axes together: the apparent-mass matrix and its estimate at a pose.

:func:`~.base.axis_parameters` reduces the robot to one axis e: m = 1/(eᵀ Λ⁻¹ e),
m̂ = m eᵀ Λ⁻¹ Λ̂ e, b = m eᵀ J H⁻¹ c_v J̄ e. On a set S of task axes the same law gives, with
the restriction (·)_SS to their rows and columns (docs/models.md, section 4.1),

    M = ((Λ⁻¹)_SS)⁻¹,   M̂ = M (Λ⁻¹ Λ̂)_SS,   B = M (J H⁻¹ c_v J̄)_SS,

the matrices of the coupled implementation model
(:class:`hiac_design.stage2.implementation.CoupledAxes`). For S = {e} they are m, m̂, b. The
axes outside S are taken free of command and force (as the one-axis reduction takes them).

:func:`coupled_axes` puts a design's axis on every task axis of the robot as its loop runs
there (:mod:`.loop`): the controller and its gains on each axis, the environment on the task
axis only, the admittance rule's other axes held at their reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controllers import controller_of
from ..exceptions import ParameterError
from .base import task_terms

__all__ = []  # the flat API (hiac_design) lists its public names


@dataclass(frozen=True, eq=False)
class TaskCoupling:
    """M, M̂ and B on some task axes at one pose (see the module notes).

    Parameters
    ----------
    names : the task axes, in the matrices' order.
    mass : M = ((Λ⁻¹)_SS)⁻¹, the apparent-mass matrix (kg).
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


def coupled_axes(setup, axis_model, *, q=None):
    """The design's axis on every task axis of the robot, as the robot's loop runs it.

    The environment (H_m, C_m, G_m) acts on the setup's task axis only; the controller and its
    gains run on every axis (HIAC and the Cartesian impedance), or — the admittance rule — on
    the environment's axis and on every other axis its file selects with that axis' own M, D,
    K (``setup.other_axes``), the rest holding a zero offset.

    Parameters
    ----------
    setup : the robot (:class:`~.setup.RobotSetup`): its task axis is the environment's.
    axis_model : the design's :class:`~hiac_design.stage2.implementation.AxisModel` (its
        controller, gains, environment and measurements; its m, m̂, b are not read).
    q : the pose (default: the setup's q0).

    Returns
    -------
    CoupledAxes
    """
    from ..stage2.implementation.coupled import CoupledAxes

    q = setup.q0 if q is None else q
    c = task_coupling(setup.robot, q)
    free = axis_model.with_(Hm=0.0, Cm=0.0, Gm=0.0)
    on, every = setup.axis, controller_of(axis_model.controller).runs_every_axis
    own = setup.other_axes or (None,) * len(c.names)
    axes, held = [], []
    for i in range(len(c.names)):
        if i == on:
            axes.append(axis_model)
        elif own[i] is not None:  # its own gains (the admittance rule's file selects it)
            axes.append(free.with_(**own[i]))
        else:
            axes.append(free)
        held.append(i != on and not every and own[i] is None)
    return CoupledAxes(tuple(axes), c.mass, c.mass_estimate, c.friction, held=tuple(held),
                       names=c.names)
