"""LQR-optimal target impedance (11), (12), (27): paper tables and property tests.

Independent references: the paper's Tables II and III (printed to two decimals), a
Newton–Kleinman iteration started from an independent stabilising gain, and the toolbox's own
cross-check (the Hamiltonian's stable subspace, a different algorithm from scipy's Schur
method). python-control's ``lqr`` is *not* independent without slycot (it calls scipy: F10).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from hiac_design import Adaptation, Environment, lqr_target, solve_are, stage1_model
from hiac_design.stage1.lqr import are_residual, kleinman_step

from .conftest import coupled_systems

# Table II of the paper, LQR column: F_e = ẍ + C_d ẋ + K_d x − (x0 coefficient) x0.
TABLE_II_LQR = {20.0: (17.48, 154.36, 48.95), 150.0: (12.27, 79.13, 38.13),
                1000.0: (4.90, 14.89, 8.84)}
# Table III of the paper, LQR column (soft and stiff objects of Section 5).
TABLE_III_LQR = {"soft": ((0.1, 2.0, 500.0), (46.62, 618.03, 529.70)),
                 "stiff": ((0.1, 5.0, 1500.0), (36.12, 302.78, 330.54))}


@pytest.mark.parametrize("ke", sorted(TABLE_II_LQR))
def test_table_ii_lqr_column(cfg, ke):
    """Table II (Section 4.1): C_d, K_d and the printed x0 coefficient, which is K3 (F1)."""
    res = lqr_target(cfg.environment.with_stiffness(ke), cfg.adaptation)
    Cd, Kd, x0_coef = TABLE_II_LQR[ke]
    t = res.target
    assert round(float(t.damping[0, 0]), 2) == Cd
    assert round(float(t.stiffness[0, 0]), 2) == Kd
    assert round(float(t.K3[0, 0]), 2) == x0_coef
    # (27) as written gives K3 / V, which the table does not print (F1).
    assert t.reference_stiffness[0, 0] == pytest.approx(t.K3[0, 0] / 0.3, rel=1e-14)
    assert round(float(t.reference_stiffness[0, 0]), 2) != x0_coef


@pytest.mark.parametrize("obj", sorted(TABLE_III_LQR))
def test_table_iii_lqr_column(obj):
    """Table III (Section 5): Q2 = 1000, R = 0.001, U = −0.3, V = 0.6, H_d = 1."""
    (Hm, Cm, Gm), (Cd, Kd, x0_coef) = TABLE_III_LQR[obj]
    ad = Adaptation(virtual_inertia=1.0, Q1=1.0, Q2=1000.0, R=0.001, U=-0.3, V=0.6)
    res = lqr_target(Environment(Hm, Cm, Gm), ad)
    assert round(float(res.target.damping[0, 0]), 2) == Cd
    assert round(float(res.target.stiffness[0, 0]), 2) == Kd
    assert round(float(res.target.K3[0, 0]), 2) == x0_coef


def _kleinman_from_scratch(env, ad, steps=60):
    """Model-based Kleinman iteration from a stabilising gain that owes nothing to the ARE.

    K0 = [C_m − c H_t, G_m − k H_t, 0] makes ẍ = −c ẋ − k x; z decays since U is Hurwitz.
    """
    model = stage1_model(env, ad)
    n, p = model.n, model.p
    Ht = env.inertia + ad.virtual_inertia
    K = np.hstack([env.damping - 20.0 * Ht, env.stiffness - 100.0 * Ht, np.zeros((n, p))])
    for _ in range(steps):
        Y, K_new = kleinman_step(model.A, model.B, model.Q, model.R, K)
        if np.linalg.norm(K_new - K) <= 1e-14 * np.linalg.norm(K_new):
            return Y, K_new
        K = K_new
    return Y, K


@given(coupled_systems())
def test_are_properties_random_coupled(system):
    env, ad = system
    res = lqr_target(env, ad)
    model = res.model
    # Residual small relative to ‖Q‖ (recomputed here, not read from the result).
    G = model.B @ np.linalg.solve(model.R, model.B.T)
    Y = res.Y
    resid = Y @ model.A + model.A.T @ Y + model.Q - Y @ G @ Y
    assert np.linalg.norm(resid) <= 1e-8 * np.linalg.norm(model.Q)
    # Y symmetric positive definite.
    # the solver symmetrises Y; what matters is that it had little to symmetrise: the
    # unsymmetrised Schur solution is symmetric to rounding
    import scipy.linalg as sla

    raw = sla.solve_continuous_are(model.A, model.B, model.Q, model.R)
    assert np.linalg.norm(raw - raw.T) <= 1e-9 * np.linalg.norm(raw)
    assert np.linalg.eigvalsh(Y).min() > 0
    # A − BK Hurwitz.
    assert np.linalg.eigvals(model.A - model.B @ res.K).real.max() < 0
    # Second implementation: Kleinman iteration from an independent stabilising gain.
    _Yk, Kk = _kleinman_from_scratch(env, ad)
    assert np.linalg.norm(Kk - res.K) <= 1e-7 * np.linalg.norm(res.K)
    # Third: the built-in cross-check, an independent algorithm.
    assert res.are.crosscheck_error <= 1e-8
    assert res.are.crosscheck_method.startswith("Hamiltonian")


def test_crosscheck_is_independent_on_a_badly_scaled_case():
    """F10: python-control's lqr agrees with scipy to exactly 0.0 (it is scipy's solver);
    the cross-check's second algorithm differs at rounding level, so its difference is
    non-zero and small, and the method is named."""
    import control

    # Badly scaled: weights over ten decades, a stiff environment, R small.
    env = Environment(0.1, 1.0, 1e4)
    ad = Adaptation(virtual_inertia=1.0, Q1=1.0, Q2=3e6, R=1e-4, U=-0.5, V=0.3)
    res = lqr_target(env, ad)
    m = res.model
    Kc, _, _ = control.lqr(m.A, m.B, m.Q, m.R)
    same_algorithm = float(np.linalg.norm(np.asarray(Kc) - res.K) / np.linalg.norm(res.K))
    assert same_algorithm == 0.0 or res.are.newton_steps > 0
    assert 0.0 < res.are.crosscheck_error < 1e-8
    assert "Hamiltonian" in res.are.crosscheck_method
    # and on the paper's default
    assert 0.0 < lqr_target(Environment(0.1, 1.0, 150.0), Adaptation(
        virtual_inertia=1.0, Q1=1.0, Q2=3e4, R=1.0, U=-0.5, V=0.3)).are.crosscheck_error < 1e-12


def test_statespace_interop(cfg):
    import control

    model = stage1_model(cfg.environment, cfg.adaptation)
    sys = model.statespace()
    assert isinstance(sys, control.StateSpace)
    np.testing.assert_array_equal(sys.A, model.A)
    K, _, _ = control.lqr(sys, model.Q, model.R)
    np.testing.assert_allclose(K, lqr_target(cfg.environment, cfg.adaptation).K, rtol=1e-9)


def test_newton_refinement_repairs_a_perturbed_solution(cfg):
    """Kleinman steps from a perturbed Y recover the ARE solution (the refinement path)."""
    model = stage1_model(cfg.environment, cfg.adaptation)
    exact = solve_are(model.A, model.B, model.Q, model.R)
    Y = exact.Y * (1 + 1e-4)
    _, rel0 = are_residual(model.A, model.B, model.Q, model.R, Y)
    K = np.linalg.solve(model.R, model.B.T @ Y)
    for _ in range(4):
        Y, K = kleinman_step(model.A, model.B, model.Q, model.R, K)
    _, rel = are_residual(model.A, model.B, model.Q, model.R, Y)
    assert rel < 1e-3 * rel0
    np.testing.assert_allclose(Y, exact.Y, rtol=1e-9)


def test_the_cross_check_of_a_large_problem_needs_no_kronecker_form(monkeypatch):
    """Above KRONECKER_MAX_M states the cross-check's Lyapunov steps are solved one by one by
    Bartels–Stewart (the m⁴ Kronecker form of a 300-DOF problem would need 972 GiB). On a
    small problem both forms give the same Y; on a 30-DOF one (m = 61) the cross-check
    agrees with scipy's Schur method."""
    from hiac_design.stage1 import lqr as lqr_mod

    rng = np.random.default_rng(3)
    m, n = 7, 3
    A = rng.standard_normal((2, m, m)) - 3 * np.eye(m)
    B = rng.standard_normal((2, m, n))
    Q = np.stack([np.eye(m)] * 2)
    R = np.stack([np.eye(n)] * 2)
    Yk, _, _ = lqr_mod._hamiltonian_are(A, B, Q, R)
    monkeypatch.setattr(lqr_mod, "KRONECKER_MAX_M", 0)
    Yb, _, rel = lqr_mod._hamiltonian_are(A, B, Q, R)
    np.testing.assert_allclose(Yb, Yk, rtol=1e-10, atol=1e-12)
    assert rel.max() < 1e-12
    monkeypatch.undo()

    n = 30
    d = np.linspace(1.0, 2.0, n)
    env = Environment(inertia=0.1 * np.eye(n), damping=np.diag(d),
                      stiffness=np.diag(100.0 * d))
    ad = Adaptation(virtual_inertia=np.eye(n), Q1=np.eye(n), Q2=3e4 * np.eye(n),
                    R=np.eye(n), U=[[-0.5]], V=0.3 * np.ones((n, 1)))
    res = lqr_target(env, ad)
    assert 2 * n + 1 > lqr_mod.KRONECKER_MAX_M
    assert res.are.crosscheck_error < 1e-9 and res.are.relative_residual < 1e-12


def test_a_stage1_problem_too_large_is_refused_naming_its_key(monkeypatch):
    """The one estimator (check_work) before the ARE: with its memory limit lowered below a
    30-DOF problem's need, exit before any allocation, naming environment.inertia."""
    from hiac_design import ParameterError, _validate

    n = 30
    env = Environment(inertia=0.1 * np.eye(n), damping=np.eye(n), stiffness=100 * np.eye(n))
    ad = Adaptation(virtual_inertia=np.eye(n), Q1=np.eye(n), Q2=np.eye(n), R=np.eye(n),
                    U=[[-0.5]], V=np.ones((n, 1)))
    monkeypatch.setattr(_validate, "MEMORY_LIMIT", 2**20)
    with pytest.raises(ParameterError, match=r"environment\.inertia.*GiB"):
        lqr_target(env, ad)
