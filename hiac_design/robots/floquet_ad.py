"""The robot's period map by algorithmic differentiation: one sample of the loop in casadi.

The second route to ρ_robot (:mod:`.floquet`): one sample of the loop — the sensor at t_k⁻,
the delay line, the force filter, M controller steps of the switching law and the computed
torque of the estimated model, each followed by the plant's RK4 steps with the torque held —
is written here in casadi's algebra from the robot's own equations (the two-link arm's, the
same expressions its native plant integrates), not from :func:`~.loop.run_robot`'s numpy. The
per-sample Jacobians come from casadi's algorithmic differentiation, the orbit's fixed point
from Newton's method on the period map composed of them, and the monodromy matrix is the
product of the N per-sample Jacobians along the orbit.
"""

from __future__ import annotations

import functools

import numpy as np

from ..controllers import control_law
from ..exceptions import NotApplicableError
from .environment import ENV_ROWS
from .native_engine import _casadi_hold
from .period_map import StateLayout, fixed_point
from .two_link import TwoLinkArm

__all__ = ["ArmSampleMap"]


def _arm_terms(ca, arm: TwoLinkArm, q, qd, gravity: str):
    """(position, J, J̇ q̇, Ĥ, Ĉ q̇ + Ĝ) of the arm in casadi (the estimated masses; Ĝ → G for
    exact gravity): (63) as :class:`~.two_link.TwoLinkArm` writes it in numpy."""
    l1, l2 = arm.link_lengths
    g = arm.g

    def masses(estimated):
        return arm.estimated_link_masses if estimated else arm.link_masses

    c1, s1 = ca.cos(q[0]), ca.sin(q[0])
    c2, s2 = ca.cos(q[1]), ca.sin(q[1])
    c12, s12 = ca.cos(q[0] + q[1]), ca.sin(q[0] + q[1])
    m1, m2 = masses(True)
    h11 = m2 * l2**2 + 2 * m2 * l1 * l2 * c2 + (m1 + m2) * l1**2
    h12 = m2 * l2**2 + m2 * l1 * l2 * c2
    Hh = ca.vertcat(ca.horzcat(h11, h12), ca.horzcat(h12, m2 * l2**2))
    hc = m2 * l1 * l2 * s2
    Cqd = ca.vertcat(-hc * qd[1] * qd[0] - hc * (qd[0] + qd[1]) * qd[1], hc * qd[0] ** 2)
    mg1, mg2 = masses(gravity != "exact")
    G = ca.vertcat(mg2 * l2 * g * c12 + (mg1 + mg2) * l1 * g * c1, mg2 * l2 * g * c12)
    pos = ca.vertcat(l1 * c1 + l2 * c12, l1 * s1 + l2 * s12)
    J = ca.vertcat(ca.horzcat(-(l1 * s1 + l2 * s12), -l2 * s12),
                   ca.horzcat(l1 * c1 + l2 * c12, l2 * c12))
    w1, w12 = qd[0], qd[0] + qd[1]
    jdq = ca.vertcat(-l1 * c1 * w1**2 - l2 * c12 * w12**2,
                     -l1 * s1 * w1**2 - l2 * s12 * w12**2)
    return pos, J, jdq, Hh, Cqd + G


def _sample_functions(loop, *, jit: str = ""):
    """casadi Functions (sample, jacobian) of one sample, for the impedance and the
    admittance phase: (X, k_e, H_d, C_d, K_d, K'_d, p0) -> X⁺ and ∂X⁺/∂X, with p0 the task
    position of the pose (the controller's origin and the environment's rest position), so
    that every pose shares them. ``jit``: "" (casadi's virtual machine), or the optimisation
    flag ("-O0", "-O1") to compile them with the system's C compiler."""
    arm = loop.robot
    if loop.velocity_states:
        raise NotApplicableError("the algorithmic-differentiation route reads the velocity "
                                 "as the sample q̇; with a measured velocity use route = "
                                 '"fd"', parameter="route")
    if not isinstance(arm, TwoLinkArm) or loop.engine != "native":
        raise NotApplicableError("the algorithmic-differentiation route is written for the "
                                 "two-link arm's native plant; use route = \"fd\"",
                                 parameter="route")
    key = (arm, loop.axis, loop.gravity, loop.ts, loop.d, loop.M, loop.rk4_steps,
           loop.force_sampling, loop.force_filter, loop.Lp, loop.Lv, loop.Hm, loop.Cm)
    return _build_sample_functions(key, jit)


