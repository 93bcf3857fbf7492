"""Stage 1 says how far to trust it, without K* (docs/adp.md, "How far to trust K").

Independent references: the least squares (15) written out again here (its residual), the
ARE's K* (which the assessment never sees: a trustworthy K must lie within its stated spread
of it), and the arm in the loop with one effect at a time.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from hiac_design import (
    adapt_impedance,
    data_from_samples,
    default_config,
    learn,
    load_config,
    sample_experiment,
    stage1_model,
)
from hiac_design.stage1.lqr import lqr_target
from hiac_design.stage1.trust import SPREAD_LIMIT, assess


def _residual(data, K_prev, Q, R, sol_K, sol_Y):
    """‖Θ x − Ξ‖/‖Ξ‖ of (15) at the iterate K_prev, built here from the data."""
    m = data.m
    Im = np.eye(m)
    Theta = np.hstack([data.delta_xx, -2 * data.I_xx @ np.kron(Im, K_prev.T @ R)
                       - 2 * data.I_xu @ np.kron(Im, R)])
    Xi = -data.I_xx @ (Q + K_prev.T @ R @ K_prev).reshape(-1, order="F")
    iu = np.triu_indices(m)
    yhat = np.where(iu[0] == iu[1], 1.0, 2.0) * sol_Y[iu]  # x̄ weights: 2 off the diagonal
    x = np.concatenate([yhat, sol_K.reshape(-1, order="F")])
    return np.linalg.norm(Theta @ x - Xi) / np.linalg.norm(Xi)


def test_exact_data_are_trusted_to_1e_6():
    """On the exact data of the stage-1 model every spread is below 1e-6, the residual of
    (15) is at rounding level, and it equals the residual written out here."""
    cfg = default_config()
    res = adapt_impedance(cfg.environment, cfg.adaptation)
    model = stage1_model(cfg.environment, cfg.adaptation)
    tr = assess(res.data, res.result, cfg.adaptation, model.Q, n=1)
    assert tr.trustworthy and all(v < 1e-6 for v in tr.spread.values())
    r = res.result
    mine = _residual(res.data, r.iterations[-2], model.Q, model.R, r.K, r.Y)
    assert tr.relative_residual == pytest.approx(mine, rel=1e-6, abs=1e-13)
    assert tr.relative_residual < 1e-10


def test_a_trusted_K_is_within_its_spread_of_the_ARE():
    """Logs of the stage-1 model with force noise of growing σ: where the assessment says
    trustworthy, the learned K is within its stated spread of the LQR gain K* it never saw;
    the spread grows with the noise, and σ = 1 N is not trusted."""
    cfg = default_config()
    ad = cfg.adaptation
    model = stage1_model(cfg.environment, ad)
    K_star = lqr_target(cfg.environment, ad).K
    worst = []
    for noise in (0.003, 0.03, 0.3, 1.0):
        t, xi, u = sample_experiment(model.A, model.B, ad.K0, np.r_[0.0, 0.0, ad.z0],
                                     exploration=ad.exploration,
                                     duration=ad.intervals * ad.interval, sample_time=1e-3,
                                     u_noise=noise, seed=0)
        data = data_from_samples(t, xi, u, interval=ad.interval)
        res = learn(data, model.Q, model.R, ad.K0, threshold=ad.threshold, Y0=ad.Y0)
        tr = assess(data, res, ad, model.Q, n=1, bootstrap=60, seed=0)
        err = np.linalg.norm(res.K - K_star) / np.linalg.norm(res.K)
        if tr.trustworthy:
            assert err <= tr.worst, noise
        worst.append(tr.worst)
    assert worst[-1] > SPREAD_LIMIT and all(w <= SPREAD_LIMIT for w in worst[:-1])
    assert all(a < b for a, b in itertools.pairwise(worst))


def test_adp_exits_1_when_the_log_is_not_trustworthy(tmp_path, capsys):
    from hiac_design.cli import main
    from hiac_design.stage1.from_log import log_header

    cfg = default_config()
    ad = cfg.adaptation
    model = stage1_model(cfg.environment, ad)
    t, xi, u = sample_experiment(model.A, model.B, ad.K0, np.r_[0.0, 0.0, ad.z0],
                                 exploration=ad.exploration,
                                 duration=ad.intervals * ad.interval, sample_time=1e-3,
                                 u_noise=1.0, seed=0)
    log = tmp_path / "noisy.csv"
    np.savetxt(log, np.column_stack([t, xi, u]), delimiter=",", fmt="%.17g",
               header=log_header(1, ad.p), comments="")
    assert main(["adp", "--samples", str(log), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["trust"]["trustworthy"] is False and out["trust"]["limit"] == SPREAD_LIMIT
    assert "not trustworthy" in out["trust"]["verdict"]


def test_the_arm_without_its_effects_is_trusted():
    """The ideal arm (no friction, noise or delay): trustworthy, and its K within the stated
    spread of the ARE's."""
    from hiac_design import resolve
    from hiac_design.robots.adaptation import exploration_time
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.two_link import TwoLinkArm

    cfg = load_config("examples/two_link.toml")
    setup = RobotSetup.of(TwoLinkArm(joint_viscous_friction=0.0, joint_coulomb_friction=0.0),
                          start=(-0.9, 0.5))
    ax = resolve(cfg).axes[0].with_(force_delay_samples=0)
    ad = cfg.adaptation
    r = setup.adapt(ad, cfg.environment, ax, horizon=exploration_time(ad, ax.ts)
                    + ad.transition_time + 0.1)
    tr = r.trust(0)
    assert tr is not None and tr.trustworthy
    assert r.relative_error[0] <= tr.worst
