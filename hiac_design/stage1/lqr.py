"""LQR-optimal target impedance: the ARE (11), the gain (12) and the target (27).

The ARE is solved by scipy's Schur method, checked by its residual, refined by
Newton–Kleinman steps when that residual is poor, and cross-checked against an independent
second algorithm (the Hamiltonian's stable invariant subspace).

Note on the paper's tables (FINDINGS F1)
----------------------------------------
(26)–(27) define the auxiliary stiffness as K'_d = K3 (VᵀV)⁻¹Vᵀ. Tables II and III of the
paper print K3 itself as the coefficient of x0 (Table II, soft: 48.95 = K3, whereas
K3 / V = 163.16). This module implements (27) as written and reports K3 beside it in
:class:`TargetImpedance`, so a reader can compare either with the tables.

References
----------
.. [1] D. Ye, C. Yang, Y. Jiang, H. Zhang, "Hybrid impedance and admittance control for optimal
   robot–environment interaction", Robotica, 2023, eqs. (11), (12), (22)–(27).
.. [2] D. Kleinman, "On an iterative technique for Riccati equation computations",
   IEEE Trans. Automatic Control 13(1), 1968.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .._validate import as_matrix, check_work, freeze
from ..exceptions import ParameterError, SolverError
from ..params import Adaptation, Environment, Target
from .model import Stage1Model, stage1_model

__all__ = ["are_residual", "gain_of_target", "impedance_of_gain", "kleinman_step",
           "solve_are_batch"]

# Relative ARE residual above which Newton–Kleinman refinement is tried. scipy's Schur
# solver typically reaches 1e-15..1e-13 on well-scaled problems; Q2 = 3e4 against R = 1
# spreads the scale over eight decades, where a few Newton steps recover accuracy.
REFINE_RTOL = 1e-12
# A relative residual above this after refinement means the solution cannot be trusted.
ACCEPT_RTOL = 1e-8


@dataclass(frozen=True, eq=False)
class AreSolution:
    """Stabilising solution of YA + AᵀY + Q − Y B R⁻¹ Bᵀ Y = 0 (11) and K = R⁻¹BᵀY (12).

    Attributes
    ----------
    Y, K : the solution and the gain.
    residual : Frobenius norm of the ARE residual.
    relative_residual : residual / (‖Q‖ + 2‖A‖‖Y‖ + ‖Y‖²‖B R⁻¹ Bᵀ‖), a backward-error measure.
    closed_loop_poles : eigenvalues of A − BK (all in the open left half-plane).
    newton_steps : Newton–Kleinman refinement steps taken.
    crosscheck_error : ‖K − K_2‖/‖K‖ against a second, independent algorithm (nan if skipped).
    crosscheck_method : what the second algorithm is (:data:`CROSSCHECK_METHOD`).
    """

    Y: np.ndarray
    K: np.ndarray
    residual: float
    relative_residual: float
    closed_loop_poles: np.ndarray
    newton_steps: int
    crosscheck_error: float
    crosscheck_method: str = ""


@dataclass(frozen=True, eq=False)
class TargetImpedance:
    """Target impedance (27) F_e = H_d ẍ + C_d ẋ + K_d x − K'_d x0 from K = [K1, K2, K3].

    C_d = −K1, K_d = −K2, K'_d = K3 (VᵀV)⁻¹Vᵀ. ``K3`` is kept because the paper's tables
    print it as the x0 coefficient (FINDINGS F1).

    Attributes
    ----------
    inertia : H_d of (27).
    damping : C_d = −K1.
    stiffness : K_d = −K2.
    reference_stiffness : K'_d = K3 (VᵀV)⁻¹Vᵀ.
    K3 : the x0 coefficient block K3 of K, as the paper's tables print it.
    """

    inertia: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    reference_stiffness: np.ndarray
    K3: np.ndarray

    def as_target(self) -> Target:
        return Target(self.inertia, self.damping, self.stiffness, self.reference_stiffness)

    def to_dict(self) -> dict[str, object]:
        def out(a: np.ndarray) -> object:
            return float(a[0, 0]) if a.shape == (1, 1) else a.tolist()

        return {"inertia": out(self.inertia), "damping": out(self.damping),
                "stiffness": out(self.stiffness),
                "reference_stiffness": out(self.reference_stiffness), "K3": out(self.K3)}


@dataclass(frozen=True, eq=False)
class LqrResult:
    """The LQR solution of the stage-1 model and the optimal target impedance (27).

    Attributes
    ----------
    model : the stage-1 model A, B, Q, R of (22)–(24).
    are : the ARE's solution (11)–(12), with its residual and cross-check.
    target : the optimal target impedance (27) of its gain.
    """

    model: Stage1Model
    are: AreSolution
    target: TargetImpedance

    @property
    def K(self) -> np.ndarray:
        return self.are.K

    @property
    def Y(self) -> np.ndarray:
        return self.are.Y

    def to_dict(self) -> dict[str, object]:
        """K, Y, the target (27) and the ARE's residuals, steps, cross-check and poles."""
        are = self.are
        return {"K": self.K, "Y": self.Y, "target": self.target.to_dict(),
                "are_residual": are.residual, "are_relative_residual": are.relative_residual,
                "newton_steps": are.newton_steps, "crosscheck_error": are.crosscheck_error,
                "crosscheck_method": are.crosscheck_method,
                "closed_loop_poles": are.closed_loop_poles}


