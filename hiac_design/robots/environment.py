"""The environment every robot plant shares, and the integrator it is stepped with.

The environment of every run is one column of :data:`ENV_ROWS` rows (its mass, damper,
spring, rest position, then the contact); :func:`in_contact` is what acts at an axis position
(docs/models.md, section 4), for numpy or casadi alike; :func:`rk4_held` is the classical RK4
with the input held over the interval; :func:`compiled` makes a casadi Function, compiled when
the machine has a C compiler.
"""

from __future__ import annotations

import tempfile

import numpy as np

__all__ = ["ENV_ROWS", "compiled", "env_rows", "in_contact", "rk4_held"]

# The environment of every run, one column each: H_m, C_m, G_m, a_c (its rest position along
# the axis), then the contact: 0 attached (bilateral, the mass riding on the end effector) or
# 1 unilateral, and the side the environment lies on (+1: toward +axis of a_c).
ENV_ROWS = 6


def env_rows(env) -> np.ndarray:
    """``env`` with the contact rows (attached, side +1) added where only the first four are
    given."""
    env = np.asarray(env, dtype=float)
    if env.shape[0] == ENV_ROWS:
        return env
    pad = np.zeros((ENV_ROWS - env.shape[0], *env.shape[1:]))
    pad[-1] = 1.0  # the side
    return np.concatenate([env, pad])


def in_contact(env, a, ad, lib=np):
    """(H_m, C_m, G_m, a_c) acting at the axis position ``a`` and velocity ``ȧ``: the
    environment's own for an attached contact; for a unilateral one the same while the end
    effector presses into it — penetration p = s (a − a_c) > 0 and the spring–damper force
    G_m p + C_m ṗ pushing (> 0) — and zero otherwise (the complementarity of the contact: it
    pushes, never pulls). ``lib``: numpy, or casadi for symbolic a."""
    Hm, Cm, Gm, ac, uni, side = (env[i] for i in range(ENV_ROWS))
    p = side * (a - ac)
    push = Gm * p + Cm * side * ad
    if lib is np:
        on = np.where(uni > 0, (p > 0) & (push > 0), True).astype(float)
    else:
        on = 1 - uni + uni * (p > 0) * (push > 0)
    return on * Hm, on * Cm, on * Gm, ac


def compiled(name, inputs, outputs, jit: bool):
    """A casadi Function, compiled to machine code by the system's C compiler when asked and
    there is one (several times faster than casadi's virtual machine), else interpreted."""
    import casadi as ca

    if not jit:
        return ca.Function(name, inputs, outputs)
    try:
        return ca.Function(name, inputs, outputs,
                           {"jit": True, "compiler": "shell",
                            "jit_options": {"flags": ["-O1"], "verbose": False,
                                            # its temporary files: never the user's folder
                                            "directory": tempfile.gettempdir()}})
    except RuntimeError:  # no compiler on this machine: same numbers, slower
        return ca.Function(name, inputs, outputs)


def rk4_held(acc, q, v, h: float, steps: int):
    """``steps`` classical RK4 steps of h on q̈ = acc(q, q̇), the input held (numbers, numpy or
    casadi expressions alike)."""
    for _ in range(steps):
        k1q, k1v = v, acc(q, v)
        k2q = v + 0.5 * h * k1v
        k2v = acc(q + 0.5 * h * k1q, k2q)
        k3q = v + 0.5 * h * k2v
        k3v = acc(q + 0.5 * h * k2q, k3q)
        k4q = v + h * k3v
        k4v = acc(q + h * k3q, k4q)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, v