@functools.lru_cache(maxsize=8)
def _build_sample_functions(key, jit: str):
    import casadi as ca

    (arm, axis, gravity, ts, d, M, rk4_steps, force_sampling, force_filter, Lp, Lv, Hm,
     Cm) = key
    nt = len(arm.task_axes)
    lay = StateLayout(arm.dof, nt, d, force_filter < 1.0)
    s = lay.slices()
    n_rk = rk4_steps // M
    h = ts / M
    hold, sensor = _casadi_hold(arm, n_rk, h / n_rk, False)
    X = ca.SX.sym("X", lay.size)
    ke, Hd, Cd, Kd, Kr = (ca.SX.sym(v) for v in ("ke", "Hd", "Cd", "Kd", "Kr"))
    p0 = ca.SX.sym("p0", nt)
    # attached (contact 0), on the + side: the rows of environment.ENV_ROWS
    env = ca.vertcat(Hm, Cm, ke, p0[axis], *([0.0, 1.0][:ENV_ROWS - 4]))
    after = force_sampling == "after-command"
    a_f = force_filter
    e_axis = np.eye(nt)[axis]
    out = {}
    for phase, imp in (("impedance", True), ("admittance", False)):
        q, qd, tau = X[s["q"]], X[s["qd"]], X[s["tau"]]
        hist = X[s["history"]]
        filt = X[s["filtered"]]
        xd, xdd = X[s["xd"]], X[s["xd_dot"]]
        Fe = sensor(q, qd, tau, env)               # before-command: t_k⁻, the last torque
        F_meas = hist[d - 1] if d else Fe
        F_hat = ca.DM(e_axis) * F_meas
        if a_f < 1.0:
            F_hat = filt = a_f * F_hat + (1.0 - a_f) * filt
        for sub in range(M):
            pos, J, jdq, Hh, nle = _arm_terms(ca, arm, q, qd, gravity)
            pos = pos - p0
            xdot = J @ qd
            v, acc = control_law(pos, xdot, xd, xdd, F_hat, 0.0, impedance=imp, gains={
                "Hd": Hd, "Cd": Cd, "Kd": Kd, "Kd_ref": Kr, "Lp": Lp, "Lv": Lv})
            xdd = xdd + h * acc                     # the desired trajectory: semi-implicit
            xd = xd + h * xdd                       # Euler, as the time runs' controller
            tau = Hh @ ca.solve(J, v - jdq) + nle - J.T @ F_hat
            if sub == 0 and after:
                Fe = sensor(q, qd, tau, env)
            q, qd = hold(q, qd, tau, env)
        if d:
            hist = ca.vertcat(Fe, hist[:d - 1]) if d > 1 else Fe
        parts = {"q": q, "qd": qd, "tau": tau, "history": hist, "filtered": filt,
                 "xd": xd, "xd_dot": xdd}
        Xn = ca.vertcat(*[parts[name] for name, k in lay.parts if k])
        args = [X, ke, Hd, Cd, Kd, Kr, p0]
        out[phase] = (_function(f"sample_{phase}", args, [Xn], jit),
                      _function(f"jacobian_{phase}", args, [ca.jacobian(Xn, X)], jit))
    return out


def _function(name, inputs, outputs, jit: str):
    """A casadi Function, compiled with the flag ``jit`` when one is given (the Jacobian's
    ~3e4 instructions: -O0 compiles in about 1 s and runs 3.5x faster than casadi's virtual
    machine, -O1 runs 16x faster and takes 5 s; a second process loads it from the disk
    cache, :func:`~hiac_design.robots.environment.compiled`), else interpreted; interpreted
    too where the machine has no C compiler."""
    from .environment import compiled

    return compiled(name, inputs, outputs, jit or False)


# cell-samples (cells x N x Newton's passes) from which compiling the sample map and its
# Jacobian (about 4 s at -O0, 13 s at -O1, once per process and settings) pays off against
# casadi's interpreter (63 cells: 1.2 s interpreted, 0.5 s compiled)
JIT_WORK = 50_000
JIT_OPTIMISED = 200_000  # ... and from which -O1's longer compile pays off
CHORD = 6  # Newton's iterations on one Jacobian before it is evaluated anew


@functools.lru_cache(maxsize=512)
def _mapped(fn, R: int):
    """``fn`` mapped over R cells, built once per process (every pose and every batch of R
    cells share it: building a map costs more than evaluating a pose's cells)."""
    return fn.map(R)


_PERIODS: dict = {}  # (id of the sample functions, N) -> (them, the period functions)


