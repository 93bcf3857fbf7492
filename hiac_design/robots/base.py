"""The robot interface: what the per-axis model and (later) the time-domain simulator need.

A robot gives its joint-space dynamics H(q) q̈ + C(q, q̇) q̇ + G(q) = τ + τ_f (true model), the
same for the controller's estimated model, its joint friction τ_f(q̇), the task position and
Jacobian J of its end effector along the task axes, and J̇ q̇. The two-link arm of Section 4
(:mod:`.two_link`) implements it; URDF robots will implement it through a rigid-body library.

The per-axis implementation model of a robot (:func:`axis_parameters`, docs/models.md
section 3): along the task axis e at q0, m = eᵀ Λ e with the task-space inertia
Λ = (J H⁻¹ Jᵀ)⁻¹, m̂ the same from the estimated model, and b = eᵀ B_x e with the Cartesian
damping of the joint viscous friction, B_x = J⁻ᵀ c_v J⁻¹ for a square Jacobian and, for a
redundant robot, its dynamically consistent form Λ J H⁻¹ c_v H⁻¹ Jᵀ Λ. The computed torque
with the estimated gravity Ĝ leaves the constant force f_d = eᵀ Λ J H⁻¹ (Ĝ − G) on the axis
at rest (``disturbance_force``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..exceptions import ParameterError

__all__ = ["AxisParameters", "Robot", "axis_parameters"]


@runtime_checkable
class Robot(Protocol):
    """Joint-space dynamics of the true and the estimated model, friction and task kinematics."""

    @property
    def dof(self) -> int: ...

    @property
    def task_axes(self) -> tuple[str, ...]: ...

    def inertia(self, q: np.ndarray, *, estimated: bool = False) -> np.ndarray: ...

    def coriolis(self, q: np.ndarray, qd: np.ndarray, *,
                 estimated: bool = False) -> np.ndarray: ...

    def gravity(self, q: np.ndarray, *, estimated: bool = False) -> np.ndarray: ...

    def viscous_friction(self) -> np.ndarray: ...

    def friction(self, qd: np.ndarray) -> np.ndarray: ...

    def position(self, q: np.ndarray) -> np.ndarray: ...

    def jacobian(self, q: np.ndarray) -> np.ndarray: ...

    def jdot_qdot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class AxisParameters:
    """The per-axis model of a robot along one task axis at q0: m, m̂, b (docs/models.md)."""

    robot_inertia: float
    inertia_estimate: float
    viscous_friction: float
    q0: tuple[float, ...]
    axis: str
    disturbance_force: float = 0.0

    def implementation_toml(self) -> str:
        """An ``[implementation]`` fragment the user can paste into a configuration."""
        return (f"[implementation]   # from the robot along {self.axis} at q0 = "
                f"{[round(v, 6) for v in self.q0]}\n"
                f"robot_inertia = {self.robot_inertia:.6g}\n"
                f"inertia_estimate = {self.inertia_estimate:.6g}\n"
                f"viscous_friction = {self.viscous_friction:.6g}\n"
                f"disturbance_force = {self.disturbance_force:.6g}   # N: gravity the "
                f"estimated model leaves uncompensated\n")


def _task_inertia(H: np.ndarray, J: np.ndarray) -> np.ndarray:
    return np.linalg.inv(J @ np.linalg.solve(H, J.T))


def axis_parameters(robot: Robot, q0, *, axis: str) -> AxisParameters:
    """m, m̂ and b of ``robot`` along the task ``axis`` at the configuration ``q0``."""
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (robot.dof,) or not np.all(np.isfinite(q0)):
        raise ParameterError(f"must be {robot.dof} finite joint angles, got {q0.tolist()}",
                             parameter="q0")
    if axis not in robot.task_axes:
        raise ParameterError(f"must be one of {', '.join(robot.task_axes)}, got {axis!r}",
                             parameter="axis")
    e = np.eye(len(robot.task_axes))[robot.task_axes.index(axis)]
    J = robot.jacobian(q0)
    if np.linalg.matrix_rank(J) < J.shape[0]:
        raise ParameterError(f"is a singular configuration (rank J < {J.shape[0]}): the task "
                             "inertia does not exist there; choose another", parameter="q0")
    H, Hh = robot.inertia(q0), robot.inertia(q0, estimated=True)
    Lam, Lam_h = _task_inertia(H, J), _task_inertia(Hh, J)
    cv = robot.viscous_friction()
    if J.shape[0] == J.shape[1]:
        Jinv = np.linalg.inv(J)
        Bx = Jinv.T @ cv @ Jinv
    else:  # redundant: the dynamically consistent form
        Hinv = np.linalg.inv(H)
        Bx = Lam @ J @ Hinv @ cv @ Hinv @ J.T @ Lam
    # the force the computed torque leaves on the axis at rest: Λ J H⁻¹ (Ĝ − G)
    fd = e @ Lam @ J @ np.linalg.solve(H, robot.gravity(q0, estimated=True) - robot.gravity(q0))
    return AxisParameters(float(e @ Lam @ e), float(e @ Lam_h @ e), float(e @ Bx @ e),
                          tuple(float(v) for v in q0), axis, float(fd))
