"""ADP (Algorithm 1) against the ARE/LQR and against model-based Kleinman iteration.

Independent references: scipy's ARE (through lqr_target), Newton–Kleinman iteration on the
known model, a tight-tolerance ODE solve of the experiment for the exact integrals, and the
public example of Jiang & Jiang (Automatica 2012).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.integrate as si

from hiac_design import NotStabilizingError, RankConditionError, adp, lqr_target, stage1_model
from hiac_design.cli import main
from hiac_design.params import Exploration
from hiac_design.stage1.lqr import kleinman_step, solve_are

from .conftest import PAPER_STIFFNESS

# Jiang & Jiang (2012), Section 4 / their public MATLAB code: car-engine model.
JJ_A = np.array([
    [-0.4125, -0.0248, 0.0741, 0.0089, 0, 0],
    [101.5873, -7.2651, 2.7608, 2.8068, 0, 0],
    [0.0704, 0.0085, -0.0741, -0.0089, 0, 0.0200],
    [0.0878, 0.2672, 0, -0.3674, 0.0044, 0.3962],
    [-1.8414, 0.0990, 0, 0, -0.0343, -0.0330],
    [0, 0, 0, -359, 187.5364, -87.0316]])
JJ_B = np.array([[-0.0042, 0.0064], [-1.0360, 1.5849], [0.0042, 0], [0.1261, 0], [0, -0.0168],
                 [0, 0]])
JJ_Q = np.diag([1, 1, 0.1, 0.1, 0.1, 0.1])
JJ_X0 = [10, 2, 10, 2, -1, -2]


@pytest.mark.parametrize("ke", sorted(PAPER_STIFFNESS.values()))
def test_paper_environments_match_are_and_kleinman(cfg, ke):
    """Noise-free, exact integrals, the paper's K0 and exploration (Section 4.1)."""
    res = adp.adapt_impedance(cfg.environment.with_stiffness(ke), cfg.adaptation)
    assert res.relative_error <= 1e-8
    assert res.kleinman_error <= 1e-8
    assert res.transition_hurwitz
    assert res.result.rank == adp.required_rank(3, 1)


def test_iterates_equal_kleinman_step_by_step(cfg):
    env = cfg.environment.with_stiffness(20.0)
    model = stage1_model(env, cfg.adaptation)
    res = adp.adapt_impedance(env, cfg.adaptation)
    K = cfg.adaptation.K0
    for Kk in res.result.iterations[1:]:
        _, K = kleinman_step(model.A, model.B, model.Q, model.R, K)
        np.testing.assert_allclose(Kk, K, rtol=1e-8, atol=1e-8 * np.abs(K).max())


def test_jiang_jiang_2012_example():
    """Their A, B, Q, R, K0 = 0: converges to the LQR gain within 1e-6 relative."""
    rng = np.random.default_rng(2012)
    data = adp.simulate_data(JJ_A, JJ_B, np.zeros((2, 6)), JJ_X0,
                             exploration=Exploration(np.full((2, 10), 10.0),
                                                     rng.uniform(1.0, 500.0, (2, 10))),
                             interval=0.01, intervals=200)
    res = adp.learn(data, JJ_Q, np.eye(2), np.zeros((2, 6)), threshold=1e-6)
    K_star = solve_are(JJ_A, JJ_B, JJ_Q, np.eye(2)).K
    assert np.linalg.norm(res.K - K_star) / np.linalg.norm(K_star) <= 1e-6


