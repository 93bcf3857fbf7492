"""Stage 1 that learns on a robot (docs/adp.md, "On a robot").

Independent references: the ARE's K* solved here by scipy (the learning never sees it), the
force the plant itself applied (the trace's F_e, before any delay, noise or filter) for the
measured input (18), the published least squares (15) for the estimators on exact data, and,
for the instrumental estimator, systems drawn at random whose ARE is solved here.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hiac_design import (
    adapt_impedance,
    data_from_samples,
    default_config,
    learn,
    load_config,
    sample_experiment,
    stage1_model,
)
from hiac_design.exceptions import HiacError, ParameterError, RankConditionError
from hiac_design.params import Exploration
from hiac_design.stage1.trust import SPREAD_LIMIT

ROOT = __import__("pathlib").Path(__file__).parent.parent


def _are_gain(cfg):
    """K* = R⁻¹ Bᵀ P of the stage-1 model (22)–(24), solved here by scipy."""
    m = stage1_model(cfg.environment, cfg.adaptation)
    P = sla.solve_continuous_are(m.A, m.B, m.Q, m.R)
    return np.linalg.solve(m.R, m.B.T @ P)


def _adp(argv, capsys):
    from hiac_design.cli import main

    code = main([*argv, "--json", "--quiet"])
    out, err = capsys.readouterr()
    assert code in (0, 1), err
    return code, json.loads(out)


def _with(tmp_path, path: str, old: str, new: str) -> str:
    """A copy of ``path`` (from the repository root) with one line replaced."""
    text = (ROOT / path).read_text()
    assert old in text
    p = tmp_path / "c.toml"
    p.write_text(text.replace(old, new, 1))
    return str(p)


# --- the measured input (18) -----------------------------------------------------------------


@pytest.mark.parametrize(("sampling", "delay", "a_f"), [
    ("before-command", 6, 1.0), ("before-command", 2, 0.4), ("after-command", 3, 0.7)])
def test_the_measured_input_is_the_force_the_environment_met(sampling, delay, a_f):
    """u_j of (18) from what the controller read (the force delayed, filtered) equals, to
    round-off, the same formula on the force the plant applied at hold j — the trace's F_e,
    before the sensor's delay and the controller's filter — so the alignment and the filter's
    inversion are exact; and it differs from the command (what the estimated model, friction
    and the Jacobian's noise made of it)."""
    import dataclasses

    from hiac_design import resolve
    from hiac_design.robots.adaptation import adapt_on_robot, input_shift, measured_input
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.two_link import TwoLinkArm

    cfg = load_config(str(ROOT / "examples" / "two_link.toml"))
    ad = dataclasses.replace(cfg.adaptation, intervals=20, transition_time=0.05)
    axis = resolve(cfg).axes[0].with_(force_delay_samples=delay, force_sampling=sampling,
                                      force_filter=a_f)
    r = adapt_on_robot(RobotSetup.of(TwoLinkArm()), axis, ad, horizon=0.3)
    shift = input_shift(ad, force_delay_samples=delay, force_sampling=sampling)
    assert shift == delay + (sampling == "before-command")
    Hd, ts = float(ad.virtual_inertia[0, 0]), 1e-3
    xd = r.xi[0, :, 0]
    u = measured_input(r.force_read[0], xd, shift=shift, force_filter=a_f,
                       virtual_inertia=Hd, sample_time=ts)
    # the force of hold j: F_e at its end (t_j+1⁻) sampled before the command, at its start
    # (t_j⁺) after it
    Fe = r.force[0, 1:] if sampling == "before-command" else r.force[0]
    truth = Fe[:u.size] - Hd * np.diff(xd)[:u.size] / ts
    np.testing.assert_allclose(u, truth, rtol=0, atol=1e-9 * np.abs(truth).max())
    assert np.abs(u - r.u[0, :u.size]).max() > 1e-3 * np.abs(u).max()


def test_the_measured_input_without_alignment_reads_the_force_of_its_sample():
    import dataclasses

    from hiac_design.robots.adaptation import input_shift

    ad = dataclasses.replace(default_config().adaptation, align_delay=False)
    assert input_shift(ad, force_delay_samples=6, force_sampling="before-command") == 0


def test_bad_stage_1_keys_are_refused_by_name(tmp_path, capsys):
    from hiac_design.cli import main

    for line, key in (('estimator = "ls"', "adaptation.estimator"),
                      ('input_source = "force"', "adaptation.input_source"),
                      ("align_delay = 1", "adaptation.align_delay")):
        p = tmp_path / "a.toml"
        p.write_text(f"[adaptation]\n{line}\n")
        assert main(["adp", str(p)]) == 2
        err = capsys.readouterr().err
        assert key in err and err.count("\n") == 1, err
    assert main(["adp", "--effects"]) == 2
    assert "--effects" in capsys.readouterr().err


# --- acceptance on the two robots -----------------------------------------------------------


def test_the_table_i_arm_learns_within_5_percent_with_everything_on(capsys):
    """examples/two_link.toml (force and Jacobian noise, joint friction, the 6-sample delay,
    the 95 % model): K within 5 % of the ARE's K* of the arm's axis, the stated spread at
    least the error, trusted (exit 0); every effect alone within 2 %, each trusted too."""
    path = str(ROOT / "examples" / "two_link.toml")
    code, out = _adp(["adp", path, "--robot", "two-link", "--effects"], capsys)
    K_star = _are_gain(load_config(path))
    K = np.asarray(out["K"])
    err = np.linalg.norm(K - K_star) / np.linalg.norm(K_star)
    assert out["relative_error"] == pytest.approx(err, rel=1e-9)
    assert code == 0 and out["trust"]["trustworthy"] is True
    assert err < 0.05 and err <= max(out["trust"]["spread"].values()) <= SPREAD_LIMIT
    assert out["input"]["source"] == "measured" and out["input"]["force_shift"] == 7
    assert out["estimator"]["name"] == "least-squares"
    eff = {e["effect"]: e for e in out["effects"]}
    assert set(eff) == {"none (excitation and the estimated model)", "force noise",
                        "joint friction", "force delay"}
    for e in eff.values():
        assert e["relative_error"] is not None and e["relative_error"] < 0.02, e
        assert e["relative_error"] <= e["spread"] <= SPREAD_LIMIT, e


@pytest.mark.slow
def test_a_trusted_result_lies_within_its_spread_on_the_table_i_arm():
    """The Table I arm (examples/two_link.toml: noise, friction, the delay, the 95 % model) at
    20, 150 and 1000 N/m over 5 noise seeds: every trustworthy K is within its stated bound of
    the ARE's K* (solved here by scipy), and each component's interval contains K*'s. The
    bootstrap alone does not see the force's sampling: its interval misses K*'s C_d at
    1000 N/m (the spring read half a sample late is a damping k_e t_s/2), so the bound must
    hold the bias, and the bias must be what the sampling predicts: the learned C_d sits
    between K*'s and K*'s of the environment with that extra damping (scipy, here)."""
    import dataclasses

    from hiac_design import resolve
    from hiac_design.robots.adaptation import adapt_on_robot, exploration_time

    cfg = load_config(str(ROOT / "examples" / "two_link.toml"))
    design, ad = resolve(cfg), cfg.adaptation
    axis = design.axes[0]
    ks = [20.0, 150.0, 1000.0]
    horizon = exploration_time(ad, axis.ts) + ad.transition_time + 0.5
    trusted, missed_by_bootstrap = 0, 0
    for seed in range(5):
        r = adapt_on_robot(design.robot.with_(seed=seed), axis, ad, stiffness=ks,
                           horizon=horizon)
        for i, k in enumerate(ks):
            env = dataclasses.replace(cfg.environment, stiffness=k)
            K_star = _are_gain(cfg.replace(environment=env))[0]
            tr = r.trust(i)
            if tr is None or not tr.trustworthy:
                continue
            trusted += 1
            err = np.linalg.norm(r.K[i] - K_star) / np.linalg.norm(K_star)
            assert err <= tr.bound <= SPREAD_LIMIT, (seed, k, err, tr.bound)
            lo, hi = tr.K_interval[:, 0]
            assert np.all((lo <= K_star) & (K_star <= hi)), (seed, k, lo, K_star, hi)
            blo, bhi = tr.K_spread[:, 0]
            missed_by_bootstrap += not (blo[0] <= K_star[0] <= bhi[0])
            if k == 1000.0:  # the bias is the sampling's: C_m + k_e t_s / 2
                shifted = dataclasses.replace(env, damping=1.0 + 0.5 * k * axis.ts)
                K_seen = _are_gain(cfg.replace(environment=shifted))[0]
                shift = K_seen[0] - K_star[0]  # what the sampling alone moves C_d by
                assert abs(r.K[i, 0] - K_seen[0]) < 0.15 * abs(shift), (r.K[i, 0], K_seen,
                                                                        K_star)
                assert tr.spread["force_sampling"] > 0.01
    # 1000 N/m is trusted on every seed, 150 N/m on 3 of 5 (a half or too many resamples
    # not learnable), 20 N/m on none (docs/adp.md): what is trusted is tested above
    assert trusted >= 8
    assert missed_by_bootstrap >= 5  # the bias is real: the bootstrap's interval misses it


def test_the_commanded_input_keeps_the_table_it_had(tmp_path, capsys):
    """``input_source = "commanded"`` learns from u = −K ξ + v, as the toolbox did before:
    the arm's table of docs/adp.md ("before"), exit 1, the contributor named."""
    path = _with(tmp_path, "examples/two_link.toml", "[adaptation]\n",
                 '[adaptation]\ninput_source = "commanded"\n')
    code, out = _adp(["adp", path, "--robot", "two-link"], capsys)
    assert code == 1 and out["trust"]["trustworthy"] is False
    assert out["input"]["source"] == "commanded"
    eff = {e["effect"]: e for e in out["effects"]}
    ideal = eff["none (excitation and the estimated model)"]
    assert round(out["relative_error"], 3) == 0.186
    assert round(ideal["relative_error"], 4) == 0.0065 and round(ideal["spread"], 3) == 0.021
    assert round(eff["force noise"]["relative_error"], 3) == 0.146
    assert eff["force noise"]["spread"] is None  # unbounded (null in JSON)
    assert eff["joint friction"]["relative_error"] is None
    assert eff["joint friction"]["failure"] == "learning" and out["failure"] is None
    assert round(eff["force delay"]["relative_error"], 4) == 0.0146
    assert out["largest_contributor"] == "joint friction"


def test_the_panda_with_noise_learns_within_10_percent(tmp_path, capsys):
    """examples/panda.toml with the force and Jacobian noise of (63) on (σ = 0.1): K within
    10 % of the ARE's K* of the Panda's axis, within its stated spread, trusted; with the
    commanded input it learns nothing, and says so."""
    from hiac_design import resolve
    from hiac_design.design import robot_of

    p = _with(tmp_path, "examples/panda.toml", "\nnoise_std = 0.0\n", "\nnoise_std = 0.1\n")
    code, out = _adp(["adp", p, "--robot", "urdf"], capsys)
    cfg = load_config(p)
    K_star = _are_gain(cfg)
    err = np.linalg.norm(np.asarray(out["K"]) - K_star) / np.linalg.norm(K_star)
    assert code == 0 and out["trust"]["trustworthy"] is True and out["noise_std"] == 0.1
    assert err < 0.10 and err <= max(out["trust"]["spread"].values())
    assert out["input"]["force_shift"] == 2  # 1 sample of delay, sampled before the command
    setup = robot_of(cfg.robot, contact=cfg.environment.contact)
    import dataclasses

    r = setup.adapt(dataclasses.replace(cfg.adaptation, input_source="commanded"),
                    cfg.environment, resolve(cfg).axes[0], horizon=4.5)
    assert r.results[0] is None and r.failures[0].value == "learning"


# --- the estimators --------------------------------------------------------------------------


@pytest.mark.parametrize("stiffness", [20.0, 150.0, 1000.0])
def test_on_exact_data_every_estimator_gives_the_same_K(stiffness):
    """The exact data of (13): the instrumental estimate equals least squares' (Algorithm 1 as
    published) to 1e-9, both the ARE's K* (scipy) to 1e-9, iterate by iterate."""
    import dataclasses

    cfg = default_config()
    cfg = cfg.replace(environment=dataclasses.replace(cfg.environment, stiffness=stiffness))
    K_star = _are_gain(cfg)
    ls = adapt_impedance(cfg.environment, cfg.adaptation)
    iv = adapt_impedance(cfg.environment,
                         dataclasses.replace(cfg.adaptation, estimator="instrumental"))
    assert iv.result.estimator == "instrumental" and iv.result.intervals_used == 197
    assert ls.result.intervals_used == 200
    assert len(iv.result.iterations) == len(ls.result.iterations)
    for a, b in zip(ls.result.iterations, iv.result.iterations, strict=True):
        assert np.linalg.norm(a - b) <= 1e-9 * np.linalg.norm(a)
    for K in (ls.result.K, iv.result.K):
        assert np.linalg.norm(K - K_star) <= 1e-9 * np.linalg.norm(K_star)


def test_the_instrumental_estimator_needs_intervals_with_instruments():
    cfg = default_config()
    ad, m = cfg.adaptation, stage1_model(cfg.environment, cfg.adaptation)
    t, xi, u = sample_experiment(m.A, m.B, ad.K0, np.r_[0.0, 0.0, ad.z0],
                                 exploration=ad.exploration, duration=0.2,
                                 sample_time=1e-3)
    data = data_from_samples(t, xi, u, interval=0.01)
    with pytest.raises(RankConditionError, match="instrumental") as exc:
        learn(data, m.Q, m.R, ad.K0, estimator="instrumental")
    assert exc.value.parameter == "exploration"
    with pytest.raises(ParameterError, match="least-squares, instrumental"):
        learn(data, m.Q, m.R, ad.K0, estimator="ols")


def test_a_subset_of_intervals_keeps_its_own_instruments():
    """The bootstrap and the halves resample intervals: each keeps the data of its own
    intervals j − 2 and j − 3, not its new neighbours'."""
    cfg = default_config()
    res = adapt_impedance(cfg.environment, cfg.adaptation)
    d = res.data
    idx = np.array([10, 3, 3, 150, 7])
    s = d.subset(idx)
    np.testing.assert_array_equal(s.instruments, d.instruments[idx])
    q = d.instruments.shape[1] // 2
    np.testing.assert_array_equal(s.instruments[0, :d.delta_xx.shape[1]], d.delta_xx[8])
    np.testing.assert_array_equal(s.instruments[0, q:q + d.delta_xx.shape[1]], d.delta_xx[7])
    # the first intervals have no lagged data: j < 2 none, j = 2 only that of interval 0
    assert np.isnan(d.instruments[:2]).all() and np.isnan(d.instruments[2, q:]).all()
    np.testing.assert_array_equal(d.instruments[2, :d.delta_xx.shape[1]], d.delta_xx[0])


def _random_system(draw):
    """A random controllable 2-state system, and a sum of four sines of distinct frequencies
    (0.4 rad/s apart at least) as the exploration."""
    m = 2
    A = np.array(draw(st.lists(st.floats(-2, 2), min_size=m * m, max_size=m * m))).reshape(m, m)
    B = np.array(draw(st.lists(st.floats(0.5, 1.5), min_size=m, max_size=m)))[:, None]
    B *= np.array(draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=m, max_size=m)))[:, None]
    assume(np.linalg.cond(np.hstack([B, A @ B])) < 1e2)  # well controllable
    amps = np.array(draw(st.lists(st.floats(1, 3), min_size=4, max_size=4)))[None]
    gaps = draw(st.lists(st.floats(0.4, 1.5), min_size=4, max_size=4))
    freqs = np.cumsum(gaps)[None] + 0.1
    return A, B, amps, freqs