def are_residual(A, B, Q, R, Y) -> tuple[float, float]:
    """Absolute and relative Frobenius residual of the ARE (11) at Y."""
    G = B @ np.linalg.solve(R, B.T)
    res = Y @ A + A.T @ Y + Q - Y @ G @ Y
    scale = (np.linalg.norm(Q) + 2 * np.linalg.norm(A) * np.linalg.norm(Y)
             + np.linalg.norm(Y) ** 2 * np.linalg.norm(G))
    r = float(np.linalg.norm(res))
    return r, r / max(scale, np.finfo(float).tiny)


def kleinman_step(A, B, Q, R, K) -> tuple[np.ndarray, np.ndarray]:
    """One Newton–Kleinman step: solve (A−BK)ᵀY + Y(A−BK) + Q + KᵀRK = 0, return (Y, R⁻¹BᵀY).

    This is the model-based counterpart of the ADP iteration (15)–(16).
    """
    Ac = A - B @ K
    Y = sla.solve_continuous_lyapunov(Ac.T, -(Q + K.T @ R @ K))
    Y = 0.5 * (Y + Y.T)
    return Y, np.linalg.solve(R, B.T @ Y)


def solve_are(A, B, Q, R, *, crosscheck: bool = True, name: str = "model") -> AreSolution:
    """Solve the ARE (11) for its stabilising solution and verify it.

    Parameters
    ----------
    A, B, Q, R : array_like
        System (8) and weights (10); Q symmetric positive semidefinite, R positive definite.
    crosscheck : bool
        Compare K with a second, independent algorithm (:func:`_hamiltonian_are`: the
        stable invariant subspace of the Hamiltonian by eigenvectors, then Newton–Kleinman
        steps), not with another wrapper of the same Schur method (python-control's ``lqr``
        without slycot calls scipy's solver: FINDINGS F10).
    name : str
        Used in error messages.

    Returns
    -------
    AreSolution
        The stabilising Y and K = R⁻¹BᵀY (12), the residual, the closed-loop poles and the cross-
        check's difference.

    Raises
    ------
    SolverError
        No stabilising solution, or one whose residual does not verify.

    Examples
    --------
    >>> from hiac_design import solve_are
    >>> sol = solve_are(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.eye(2),
    ...     np.eye(1))
    >>> print(np.round(sol.K, 6))
    [[1.       1.732051]]
    """
    A = as_matrix(A, name=f"{name}.A", square=True)
    m = A.shape[0]
    B = as_matrix(B, name=f"{name}.B", shape=(m, None))
    Q = as_matrix(Q, name=f"{name}.Q", shape=(m, m), definite="psd")
    R = as_matrix(R, name=f"{name}.R", shape=(B.shape[1], B.shape[1]), definite="pd")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            Y = sla.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"the ARE (11) has no stabilising solution ({exc}); check that "
                          "(A, B) is stabilisable", parameter=name) from exc
    Y = 0.5 * (Y + Y.T)
    _, rel = are_residual(A, B, Q, R, Y)
    steps = 0
    while rel > REFINE_RTOL and steps < 8:
        K = np.linalg.solve(R, B.T @ Y)
        if np.max(np.linalg.eigvals(A - B @ K).real) >= 0:
            break
        Y_new, _ = kleinman_step(A, B, Q, R, K)
        _, rel_new = are_residual(A, B, Q, R, Y_new)
        if not rel_new < rel:
            break
        Y, rel = Y_new, rel_new
        steps += 1
    res, rel = are_residual(A, B, Q, R, Y)
    K = np.linalg.solve(R, B.T @ Y)
    poles = np.linalg.eigvals(A - B @ K)
    if rel > ACCEPT_RTOL:
        raise SolverError(f"the ARE solution does not verify: relative residual {rel:.3g} > "
                          f"{ACCEPT_RTOL:g}; the problem is badly scaled", parameter=name)
    if np.max(poles.real) >= 0:
        raise SolverError("the ARE solution is not stabilising: A − BK has an eigenvalue "
                          f"with real part {np.max(poles.real):.3g} >= 0", parameter=name)
    xerr, method = float("nan"), ""
    if crosscheck:
        _, K2, _ = _hamiltonian_are(A[None], B[None], Q[None], R[None])
        xerr = float(np.linalg.norm(K2[0] - K) / max(np.linalg.norm(K), 1e-300))
        method = CROSSCHECK_METHOD
    return AreSolution(freeze(Y), freeze(K), res, rel, poles, steps, xerr, method)


