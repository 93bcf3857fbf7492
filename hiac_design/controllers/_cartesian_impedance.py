"""Franka's Cartesian impedance example controller on one axis.

franka_ros ``cartesian_impedance_example_controller``: τ = Jᵀ(−K e − D J q̇) with D = 2√K (its rule,
whatever the signed C_d), gravity and Coriolis compensated, no force feedback and no inertia
shaping (α = 0 always, no desired trajectory).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from ._base import Controller, Export

__all__ = ["CartesianImpedance", "cartesian_impedance_law"]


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
