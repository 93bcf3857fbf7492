"""The robot interface, and the per-axis model of a robot: the exact reduction of its closed loop.

A robot gives its joint-space dynamics H(q) q̈ + C(q, q̇) q̇ + G(q) = τ + τ_f (true model), the
same for the controller's estimated model, its joint friction τ_f(q̇), the task position and
Jacobian J of its end effector along the task axes, and J̇ q̇. The two-link arm of Section 4
(:mod:`.two_link`) and URDF robots (:mod:`.urdf`) implement it.

The per-axis model (docs/models.md, section 4.1). Under the toolbox's computed-torque law
(:func:`hiac_design.robots.loop.computed_torque`),
τ = Ĵᵀ Λ̂ (v − J̇ q̇) + Ĉ q̇ + Ĝ − Ĵᵀ F̂ (+ a null-space term that does not reach the task),
with Λ = (J H⁻¹ Jᵀ)⁻¹ and Λ̂ its estimate, the task acceleration of the robot is

    ẍ = Λ⁻¹ Λ̂ v + Λ⁻¹ (F_e − F̂) + J H⁻¹ (τ_f + Ĝ − G) + (terms quadratic in q̇).

Along the task axis e, multiplied by the **apparent mass** m = 1 / (eᵀ Λ⁻¹ e), this is the
one-axis plant of the implementation model, m ẍ_e = m̂ v_e + (F_e − F̂_e) − b ẋ_e + f, with

- m̂ = m eᵀ Λ⁻¹ Λ̂ e (= r m when Ĥ = r H);
- b = m eᵀ J H⁻¹ c_v J̄ e, the joint viscous friction c_v for a motion along e, J̄ = H⁻¹ Jᵀ Λ
  the dynamically consistent inverse of J (J⁻¹ for a square J);
- f = m eᵀ J H⁻¹ (Ĝ − G), the gravity the controller leaves uncompensated (0 when the robot's
  torque interface compensates gravity with its exact model, ``gravity = "exact"``).

eᵀ Λ e is the mass with the other task axes locked; this law does not lock them, so it is not
the mass the environment sees. What the one-axis model leaves out: the terms quadratic in q̇,
Coulomb friction, the other axes' commands through the off-diagonal of Λ⁻¹ Λ̂ (zero when
Ĥ = r H; :mod:`.coupling` keeps them), and the change of all of these with the pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..exceptions import ParameterError

__all__ = ["GRAVITY_MODELS", "joint_limit_distance", "task_terms"]

# what the torque interface compensates gravity with: the controller's estimated model (the
# paper's simulation) or the robot's exact one (a torque interface such as Franka's)
GRAVITY_MODELS = ("estimated", "exact")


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
    """The per-axis model of a robot along one task axis at one pose (see the module notes).

    ``robot_inertia`` is the apparent mass m = 1/(eᵀ Λ⁻¹ e), ``locked_inertia`` eᵀ Λ e (for
    comparison only), ``disturbance_force`` f (N), ``joint_limit_distance`` the smallest
    distance of q to a joint limit (rad; ``None`` for a robot without limits).
    """

    robot_inertia: float
    inertia_estimate: float
    viscous_friction: float
    q0: tuple[float, ...]
    axis: str
    disturbance_force: float = 0.0
    locked_inertia: float = float("nan")
    gravity: str = "estimated"
    position: tuple[float, ...] = ()
    frame: str = ""
    joint_limit_distance: float | None = None

    @property
    def inertia_estimate_ratio(self) -> float:
        return self.inertia_estimate / self.robot_inertia

    def to_dict(self) -> dict[str, object]:
        return {"robot_inertia": self.robot_inertia, "inertia_estimate": self.inertia_estimate,
                "inertia_estimate_ratio": self.inertia_estimate_ratio,
                "viscous_friction": self.viscous_friction,
                "disturbance_force": self.disturbance_force,
                "locked_inertia": self.locked_inertia, "gravity": self.gravity,
                "q": list(self.q0), "position": list(self.position), "frame": self.frame,
                "axis": self.axis, "joint_limit_distance": self.joint_limit_distance}

    def implementation_toml(self) -> str:
        """An ``[implementation]`` fragment the user can paste into a configuration."""
        where = (f"{self.frame} at {[round(v, 4) for v in self.position]} m"
                 if self.position else "q0")
        return (f"[implementation]   # the robot along {self.axis} with {where}, q0 = "
                f"{[round(v, 6) for v in self.q0]}\n"
                f"robot_inertia = {self.robot_inertia:.6g}   # kg, apparent: 1/(e' Λ⁻¹ e)\n"
                f"inertia_estimate = {self.inertia_estimate:.6g}\n"
                f"viscous_friction = {self.viscous_friction:.6g}\n"
                f"disturbance_force = {self.disturbance_force:.6g}   # N: gravity the "
                f"controller leaves uncompensated (gravity = \"{self.gravity}\")\n")


def joint_limit_distance(robot, q) -> float | None:
    """The smallest distance (rad or m) of ``q`` to the robot's joint limits, if it has any."""
    limits = getattr(robot, "joint_limits", None)
    if limits is None:
        return None
    lo, hi = limits
    q = np.asarray(q, dtype=float)
    finite = np.isfinite(lo) & np.isfinite(hi)
    if not finite.any():
        return None
    return float(np.min(np.minimum(q - lo, hi - q)[finite]))


