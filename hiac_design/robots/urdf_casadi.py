"""A URDF robot's dynamics in casadi's algebra, compiled and mapped over a batch of runs.

Pinocchio computes one state at a time from Python (its casadi bindings are not in the ``pin``
wheel), which makes a batch of 21 Panda runs cost 21 times one. Here the same model — the
joint placements, axes and link inertias that Pinocchio read from the URDF — is written once in
casadi's algebra: forward kinematics of every joint, the link Jacobians, H(q) = Σ_i (m_i J_v,iᵀ
J_v,i + J_ω,iᵀ I_i J_ω,i), C(q, q̇) q̇ and G(q) by recursive Newton–Euler, the frame's position,
Jacobian and J̇ q̇ = ∂(J q̇)/∂q q̇. One compiled call then serves every run of a batch
(``Function.map``). A test holds every quantity equal to Pinocchio's (CRBA, RNEA, frame
Jacobian, classical acceleration) on random states.

Only serial chains of one-degree-of-freedom revolute and prismatic joints are written here
(the Panda and most arms); :func:`supported` says whether a model is, and the robot falls back
to Pinocchio run by run when it is not.
"""

from __future__ import annotations

import numpy as np

__all__ = ["UrdfCasadi", "supported"]

_REVOLUTE = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}
_PRISMATIC = {"JointModelPX": (1, 0, 0), "JointModelPY": (0, 1, 0), "JointModelPZ": (0, 0, 1)}


def _concrete(j):
    """The joint model behind Pinocchio's variant (its ``axis`` is the concrete type's)."""
    return j.extract() if hasattr(j, "extract") else j


def _joint(j) -> tuple[str, np.ndarray] | None:
    name = j.shortname()
    if name in _REVOLUTE:
        return "R", np.array(_REVOLUTE[name], dtype=float)
    if name in _PRISMATIC:
        return "P", np.array(_PRISMATIC[name], dtype=float)
    if name == "JointModelRevoluteUnaligned":
        return "R", np.asarray(_concrete(j).axis, dtype=float)
    if name == "JointModelPrismaticUnaligned":
        return "P", np.asarray(_concrete(j).axis, dtype=float)
    return None


def supported(model) -> bool:
    """Every joint a one-degree-of-freedom revolute or prismatic joint (nq = nv)."""
    return model.nq == model.nv and all(_joint(model.joints[i]) is not None
                                        for i in range(1, model.njoints))