def test_exact_integrals_against_ode(cfg):
    """simulate_data's Van Loan integrals against a tight ODE solve of the same experiment."""
    model = stage1_model(cfg.environment, cfg.adaptation)
    K0 = cfg.adaptation.K0
    amps, freqs = np.array([-180.0, -90.0]), np.array([1.0, 2.0])
    x0 = np.array([0.0, 0.0, 1.0])
    data = adp.simulate_data(model.A, model.B, K0, x0, exploration=Exploration(amps, freqs),
                             interval=0.05, intervals=4)

    def rhs(t, y):
        xi = y[:3]
        u = -K0 @ xi + np.sum(amps * np.sin(freqs * t))
        return np.concatenate([model.A @ xi + model.B @ u, np.kron(xi, xi), np.kron(xi, u)])

    y = np.concatenate([x0, np.zeros(9 + 3)])
    for j in range(4):
        sol = si.solve_ivp(rhs, (0.05 * j, 0.05 * (j + 1)), y, method="DOP853", rtol=1e-12,
                           atol=1e-14)
        y1 = sol.y[:, -1]
        np.testing.assert_allclose(data.I_xx[j], y1[3:12] - y[3:12], rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(data.I_xu[j], y1[12:] - y[12:], rtol=1e-8, atol=1e-8)
        y = y1


def test_non_stabilising_K0_is_refused(cfg, capsys, tmp_path):
    with pytest.raises(NotStabilizingError) as info:
        adp.simulate_data(np.eye(2), np.eye(2), np.zeros((2, 2)), [1.0, 1.0],
                          exploration=Exploration(np.ones((2, 1)), np.ones((2, 1))),
                          interval=0.1, intervals=10)
    assert isinstance(info.value, ValueError)
    p = tmp_path / "k0.toml"
    p.write_text("[adaptation]\nK0 = [[-1.0, 1500.0, 1500.0]]\n")
    assert main(["adp", str(p)]) == 2
    err = capsys.readouterr().err
    assert "adaptation.K0" in err
    assert err.count("\n") == 1


@pytest.mark.parametrize("text", ["[adaptation]\nintervals = 5\n",
                                  "[adaptation]\nexploration = { amplitudes = [0.0], "
                                  "frequencies = [1.0] }\n"])
def test_missing_excitation_is_refused(cfg, capsys, tmp_path, text):
    p = tmp_path / "rank.toml"
    p.write_text(text)
    assert main(["adp", str(p)]) == 2
    err = capsys.readouterr().err
    assert "rank" in err and "< 9" in err and "adaptation.exploration" in err
    from hiac_design import parse_config

    bad = parse_config(text)
    with pytest.raises(RankConditionError, match="miss"):
        adp.adapt_impedance(bad.environment, bad.adaptation)


def test_logged_data_quadrature_1khz(cfg):
    """Logged 1 kHz samples by Simpson and trapezoid quadrature, noise-free and with noise."""
    err = adp.adp_error_study(cfg.environment, cfg.adaptation, force_noise=(0.0, 0.1),
                              velocity_noise=(0.0,),
                              intervals=(200,), seeds=(0,))
    assert float(err.sel(force_noise=0.0).max()) < 1e-5
    assert 1e-5 < float(err.sel(force_noise=0.1).max()) < 0.05
    trap = adp.adp_error_study(cfg.environment, cfg.adaptation, force_noise=(0.0,),
                               velocity_noise=(0.0,),
                               intervals=(200,), seeds=(0,), method="trapezoid")
    assert float(trap.max()) > float(err.sel(force_noise=0.0).max())  # Simpson is better


def test_data_from_samples_matches_exact_data(cfg):
    model = stage1_model(cfg.environment, cfg.adaptation)
    ex = cfg.adaptation.exploration
    kw = {"amplitudes": ex.amplitudes, "frequencies": ex.frequencies}
    exact = adp.simulate_data(model.A, model.B, cfg.adaptation.K0, [0, 0, 1.0], interval=0.01,
                              intervals=20, **kw)
    t, xi, u = adp.sample_experiment(model.A, model.B, cfg.adaptation.K0, [0, 0, 1.0],
                                     duration=0.2, sample_time=1e-4, **kw)
    logged = adp.data_from_samples(t, xi, u, interval=0.01)
    np.testing.assert_allclose(logged.delta_xx, exact.delta_xx, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(logged.I_xx, exact.I_xx, rtol=1e-7,
                               atol=1e-9 * np.abs(exact.I_xx).max())


def test_csv_loader_round_trip(cfg, tmp_path):
    model = stage1_model(cfg.environment, cfg.adaptation)
    ex = cfg.adaptation.exploration
    t, xi, u = adp.sample_experiment(model.A, model.B, cfg.adaptation.K0, [0, 0, 1.0],
                                     exploration=ex,
                                     duration=0.05, sample_time=1e-3)
    path = tmp_path / "log.csv"
    np.savetxt(path, np.column_stack([t, xi, u]), delimiter=",", header="t,xd,x,z,u",
               comments="")
    t2, xi2, u2 = adp.load_samples_csv(path, m=3, r=1)
    np.testing.assert_allclose(t2, t, rtol=1e-15)
    np.testing.assert_allclose(xi2, xi, rtol=1e-15)
    np.testing.assert_allclose(u2, u, rtol=1e-15)
    with pytest.raises(ValueError, match="columns"):
        adp.load_samples_csv(path, m=4, r=1)


def test_transition_17_end_points():
    K0, Kk = np.array([[-1.0, -1500.0, 1500.0]]), np.array([[-12.0, -79.0, 38.0]])
    K = adp.transition_gain([0.0, 1.0, 3.0, 9.0], K0=K0, Kk=Kk, t_l=1.0, T_s=2.0)
    np.testing.assert_allclose(K[0], K0)
    np.testing.assert_allclose(K[1], K0)
    np.testing.assert_allclose(K[2], Kk)
    np.testing.assert_allclose(K[3], Kk)
    np.testing.assert_allclose(K[1:3].mean(axis=0), (K0 + Kk) / 2, atol=1e-12)
    v = adp.transition_noise([1.0, 2.0, 3.0], v_tl=4.0, t_l=1.0, T_s=2.0)
    np.testing.assert_allclose(v, [4.0, 2.0, 0.0], atol=1e-12)


def test_transition_hurwitz_detects_an_unstable_midpoint():
    """Both ends stabilise, the midpoint does not: the exact pencil test must say so."""
    A, B = np.zeros((2, 2)), np.eye(2)
    K0, Kk = np.array([[1.0, 10.0], [0.0, 1.0]]), np.array([[1.0, 0.0], [10.0, 1.0]])
    ok, crossings = adp.transition_is_hurwitz(A, B, K0, Kk)
    grid = np.linspace(0, 1, 2001)
    brute = all(np.linalg.eigvals(A - B @ (K0 + s * (Kk - K0))).real.max() < 0 for s in grid)
    assert ok is False and brute is False
    assert len(crossings) >= 1
    ok2, _ = adp.transition_is_hurwitz(A, B, K0, K0 * 2)
    assert ok2 is True


def test_cli_adp_json_keys(capsys):
    assert main(["adp", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"K", "K_lqr", "relative_error", "iterations", "rank", "target"} <= set(out)
    assert out["relative_error"] <= 1e-8
    assert out["rank"] == 9
    assert len(out["iterations"]) >= 2
    # target (27) of the learned K equals the LQR target to 1e-8
    t = lqr_target(*_default_env_ad()).target
    assert out["target"]["stiffness"] == pytest.approx(float(t.stiffness[0, 0]), rel=1e-8)


def _default_env_ad():
    from hiac_design import default_config

    c = default_config()
    return c.environment, c.adaptation
