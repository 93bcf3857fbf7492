"""Implementation model (docs/models.md): the fast exact evaluator against the plain
sample-by-sample loop, the duty-cycle map, and bad input.

Independent references: :func:`simulate_loop` (controller code, sample by sample) for J2;
the period map assembled column by column from that loop for ρ; the closed-form ZOH
determinant of FINDINGS F4 derived here from scratch.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hiac_design import ParameterError, axis_models, lqr_target, parse_config, resolve
from hiac_design.cli import main
from hiac_design.stage2.implementation import (
    AxisModel,
    evaluate_batch,
    loop_period_map,
    simulate_loop,
    snap_alpha,
    sweep_implementation,
)
from hiac_design.stage2.switched import classify

from .conftest import PAPER_STIFFNESS, TWO_DOF_TOML


def _loop_rho(axis, alpha):
    return float(np.max(np.abs(np.linalg.eigvals(loop_period_map(axis, alpha)))))


@pytest.mark.parametrize("ke", sorted(PAPER_STIFFNESS.values()))
@pytest.mark.parametrize("d", [0, 6])
@pytest.mark.parametrize("target_kind", ["section 4.2", "lqr"])
def test_fast_equals_loop_paper_environments(cfg, ke, d, target_kind):
    env = cfg.environment.with_stiffness(ke)
    target = (cfg.target if target_kind == "section 4.2"
              else lqr_target(env, cfg.adaptation).target.as_target())
    axis = axis_models(cfg, target)[0].with_(Gm=ke).with_(force_delay_samples=d)
    alphas = [0.0, 0.3, 0.55, 0.85, 1.0]
    ev = evaluate_batch([axis], alphas, horizon=2.0)
    for j, a in enumerate(alphas):
        ref = simulate_loop(axis, a, horizon=2.0)
        assert ev.J2_raw[0, j] == pytest.approx(ref.J2, rel=1e-9)
        assert ev.spectral_radius[0, j] == pytest.approx(_loop_rho(axis, a), rel=1e-9)


@st.composite
def random_axes(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    N = draw(st.sampled_from([4, 10, 20]))
    Ur = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 8.0], [0.0, -8.0, 0.0]])
    return AxisModel(
        robot_inertia=rng.uniform(0.5, 2.0), inertia_estimate=rng.uniform(0.5, 2.0),
        viscous_friction=rng.uniform(0.0, 1.0),
        Hm=rng.uniform(0.0, 0.5), Cm=rng.uniform(0.0, 5.0), Gm=rng.uniform(0.0, 1500.0),
        Hd=rng.uniform(0.5, 2.0), Cd=rng.uniform(1.0, 40.0), Kd=rng.uniform(5.0, 600.0),
        Kd_ref=rng.uniform(0.0, 500.0), Lp=10 ** rng.uniform(2, 6), Lv=rng.uniform(10.0, 600.0),
        sample_time=1e-3, force_delay_samples=draw(st.integers(0, 6)), N=N, Ur=Ur,
        Vr=np.array([1.0, 1.0, 0.0]),
        z0=np.array([1.0, 0.0, 1.0]), x_init=rng.uniform(-0.1, 0.1),
        desired_integrator=draw(st.sampled_from(["semi-implicit-euler", "explicit-euler"])))


@given(random_axes(), st.integers(0, 20), st.sampled_from([0.003, 0.2, 0.257, 0.29]))
def test_fast_equals_loop_random(axis, j, horizon):
    """Horizons with no whole period, whole groups of four periods, and leftovers of both."""
    alpha = min(j, axis.N) / axis.N  # on the grid, 0 and 1 included
    ev = evaluate_batch([axis], [alpha], horizon=horizon)
    ref = simulate_loop(axis, alpha, horizon=horizon)
    assert ev.J2_raw[0, 0] == pytest.approx(ref.J2, rel=1e-9)
    assert ev.spectral_radius[0, 0] == pytest.approx(_loop_rho(axis, alpha), rel=1e-9)
    # the certified verdict is the one the exact ρ gives
    assert ev.verdict[0, 0] == classify(ev.spectral_radius[0, 0])


def _mp_cost(G_imp, G_adm, X0, Ni, N, K, ts, ie):
    """J2 of the per-sample maps propagated sample by sample in 40-digit arithmetic."""
    import mpmath

    with mpmath.workdps(40):
        Gi, Ga = mpmath.matrix(G_imp.tolist()), mpmath.matrix(G_adm.tolist())
        y = mpmath.matrix(X0.tolist())
        J = mpmath.mpf(0)
        for k in range(K):
            J += (y[0] - y[ie]) ** 2
            y = (Gi if k % N < Ni else Ga) * y
        return float(J * ts / 2)


@pytest.mark.parametrize(("ke", "alpha"), [(150.0, 0.4), (1000.0, 0.15)])
def test_fast_evaluator_against_extended_precision(cfg, ke, alpha):
    """The loop agrees with the fast evaluator to ~1e-10 because both round (the loop
    forms x − x_ref of O(1) numbers). Against the same per-sample maps propagated in 40
    digits the fast evaluator is exact to ~1e-13: tracking coordinates, the doubling and
    the four-period quadratic forms lose nothing."""
    from hiac_design.stage2.implementation import initial_state, sample_maps

    env = cfg.environment.with_stiffness(ke)
    target = lqr_target(env, cfg.adaptation).target.as_target()
    axis = axis_models(cfg, target)[0].with_(Gm=ke)
    G_imp, G_adm, S = sample_maps([axis])
    _, Ni = snap_alpha(alpha, axis.N)
    ref = _mp_cost(G_imp[0], G_adm[0], initial_state([axis])[0], Ni, axis.N, 2000,
                   axis.ts, S + 3)
    got = evaluate_batch([axis], [alpha], horizon=2.0).J2_raw[0, 0]
    assert got == pytest.approx(ref, rel=1e-11)


def _cancellation(G_imp, G_adm, X0, Ni, N, periods, ie):
    """Σ_p |y_p|ᵀ|W||y_p| / Σ_p y_pᵀ W y_p for the period Gram matrix W: how much the
    quadratic form of the per-period errors cancels in these coordinates."""
    P_i = np.linalg.matrix_power(G_imp, Ni)
    rows = [np.linalg.matrix_power(G_imp, k)[ie] for k in range(Ni)]
    rows += [(np.linalg.matrix_power(G_adm, k) @ P_i)[ie] for k in range(N - Ni)]
    R = np.array(rows)
    W, Psi = R.T @ R, np.linalg.matrix_power(G_adm, N - Ni) @ P_i
    y, num, den = X0.copy(), 0.0, 0.0
    for _ in range(periods):
        num += np.abs(y) @ np.abs(W) @ np.abs(y)
        den += y @ W @ y
        y = Psi @ y
    return num / den


def test_tracking_coordinates_remove_the_cancellation(cfg):
    """The module's claim: in the original coordinates (with ε = x − x_ref as an output) the
    per-period quadratic form cancels by orders of magnitude; in tracking coordinates it
    does not, which is what lets the fast evaluator sum it by doubling."""
    from hiac_design._linalg import similarity_unimodular
    from hiac_design.stage2.implementation import (
        initial_state,
        sample_maps,
        tracking_transform,
    )

    env = cfg.environment.with_stiffness(150.0)
    target = lqr_target(env, cfg.adaptation).target.as_target()
    axis = axis_models(cfg, target)[0].with_(Gm=150.0)
    G_imp, G_adm, S = sample_maps([axis])
    X0 = initial_state([axis])[0]
    ie = S + 3
    T = tracking_transform(axis.d, 3)
    Ti, Ta = similarity_unimodular(G_imp, T)[0], similarity_unimodular(G_adm, T)[0]
    # original coordinates: append the output row ε = x − x_ref as an extra state
    D = G_imp.shape[1]

    def with_error_state(G):
        E = np.zeros((D + 1, D + 1))
        E[:D, :D] = G[0]
        E[D, :D] = G[0][0] - G[0][ie]
        return E

    Xe = np.append(X0, 0.0)
    for Ni in (12, 16):
        orig = _cancellation(with_error_state(G_imp), with_error_state(G_adm), Xe, Ni,
                             axis.N, 100, D)
        track = _cancellation(Ti, Ta, T @ X0, Ni, axis.N, 100, ie)
        assert track < 10
        assert orig > 1e4


def test_horizon_not_a_multiple_of_the_period(cfg):
    axis = axis_models(cfg, cfg.target)[0]
    ev = evaluate_batch([axis], [0.35], horizon=0.257)
    assert ev.J2_raw[0, 0] == pytest.approx(simulate_loop(axis, 0.35, horizon=0.257).J2, rel=1e-9)


def test_F4_zoh_pd_determinant():
    """F4 from scratch: PD loop on a double integrator under ZOH, r = m̂/m."""
    ts = 1e-3
    for Lp, Lv in [(1e6, 500.0), (2000.0, 1.4 * np.sqrt(2000.0)), (3e5, 100.0)]:
        for r in (0.5, 0.95, 1.0, 1.3):
            Phi = np.array([[1.0, ts], [0.0, 1.0]])
            Gam = np.array([ts**2 / 2, ts])
            cl = Phi - r * np.outer(Gam, [Lp, Lv])
            assert np.linalg.det(cl) == pytest.approx(1 - r * ts * Lv + r * ts**2 * Lp / 2,
                                                      rel=1e-12)
    # the paper's gains: det = 1 for every r (both eigenvalues on the unit circle)
    for r in (0.5, 0.95, 1.0, 1.3):
        cl = np.array([[1.0, ts], [0.0, 1.0]]) - r * np.outer([ts**2 / 2, ts], [1e6, 500.0])
        assert np.linalg.det(cl) == pytest.approx(1.0, abs=1e-12)
        assert np.abs(np.linalg.eigvals(cl)).max() == pytest.approx(1.0, abs=1e-6)


def test_admittance_is_not_stable_with_paper_gains(cfg):
    """F4/F5: at 1 kHz with the paper's L_p, L_v, admittance-heavy duty cycles fail."""
    axis = axis_models(cfg, cfg.target)[0]
    ev = evaluate_batch([axis], [0.0, 1.0], horizon=2.0)
    assert ev.verdict[0, 0] == 1
    assert ev.verdict[0, 1] != 1
    assert np.isnan(ev.J2[0, 1])  # divergent J2 is not a number passed off as a cost


