"""The stiffness formula (61), its inverse and its matrix form (FINDINGS F2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hiac_design import (
    NotApplicableError,
    desired_stiffness,
    environment_stiffness,
    environment_stiffness_matrix,
    lqr_target,
)

from .conftest import PAPER_STIFFNESS, coupled_systems


@pytest.mark.parametrize("ke", sorted(PAPER_STIFFNESS.values()))
def test_61_recovers_paper_environments_from_lqr(cfg, ke):
    """k_e from the LQR k_d* by (61) equals the environment the ARE was solved for."""
    res = lqr_target(cfg.environment.with_stiffness(ke), cfg.adaptation)
    kd = float(res.target.stiffness[0, 0])
    assert environment_stiffness(kd, Q2=30000.0, R=1.0) == pytest.approx(ke, rel=1e-10)
    assert desired_stiffness(ke, Q2=30000.0, R=1.0) == pytest.approx(kd, rel=1e-10)


@given(st.floats(0.0, 1e5), st.floats(1e-3, 1e6), st.floats(1e-4, 1e3))
def test_61_and_inverse_round_trip(ke, Q2, R):
    kd = desired_stiffness(ke, Q2=Q2, R=R)
    assert kd > 0
    assert environment_stiffness(kd, Q2=Q2, R=R) == pytest.approx(ke, rel=1e-9, abs=1e-9 * kd)


@given(st.floats(1e-2, 1e4), st.floats(1e-3, 1e6), st.floats(1e-4, 1e3))
def test_inverse_is_the_positive_root(kd, Q2, R):
    """k_d* solves R k² + 2 R k_e k − Q2 = 0 and is the positive root."""
    ke = environment_stiffness(kd, Q2=Q2, R=R)  # negative for k_d* > sqrt(Q2/R)
    k = desired_stiffness(ke, Q2=Q2, R=R)
    assert R * k**2 + 2 * R * ke * k - Q2 == pytest.approx(0.0, abs=1e-9 * (Q2 + R * k**2))
    assert k == pytest.approx(kd, rel=1e-9)


@given(coupled_systems())
def test_matrix_form_recovers_Gm(system):
    """F2: (R K_d)ᵀ G_m + G_m (R K_d) = Q2 − K_dᵀ R K_d with the LQR K_d recovers G_m."""
    env, ad = system
    res = lqr_target(env, ad)
    G = environment_stiffness_matrix(res.target.stiffness, Q2=ad.Q2, R=ad.R)
    assert np.linalg.norm(G - env.stiffness) <= 1e-8 * np.linalg.norm(env.stiffness)


def test_61_refuses_nonpositive_desired_stiffness():
    with pytest.raises(NotApplicableError, match="desired_stiffness"):
        environment_stiffness(0.0, Q2=1.0, R=1.0)
    with pytest.raises(NotApplicableError, match="desired_stiffness"):
        environment_stiffness(-3.0, Q2=1.0, R=1.0)


def test_matrix_form_refuses_singular_sylvester():
    """K_d with eigenvalues ±1 makes the Lyapunov operator singular: no unique G_m."""
    with pytest.raises(NotApplicableError, match="no unique solution"):
        environment_stiffness_matrix(np.diag([1.0, -1.0]), Q2=np.eye(2), R=np.eye(2))
