"""0.1's keywords that became one object (a keyword object, a RobotSetup, the executor's
block): each warns naming what to give instead and the release that removes it, and gives
the same answer as the new call, bit for bit; given beside what it became, it is a
TypeError (``hiac_design._deprecation.regrouped``)."""

from __future__ import annotations

import numpy as np
import pytest

from hiac_design import default_config, resolve, sample_experiment, stage1_model

OLD = "is deprecated and is removed in 0.3.0"


@pytest.fixture(scope="module")
def cfg():
    return default_config()


def _experiment(cfg, **exploration):
    """Algorithm 1's experiment as a 1 kHz log holds it, its force noisy."""
    ad = cfg.adaptation
    model = stage1_model(cfg.environment, ad)
    return sample_experiment(model.A, model.B, ad.K0, np.r_[0.0, 0.0, ad.z0],
                             duration=ad.intervals * ad.interval, sample_time=1e-3,
                             u_noise=0.01, seed=3, **exploration)


def test_the_exploration_keywords(cfg):
    ex = cfg.adaptation.exploration
    new = _experiment(cfg, exploration=ex)
    with pytest.warns(DeprecationWarning, match=f"{OLD}; give exploration=Exploration"):
        old = _experiment(cfg, amplitudes=ex.amplitudes, frequencies=ex.frequencies)
    for a, b in zip(new, old, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(TypeError, match="give exploration only"):
        _experiment(cfg, exploration=ex, amplitudes=ex.amplitudes, frequencies=ex.frequencies)
    with pytest.raises(ValueError, match="exploration"):  # not an Exploration: refused
        _experiment(cfg, exploration=(ex.amplitudes, ex.frequencies))
    from hiac_design import simulate_data

    ad = cfg.adaptation
    model = stage1_model(cfg.environment, ad)
    args = (model.A, model.B, ad.K0, np.r_[0.0, 0.0, ad.z0])
    d_new = simulate_data(*args, exploration=ex, interval=0.01, intervals=5)
    with pytest.warns(DeprecationWarning, match=OLD):
        d_old = simulate_data(*args, amplitudes=ex.amplitudes, frequencies=ex.frequencies,
                              interval=0.01, intervals=5)
    np.testing.assert_array_equal(d_new.I_xx, d_old.I_xx)


def test_the_log_bias_keywords(cfg):
    from hiac_design.stage1.from_log import LogBiases, learn_from_samples

    t, xi, u = _experiment(cfg, exploration=cfg.adaptation.exploration)
    other = u + 0.02
    new = learn_from_samples(cfg.environment, cfg.adaptation, t, xi, u, bootstrap=5,
                             biases=LogBiases(other_input=other, other_source="the command"))
    with pytest.warns(DeprecationWarning, match=f"{OLD}; give biases=LogBiases"):
        old = learn_from_samples(cfg.environment, cfg.adaptation, t, xi, u, bootstrap=5,
                                 other_input=other, other_source="the command")
    np.testing.assert_array_equal(new.result.K, old.result.K)
    np.testing.assert_array_equal(new.K_other, old.K_other)
    np.testing.assert_array_equal(new.trust.K_spread, old.trust.K_spread)
    assert new.other_source == old.other_source == "the command"


def test_the_tuning_keywords(cfg):
    from hiac_design import TuneSearch, tune_inner_loop

    axis = resolve(cfg).axes[0]
    run = {"horizon": 0.1, "stiffness": (100.0, 200.0)}
    new = tune_inner_loop(cfg.environment, cfg.adaptation, axis, **run,
                          search=TuneSearch(design_points=1, check_points=2, rounds=1, coarse=0))
    with pytest.warns(DeprecationWarning, match=f"{OLD}; give search=TuneSearch"):
        old = tune_inner_loop(cfg.environment, cfg.adaptation, axis, **run, design_points=1,
                              check_points=2, rounds=1, coarse=0)
    assert (new.Lp, new.Lv, new.worst_J2) == (old.Lp, old.Lv, old.worst_J2)
    with pytest.raises(TypeError, match="give search only"):
        tune_inner_loop(cfg.environment, cfg.adaptation, axis, **run, search=TuneSearch(),
                        rounds=1)


def test_the_robot_pose_keywords(cfg):
    from hiac_design.robots import TwoLinkArm
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.validate import validate_linear_model

    arm = TwoLinkArm()
    q0 = arm.inverse_kinematics((-0.9, 0.5))
    axis = resolve(cfg).axes[0]
    run = {"stiffness": [150.0], "alphas": [0.5], "horizon": 2.0}
    new = validate_linear_model(RobotSetup.of(arm, q0=q0, task_axis="X"), axis,
                                cfg.environment, cfg.adaptation, **run)
    with pytest.warns(DeprecationWarning, match=f"{OLD}; give robot=RobotSetup.of"):
        old = validate_linear_model(arm, axis, cfg.environment, cfg.adaptation, q0=q0,
                                    task_axis="X", **run)
    np.testing.assert_array_equal(new.J2_robot, old.J2_robot)
    np.testing.assert_array_equal(new.spectral_radius_robot, old.spectral_radius_robot)
    assert new.axis == old.axis
    with pytest.raises(TypeError, match="RobotSetup and pose keywords"):
        validate_linear_model(RobotSetup.of(arm), axis, cfg.environment, cfg.adaptation,
                              q0=q0, **run)
