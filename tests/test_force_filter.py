"""The controller's force filter y_k = a F̂_k + (1 − a) y_k−1 (docs/models.md, the controllers
people run): a linear state, exact in the evaluator.

Independent references: the sample-by-sample loop (plain floats, the filter written the way
ros2_controllers' ``exponentialSmoothing`` is), the loop-built period map, libfranka's
low-pass gain formula written out here, and the two-link arm in the loop.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hiac_design import ParameterError, default_config, lqr_axes, resolve
from hiac_design.config import config_from_dict
from hiac_design.stage2.implementation import evaluate_batch, loop_period_map, simulate_loop

from .conftest import PAPER_STIFFNESS

CONVENTIONS = list(itertools.product(("before-command", "after-command"),
                                     ("zoh", "semi-implicit-euler", "rk4")))


def _loop_rho(axis, alpha):
    return float(np.max(np.abs(np.linalg.eigvals(loop_period_map(axis, alpha)))))


@pytest.mark.parametrize(("force_sampling", "plant"), CONVENTIONS)
@pytest.mark.parametrize("d", [1, 6])
def test_a_filtered_loop_equals_its_loop(force_sampling, plant, d):
    """J2 (relative) and ρ (absolute) of the evaluator against the loop to 1e-9 with a force
    filter, for the paper's three environments at α = 0, 0.35, 0.5, 1 (J2 on 0.1 s: five
    periods, both phases)."""
    cfg = default_config()
    base = resolve(cfg).axes[0].with_(force_sampling=force_sampling, plant=plant,
                                      force_delay_samples=d,
                                      force_filter=0.2)
    axes = lqr_axes(cfg.environment, cfg.adaptation, base, sorted(PAPER_STIFFNESS.values()))
    alphas = [0.0, 0.35, 0.5, 1.0]
    ev = evaluate_batch(axes, alphas, horizon=0.1)
    for i, axis in enumerate(axes):
        assert axis.state_dim == 6 + d  # the filter's output is a state of the loop
        for j, a in enumerate(alphas):
            ref = simulate_loop(axis, a, horizon=0.1).J2
            assert abs(ev.J2_raw[i, j] - ref) <= 1e-9 * ref
            assert abs(ev.spectral_radius[i, j] - _loop_rho(axis, a)) <= 1e-9


def test_no_filter_reproduces_the_unfiltered_numbers_exactly():
    """a = 1 given in the configuration is the model without a filter, bit for bit (no state
    is added); a just below 1 is continuous with it."""
    cfg = default_config()
    plain = resolve(cfg).axes[0]
    one = resolve(config_from_dict({**cfg.to_dict(), "implementation": {
        **cfg.to_dict()["implementation"], "force_filter": 1.0}})).axes[0]
    assert one.force_filter == 1.0 and one.state_dim == plain.state_dim
    alphas = np.arange(21) / 20
    e0, e1 = (evaluate_batch([a], alphas, horizon=1.0) for a in (plain, one))
    assert np.array_equal(e0.J2_raw, e1.J2_raw)
    assert np.array_equal(e0.spectral_radius, e1.spectral_radius)
    near = evaluate_batch([plain.with_(force_filter=1 - 1e-10)], alphas, horizon=1.0)
    np.testing.assert_allclose(near.J2_raw, e0.J2_raw, rtol=1e-6)
    np.testing.assert_allclose(near.spectral_radius, e0.spectral_radius, atol=1e-8)


def test_the_filter_is_exponential_smoothing():
    """A measured force held at 1 N from rest reaches the controller as 1 − (1 − a)^(k+1),
    ros2_controllers' exponential smoothing (checked on the loop's own filter state, d = 0)."""
    cfg = default_config()
    ax = resolve(cfg).axes[0].with_(force_delay_samples=0, force_filter=0.25)
    from hiac_design.stage2.implementation.loop import _Loop, _LoopState

    loop = _Loop(ax)
    st = _LoopState(0.0, 0.0, 0.0, 0.0, 0.0, [], 0.0)
    z = np.zeros(ax.Ur.shape[0])
    ys = []
    for _ in range(6):  # the force held at 1 N: the filter's output rises geometrically
        st = loop.step(st, 1.0, z, impedance=True)
        ys.append(st.filtered)
    np.testing.assert_allclose(ys, 1 - 0.75 ** np.arange(1, 7), rtol=0, atol=1e-15)


def test_the_cutoff_gives_libfrankas_gain():
    """``force_filter_cutoff = f_c`` is libfranka's first-order low-pass:
    gain = t_s / (t_s + 1 / (2π f_c)) (franka/lowpass_filter.h), at any sample time, for a
    cutoff below libfranka's kMaxCutoffFrequency (1000 Hz at 1 kHz: 1/t_s), from which
    libfranka applies no filter (refused: leave the key out)."""
    cfg = default_config().to_dict()
    for ts, fc in ((1e-3, 100.0), (1e-3, 10.0), (1e-3, 999.0), (2e-3, 400.0)):
        im = {**cfg["implementation"], "sample_time": ts, "force_filter_cutoff": fc}
        c = config_from_dict({**cfg, "implementation": im,
                          "switching": {**cfg["switching"], "period": 20 * ts}})
        gain = ts / (ts + (1.0 / (2.0 * np.pi * fc)))
        assert resolve(c).axes[0].force_filter == pytest.approx(gain, rel=1e-15)
        assert c.implementation.conventions["force_filter"] == pytest.approx(gain, rel=1e-15)
    for ts, fc in ((1e-3, 1000.0), (1e-3, 5000.0), (2e-3, 500.0)):
        im = {**cfg["implementation"], "sample_time": ts, "force_filter_cutoff": fc}
        with pytest.raises(ParameterError, match="kMaxCutoffFrequency"):
            config_from_dict({**cfg, "implementation": im,
                              "switching": {**cfg["switching"], "period": 20 * ts}})


@pytest.mark.parametrize(("key", "value", "says"), [
    ("force_filter", 0.0, "force_filter"), ("force_filter", 1.5, "force_filter"),
    ("force_filter", float("nan"), "force_filter"),
    ("force_filter_cutoff", -3.0, "force_filter_cutoff"),
])
def test_a_bad_filter_is_refused_naming_the_key(key, value, says):
    cfg = default_config().to_dict()
    with pytest.raises(ParameterError, match=says):
        config_from_dict({**cfg, "implementation": {**cfg["implementation"], key: value}})


def test_both_filter_keys_are_refused():
    cfg = default_config().to_dict()
    im = {**cfg["implementation"], "force_filter": 0.5, "force_filter_cutoff": 30.0}
    with pytest.raises(ParameterError, match="not both"):
        config_from_dict({**cfg, "implementation": im})


def test_a_filter_on_the_arm_agrees_with_the_linear_model():
    """The two-link arm in the loop (no Coulomb friction) under a force filter a = 0.3: α* of
    the arm and of the linear model agree within one grid step in the paper's three
    environments, and every verdict a 2 s run can decide agrees; the filter changes the
    arm's J2 (it is applied)."""
    from hiac_design.robots.two_link import TwoLinkArm
    from hiac_design.robots.validate import validate_linear_model

    cfg = default_config()
    base = resolve(cfg).axes[0]
    arm = TwoLinkArm(joint_coulomb_friction=0.0)
    v = validate_linear_model(arm, base.with_(force_filter=0.3), cfg.environment,
                              cfg.adaptation, horizon=2.0, target=cfg.target)
    assert np.all(np.abs(v.alpha_opt_linear - v.alpha_opt_robot) <= 1.0 / base.N + 1e-12)
    assert np.all(v.verdicts_agree)
    plain = validate_linear_model(arm, base, cfg.environment, cfg.adaptation, horizon=2.0,
                                  target=cfg.target)
    both = np.isfinite(v.J2_robot) & np.isfinite(plain.J2_robot)
    assert both.any() and np.max(np.abs(v.J2_robot[both] / plain.J2_robot[both] - 1)) > 0.05


