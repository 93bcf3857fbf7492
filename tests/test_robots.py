"""The two-link arm of Section 4 and the per-axis model taken from it.

Independent references: the Lagrangian derived with sympy (against the printed (63) and the
numeric dynamics), central differences of the forward kinematics (J, J̇q̇), and the task
inertia and damping computed here by other linear algebra (Cholesky, least squares).
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hiac_design import default_config, parse_config, resolve
from hiac_design.cli import main
from hiac_design.robots import TwoLinkArm, axis_parameters, derive_two_link, printed_63

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@pytest.fixture(scope="module")
def derived():
    return derive_two_link()


def test_the_lagrangian_arm_is_the_printed_63(derived):
    H, Cqd, G, s = derived
    Hp, Cp, Gp = printed_63(s)
    q1, q2, qd1, qd2 = s[:4]
    assert sp.simplify(H - Hp) == sp.zeros(2, 2)
    assert sp.simplify(G - Gp) == sp.zeros(2, 1)
    # C is not unique; the printed one gives the Lagrangian's Coriolis vector exactly …
    assert sp.simplify(Cqd - Cp * sp.Matrix([qd1, qd2])) == sp.zeros(2, 1)
    # … and is the factorisation with Ḣ − 2C skew-symmetric (passivity)
    Hdot = H.diff(q1) * qd1 + H.diff(q2) * qd2
    N = sp.simplify(Hdot - 2 * Cp)
    assert sp.simplify(N + N.T) == sp.zeros(2, 2)


@st.composite
def arm_states(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    arm = TwoLinkArm(link_masses=tuple(rng.uniform(0.2, 3.0, 2)),
                     estimated_link_masses=tuple(rng.uniform(0.2, 3.0, 2)),
                     link_lengths=tuple(rng.uniform(0.2, 1.5, 2)))
    return arm, rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2)


@settings(max_examples=200)
@given(arm_states())
def test_numeric_dynamics_equal_the_symbolic(derived, state):
    H, Cqd, G, s = derived
    arm, q, qd = state
    m1, m2 = arm.link_masses
    l1, l2 = arm.link_lengths
    vals = dict(zip(s, [*q, *qd, m1, m2, l1, l2, arm.g], strict=True))
    Hs = np.array(H.subs(vals).evalf(), dtype=float)
    Cs = np.array(Cqd.subs(vals).evalf(), dtype=float).ravel()
    Gs = np.array(G.subs(vals).evalf(), dtype=float).ravel()
    np.testing.assert_allclose(arm.inertia(q), Hs, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(arm.coriolis(q, qd) @ qd, Cs, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(arm.gravity(q), Gs, rtol=1e-12, atol=1e-12)
    # the estimated model is the same formula with the estimated masses
    est = TwoLinkArm(link_masses=arm.estimated_link_masses, link_lengths=arm.link_lengths)
    np.testing.assert_array_equal(arm.inertia(q, estimated=True), est.inertia(q))
    # J and J̇q̇ against central differences of the forward kinematics
    h = 1e-6
    Jfd = np.column_stack([(arm.position(q + h * e) - arm.position(q - h * e)) / (2 * h)
                           for e in np.eye(2)])
    np.testing.assert_allclose(arm.jacobian(q), Jfd, rtol=1e-6, atol=1e-8)
    dJ = (arm.jacobian(q + h * qd) - arm.jacobian(q - h * qd)) / (2 * h)
    np.testing.assert_allclose(arm.jdot_qdot(q, qd), dJ @ qd, rtol=1e-5, atol=1e-6)
    assert np.linalg.eigvalsh(arm.inertia(q)).min() > 0


def test_inverse_kinematics_reaches_the_start_point():
    arm = TwoLinkArm()
    q = arm.inverse_kinematics([-0.9, 0.5])
    np.testing.assert_allclose(arm.position(q), [-0.9, 0.5], atol=1e-12)
    assert 0 <= q[1] <= np.pi
    with pytest.raises(ValueError, match="workspace"):
        arm.inverse_kinematics([2.0, 0.0])


def test_axis_model_of_the_arm_is_not_a_1kg_axis():
    """F9: along X at (−0.9, 0.5) m the environment sees the arm's apparent mass
    1/(Λ⁻¹)_XX = 1.795 kg (not Λ_XX = 1.899 kg, the mass with Y locked), its joint friction
    about 1.45 N·s/m — against Λ⁻¹ computed here by Cholesky, b through the same projection."""
    arm = TwoLinkArm()
    q0 = arm.inverse_kinematics([-0.9, 0.5])
    ax = axis_parameters(arm, q0, axis="X")
    J, H, Hh = arm.jacobian(q0), arm.inertia(q0), arm.inertia(q0, estimated=True)
    for Hm, got in ((H, ax.robot_inertia), (Hh, ax.inertia_estimate)):
        Lc = np.linalg.cholesky(Hm)
        W = np.linalg.solve(Lc, J.T)  # J H⁻¹ Jᵀ = Wᵀ W
        assert got == pytest.approx(1.0 / (W.T @ W)[0, 0], rel=1e-12)
    assert ax.locked_inertia == pytest.approx(1.899, abs=1e-3)
    assert ax.robot_inertia == pytest.approx(1.795, abs=1e-3)
    # b: the friction torque of a motion along X, q̇ = J⁻¹ e_X, seen through m e_Xᵀ J H⁻¹
    qd = np.linalg.lstsq(J, np.array([1.0, 0.0]), rcond=None)[0]
    b = ax.robot_inertia * (J @ np.linalg.solve(H, 0.4 * qd))[0]
    assert ax.viscous_friction == pytest.approx(b, rel=1e-10)
    assert ax.viscous_friction == pytest.approx(1.450, abs=1e-3)
    assert ax.inertia_estimate == pytest.approx(0.95 * ax.robot_inertia, rel=1e-12)
    # the force the estimated gravity leaves on the axis, through the same projection
    fd = ax.robot_inertia * (J @ np.linalg.solve(H, arm.gravity(q0, estimated=True)
                                                 - arm.gravity(q0)))[0]
    assert ax.disturbance_force == pytest.approx(fd, rel=1e-10)
    assert ax.disturbance_force == pytest.approx(0.0704, abs=1e-3)


def test_cli_axis_writes_a_section_the_user_can_paste(capsys):
    assert main(["axis", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"robot_inertia", "inertia_estimate", "viscous_friction", "q0", "frame"} <= set(out)
    section = tomllib.loads(out["implementation_toml"])["implementation"]
    cfg = parse_config(out["implementation_toml"])
    assert cfg.implementation.robot_inertia == pytest.approx(out["robot_inertia"], rel=1e-5)
    assert section["viscous_friction"] == pytest.approx(out["viscous_friction"], rel=1e-5)
    np.testing.assert_allclose(out["position"], [-0.9, 0.5], atol=1e-12)


@pytest.mark.parametrize(("text", "key"), [
    ('[robot]\nkind = "scara"\n', "robot.kind"),
    ('[robot]\nlink_masses = [1.0, -1.0]\n', "robot.link_masses"),
    ('[robot]\nstart = [2.0, 0.0]\n', "robot.start"),
    ('[robot]\nkind = "two-link"\nmodel = "panda"\n', "robot.model"),
    ('[robot]\nkind = "urdf"\nlink_masses = [1.0, 1.0]\n', "robot.link_masses"),
])
def test_bad_robots_are_refused(tmp_path, capsys, text, key):
    p = tmp_path / "r.toml"
    p.write_text(text)
    assert main(["axis", str(p)]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err


def _axis(**changes):
    """The default axis model with the arm's target (1, 4, 10, 5), L_p = 10⁶, L_v = 500 and
    the environment's H_m = 0.1, C_m = 1 (t_s = 1 ms, δ = 20 ms, d = 6)."""
    from hiac_design import default_config, resolve

    return resolve(default_config()).axes[0].with_(
        Hd=1.0, Cd=4.0, Kd=10.0, Kd_ref=5.0, Lp=1e6, Lv=500.0, Hm=0.1, Cm=1.0, **changes)


