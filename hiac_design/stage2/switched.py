"""The nominal switched error system (48)–(53) and its stability verdict.

With E = [e, ė, e_d, ė_d] (e = x − x_ref, e_d = x_d − x_ref), the error obeys ``Ė = A_i E`` in
the impedance phase and ``Ė = A_a E`` in the admittance phase (48), with A_i of (49) and A_a of
(50). Over one period the state maps by Φ(α, δ) = e^{A_a αδ} e^{A_i (1−α)δ} (52), and the
discrete equivalent (53) is A_eq = log(Φ)/δ where a real logarithm exists.

Stability of the periodic switched system is ρ(Φ) < 1 (Floquet). A_eq Hurwitz is the paper's
form of the same test (Theorem 3.1) and only exists where Φ has a real logarithm.

Spectrum result (FINDINGS F3). In the coordinates [w, ẇ, e, ė] with w = e − e_d, both A_i
and A_a are block lower-triangular with diagonal blocks A_i2 (w) and A_i1 (e), so
spec A_i = spec A_a = spec A_i1 ∪ spec A_i2, Φ is block triangular with diagonal blocks
e^{A_i2 δ} and e^{A_i1 δ}, and ρ(Φ) = max(ρ(e^{A_i1 δ}), ρ(e^{A_i2 δ})) for every α. The duty
cycle cannot change nominal stability; see :mod:`hiac_design.stage2.implementation` for the
model where it does.

Verdict tolerance. ρ is computed from eigenvalues whose absolute error is a few ulps times the
conditioning of the eigenproblem; on the well-conditioned 4n x 4n period maps here that is far
below √eps ≈ 1.5e-8, so a point with |ρ − 1| <= √eps cannot be told from the boundary and is
*marginal* (the convention of JitterTime: stable means ρ < 1 − √eps).

References
----------
.. [1] D. Ye et al., Robotica 2023, eqs. (48)–(53), Theorem 3.1.
.. [2] A. Cervin, P. Pazzaglia, M. Barzegaran, R. Mahfouzi, "Using JitterTime to analyze
   transient performance in adaptive and reconfigurable control systems", ETFA 2019.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import scipy.linalg as sla

from .._validate import as_scalar, freeze
from ..exceptions import ParameterError, ShapeError
from ..params import Environment, InnerLoop, Target

__all__ = ["DEFAULT_TOL", "StabilityVerdict", "spectral_radius", "w_transform"]

DEFAULT_TOL = math.sqrt(np.finfo(float).eps)


class Verdict(IntEnum):
    """Three-valued stability verdict; stored as int8 in sweep results."""

    UNSTABLE = -1
    MARGINAL = 0
    STABLE = 1


def classify(rho, *, tol: float = DEFAULT_TOL):
    """Verdict of spectral radii: stable if ρ < 1 − tol, unstable if ρ > 1 + tol, else marginal.

    Works elementwise on arrays (returns int8 codes of :class:`Verdict`); NaN is unstable.

    Parameters
    ----------
    rho : spectral radii (a number or an array).
    tol : the marginal band |ρ − 1| <= tol (>= √eps).

    Returns
    -------
    Verdict or numpy.ndarray
        The verdict of a number; int8 codes of Verdict (1 stable, 0 marginal, −1 unstable) of an
        array.

    Examples
    --------
    >>> from hiac_design import classify
    >>> classify(0.5).name
    'STABLE'
    >>> print(classify(np.array([0.5, 1.0, 2.0, np.nan])))
    [ 1  0 -1 -1]
    """
    if tol < DEFAULT_TOL:
        raise ParameterError(f"must be >= sqrt(eps) = {DEFAULT_TOL:.3g}: closer to the boundary "
                             "than that the verdict is not trustworthy", parameter="tol")
    r = np.asarray(rho, dtype=float)
    out = np.where(r < 1 - tol, Verdict.STABLE,
                   np.where(r <= 1 + tol, Verdict.MARGINAL, Verdict.UNSTABLE)).astype(np.int8)
    out[np.isnan(r)] = Verdict.UNSTABLE
    return out if out.ndim else Verdict(int(out))


@dataclass(frozen=True, eq=False)
class SwitchedSystem:
    """A_i (49), A_a (50) and their blocks for an n-DOF target, environment and inner loop.

    Attributes
    ----------
    A_i : the impedance mode's error matrix A_i (49).
    A_a : the admittance mode's error matrix A_a (50).
    A_i1 : the upper block of A_i (the target's error dynamics).
    A_i2 : the lower block of A_i (the inner loop's).
    n : degrees of freedom.
    """

    A_i: np.ndarray
    A_a: np.ndarray
    A_i1: np.ndarray
    A_i2: np.ndarray
    n: int



def w_transform(n: int) -> np.ndarray:
    """T with T [e, ė, e_d, ė_d] = [w, ẇ, e, ė], w = e − e_d (the coordinates of F3).

    In them A_i and A_a are block lower-triangular with diagonal blocks A_i2 (w) and A_i1 (e)
    (proved in :mod:`hiac_design.symbolic`). The one numeric copy of this transform.
    """
    I, Z = np.eye(n), np.zeros((n, n))
    return np.block([[I, Z, -I, Z], [Z, I, Z, -I], [I, Z, Z, Z], [Z, I, Z, Z]])


def switched_system(target: Target, environment: Environment,
                    inner_loop: InnerLoop) -> SwitchedSystem:
    """Build A_i (49) and A_a (50).

    A_i1 = [[0, I], [−H_t⁻¹(K_d + G_m), −H_t⁻¹(C_d + C_m)]], A_i2 = [[0, I], [−L_p, −L_v]],
    A_i = [[A_i1, 0], [A_i1 − A_i2, A_i2]];
    A_a = [[A_a1, A_a2], [A_a3, A_a1 + A_a2 − A_a3]] with the blocks of (50), H_t = H_d + H_m.

    Parameters
    ----------
    target : the target impedance (27).
    environment : the environment (6).
    inner_loop : the inner loop's gains (33).

    Returns
    -------
    SwitchedSystem
        A_i (49), A_a (50) and their blocks.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import lqr_target, switched_system
    >>> target = lqr_target(cfg.environment, cfg.adaptation).target.as_target()
    >>> switched_system(target, cfg.environment, cfg.inner_loop).A_i.shape
    (4, 4)
    """
    n = environment.n
    for name, sec in (("target", target), ("inner_loop", inner_loop)):
        if sec.n != n:
            raise ShapeError(f"is {sec.n}-DOF but the environment is {n}-DOF", parameter=name)
    Hd, Cd, Kd = target.inertia, target.damping, target.stiffness
    Hm, Cm, Gm = environment.inertia, environment.damping, environment.stiffness
    Lp, Lv = inner_loop.Lp, inner_loop.Lv
    Ht = Hd + Hm
    if np.linalg.cond(Ht) > 1 / np.finfo(float).eps:
        raise ParameterError("H_t = H_d + H_m is singular; increase the target inertia",
                             parameter="target.inertia")
    Hinv = np.linalg.inv(Ht)
    Z, I = np.zeros((n, n)), np.eye(n)

    def companion(stiff: np.ndarray, damp: np.ndarray) -> np.ndarray:
        return np.block([[Z, I], [-stiff, -damp]])

    def lower(stiff: np.ndarray, damp: np.ndarray) -> np.ndarray:
        return np.block([[Z, Z], [stiff, damp]])

    A_i1 = companion(Hinv @ (Kd + Gm), Hinv @ (Cd + Cm))
    A_i2 = companion(Lp, Lv)
    A_i = np.block([[A_i1, np.zeros((2 * n, 2 * n))], [A_i1 - A_i2, A_i2]])
    A_a1 = companion(Hinv @ (Hd @ Lp + Gm), Hinv @ (Hd @ Lv + Cm))
    A_a2 = lower(Hinv @ (Hd @ Lp - Kd), Hinv @ (Hd @ Lv - Cd))
    A_a3 = lower(Hinv @ (Hm @ Lp - Gm), Hinv @ (Hm @ Lv - Cm))
    A_a = np.block([[A_a1, A_a2], [A_a3, A_a1 + A_a2 - A_a3]])
    return SwitchedSystem(freeze(A_i), freeze(A_a), freeze(A_i1), freeze(A_i2), n)


def _check_alpha_delta(alpha: float, delta: float) -> tuple[float, float]:
    a = as_scalar(alpha, name="alpha", low=0.0, high=1.0)
    d = as_scalar(delta, name="delta", low=0.0, low_open=True)
    return a, d


def period_map(system: SwitchedSystem, alpha: float, delta: float) -> np.ndarray:
    """Φ(α, δ) = e^{A_a αδ} e^{A_i (1−α)δ} (52): the obvious per-point evaluation.

    Parameters
    ----------
    system : A_i (49) and A_a (50).
    alpha : the duty cycle α ∈ [0, 1].
    delta : the switching period δ (s), > 0.

    Returns
    -------
    numpy.ndarray
        Φ, 4n x 4n.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import lqr_target, period_map, switched_system
    >>> target = lqr_target(cfg.environment, cfg.adaptation).target.as_target()
    >>> Phi = period_map(switched_system(target, cfg.environment, cfg.inner_loop), 0.5, 0.02)
    >>> Phi.shape, bool(np.abs(np.linalg.eigvals(Phi)).max() < 1)
    ((4, 4), True)
    """
    a, d = _check_alpha_delta(alpha, delta)
    return sla.expm(system.A_a * (a * d)) @ sla.expm(system.A_i * ((1 - a) * d))


def spectral_radius(system: SwitchedSystem, alpha: float, delta: float) -> float:
    """ρ(Φ(α, δ)) by two ``scipy.linalg.expm`` and one ``eigvals`` (the reference loop body)."""
    return float(np.max(np.abs(np.linalg.eigvals(period_map(system, alpha, delta)))))


@dataclass(frozen=True, eq=False)
class StabilityVerdict:
    """ρ(Φ), the margin 1 − ρ and the three-valued verdict at one (α, δ)."""

    spectral_radius: float
    margin: float
    verdict: Verdict
    tol: float

    @property
    def stable(self) -> bool:
        return self.verdict is Verdict.STABLE


def stability(system: SwitchedSystem, alpha: float, delta: float, *,
              tol: float = DEFAULT_TOL) -> StabilityVerdict:
    """Stability verdict of the periodic switched system (48) at one (α, δ)."""
    rho = spectral_radius(system, alpha, delta)
    return StabilityVerdict(rho, 1.0 - rho, classify(rho, tol=tol), tol)


@dataclass(frozen=True, eq=False)
class DiscreteEquivalent:
    """A_eq = log(Φ)/δ (53), or the reason it is not reported (then ``A_eq`` is None).

    Attributes
    ----------
    A_eq : log(Φ)/δ (53), the principal logarithm; None when it is not reported.
    reason : why A_eq is not reported (empty when it is).
    hurwitz : whether A_eq is Hurwitz; None when there is no A_eq.
    spectral_radius : ρ(Φ) of the period map (52).
    """

    A_eq: np.ndarray | None
    reason: str
    hurwitz: bool | None
    spectral_radius: float


def discrete_equivalent(system: SwitchedSystem, alpha: float, delta: float) -> DiscreteEquivalent:
    """The discrete equivalent (53), where a real logarithm exists and is meaningful.

    It is reported only when (i) no eigenvalue of Φ lies on the closed negative real axis (the
    principal logarithm is then real) and (ii) every mode frequency of A_i and A_a is below
    π/δ (so the principal logarithm does not fold a fast mode onto a slower alias). Otherwise
    ``A_eq`` is None, ``reason`` says why, and the verdict rests on ρ(Φ).

    Parameters
    ----------
    system : A_i (49) and A_a (50).
    alpha : the duty cycle α ∈ [0, 1].
    delta : the switching period δ (s), > 0.

    Returns
    -------
    DiscreteEquivalent
        A_eq (53) with its Hurwitz verdict, or the reason it is not reported; ρ(Φ) either way.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import discrete_equivalent, lqr_target, switched_system
    >>> target = lqr_target(cfg.environment, cfg.adaptation).target.as_target()
    >>> s = switched_system(target, cfg.environment, cfg.inner_loop)
    >>> eq = discrete_equivalent(s, 0.5, 0.02)
    >>> eq.hurwitz, eq.spectral_radius < 1
    (None, True)
    """
    a, d = _check_alpha_delta(alpha, delta)
    Phi = period_map(system, a, d)
    lam = np.linalg.eigvals(Phi)
    rho = float(np.max(np.abs(lam)))
    scale = max(rho, np.finfo(float).tiny)
    on_neg_axis = (np.abs(lam.imag) <= 1e-12 * scale) & (lam.real <= 1e-12 * scale)
    if np.any(on_neg_axis):
        return DiscreteEquivalent(None, _negative_axis_reason(Phi, lam[on_neg_axis], scale),
                                  None, rho)
    w_max = max(np.abs(np.linalg.eigvals(system.A_i).imag).max(),
                np.abs(np.linalg.eigvals(system.A_a).imag).max())
    if w_max >= math.pi / d:
        return DiscreteEquivalent(None, f"a mode frequency ({w_max:.4g} rad/s) is at or above "
                                  f"π/δ = {math.pi / d:.4g} rad/s: the logarithm would alias",
                                  None, rho)
    A_eq = sla.logm(Phi) / d
    if np.iscomplexobj(A_eq):
        if np.max(np.abs(A_eq.imag)) > 1e-9 * max(np.max(np.abs(A_eq.real)), 1.0):
            return DiscreteEquivalent(None, "the principal logarithm is not real", None, rho)
        A_eq = A_eq.real
    # A_eq is Hurwitz exactly when ρ(Φ) < 1; within the marginal band it is not called so
    verdict = classify(rho)
    hurwitz = bool(verdict is Verdict.STABLE and np.linalg.eigvals(A_eq).real.max() < 0)
    return DiscreteEquivalent(freeze(A_eq), "" if verdict is not Verdict.MARGINAL else
                              "marginal: |ρ(Φ) − 1| <= tol, so A_eq is not called Hurwitz",
                              hurwitz, rho)


def _negative_axis_reason(Phi: np.ndarray, neg: np.ndarray, scale: float) -> str:
    """Why (53) is not reported when Φ has eigenvalues on the closed negative real axis.

    A real logarithm exists iff Φ is nonsingular and every Jordan block of each negative
    eigenvalue occurs an even number of times (Culver 1966); even then it is not the
    principal logarithm, so (53) — the principal one — is not reported.
    """
    if np.any(np.abs(neg) <= 1e-12 * scale):
        return "Φ is singular: no logarithm"
    n = Phi.shape[0]
    for lam in np.unique(np.round(neg.real / scale, 8)) * scale:
        # Jordan structure from the ranks of (Φ − λI)^j: blocks of size >= j number
        # r_{j−1} − r_j; blocks of size exactly j are the differences of those
        tol = 1e-8 * max(scale, 1.0) * n
        ranks = [n]
        M = np.eye(n)
        for _ in range(n):
            M = M @ (Phi - lam * np.eye(n))
            ranks.append(int(np.linalg.matrix_rank(M, tol=tol)))
            if ranks[-1] == ranks[-2]:
                break
        at_least = [ranks[j - 1] - ranks[j] for j in range(1, len(ranks))] + [0]
        exactly = [at_least[j] - at_least[j + 1] for j in range(len(at_least) - 1)]
        if any(c % 2 for c in exactly):
            return (f"Φ has the negative eigenvalue {lam:.4g} with a Jordan block that occurs "
                    "an odd number of times: no real logarithm exists (Culver)")
    return ("Φ has negative eigenvalues whose Jordan blocks all occur in pairs: a real "
            "logarithm exists (Culver), but it is not the principal logarithm that (53) "
            "takes, so A_eq is not reported; the verdict rests on ρ(Φ)")
