"""Symbolic derivations (sympy): the paper's matrices from its equations, and its formulas.

Nothing here types the block matrices of the paper in order to *use* them: A, B, Q (22),
(24) and A_i (49), A_a (50) are derived by elimination from the closed-loop equations, then
compared with the printed block forms, which are built separately (``printed_*``) only for
that comparison. Each ``prove_*`` function returns the residual expressions that must vanish
identically; the tests assert ``simplify(r) == 0`` for every one.

Results (stated in ``docs/theory.md``):

- (22), (24) follow from (19)–(21), (23) for n = 1 and n = 2 (full symbolic matrices).
- (49), (50) follow from (6), (27)–(34), (37), (38) for n = 1 and n = 2; the error system is
  autonomous (x_ref, ẋ_ref and x0 cancel).
- (61) is the (x, x) entry of the ARE (11) with (12), (22); its matrix form (FINDINGS F2) is
  (R K_d)ᵀ G_m + G_mᵀ (R K_d) = Q2 − K_dᵀ R K_d.
- F3: with w = e − e_d, T A T⁻¹ is block lower-triangular with diagonal blocks A_i2, A_i1 for
  both modes, so det(sI − A_i) = det(sI − A_a) = det(sI − A_i1)·det(sI − A_i2); for 1-DOF
  both modes are Hurwitz iff H_t > 0, C_d + C_m > 0, K_d + G_m > 0, L_p > 0, L_v > 0.
- F4: the zero-order-hold PD loop has det = 1 − r t_s L_v + r t_s² L_p / 2, which is exactly 1
  at L_p = 1e6, L_v = 500, t_s = 1 ms for every r = m̂/m.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

__all__ = [
    "SwitchedSymbols",
    "charpoly_identity",
    "derive_stage1",
    "derive_switched",
    "printed_stage1",
    "printed_switched",
    "prove_61",
    "prove_F2_matrix_form",
    "prove_F3",
    "prove_F4",
    "routh_hurwitz_1dof",
    "similarity_w",
    "switched_symbols",
    "theory_markdown",
]


def _mat(name: str, n: int, m: int | None = None, *, symmetric: bool = False) -> sp.Matrix:
    """An n x m matrix of independent symbols (n = 1: a plain symbol in a 1 x 1 matrix)."""
    m = n if m is None else m
    if n == 1 and m == 1:
        return sp.Matrix([[sp.Symbol(name, real=True)]])
    M = sp.Matrix(n, m, lambda i, j: sp.Symbol(f"{name}_{i + 1}{j + 1}", real=True))
    if symmetric:
        M = sp.Matrix(n, n, lambda i, j: M[min(i, j), max(i, j)])
    return M


def _vec(name: str, n: int) -> sp.Matrix:
    if n == 1:
        return sp.Matrix([sp.Symbol(name, real=True)])
    return sp.Matrix(n, 1, lambda i, _: sp.Symbol(f"{name}_{i + 1}", real=True))


# --- stage 1: (19)–(24) ---------------------------------------------------------------------


@cache
def derive_stage1(n: int = 1, p: int = 1) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """A, B, Q by differentiation of (19)–(21) and (23) with respect to ξ = [ẋ, x, z], F_ev."""
    Hm, Hd, Cm, Gm = _mat("H_m", n), _mat("H_d", n), _mat("C_m", n), _mat("G_m", n)
    Q1, Q2 = _mat("Q_1", n, symmetric=True), _mat("Q_2", n, symmetric=True)
    U, V = _mat("U", p), _mat("V", n, p)
    xd, x, z, Fev = _vec("xdot", n), _vec("x", n), _vec("z", p), _vec("F_ev", n)
    Ht = Hm + Hd
    # (19): H_t ẍ + C_m ẋ + G_m x = −F_ev, solved for ẍ; (21): ż = U z.
    xdd = Ht.LUsolve(-Cm * xd - Gm * x - Fev)
    xi = sp.Matrix.vstack(xd, x, z)
    rhs = sp.Matrix.vstack(xdd, xd, U * z)
    A = rhs.jacobian(xi)
    B = rhs.jacobian(Fev)
    # (23): integrand ẋᵀQ1ẋ + (x − x0)ᵀQ2(x − x0), x0 = V z; Q is half its Hessian in ξ.
    e0 = x - V * z
    integrand = (xd.T * Q1 * xd + e0.T * Q2 * e0)[0, 0]
    Q = sp.hessian(integrand, xi) / 2
    return A, B, Q


def printed_stage1(n: int = 1, p: int = 1) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """The block forms printed as (22) and (24), built only to compare with the derivation."""
    Hm, Hd, Cm, Gm = _mat("H_m", n), _mat("H_d", n), _mat("C_m", n), _mat("G_m", n)
    Q1, Q2 = _mat("Q_1", n, symmetric=True), _mat("Q_2", n, symmetric=True)
    U, V = _mat("U", p), _mat("V", n, p)
    Hinv = (Hm + Hd).inv()
    Z, I = sp.zeros(n, n), sp.eye(n)
    A = sp.BlockMatrix([[-Hinv * Cm, -Hinv * Gm, sp.zeros(n, p)],
                        [I, Z, sp.zeros(n, p)],
                        [sp.zeros(p, n), sp.zeros(p, n), U]]).as_explicit()
    B = sp.Matrix.vstack(-Hinv, Z, sp.zeros(p, n))
    Q = sp.BlockMatrix([[Q1, Z, sp.zeros(n, p)], [Z, Q2, -Q2 * V],
                        [sp.zeros(p, n), -V.T * Q2, V.T * Q2 * V]]).as_explicit()
    return A, B, Q


# --- stage 2: the switched error system (34)–(50) ---------------------------------------


@dataclass(frozen=True)
class SwitchedSymbols:
    n: int
    Hd: sp.Matrix
    Cd: sp.Matrix
    Kd: sp.Matrix
    Kdr: sp.Matrix
    Hm: sp.Matrix
    Cm: sp.Matrix
    Gm: sp.Matrix
    Lp: sp.Matrix
    Lv: sp.Matrix


def switched_symbols(n: int = 1) -> SwitchedSymbols:
    return SwitchedSymbols(n, _mat("H_d", n), _mat("C_d", n), _mat("K_d", n), _mat("Kp_d", n),
                           _mat("H_m", n), _mat("C_m", n), _mat("G_m", n), _mat("L_p", n),
                           _mat("L_v", n))


@cache
def derive_switched(n: int = 1) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """A_i and A_a by elimination, and the residual of the x_ref/x0 terms (must vanish).

    Impedance phase: (5) with (28) gives ẍ = v_ci (29); v_ci from (30) with F_e of (6);
    the desired trajectory follows (37). Admittance phase: (34) and the outer loop (31) with
    F_e of (6). Ideal trajectory: (38). Then e = x − x_ref, e_d = x_d − x_ref.
    """
    s = switched_symbols(n)
    x, xd, xdes, xdes_d = _vec("x", n), _vec("xdot", n), _vec("x_d", n), _vec("xdot_d", n)
    xr, xrd, x0 = _vec("x_ref", n), _vec("xdot_ref", n), _vec("x_0", n)
    Ht = s.Hd + s.Hm
    # (38): ideal trajectory
    xrdd = Ht.LUsolve(s.Kdr * x0 - (s.Cd + s.Cm) * xrd - (s.Kd + s.Gm) * xr)
    # impedance: ẍ = v_ci, H_d v_ci = F_e − C_d ẋ − K_d x + K'_d x0, F_e = −(H_m ẍ + C_m ẋ + G_m x)
    a = _vec("a", n)  # unknown ẍ
    Fe = -(s.Hm * a + s.Cm * xd + s.Gm * x)
    sol = sp.solve(list(s.Hd * a - (Fe - s.Cd * xd - s.Kd * x + s.Kdr * x0)), list(a), dict=True)[0]
    xdd_i = a.subs(sol)
    # (37): ẍ_d = ẍ − L_v(ẋ_d − ẋ) − L_p(x_d − x)
    xdesdd_i = xdd_i - s.Lv * (xdes_d - xd) - s.Lp * (xdes - x)
    # admittance: (34) ẍ = ẍ_d − L_v(ẋ − ẋ_d) − L_p(x − x_d); (31) H_d ẍ_d + C_d ẋ_d + K_d x_d
    # − K'_d x0 = F_e with F_e = −(H_m ẍ + C_m ẋ + G_m x).
    b = _vec("b", n)  # unknown ẍ_d
    xdd_a_of_b = b - s.Lv * (xd - xdes_d) - s.Lp * (x - xdes)
    Fe_a = -(s.Hm * xdd_a_of_b + s.Cm * xd + s.Gm * x)
    eqs = s.Hd * b + s.Cd * xdes_d + s.Kd * xdes - s.Kdr * x0 - Fe_a
    sol = sp.solve(list(eqs), list(b), dict=True)[0]
    xdesdd_a = b.subs(sol)
    xdd_a = xdd_a_of_b.subs(sol)
    # error coordinates
    e, ed_, edes, edes_d = _vec("e", n), _vec("edot", n), _vec("e_d", n), _vec("edot_d", n)
    subs = {**dict(zip(x, e + xr, strict=True)), **dict(zip(xd, ed_ + xrd, strict=True)),
            **dict(zip(xdes, edes + xr, strict=True)),
            **dict(zip(xdes_d, edes_d + xrd, strict=True))}
    E = sp.Matrix.vstack(e, ed_, edes, edes_d)

    def error_rhs(xdd, xdesdd):
        return sp.Matrix.vstack(ed_, (xdd - xrdd).subs(subs), edes_d,
                                (xdesdd - xrdd).subs(subs))

    rhs_i, rhs_a = error_rhs(xdd_i, xdesdd_i), error_rhs(xdd_a, xdesdd_a)
    A_i, A_a = rhs_i.jacobian(E), rhs_a.jacobian(E)
    # Autonomy: what is left after removing the E-linear part must be zero.
    leftover = sp.Matrix.vstack(rhs_i - A_i * E, rhs_a - A_a * E)
    return A_i, A_a, leftover


def printed_switched(n: int = 1) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]:
    """The block forms printed as (49) and (50), and A_i1, A_i2 (for comparison only)."""
    s = switched_symbols(n)
    Hinv = (s.Hd + s.Hm).inv()
    Z, I = sp.zeros(n, n), sp.eye(n)

    def comp(K, C):
        return sp.BlockMatrix([[Z, I], [-K, -C]]).as_explicit()

    def low(K, C):
        return sp.BlockMatrix([[Z, Z], [K, C]]).as_explicit()

    A_i1 = comp(Hinv * (s.Kd + s.Gm), Hinv * (s.Cd + s.Cm))
    A_i2 = comp(s.Lp, s.Lv)
    A_i = sp.BlockMatrix([[A_i1, sp.zeros(2 * n, 2 * n)], [A_i1 - A_i2, A_i2]]).as_explicit()
    A_a1 = comp(Hinv * (s.Hd * s.Lp + s.Gm), Hinv * (s.Hd * s.Lv + s.Cm))
    A_a2 = low(Hinv * (s.Hd * s.Lp - s.Kd), Hinv * (s.Hd * s.Lv - s.Cd))
    A_a3 = low(Hinv * (s.Hm * s.Lp - s.Gm), Hinv * (s.Hm * s.Lv - s.Cm))
    A_a = sp.BlockMatrix([[A_a1, A_a2], [A_a3, A_a1 + A_a2 - A_a3]]).as_explicit()
    return A_i, A_a, A_i1, A_i2


def similarity_w(n: int) -> sp.Matrix:
    """T with T [e, ė, e_d, ė_d] = [w, ẇ, e, ė], w = e − e_d (FINDINGS F3)."""
    I, Z = sp.eye(n), sp.zeros(n, n)
    return sp.BlockMatrix([[I, Z, -I, Z], [Z, I, Z, -I], [I, Z, Z, Z],
                           [Z, I, Z, Z]]).as_explicit()


def prove_F3(n: int = 1) -> dict[str, sp.Matrix]:
    """Residuals of F3: upper-right blocks of T A T⁻¹ and the diagonal blocks minus A_i2, A_i1."""
    A_i, A_a, _ = derive_switched(n)
    _, _, A_i1, A_i2 = printed_switched(n)
    T = similarity_w(n)
    Tinv = T.inv()
    out = {}
    for name, A in (("A_i", A_i), ("A_a", A_a)):
        At = T * A * Tinv
        k = 2 * n
        out[f"{name}: upper-right block"] = At[:k, k:]
        out[f"{name}: w block − A_i2"] = At[:k, :k] - A_i2
        out[f"{name}: e block − A_i1"] = At[k:, k:] - A_i1
    return out


def charpoly_identity(n: int = 1) -> list[sp.Expr]:
    """det(sI − A) − det(sI − A_i1)·det(sI − A_i2) for both modes (must vanish)."""
    s = sp.Symbol("s")
    A_i, A_a, _ = derive_switched(n)
    _, _, A_i1, A_i2 = printed_switched(n)
    prod = (s * sp.eye(2 * n) - A_i1).det() * (s * sp.eye(2 * n) - A_i2).det()
    return [sp.together((s * sp.eye(4 * n) - A).det() - prod) for A in (A_i, A_a)]


def routh_hurwitz_1dof() -> dict[str, sp.Expr]:
    """Characteristic polynomials of A_i1, A_i2 (1-DOF) scaled to H_t s² + …, s² + …."""
    s = sp.Symbol("s")
    _, _, A_i1, A_i2 = printed_switched(1)
    sy = switched_symbols(1)
    Ht = sy.Hd[0] + sy.Hm[0]
    p1 = sp.expand(sp.cancel((s * sp.eye(2) - A_i1).det() * Ht))
    p2 = sp.expand((s * sp.eye(2) - A_i2).det())
    return {"A_i1": p1, "A_i2": p2, "s": s}


def prove_61() -> tuple[sp.Expr, sp.Expr]:
    """(61) from the ARE: solve its (x, x) entry for G_m.

    Returns (solution − (61), inverse round trip), both of which must vanish.
    """
    A, B, Q = derive_stage1(1, 1)
    R = sp.Symbol("R", positive=True)
    Y = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"Y_{min(i, j) + 1}{max(i, j) + 1}", real=True))
    are = Y * A + A.T * Y + Q - Y * B * B.T * Y / R
    K = B.T * Y / R  # (12)
    kd = sp.Symbol("k_d", positive=True)
    # K_d = −K2 fixes Y_12 (the only Y entry in the (x, x) entry of the ARE).
    y12 = sp.solve(sp.Eq(-K[0, 1], kd), sp.Symbol("Y_12", real=True))[0]
    entry = sp.simplify(are[1, 1].subs(sp.Symbol("Y_12", real=True), y12))
    Gm = sp.Symbol("G_m", real=True)
    ke = sp.solve(entry, Gm)[0]
    Q2 = sp.Symbol("Q_2", real=True)
    formula61 = -sp.Rational(1, 2) * (kd - Q2 / (R * kd))
    ke_s = sp.Symbol("k_e", positive=True)
    inverse = -ke_s + sp.sqrt(ke_s**2 + Q2 / R)
    inv_check = sp.simplify(formula61.subs(kd, inverse) - ke_s)
    return sp.simplify(ke - formula61), inv_check


def prove_F2_matrix_form(n: int = 2) -> sp.Matrix:
    """(x, x) block of the ARE + [(R K_d)ᵀ G + Gᵀ (R K_d) − Q2 + K_dᵀ R K_d] (must vanish).

    Y is a general symmetric matrix; only its (ẋ, x) block enters, fixed by K_d = −K2.
    """
    A, B, Q = derive_stage1(n, 1)
    m = 2 * n + 1
    R = _mat("R", n, symmetric=True)
    Y = sp.Matrix(m, m, lambda i, j: sp.Symbol(f"Y_{min(i, j)}_{max(i, j)}", real=True))
    are = Y * A + A.T * Y + Q - Y * B * R.inv() * B.T * Y
    K = R.inv() * B.T * Y
    Kd = _mat("K_d", n)
    Gm, Q2 = _mat("G_m", n), _mat("Q_2", n, symmetric=True)
    # Y_12 block from K_d = −K2: K2 = R⁻¹ Bᵀ Y[:, x] = −R⁻¹ H_t⁻ᵀ Y12 ⇒ Y12 = H_tᵀ R K_d
    Ht = _mat("H_m", n) + _mat("H_d", n)
    Y12 = Ht.T * R * Kd
    subs = {}
    for i in range(n):
        for j in range(n):
            subs[Y[i, n + j]] = Y12[i, j]
    # consistency of the substitution with K_d = −K2
    k2_check = (-K[:, n:2 * n]).subs(subs) - Kd
    block = are[n:2 * n, n:2 * n].subs(subs)
    F2 = (R * Kd).T * Gm + Gm.T * (R * Kd) - Q2 + Kd.T * R * Kd
    return sp.Matrix.vstack(block + F2, k2_check)


def prove_F4() -> dict[str, sp.Expr]:
    """ZOH PD loop on a double integrator: det formula, and its value at the paper's gains."""
    ts, r, Lp, Lv, zz = sp.symbols("t_s r L_p L_v z", positive=True)
    Ac = sp.Matrix([[0, 1], [0, 0]])
    Phi = (Ac * ts).exp()
    Gam = sp.integrate((Ac * sp.Symbol("tau")).exp(), (sp.Symbol("tau"), 0, ts)) * \
        sp.Matrix([0, 1])
    M = Phi - r * Gam * sp.Matrix([[Lp, Lv]])
    det = sp.simplify(M.det())
    paper = {Lp: sp.Integer(10) ** 6, Lv: 500, ts: sp.Rational(1, 1000)}
    charpoly = sp.expand((zz * sp.eye(2) - M).det())
    a1 = charpoly.coeff(zz, 1)
    a0 = charpoly.coeff(zz, 0)
    return {
        "det − formula": sp.simplify(det - (1 - r * ts * Lv + r * ts**2 * Lp / 2)),
        "det at paper gains − 1": sp.simplify(det.subs(paper) - 1),
        "a0": a0, "a1": a1,
        # Jury conditions for z² + a1 z + a0: |a0| < 1, 1 + a1 + a0 > 0, 1 − a1 + a0 > 0
        "jury |a0| at paper gains": sp.simplify(a0.subs(paper)),
        "jury 1+a1+a0": sp.simplify(1 + a1 + a0),
        "jury 1-a1+a0": sp.simplify(1 - a1 + a0),
    }