def _stage2(arm, *, ks, alphas, horizon, noise=0.0):
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.simulate import Runs, simulate_robot

    return simulate_robot(RobotSetup.of(arm, noise_std=noise), _axis(),
                          Runs(ks, alphas, horizon, noise=bool(noise)))


def _acceleration(arm, q, qd, tau, Hm, Cm, Gm, Xc):
    """q̈ with the environment riding on the end effector, from the arm's numpy methods
    (each proved equal to the sympy derivation above), batched."""
    H, C, G, J = arm.inertia(q), arm.coriolis(q, qd), arm.gravity(q), arm.jacobian(q)
    JX, jdq, X = J[:, 0, :], arm.jdot_qdot(q, qd)[:, 0], arm.position(q)[:, 0]
    Xd = np.einsum("ri,ri->r", JX, qd)
    M = H + Hm[:, None, None] * np.einsum("ri,rj->rij", JX, JX)
    rhs = (tau + arm.friction(qd) - np.einsum("rij,rj->ri", C, qd) - G
           - JX * (Hm * jdq + Cm * Xd + Gm * (X - Xc))[:, None])
    return np.linalg.solve(M, rhs[..., None])[..., 0]


def test_arm_j2_against_a_second_integrator():
    """Noise off: replaying the simulator's held torques through scipy's DOP853 on the same
    equations gives the same trajectory and J2 to 1e-6 (without Coulomb friction, whose sign
    discontinuity a fixed-step RK4 resolves only to ~3e-4)."""
    from scipy.integrate import solve_ivp


    arm = TwoLinkArm(joint_coulomb_friction=0.0)
    r = _stage2(arm, ks=[150.0], alphas=[0.3], horizon=1.0)
    assert r.stable[0]

    def f(t, y, tau):
        acc = _acceleration(arm, y[None, :2], y[None, 2:], tau[None], np.array([0.1]),
                            np.array([1.0]), np.array([150.0]), -0.9)[0]
        return np.concatenate([y[2:], acc])

    y = np.concatenate([r.q[0, 0], r.qd[0, 0]])
    X = []
    for k in range(len(r.t)):
        X.append(arm.position(y[:2])[0] + 0.9)
        y = solve_ivp(f, (0.0, 1e-3), y, method="DOP853", rtol=1e-12, atol=1e-13,
                      args=(r.torque[0, k],)).y[:, -1]
    J2 = 0.5 * 1e-3 * np.sum((np.array(X) - r.x_ref[0]) ** 2)
    assert abs(r.J2[0] - J2) <= 1e-6 * J2