def test_overflowing_loops_are_classified_by_eigenvalues(cfg):
    """L_p = 10⁸ at 1 kHz: ρ ~ 10³⁰ per period, so Ψ^256 overflows and proves nothing; the
    verdict then comes from the eigenvalues (no warning, no number passed off as a cost)."""
    axis = axis_models(cfg, cfg.target)[0].with_(Lp=1e8)
    ev = evaluate_batch([axis], [0.0, 0.5, 1.0], horizon=2.0)
    assert np.all(ev.verdict == -1)
    assert np.array_equal(ev.verdict, classify(ev.spectral_radius))
    assert ev.spectral_radius.min() > 1e20
    assert np.all(np.isnan(ev.J2))


def test_duty_map_alpha_star_does_not_increase_with_ke(cfg):
    dm = resolve(cfg).duty_map()
    # the certified verdicts (most cells decided without eigenvalues) equal the verdicts of
    # the exact spectral radii on the whole map
    assert np.array_equal(dm.verdict, classify(dm.spectral_radius))
    # F5: every admittance-heavy duty cycle (α >= 0.9) is unstable across the whole map.
    assert np.all(dm.verdict[:, dm.alpha >= 0.9 - 1e-12] == -1)
    order = np.argsort(dm.environment_stiffness)
    a = dm.alpha_opt[order]
    assert np.all(np.isfinite(a))
    assert np.all(np.diff(a) <= 1e-12)
    # α* is always a stable duty cycle and minimises J2 among the stable ones.
    for i in range(0, len(dm.desired_stiffness), 20):
        j = int(np.where(np.isclose(dm.alpha, dm.alpha_opt[i]))[0][0])
        assert dm.verdict[i, j] == 1
        stable = dm.verdict[i] == 1
        assert dm.J2[i, j] == pytest.approx(np.min(dm.J2[i][stable]))


