"""Measurements as a robot has them (docs/models.md, measurements; docs/passivity.md).

Independent references: the sample-by-sample loop (plain floats, its own sensor and
difference code); the admittance inner loop written out by hand here (a 5-state matrix from
the plant's exponential); Colgate–Schenkel's closed form KT/2 + |B| and the delayed spring's
KT(d + ½); the loop-built period map on either side of every stiffness boundary; a
brute-force RK4 integration, written here, of the energy a witness input takes out.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from hiac_design import ParameterError, default_config, resolve
from hiac_design.config import config_from_dict
from hiac_design.stage2 import port as _port
from hiac_design.stage2.implementation import (
    evaluate,
    loop_period_map,
    period_maps,
    simulate_loop,
    spectral_radius_batch,
)
from hiac_design.stage2.passivity import (
    certified_family,
    implementation_port,
    position_port,
    softest_destabilising,
    virtual_wall,
)

AXIS = resolve(default_config()).axes[0]
BD = {"velocity_measurement": "backward-difference"}
AA = {"force_measurement": "antialias", "force_antialias_cutoff": 500.0}
REALISTIC = AXIS.with_(**BD, **AA)

MEASUREMENTS = [
    {},
    BD,
    {"velocity_measurement": "filtered-difference", "velocity_filter_cutoff": 200.0},
    AA,
    {**AA, "force_antialias_order": 1, **BD},
    {**BD, "controller_substeps": 3, "plant": "semi-implicit-euler"},
    {"velocity_measurement": "filtered-difference", "velocity_filter_cutoff": 300.0,
     "controller_substeps": 2, **AA, "force_filter": 0.5, "force_delay_samples": 2},
    {**BD, **AA, "force_delay_samples": 0, "Gm": 1000.0},
]


def _rho(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


@pytest.mark.parametrize("change", MEASUREMENTS, ids=lambda c: ",".join(map(str, c.values())))
def test_measured_loops_equal_the_sample_by_sample_loop(change):
    """Period map (to 1e-9 of its size) and J2 (1e-9 relative) of the evaluator against the
    loop run sample by sample, at α = 0, 0.5, 1."""
    a = AXIS.with_(**change)
    for alpha in (0.0, 0.5, 1.0):
        ref = loop_period_map(a, alpha)
        fast = period_maps(a, [alpha])[0, 0]
        assert np.abs(fast - ref).max() <= 1e-9 * np.abs(ref).max()
    J = evaluate(a, 0.5, horizon=0.3).J2
    assert abs(J / simulate_loop(a, 0.5, horizon=0.3).J2 - 1) < 1e-9


@settings(max_examples=12, deadline=None)
@given(kind=st.sampled_from(["sample", "backward-difference", "filtered-difference"]),
       sensor=st.sampled_from([0, 1, 2]), fc=st.floats(50.0, 2000.0),
       d=st.integers(0, 3), alpha=st.sampled_from([0.0, 0.3, 0.5, 1.0]))
def test_every_measurement_model_is_exact(kind, sensor, fc, d, alpha):
    """Random measurement models: the period map equals the loop's (the state layout, the
    tracking transform and the batching agree for every combination)."""
    ch = {"velocity_measurement": kind, "force_delay_samples": d}
    if kind == "filtered-difference":
        ch["velocity_filter_cutoff"] = fc
    if sensor:
        ch.update(force_measurement="antialias", force_antialias_order=sensor,
                  force_antialias_cutoff=fc)
    a = AXIS.with_(**ch)
    ref = loop_period_map(a, alpha)
    assert np.abs(period_maps(a, [alpha])[0, 0] - ref).max() <= 1e-9 * np.abs(ref).max()
    assert a.state_dim == 5 + d + (kind != "sample") + (kind == "filtered-difference") + sensor


def _inner_loop(b: float, backward: bool) -> np.ndarray:
    """The admittance phase with no environment, per sample, written out: states
    [x, v, xd, ẋd, x_prev]; F̂ = 0, a = −(C_d ẋd + K_d xd)/H_d, the command
    m̂ (a − L_v(ẋ_meas − ẋd) − L_p(x − xd)) held over t_s on m v̇ = u − b v."""
    a = AXIS
    T = a.ts
    E = sla.expm(np.array([[0, 1, 0], [0, -b / a.m, 1 / a.m], [0, 0, 0]]) * T)
    M = np.zeros((5, 5))
    acc = np.array([0, 0, -a.Kd / a.Hd, -a.Cd / a.Hd, 0])
    vmeas = np.array([1 / T, 0, 0, 0, -1 / T]) if backward else np.array([0, 1, 0, 0, 0])
    u = a.mhat * (acc - a.Lv * (vmeas - np.array([0, 0, 0, 1, 0]))
                  - a.Lp * np.array([1, 0, -1, 0, 0]))
    M[0] = E[0, 0] * np.eye(5)[0] + E[0, 1] * np.eye(5)[1] + E[0, 2] * u
    M[1] = E[1, 0] * np.eye(5)[0] + E[1, 1] * np.eye(5)[1] + E[1, 2] * u
    M[3] = np.eye(5)[3] + T * acc
    M[2] = np.eye(5)[2] + T * M[3]
    M[4] = np.eye(5)[0]
    return M


def test_the_default_inner_loop_needs_the_exact_velocity():
    """ρ per sample of the default admittance phase with no environment: 1.000000 with the
    velocity sample (b = 0), 0.99978 with b = 0.4, 1.1265 with the backward difference; the
    toolbox's α = 1 loop equals the hand-built one, and is reported unstable."""
    free = {"Hm": 0.0, "Cm": 0.0, "Gm": 0.0}
    for b, backward, expect, tol in ((0.0, False, 1.0, 1e-6), (0.4, False, 0.99978, 1e-5),
                                     (0.0, True, 1.1265, 1e-4), (0.4, True, None, None)):
        ref = _rho(_inner_loop(b, backward))
        if expect is not None:
            assert abs(ref - expect) < tol
        a = AXIS.with_(viscous_friction=b, **free, **(BD if backward else {}))
        rho = spectral_radius_batch([a], [1.0])[0, 0] ** (1 / a.N)
        assert abs(rho - ref) < 1e-9
    r = implementation_port(REALISTIC.with_(**free), alpha=1.0)
    assert r.extra["destabilising_stiffness"] == 0.0
    assert "unstable with no environment spring" in r.reason