def test_the_arm_at_rest_stays_at_rest():
    """Equilibrium, independent of any simulator: a zero reference, no noise and gravity
    compensated exactly leave the arm where it starts (τ = G(q0) is the only torque the law
    can give there), so x, the force and J2 stay zero from the first sample on. A run that
    started from a zero torque would measure the force of a falling arm at t_0⁻ and kick."""
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.simulate import Runs, simulate_robot

    ref = default_config().reference
    r = simulate_robot(RobotSetup.of(TwoLinkArm(), gravity="exact"), _axis(Vr=0.0 * ref.V[0]),
                       Runs([150.0, 1500.0], [0.0, 1.0], 1.0))
    assert np.all(r.stable)
    assert np.abs(r.x).max() < 1e-12 and np.abs(r.force).max() < 1e-9
    assert np.all(r.J2 < 1e-24)


def test_arm_runs_in_a_batch_and_reports_divergence(capsys, tmp_path):
    """Impedance is stable on the arm in the three environments, pure admittance at the
    paper's gains diverges — reported as unstable with no cost, never as a huge J2; a batch
    gives each run the numbers it gives alone."""
    arm = TwoLinkArm()
    ks, alphas = [20.0, 150.0, 1000.0, 150.0], [0.0, 0.0, 0.0, 1.0]
    r = _stage2(arm, ks=ks, alphas=alphas, horizon=1.0)
    assert list(r.stable) == [True, True, True, False]
    assert np.isnan(r.J2[3]) and np.all(np.isfinite(r.J2[:3]))
    alone = _stage2(arm, ks=[150.0], alphas=[0.0], horizon=1.0)
    assert alone.J2[0] == pytest.approx(r.J2[1], rel=1e-12)
    ds = r.to_dataset()
    assert set(ds.data_vars) >= {"x", "x_ref", "force", "torque", "J2", "stable"}
    p = tmp_path / "short.toml"
    p.write_text("[cost]\nhorizon = 1.0\n")
    assert main(["simulate", str(p), "--robot", "two-link", "--alpha", "1.0", "--json",
                 "--netcdf", str(tmp_path / "run.nc"), "--csv", str(tmp_path / "run.csv")]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["stable"] is False and out["J2"] is None
    import xarray as xr

    with xr.open_dataset(tmp_path / "run.nc", engine="netcdf4") as ds:
        assert not bool(ds["stable"].values[0]) and ds["x"].shape[1] == 1000
    logged = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1)
    assert logged.shape == (1000, 7)