def test_duty_map_entries_equal_the_loop(cfg):
    dm = resolve(cfg).duty_map(desired_stiffness=[60.0])
    ke = dm.environment_stiffness[0]
    env = cfg.environment.with_stiffness(ke)
    target = lqr_target(env, cfg.adaptation).target.as_target()
    axis = axis_models(cfg, target)[0].with_(Gm=ke)
    for j in (0, 7, 15):
        ref = simulate_loop(axis, dm.alpha[j], horizon=2.0).J2
        assert dm.J2[0, j] == pytest.approx(ref, rel=1e-9)


def test_implementation_sweep_matches_loop(cfg):
    res = sweep_implementation(axis_models(cfg, cfg.target),
                               grids={"alpha": [0.0, 0.5, 1.0], "delta": [0.01, 0.02]})
    axis = axis_models(cfg, cfg.target)[0]
    for i, a in enumerate([0.0, 0.5, 1.0]):
        for j, N in enumerate([10, 20]):
            ref = _loop_rho(axis.with_(N=N), a)
            assert float(res.spectral_radius[i, j]) == pytest.approx(ref, rel=1e-9)


def test_implementation_sweep_over_gains_delay_inertia(cfg):
    grids = {"Lp": [1e4, 1e6], "Lv": [100.0, 500.0], "Gm": [20.0, 1000.0], "d": [0, 6],
             "mhat_ratio": [0.9, 1.1], "alpha": [0.5]}
    res = sweep_implementation(axis_models(cfg, cfg.target), grids=grids)
    axis = axis_models(cfg, cfg.target)[0]
    pick = {"Lp": 0, "Lv": 1, "Gm": 1, "d": 0, "mhat_ratio": 1, "alpha": 0}
    ref = _loop_rho(axis.with_(Lp=1e4, Lv=500.0, Gm=1000.0, force_delay_samples=0,
                               inertia_estimate=1.1), 0.5)
    assert float(res.spectral_radius.isel(pick)) == pytest.approx(ref, rel=1e-9)