@pytest.mark.parametrize(("change", "expect"), [({}, 1673.0), (BD, 1534.0),
                                                ({**BD, **AA}, 1428.0)])
def test_the_stiffness_boundary_moves_with_the_measurement(change, expect):
    """The softest destabilising spring at α = 0.5 (C_m = 1, H_m = 0.1): 1 673, 1 534, 1 428
    N/m within 0.5 %, bisected: the loop-built period map is stable 0.1 % below it and
    unstable 0.1 % above."""
    a = AXIS.with_(**change)
    k = softest_destabilising([a], alpha=0.5)[0]
    assert abs(k / expect - 1) < 5e-3
    assert _rho(loop_period_map(a.with_(Gm=k * 0.999), 0.5)) < 1
    assert _rho(loop_period_map(a.with_(Gm=k * 1.001), 0.5)) > 1


def test_the_certified_family_over_the_environment_damping():
    """k_crit(C_m) at α = 0.5 under the realistic measurements: 1 151 / 1 428 / 3 922 / 19 300
    N/m for C_m = 0 / 1 / 10 / 100 (1 %), increasing with the damping."""
    ds = certified_family(REALISTIC, alphas=[0.5], damping=[0, 1, 10, 100], mass=[0.1])
    k = ds["k_crit"].values[0, :, 0]
    assert np.allclose(k, [1151, 1428, 3922, 19300], rtol=1e-2)
    assert np.all(np.diff(k) > 0)


def _wall(K, B):
    """A virtual wall K + B (x_k − x_k−1)/T on the robot: the impedance phase with no force
    path (m̂ = H_d), its velocity the backward difference."""
    return AXIS.with_(**BD, inertia_estimate=1.0, Hd=1.0, Kd=K, Cd=B)


