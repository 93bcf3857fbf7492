"""The stage-1 model (20)–(24): the robot against the virtual environment of (19).

With ξ = [ẋ, x, z] (m = 2n + p) and input F_ev (18),

.. math::

    A = \\begin{bmatrix} -H_t^{-1}C_m & -H_t^{-1}G_m & 0 \\\\ I_n & 0 & 0 \\\\ 0 & 0 & U
        \\end{bmatrix},\\quad
    B = \\begin{bmatrix} -H_t^{-1} \\\\ 0 \\\\ 0 \\end{bmatrix},\\quad
    Q = \\begin{bmatrix} Q_1 & 0 & 0 \\\\ 0 & Q_2 & -Q_2V \\\\ 0 & -V^TQ_2 & V^TQ_2V
        \\end{bmatrix}

(22), (24), with H_t = H_m + H_d (19).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import freeze
from ..exceptions import ParameterError, ShapeError
from ..params import Adaptation, Environment

__all__ = []


@dataclass(frozen=True, eq=False)
class Stage1Model:
    """A, B, Q, R of (22)–(24) with the dimensions n (DOF) and p (reference state).

    Attributes
    ----------
    A : A of (22), m x m with m = 2n + p.
    B : B of (22), m x n.
    Q : Q of (24), m x m.
    R : R of (23), n x n.
    n : degrees of freedom.
    p : dimension of the reference state z (21).
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    n: int
    p: int

    @property
    def m(self) -> int:
        return 2 * self.n + self.p

    def statespace(self):
        """The model as a :class:`control.StateSpace` with output ξ (interop)."""
        import control

        return control.ss(self.A, self.B, np.eye(self.m), np.zeros((self.m, self.n)))


def stage1_model(environment: Environment, adaptation: Adaptation) -> Stage1Model:
    """Build A, B (22) and Q (24) for any n and p.

    Parameters
    ----------
    environment : Environment
        H_m, C_m, G_m of (6).
    adaptation : Adaptation
        H_d (18), Q1, Q2, R (23), U, V (21).

    Returns
    -------
    Stage1Model
        A (m x m), B (m x n), Q (m x m) and R with m = 2n + p.

    Raises
    ------
    ShapeError
        The two disagree on n.
    ParameterError
        H_t = H_m + H_d is singular.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import stage1_model
    >>> model = stage1_model(cfg.environment, cfg.adaptation)
    >>> model.A.shape, model.B.shape
    ((3, 3), (3, 1))
    """
    n, p = environment.n, adaptation.p
    if adaptation.n != n:
        raise ShapeError(f"is {adaptation.n}-DOF but the environment is {n}-DOF",
                         parameter="adaptation.virtual_inertia")
    Ht = environment.inertia + adaptation.virtual_inertia
    try:
        Ht_inv = np.linalg.inv(Ht)
    except np.linalg.LinAlgError as exc:
        raise ParameterError("H_t = H_m + H_d is singular; increase the virtual inertia",
                             parameter="adaptation.virtual_inertia") from exc
    m = 2 * n + p
    A = np.zeros((m, m))
    A[:n, :n] = -Ht_inv @ environment.damping
    A[:n, n:2 * n] = -Ht_inv @ environment.stiffness
    A[n:2 * n, :n] = np.eye(n)
    A[2 * n:, 2 * n:] = adaptation.U
    B = np.zeros((m, n))
    B[:n, :] = -Ht_inv
    Q2, V = adaptation.Q2, adaptation.required("V")
    Q = np.zeros((m, m))
    Q[:n, :n] = adaptation.Q1
    Q[n:2 * n, n:2 * n] = Q2
    Q[n:2 * n, 2 * n:] = -Q2 @ V
    Q[2 * n:, n:2 * n] = -V.T @ Q2
    with np.errstate(over="ignore", invalid="ignore"):
        Q[2 * n:, 2 * n:] = V.T @ Q2 @ V
    if not np.isfinite(Q).all():
        raise ParameterError("with adaptation.Q2 makes VᵀQ2V of (24) overflow; give the "
                             "reference generator in SI units", parameter="adaptation.V")
    return Stage1Model(freeze(A), freeze(B), freeze(Q), adaptation.R, n, p)
