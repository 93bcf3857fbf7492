"""Implementation conventions (docs/models.md): force sampling, controller substeps, plant.

Independent references: the sample-by-sample loop (plain floats, written like controller
code: it shares no arithmetic with the row-built per-sample maps of the evaluator), the period
map assembled column by column from that loop, and — for the default convention — the
per-sample maps of the first release written out by hand (:func:`_first_release_maps`).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiac_design import ParameterError, default_config, lqr_axes, parse_config, resolve
from hiac_design.stage2.implementation import (
    AxisModel,
    evaluate_batch,
    loop_period_map,
    sample_maps,
    simulate_loop,
    snap_alpha,
)
from hiac_design.stage2.switched import DEFAULT_TOL, Verdict

from .conftest import PAPER_STIFFNESS

CONVENTIONS = list(itertools.product(("before-command", "after-command"),
                                     ("zoh", "semi-implicit-euler", "rk4")))


def _loop_rho(axis, alpha):
    return float(np.max(np.abs(np.linalg.eigvals(loop_period_map(axis, alpha)))))


def _loop_rhos(axis, alphas):
    """ρ for many α from the loop's one-sample maps of each phase (column by column, from
    the sample-by-sample loop), composed over the period's schedule."""
    one = axis.with_(N=1)
    G = {imp: loop_period_map(one, 0.0 if imp else 1.0) for imp in (True, False)}
    out = []
    for a in alphas:
        _, Ni = snap_alpha(a, axis.N)
        P = np.linalg.matrix_power(G[False], axis.N - Ni) @ np.linalg.matrix_power(G[True], Ni)
        out.append(float(np.max(np.abs(np.linalg.eigvals(P)))))
    return np.array(out)


@pytest.mark.parametrize(("force_sampling", "plant"), CONVENTIONS)
@pytest.mark.parametrize("M", [1, 10])
@pytest.mark.parametrize("d", [1, 6])
def test_each_convention_equals_its_loop(force_sampling, plant, M, d):
    """J2 (relative) and ρ (absolute) of the evaluator against the loop to 1e-9, for the
    paper's three environments (LQR targets) and all 21 duty cycles. J2 on 0.1 s (five
    periods, every sample and both phases); ρ from the loop's one-sample maps composed over
    the schedule, and from the whole loop-built period map at α = 0, 0.5, 1."""
    cfg = default_config()
    base = resolve(cfg).axes[0].with_(force_sampling=force_sampling, plant=plant,
                                      controller_substeps=M, force_delay_samples=d)
    axes = lqr_axes(cfg.environment, cfg.adaptation, base, sorted(PAPER_STIFFNESS.values()))
    alphas = np.arange(21) / 20
    ev = evaluate_batch(axes, alphas, horizon=0.1)
    for i, axis in enumerate(axes):
        np.testing.assert_allclose(ev.spectral_radius[i], _loop_rhos(axis, alphas), rtol=0,
                                   atol=1e-9)
        for j, a in enumerate(alphas):
            ref = simulate_loop(axis, a, horizon=0.1).J2
            assert abs(ev.J2_raw[i, j] - ref) <= 1e-9 * ref
            if j in (0, 10, 20):
                assert abs(ev.spectral_radius[i, j] - _loop_rho(axis, a)) <= 1e-9


def test_the_conventions_decide_admittance(cfg):
    """F8: with the exact hold and the force read before the command, pure admittance is
    unstable in all three environments; reading it after the command, running the
    controller 10x faster than the force loop, or a fixed-step simulator's plant each make
    it stable in the soft and medium environments."""
    base = resolve(cfg).axes[0]
    ks = [PAPER_STIFFNESS[k] for k in ("soft", "medium", "stiff")]

    def rho_admittance(**conv):
        axes = lqr_axes(cfg.environment, cfg.adaptation, base.with_(**conv), ks)
        return evaluate_batch(axes, [1.0], horizon=0.02).spectral_radius[:, 0]

    assert np.all(rho_admittance() > 1.5)
    for conv in ({"force_sampling": "after-command"}, {"controller_substeps": 10},
                 {"plant": "semi-implicit-euler"}, {"plant": "rk4"}):
        rho = rho_admittance(**conv)
        assert np.all(rho[:2] < 0.95), conv
        assert abs(rho[2] - 1) < 0.01, conv  # the stiff one near the boundary (Fig. 10)