@pytest.mark.parametrize(("K", "B"), [(9.5, 3.8), (1000.0, 2.0), (9.5e5, 475.0), (200.0, -1.0)])
def test_colgate_schenkel_under_backward_differences(K, B):
    """b* = KT/2 + |B| to 1e-4 relative (the harmonic test, with the robot's mass in it)."""
    a = _wall(K, B)
    ss = _port.controller_maps(a, impedance=True, force_feedback=False)
    b_star, _ = _port.required_damping(ss, m=a.m, T=a.ts)
    assert abs(b_star / (K * a.ts / 2 + abs(B)) - 1) < 1e-4


@pytest.mark.parametrize("d", [1, 6])
def test_a_delayed_spring(d):
    """K x_k−d on position samples (K T = 1): b* = KT(d + ½), by the harmonic test on a
    controller built here (a delay line) and by Colgate's condition."""
    T, K = 1e-3, 1000.0
    A = np.eye(d, k=-1)
    B = np.zeros((d, 3))
    B[0, 0] = 1.0
    C = np.zeros((1, d))
    C[0, -1] = -K
    ss = _port.ControllerMaps(A, B, C, np.zeros((1, 3)), 0, 0.0, 0.0)
    b_star, _ = _port.required_damping(ss, m=2.0, T=T)
    assert abs(b_star - K * T * (d + 0.5)) < 1e-4 * K * T * (d + 0.5)
    colgate = position_port(virtual_wall(K, 0.0, delay=d)(T), damping=0.0, sample_time=T)
    assert abs(colgate.required_damping - b_star) < 1e-4 * b_star


def test_hiac_phases_under_realistic_measurements():
    """The impedance phase (α = 0) with a 2nd-order 500 Hz, ζ = 0.707 force filter: b* within
    5 % of 117 N·s/m, 3.805 ± 1e-3 without the force's path; α = 0.5 and 1: no finite
    margin, with the reason; the velocity sample: no finite margin either."""
    r = implementation_port(REALISTIC, alpha=0.0)
    assert abs(r.required_damping / 117 - 1) < 0.05
    assert abs(r.extra["required_damping_without_force_feedback"] - 3.805) < 1e-3
    assert r.margin == pytest.approx(AXIS.b - r.required_damping)
    assert r.extra["output_feedback_index"] == r.margin
    for alpha, why in ((0.5, "as b → ∞"), (1.0, "no damping can absorb")):
        r = implementation_port(REALISTIC, alpha=alpha)
        assert r.margin is None and r.verdict == "not passive" and why in r.reason
    r = implementation_port(AXIS, alpha=0.0)
    assert r.margin is None and "velocity sample" in r.reason and "idealisation" in r.reason


def test_a_loop_called_passive_is_stable_with_passive_environments():
    """With b 10 % above b*, the port is called passive, and the loop is stable with 64
    random passive environments (mass, damper, spring >= 0) under the same measurements."""
    b_star = implementation_port(REALISTIC, alpha=0.0).required_damping
    a = REALISTIC.with_(viscous_friction=1.1 * b_star)
    r = implementation_port(a, alpha=0.0)
    assert r.passive and r.margin > 0
    rng = np.random.default_rng(7)
    envs = [a.with_(Hm=float(10 ** rng.uniform(-3, 1)), Cm=float(10 ** rng.uniform(-2, 3)),
                    Gm=float(10 ** rng.uniform(0, 7))) for _ in range(64)]
    rho = spectral_radius_batch(envs, [0.0])[:, 0]
    assert np.all(rho < 1)
    # and the port is not passive just below b*: the witness exists there or the test fails
    assert not implementation_port(REALISTIC.with_(viscous_friction=0.9 * b_star),
                                   alpha=0.0).passive


