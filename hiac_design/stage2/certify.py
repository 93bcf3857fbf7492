"""LMI stability certificates (cvxpy), each verified a posteriori outside the solver.

Three certificates, each saying what it proves and what it does not:

:func:`certify_nominal`
    Robust stability of the nominal switched system (48) over an environment box, for
    *arbitrary switching* between A_i (49) and A_a (50). A_i and A_a are affine in G_m and
    C_m, so an affine parameter-dependent Lyapunov function P(θ) = P0 + Σ θ_k P_k with

    - A_m(θ_v)ᵀ P(θ_v) + P(θ_v) A_m(θ_v) ≺ 0 and P(θ_v) ≻ 0 at every vertex θ_v, both modes,
    - A_{m,k}ᵀ P_k + P_k A_{m,k} ⪰ 0 (multi-convexity, Gahinet–Apkarian–Chilali 1996),

    proves stability for every constant (G_m, C_m) in the box. With a single point it is a
    common quadratic Lyapunov function. H_m enters through H_t⁻¹, so the matrices are *not*
    affine in it: an H_m interval is gridded and the certificate holds at the grid values only.
    It proves nothing about sampling, delay or inertia error (see the next one).
:func:`certify_implementation`
    The sampled-data implementation model (docs/models.md) at a given α: a common discrete
    Lyapunov function ΨᵀPΨ − P ≺ 0 of the period maps Ψ(k_e) on a stiffness grid (or, when no
    common one exists, one per grid point). It proves stability at the grid points; between
    them it is evaluated on a 4x denser grid, which is evidence, not proof.

Verification: every certificate is re-checked with numpy on matrices rebuilt from the model
(eigenvalues of P and of each Lyapunov expression) and accepted only if the relative margin
exceeds :data:`VERIFY_RTOL`, well above the solver's tolerance.

References
----------
.. [1] P. Gahinet, P. Apkarian, M. Chilali, "Affine parameter-dependent Lyapunov functions and
   real parametric uncertainty", IEEE Trans. Automatic Control 41(3), 1996.
.. [2] S. Boyd, L. El Ghaoui, E. Feron, V. Balakrishnan, Linear Matrix Inequalities in System
   and Control Theory, SIAM, 1994.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from ..exceptions import ParameterError
from ..params import Environment, InnerLoop, Target
from ._sdp import balancing, min_eig, solve_quietly, sym
from .implementation import AxisModel, period_map_homogeneous
from .sweeps import stiffness_grid
from .switched import switched_system, w_transform

__all__ = []

# A posteriori acceptance: λ_min(−L) >= VERIFY_RTOL · ‖L‖ for every Lyapunov expression L
# and λ_min(P) >= VERIFY_RTOL · ‖P‖ (Clarabel's tolerances are ~1e-8).
VERIFY_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class Certificate:
    """Outcome of a certificate. ``P`` is in the model's own coordinates.

    Attributes
    ----------
    certified : whether a Lyapunov function was found and verified.
    method : how it was sought (the LMI or the Lyapunov equation).
    P : the Lyapunov matrices, in the model's own coordinates.
    margin : the verified margin (None: not certified).
    reason : what was found, in words.
    proves : what the certificate proves.
    does_not_prove : what it does not.
    details : solver statuses and per-point numbers.
    """

    certified: bool
    method: str
    P: list[np.ndarray]
    margin: float | None
    reason: str
    proves: str
    does_not_prove: str
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"certified": self.certified, "method": self.method, "P": self.P,
                "margin": self.margin, "reason": self.reason, "proves": self.proves,
                "does_not_prove": self.does_not_prove, **self.details}


def _w_scaling(mats: list[np.ndarray], n: int, Lp: np.ndarray, e_freq: float) -> np.ndarray:
    """Coordinates [w, ẇ/ω_w, e, ė/ω_e] (w = e − e_d) with the w block weighted so that the
    admittance coupling is of the size of the diagonal blocks: a well-posed SDP."""
    T = w_transform(n)
    ww = np.sqrt(np.max(np.linalg.eigvalsh(0.5 * (Lp + Lp.T))))
    S0 = np.diag(np.concatenate([np.ones(n), np.full(n, 1 / ww), np.ones(n),
                                 np.full(n, 1 / e_freq)])) @ T
    S0inv = np.linalg.inv(S0)
    k = 2 * n
    sc = [S0 @ M @ S0inv for M in mats]
    beta = max(np.linalg.norm(M[k:, :k]) for M in sc) / max(
        max(np.linalg.norm(M[k:, k:]) for M in sc), 1.0)
    return np.diag(np.concatenate([np.full(k, max(beta, 1.0)), np.ones(k)])) @ S0


# Condition-number bound on P (P ⪰ I, P ⪯ P_BOUND·I) in the scaled coordinates.
P_BOUND = 1e4


class _NoCertificateError(Exception):
    """No certificate: the reason, said in the :class:`Certificate`."""


@dataclass(frozen=True, eq=False)
class _Scaling:
    """x̂ = S E in unit time: a mode's matrix as the LMI sees it, S A S⁻¹ / tnorm; with the
    slopes ΔA_k of A(θ) (the decay rate is read back in the model's time by tnorm)."""

    S: np.ndarray
    Sinv: np.ndarray
    tnorm: float
    slopes: dict

    def __call__(self, M: np.ndarray) -> np.ndarray:
        return self.S @ M @ self.Sinv / self.tnorm


def _theta01(v, boxes: dict, names: list) -> list[float]:
    """A vertex's θ ∈ {0, 1} per parameter (its low end 0, its high end 1)."""
    return [0.0 if v[j] == boxes[k][0] else 1.0 for j, k in enumerate(names)]


def _vertex_systems(model, boxes: dict, names: list) -> dict:
    """The switched system (48) at every vertex of the box; each impedance mode must be
    Hurwitz there, else no Lyapunov function exists."""
    systems = {}
    for v in list(itertools.product(*[boxes[k] for k in names])) or [()]:
        th = dict(zip(names, v, strict=True))
        s = model(th)
        for mode, A in (("A_i1", s.A_i1), ("A_i2", s.A_i2)):
            lam = np.linalg.eigvals(A)
            if lam.real.max() >= 0:
                raise _NoCertificateError(
                    f"{mode} is not Hurwitz at {th or 'the environment'} (max Re λ = "
                    f"{lam.real.max():.4g}): check C_d + C_m > 0, K_d + G_m > 0, L_p, L_v ≻ 0;"
                    " no Lyapunov function exists")
        systems[v] = s
    return systems


def _lmi(systems: dict, boxes: dict, names: list, n: int, Lp):
    """P(θ) = P0 + Σ θ_k P_k by the LMI (cvxpy), posed in the scaled coordinates x̂ = S E and
    unit time: (P0, {P_k}, the scaling of a mode's matrix, S)."""
    import cvxpy as cp

    # Slopes: A(θ) = A(θ_lo) + Σ θ_k ΔA_k, θ_k ∈ [0, 1] (A is affine in G_m and C_m).
    lo_v = tuple(boxes[k][0] for k in names)
    base = systems[lo_v]
    slopes = {}
    for j, k in enumerate(names):
        hv = list(lo_v)
        hv[j] = boxes[k][1]
        sh = systems[tuple(hv)]
        slopes[k] = (sh.A_i - base.A_i, sh.A_a - base.A_a)
    mats = [M for s in systems.values() for M in (s.A_i, s.A_a)]
    e_freq = float(np.sqrt(np.mean([np.abs(s.A_i1[n:, :n]).max() for s in systems.values()])))
    S = _w_scaling(mats, n, Lp, max(e_freq, 1e-6))
    Sinv = np.linalg.inv(S)
    # A positive time scaling leaves AᵀP + PA ≺ 0 unchanged; unit norm helps the solver.
    tnorm = max(np.linalg.norm(S @ M @ Sinv, 2) for M in mats)

    sc = _Scaling(S, Sinv, tnorm, slopes)
    m4 = 4 * n
    P0 = cp.Variable((m4, m4), symmetric=True)
    Pk = {k: cp.Variable((m4, m4), symmetric=True) for k in names}
    t = cp.Variable()
    cons = []
    for v, s in systems.items():
        Pv = P0 + sum((th * Pk[k] for th, k in zip(_theta01(v, boxes, names), names,
                                                   strict=True)), start=0 * P0)
        cons += [Pv >> np.eye(m4), Pv << P_BOUND * np.eye(m4)]
        for A in (s.A_i, s.A_a):
            As = sc(A)
            cons.append(-sym(As.T @ Pv + Pv @ As) >> t * np.eye(m4))
    for k in names:
        for dA in slopes[k]:
            dAs = sc(dA)
            cons.append(sym(dAs.T @ Pk[k] + Pk[k] @ dAs) >> 0)  # multi-convexity
    prob = cp.Problem(cp.Maximize(t), cons)
    solve_quietly(prob)
    if prob.status not in ("optimal", "optimal_inaccurate") or t.value is None \
            or t.value <= 0:
        raise _NoCertificateError(f"the LMI is infeasible (status {prob.status}, t = {t.value}): "
                             "no affine P(θ) found for this box")
    return (0.5 * (P0.value + P0.value.T),
            {k: 0.5 * (Pk[k].value + Pk[k].value.T) for k in names}, sc, S)


def _verified(model, systems: dict, boxes: dict, names: list, P0v, Pkv, sc):
    """The LMI's solution verified a posteriori with numpy, on matrices rebuilt from the
    model: (the worst margin, the decay rates, P at each vertex in x̂)."""
    worst, rates, Ps = np.inf, [], []
    for v in systems:
        Pv = P0v + sum((th * Pkv[k] for th, k in zip(_theta01(v, boxes, names), names,
                                                     strict=True)), start=np.zeros_like(P0v))
        if min_eig(Pv) < VERIFY_RTOL * np.linalg.norm(Pv, 2):
            raise _NoCertificateError("P(θ) fails the a posteriori positivity check")
        s = model(dict(zip(names, v, strict=True)))  # rebuilt
        for A in (s.A_i, s.A_a):
            As = sc(A)
            L = As.T @ Pv + Pv @ As
            rel = min_eig(-L) / np.linalg.norm(L, 2)
            worst = min(worst, min_eig(-L) / np.linalg.norm(Pv, 2))
            # V = x̂ᵀPx̂ with x̂ = S E decays as e^{−2γt}, γ = λ_min(−(ÂᵀP + PÂ))/(2λ_max(P))
            # for Â = S A S⁻¹ = tnorm · As (the LMI was posed in time scaled by tnorm)
            rates.append(sc.tnorm * min_eig(-L) / (2 * np.linalg.norm(Pv, 2)))
            if rel < VERIFY_RTOL:
                raise _NoCertificateError("a Lyapunov inequality fails the a posteriori check "
                                     f"(relative margin {rel:.3g})")
        Ps.append(Pv)
    for k in names:
        for dA in sc.slopes[k]:
            dAs = sc(dA)
            Lk = dAs.T @ Pkv[k] + Pkv[k] @ dAs
            if min_eig(Lk) < -VERIFY_RTOL * max(np.linalg.norm(Lk, 2), 1.0):
                raise _NoCertificateError("the multi-convexity condition fails the a posteriori "
                                     "check")
    return worst, rates, Ps


def _intervals(*, stiffness, damping) -> dict[str, tuple[float, float]]:
    """The certified intervals by symbol (G_m, C_m), each 0 <= LOW <= HIGH, finite."""
    boxes = {}
    if stiffness is not None:
        boxes["Gm"] = tuple(float(v) for v in stiffness)
    if damping is not None:
        boxes["Cm"] = tuple(float(v) for v in damping)
    for k, (lo, hi) in boxes.items():
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
            raise ParameterError("needs 0 <= LOW <= HIGH, finite (a physical environment)",
                                 parameter=k)
    return boxes


def _environment_at(environment: Environment, theta: dict, Hm: float | None) -> Environment:
    """``environment`` with the box point ``theta`` (G_m, C_m as s·I) and H_m = Hm·I."""
    I_n = np.eye(environment.n)
    return Environment(environment.inertia if Hm is None else Hm * I_n,
                       theta.get("Cm", 1.0) * I_n if "Cm" in theta else environment.damping,
                       theta.get("Gm", 1.0) * I_n if "Gm" in theta else environment.stiffness)


def certify_nominal(target: Target, environment: Environment, inner_loop: InnerLoop, *,
                    stiffness: tuple[float, float] | None = None,
                    damping: tuple[float, float] | None = None,
                    inertia: tuple[float, float] | None = None,
                    inertia_points: int = 5) -> Certificate:
    """Certify the nominal switched system over G_m (and optionally C_m, H_m) intervals.

    Intervals are of scalars s meaning s·I (n-DOF). ``None`` keeps the environment's value.

    Parameters
    ----------
    target : the target impedance (27).
    environment : the environment (6); the intervals replace its values.
    inner_loop : the inner loop's gains (33).
    stiffness : [min, max] of G_m = s·I (None: the environment's).
    damping : [min, max] of C_m = s·I (None: the environment's).
    inertia : [min, max] of H_m = s·I (None: the environment's).
    inertia_points : grid points over the inertia interval (the LMI is not affine in H_m).

    Returns
    -------
    Certificate
        A parameter-dependent Lyapunov function over the whole intervals, verified, or the reason
        there is none.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import certify_nominal, lqr_target
    >>> target = lqr_target(cfg.environment, cfg.adaptation).target.as_target()
    >>> certify_nominal(target, cfg.environment, cfg.inner_loop, stiffness=(20.0, 1000.0)).certified
    True
    """
    n = environment.n
    proves = ("stability of the nominal switched system (48) under arbitrary switching "
              "between A_i and A_a, for every constant environment in the box")
    not_proves = ("anything about sampling, force delay, inertia error or friction (the "
                  "implementation model); time-varying environments")
    boxes = _intervals(stiffness=stiffness, damping=damping)
    Hm_values = ([float(environment.inertia[0, 0])] if inertia is None
                 else list(np.linspace(inertia[0], inertia[1], inertia_points)))
    if inertia is not None and n != 1:
        raise ParameterError("an H_m interval is supported for 1-DOF", parameter="inertia")
    names = list(boxes)
    env_at = functools.partial(_environment_at, environment)

    P_all, margins, P_scaled, transforms, decay = [], [], [], [], []
    lmi = "affine parameter-dependent Lyapunov function (LMI)"
    for Hm in Hm_values:
        def model(th: dict, Hm=None if inertia is None else Hm):
            return switched_system(target, env_at(th, Hm), inner_loop)

        try:
            systems = _vertex_systems(model, boxes, names)
            P0v, Pkv, sc, S = _lmi(systems, boxes, names, n, inner_loop.Lp)
            worst, rates, Ps = _verified(model, systems, boxes, names, P0v, Pkv, sc)
        except _NoCertificateError as exc:
            return Certificate(False, lmi, [], None, str(exc), proves, not_proves)
        margins.append(worst)
        decay.extend(rates)
        P_all.extend(S.T @ Pv @ S for Pv in Ps)  # back to the model's coordinates E
        P_scaled.extend(Ps)                      # well conditioned (≤ P_BOUND), in x̂ = S E
        transforms.extend(S for _ in Ps)
    method = ("common quadratic Lyapunov function (LMI)" if not names else
              "affine parameter-dependent Lyapunov function with multi-convexity (LMI)")
    reason = "all LMIs verified a posteriori"
    if inertia is not None:
        reason += (f"; H_m enters through H_t⁻¹ (not affine), so it is certified at "
                   f"{len(Hm_values)} grid values of H_m only")
    return Certificate(True, method, P_all, float(min(margins)), reason, proves, not_proves,
                       {"decay_rate_bound": float(min(decay)),
                        "P_scaled": P_scaled, "transformation": transforms,
                        "coordinates": "P is in the model's E; P_scaled (condition <= "
                                       f"{P_BOUND:g}) in x̂ = S E with S = transformation",
                        "parameters": names,
                        "box": boxes})


def certify_implementation(axes: AxisModel | Sequence[AxisModel], *, alpha: float,
                           stiffness: tuple[float, float], points: int = 41,
                           labels: Sequence[str] | None = None) -> Certificate:
    """Discrete Lyapunov certificate of the implementation model's period map at α.

    The stiffness interval is gridded by :func:`~hiac_design.stage2.sweeps.stiffness_grid`
    with ``points`` points. A common P with Ψ_kᵀ P Ψ_k − P ≺ 0 is sought (an LMI); if none
    exists, one P per grid point, the discrete Lyapunov equation's Ψ_kᵀ P Ψ_k − P = −I (an
    LMI only where that P fails its check). Verified a posteriori by ‖P^{1/2} Ψ P^{−1/2}‖₂ < 1
    at every grid point; a 4x denser grid is then evaluated the same way (evidence between
    grid points, not proof).

    n-DOF (independent axes): every axis is certified over the same stiffness range and the
    certificate holds only if every axis' does; ``P`` lists each axis' matrices in turn and
    ``axes`` in the details says which axis each result belongs to; ``labels`` name the
    models in the reason (default "axis i"; e.g. the corners of an uncertainty box).

    Parameters
    ----------
    axes : the implementation model of each axis (its G_m is replaced over the range).
    alpha : the duty cycle (snapped to j/N).
    stiffness : the environment-stiffness interval [k_min, k_max] (N/m).
    points : the grid's points over the interval.
    labels : names of the models in the reason (default "axis i").

    Returns
    -------
    Certificate
        Certified or not, the verified margin, the Lyapunov matrices and what it proves.

    Examples
    --------
    >>> from hiac_design import default_config, resolve
    >>> axis = resolve(default_config()).axes[0]
    >>> from hiac_design import certify_implementation
    >>> cert = certify_implementation(axis, alpha=0.5, stiffness=(20.0, 1000.0), points=3)
    >>> cert.certified
    True
    """
    axes = [axes] if isinstance(axes, AxisModel) else list(axes)
    if not axes:
        raise ParameterError("give at least one axis", parameter="axes")
    names = [f"axis {i}" for i in range(len(axes))] if labels is None else list(labels)
    if len(names) != len(axes):
        raise ParameterError(f"give one label per model ({len(axes)})", parameter="labels")
    from ..compute import each  # one task per axis (box corner) on a cluster

    certs = each(_certify_axis, axes, alpha=alpha, stiffness=stiffness, points=points,
                 cells=points)
    if len(certs) == 1:
        return certs[0]
    failed = [i for i, c in enumerate(certs) if not c.certified]
    if failed:
        c = certs[failed[0]]
        return Certificate(False, c.method, [], c.margin, f"{names[failed[0]]}: {c.reason}",
                           c.proves + " (every axis)", c.does_not_prove,
                           {"axes": [{"axis": i, "certified": x.certified, "reason": x.reason}
                                     for i, x in enumerate(certs)]})
    margins = [c.margin for c in certs]
    return Certificate(True, "; ".join(sorted({c.method for c in certs})),
                       [P for c in certs for P in c.P], float(min(margins)),
                       "every axis verified a posteriori: " + "; ".join(
                           f"{names[i]}: {c.reason}" for i, c in enumerate(certs)),
                       certs[0].proves + " on every axis", certs[0].does_not_prove,
                       {"axes": [{"axis": i, "certified": True, "margin": c.margin,
                                      "max_rho_dense": c.details.get("max_rho_dense")}
                                 for i, c in enumerate(certs)]})


def _certify_axis(base: AxisModel, *, alpha: float, stiffness: tuple[float, float],
                  points: int) -> Certificate:
    """The certificate of one axis (see :func:`certify_implementation`)."""
    import cvxpy as cp

    lo, hi = (float(v) for v in stiffness)
    grid = stiffness_grid(lo, hi, points)
    Psis = [period_map_homogeneous(base.with_(Gm=float(k)), alpha) for k in grid]
    proves = (f"stability of the sampled-data implementation model at α = {alpha:g} for the "
              f"{len(grid)} grid stiffnesses")
    not_proves = ("stability between grid points (checked on a 4x denser grid only); "
                  "Coulomb friction, noise, configuration-dependent inertia")
    rhos = [float(np.max(np.abs(np.linalg.eigvals(P)))) for P in Psis]
    if max(rhos) >= 1:
        k_bad = float(grid[int(np.argmax(rhos))])
        return Certificate(False, "discrete Lyapunov (LMI)", [], 1 - max(rhos),
                           f"the period map is not Schur at k_e = {k_bad:.4g} N/m "
                           f"(ρ = {max(rhos):.6g}); no Lyapunov function exists",
                           proves, not_proves)
    scale = balancing(sum(np.abs(P) for P in Psis))
    D, Dinv = np.diag(scale), np.diag(1 / scale)
    sc = [Dinv @ P @ D for P in Psis]
    m = sc[0].shape[0]

    def verify(P: np.ndarray, Ms: list[np.ndarray]) -> float:
        R = np.linalg.cholesky(0.5 * (P + P.T)).T  # P = RᵀR
        Rinv = np.linalg.inv(R)
        return max(float(np.linalg.norm(R @ M @ Rinv, 2)) for M in Ms)

    def solve(Ms, fallback=True):
        P = cp.Variable((m, m), symmetric=True)
        t = cp.Variable()
        cons = [P >> np.eye(m), P << 1e8 * np.eye(m)]
        cons += [-sym(M.T @ P @ M - P) >> t * np.eye(m) for M in Ms]
        prob = cp.Problem(cp.Maximize(t), cons)
        solve_quietly(prob, fallback=fallback)
        if prob.status not in ("optimal", "optimal_inaccurate") or t.value is None \
                or t.value <= 0:
            return None
        return 0.5 * (P.value + P.value.T)

    P = solve(sc, fallback=False)  # a common P is a bonus: no slow fallback solver for it
    method = "common discrete Lyapunov function on a stiffness grid (LMI)"
    items = [(P, M, Dinv) for M in sc]  # (P, map, D⁻¹): x̂ = D⁻¹ x, P's coordinates
    if P is None or not verify(P, sc) < 1 - VERIFY_RTOL:
        # No common P: one per grid point. Every map is Schur (checked above), so the
        # discrete Lyapunov equation ΨᵀPΨ − P = −I has a solution P ≻ 0 at each point, a
        # Lyapunov function by construction (scipy, in that map's own balanced coordinates;
        # verified like the rest). An LMI is solved only where that check fails (a map so
        # nearly marginal that P's conditioning eats the margin).
        P, method = None, "one discrete Lyapunov function per grid point (Lyapunov equation)"
        items, lmi = [], 0
        for Psi in Psis:
            s_i = balancing(np.abs(Psi))
            Mi = np.diag(1 / s_i) @ Psi @ np.diag(s_i)
            Pi = sla.solve_discrete_lyapunov(Mi.T, np.eye(m))
            Pi = 0.5 * (Pi + Pi.T)
            if not (np.all(np.isfinite(Pi)) and verify(Pi, [Mi]) < 1 - VERIFY_RTOL):
                Pl = solve([Dinv @ Psi @ D])
                if Pl is not None:
                    Pi, Mi, s_i, lmi = Pl, Dinv @ Psi @ D, scale, lmi + 1
            items.append((Pi, Mi, np.diag(1 / s_i)))
        if lmi:
            method += f"; an LMI at {lmi} grid point(s) where the equation's P did not verify"
    contraction = max(verify(p, [M]) for p, M, _ in items)
    if not contraction < 1 - VERIFY_RTOL:
        return Certificate(False, method, [], None, "the a posteriori contraction check "
                           f"failed (‖P^½ΨP^-½‖ = {contraction:.8g})", proves, not_proves)
    # evidence between grid points
    fine = stiffness_grid(lo, hi, 4 * points)
    fine_rho = max(float(np.max(np.abs(np.linalg.eigvals(
        period_map_homogeneous(base.with_(Gm=float(k)), alpha))))) for k in fine)
    # x̂ = D⁻¹x, so V = x̂ᵀP̂x̂ = xᵀ D⁻ᵀ P̂ D⁻¹ x in the model's coordinates.
    P_out = [Di.T @ p @ Di for p, _, Di in (items[:1] if P is not None else items)]
    return Certificate(True, method, P_out, 1 - contraction,
                       "verified a posteriori at every grid point; on a 4x denser grid "
                       f"max ρ = {fine_rho:.6g}", proves, not_proves,
                       {"grid": grid, "max_rho_grid": max(rhos), "max_rho_dense": fine_rho,
                        "contraction": contraction})
