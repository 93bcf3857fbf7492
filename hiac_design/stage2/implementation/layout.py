"""The implementation model's state: its start, its tracking coordinates, and the plant's
generator with the force sensor (docs/models.md).

The homogeneous loop state of one axis is [x, ẋ, xd, ẋd, F_c,k−1, the force history
F_e,k−1 … F_e,k−d, the force filter's output, the previous position and the velocity filter's
output, the force sensor's states] (``AxisModel.offsets`` says where each part starts); the
augmented state appends the reference's z and the ideal trajectory [x_ref, ẋ_ref].
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ...controllers import controller_of

__all__ = ["axis_tracking_transform", "plant_generator"]


def _stack(axes, name: str) -> np.ndarray:
    return np.array([getattr(a, name) for a in axes], dtype=float)


def plant_generator(axes: list) -> np.ndarray:
    """The continuous generator of [x, ẋ, sensor states, u] under a held input u (B, n, n).

    (m + H_m) ẍ = u − (C_m + b) ẋ − G_m x, and the force sensor's anti-aliasing filter driven
    by F_e = −(H_m ẍ + C_m ẋ + G_m x), where there is one: s' = ω (F_e − s) (order 1) or
    s'' = ω² (F_e − s) − 2 ζ ω s' (order 2, its states s and s'/ω), ω = 2π f_c; the
    sampled force is s(t_k). Its
    exponential over h is the exact zero-order-hold map of plant and sensor together.
    """
    a0 = axes[0]
    ns = a0.sensor_states
    n = 3 + ns
    g = {k: _stack(axes, k) for k in ("m", "b", "Hm", "Cm", "Gm")}
    Mt = g["m"] + g["Hm"]
    A = np.zeros((len(axes), n, n))
    A[:, 0, 1] = 1.0
    A[:, 1, 0] = -g["Gm"] / Mt
    A[:, 1, 1] = -(g["Cm"] + g["b"]) / Mt
    A[:, 1, -1] = 1.0 / Mt
    if ns:
        # F_e = c_x x + c_v ẋ + c_u u (ẍ from the plant)
        fe = np.zeros((len(axes), n))
        fe[:, 0] = -g["Gm"] + g["Hm"] * g["Gm"] / Mt
        fe[:, 1] = -g["Cm"] + g["Hm"] * (g["Cm"] + g["b"]) / Mt
        fe[:, -1] = -g["Hm"] / Mt
        w = 2.0 * np.pi * _stack(axes, "force_antialias_cutoff")
        if ns == 1:
            A[:, 2] = w[:, None] * fe
            A[:, 2, 2] -= w
        else:
            # the second state is s'/ω: both in newtons, so that no entry is ω² (~1e7)
            zeta = _stack(axes, "force_antialias_damping")
            A[:, 2, 3] = w
            A[:, 3] = w[:, None] * fe
            A[:, 3, 2] -= w
            A[:, 3, 3] -= 2.0 * zeta * w
    return A


def initial_state(axes: list) -> np.ndarray:
    """X_0: x = x_init, ẋ = 0, xd = x, ẋd = 0, F_c,−1 = 0, history = F_e,0, the filter's
    y_−1 = F_e,0 (it has seen the force at rest), the previous position x and the velocity
    filter 0, the sensor at rest (F_e,0 and 0), z0, x_ref = x. The desired trajectory starts
    where the axis' controller starts it (:meth:`~hiac_design.controllers.Controller.start`:
    ros2_controllers' admittance rule at its reference xd = x0(0), ẋd = ẋ0(0), with its filter
    at zero; the Cartesian impedance at 0, it has none)."""
    a0 = axes[0]
    g = {k: _stack(axes, k) for k in ("m", "Hm", "Gm", "x_init")}
    x = g["x_init"]
    dist = np.array([a.disturbance for a in axes])  # the plant's input at rest, W_z z0
    fe0 = (-(g["Gm"] - g["Hm"] * g["Gm"] / (g["m"] + g["Hm"])) * x
           - g["Hm"] / (g["m"] + g["Hm"]) * dist)
    z0 = np.stack([a.z0 for a in axes])
    zero = np.zeros_like(x)
    vel = [x, zero][:a0.velocity_states]
    sens = [fe0, zero][:a0.sensor_states]
    ctrl = controller_of(a0.controller)
    x0 = np.einsum("bq,bq->b", np.stack([a.Vr for a in axes]), z0)
    x0_dot = np.array([a.Vr @ a.Ur @ a.z0 for a in axes])
    xd, xd_dot = ctrl.start(x, x0, x0_dot, zero)
    filt = [zero if ctrl.filter_from_zero else fe0] * a0.filter_states
    return np.column_stack([x, zero, xd, xd_dot, zero, *([fe0] * a0.d), *filt,
                            *vel, *sens, z0, x, zero])


def axis_tracking_transform(axis) -> np.ndarray:
    """:func:`tracking_transform` for this axis' state layout."""
    return tracking_transform(axis.d, axis.Ur.shape[0], filter_states=axis.filter_states,
                              velocity_states=axis.velocity_states,
                              sensor_states=axis.sensor_states)