def _energy_by_rk4(axis, alpha, force, step, substeps=8):
    """∫F v dt of the port (m v̇ = F_c + F − b v, the 2nd-order sensor on F) started at rest
    under a held force, the controller written here sample by sample (backward-difference
    velocity, the delay line, both phases), integrated by RK4."""
    a = axis
    T, n = a.ts, round(a.ts / step)
    w, z = 2 * np.pi * a.force_antialias_cutoff, a.force_antialias_damping
    Ni = round((1 - alpha) * a.N)
    x = v = s1 = s2 = 0.0
    xd = xdd = 0.0
    x_prev = 0.0
    hist = [0.0] * a.d
    E = 0.0

    def f(y, u, F):
        _, v, s1, s2, _ = y
        return np.array([v, (u + F - a.b * v) / a.m, w * s2,
                         w * (F - s1) - 2 * z * w * s2, F * v])

    for k in range(len(force) // n):
        fs = s1
        fhat = hist[-1] if a.d else fs
        hist = [fs, *hist[:-1]]
        vm = (x - x_prev) / T
        x_prev = x
        if k % a.N < Ni:
            vc = (fhat - a.Cd * vm - a.Kd * x) / a.Hd
            acc = vc + a.Lv * (vm - xdd) + a.Lp * (x - xd)
        else:
            acc = (fhat - a.Cd * xdd - a.Kd * xd) / a.Hd
            vc = acc - a.Lv * (vm - xdd) - a.Lp * (x - xd)
        u = a.mhat * vc - fhat
        xdd += T * acc
        xd += T * xdd
        for j in range(n):
            F = force[k * n + j]
            y = np.array([x, v, s1, s2, 0.0])
            h = step / substeps
            for _ in range(substeps):
                k1 = f(y, u, F)
                k2 = f(y + h / 2 * k1, u, F)
                k3 = f(y + h / 2 * k2, u, F)
                k4 = f(y + h * k3, u, F)
                y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            x, v, s1, s2 = y[:4]
            E += y[4]
    return E


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_a_witness_takes_energy_out(alpha):
    """A port called not passive comes with an input whose energy, integrated here by RK4
    with a controller written here, is negative (and equals the energy form's to 1e-6)."""
    r = implementation_port(REALISTIC, alpha=alpha)
    assert not r.passive
    wit = _port.witness(REALISTIC, alpha=alpha, damping=REALISTIC.b)
    assert wit is not None and r.extra["witness"]["energy"] == pytest.approx(wit["energy"])
    E = _energy_by_rk4(REALISTIC, alpha, wit["force"], wit["step"])
    assert E < 0
    assert abs(E - wit["energy"]) < 1e-6 * max(abs(wit["energy"]), 1e-12) + 1e-12


def test_bad_measurement_keys_are_refused():
    """Unknown values, missing cutoffs and combinations that cannot be exact name the key."""
    def cfg(**im):
        return config_from_dict({"implementation": im})

    with pytest.raises(ParameterError, match=r"implementation\.velocity_measurement"):
        cfg(velocity_measurement="tachometer")
    with pytest.raises(ParameterError, match=r"implementation\.velocity_filter_cutoff"):
        cfg(velocity_measurement="filtered-difference")
    with pytest.raises(ParameterError, match=r"implementation\.force_antialias_cutoff"):
        cfg(force_measurement="antialias")
    with pytest.raises(ParameterError, match=r"implementation\.force_antialias_order"):
        cfg(force_measurement="antialias", force_antialias_cutoff=100.0,
            force_antialias_order=3)
    with pytest.raises(ParameterError, match=r"implementation\.velocity_measurement"):
        cfg(velocity_measurement="backward-difference", plant="rk4")
    with pytest.raises(ParameterError, match=r"implementation\.force_sampling"):
        cfg(force_measurement="antialias", force_antialias_cutoff=100.0,
            force_sampling="after-command")
    design = resolve(cfg(**BD, **AA))
    assert design.axes[0].measurement["velocity_measurement"] == "backward-difference"
    assert design.conventions["idealised"] == []
    assert resolve(default_config()).conventions["idealised"] == [
        "velocity_measurement", "force_measurement"]