def test_validate_puts_the_linear_model_beside_the_arm(tmp_path, capsys):
    """The linear model with the arm's m, m̂ and b, and the arm in the time domain, on the same
    environments, α grid, LQR targets and delay: both maps are reported, the linear J2 is the
    implementation model's (against its own loop) and the arm's runs are the simulator's."""
    from hiac_design import default_config, resolve
    from hiac_design.robots.validate import validate_linear_model
    from hiac_design.stage2.implementation import simulate_loop

    cfg = default_config()
    d = resolve(cfg)
    # the Section 4.2 target: with the LQR target of (27) as written (K'_d = 163 in the soft
    # environment) the arm would be asked to move ~1.9 m, beyond its 1.6 m reach
    v = validate_linear_model(TwoLinkArm(), d.axes[0], cfg.environment, cfg.adaptation,
                              stiffness=[20.0], alphas=[0.0, 0.5, 1.0], horizon=1.0,
                              target=cfg.target)
    assert v.J2_linear.shape == v.J2_robot.shape == (1, 3)
    # the arm's axis is the one axis_parameters gives (checked independently, by Cholesky,
    # in test_axis_model_of_the_arm_is_not_a_1kg_axis)
    arm = TwoLinkArm()
    assert v.axis == axis_parameters(arm, arm.inverse_kinematics([-0.9, 0.5]), axis="X")
    # impedance is stable in both; pure admittance unstable in both (paper gains, 1 kHz)
    assert v.stable_linear[0, 0] and v.stable_robot[0, 0]
    assert not v.stable_linear[0, 2] and not v.stable_robot[0, 2]
    assert np.isnan(v.J2_robot[0, 2]) and np.isnan(v.J2_linear[0, 2])
    # the linear side is the implementation model of the arm's axis, with the gravity its
    # estimated model leaves on the axis (its loop agrees)
    ax = d.axes[0].with_(robot_inertia=v.axis.robot_inertia,
                         inertia_estimate=v.axis.inertia_estimate,
                         viscous_friction=v.axis.viscous_friction, Gm=20.0).with_constant_force(
                             v.axis.disturbance_force)
    assert v.J2_linear[0, 0] == pytest.approx(simulate_loop(ax, 0.0, horizon=1.0).J2, rel=1e-9)
    env = v.environments()[0]
    assert {"environment_stiffness", "alpha", "J2_linear", "J2_robot", "alpha_opt_linear",
            "alpha_opt_robot", "stable_linear", "stable_robot"} <= set(env)
    p = tmp_path / "short.toml"
    p.write_text("[cost]\nhorizon = 1.0\n[switching]\nperiod = 0.008\nduty_cycle = 0.5\n")
    assert main(["validate", str(p), "--json", "--plot", str(tmp_path / "v.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [e["environment_stiffness"] for e in out["environments"]] == [20.0, 150.0, 1000.0]
    assert len(out["environments"][0]["alpha"]) == 9  # N = δ/t_s = 8
    # every cell decided on both sides, ρ_robot beside ρ
    for e in out["environments"]:
        assert all(e["decidable"]) and len(e["spectral_radius_robot"]) == 9
    assert (tmp_path / "v.png").read_bytes()[:4] == b"\x89PNG"


def test_signoff_with_a_robot_checks_the_linear_model_against_it(tmp_path, capsys):
    """A [robot] section adds the robot checks — the same stability verdicts at every α
    (stability) and α* within one grid step (performance), from runs of the arm — the robot
    and its poses in `coverage`, and the arm's response."""
    p = tmp_path / "robot.toml"
    p.write_text('[robot]\nkind = "two-link"\n[cost]\nhorizon = 1.0\n'
                 '[switching]\nperiod = 0.02\nduty_cycle = "optimal"\n')
    main(["signoff", str(p), "-o", str(tmp_path / "r"), "--json"])
    out = json.loads(capsys.readouterr().out)
    checks = {c["name"]: c for c in out["checks"]}
    verdicts = checks["robot: the linear model's stability verdicts hold on it"]
    alpha = checks["robot: the linear model's α* holds on it"]
    assert verdicts["kind"] == "stability" and alpha["kind"] == "performance"
    assert verdicts["status"] in ("pass", "fail") and "apparent" in verdicts["detail"]
    assert alpha["status"] in ("pass", "fail") and "α* linear" in alpha["detail"]
    cov = {c["item"]: c for c in out["coverage"]}
    assert cov["robot"]["assessed"] and "poses" in cov["robot"]["detail"]
    assert "robot_response.png" in out["figures"]
    assert (tmp_path / "r" / "robot_response.png").exists()
    # without a robot the check is listed as not applicable (the default sign-off's report
    # in test_cli_golden lists it so)
    from hiac_design.signoff.robot import robot_checks

    assert {c.status for c in robot_checks(resolve(parse_config("")), [], [])} == {
        "not applicable"}


def test_linear_model_agrees_with_the_arm_under_its_plant_convention():
    """Which convention makes the linear model agree with the arm (docs/models.md 4.3).

    The arm's plant is a held torque integrated accurately: the linear model's
    plant = "zoh". With it, on the arm without Coulomb friction (the one effect the linear
    model has no term for), α* agree within one grid step in the three paper environments and
    the verdicts agree on every cell a 2 s run can decide; plant = "semi-implicit-euler" (a
    fixed-step simulator's convention) gives verdicts the arm contradicts. With Coulomb
    friction the arm prefers more admittance in the medium environment than the linear
    model (a finding, stated in the docs)."""
    from hiac_design import default_config, resolve
    from hiac_design.robots.validate import validate_linear_model

    cfg = default_config()
    base = resolve(cfg).axes[0]
    step = 1.0 / base.N

    def run(arm, axis):
        return validate_linear_model(arm, axis, cfg.environment, cfg.adaptation, horizon=2.0,
                                     target=cfg.target)

    smooth = TwoLinkArm(joint_coulomb_friction=0.0)
    v = run(smooth, base)
    assert np.all(np.abs(v.alpha_opt_linear - v.alpha_opt_robot) <= step + 1e-12)
    # every cell decided by ρ_robot (the cells a 2 s run cannot decide, 1 <= ρ < 10^(δ/0.5 s),
    # included), and the verdicts agree on all of them
    assert np.all(v.decidable) and np.all(v.verdicts_agree)
    slow = (v.spectral_radius_linear >= 1.0) & (v.spectral_radius_linear < 10 ** (0.02 / 0.5))
    assert slow.any() and not np.any(v.stable_robot[slow])
    assert not np.all(v.run_visible)  # the runs alone could not have decided those
    sie = run(smooth, base.with_(plant="semi-implicit-euler"))
    assert not np.all(sie.verdicts_agree)
    after = run(smooth, base.with_(force_sampling="after-command"))
    assert np.all(np.abs(after.alpha_opt_linear - after.alpha_opt_robot) <= step + 1e-12)
    coulomb = run(TwoLinkArm(), base)
    assert np.all(coulomb.verdicts_agree)
    assert coulomb.alpha_opt_robot[1] - coulomb.alpha_opt_linear[1] > step + 1e-12


def _ideal_arm():
    return TwoLinkArm(estimated_link_masses=(1.0, 1.0), joint_viscous_friction=0.0,
                      joint_coulomb_friction=0.0)


def test_algorithm_1_online_on_the_arm_learns_the_lqr_gain():
    """On an arm the computed torque cancels exactly (m̂ = m, no friction, no delay, no
    noise), Algorithm 1 run online — exploration with K0 until the rank (14), the iteration,
    the transition (17), the learned gain — learns the ARE's gain (solved independently by
    the Hamiltonian cross-check of solve_are) from the measured input (18) to 0.2 % in the
    medium environment and 2.5 % in the stiff one (the force is sampled at the end of each
    hold: an O(t_s) shift that grows with k_e), and the gain in force follows (17) exactly:
    K0 before t_l, K'(t) of transition_gain over T_s, K_k afterwards."""
    import dataclasses

    from hiac_design import default_config
    from hiac_design.robots.adaptation import adapt_on_robot
    from hiac_design.stage1.adp import transition_gain, transition_noise

    ad = dataclasses.replace(default_config().adaptation, z0=0.1)
    from hiac_design.robots.setup import RobotSetup

    r = adapt_on_robot(RobotSetup.of(_ideal_arm()), _axis(force_delay_samples=0), ad,
                       stiffness=[150.0, 1000.0], horizon=5.0)
    # the measured input (18) of the last hold before 2 s waits one sample for its force
    t_l = 2.0 + 1e-3
    assert r.learned.all() and np.all(r.t_l == t_l)
    assert r.relative_error[0] < 2e-3 and r.relative_error[1] < 0.025
    for i in range(2):
        K = transition_gain(r.t, K0=ad.K0, Kk=r.results[i].K, t_l=t_l, T_s=2.0)[:, 0]
        K[r.t < t_l] = ad.K0[0]
        np.testing.assert_allclose(r.gain[i], K, rtol=1e-12, atol=1e-9)
    assert transition_noise(np.array([2.0, 4.0]), v_tl=1.0, t_l=2.0, T_s=2.0).ravel() \
        == pytest.approx([1.0, 0.0])
    # after the transition the arm converges to the motion of the LQR gain on it
    gap = np.abs(r.x - r.x_lqr)
    end, at = r.t > 4.9, (r.t > 4.0) & (r.t < 4.1)
    assert np.all(gap[:, end].max(axis=1) < 0.2 * gap[:, at].max(axis=1))
    assert gap[:, end].max() < 5e-3
    ds = r.to_dataset()
    assert {"x", "x_lqr", "x0", "damping", "stiffness", "reference_stiffness"} <= set(ds)


def test_held_input_data_are_exact_for_a_held_input():
    """For a linear system under a held input, the data (13) of held_input_data equal the
    exact integrals (matrix exponentials of the augmented system, Van Loan) to the
    trapezoid's accuracy, and Simpson's rule on the samples of u is visibly worse."""
    import scipy.linalg as sla

    from hiac_design import data_from_samples
    from hiac_design.robots.adaptation import held_input_data

    A = np.array([[-1.0, -40.0], [1.0, 0.0]])
    B = np.array([[1.0], [0.0]])
    ts, n = 1e-3, 400
    u = np.sin(30.0 * np.arange(n) * ts)
    xi = np.zeros((n + 1, 2))
    exact_xu = np.zeros(2)
    for k in range(n):  # exact ZOH step and exact ∫ ξ dt over it
        E = sla.expm(np.block([[A, B * u[k], np.zeros((2, 2))],
                               [np.zeros((1, 5))],
                               [np.eye(2), np.zeros((2, 3))]]) * ts)
        y = E @ np.r_[xi[k], 1.0, 0.0, 0.0]
        xi[k + 1], exact_xu = y[:2], exact_xu + y[3:] * u[k]
    d = held_input_data(xi, np.r_[u, 0.0], ts=ts, step=n)
    assert d.I_xu[0] == pytest.approx(exact_xu, rel=2e-4)
    s = data_from_samples(np.arange(n + 1) * ts, xi, np.r_[u, 0.0][:, None], interval=n * ts)
    assert np.max(np.abs(s.I_xu[0] - exact_xu)) > 10 * np.max(np.abs(d.I_xu[0] - exact_xu))


def test_algorithm_1_on_the_paper_arm_reports_what_it_could_not_learn(capsys):
    """On the arm of Table I with the paper's 6-sample force delay and noise, the command line
    runs Algorithm 1 online; the default z0 = 1 asks for 1.7 m of motion, and what it learns
    there is refused (exit 1: no K and why, or a K stated not trustworthy), never passed."""
    assert main(["adp", "--robot", "two-link", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["max_excursion"] > 1.0
    if out["learned"]:
        assert out["trust"]["trustworthy"] is False and out["effects"]
    else:
        assert out["K"] is None and out["relative_error"] is None
        assert "moved up to" in out["reason"]


def test_runs_chunked_on_an_executor_equal_one_batch():
    from concurrent.futures import ThreadPoolExecutor

    arm = TwoLinkArm()
    ks, alphas = [20.0, 150.0, 1000.0], [0.5, 0.5, 0.2]
    one = _stage2(arm, ks=ks, alphas=alphas, horizon=1.0)
    from hiac_design.compute import executing
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.simulate import Runs, simulate_robot

    with ThreadPoolExecutor(2) as ex, executing(ex, chunk_size=2):
        two = simulate_robot(RobotSetup.of(arm), _axis(), Runs(ks, alphas, 1.0))
    np.testing.assert_allclose(two.J2, one.J2, rtol=1e-12)
    np.testing.assert_array_equal(two.stable, one.stable)
    assert two.details["chunk_size"] == 2
    # 0.1's keywords warn, naming the block, and still run as in it
    with ThreadPoolExecutor(2) as ex, pytest.warns(DeprecationWarning, match="executing"):
        old = simulate_robot(RobotSetup.of(arm), _axis(), Runs(ks, alphas, 1.0),
                             chunk_size=2, executor=ex)
    np.testing.assert_array_equal(old.J2, two.J2)
    assert old.details["chunk_size"] == 2


@pytest.mark.parametrize(("module", "old", "new"), [
    ("hiac_design.robots.simulate", "simulate_two_link", "simulate_robot"),
    ("hiac_design.robots.adaptation", "adapt_on_two_link", "adapt_on_robot"),
    ("hiac_design.robots.adaptation", "ArmAdaptation", "RobotAdaptation"),
    ("hiac_design.robots.loop", "ArmTrace", "RobotTrace"),
    ("hiac_design.robots.simulate", "default_substeps", "default_rk4_steps"),
])
def test_the_arm_only_names_are_deprecated_aliases(module, old, new):
    """The names that said "arm" for what serves every robot still work, and warn."""
    import importlib

    mod = importlib.import_module(module)
    with pytest.warns(DeprecationWarning, match=new):
        assert getattr(mod, old) is getattr(mod, new)
    assert old not in mod.__all__


def test_substeps_meant_three_things_and_now_the_rk4_steps_say_so():
    """``substeps`` is the controller's M (the axis model's, ``controller_substeps`` in the
    configuration); the plants' RK4 steps are ``rk4_steps``, and the old keyword warns and
    gives the same run."""
    from hiac_design import default_config, resolve
    from hiac_design.stage2.implementation import simulate_loop

    axis = resolve(default_config()).axes[0]
    new = simulate_loop(axis, 0.5, horizon=0.2, coulomb_friction=0.1, rk4_steps=5)
    with pytest.warns(DeprecationWarning, match="use rk4_steps="):
        old = simulate_loop(axis, 0.5, horizon=0.2, coulomb_friction=0.1, substeps=5)
    np.testing.assert_array_equal(old.x, new.x)
    other = simulate_loop(axis, 0.5, horizon=0.2, coulomb_friction=0.1, rk4_steps=20)
    assert not np.array_equal(other.x, new.x)  # the keyword reaches the plant
    default = simulate_loop(axis, 0.5, horizon=0.2, coulomb_friction=0.1)
    np.testing.assert_array_equal(default.x, other.x)  # its default is 20
    # both names: an error naming them, not the old one quietly preferred
    with pytest.raises(TypeError, match="give rk4_steps only"):
        simulate_loop(axis, 0.5, horizon=0.2, coulomb_friction=0.1, rk4_steps=5, substeps=20)
    with pytest.warns(DeprecationWarning, match="removed in 0.3.0"):
        simulate_loop(axis, 0.5, horizon=0.2, coulomb_friction=0.1, substeps=5)
    # the loop's old keywords coulomb and noise_std: the same run, a warning; both names or
    # an unknown keyword an error
    with pytest.warns(DeprecationWarning, match="use coulomb_friction="):
        was = simulate_loop(axis, 0.5, horizon=0.2, coulomb=0.1, noise_std=0.1, rk4_steps=20)
    now = simulate_loop(axis, 0.5, horizon=0.2, coulomb_friction=0.1, force_noise_std=0.1)
    np.testing.assert_array_equal(was.x, now.x)
    with pytest.raises(TypeError, match="give coulomb_friction only"):
        simulate_loop(axis, 0.5, horizon=0.2, coulomb_friction=0.1, coulomb=0.2)
    with pytest.raises(TypeError, match="unexpected keyword argument 'colomb'"):
        simulate_loop(axis, 0.5, horizon=0.2, colomb=0.1)



def test_a_run_with_no_finite_sample_has_no_limit_ratios():
    """A run dead from its start (every sample NaN) reports no peak ratio and no joint-limit
    distance (None, not NaN, and no numpy warning); a finite run's ratios are its peaks."""
    import warnings

    from hiac_design.robots.reports import limits_report
    from hiac_design.robots.two_link import TwoLinkArm

    arm = TwoLinkArm(torque_limits=(10.0, 5.0), velocity_limits=(2.0, 2.0))
    dead = np.full((50, 2), np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep = limits_report(arm, dead, dead, dead)
    assert rep["torque_ratio"] == [None, None] and rep["velocity_ratio"] == [None, None]
    assert rep["exceeded"] == []
    tau = np.array([[1.0, -6.0], [-3.0, 2.0]])
    # by hand: peak |τ| per joint (3, 6) over the limits (10, 5)
    rep = limits_report(arm, np.zeros((2, 2)), np.zeros((2, 2)), tau)
    assert rep["torque_ratio"] == [0.3, 1.2]
    assert rep["exceeded"] == ["joint2 torque 1.2 x its limit"]


def test_a_robot_run_called_the_old_way_says_where_its_keywords_went():
    """simulate_robot and adapt_on_robot took thirty keywords; called that way they refuse
    with a TypeError that names the keywords and the objects that now hold them, rather
    than Python's bare "unexpected keyword"."""
    from hiac_design import default_config
    from hiac_design.robots.adaptation import adapt_on_robot
    from hiac_design.robots.simulate import simulate_robot

    arm = TwoLinkArm()
    with pytest.raises(TypeError, match=r"simulate_robot\(\) got the first release's keywords "
                                        r"alphas, sample_time, stiffness: .*RobotSetup.*"
                                        r"AxisModel.*Runs"):
        simulate_robot(arm, stiffness=[150.0], alphas=[0.5], sample_time=1e-3)
    with pytest.raises(TypeError, match=r"adapt_on_robot\(\) got the first release's keywords "
                                        r"environment_inertia: .*RobotSetup"):
        adapt_on_robot(arm, default_config().adaptation, stiffness=[150.0],
                       environment_inertia=0.1, horizon=1.0)
