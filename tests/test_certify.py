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


@pytest.mark.parametrize("argv", [["certify", "--environment-stiffness", "1000:20"],
                                  ["certify", "--environment-stiffness", "a:b"]])
def test_cli_certify_bad_input(capsys, argv):
    assert main(argv) == 2
    assert capsys.readouterr().err.count("\n") == 1
