"""Symbolic derivations: each test ends in an exact identity (simplify(...) == 0 or
structural equality). The numeric builders are then checked against the lambdified
symbolic forms on random values (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hiac_design import Adaptation, Environment, InnerLoop, Target, stage1_model
from hiac_design import symbolic as sy
from hiac_design.stage2.switched import switched_system

from .conftest import spd


def _zero(M) -> bool:
    return sp.simplify(sp.Matrix(M)) == sp.zeros(*sp.Matrix(M).shape)


@pytest.mark.parametrize("n", [1, 2])
def test_symbolic_stage1_equals_printed_22_24(n):
    """n = 2 with full (non-commuting) symbolic matrices."""
    A, B, Q = sy.derive_stage1(n, 1)
    A2, B2, Q2 = sy.printed_stage1(n, 1)
    assert _zero(A - A2)
    assert _zero(B - B2)
    assert _zero(Q - Q2)


def test_symbolic_error_system_is_autonomous_1dof():
    _, _, leftover = sy.derive_switched(1)
    assert _zero(leftover)


def test_symbolic_switched_1dof_equals_printed_49_50():
    A_i, A_a, _ = sy.derive_switched(1)
    P_i, P_a, _, _ = sy.printed_switched(1)
    assert _zero(A_i - P_i)
    assert _zero(A_a - P_a)


def test_symbolic_switched_2dof_equals_printed_49_50():
    """n = 2 with full (non-commuting) symbolic matrices."""
    A_i, A_a, leftover = sy.derive_switched(2)
    P_i, P_a, _, _ = sy.printed_switched(2)
    assert _zero(leftover)
    assert _zero(A_i - P_i)
    assert _zero(A_a - P_a)


def test_symbolic_61_from_the_are():
    residual, inverse = sy.prove_61()
    assert sp.simplify(residual) == 0
    assert sp.simplify(inverse) == 0


def test_symbolic_F2_matrix_form_2dof():
    assert _zero(sy.prove_F2_matrix_form(2))


def test_symbolic_F3_block_triangular_1dof_and_2dof():
    for n in (1, 2):
        for name, block in sy.prove_F3(n).items():
            assert _zero(block), name


def test_symbolic_F3_characteristic_polynomials():
    for r in sy.charpoly_identity(1):
        assert sp.simplify(r) == 0


def test_symbolic_routh_hurwitz_conditions():
    """Second-order polynomials with positive leading coefficient are Hurwitz iff all
    coefficients are positive: H_t > 0, C_d + C_m > 0, K_d + G_m > 0, L_p > 0, L_v > 0."""
    rh = sy.routh_hurwitz_1dof()
    s = rh["s"]
    ss = sy.switched_symbols(1)
    p1 = sp.Poly(rh["A_i1"], s)
    p2 = sp.Poly(rh["A_i2"], s)
    assert p1.all_coeffs() == [ss.Hd[0] + ss.Hm[0], ss.Cd[0] + ss.Cm[0], ss.Gm[0] + ss.Kd[0]]
    assert p2.all_coeffs() == [1, ss.Lv[0], ss.Lp[0]]


def test_symbolic_F4_zoh_boundary():
    f4 = sy.prove_F4()
    assert f4["det − formula"] == 0
    assert f4["det at paper gains − 1"] == 0
    # Jury: |a0| < 1 fails with equality at the paper's gains: on the boundary.
    assert f4["jury |a0| at paper gains"] == 1


# --- numeric builders against the lambdified symbolic forms ---------------------------------

def _assign(sym: sp.Matrix, val: np.ndarray) -> dict:
    val = np.atleast_2d(val)
    return {sym[i, j]: float(val[i, j]) for i in range(sym.rows) for j in range(sym.cols)
            if isinstance(sym[i, j], sp.Symbol)}


@settings(max_examples=15)
@given(st.integers(1, 2), st.integers(0, 2**32 - 1))
def test_symbolic_lambdified_matches_numeric_stage1(n, seed):
    rng = np.random.default_rng(seed)
    Hm, Hd = spd(rng, n, low=0.05, high=1.0), spd(rng, n, low=0.5, high=2.0)
    Cm, Gm = rng.standard_normal((n, n)), spd(rng, n, low=1.0, high=100.0)
    Q1, Q2 = spd(rng, n, low=0.1, high=5.0), spd(rng, n, low=1.0, high=100.0)
    U, V = np.array([[-rng.uniform(0.1, 2)]]), rng.standard_normal((n, 1)) + 1.0
    model = stage1_model(Environment(Hm, Cm, Gm),
                         Adaptation(virtual_inertia=Hd, Q1=Q1, Q2=Q2, R=np.eye(n), U=U, V=V))
    A, B, Q = sy.derive_stage1(n, 1)
    vals = {}
    for name, v in (("H_m", Hm), ("H_d", Hd), ("C_m", Cm), ("G_m", Gm), ("Q_1", Q1),
                    ("Q_2", Q2), ("U", U)):
        vals.update(_assign(sy._mat(name, n if name != "U" else 1), v))
    vals.update(_assign(sy._mat("V", n, 1), V))
    for sym, num in ((A, model.A), (B, model.B), (Q, model.Q)):
        f = sp.lambdify(list(vals), sym, "numpy")
        np.testing.assert_allclose(np.array(f(*vals.values()), dtype=float), num,
                                   rtol=1e-12, atol=1e-12)


@settings(max_examples=15)
@given(st.integers(1, 2), st.integers(0, 2**32 - 1))
def test_symbolic_lambdified_matches_numeric_switched(n, seed):
    rng = np.random.default_rng(seed)
    mats = {"H_d": spd(rng, n, low=0.5, high=2.0), "C_d": spd(rng, n, low=1.0, high=10.0),
            "K_d": spd(rng, n, low=1.0, high=100.0), "H_m": spd(rng, n, low=0.0, high=0.5),
            "C_m": rng.standard_normal((n, n)), "G_m": spd(rng, n, low=1.0, high=1000.0),
            "L_p": spd(rng, n, low=10.0, high=1e6), "L_v": spd(rng, n, low=1.0, high=500.0)}
    s = switched_system(Target(mats["H_d"], mats["C_d"], mats["K_d"], np.eye(n)),
                        Environment(mats["H_m"], mats["C_m"], mats["G_m"]),
                        InnerLoop(mats["L_p"], mats["L_v"]))
    A_i, A_a, _ = sy.derive_switched(n)
    vals = {}
    for name, v in mats.items():
        vals.update(_assign(sy._mat(name, n), v))
    for sym, num in ((A_i, s.A_i), (A_a, s.A_a)):
        f = sp.lambdify(list(vals), sym, "numpy")
        got = np.array(f(*vals.values()), dtype=float)
        np.testing.assert_allclose(got, num, rtol=1e-9, atol=1e-9 * np.abs(num).max())


@pytest.mark.parametrize("n", [1, 2])
def test_numeric_w_transform_is_the_symbolic_one(n):
    """The one numeric copy of the F3 transform (used by the sweeps and the certificates)
    equals the symbolic one the proofs use."""
    from hiac_design.stage2.switched import w_transform

    np.testing.assert_array_equal(np.array(sy.similarity_w(n), dtype=float), w_transform(n))