def theory_markdown() -> str:
    """The theory page (docs/theory.md), built from the derivations above (sympy LaTeX)."""
    A, B, Q = derive_stage1(1, 1)
    A_i, A_a, _ = derive_switched(1)
    _, _, A_i1, A_i2 = printed_switched(1)
    T = similarity_w(1)
    res61, _ = prove_61()
    rh = routh_hurwitz_1dof()
    f4 = prove_F4()
    kd, Q2, R = sp.symbols("k_d^* Q_2 R", positive=True)

    def tex(e) -> str:
        return sp.latex(sp.simplify(e))

    At_i = sp.simplify(T * A_i * T.inv())
    At_a = sp.simplify(T * A_a * T.inv())
    lines = [
        "# Theory: derivations and stated results",
        "",
        "This page is generated by `hiac_design.symbolic.theory_markdown()` from the sympy",
        "derivations; `tests/test_symbolic.py` proves each identity exactly and",
        "`tests/test_docs.py` checks that this page is up to date. Equation numbers are those",
        "of Ye, Yang, Jiang, Zhang (Robotica 2023).",
        "",
        "## Proposition 1 — the stage-1 model (22), (24)",
        "",
        "Differentiating (19)–(21) with respect to ξ = [ẋ, x, z] and F_ev, and taking half the",
        "Hessian of the integrand of (23), gives (1-DOF shown; n = 2 is proved with full",
        "symbolic matrices)",
        "",
        f"$$A = {tex(A)},\\quad B = {tex(B)},\\quad Q = {tex(Q)}.$$",
        "",
        "## Proposition 2 — the switched error matrices (49), (50)",
        "",
        "Eliminating ẍ and ẍ_d from (6), (28)–(30), (37) (impedance phase) and (6), (31),",
        "(34) (admittance phase), and subtracting the ideal trajectory (38), the error",
        "E = [e, ė, e_d, ė_d] obeys an autonomous linear system (the terms in x_ref, ẋ_ref",
        "and x0 cancel identically) with",
        "",
        f"$$A_i = {tex(A_i)},$$",
        "",
        f"$$A_a = {tex(A_a)},$$",
        "",
        "equal to the block forms printed as (49) and (50) (proved for n = 1 and n = 2).",
        "",
        "## Proposition 3 — the stiffness formula (61) and its matrix form (FINDINGS F2)",
        "",
        "The (x, x) entry of the ARE (11) with K = R⁻¹BᵀY (12) and (22) involves Y only",
        "through Y_12, which K_d = −K2 fixes. Solving that entry for G_m gives",
        "",
        f"$$k_e = {sp.latex(-sp.Rational(1, 2) * (kd - Q2 / (R * kd)))}$$",
        "",
        f"(residual against (61): ${sp.latex(res61)}$), whose positive inverse is",
        "$k_d^* = -k_e + \\sqrt{k_e^2 + Q_2/R}$. For n DOF the (x, x) block of the ARE is",
        "",
        "$$(R K_d)^T G_m + G_m^T (R K_d) = Q_2 - K_d^T R K_d,$$",
        "",
        "a Lyapunov equation for a symmetric G_m that involves neither H_t, C_m, U nor V.",
        "",
        "## Proposition 4 — the spectrum of the nominal switched system (FINDINGS F3)",
        "",
        "With w = e − e_d and T [e, ė, e_d, ė_d] = [w, ẇ, e, ė],",
        "",
        f"$$T A_i T^{{-1}} = {tex(At_i)},\\quad T A_a T^{{-1}} = {tex(At_a)},$$",
        "",
        "block lower-triangular with the same diagonal blocks",
        f"$A_{{i2}} = {tex(A_i2)}$ and $A_{{i1}} = {tex(A_i1)}$. Hence",
        "spec A_i = spec A_a = spec A_i1 ∪ spec A_i2, the period map Φ(α, δ) (52) is similar",
        "to a block-triangular matrix with diagonal blocks e^{A_i2 δ} and e^{A_i1 δ}, and",
        "",
        "$$\\rho(\\Phi(\\alpha, \\delta)) = "
        "\\max(\\rho(e^{A_{i1}\\delta}), \\rho(e^{A_{i2}\\delta}))"
        "\\quad\\text{for every } \\alpha.$$",
        "",
        "The duty cycle cannot change nominal stability. The characteristic polynomials are",
        f"${sp.latex(rh['A_i1'])}$ (times H_t) and ${sp.latex(rh['A_i2'])}$, so for 1-DOF both",
        "modes are Hurwitz iff H_t > 0, C_d + C_m > 0, K_d + G_m > 0, L_p > 0, L_v > 0",
        "(Routh–Hurwitz for second-order polynomials).",
        "",
        "## Proposition 5 — the sampled inner loop sits on its stability boundary (FINDINGS F4)",
        "",
        "A PD loop on a double integrator held by a zero-order hold over t_s with",
        "r = m̂/m has characteristic polynomial z² + a₁z + a₀ with",
        "",
        f"$$a_0 = \\det = {sp.latex(f4['a0'])},\\quad a_1 = {sp.latex(f4['a1'])}.$$",
        "",
        "The Jury conditions are |a₀| < 1, 1 + a₁ + a₀ > 0, 1 − a₁ + a₀ > 0. At",
        "L_p = 10⁶, L_v = 500, t_s = 1 ms, a₀ = "
        f"{sp.latex(f4['jury |a0| at paper gains'])} exactly for every r:",
        "both eigenvalues lie on the unit circle. Admittance-heavy duty cycles are therefore",
        "fragile at 1 kHz; the sign-off report shows the sampled margin, never a bare pass.",
        "",
        "## Note — Tables II and III print K3, not K'_d (FINDINGS F1)",
        "",
        "(26)–(27) define K'_d = K3 (VᵀV)⁻¹Vᵀ. The x0 coefficients of the paper's Tables II",
        "and III equal K3 itself (soft environment: 48.95 = K3, whereas K3/V = 163.16). The",
        "toolbox implements (27) as written and reports K3 beside it.",
        "",
    ]
    return "\n".join(lines)
