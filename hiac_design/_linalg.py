"""Small batched linear-algebra kernels used on hot paths.

``scipy.linalg.expm`` accepts stacks but treats each matrix in a Python-level loop, which
dominates the duty-cycle map (hundreds of 3 x 3 and 5 x 5 exponentials). :func:`expm_batch`
is scaling and squaring with a degree-18 Taylor polynomial evaluated by Horner's rule on the
whole stack; after scaling to ‖M‖₁ <= 1/2 the truncation error is below 1e-22, so the result
agrees with scipy's Padé method to rounding (tested in ``tests/test_linalg.py``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["expm_batch"]

_TAYLOR_DEGREE = 18


def expm_batch(M: np.ndarray) -> np.ndarray:
    """e^M for a stack of square matrices (..., n, n)."""
    M = np.asarray(M, dtype=float)
    norm = float(np.max(np.abs(M).sum(axis=-2))) if M.size else 0.0
    s = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    X = M / 2.0**s
    eye = np.broadcast_to(np.eye(M.shape[-1]), M.shape)
    T = eye.copy()
    for k in range(_TAYLOR_DEGREE, 0, -1):
        T = eye + (X @ T) / k
    for _ in range(s):
        T = T @ T
    return T