def test_alpha_snapping():
    assert snap_alpha(0.33, 20) == (0.35, 13)
    assert snap_alpha(1.0, 20) == (1.0, 0)
    with pytest.raises(ParameterError, match=r"^alpha: "):  # its own argument
        snap_alpha(1.2, 20)
    # a configured duty cycle is refused at load, under its key: no engine sees it
    from hiac_design.config import parse_config

    with pytest.raises(ParameterError, match=r"^switching\.duty_cycle: "):
        parse_config("[switching]\nduty_cycle = 1.2\n")


def test_cli_cost_reports_snapped_alpha(capsys):
    assert main(["cost", "--alpha", "0.33", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["alpha"] == 0.35
    assert out["alpha_requested"] == 0.33
    assert out["J2"] > 0


def test_cli_cost_divergent_is_null(capsys):
    assert main(["cost", "--alpha", "1", "--json"]) == 1  # not usable
    out = json.loads(capsys.readouterr().out)
    assert out["J2"] is None
    assert out["spectral_radius"] > 1


def test_cli_duty_map_keys(capsys):
    assert main(["duty-map", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"desired_stiffness", "environment_stiffness", "alpha", "J2", "alpha_opt"} <= set(out)
    assert np.asarray(out["J2"], dtype=float).shape == (161, 21)
    assert any(v is None for row in out["J2"] for v in row)  # α near 1 diverges


@pytest.mark.parametrize(("text", "key"), [
    ("[switching]\nperiod = 0.0205\n", "switching.period"),
    ("[implementation]\nforce_delay_samples = -1\n", "implementation.force_delay_samples"),
    ("[implementation]\ninertia_estimate = -0.95\n", "implementation.inertia_estimate"),
    ("[implementation]\nsample_time = 0.003\n", "switching.period"),
])
def test_bad_implementation_input(capsys, tmp_path, text, key):
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        parse_config(text)
    p = tmp_path / "c.toml"
    p.write_text(text)
    assert main(["cost", str(p), "--alpha", "0.5"]) == 2
    assert key in capsys.readouterr().err


def test_sweep_bad_delta(cfg):
    with pytest.raises(ParameterError, match="delta"):
        sweep_implementation(axis_models(cfg, cfg.target), grids={"delta": [0.0205]}, alpha=0.5)
    with pytest.raises(ParameterError, match="d"):
        sweep_implementation(axis_models(cfg, cfg.target), grids={"d": [-1]}, alpha=0.5)


def test_nonlinear_loop_reduces_to_linear(cfg):
    """The nonlinear cross-check: with f_c = 0 and no noise the loop is the linear model;
    with them it differs, and the seeded noise is reproducible."""
    axis = axis_models(cfg, cfg.target)[0]
    lin = simulate_loop(axis, 0.5, horizon=0.4)
    ev = evaluate_batch([axis], [0.5], horizon=0.4)
    assert pytest.approx(ev.J2_raw[0, 0], rel=1e-9) == lin.J2
    nl1 = simulate_loop(axis, 0.5, horizon=0.4, coulomb_friction=0.1, force_noise_std=0.1, seed=7)
    nl2 = simulate_loop(axis, 0.5, horizon=0.4, coulomb_friction=0.1, force_noise_std=0.1, seed=7)
    assert nl1.J2 == nl2.J2
    assert pytest.approx(lin.J2, rel=1e-3) != nl1.J2


def test_rk4_plant_matches_zoh_without_friction(cfg):
    """The RK4 path of the nonlinear loop against the exact ZOH map (f_c → 0 limit)."""
    axis = axis_models(cfg, cfg.target)[0]
    tiny = simulate_loop(axis, 0.5, horizon=0.2, coulomb_friction=1e-300, rk4_steps=40)
    exact = simulate_loop(axis, 0.5, horizon=0.2)
    np.testing.assert_allclose(tiny.x, exact.x, rtol=1e-6, atol=1e-10)



def test_two_dof_implementation_is_the_worst_axis(tmp_path):
    """n-DOF with diagonal matrices: independent axes, ρ the maximum over them, J2 the sum."""
    from hiac_design import evaluate, load_config

    p = tmp_path / "two.toml"
    p.write_text(TWO_DOF_TOML)
    cfg2 = load_config(p)
    res = sweep_implementation(axis_models(cfg2, cfg2.target), grids={"alpha": [0.0, 0.5, 0.85]})
    axes = axis_models(cfg2, cfg2.target)
    for j, a in enumerate([0.0, 0.5, 0.85]):
        ref = max(_loop_rho(ax, a) for ax in axes)
        assert float(res.spectral_radius[j]) == pytest.approx(ref, rel=1e-9)
    r = evaluate(axes, 0.5, horizon=2.0)
    j2_fast, rho = r.J2, r.spectral_radius
    j2_loop = sum(simulate_loop(ax, 0.5, horizon=2.0).J2 for ax in axes)
    assert j2_fast == pytest.approx(j2_loop, rel=1e-9)
    assert rho == pytest.approx(max(_loop_rho(ax, 0.5) for ax in axes), rel=1e-9)


@pytest.mark.parametrize(("envs", "cells"), [(1, 1), (5, 7), (200, 1000)])
def test_chunking_does_not_change_the_numbers(cfg, envs, cells):
    """The cache chunking is bookkeeping only: any chunk sizes give the same map."""
    axes = [axis_models(cfg, lqr_target(cfg.environment.with_stiffness(k), cfg.adaptation,
                                        crosscheck=False).target.as_target())[0].with_(Gm=k)
            for k in np.linspace(20.0, 1000.0, 7)]
    alphas = np.arange(21) / 20
    ref = evaluate_batch(axes, alphas, horizon=2.0)
    ev = evaluate_batch(axes, alphas, horizon=2.0, envs_per_chunk=envs, cells_per_kernel=cells)
    np.testing.assert_allclose(ev.J2_raw, ref.J2_raw, rtol=1e-13)
    assert np.array_equal(ev.verdict, ref.verdict)
    with pytest.raises(ParameterError, match="cells_per_kernel"):
        evaluate_batch(axes, alphas, horizon=2.0, cells_per_kernel=0)


# values each field may be given, valid and not (AxisModel.with_ against dataclasses.replace)
_CHANGES = {
    "Gm": st.floats(-10.0, 1e4), "Hd": st.floats(-1.0, 10.0), "Hm": st.floats(-5.0, 5.0),
    "robot_inertia": st.floats(-5.0, 5.0), "inertia_estimate": st.floats(-1.0, 5.0),
    "Kd": st.floats(-5.0, 100.0), "N": st.integers(1, 60),
    "force_delay_samples": st.integers(-1, 8), "controller_substeps": st.integers(0, 3),
    "force_sampling": st.sampled_from(["before-command", "after-command", "never"]),
    "plant": st.sampled_from(["zoh", "rk4", "semi-implicit-euler", "euler"]),
    "force_filter": st.floats(-0.5, 1.5),
    "velocity_measurement": st.sampled_from(["sample", "backward-difference",
                                             "filtered-difference"]),
    "velocity_filter_cutoff": st.one_of(st.none(), st.floats(-10.0, 400.0)),
    "force_measurement": st.sampled_from(["sample", "antialias"]),
    "force_antialias_order": st.integers(0, 3),
    "force_antialias_cutoff": st.one_of(st.none(), st.floats(1.0, 400.0)),
    "controller": st.sampled_from(["hiac", "ros2-admittance", "cartesian-impedance"]),
    "downstream": st.sampled_from(["pd", "inverse-dynamics", "other"]),
}


@given(st.dictionaries(st.sampled_from(sorted(_CHANGES)), st.none(), min_size=1,
                       max_size=4).flatmap(
    lambda keys: st.fixed_dictionaries({k: _CHANGES[k] for k in keys})))
def test_with_is_replace_whatever_it_changes(changes):
    """``AxisModel.with_`` re-runs only the checks that read what it changes: on any change
    of up to four fields, valid or not, it gives what ``dataclasses.replace`` gives (which
    runs every check), the same fields or the same error."""
    import dataclasses

    from hiac_design import default_config

    axis = resolve(default_config()).axes[0]

    def outcome(make):
        try:
            new = make()
        except ParameterError as exc:
            return ("error", str(exc))
        return ("ok", {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                       for k, v in vars(new).items()})

    assert outcome(lambda: axis.with_(**changes)) == outcome(
        lambda: dataclasses.replace(axis, **changes))
