"""Small batched linear-algebra kernels used on hot paths.

``scipy.linalg.expm`` accepts stacks but treats each matrix in a Python-level loop, which
dominates the duty-cycle map (hundreds of 3 x 3 and 5 x 5 exponentials). :func:`expm_batch`
is scaling and squaring with a degree-18 Taylor polynomial evaluated by Horner's rule on the
whole stack; after scaling to ‖M‖₁ <= 1/2 the truncation error is below 1e-22, so the result
agrees with scipy's Padé method to rounding (tested in ``tests/test_linalg.py``).

:func:`similarity_unimodular` changes coordinates by an integer matrix without rounding the
cancellations the change is made for (see the fast evaluator of the implementation model).
"""

from __future__ import annotations

import numpy as np

__all__ = ["exosystem_samples", "expm_batch", "similarity_unimodular"]

_TAYLOR_DEGREE = 18


def exosystem_samples(U, z0, step: float, samples: int) -> np.ndarray:
    """z(k·step) = e^{U k step} z0 for k < ``samples`` (samples, q): exact samples of ż = U z,
    by powers of the one-step map."""
    import scipy.linalg as sla

    U = np.asarray(U, dtype=float)
    E = sla.expm(U * step)
    Z = np.empty((int(samples), U.shape[0]))
    Z[0] = z0
    # by doubling: rows [k, 2k) are rows [0, k) through E^k (log2(samples) vector products
    # instead of one Python step per sample; E^k by repeated squaring, as the powers were)
    k, Ek = 1, E
    while k < Z.shape[0]:
        m = min(k, Z.shape[0] - k)
        Z[k:k + m] = Z[:m] @ Ek.T
        k, Ek = 2 * k, Ek @ Ek
    return Z


def expm_batch(M: np.ndarray) -> np.ndarray:
    """e^M for a stack of square matrices (..., n, n).

    Each matrix is scaled by its own power of two (its 1-norm to <= 0.5) and squared back as
    often: a matrix's e^M does not depend on the others in the stack, so a stack cut into
    parts (chunks on a cluster) gives the same bits.
    """
    M = np.asarray(M, dtype=float)
    if not M.size:
        return np.broadcast_to(np.eye(M.shape[-1]), M.shape).copy()
    norm = np.abs(M).sum(axis=-2).max(axis=-1)
    with np.errstate(divide="ignore"):
        s = np.where(norm > 0.5, np.ceil(np.log2(np.maximum(norm, 0.5) / 0.5)), 0.0)
    s = s.astype(int)
    X = M / np.ldexp(1.0, s)[..., None, None]
    eye = np.broadcast_to(np.eye(M.shape[-1]), M.shape)
    T = eye.copy()
    for k in range(_TAYLOR_DEGREE, 0, -1):
        T = eye + (X @ T) / k
    for i in range(int(s.max(initial=0))):
        more = s > i
        T = np.where(more[..., None, None], T @ T, T) if not more.all() else T @ T
    return T


def _two_sum(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """s, e with s = fl(a + b) and s + e = a + b exactly (Knuth's TwoSum)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def similarity_unimodular(G: np.ndarray, T: np.ndarray) -> np.ndarray:
    """T G T⁻¹ for a stack G (..., n, n) and an integer T with an integer inverse.

    A coordinate change such as x − x_d exists to remove a cancellation; computed naively in
    double precision it commits that cancellation once more (an entry L_p t_s on x and
    −L_p t_s on x_d summed with rounding). Here every row and column combination is summed
    in double-double (TwoSum) and rounded once, so each entry is the exact T G T⁻¹ of the
    given G to within a unit in its last place, whatever cancelled.
    """
    T = np.asarray(T, dtype=float)
    Tinv = np.rint(np.linalg.inv(T))
    n = T.shape[0]
    if np.any(np.rint(T) != T) or np.any(Tinv @ T != np.eye(n)):
        raise ValueError("T must be an integer matrix with an integer inverse")
    count_r, count_c = np.count_nonzero(T, axis=1), np.count_nonzero(Tinv, axis=0)
    # Rows of T G; a row of T with one nonzero (±1) is an exact copy.
    single = np.flatnonzero(count_r == 1)
    src = np.argmax(T[single] != 0, axis=1)
    hi, lo = np.empty_like(G), np.zeros_like(G)
    hi[..., single, :] = T[single, src][:, None] * G[..., src, :]
    for i in np.flatnonzero(count_r > 1):
        ks = np.flatnonzero(T[i])
        hi[..., i, :] = T[i, ks[0]] * G[..., ks[0], :]
        for k in ks[1:]:
            hi[..., i, :], err = _two_sum(hi[..., i, :], T[i, k] * G[..., k, :])
            lo[..., i, :] += err
    # Columns of (T G) T⁻¹, summing the high and the low parts.
    single = np.flatnonzero(count_c == 1)
    src = np.argmax(Tinv[:, single] != 0, axis=0)
    out_hi, out_lo = np.empty_like(G), np.empty_like(G)
    out_hi[..., single] = Tinv[src, single] * hi[..., src]
    out_lo[..., single] = Tinv[src, single] * lo[..., src]
    for j in np.flatnonzero(count_c > 1):
        ks = np.flatnonzero(Tinv[:, j])
        out_hi[..., j] = Tinv[ks[0], j] * hi[..., ks[0]]
        out_lo[..., j] = Tinv[ks[0], j] * lo[..., ks[0]]
        for k in ks[1:]:
            out_hi[..., j], err = _two_sum(out_hi[..., j], Tinv[k, j] * hi[..., k])
            out_lo[..., j] += err + Tinv[k, j] * lo[..., k]
    return out_hi + out_lo