def tracking_transform(d: int, q: int, *, filter_states: int = 0, velocity_states: int = 0,
                       sensor_states: int = 0) -> np.ndarray:
    """T from the augmented state of :func:`sample_maps` to the *tracking coordinates*.

    [x, ẋ, xd, ẋd, F_c,k−1, F_e history, z, x_ref, ẋ_ref] becomes
    [x, ẋ, x − xd, ẋ − ẋd, F_c,k−1, F_e history, z, x − x_ref, ẋ − ẋ_ref]. The inner-loop gain
    L_p (10⁶ by default) multiplies x − xd, and J2 sums (x − x_ref)²; in the original
    coordinates both are differences of O(1) numbers, and products of the period map
    (Ψ², Ψ⁴, …) commit those cancellations again (~1e-9 relative on J2). In these coordinates
    the small quantities are states of their own. T is integer and an involution (T² = I).
    """
    S = 5 + d + filter_states + velocity_states + sensor_states
    D = S + q + 2
    T = np.eye(D)
    T[2, 0] = T[3, 1] = 1.0
    T[2, 2] = T[3, 3] = -1.0
    if velocity_states:  # the previous position as x − x⁻ (the difference is small)
        iv = 5 + d + filter_states
        T[iv, 0], T[iv, iv] = 1.0, -1.0
    ie = S + q
    T[ie, 0] = T[ie + 1, 1] = 1.0
    T[ie, ie] = T[ie + 1, ie + 1] = -1.0
    return T


def reference_generator(*, Hd, Cd, Kd, Kd_ref, Gm, Cm, Hm, Ur, Vr) -> np.ndarray:
    """The continuous generator of [x_ref, ẋ_ref, z]: (38) with G_m, driven by the exosystem.

    Batched: every target/environment argument is an array of B values (or a number), Ur is
    (q, q) or (B, q, q), Vr (q,) or (B, q); returns (B, 2 + q, 2 + q).
    """
    Hd, Cd, Kd, Kd_ref, Gm, Cm, Hm = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(v, dtype=float)) for v in (Hd, Cd, Kd, Kd_ref, Gm, Cm, Hm)))
    B, q = Hd.size, np.shape(Ur)[-1]
    Ht = Hd + Hm
    A = np.zeros((B, 2 + q, 2 + q))
    A[:, 0, 1] = 1.0
    A[:, 1, 0] = -(Kd + Gm) / Ht
    A[:, 1, 1] = -(Cd + Cm) / Ht
    A[:, 1, 2:] = (Kd_ref / Ht)[:, None] * Vr
    A[:, 2:, 2:] = Ur
    return A


def reference_map(axis) -> np.ndarray:
    """Exact one-sample map of [x_ref, ẋ_ref, z]: (38) driven by the exosystem."""
    a = axis
    A = reference_generator(Hd=a.Hd, Cd=a.Cd, Kd=a.Kd, Kd_ref=a.Kd_ref, Gm=a.Gm, Cm=a.Cm,
                            Hm=a.Hm, Ur=a.Ur, Vr=a.Vr)[0]
    return sla.expm(A * a.ts)
