"""The stiffness formula (61) and its matrix form (FINDINGS F2).

The (x, x) block of the ARE (11) with (12) and (22) gives, for any n, with K_d = −K2,

    (R K_d)ᵀ G_m + G_mᵀ (R K_d) = Q2 − K_dᵀ R K_d,

which involves neither H_t, C_m, U nor V. For a symmetric G_m it is a Lyapunov equation for
G_m; for n = 1 it is (61), k_e = −½ (k_d* − Q2 / (R k_d*)), whose positive inverse is
k_d* = −k_e + sqrt(k_e² + Q2/R).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from .._validate import as_matrix, as_scalar
from ..exceptions import NotApplicableError

__all__ = []


def environment_stiffness(desired: float, *, Q2: float, R: float) -> float:
    """k_e from the LQR desired stiffness k_d* by (61): k_e = −½ (k_d* − Q2 / (R k_d*)).

    Parameters
    ----------
    desired : the LQR desired stiffness k_d* (N/m), > 0.
    Q2 : the weight Q2 of (23), > 0.
    R : the weight R of (23), > 0.

    Returns
    -------
    float
        The environment stiffness k_e (N/m) whose LQR target has that k_d*.

    Raises
    ------
    NotApplicableError
        k_d* <= 0: (61) divides by k_d*, and the LQR k_d* of (22) is always > 0 when Q2 > 0.

    Examples
    --------
    >>> from hiac_design import environment_stiffness
    >>> print(f"{environment_stiffness(154.36, Q2=30000.0, R=1.0):.3f}")
    19.995
    """
    kd = as_scalar(desired, name="desired_stiffness")
    Q2 = as_scalar(Q2, name="Q2", low=0.0, low_open=True)
    R = as_scalar(R, name="R", low=0.0, low_open=True)
    if kd <= 0:
        raise NotApplicableError(
            f"(61) needs k_d* > 0 (an LQR desired stiffness is positive when Q2 > 0); "
            f"got {kd:g}", parameter="desired_stiffness")
    return -0.5 * (kd - Q2 / (R * kd))


def desired_stiffness(environment: float, *, Q2: float, R: float) -> float:
    """The inverse of (61): k_d* = −k_e + sqrt(k_e² + Q2/R), the positive root.

    Written as (Q2/R) / (k_e + sqrt(k_e² + Q2/R)) for k_e > 0 to avoid cancellation.

    Parameters
    ----------
    environment : the environment stiffness k_e (N/m).
    Q2 : the weight Q2 of (23), > 0.
    R : the weight R of (23), > 0.

    Returns
    -------
    float
        The LQR desired stiffness k_d* (N/m), > 0.

    Examples
    --------
    >>> from hiac_design import desired_stiffness, environment_stiffness
    >>> kd = desired_stiffness(20.0, Q2=30000.0, R=1.0)
    >>> print(f"{kd:.4f}")
    154.3560
    >>> print(f"{environment_stiffness(kd, Q2=30000.0, R=1.0):.6f}")
    20.000000
    """
    ke = as_scalar(environment, name="environment_stiffness")
    Q2 = as_scalar(Q2, name="Q2", low=0.0, low_open=True)
    R = as_scalar(R, name="R", low=0.0, low_open=True)
    c = Q2 / R
    root = math.hypot(ke, math.sqrt(c))
    return c / (ke + root) if ke > 0 else root - ke


def environment_stiffness_matrix(desired, *, Q2, R) -> np.ndarray:
    """G_m from the LQR desired stiffness K_d by the matrix form of (61) (FINDINGS F2).

    Solves (R K_d)ᵀ G + G (R K_d) = Q2 − K_dᵀ R K_d for symmetric G.

    Parameters
    ----------
    desired : the desired stiffness matrix K_d, n x n.
    Q2 : the weight Q2 of (23), n x n symmetric.
    R : the weight R of (23), n x n positive definite.

    Returns
    -------
    numpy.ndarray
        The symmetric G_m, n x n.

    Raises
    ------
    NotApplicableError
        The equation has no unique solution: two eigenvalues of R K_d sum to zero.

    Examples
    --------
    >>> from hiac_design import desired_stiffness, environment_stiffness_matrix
    >>> kd = desired_stiffness(20.0, Q2=30000.0, R=1.0)
    >>> print(np.round(environment_stiffness_matrix(kd * np.eye(2), Q2=30000.0 * np.eye(2),
    ...     R=np.eye(2)), 6))
    [[20.  0.]
     [ 0. 20.]]
    """
    Kd = as_matrix(desired, name="desired_stiffness", square=True)
    n = Kd.shape[0]
    Q2 = as_matrix(Q2, name="Q2", shape=(n, n), symmetric=True)
    R = as_matrix(R, name="R", shape=(n, n), definite="pd")
    M = R @ Kd
    lam = np.linalg.eigvals(M)
    gap = np.min(np.abs(lam[:, None] + lam[None, :]))
    if gap <= 1e-12 * max(1.0, float(np.max(np.abs(lam)))):
        raise NotApplicableError(
            "the matrix form of (61) has no unique solution: R K_d has eigenvalues λ_i, λ_j "
            "with λ_i + λ_j = 0; an LQR K_d has R K_d with eigenvalues of positive real part",
            parameter="desired_stiffness")
    G = sla.solve_continuous_lyapunov(M.T, Q2 - Kd.T @ R @ Kd)
    return 0.5 * (G + G.T)
