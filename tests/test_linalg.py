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