def _period_functions(fns: dict, N: int):
    """One period of N samples as one casadi call per cell batch: (X, k_e, H_d, C_d, K_d,
    K'_d, p0, mask) -> Π(X), with mask_j = 1 in the impedance phase; and the same with the
    monodromy matrix, the product of the per-sample Jacobians. Both phases' samples are
    evaluated and the mask picks one: twice the arithmetic, N times fewer calls (a call's
    overhead is most of the cost of one compiled sample). MX over the compiled sample
    functions: nothing new to compile."""
    import casadi as ca

    key = (id(fns), N)
    if key in _PERIODS:
        return _PERIODS[key][1]
    f_imp, j_imp = fns["impedance"]
    f_adm, j_adm = fns["admittance"]
    ins = f_imp.mx_in()
    X0, par = ins[0], ins[1:]
    mask = ca.MX.sym("mask", N)
    X, P = X0, ca.MX.eye(X0.numel())
    Xonly = X0
    for j in range(N):
        m = mask[j]
        Xn = m * f_imp(X, *par) + (1 - m) * f_adm(X, *par)
        P = (m * j_imp(X, *par) + (1 - m) * j_adm(X, *par)) @ P
        X = Xn
        Xonly = m * f_imp(Xonly, *par) + (1 - m) * f_adm(Xonly, *par)
    args = [X0, *par, mask]
    out = (ca.Function("period", args, [Xonly]), ca.Function("monodromy", args, [X, P]))
    _PERIODS[key] = (fns, out)  # holding fns keeps its id unique
    return out


class ArmSampleMap:
    """The arm's loop, one sample at a time, with its Jacobians by AD (module notes); every
    cell of a batch at once (casadi's map over the cells)."""

    def __init__(self, loop, *, cells: int = 1, jit: str | None = None):
        self.loop = loop
        work = cells * loop.N * 10
        if jit is None:  # by the work: compiling pays off only for large batches
            jit = "" if work < JIT_WORK else "-O1" if work >= JIT_OPTIMISED else "-O0"
        self.fns = _sample_functions(loop, jit=jit)
        self.jit = jit
        self.p0 = np.asarray(loop.robot.position(loop.q0), dtype=float)

    def orbit(self, X0: np.ndarray, *, Ni, stiffness, targets, jacobian: bool = True):
        """Every cell (rows of X0) over one period: (X after it, the monodromy matrices
        (cells, D, D) or None). Compiled, the whole period is one casadi call for the batch
        (a call's overhead is then most of the cost); interpreted, sample by sample with
        each phase's cells only (the arithmetic is)."""
        X = np.atleast_2d(np.asarray(X0, dtype=float))
        R, D = X.shape
        N = self.loop.N
        Ni = np.broadcast_to(np.asarray(Ni), (R,))
        par = [np.broadcast_to(np.asarray(v, dtype=float), (R,))[None, :]
               for v in (stiffness, *targets)]
        P0 = np.repeat(self.p0[:, None], R, axis=1)
        if not self.jit:
            return self._by_samples(X, Ni, par, P0, jacobian)
        mask = (np.arange(N)[:, None] < Ni[None, :]).astype(float)
        period, monodromy = _period_functions(self.fns, N)
        args = [X.T, *par, P0, mask]
        if not jacobian:
            return np.asarray(_mapped(period, R)(*args)).T, None
        XT, P = _mapped(monodromy, R)(*args)
        Psi = np.asarray(P).reshape(D, R, D).transpose(1, 0, 2)
        return np.asarray(XT).T, Psi

    def _by_samples(self, X, Ni, par, P0, jacobian: bool):
        R, D = X.shape
        Psi = np.broadcast_to(np.eye(D), (R, D, D)).copy() if jacobian else None
        XT = X.T.copy()
        for j in range(self.loop.N):
            imp = j < Ni
            nxt = np.empty_like(XT)
            for phase, sel in (("impedance", imp), ("admittance", ~imp)):
                if not sel.any():
                    continue
                cols = np.flatnonzero(sel)
                args = [XT[:, cols], *(p[:, cols] for p in par), P0[:, cols]]
                f, jac = self.fns[phase]
                nxt[:, cols] = np.asarray(_mapped(f, cols.size)(*args))
                if jacobian:
                    Jc = np.asarray(_mapped(jac, cols.size)(*args))
                    Psi[cols] = Jc.reshape(D, cols.size, D).transpose(1, 0, 2) @ Psi[cols]
            XT = nxt
        return XT.T, Psi

    def fixed_point(self, *, Ni, stiffness, targets):
        """X* = Π(X*) per cell by Newton's method on the AD monodromy matrix
        (:func:`.period_map.fixed_point`, the Jacobian renewed every CHORD iterations);
        returns (X*, ∂Π/∂X at X*, residual) with one row per cell."""
        Ni = np.atleast_1d(np.asarray(Ni))
        R = Ni.size
        cell = [np.broadcast_to(np.asarray(v, dtype=float), (R,)) for v in
                (stiffness, *targets)]

        def of(rows):
            return {"Ni": Ni[rows], "stiffness": cell[0][rows],
                    "targets": tuple(c[rows] for c in cell[1:])}

        X, res = fixed_point(lambda X, rows: self.orbit(X, jacobian=False, **of(rows))[0],
                             lambda X, rows: self.orbit(X, **of(rows))[1],
                             self.loop.rest(R), chord=CHORD)
        return X, self.orbit(X, **of(np.arange(R)))[1], res