def test_after_command_without_delay_is_refused():
    with pytest.raises(ParameterError, match="algebraic loop"):
        parse_config('[implementation]\nforce_delay_samples = 0\n'
                     'force_sampling = "after-command"\n')
    axis = resolve(default_config()).axes[0]
    with pytest.raises(ParameterError, match="force_sampling"):
        axis.with_(force_delay_samples=0, force_sampling="after-command")
    with pytest.raises(ParameterError, match="controller_substeps"):
        parse_config("[implementation]\ncontroller_substeps = 0\n")
    with pytest.raises(ParameterError, match="plant"):
        parse_config('[implementation]\nplant = "euler"\n')


def test_schedule_rounds_halves_up():
    """N_i = round((1 − α)N) with halves up: the odd sample goes to the impedance phase."""
    assert snap_alpha(0.5, 7) == (3 / 7, 4)
    assert snap_alpha(0.05, 30) == (1 / 30, 29)  # (1 − α)N = 28.5
    for N in (4, 7, 10, 20, 21):
        for j in range(N + 1):
            assert snap_alpha(j / N, N) == (j / N, N - j)
        for j in range(N):  # exactly between two grid points
            a = (j + 0.5) / N
            Ni = N - j  # (1 − a)N = N − j − 0.5 rounds up to N − j
            assert snap_alpha(a, N)[1] == Ni


# --- invariants across conventions (hypothesis) ---------------------------------------------


@st.composite
def axes_with_conventions(draw, *, min_delay: int = 0):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    d = draw(st.integers(max(min_delay, 0), 6))
    fs = draw(st.sampled_from(["before-command", "after-command"])) if d else "before-command"
    return AxisModel(
        robot_inertia=rng.uniform(0.5, 2.0), inertia_estimate=rng.uniform(0.5, 2.0),
        viscous_friction=rng.uniform(0.0, 1.0),
        Hm=rng.uniform(0.0, 0.5), Cm=rng.uniform(0.0, 5.0), Gm=rng.uniform(0.0, 1500.0),
        Hd=rng.uniform(0.5, 2.0), Cd=rng.uniform(1.0, 40.0), Kd=rng.uniform(5.0, 600.0),
        Kd_ref=rng.uniform(0.0, 500.0), Lp=10 ** rng.uniform(2, 6), Lv=rng.uniform(10.0, 600.0),
        sample_time=1e-3, force_delay_samples=d, N=draw(st.sampled_from([4, 10])),
        Ur=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 8.0], [0.0, -8.0, 0.0]]),
        Vr=np.array([1.0, 1.0, 0.0]), z0=np.array([1.0, 0.0, 1.0]),
        x_init=rng.uniform(-0.1, 0.1),
        desired_integrator=draw(st.sampled_from(["semi-implicit-euler", "explicit-euler"])),
        force_sampling=fs, controller_substeps=draw(st.sampled_from([1, 2, 5])),
        plant=draw(st.sampled_from(["zoh", "semi-implicit-euler", "rk4"])))