def task_terms(robot: Robot, q, *, parameter: str = "q"):
    """(H⁻¹ Jᵀ, Λ⁻¹, Λ̂, J̄) at q: what the per-axis model and the coupled one are made of
    (J̄ = H⁻¹ Jᵀ Λ, the dynamically consistent inverse; J⁻¹ for a square J)."""
    J = np.asarray(robot.jacobian(q), dtype=float)
    if np.linalg.matrix_rank(J) < J.shape[0]:
        raise ParameterError(f"is a singular configuration (rank J < {J.shape[0]}): the task "
                             "inertia does not exist there; choose another",
                             parameter=parameter)
    H, Hh = robot.inertia(q), robot.inertia(q, estimated=True)
    HiJt = np.linalg.solve(H, J.T)                       # H⁻¹ Jᵀ
    Lam_inv = J @ HiJt                                   # Λ⁻¹
    Lam_h = np.linalg.inv(J @ np.linalg.solve(Hh, J.T))  # Λ̂
    return HiJt, Lam_inv, Lam_h, HiJt @ np.linalg.inv(Lam_inv)


def axis_parameters(robot: Robot, q0, *, axis: str, gravity: str = "estimated") -> AxisParameters:
    """m, m̂, b and f of ``robot`` along the task ``axis`` at ``q0`` (see the module notes).

    Parameters
    ----------
    robot : Robot
    q0 : array_like, shape (dof,)
        The pose (joint angles).
    axis : str
        One of ``robot.task_axes``.
    gravity : {"estimated", "exact"}
        The gravity model the torque interface compensates with; "exact" leaves f = 0.
    """
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (robot.dof,) or not np.all(np.isfinite(q0)):
        raise ParameterError(f"must be {robot.dof} finite joint angles, got {q0.tolist()}",
                             parameter="q0")
    if axis not in robot.task_axes:
        raise ParameterError(f"must be one of {', '.join(robot.task_axes)}, got {axis!r}",
                             parameter="axis")
    if gravity not in GRAVITY_MODELS:
        raise ParameterError(f"must be one of {', '.join(GRAVITY_MODELS)}, got {gravity!r}",
                             parameter="robot.gravity")
    e = np.eye(len(robot.task_axes))[robot.task_axes.index(axis)]
    HiJt, Lam_inv, Lam_h, Jbar = task_terms(robot, q0, parameter="q0")
    m = 1.0 / float(e @ Lam_inv @ e)                     # the apparent mass
    mhat = m * float(e @ Lam_inv @ Lam_h @ e)
    b = m * float(e @ HiJt.T @ robot.viscous_friction() @ Jbar @ e)
    f = 0.0
    if gravity == "estimated":
        f = m * float(e @ HiJt.T @ (robot.gravity(q0, estimated=True) - robot.gravity(q0)))
    return AxisParameters(m, mhat, b, tuple(float(v) for v in q0), axis, f,
                          locked_inertia=float(e @ np.linalg.inv(Lam_inv) @ e),
                          gravity=gravity,
                          # where the frame is (a pose task's rotation is not a position)
                          position=tuple(float(v) for v in np.ravel(robot.position(q0))[:3]),
                          frame=str(getattr(robot, "frame", "end effector")),
                          joint_limit_distance=joint_limit_distance(robot, q0))