def test_the_docs_filter_table_matches_the_computation():
    """docs/controllers.md's table of how the filter moves α* and ρ, recomputed: α* (the
    stable minimum of J2 over 2 s), ρ at α = 1, and the largest stable α at k_e = 1000."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "controllers.md").read_text()
    rows = re.findall(r"^\| ([\d.]+)(?: \([^)]*\))? \| ([\d.]+), ([\d.]+) \| ([\d.]+), ([\d.]+) "
                      r"\| ([\d.]+), ([\d.]+) \|$", text, flags=re.M)
    assert len(rows) == 4
    cfg = default_config()
    base = resolve(cfg).axes[0]
    alphas = np.arange(21) / 20
    for row in rows:
        a, (s1, r1, s2, r2, s3, top) = float(row[0]), map(float, row[1:])
        axes = lqr_axes(cfg.environment, cfg.adaptation, base.with_(force_filter=a),
                        [20.0, 150.0, 1000.0])
        ev = evaluate_batch(axes, alphas, horizon=2.0)
        best = [alphas[int(np.nanargmin(ev.J2[i]))] for i in range(3)]
        assert best == [s1, s2, s3], a
        assert ev.spectral_radius[0, -1] == pytest.approx(r1, abs=5e-4)
        assert ev.spectral_radius[1, -1] == pytest.approx(r2, abs=5e-4)
        assert alphas[np.isfinite(ev.J2[2])].max() == top
