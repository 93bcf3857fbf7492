"""The semidefinite programs' plumbing for :mod:`hiac_design.stage2.certify`: a quiet solve
and the numpy checks every certificate is accepted by, outside the solver.

cvxpy is imported when a certificate is asked for, not with the package (it takes ~1 s).
"""

from __future__ import annotations

import contextlib
import warnings

import numpy as np
import scipy.linalg as sla

__all__ = []


def sym(expr):
    """Symmetrise an affine matrix expression (cvxpy wants PSD constraints symmetric)."""
    return 0.5 * (expr + expr.T)


def solve_quietly(prob, *, fallback: bool = True) -> None:
    """Clarabel, then (if ``fallback``) SCS; the solvers' accuracy warnings are irrelevant
    because every certificate is verified a posteriori."""
    import cvxpy as cp

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            if fallback:
                with contextlib.suppress(cp.error.SolverError):
                    prob.solve(solver=cp.SCS, eps=1e-9, max_iters=20_000)


def balancing(M: np.ndarray) -> np.ndarray:
    """The diagonal scaling that balances ``M`` (LAPACK's gebal, no permutation)."""
    with np.errstate(invalid="ignore"):  # scipy casts the permutation it does not compute
        return sla.matrix_balance(M, permute=False, separate=True)[1][0]


def min_eig(M: np.ndarray) -> float:
    """λ_min of the symmetric part of ``M``."""
    return float(np.linalg.eigvalsh(0.5 * (M + M.T)).min())