# The batched Kronecker form of the Lyapunov equations takes (m²)² doubles per problem:
# 0.3 MB at m = 14, 972 GiB at m = 601 (a 300-DOF axis set).
KRONECKER_MAX_M = 14

# The second ARE algorithm of every cross-check (named in the JSON and the report).
CROSSCHECK_METHOD = ("Hamiltonian stable invariant subspace (eigenvectors) + 2 Newton–Kleinman "
                     "steps")


def _hamiltonian_are(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ARE (11) for a stack (P, m, m) by a method independent of scipy's: (Y, K, rel).

    Stable invariant subspace of the Hamiltonian [[A, −BR⁻¹Bᵀ], [−Q, −Aᵀ]] by batched
    eigenvectors, Y = U₂U₁⁻¹, then two batched Newton–Kleinman steps (Lyapunov equations by
    their Kronecker form, m² x m²; above :data:`KRONECKER_MAX_M` states, whose m⁴ memory would
    not fit, one by one by Bartels–Stewart). No fallback: a poor result shows as a poor
    residual.
    """
    P, m, _ = A.shape
    Rinv_Bt = np.linalg.solve(R, np.swapaxes(B, 1, 2))
    G = B @ Rinv_Bt
    H = np.block([[A, -G], [-Q, -np.swapaxes(A, 1, 2)]])
    lam, vec = np.linalg.eig(H)
    order = np.argsort(lam.real, axis=1)[:, :m]
    U = np.take_along_axis(vec, order[:, None, :], axis=2)
    Y = np.real(U[:, m:, :] @ np.linalg.inv(U[:, :m, :]))
    Y = 0.5 * (Y + np.swapaxes(Y, 1, 2))
    eye = np.eye(m)
    for _ in range(2):  # Newton–Kleinman refinement, batched
        K = Rinv_Bt @ Y
        Ac = A - B @ K
        AcT = np.swapaxes(Ac, 1, 2)
        rhs = -(Q + np.swapaxes(K, 1, 2) @ R @ K)
        if m <= KRONECKER_MAX_M:
            L = np.einsum("ij,pkl->pikjl", eye, AcT).reshape(P, m * m, m * m) + \
                np.einsum("pij,kl->pikjl", AcT, eye).reshape(P, m * m, m * m)
            Y = np.linalg.solve(L, rhs.reshape(P, m * m, 1)).reshape(P, m, m)
        else:
            Y = np.stack([sla.solve_continuous_lyapunov(AcT[i], rhs[i]) for i in range(P)])
        Y = 0.5 * (Y + np.swapaxes(Y, 1, 2))
    K = Rinv_Bt @ Y
    res = Y @ A + np.swapaxes(A, 1, 2) @ Y + Q - Y @ G @ Y
    scale = (np.linalg.norm(Q, axis=(1, 2)) + 2 * np.linalg.norm(A, axis=(1, 2))
             * np.linalg.norm(Y, axis=(1, 2)) + np.linalg.norm(Y, axis=(1, 2)) ** 2
             * np.linalg.norm(G, axis=(1, 2)))
    return Y, K, np.linalg.norm(res, axis=(1, 2)) / scale


def solve_are_batch(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ARE (11) for a stack of problems (P, m, m): (Y, K, relative residual).

    :func:`_hamiltonian_are` for all of them at once. Any problem whose relative residual
    stays above :data:`REFINE_RTOL`, or whose closed loop is not Hurwitz, is solved again by
    :func:`solve_are`; so every returned solution is verified.
    """
    A, B, Q, R = (np.asarray(x, dtype=float) for x in (A, B, Q, R))
    Y, K, rel = _hamiltonian_are(A, B, Q, R)
    hurwitz = np.linalg.eigvals(A - B @ K).real.max(axis=1) < 0
    for i in np.nonzero((rel > REFINE_RTOL) | ~hurwitz | ~np.isfinite(rel))[0]:
        sol = solve_are(A[i], B[i], Q[i], R[i], crosscheck=False)
        Y[i], K[i], rel[i] = sol.Y, sol.K, sol.relative_residual
    return Y, K, rel


def target_from_gain(K, *, virtual_inertia, V) -> TargetImpedance:
    """The target impedance (27) of a stage-1 gain K = [K1, K2, K3] (any K, LQR or ADP).

    C_d = −K1, K_d = −K2, K'_d = K3 (VᵀV)⁻¹Vᵀ.

    Parameters
    ----------
    K : the stage-1 gain [K1, K2, K3], n x (2n + p).
    virtual_inertia : H_d of (18).
    V : V of the reference generator (21), n x p.

    Returns
    -------
    TargetImpedance
        H_d, C_d = −K1, K_d = −K2, K'_d = K3 (VᵀV)⁻¹Vᵀ and K3.

    Examples
    --------
    >>> from hiac_design import target_from_gain
    >>> t = target_from_gain([[-4.0, -150.0, 30.0]], virtual_inertia=1.0, V=[[0.5]])
    >>> float(t.damping[0, 0]), float(t.stiffness[0, 0]), float(t.reference_stiffness[0, 0])
    (4.0, 150.0, 60.0)
    """
    Hd = as_matrix(virtual_inertia, name="virtual_inertia", definite="pd")
    n = Hd.shape[0]
    V = as_matrix(V, name="V", shape=(n, None))
    p = V.shape[1]
    K = as_matrix(K, name="K", shape=(n, 2 * n + p))
    Cd, Kd, Kd_ref = impedance_of_gain(K, V=V)
    return TargetImpedance(Hd, freeze(Cd), freeze(Kd), freeze(Kd_ref), freeze(K[:, 2 * n:]))


def impedance_of_gain(K, *, V) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C_d, K_d, K'_d) of (27) for a gain K = [K1, K2, K3]: the one map from a gain to its
    target, for one gain (n x (2n + p)) or a stack of them (…, n, 2n + p), unchecked.

    C_d = −K1, K_d = −K2, K'_d = K3 (VᵀV)⁻¹Vᵀ (V n x p, VᵀV invertible).
    """
    V = np.asarray(V, dtype=float)
    K = np.asarray(K, dtype=float)
    n = V.shape[0]
    return -K[..., :n], -K[..., n:2 * n], K[..., 2 * n:] @ np.linalg.solve(V.T @ V, V.T)


def gain_of_target(target, *, V) -> np.ndarray:
    """K = [−C_d, −K_d, K'_d V] of a target (27): the inverse of :func:`impedance_of_gain`
    (K'_d V = K3 (VᵀV)⁻¹VᵀV = K3)."""
    return np.hstack([-np.asarray(target.damping), -np.asarray(target.stiffness),
                      np.asarray(target.reference_stiffness) @ np.asarray(V, dtype=float)])


def lqr_target(environment: Environment, adaptation: Adaptation, *,
               crosscheck: bool = True) -> LqrResult:
    """The LQR-optimal target impedance (27) for a known environment.

    Solves (11)–(12) on the stage-1 model (22), (24) and maps K to (27).

    Parameters
    ----------
    environment : the known environment (6).
    adaptation : the weights Q1, Q2, R (23), H_d (18) and the reference generator U, V (21).
    crosscheck : compare the ARE's gain with a second, independent algorithm.

    Returns
    -------
    LqrResult
        The stage-1 model, the verified ARE solution and the target impedance (27).

    Raises
    ------
    ParameterError
        ``adaptation.U`` is not Hurwitz: z of (21) is not controllable by F_ev, so (A, B) is
        stabilisable only if ż = Uz is stable.
    SolverError
        The ARE has no verified stabilising solution.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import lqr_target
    >>> res = lqr_target(cfg.environment, cfg.adaptation)
    >>> print(np.round(res.target.stiffness, 2), res.are.relative_residual < 1e-12)
    [[79.13]] True
    """
    eig_u = np.linalg.eigvals(adaptation.U)
    if np.max(eig_u.real) >= 0:
        raise ParameterError(
            "must be Hurwitz for the LQR: the reference state z of (21) is not controllable "
            f"by F_ev, so ż = Uz must decay (max Re λ(U) = {np.max(eig_u.real):.3g}); "
            "choose U with eigenvalues in the open left half-plane", parameter="adaptation.U")
    m2 = 2 * (2 * environment.n + adaptation.p)  # the Hamiltonian's order
    # complex eigenvectors and a few copies; LAPACK's dense eig costs about 25 (2m)³ flops
    check_work(nbytes=6 * 16.0 * m2 ** 2, seconds=25.0 * m2 ** 3 / 1e9 * (1 + crosscheck),
               what=f"the stage-1 ARE of a {environment.n}-DOF configuration",
               parameter="environment.inertia")
    model = stage1_model(environment, adaptation)
    are = solve_are(model.A, model.B, model.Q, model.R, crosscheck=crosscheck, name="stage1")
    target = target_from_gain(are.K, virtual_inertia=adaptation.virtual_inertia,
                              V=adaptation.required("V"))
    return LqrResult(model, are, target)