def test_instrumental_error_shrinks_with_the_horizon_and_least_squares_does_not():
    """On 30 random linear systems with white noise (0.5 % of each state's RMS) on the
    samples of ξ (the regressors of (15)), 10 s and 80 s of data, three noise draws each:
    the instrumental estimate's median error falls by more than half from 10 to 80 s (its
    bias does not stay), least squares' stays (or least squares fails); at 80 s the
    instrumental estimate is the better one on most systems. Across systems, not per system:
    on one system three draws are too few to order two small errors."""
    rows = []

    @settings(max_examples=36, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(st.data())
    def one(data):
        A, B, amps, freqs = _random_system(data.draw)
        Q, R = np.eye(2), np.eye(1)
        K0 = B.T @ sla.solve_continuous_are(A, B, 10 * Q, R)  # stabilising, not optimal
        K_star = B.T @ sla.solve_continuous_are(A, B, Q, R)
        ts, T = 0.01, 10.0
        t, xi, u = sample_experiment(A, B, K0, np.zeros(2), exploration=Exploration(amps, freqs),
                                     duration=8 * T, sample_time=ts)
        rms = np.sqrt((xi ** 2).mean(axis=0))
        seed = int(1e6 * abs(A[0, 0])) % 2**31
        err = {}
        for span in (T, 8 * T):
            n = round(span / ts) + 1
            for est in ("least-squares", "instrumental"):
                e = []
                for s in range(3):
                    rng = np.random.default_rng(seed + s)
                    noisy = xi[:n] + 0.005 * rms * rng.standard_normal((n, 2))
                    d = data_from_samples(t[:n], noisy, u[:n], interval=0.1)
                    try:
                        K = learn(d, Q, R, K0, estimator=est, threshold=1e-6,
                                  max_iterations=100).K
                        e.append(np.linalg.norm(K - K_star) / np.linalg.norm(K_star))
                    except HiacError:
                        e.append(np.inf)
                err[est, span] = float(np.median(e))
        rows.append(err)

    one()
    assert len(rows) >= 30
    iv = [r["instrumental", 80.0] / r["instrumental", 10.0] for r in rows
          if np.isfinite(r["instrumental", 10.0])]
    ls = [(r["least-squares", 80.0] / r["least-squares", 10.0]
           if np.isfinite(r["least-squares", 10.0]) else 1.0) for r in rows]
    better = np.mean([r["instrumental", 80.0] < r["least-squares", 80.0] for r in rows])
    assert len(iv) >= 20
    assert np.median(iv) < 0.5, sorted(iv)
    assert np.median(ls) > 0.7, sorted(ls)
    assert better >= 0.7
