"""Franka's Cartesian impedance example controller on one axis.

franka_ros ``cartesian_impedance_example_controller``: τ = Jᵀ(−K e − D J q̇) with D = 2√K (its rule,
whatever the signed C_d), gravity and Coriolis compensated, no force feedback and no inertia
shaping (α = 0 always, no desired trajectory).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from ._base import Controller, Export, ReferenceTask, TaskSpec

__all__ = ["CartesianImpedance", "ImpedanceTask", "cartesian_impedance_law"]


def cartesian_impedance_law(x, xdot, x0, *, Kd):
    """Franka's Cartesian impedance example on the axis: F_c = −K_d (x − x0) − 2√K_d ẋ.

    Parameters
    ----------
    x, xdot : the position and the velocity it reads.
    x0 : the reference (its equilibrium pose).
    Kd : its translational stiffness (N/m).

    Returns
    -------
    F_c : the plant's input.
    """
    return -Kd * (x - x0) - 2.0 * np.sqrt(Kd) * xdot


class CartesianImpedance(Controller):
    """Franka's Cartesian impedance example: no desired trajectory (x_d, ẋ_d stay 0)."""

    kind = "cartesian-impedance"
    summary = "Franka's cartesian_impedance_example_controller (D = 2 sqrt(K))"
    fixed_alpha = 0.0
    plants = ("zoh", "semi-implicit-euler")
    substeps = False
    no_reference_stiffness = True
    robot_period_map = True
    export = Export(
        "hiac_design.signoff.controllers:cartesian_impedance_file", "cartesian_impedance.yaml",
        "cartesian_impedance_example_controller", signs="cartesian-impedance",
        options=("target",), summary="Franka's cartesian_impedance_example_controller")
    design = "hiac_design.tunables:CartesianDesign"

    def command(self, g, ref, t, h, x, xm, xd, xd_dot, F_hat, impedance):
        return cartesian_impedance_law(x, xm, ref.x0(t), Kd=g["Kd"]), None

    def advance(self, g, ref, t, h, xd, xd_dot, memo):
        zero = ref.zero()  # no desired trajectory: x_d, ẋ_d stay 0
        return zero, zero

    def start(self, x_init, x0, x0_dot, zero):
        return zero, zero

    def check_axis(self, axis) -> None:
        super().check_axis(axis)
        if axis.Kd < 0:
            raise ParameterError("a Cartesian impedance's stiffness must be >= 0 (its damping "
                                 "is 2√K)", parameter="Kd")

    def check_task(self, names) -> None:
        rot = [str(n) for n in names if str(n).lower() in ("rx", "ry", "rz")]
        if rot:
            raise ParameterError(
                f"the Cartesian impedance example runs its own rotational_stiffness (and "
                f"D = 2√K) on {', '.join(rot)}, which is not modelled here (its translational "
                'K would stand for it): give task = "position"', parameter="robot.task")

    def task_controller(self, spec: TaskSpec):
        return ImpedanceTask(spec)


class ImpedanceTask(ReferenceTask):
    """Franka's Cartesian impedance example on a robot (a
    :class:`hiac_design.robots.loop.TaskController`): the task force
    F = −K (x − x0) − 2√K ẋ on every translational task axis (its one translational
    stiffness), applied as τ = ĴᵀF with Coriolis and gravity compensated (gravity by the
    robot's own model where ``[robot] gravity = "exact"``, as libfranka's torque interface
    does); no force feedback, no desired trajectory (``p``, ``pv`` are 0: the loop's x_d,
    ẋ_d slots map to 0).

    Not modelled (docs/controllers.md): the example's rotational stiffness and its null-space
    stiffness; the robots hold the null space (orientation included) at q0 as every task
    controller here does.
    """

    output = "force"

    def command(self, k, s, pos, xdot, F_hat):
        self.p, self.pv = np.zeros_like(pos), np.zeros_like(pos)  # it has no state of its own
        return cartesian_impedance_law(pos, xdot, self.spec.x0(k, s), Kd=self.kd)
