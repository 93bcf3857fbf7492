"""The engine "native" (:mod:`hiac_design.engines`): the robot's own dynamics as its plant.

The two-link arm's plant is written from (63) in casadi's algebra (the equations of
:mod:`hiac_design.robots.loop`'s notes) and mapped over the runs; a URDF robot's is its own
(:meth:`UrdfRobot.plant`). Both step RK4 with the torque held and read the environment's
force along the task axis, from the environment rows at each call.
"""

from __future__ import annotations

import functools

import numpy as np

from ..exceptions import ParameterError
from .environment import ENV_ROWS, compiled, env_rows, in_contact, rk4_held
from .two_link import TwoLinkArm

__all__ = ["JIT_WORK", "URDF_JIT_WORK", "native_plant"]

# run-steps (runs x controller steps) from which compiling the plant (about 1 s, once per
# process) pays off against casadi's interpreter (about 2.5x slower per run-step)
JIT_WORK = 100_000
# a URDF robot's compile (about 1 s) pays off far sooner: its interpreter is ~10x slower
URDF_JIT_WORK = 5_000


@functools.lru_cache(maxsize=32)
def _casadi_plant(arm: TwoLinkArm, n_rk: int, hr: float, runs: int, jit: bool):
    """The plant's RK4 steps over one hold interval and the force sensor, mapped over the
    runs: one call per interval instead of 4·n_rk numpy passes."""
    step, sensor = _casadi_hold(arm, n_rk, hr, jit)
    return step.map(runs), sensor.map(runs)


@functools.lru_cache(maxsize=16)
def _casadi_hold(arm: TwoLinkArm, n_rk: int, hr: float, jit: bool):
    """The plant's n_rk RK4 steps of hr with the torque held, and the force sensor (casadi).

    The equations of the module notes, written from (63) in casadi's algebra; a test holds a
    run against DOP853 on the same equations formed from the arm's numpy methods (themselves
    proved equal to the sympy derivation).
    """
    import casadi as ca

    m1, m2 = arm.link_masses
    l1, l2 = arm.link_lengths
    g, cv, tc = arm.g, arm.joint_viscous_friction, arm.joint_coulomb_friction
    q, qd, tau, env = (ca.SX.sym(n, k) for n, k in (("q", 2), ("qd", 2), ("tau", 2),
                                                    ("env", ENV_ROWS)))

    def parts(q, qd):
        c1, s1, c2, s2 = ca.cos(q[0]), ca.sin(q[0]), ca.cos(q[1]), ca.sin(q[1])
        c12, s12 = ca.cos(q[0] + q[1]), ca.sin(q[0] + q[1])
        JX = ca.vertcat(-(l1 * s1 + l2 * s12), -l2 * s12)
        jdqX = -l1 * c1 * qd[0] ** 2 - l2 * c12 * (qd[0] + qd[1]) ** 2
        X, Xd = l1 * c1 + l2 * c12, ca.dot(JX, qd)
        return c1, c2, s2, c12, JX, jdqX, X, Xd

    def acc(q, qd):
        c1, c2, s2, c12, JX, jdqX, X, Xd = parts(q, qd)
        Hm, Cm, Gm, Xc = in_contact(env, X, Xd, ca)
        h11 = m2 * l2**2 + 2 * m2 * l1 * l2 * c2 + (m1 + m2) * l1**2
        h12 = m2 * l2**2 + m2 * l1 * l2 * c2
        h22 = m2 * l2**2
        hc = m2 * l1 * l2 * s2
        Cqd = ca.vertcat(-hc * qd[1] * qd[0] - hc * (qd[0] + qd[1]) * qd[1], hc * qd[0] ** 2)
        G = ca.vertcat(m2 * l2 * g * c12 + (m1 + m2) * l1 * g * c1, m2 * l2 * g * c12)
        Mq = ca.vertcat(ca.horzcat(h11, h12), ca.horzcat(h12, h22)) + Hm * (JX @ JX.T)
        rhs = (tau - (cv * qd + tc * ca.sign(qd)) - Cqd - G
               - JX * (Hm * jdqX + Cm * Xd + Gm * (X - Xc)))
        det = Mq[0, 0] * Mq[1, 1] - Mq[0, 1] * Mq[1, 0]
        return ca.vertcat(Mq[1, 1] * rhs[0] - Mq[0, 1] * rhs[1],
                          Mq[0, 0] * rhs[1] - Mq[1, 0] * rhs[0]) / det

    qa, va = rk4_held(acc, q, qd, hr, n_rk)
    _, _, _, _, JX, jdqX, X, Xd = parts(q, qd)
    Hm, Cm, Gm, Xc = in_contact(env, X, Xd, ca)
    Fe = -(Hm * (ca.dot(JX, acc(q, qd)) + jdqX) + Cm * Xd + Gm * (X - Xc))
    return (compiled("hold", [q, qd, tau, env], [qa, va], jit),
            compiled("sensor", [q, qd, tau, env], [Fe], jit))


def _plant(robot, n_rk: int, hr: float, runs: int, axis: int, work: int = 0):
    """(step, sensor) of the robot's plant, both on row-major batches (runs, n)."""
    if isinstance(robot, TwoLinkArm):
        if axis != 0:
            raise ParameterError("the arm's environment (64) is along X",
                                 parameter="robot.axis")
        step, sensor = _casadi_plant(robot, n_rk, hr, runs, work >= JIT_WORK)

        def hold(q, qd, tau, env):
            qT, vT = step(q.T, qd.T, tau.T, env_rows(env))
            return np.asarray(qT).T, np.asarray(vT).T

        return hold, lambda q, qd, tau, env: np.asarray(
            sensor(q.T, qd.T, tau.T, env_rows(env))).ravel()
    return robot.plant(steps=n_rk, h=hr, axis=axis, runs=runs, jit=work >= URDF_JIT_WORK)


def native_plant(robot, *, steps: int, h: float, runs: int, axis: int, env, q0, contact: str,
                 side: float, work: int = 0):
    """The engine "native" (:mod:`hiac_design.engines`): the robot's own dynamics
    (:func:`_plant`); the environment is the sensor's, from ``env`` at each call."""
    return _plant(robot, steps, h, runs, axis, work=work)