def _first_release_maps(axis: AxisModel) -> tuple[np.ndarray, np.ndarray]:
    """The per-sample maps of the first release (one controller evaluation per sample, exact
    hold, force read before the command), written out by hand entry by entry."""
    import scipy.linalg as sla

    a = axis
    d, q = a.d, a.Ur.shape[0]
    S = 5 + d
    D = S + q + 2
    iz, ir = S, S + q
    Mt = a.m + a.Hm
    E = sla.expm(np.array([[0, 1, 0], [-a.Gm / Mt, -(a.Cm + a.b) / Mt, 1 / Mt], [0, 0, 0]])
                 * a.ts)
    Ht = a.Hd + a.Hm
    Rm = np.zeros((2 + q, 2 + q))
    Rm[0, 1] = 1.0
    Rm[1, 0], Rm[1, 1] = -(a.Kd + a.Gm) / Ht, -(a.Cd + a.Cm) / Ht
    Rm[1, 2:] = a.Kd_ref * a.Vr / Ht
    Rm[2:, 2:] = a.Ur
    Eref = sla.expm(Rm * a.ts)
    fe = np.zeros(D)
    fe[0] = -a.Gm + a.Hm * a.Gm / Mt
    fe[1] = -a.Cm + a.Hm * (a.Cm + a.b) / Mt
    fe[4] = -a.Hm / Mt
    fhat = fe.copy() if d == 0 else np.eye(D)[S - 1]
    x0 = np.zeros(D)
    x0[iz:iz + q] = a.Vr
    e = np.eye(D)
    out = []
    for impedance in (True, False):
        if impedance:
            v = (fhat - a.Cd * e[1] - a.Kd * e[0] + a.Kd_ref * x0) / a.Hd
            acc = v + a.Lv * (e[1] - e[3]) + a.Lp * (e[0] - e[2])
        else:
            acc = (fhat - a.Cd * e[3] - a.Kd * e[2] + a.Kd_ref * x0) / a.Hd
            v = acc - a.Lv * (e[1] - e[3]) - a.Lp * (e[0] - e[2])
        fc = a.mhat * v - fhat
        G = np.zeros((D, D))
        G[0] = E[0, 0] * e[0] + E[0, 1] * e[1] + E[0, 2] * fc
        G[1] = E[1, 0] * e[0] + E[1, 1] * e[1] + E[1, 2] * fc
        G[3] = e[3] + a.ts * acc
        G[2] = e[2] + a.ts * G[3] if a.integrator == "semi-implicit-euler" else \
            e[2] + a.ts * e[3]
        G[4] = fc
        if d:
            G[5] = fe
            for j in range(1, d):
                G[5 + j, 5 + j - 1] = 1.0
        G[ir:ir + 2, ir:ir + 2] = Eref[:2, :2]
        G[ir:ir + 2, iz:iz + q] = Eref[:2, 2:]
        G[iz:iz + q, iz:iz + q] = Eref[2:, 2:]
        out.append(G)
    return out[0], out[1]


@settings(max_examples=200)
@given(axes_with_conventions())
def test_M1_zoh_before_command_reduces_to_the_default(axis):
    """With one controller evaluation per sample, the exact hold and the force read before
    the command, the general maps are the first release's (entry by entry, to rounding)."""
    axis = axis.with_(controller_substeps=1, plant="zoh", force_sampling="before-command")
    Gi, Ga, _ = sample_maps([axis])
    ref_i, ref_a = _first_release_maps(axis)
    for G, R in ((Gi[0], ref_i), (Ga[0], ref_a)):
        np.testing.assert_allclose(G, R, rtol=1e-12, atol=1e-12 * np.abs(R).max())


@settings(max_examples=200)
@given(axes_with_conventions(min_delay=1))
def test_after_command_differs_only_through_the_force_history(axis):
    """With d >= 1 and the same plant, reading the force after the command changes the
    newest force sample and nothing else: every other row of both per-sample maps is equal,
    and that row is F_e with the command of t_k in place of the previous one."""
    before = axis.with_(force_sampling="before-command")
    after = axis.with_(force_sampling="after-command")
    Gb, Ga = sample_maps([before]), sample_maps([after])
    for phase in (0, 1):
        diff = np.abs(Gb[phase][0] - Ga[phase][0]) > 0
        assert not diff[np.arange(diff.shape[0]) != 5].any()
        # newest force sample: F_e(x_k, ẋ_k, F_c,k) with F_c,k the row that drives the plant
        Mt = axis.m + axis.Hm
        row_b, row_a = Gb[phase][0][5], Ga[phase][0][5]
        if axis.substeps == 1 and axis.plant != "rk4":
            fc_k = Ga[phase][0][4]  # F_c,k (the held input) is the command of t_k
            expected = row_b - axis.Hm / Mt * (fc_k - np.eye(len(row_b))[4])
            np.testing.assert_allclose(row_a, expected, rtol=1e-9,
                                       atol=1e-9 * np.abs(expected).max())


@settings(max_examples=200)
@given(axes_with_conventions(), st.integers(0, 10))
def test_every_stable_verdict_has_rho_below_one_minus_tol(axis, j):
    alpha = min(j, axis.N) / axis.N
    ev = evaluate_batch([axis], [alpha], horizon=0.02)
    rho = _loop_rho(axis, alpha)
    if ev.verdict[0, 0] == Verdict.STABLE:
        assert rho < 1 - DEFAULT_TOL
    if rho < 1 - 2 * DEFAULT_TOL:
        assert ev.verdict[0, 0] == Verdict.STABLE


