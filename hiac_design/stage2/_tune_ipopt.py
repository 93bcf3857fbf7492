"""The tuner's IPOPT stage: J2 (60) and the stability surrogate in casadi, and one round.

Within a round the duty cycles are fixed; the per-sample maps are affine in (L_p, L_v)
(G = G0 + L_p G_p + L_v G_v, read off the exact evaluator), J2 is built from them in log space
(the state normalised every period) and ρ(Ψ) < 1 is asked through the smooth sufficient
2^-K log ‖Ψ^(2^K)‖_F < log(1 − margin) (:mod:`.tune`'s notes).
"""

from __future__ import annotations

import numpy as np

from .._validate import samples_per
from .implementation import initial_state, sample_maps, snap_alpha

__all__ = []

_SQUARINGS = 10  # ρ(Ψ) <= ‖Ψ^1024‖^(1/1024)


def _affine(axis):
    """G0, G_p, G_v of the per-sample maps (exactly affine in L_p, L_v), both phases."""
    g00 = sample_maps([axis.with_(Lp=0.0, Lv=0.0)])
    g10 = sample_maps([axis.with_(Lp=1.0, Lv=0.0)])
    g01 = sample_maps([axis.with_(Lp=0.0, Lv=1.0)])
    S = g00[2]
    out = {}
    for ph, idx in (("imp", 0), ("adm", 1)):
        G0 = g00[idx][0]
        out[ph] = (G0, g10[idx][0] - G0, g01[idx][0] - G0)
    return out, S


def _casadi_env(ca, axis, alpha: float, horizon: float, p, v):
    """Symbolic log J2 and the stability surrogate for one environment."""
    maps, S = _affine(axis)
    N = axis.N
    K = samples_per(horizon, axis.ts, name="horizon")
    _, Ni = snap_alpha(alpha, N)
    D = maps["imp"][0].shape[0]
    q = axis.Ur.shape[0]
    ir = S + q
    T = np.eye(D)
    T[ir, 0], T[ir + 1, 1] = 1.0, 1.0
    T[ir, ir], T[ir + 1, ir + 1] = -1.0, -1.0  # ε = x − x_ref
    Tinv = np.linalg.inv(T)
    Lp, Lv = 10 ** p, 10 ** v
    G = {ph: ca.DM(T @ m[0] @ Tinv) + Lp * ca.DM(T @ m[1] @ Tinv) + Lv * ca.DM(T @ m[2] @ Tinv)
         for ph, m in maps.items()}
    c = np.zeros(D)
    c[ir] = 1.0
    rows, P = [], ca.DM.eye(D)
    row = ca.DM(c).T
    for _ in range(Ni):
        rows.append(row)
        row = row @ G["imp"]
        P = G["imp"] @ P
    Pi = P
    row = ca.DM(c).T
    for _ in range(N - Ni):
        rows.append(row @ Pi)
        row = row @ G["adm"]
        P = G["adm"] @ P
    Psi, R = P, ca.vertcat(*rows)
    y0 = initial_state([axis])[0] @ T.T
    periods, rem = divmod(K, N)
    # log J in log space: the state is normalised every period and its log-norm s carried,
    # J = Σ_k exp(2 s_k) ‖R ŷ_k‖². Summed directly, J overflows to inf where the loop is
    # unstable (ρ ~ 1e13 per period at L_p = 1e7 over 25 periods), IPOPT's g is then Inf and
    # its path (so its result) depends on the round-off of the BLAS kernel it ran on.
    n0 = float(np.linalg.norm(y0))
    y, s = ca.DM(y0 / n0), float(np.log(n0))
    terms = []
    for k in range(periods + (1 if rem else 0)):
        e = R @ y if k < periods else R[:rem, :] @ y
        terms.append(2 * s + ca.log(ca.dot(e, e)))
        if k < periods - 1 or (rem and k == periods - 1):
            y = Psi @ y
            n = ca.norm_2(y)
            s, y = s + ca.log(n), y / n
    logJ = float(np.log(0.5 * axis.ts)) + ca.logsumexp(ca.vertcat(*terms))
    M = Psi[:S, :S]
    nrm = ca.norm_fro(M)
    logn = ca.log(nrm)
    M = M / nrm
    for _ in range(_SQUARINGS):
        M = M @ M
        nrm = ca.norm_fro(M)
        logn = 2 * logn + ca.log(nrm)
        M = M / nrm
    return logJ, logn / 2**_SQUARINGS


def ipopt_round(ca, horizon, axes, alphas, x, margin, box):
    """One IPOPT solve with the duty cycles fixed, within ``box`` (log10 bounds of the two
    gains); returns (log10 gains, status)."""
    # MX (matrix-valued nodes): the per-sample products stay one node each; as SX (scalar
    # nodes) the same J2 is ~10⁵ nodes per environment and IPOPT's exact Hessian took 7 s to
    # build per round (the same optimum: L_p agrees to 4e-13)
    p, v, t = ca.MX.sym("p"), ca.MX.sym("v"), ca.MX.sym("t")
    g, ubg, logJs = [], [], []
    for a, al in zip(axes, alphas, strict=True):
        logJ, logrho = _casadi_env(ca, a, float(al), horizon, p, v)
        logJs.append(logJ)
        g += [logJ - t, logrho]
        ubg += [0.0, float(np.log(1 - margin))]
    nlp = {"x": ca.vertcat(p, v, t), "f": t, "g": ca.vertcat(*g)}
    solver = ca.nlpsol("tune", "ipopt", nlp, {
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
        "ipopt.hessian_approximation": "exact", "ipopt.max_iter": 200,
        "ipopt.tol": 1e-8})
    f0 = ca.Function("f0", [p, v], [ca.vertcat(*logJs)])
    t0 = float(np.max(np.array(f0(x[0], x[1])))) + 1e-3
    sol = solver(x0=[x[0], x[1], t0], lbx=[box[0][0], box[1][0], -ca.inf],
                 ubx=[box[0][1], box[1][1], ca.inf],
                 lbg=[-ca.inf] * len(g), ubg=ubg)
    return np.array(sol["x"]).ravel()[:2], solver.stats()["return_status"]
