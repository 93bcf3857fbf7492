"""casadi/IPOPT tuning: the tuned gains are checked by the sample-by-sample loop."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hiac_design import axis_models, lqr_target
from hiac_design.cli import main
from hiac_design.stage2._tune_ipopt import _affine
from hiac_design.stage2.implementation import loop_period_map, simulate_loop
from hiac_design.stage2.tune import tune_inner_loop


@pytest.fixture(scope="module")
def tuned():
    from hiac_design import default_config, resolve

    d = resolve(default_config())
    return d.config, tune_inner_loop(d.environment, d.adaptation, d.one_axis("tuning"),
                                     horizon=d.horizon)  # the documented run


def _axis(cfg, ke, Lp, Lv):
    env = cfg.environment.with_stiffness(ke)
    t = lqr_target(env, cfg.adaptation).target.as_target()
    return axis_models(cfg, t)[0].with_(Gm=ke, Lp=Lp, Lv=Lv)


def test_tuned_gains_beat_the_paper_and_stay_stable(tuned):
    cfg, r = tuned
    assert r.all_stable
    # (worst_J2 <= baseline_worst_J2 holds by construction: the baseline is a candidate; the
    # independent claim is the loop's, below)
    for ke, a in zip(r.environment_stiffness, r.alpha, strict=True):
        # stability at the chosen α by the loop-built period map (independent of the evaluator)
        Psi = loop_period_map(_axis(cfg, ke, r.Lp, r.Lv), a)
        assert np.max(np.abs(np.linalg.eigvals(Psi))) < 1
    # the worst environments' J2, tuned and baseline, by the sample-by-sample loop
    i, ib = int(np.argmax(r.J2)), int(np.argmax(r.baseline_J2))
    J_t = simulate_loop(_axis(cfg, r.environment_stiffness[i], r.Lp, r.Lv), r.alpha[i],
                        horizon=cfg.cost.horizon).J2
    J_b = simulate_loop(_axis(cfg, r.environment_stiffness[ib], 1e6, 500.0),
                        r.baseline_alpha[ib], horizon=cfg.cost.horizon).J2
    assert J_t == pytest.approx(r.worst_J2, rel=1e-8)
    assert J_b == pytest.approx(r.baseline_worst_J2, rel=1e-8)
    assert J_t < J_b


def test_per_sample_maps_are_affine_in_the_gains(cfg):
    """The premise of the casadi model: G(L_p, L_v) = G0 + L_p G_p + L_v G_v, exactly."""
    from hiac_design.stage2.implementation import sample_maps

    axis = _axis(cfg, 150.0, 1.0, 1.0)
    maps, _ = _affine(axis)
    for Lp, Lv in [(1e6, 500.0), (3e4, 20.0)]:
        Gi, Ga, _ = sample_maps([axis.with_(Lp=Lp, Lv=Lv)])
        for G, (G0, Gp, Gv) in ((Gi[0], maps["imp"]), (Ga[0], maps["adm"])):
            np.testing.assert_allclose(G0 + Lp * Gp + Lv * Gv, G, rtol=1e-9,
                                       atol=1e-9 * np.abs(G).max())


def test_documented_factor(tuned):
    """docs/tuning.md reports this run's gains and factor."""
    from pathlib import Path

    _, r = tuned
    text = (Path(__file__).resolve().parents[1] / "docs" / "tuning.md").read_text()
    assert f"{r.improvement:.2f}x" in text
    assert f"L_p = {r.Lp:.3g}" in text
    assert f"L_v = {r.Lv:.3g}" in text


def test_cli_tune_over_periods(capsys, tmp_path):
    """δ chosen among candidates; the baseline stays the paper's gains at the configured δ.
    (A 0.5 s horizon keeps IPOPT's model small; the choice does not depend on it.)"""
    cfg = tmp_path / "short.toml"
    cfg.write_text("[cost]\nhorizon = 0.5\n")
    assert main(["tune", str(cfg), "--periods", "0.02,0.04", "--design-points", "2",
                 "--check-points", "3", "--coarse", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["period"] in (0.02, 0.04)
    assert out["worst_J2"] < out["baseline_worst_J2"]
    assert main(["tune", "--periods", "0.0105"]) == 2
    assert "--periods" in capsys.readouterr().err  # the flag the user typed


def test_cli_tune_bad_range(capsys):
    assert main(["tune", "--environment-stiffness", "0:1000"]) == 2
    assert "--environment-stiffness:" in capsys.readouterr().err  # the flag that set it
