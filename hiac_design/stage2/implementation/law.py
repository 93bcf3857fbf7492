"""The HIAC control law of one sample, written once for every loop that runs it.

Impedance control (28)–(30), its desired trajectory following by (36)–(37); admittance
control, the outer loop (31) and the inner loop (33). The per-sample maps of the exact
evaluator (:func:`.maps.sample_maps`), the sample-by-sample reference loop
(:mod:`.loop`) and the robots in the loop (:mod:`hiac_design.robots.simulate`) all call
:func:`control_law`; what stays independent between them is everything around it (the
schedule, the delay line, the hold, the plant, the batching).
"""

from __future__ import annotations

import numpy as np

__all__ = ["cartesian_impedance_law", "control_law", "ros2_admittance_law"]


def control_law(x, xdot, xd, xd_dot, F_hat, x0, *, impedance, Hd, Cd, Kd, Kd_ref, Lp, Lv):
    """The commanded acceleration v and the desired trajectory's acceleration a_d.

    Parameters
    ----------
    x, xdot : the measured position and velocity on the axis.
    xd, xd_dot : the desired trajectory's position and velocity (x_d of (36)–(37)).
    F_hat : the measured (delayed, filtered) environment force F̂_e.
    x0 : the reference x0 at this evaluation.
    impedance : True in the impedance phase, False in the admittance phase, or a boolean
        array (one mode per run, broadcast against the other arguments).
    Hd, Cd, Kd, Kd_ref : the target impedance (27): H_d, C_d, K_d, K'_d.
    Lp, Lv : the inner loop's gains (33).

    Returns
    -------
    v : the commanded acceleration: impedance (30)
        v = H_d⁻¹(F̂_e − C_d ẋ − K_d x + K'_d x0); admittance (33)
        v = a_d − L_v (ẋ − ẋ_d) − L_p (x − x_d).
    a_d : the desired trajectory's acceleration: impedance (37)
        a_d = v + L_v (ẋ − ẋ_d) + L_p (x − x_d); admittance (31)
        a_d = H_d⁻¹(F̂_e − C_d ẋ_d − K_d x_d + K'_d x0).

    Examples
    --------
    >>> control_law(0.0, 0.0, 0.0, 0.0, 1.0, 0.0, impedance=True, Hd=2.0, Cd=1.0, Kd=1.0,
    ...             Kd_ref=1.0, Lp=1.0, Lv=1.0)
    (0.5, 0.5)
    """
    if isinstance(impedance, bool | np.bool_):
        if impedance:  # impedance control (28)–(30); the desired trajectory by (37)
            v = (F_hat - Cd * xdot - Kd * x + Kd_ref * x0) / Hd
            return v, v + Lv * (xdot - xd_dot) + Lp * (x - xd)
        # admittance control: the outer loop (31), the inner loop (33)
        acc = (F_hat - Cd * xd_dot - Kd * xd + Kd_ref * x0) / Hd
        return acc - Lv * (xdot - xd_dot) - Lp * (x - xd), acc
    v_i, a_i = control_law(x, xdot, xd, xd_dot, F_hat, x0, impedance=True, Hd=Hd, Cd=Cd,
                           Kd=Kd, Kd_ref=Kd_ref, Lp=Lp, Lv=Lv)
    v_a, a_a = control_law(x, xdot, xd, xd_dot, F_hat, x0, impedance=False, Hd=Hd, Cd=Cd,
                           Kd=Kd, Kd_ref=Kd_ref, Lp=Lp, Lv=Lv)
    return np.where(impedance, v_i, v_a), np.where(impedance, a_i, a_a)


# --- the controllers people run, as their code runs (docs/controllers.md) -------------------



def ros2_admittance_law(x, xdot, p, p_dot, F_hat, x0, x0_dot, x0_ddot, *, h, Hd, Cd, Kd,
                        pinv_factor, joint_damping, Lp, Lv, mhat, downstream):
    """One update of ros2_controllers' admittance rule on the axis, and its joint loop.

    ``admittance_rule_impl.hpp`` (``calculate_admittance_rule``), per axis: the stiffness
    acts on the *measured* offset of the sensor frame from its reference, X = x − x0; the
    damping on the admittance velocity ṗ (the integrated one, not the measured); the
    Cartesian acceleration goes to the joints through the damped pseudo-inverse
    (JᵀJ + α I)⁻¹Jᵀ, whose gain along the axis is ``pinv_factor`` = eᵀJ(JᵀJ + αI)⁻¹Jᵀe
    (1/(1 + α) for J = 1); ``joint_damping`` subtracts from the joint acceleration:

        p̈ = g H_d⁻¹(F̂ − C_d ṗ − K_d (x − x0)) − c_j ṗ,
        ṗ⁺ = ṗ + h p̈,  p⁺ = p + h ṗ⁺   (semi-implicit Euler, as the controller integrates)

    The joint controller downstream tracks x0 + p⁺, ẋ0 + ṗ⁺ with no −F̂ term: a PD,
    F_c = m̂(L_p(x0 + p⁺ − x) + L_v(ẋ0 + ṗ⁺ − ẋ)), or with the acceleration fed forward
    (``downstream = "inverse-dynamics"``: + m̂(ẍ0 + p̈)).

    Parameters
    ----------
    x, xdot : the measured position and velocity.
    p, p_dot : the admittance offset and its velocity before this update.
    F_hat : the force the rule reads (delayed, filtered).
    x0, x0_dot, x0_ddot : the reference and its derivatives at this update.
    h : the update period.

    Returns
    -------
    (F_c, p⁺, ṗ⁺, p̈) : the plant's input and the rule's new state and acceleration.
    """
    acc = pinv_factor * (F_hat - Cd * p_dot - Kd * (x - x0)) / Hd - joint_damping * p_dot
    p_dot = p_dot + h * acc
    p = p + h * p_dot
    Fc = mhat * (Lp * (x0 + p - x) + Lv * (x0_dot + p_dot - xdot))
    if downstream == "inverse-dynamics":
        Fc = Fc + mhat * (x0_ddot + acc)
    return Fc, p, p_dot, acc


def cartesian_impedance_law(x, xdot, x0, *, Kd):
    """Franka's Cartesian impedance example on the axis: τ = Jᵀ(−K e − D J q̇) with
    D = 2√K (its rule, whatever the signed C_d), gravity and Coriolis compensated, no force
    feedback and no inertia shaping: F_c = −K_d (x − x0) − 2√K_d ẋ."""
    return -Kd * (x - x0) - 2.0 * np.sqrt(Kd) * xdot
