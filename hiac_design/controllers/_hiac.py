"""The paper's HIAC controller on one axis, and its task controller on a robot.

Impedance control (28)–(30) with its desired
trajectory by (36)–(37), admittance control by the outer loop (31) and the inner loop (33),
switched on the schedule of the duty cycle α.

:func:`control_law` is the law of one sample, written once for every loop that runs it: the
exact evaluator's per-sample maps, the sample-by-sample reference loop, the passivity port and
the robots (:mod:`hiac_design.robots.switching`) all call it; what stays independent between
them is everything around it (the schedule, the delay line, the hold, the plant, the
batching).
"""

from __future__ import annotations

import numpy as np

from ._base import Controller, Export, ReferenceTask, TaskSpec

__all__ = ["Hiac", "SwitchingController", "control_law"]


def control_law(x, xdot, xd, xd_dot, F_hat, x0, *, impedance, gains):
    """The commanded acceleration v and the desired trajectory's acceleration a_d.

    Parameters
    ----------
    x, xdot : the measured position and velocity on the axis.
    xd, xd_dot : the desired trajectory's position and velocity (x_d of (36)–(37)).
    F_hat : the measured (delayed, filtered) environment force F̂_e.
    x0 : the reference x0 at this evaluation.
    impedance : True in the impedance phase, False in the admittance phase, or a boolean
        array (one mode per run, broadcast against the other arguments).
    gains : a mapping with the target impedance (27) ``Hd``, ``Cd``, ``Kd``, ``Kd_ref``
        (H_d, C_d, K_d, K'_d) and the inner loop's gains (33) ``Lp``, ``Lv`` (numbers,
        arrays or symbols; other keys are not read).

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
    >>> g = {"Hd": 2.0, "Cd": 1.0, "Kd": 1.0, "Kd_ref": 1.0, "Lp": 1.0, "Lv": 1.0}
    >>> control_law(0.0, 0.0, 0.0, 0.0, 1.0, 0.0, impedance=True, gains=g)
    (0.5, 0.5)
    """
    if isinstance(impedance, bool | np.bool_):
        Hd, Cd, Kd, Kd_ref, Lp, Lv = (gains[k] for k in ("Hd", "Cd", "Kd", "Kd_ref", "Lp", "Lv"))
        if impedance:  # impedance control (28)–(30); the desired trajectory by (37)
            v = (F_hat - Cd * xdot - Kd * x + Kd_ref * x0) / Hd
            return v, v + Lv * (xdot - xd_dot) + Lp * (x - xd)
        # admittance control: the outer loop (31), the inner loop (33)
        acc = (F_hat - Cd * xd_dot - Kd * xd + Kd_ref * x0) / Hd
        return acc - Lv * (xdot - xd_dot) - Lp * (x - xd), acc
    v_i, a_i = control_law(x, xdot, xd, xd_dot, F_hat, x0, impedance=True, gains=gains)
    v_a, a_a = control_law(x, xdot, xd, xd_dot, F_hat, x0, impedance=False, gains=gains)
    return np.where(impedance, v_i, v_a), np.where(impedance, a_i, a_a)


class Hiac(Controller):
    """The paper's switched scheme (docs/models.md): impedance in the first N_i samples of
    each switching period, admittance after; computed torque F_c = m̂ v − F̂ (gravity and
    Coriolis cancelled); the desired trajectory integrated every h by ``desired_integrator``.
    """

    kind = "hiac"
    summary = "the paper's hybrid impedance and admittance control, switched at the duty cycle"
    has_port = True
    robot_period_map = True
    robot_period_map_ad = True
    export = Export("hiac_design.signoff.controllers:hiac_file", "gains.yaml",
                    "hiac_controller", signs="hiac", required=True, renamed=True,
                    summary="the toolbox's HIAC node: every gain, the verdicts, the digest")
    design = "hiac_design.tunables:HiacDesign"

    def command(self, g, ref, t, h, x, xm, xd, xd_dot, F_hat, impedance):
        v, acc = control_law(x, xm, xd, xd_dot, F_hat, ref.x0(t), impedance=impedance,
                             gains=g)
        return g["mhat"] * v - F_hat, acc  # computed torque; gravity, Coriolis cancelled

    def advance(self, g, ref, t, h, xd, xd_dot, memo):
        if g["integrator"] == "semi-implicit-euler":
            xd_dot = xd_dot + h * memo
            return xd + h * xd_dot, xd_dot
        return xd + h * xd_dot, xd_dot + h * memo

    def describe(self, settings, axis):
        return None  # the conventions alone say how the paper's scheme runs

    def task_controller(self, spec: TaskSpec):
        return SwitchingController(spec)


class SwitchingController(ReferenceTask):
    """Stage 2 per task axis on a robot (docs/models.md, section 2): impedance in the first
    N_i samples of each period, admittance after; the desired trajectory by semi-implicit
    Euler every h (a :class:`hiac_design.robots.loop.TaskController`). The time runs
    (:mod:`hiac_design.robots.simulate`) and the robot's period map
    (:mod:`hiac_design.robots.floquet`) both run it."""

    def __init__(self, spec: TaskSpec):
        super().__init__(spec)
        self.Ni = np.asarray(spec.Ni)
        self.gains = {"Hd": self.hd, "Cd": self.cd, "Kd": self.kd, "Kd_ref": self.kdr,
                      "Lp": spec.Lp, "Lv": spec.Lv}

    def command(self, k, s, pos, xdot, F_hat):
        sp = self.spec
        imp = (k % sp.N < self.Ni)[:, None]
        v, acc = control_law(pos, xdot, self.p, self.pv, F_hat, sp.x0(k, s), impedance=imp,
                             gains=self.gains)
        self.pv = self.pv + sp.h * acc
        self.p = self.p + sp.h * self.pv
        return v