NONDEFAULT = """[implementation]
force_sampling = "after-command"
controller_substeps = 2
plant = "semi-implicit-euler"
force_filter = 0.5
"""


def test_every_command_echoes_the_conventions(tmp_path, capsys):
    """cost, duty-map, region, certify and simulate run under the configured conventions and
    say so; their numbers are those of the configured model (cost against the loop)."""
    import json

    from hiac_design.cli import main

    p = tmp_path / "conv.toml"
    p.write_text(NONDEFAULT)
    want = {"force_sampling": "after-command", "controller_substeps": 2,
            "plant": "semi-implicit-euler", "desired_integrator": "semi-implicit-euler",
            "force_filter": 0.5, "velocity_measurement": "sample", "force_measurement": "sample",
            "idealised": ["velocity_measurement", "force_measurement"]}
    for argv in (["cost", "--alpha", "0.5"], ["duty-map"],
                 ["region", "--model", "implementation", "--alpha", "0:1:3",
                  "--delta", "0.01:0.02:2"],
                 ["certify", "--model", "implementation", "--environment-stiffness", "20:150"],
                 ["simulate", "--alpha", "0.5"]):
        code = main([argv[0], str(p), *argv[1:], "--json"])
        out = json.loads(capsys.readouterr().out)
        assert code in (0, 1), argv
        assert out["conventions"] == want, argv
        if argv[0] == "cost":
            axis = resolve(parse_config(NONDEFAULT)).axes[0]
            assert out["J2"] == pytest.approx(simulate_loop(axis, 0.5, horizon=2.0).J2, rel=1e-9)
    # tuning needs maps affine in the gains: refused under RK4 or M > 1, with the reason
    assert main(["tune", str(p)]) == 2
    err = capsys.readouterr().err
    assert "affine" in err and "controller_substeps" in err


@pytest.mark.parametrize(("force_sampling", "plant"), CONVENTIONS)
@pytest.mark.parametrize("M", [1, 3])
def test_a_constant_disturbance_force_equals_its_loop(force_sampling, plant, M):
    """A constant force the controller does not compensate (a robot's gravity-estimate
    error) is a constant state of the exosystem feeding the plant: the evaluator's J2 equals
    the sample-by-sample loop's to 1e-9 under every convention, it leaves ρ unchanged (it
    does not feed back), and it changes J2 (impedance control leaves it as an offset)."""
    cfg = default_config()
    base = resolve(cfg).axes[0].with_(force_sampling=force_sampling, plant=plant,
                                      controller_substeps=M,
                                      force_delay_samples=2)
    alphas = np.array([0.0, 0.3, 0.7])
    for k in (20.0, 1000.0):
        plain = base.with_(Gm=k)
        pushed = plain.with_constant_force(-0.7)
        ev, ev0 = (evaluate_batch([a], alphas, horizon=0.3) for a in (pushed, plain))
        np.testing.assert_array_equal(ev.spectral_radius, ev0.spectral_radius)
        for j, a in enumerate(alphas):
            ref = simulate_loop(pushed, a, horizon=0.3).J2
            assert abs(ev.J2_raw[0, j] - ref) <= 1e-9 * ref
        assert ev.J2_raw[0, 0] > 1.5 * ev0.J2_raw[0, 0]


def test_a_disturbance_on_a_varying_reference_state_is_refused():
    base = resolve(default_config()).axes[0]
    # built directly, the axis model names its own argument; from a configuration, the key
    with pytest.raises(ParameterError, match=r"^Wz: may only weight constant states"):
        base.with_(Wz=np.array([0.0, 1.0, 0.0]))  # z2 oscillates: not held over a sample
    with pytest.raises(ParameterError, match=r"implementation\.disturbance_force"):
        parse_config("[implementation]\ndisturbance_force = nan\n")
    # a configured force reaches every axis of the design, as a constant reference state
    ax = resolve(parse_config("[implementation]\ndisturbance_force = -0.5\n")).axes[0]
    assert ax.disturbance == -0.5 and ax.Ur.shape == (4, 4)
