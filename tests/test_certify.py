"""LMI certificates: verified here independently of the certificate code.

Independent checks: the returned P are re-verified on matrices rebuilt from the model, at
many points *between* the vertices (the certificate itself only looks at vertices), using the
P-weighted log-norm μ_P(A) = λ_max(½(RAR⁻¹ + (RAR⁻¹)ᵀ)), P = RᵀR; for the implementation
model the period maps are rebuilt column by column from the sample-by-sample loop.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hiac_design import Target, axis_models
from hiac_design.cli import main
from hiac_design.stage2.certify import certify_implementation, certify_nominal
from hiac_design.stage2.implementation import loop_period_map
from hiac_design.stage2.switched import switched_system


def _lognorm(A: np.ndarray, P: np.ndarray) -> float:
    R = np.linalg.cholesky(0.5 * (P + P.T)).T
    M = R @ A @ np.linalg.inv(R)
    return float(np.linalg.eigvalsh(0.5 * (M + M.T)).max())


def test_section_42_target_certified_over_20_1000(cfg):
    """Acceptance: H_d = 1, C_d = 4, K_d = 10, L_p = 1e6, L_v = 500, H_m = 0.1, C_m = 1."""
    cert = certify_nominal(cfg.target, cfg.environment, cfg.inner_loop, stiffness=(20.0, 1000.0))
    assert cert.certified, cert.reason
    assert len(cert.P) == 2  # P at G_m = 20 and at G_m = 1000; P(θ) is affine between them
    P_lo, P_hi = cert.P
    for theta in np.linspace(0.0, 1.0, 101):
        G = 20.0 + theta * 980.0
        P = (1 - theta) * P_lo + theta * P_hi
        assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0
        s = switched_system(cfg.target, cfg.environment.with_stiffness(G), cfg.inner_loop)
        assert _lognorm(s.A_i, P) < 0
        assert _lognorm(s.A_a, P) < 0


def test_negative_total_damping_is_refused(cfg):
    bad = Target(1.0, -2.0, 10.0, 5.0)  # C_d + C_m = −1 < 0
    cert = certify_nominal(bad, cfg.environment, cfg.inner_loop, stiffness=(20.0, 1000.0))
    assert not cert.certified
    assert "A_i1 is not Hurwitz" in cert.reason
    assert "C_d + C_m" in cert.reason


def test_common_quadratic_lyapunov_single_environment(cfg):
    cert = certify_nominal(cfg.target, cfg.environment, cfg.inner_loop)
    assert cert.certified
    assert cert.method.startswith("common quadratic")
    s = switched_system(cfg.target, cfg.environment, cfg.inner_loop)
    assert _lognorm(s.A_i, cert.P[0]) < 0
    assert _lognorm(s.A_a, cert.P[0]) < 0


def test_implementation_certificate_verifies_against_the_loop(cfg):
    cert = certify_implementation(axis_models(cfg, cfg.target), alpha=0.5, stiffness=(20.0, 1000.0),
                                  points=7)
    assert cert.certified, cert.reason
    grid = cert.details["grid"]
    Ps = cert.P if len(cert.P) == len(grid) else cert.P * len(grid)
    base = axis_models(cfg, cfg.target)[0]
    for k, P in zip(grid, Ps, strict=True):
        Psi = loop_period_map(base.with_(Gm=float(k)), 0.5)  # independent construction
        R = np.linalg.cholesky(0.5 * (P + P.T)).T
        assert np.linalg.norm(R @ Psi @ np.linalg.inv(R), 2) < 1
    assert "denser grid" in cert.reason  # says what holds between grid points


def test_implementation_admittance_is_refused(cfg):
    cert = certify_implementation(axis_models(cfg, cfg.target), alpha=1.0, stiffness=(20.0, 1000.0),
                                  points=5)
    assert not cert.certified
    assert "not Schur" in cert.reason


def test_cli_certify_json(capsys):
    assert main(["certify", "--model", "nominal", "--environment-stiffness", "20:1000",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"certified", "method", "P", "margin", "reason"} <= set(out)
    assert out["certified"] is True
    assert np.asarray(out["P"]).shape == (2, 4, 4)


def test_one_syntax_for_a_stiffness_list_on_every_command(capsys):
    """``--environment-stiffness`` reads the same everywhere: a list, a range or its ends;
    certify takes the interval the values span (the same certificate as K0:K1)."""
    from hiac_design.cli.arguments import parse_stiffness
    from hiac_design.exceptions import ParameterError

    np.testing.assert_array_equal(parse_stiffness("20:1000:3"), np.linspace(20, 1000, 3))
    assert parse_stiffness("20,150,1000").tolist() == [20.0, 150.0, 1000.0]
    assert parse_stiffness("150").tolist() == [150.0]
    assert parse_stiffness("20:1000").tolist() == [20.0, 1000.0]
    for bad in ("1000:20", "a:b", "-5:10", "1,nan", "", "1:2:0", "1:2:3:4", "1,,2"):
        with pytest.raises(ParameterError, match=r"^--environment-stiffness: "):
            parse_stiffness(bad)
    outs = []
    for k in ("20:1000", "20,150,1000", "20:1000:5"):
        assert main(["certify", "--environment-stiffness", k, "--json"]) == 0
        outs.append(json.loads(capsys.readouterr().out))
    assert outs[0]["environment_stiffness"] == [20.0, 1000.0]
    assert outs[1] == outs[0] and outs[2] == outs[0]


@pytest.mark.parametrize("argv", [["certify", "--environment-stiffness", "1000:20"],
                                  ["certify", "--environment-stiffness", "a:b"]])
def test_cli_certify_bad_input(capsys, argv):
    assert main(argv) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_a_solver_failure_is_not_reported_as_infeasibility(cfg):
    """α = 0.85 over [20, 1000] with 41 points: every period map is Schur, so a Lyapunov
    function exists at each point; where the SDP fails the discrete Lyapunov equation is
    used, and the result is re-checked here with numpy, independently of the certificate."""
    import scipy.linalg as sla

    from hiac_design import resolve, stiffness_grid
    from hiac_design.stage2.implementation import period_map_homogeneous

    axis = resolve(cfg).axes[0]
    cert = certify_implementation(axis, alpha=0.85, stiffness=(20.0, 1000.0), points=41)
    assert cert.certified, cert.reason
    assert "infeasible" not in cert.reason
    for k, P in zip(stiffness_grid(20.0, 1000.0, 41), cert.P, strict=True):
        Psi = period_map_homogeneous(axis.with_(Gm=float(k)), 0.85)
        L = Psi.T @ P @ Psi - P
        # in P's own metric: the largest eigenvalue of P^{-1/2} Ψᵀ P Ψ P^{-1/2} is below 1
        w = sla.eigh(Psi.T @ P @ Psi, P, eigvals_only=True)
        assert w.max() < 1
        assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0
        assert np.isfinite(L).all()


def test_nominal_certificate_in_well_conditioned_coordinates(cfg):
    """P is also returned in the coordinates the LMI was solved in (condition <= 1e4) with
    the transformation; a double-precision re-check there confirms the certificate, and the
    decay-rate bound is the one that P implies."""
    from hiac_design.stage2.certify import P_BOUND
    from hiac_design.stage2.switched import switched_system

    cert = certify_nominal(cfg.target, cfg.environment, cfg.inner_loop, stiffness=(20.0, 1000.0))
    assert cert.certified
    gammas = []
    for Ps, S, k in zip(cert.details["P_scaled"], cert.details["transformation"],
                        (20.0, 1000.0), strict=True):
        assert np.linalg.cond(Ps) <= 1.01 * P_BOUND
        s = switched_system(cfg.target, cfg.environment.with_stiffness(k), cfg.inner_loop)
        for A in (s.A_i, s.A_a):
            Ah = S @ A @ np.linalg.inv(S)
            L = Ah.T @ Ps + Ps @ Ah
            lmin = np.linalg.eigvalsh(-0.5 * (L + L.T)).min()
            assert lmin > 1e-6 * np.linalg.norm(L, 2)  # a clear margin in double precision
            gammas.append(lmin / (2 * np.linalg.eigvalsh(Ps).max()))
    assert cert.details["decay_rate_bound"] == pytest.approx(min(gammas), rel=1e-6)
    assert cert.details["decay_rate_bound"] > 0.01  # s⁻¹, not 1e-4


def test_discrete_equivalent_negative_axis_and_marginal():
    """Culver: a double negative eigenvalue with two Jordan blocks has a real logarithm (not
    the principal one); one with an odd number of blocks has none. An exactly marginal
    period map is not called Hurwitz."""
    from hiac_design.stage2.switched import (
        SwitchedSystem,
        _negative_axis_reason,
        discrete_equivalent,
    )

    assert "real logarithm exists" in _negative_axis_reason(-np.eye(2), np.array([-1.0, -1.0]),
                                                              1.0)
    assert "no real logarithm" in _negative_axis_reason(np.diag([-1.0, -2.0]),
                                                        np.array([-1.0, -2.0]), 2.0)
    delta = 0.02
    w = np.pi / delta
    rot = np.array([[-1.0, w], [-w, -1.0]])  # Φ = e^{−δ}(−I): two 1x1 blocks at −e^{−δ}
    s = SwitchedSystem(rot, rot, rot, rot, 1)
    de = discrete_equivalent(s, 0.0, delta)
    assert de.A_eq is None and "Culver" in de.reason and "exists" in de.reason
    osc = np.array([[0.0, 3.0], [-3.0, 0.0]])  # ρ(Φ) = 1 exactly
    de = discrete_equivalent(SwitchedSystem(osc, osc, osc, osc, 1), 0.5, delta)
    assert de.hurwitz is False and "marginal" in de.reason