def _rot(axis: np.ndarray, angle):
    """Rodrigues' rotation about a unit ``axis`` by a casadi ``angle``."""
    import casadi as ca

    k = axis / np.linalg.norm(axis)
    K = ca.DM([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def _chain(ca, mdl, q):
    """World placements (R, p) of every joint, and every joint's world axis/origin."""
    Rs, ps, axes = [None] * mdl.njoints, [None] * mdl.njoints, [None] * mdl.njoints
    Rs[0], ps[0] = ca.DM.eye(3), ca.DM.zeros(3)
    for i in range(1, mdl.njoints):
        kind, ax = _joint(mdl.joints[i])
        par = mdl.parents[i]
        M = mdl.jointPlacements[i]
        R = Rs[par] @ ca.DM(M.rotation)
        p = ps[par] + Rs[par] @ ca.DM(M.translation)
        qi = q[mdl.idx_qs[i]]
        if kind == "R":
            Rs[i], ps[i] = R @ _rot(ax, qi), p
        else:
            Rs[i], ps[i] = R, p + R @ ca.DM(ax) * qi
        axes[i] = (kind, R @ ca.DM(ax))  # the axis does not turn with its own joint
    return Rs, ps, axes


def _point_jacobian(ca, mdl, axes, ps, joint, point, n: int):
    """(J_v, J_ω) of a point rigidly attached to ``joint`` (world-aligned)."""
    Jv, Jw = ca.SX.zeros(3, n), ca.SX.zeros(3, n)
    j = joint
    while j > 0:
        kind, z = axes[j]
        c = mdl.idx_vs[j]
        if kind == "R":
            Jv[:, c] = ca.cross(z, point - ps[j])
            Jw[:, c] = z
        else:
            Jv[:, c] = z
        j = mdl.parents[j]
    return Jv, Jw


def _rnea(ca, mdl, Rs, ps, axes, qdot, grav, n: int):
    """C(q, q̇) q̇ − (gravity term) by recursive Newton–Euler at q̈ = 0, world-aligned
    vectors at the joint origins; the base accelerates by −``grav``."""
    nj = mdl.njoints
    w, al = [ca.SX.zeros(3)] * nj, [ca.SX.zeros(3)] * nj
    a = [ca.SX.zeros(3)] * nj
    a[0] = -ca.DM(grav)
    F, Nm = [None] * nj, [None] * nj
    for i in range(1, nj):
        par = mdl.parents[i]
        kind, z = axes[i]
        dq = qdot[mdl.idx_vs[i]]
        r = ps[i] - ps[par]
        a[i] = a[par] + ca.cross(al[par], r) + ca.cross(w[par], ca.cross(w[par], r))
        if kind == "R":
            w[i] = w[par] + z * dq
            al[i] = al[par] + ca.cross(w[par], z * dq)
        else:
            w[i], al[i] = w[par], al[par]
            a[i] = a[i] + 2 * ca.cross(w[par], z * dq)
        I = mdl.inertias[i]
        rc = Rs[i] @ ca.DM(I.lever)
        ac = a[i] + ca.cross(al[i], rc) + ca.cross(w[i], ca.cross(w[i], rc))
        Iw = Rs[i] @ ca.DM(I.inertia) @ Rs[i].T
        F[i] = I.mass * ac
        Nm[i] = Iw @ al[i] + ca.cross(w[i], Iw @ w[i]) + ca.cross(rc, F[i])
    f, nmo = list(F), list(Nm)
    out = ca.SX.zeros(n)
    for i in range(nj - 1, 0, -1):
        kind, z = axes[i]
        out[mdl.idx_vs[i]] = ca.dot(z, nmo[i]) if kind == "R" else ca.dot(z, f[i])
        par = mdl.parents[i]
        if par > 0:
            f[par] = f[par] + f[i]
            nmo[par] = nmo[par] + nmo[i] + ca.cross(ps[i] - ps[par], f[i])
    return out


def _dynamics(ca, mdl, q, qd, g, n: int):
    """H, C q̇, G and the chain (R, p, axes) of a model, symbolic in (q, q̇)."""
    Rs, ps, axes = _chain(ca, mdl, q)
    H = ca.SX.zeros(n, n)
    for i in range(1, mdl.njoints):
        I = mdl.inertias[i]
        c = ps[i] + Rs[i] @ ca.DM(I.lever)
        Jv, Jw = _point_jacobian(ca, mdl, axes, ps, i, c, n)
        Iw = Rs[i] @ ca.DM(I.inertia) @ Rs[i].T
        H += I.mass * (Jv.T @ Jv) + Jw.T @ Iw @ Jw
    H = 0.5 * (H + H.T)
    Cqd = _rnea(ca, mdl, Rs, ps, axes, qd, np.zeros(3), n)
    G = _rnea(ca, mdl, Rs, ps, axes, ca.SX.zeros(n), g, n)
    return H, Cqd, G, Rs, ps, axes


class UrdfCasadi:
    """Compiled batched dynamics of a Pinocchio model (true and estimated) and one frame."""

    def __init__(self, model, est, fid: int, cv: np.ndarray, tc: float, *, jit: bool = True):
        import casadi as ca

        self.n = n = model.nv
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        g = np.asarray(model.gravity.linear, dtype=float)

        H, Cqd, G, Rs, ps, axes = _dynamics(ca, model, q, qd, g, n)
        Hh, Cqdh, Gh, _, _, _ = _dynamics(ca, est, q, qd, g, n)
        f = model.frames[fid]
        pj = f.parentJoint
        pos = ps[pj] + Rs[pj] @ ca.DM(f.placement.translation)
        J, _ = _point_jacobian(ca, model, axes, ps, pj, pos, n)
        jdq = ca.jacobian(J @ qd, q) @ qd
        from .environment import compiled

        def fn(name, ins, outs):  # compiled once per machine: the disk cache after that
            return compiled(name, ins, outs, jit)

        # the controller's terms of one state: the frame's kinematics and the estimated model
        self.terms = fn("terms", [q, qd], [pos, J, jdq, Hh, Cqdh + Gh, Cqdh + G])
        # the plant's acceleration with the environment along world axis a riding on the frame
        from .environment import ENV_ROWS, in_contact

        tau, env = ca.SX.sym("tau", n), ca.SX.sym("env", ENV_ROWS)  # environment.ENV_ROWS' rows
        sel = ca.SX.sym("sel", 3)  # one-hot world axis of the environment
        Ja = (sel.T @ J).T
        a_pos, a_jdq = ca.dot(sel, pos), ca.dot(sel, jdq)
        Hm, Cm, Gm, ac = in_contact(env, a_pos, ca.dot(Ja, qd), ca)
        fric = -(ca.DM(cv) * qd + tc * ca.sign(qd))
        rhs = tau + fric - Cqd - G - Ja * (Hm * a_jdq + Cm * ca.dot(Ja, qd) + Gm * (a_pos - ac))
        qdd = ca.solve(H + Hm * (Ja @ Ja.T), rhs)
        Fe = -(Hm * (ca.dot(Ja, qdd) + a_jdq) + Cm * ca.dot(Ja, qd) + Gm * (a_pos - ac))
        self.acc = fn("acc", [q, qd, tau, env, sel], [qdd, Fe])
        self._maps: dict = {}

    def hold(self, steps: int, h: float, runs: int):
        """(hold, sensor) mapped over ``runs``: ``steps`` RK4 steps of ``h``, torque held."""
        key = (steps, h, runs)
        if key not in self._maps:
            import casadi as ca

            n = self.n
            q, qd, tau = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("tau", n)
            from .environment import ENV_ROWS

            env, sel = ca.MX.sym("env", ENV_ROWS), ca.MX.sym("sel", 3)

            def f(q, v):
                return self.acc(q, v, tau, env, sel)[0]

            from .environment import rk4_held

            qa, va = rk4_held(f, q, qd, h, steps)
            step = ca.Function("hold", [q, qd, tau, env, sel], [qa, va])
            self._maps[key] = (step.map(runs), self.acc.map(runs))
        return self._maps[key]
