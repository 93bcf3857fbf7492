"""Stage 2's task controller on a robot (docs/models.md, section 2): per task axis,
impedance in the first N_i samples of each switching period and admittance after, the
desired trajectory integrated by semi-implicit Euler every h = t_s/M — the control law
written once (:func:`~hiac_design.stage2.implementation.law.control_law`). The time runs
(:mod:`.simulate`) and the robot's period map (:mod:`.floquet`) both run it."""

from __future__ import annotations

import numpy as np

from ..stage2.implementation.law import control_law

__all__ = ["SwitchingController"]


class SwitchingController:
    """Stage 2 per task axis (docs/models.md, section 2): impedance in the first N_i samples of
    each period, admittance after; the desired trajectory by semi-implicit Euler every h."""

    def __init__(self, *, R, N, Ni, target, Lp, Lv, x0, Eref, ref0, h, nt=2, axis=0):
        self.N, self.Ni, self.Lp, self.Lv, self.x0, self.h = N, Ni, Lp, Lv, x0, h
        self.hd, self.cd, self.kd, self.kdr = (v[:, None] for v in target)
        self.Eref, self.ref, self.nt, self.axis = Eref, ref0, nt, axis
        self.p, self.pv = np.zeros((R, nt)), np.zeros((R, nt))  # x_d from the start point

    def expected(self, k):
        xr = self.ref[:, 0].copy()  # the ideal trajectory (38) at t_k, then advance it
        self.ref = np.einsum("rij,rj->ri", self.Eref, self.ref)
        out = np.zeros((len(xr), self.nt))
        out[:, self.axis] = xr
        return out

    def command(self, k, s, pos, xdot, F_hat):
        x0 = self.x0(k, s)
        imp = (k % self.N < self.Ni)[:, None]
        v, acc = control_law(pos, xdot, self.p, self.pv, F_hat, x0, impedance=imp, Hd=self.hd,
                             Cd=self.cd, Kd=self.kd, Kd_ref=self.kdr, Lp=self.Lp, Lv=self.Lv)
        self.pv = self.pv + self.h * acc
        self.p = self.p + self.h * self.pv
        return v
