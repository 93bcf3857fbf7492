"""Batched kernels against their scipy references."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from hypothesis import given
from hypothesis import strategies as st

from hiac_design._linalg import expm_batch
from hiac_design.stage1.lqr import solve_are, solve_are_batch

from .conftest import coupled_systems


@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.floats(1e-3, 5.0))
def test_expm_batch_matches_scipy(seed, n, scale):
    """On the norms the sample maps produce (‖M t_s‖ of order 1), to rounding."""
    M = np.random.default_rng(seed).standard_normal((7, n, n)) * scale / np.sqrt(n)
    ref = sla.expm(M)
    got = expm_batch(M)
    for g, r in zip(got, ref, strict=True):
        assert np.max(np.abs(g - r)) <= 1e-12 * np.max(np.abs(r))


@given(st.integers(0, 2**32 - 1), st.integers(1, 5), st.lists(st.floats(1e-3, 50.0),
                                                                 min_size=2, max_size=6))
def test_expm_batch_of_a_stack_is_each_matrix_alone(seed, n, scales):
    """Each matrix is scaled by its own norm: e^M of a matrix is the same bits in any stack
    (a map cut into chunks on a cluster joins to the whole map), and within rounding of
    scipy's at norms far apart in one stack."""
    rng = np.random.default_rng(seed)
    M = np.stack([rng.standard_normal((n, n)) * s / np.sqrt(n) for s in scales])
    whole = expm_batch(M)
    for i in range(len(scales)):
        assert np.array_equal(expm_batch(M[i:i + 1])[0], whole[i])
        ref = sla.expm(M[i])
        assert np.max(np.abs(whole[i] - ref)) <= 1e-11 * max(1.0, np.max(np.abs(ref))) \
            * (1 + np.linalg.norm(M[i], 1))


@given(st.lists(coupled_systems(n_max=2), min_size=1, max_size=4))
def test_solve_are_batch_matches_solve_are(systems):
    from hiac_design import stage1_model

    by_shape: dict = {}
    for env, ad in systems:
        m = stage1_model(env, ad)
        by_shape.setdefault(m.A.shape + m.B.shape, []).append(m)
    for models in by_shape.values():
        stack = [np.stack([getattr(mo, f) for mo in models]) for f in "ABQR"]
        _Y, K, rel = solve_are_batch(*stack)
        for i, mo in enumerate(models):
            ref = solve_are(mo.A, mo.B, mo.Q, mo.R, crosscheck=False)
            assert np.linalg.norm(K[i] - ref.K) <= 1e-8 * np.linalg.norm(ref.K)
            assert rel[i] <= 1e-10


def _tracking_like(n: int) -> np.ndarray:
    """An integer involution like the tracking transform: rows 2 = x0 − x2, n−1 = x1 − x_{n−1}."""
    T = np.eye(n)
    T[2, 0], T[2, 2] = 1.0, -1.0
    T[n - 1, 1], T[n - 1, n - 1] = 1.0, -1.0
    return T


@given(st.integers(0, 2**32 - 1))
def test_similarity_unimodular_is_correctly_rounded(seed):
    """Against exact rational arithmetic: every entry within one ulp of the exact T G T⁻¹,
    also where the coordinate change cancels (rows and columns nearly equal)."""
    from fractions import Fraction

    from hiac_design._linalg import similarity_unimodular

    rng = np.random.default_rng(seed)
    n = 6
    G = rng.standard_normal((2, n, n)) * 10.0 ** rng.uniform(-3, 3, (2, n, n))
    G[:, 2] = G[:, 0] * (1 + 1e-9 * rng.standard_normal(n))  # x − x2 cancels in T G
    G[:, :, 2] = -G[:, :, 0] + 1e-7 * rng.standard_normal((2, n))  # and in (T G) T⁻¹
    T = _tracking_like(n)
    Tinv = np.rint(np.linalg.inv(T))
    got = similarity_unimodular(G, T)
    for b in range(2):
        exact = [[float(sum(Fraction(T[i, k]) * Fraction(G[b, k, l]) * Fraction(Tinv[l, j])
                            for k in range(n) for l in range(n)))
                  for j in range(n)] for i in range(n)]
        exact = np.array(exact)
        assert np.all(np.abs(got[b] - exact) <= np.spacing(np.abs(exact)))


def test_similarity_unimodular_refuses_non_integer_inverse():
    from hiac_design._linalg import similarity_unimodular

    with np.testing.assert_raises(ValueError):
        similarity_unimodular(np.eye(3)[None], np.diag([1.0, 2.0, 1.0]))
