"""URDF robots through Pinocchio, on the packaged Franka Panda (Section 5 of the paper)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pin = pytest.importorskip("pinocchio")

from hiac_design.cli import main  # noqa: E402
from hiac_design.robots.base import axis_parameters  # noqa: E402
from hiac_design.robots.urdf import UrdfRobot, packaged_urdf  # noqa: E402

from .conftest import robot_axis  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def panda():
    return UrdfRobot.packaged("panda")


@pytest.fixture(scope="module")
def library(panda):
    """The library's own model of the same URDF, built here independently of UrdfRobot."""
    full = pin.buildModelFromUrdf(str(packaged_urdf("panda")))
    ids = [full.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    model = pin.buildReducedModel(full, ids, pin.neutral(full))
    return model, model.createData(), model.getFrameId("panda_hand_tcp")


def _configuration(library, u):
    model = library[0]
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    return lo + np.asarray(u) * (hi - lo)


unit7 = st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7)


@settings(deadline=None)
@given(u=unit7)
def test_panda_mass_matrix_is_symmetric_positive_definite(panda, library, u):
    q = _configuration(library, u)
    for estimated in (False, True):
        M = panda.inertia(q, estimated=estimated)
        assert np.allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0.0
    # the estimated model is the true one with every link scaled by 0.95 (the paper's m̂_i)
    assert np.allclose(panda.inertia(q, estimated=True), 0.95 * panda.inertia(q), atol=1e-12)
    # and the coriolis matrix makes Ṁ − 2C skew: checked on the library's RNEA instead
    v = np.asarray(u) - 0.5
    model, data, _ = library
    nle = pin.rnea(model, data, q, v, np.zeros(7))
    assert np.allclose(panda.coriolis(q, v) @ v + panda.gravity(q), nle, atol=1e-9)


@settings(deadline=None, max_examples=50)
@given(u=unit7)
def test_axis_is_the_apparent_mass_of_the_library(panda, library, u):
    """``axis`` gives the apparent mass 1/(e_zᵀ J M⁻¹ Jᵀ e_z) from the library's frame Jacobian
    and CRBA (not e_zᵀ Λ e_z, the locked one), b = m e_zᵀ J M⁻¹ c_v J̄ e_z with the dynamically
    consistent J̄ = M⁻¹ Jᵀ Λ, and f = m e_zᵀ J M⁻¹ (Ĝ − G), all formed here."""
    model, data, fid = library
    q = _configuration(library, u)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    if np.linalg.svd(J, compute_uv=False).min() < 1e-2:
        return  # near a singularity the task inertia does not exist (refused elsewhere)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    Mi = np.linalg.inv(M)
    Lam = np.linalg.inv(J @ Mi @ J.T)
    cv = np.diag(model.damping)
    m = 1.0 / (J @ Mi @ J.T)[2, 2]
    b = m * (J @ Mi @ cv @ Mi @ J.T @ Lam)[2, 2]
    ap = axis_parameters(panda, q, axis="z", gravity="estimated")
    assert ap.robot_inertia == pytest.approx(m, rel=1e-9)
    assert ap.locked_inertia == pytest.approx(Lam[2, 2], rel=1e-9)
    assert ap.viscous_friction == pytest.approx(b, rel=1e-7, abs=1e-12)
    # the gravity the 95 % model leaves on the hand: m e_zᵀ J M⁻¹ (0.95 g − g), RNEA at rest
    g = pin.rnea(model, data, q, np.zeros(7), np.zeros(7))
    fd = m * (J @ Mi @ (-0.05 * g))[2]
    assert ap.disturbance_force == pytest.approx(fd, rel=1e-9, abs=1e-12)
    assert axis_parameters(panda, q, axis="z", gravity="exact").disturbance_force == 0.0


def test_the_ready_pose_axis_is_not_1kg(panda, library):
    from hiac_design.robots import Robot

    assert isinstance(panda, Robot)  # the interface the two-link arm implements
    ap = axis_parameters(panda, np.array(panda.q_ready), axis="z")
    model, data, fid = library
    q = np.array(panda.q_ready)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    assert ap.robot_inertia == pytest.approx(1.0 / (J @ np.linalg.solve(M, J.T))[2, 2],
                                             rel=1e-9)
    assert ap.robot_inertia > 2.0 and ap.locked_inertia > ap.robot_inertia  # not 1 kg
    assert ap.inertia_estimate == pytest.approx(0.95 * ap.robot_inertia, rel=1e-9)
    assert ap.frame == "panda_hand_tcp" and ap.joint_limit_distance > 0


def test_inverse_kinematics_reaches_the_contact_pose(panda):
    q = panda.inverse_kinematics([0.36, 0.0, 0.08])
    assert np.allclose(panda.position(q), [0.36, 0.0, 0.08], atol=1e-9)
    # the hand keeps the ready pose's orientation (pointing down)
    R0 = panda._placement(np.array(panda.q_ready)).rotation.copy()
    assert np.allclose(panda._placement(q).rotation, R0, atol=1e-8)


def test_a_pose_tasks_rotation_is_measured_from_the_ready_pose(panda, library):
    """task = "pose": the rotation coordinates are the rotation vector of R R_refᵀ (the ready
    pose's orientation, which the inverse kinematics keeps), as admittance_controller measures
    its offset. At the contact pose — the hand pointing down, an absolute rotation of angle π
    whose log is discontinuous — they are 0, and their rate along any q̇ is the frame's
    angular velocity as Pinocchio gives it (central differences against J q̇, 1e-7), on
    both sides of the pose (no 2π jump)."""
    import pinocchio as pin

    from hiac_design.robots.urdf import UrdfRobot

    model, data, fid = library
    pose = UrdfRobot.packaged("panda", task="pose")
    q0 = pose.inverse_kinematics([0.36, 0.0, 0.08])
    q = np.zeros(model.nq)
    q[:7] = q0
    pin.framesForwardKinematics(model, data, q)
    assert np.linalg.norm(pin.log3(data.oMf[fid].rotation)) == pytest.approx(np.pi, abs=1e-6)
    assert pose.task_axes == ("x", "y", "z", "rx", "ry", "rz")
    np.testing.assert_allclose(pose.position(q0), [0.36, 0.0, 0.08, 0.0, 0.0, 0.0],
                               atol=1e-8)
    rng = np.random.default_rng(7)
    for _ in range(3):
        qd = rng.standard_normal(7)
        h = 1e-6
        rate = (pose.position(q0 + h * qd) - pose.position(q0 - h * qd)) / (2 * h)
        v = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:, :7] @ qd
        np.testing.assert_allclose(rate, v, rtol=0, atol=1e-7 * np.abs(v).max())


def test_panda_run_against_an_independent_integration(panda, library):
    """Noise off: replaying the held torques of a Panda run through scipy's DOP853 on q̈
    formed here from the library's CRBA, RNEA and frame Jacobian (not the simulator's
    computeAllTerms path) reproduces J2 to 1e-6."""
    from scipy.integrate import solve_ivp

    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.simulate import Runs, simulate_robot

    model, data, fid = library
    q0 = panda.inverse_kinematics([0.36, 0.0, 0.08])
    U, V, z0 = np.array([[0.0, 0.0], [0.0, -1.0]]), np.array([-0.05, 0.05]), np.ones(2)
    axis = robot_axis(Hd=1.0, Cd=46.62, Kd=618.03, Kd_ref=529.70, Lp=2000.0, Lv=62.61, Hm=0.1,
                      Cm=2.0, force_delay_samples=1, reference=(U, V, z0))
    r = simulate_robot(RobotSetup.of(panda, q0=q0, task_axis="z").with_(rk4_steps=2), axis,
                       Runs([500.0], [0.5], 1.0))
    assert r.stable[0]
    zc = panda.position(q0)[2]
    cv = np.asarray(model.damping)

    def f(t, y, tau):
        q, v = y[:7], y[7:]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.rnea(model, data, q, v, np.zeros(7))
        Jz = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[2]
        pin.forwardKinematics(model, data, q, v, np.zeros(7))
        jdq = pin.getFrameClassicalAcceleration(model, data, fid,
                                                pin.LOCAL_WORLD_ALIGNED).linear[2]
        pin.updateFramePlacements(model, data)
        z = data.oMf[fid].translation[2]
        rhs = tau - cv * v - nle - Jz * (0.1 * jdq + 2.0 * (Jz @ v) + 500.0 * (z - zc))
        return np.r_[v, np.linalg.solve(M + 0.1 * np.outer(Jz, Jz), rhs)]

    y = np.r_[r.q[0, 0], r.qd[0, 0]]
    zs = []
    for k in range(len(r.t)):
        pin.framesForwardKinematics(model, data, y[:7])
        zs.append(data.oMf[fid].translation[2] - zc)
        y = solve_ivp(f, (0.0, 1e-3), y, method="DOP853", rtol=1e-11, atol=1e-12,
                      args=(r.torque[0, k],)).y[:, -1]
    J2 = 0.5 * 1e-3 * np.sum((np.array(zs) - r.x_ref[0]) ** 2)
    assert abs(r.J2[0] - J2) <= 1e-6 * J2


def _short_panda(tmp_path, horizon=1.0):
    text = (ROOT / "examples" / "panda.toml").read_text()
    text = text.replace("horizon = 10.0", f"horizon = {horizon}")
    p = tmp_path / "panda.toml"
    p.write_text(text)
    return p


def test_cli_axis_simulate_and_validate_with_the_panda(tmp_path, capsys, library):
    p = _short_panda(tmp_path)
    assert main(["axis", str(p), "--robot", "urdf", "--json"]) == 0
    ax = json.loads(capsys.readouterr().out)
    assert ax["frame"] == "panda_hand_tcp" and ax["axis"] == "z" and len(ax["q0"]) == 7
    assert ax["gravity"] == "exact" and ax["disturbance_force"] == 0.0
    # the contact pose: Λ_zz from the library's Jacobian and CRBA at the q0 it reports
    model, data, fid = library
    q0 = np.array(ax["q0"])
    J = pin.computeFrameJacobian(model, data, q0, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    M = pin.crba(model, data, q0)
    M = np.triu(M) + np.triu(M, 1).T
    assert ax["robot_inertia"] == pytest.approx(
        1.0 / (J @ np.linalg.solve(M, J.T))[2, 2], rel=1e-9)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    assert ax["joint_limit_distance"] == pytest.approx(np.min(np.minimum(q0 - lo, hi - q0)))
    assert np.allclose(ax["position"], [0.36, 0.0, 0.08], atol=1e-9)  # Section 5's pose
    assert main(["simulate", str(p), "--robot", "urdf", "--alpha", "0.5", "--json",
                 "--csv", str(tmp_path / "run.csv")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stable"] is True and out["J2"] > 0
    logged = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1)
    assert logged.shape == (1000, 1 + 3 + 2 + 7)


def test_bad_urdf_settings_are_refused(tmp_path, capsys):
    cases = [('[robot]\nkind = "urdf"\nmodel = "nao"\n', "robot.model"),
             ('[robot]\nkind = "urdf"\nframe = "no_such_frame"\n', "robot.frame"),
             ('[robot]\nkind = "urdf"\nq0 = [0.0, 1.0]\n', "robot.q0"),
             ('[robot]\nkind = "urdf"\nposition = [3.0, 0.0, 0.0]\n', "robot.position"),
             ('[robot]\nkind = "urdf"\naxis = "w"\n', "robot.axis")]
    for text, key in cases:
        p = tmp_path / "bad.toml"
        p.write_text(text)
        assert main(["axis", str(p), "--robot", "urdf"]) == 2
        err = capsys.readouterr().err
        assert key in err and "Traceback" not in err


@pytest.mark.parametrize("gravity", ["estimated", "exact"])
def test_the_apparent_mass_makes_the_model_agree_with_the_panda(gravity):
    """Noise off, the Panda simulated here for 10 s at the 21 α: the per-axis model with the
    apparent mass (and, under the paper's 95 % gravity model, the force the controller leaves
    on the hand) has J2 within 10 % of the Panda's at every stable α, and the same α* to one
    grid step; without that force the estimated-gravity model's J2 is orders of magnitude too
    small."""
    from hiac_design.config import RobotSettings, load_config
    from hiac_design.design import resolve, robot_of
    from hiac_design.robots.validate import validate_linear_model

    cfg = load_config(ROOT / "examples" / "panda.toml")
    base = resolve(cfg).one_axis("validate")
    setup = robot_of(RobotSettings(**{**{k: getattr(cfg.robot, k) for k in (
        "kind", "model", "frame", "position", "axis", "noise_std")}, "gravity": gravity}))
    v = validate_linear_model(setup, base, cfg.environment, cfg.adaptation, stiffness=[500.0],
                              horizon=10.0, target=cfg.target)
    both = v.stable_linear[0] & v.stable_robot[0]
    assert both.sum() >= 15
    ratio = v.J2_linear[0, both] / v.J2_robot[0, both]
    assert np.all(np.abs(ratio - 1.0) < 0.10), ratio
    assert abs(v.alpha_opt_linear[0] - v.alpha_opt_robot[0]) <= v.alpha_step + 1e-12
    assert v.agree, v.disagreements()
    if gravity == "estimated":
        plain = validate_linear_model(setup, base, cfg.environment, cfg.adaptation,
                                      stiffness=[500.0], alphas=[0.0, 1.0], horizon=1.0,
                                      target=cfg.target, disturbance=False)
        assert np.all(plain.J2_linear < 0.05 * plain.J2_robot)


def test_signoff_with_the_panda_checks_the_model_against_it(tmp_path, capsys):
    """A [robot] section naming the Panda puts the per-axis model beside the robot in the
    sign-off: the check reports both α*, the apparent mass and the frame, its verdict is the
    validation's, and the robot's response is a figure."""
    text = (ROOT / "examples" / "panda.toml").read_text()
    text = text.replace("horizon = 10.0", "horizon = 1.0").replace("period = 0.02 ",
                                                                    "period = 0.004 ")
    p = tmp_path / "panda.toml"
    p.write_text(text)
    main(["signoff", str(p), "-o", str(tmp_path / "r"), "--json"])
    out = json.loads(capsys.readouterr().out)
    checks = {c["name"]: c for c in out["checks"]}
    check = checks["robot: the linear model's stability verdicts hold on it"]
    alpha = checks["robot: the linear model's α* holds on it"]
    panda = UrdfRobot.packaged("panda")
    ap = axis_parameters(panda, panda.inverse_kinematics([0.36, 0.0, 0.08]), axis="z")
    assert "α* linear" in alpha["detail"] and f"m = {ap.robot_inertia:.4g} kg" in check["detail"]
    assert "panda_hand_tcp" in check["detail"]
    both = check["status"] == alpha["status"] == "pass"
    assert main(["validate", str(p), "--json"]) == (0 if both else 1)
    capsys.readouterr()
    assert (tmp_path / "r" / "robot_response.png").read_bytes()[:4] == b"\x89PNG"
    assert out["robot"]["frame"] == "panda_hand_tcp" and len(out["robot"]["poses"]["poses"])


def test_a_second_urdf_is_the_estimated_model(panda):
    """The estimated model from a second URDF: the same description gives m̂ = m; the default
    (every link at 0.95) gives 0.95 m — the library's CRBA read through both."""
    path = str(packaged_urdf("panda"))
    same = UrdfRobot(path=path, frame="panda_hand", locked=panda.locked, estimated_path=path)
    q = np.array(panda.q_ready)
    np.testing.assert_allclose(same.inertia(q, estimated=True), same.inertia(q), atol=1e-12)
    ap = axis_parameters(same, q, axis="z", gravity="estimated")
    assert ap.inertia_estimate == pytest.approx(ap.robot_inertia, rel=1e-12)
    assert ap.disturbance_force == pytest.approx(0.0, abs=1e-9)


def test_panda_runs_on_a_dask_cluster_equal_one_batch(panda):
    """A Dask cluster's executor runs chunks of Panda runs (the robot pickles by its URDF
    path and is rebuilt in the worker); the result equals one batch."""
    distributed = pytest.importorskip("distributed")
    from hiac_design.compute import executing
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.simulate import Runs, simulate_robot

    q0 = panda.inverse_kinematics([0.36, 0.0, 0.08])
    U, V, z0 = np.array([[0.0, 0.0], [0.0, -1.0]]), np.array([-0.05, 0.05]), np.ones(2)
    axis = robot_axis(Hd=1.0, Cd=46.62, Kd=618.03, Kd_ref=529.70, Lp=2000.0, Lv=62.61, Hm=0.1,
                      Cm=2.0, force_delay_samples=1, reference=(U, V, z0))
    args = (RobotSetup.of(panda, q0=q0, task_axis="z").with_(rk4_steps=2), axis,
            Runs([500.0, 1500.0, 500.0], [0.0, 0.5, 1.0], 1.0))
    one = simulate_robot(*args)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client, executing(client.get_executor(), chunk_size=2):
        two = simulate_robot(*args)
    np.testing.assert_allclose(two.J2, one.J2, rtol=1e-12)
    np.testing.assert_array_equal(two.stable, one.stable)


def test_cli_adp_on_the_panda(capsys):
    """``adp --robot urdf`` runs Algorithm 1 online on the Panda of examples/panda.toml: the
    LQR gain beside it is the ``lqr`` command's, and the learned gain comes with its
    distance from it (or no gain and the reason)."""
    p = str(ROOT / "examples" / "panda.toml")
    assert main(["lqr", p, "--json"]) == 0
    lqr = json.loads(capsys.readouterr().out)
    code = main(["adp", p, "--robot", "urdf", "--horizon", "4.5", "--json"])
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["K_lqr"], lqr["K"], rtol=1e-12)
    assert out["robot"] == "urdf" and out["frame"] == "panda_hand_tcp"
    if out["learned"]:
        # the measured input's last hold waits for its force (the delay, the sampling)
        assert code == 0 and out["t_l"] == pytest.approx(2.0 + out["input"]["force_shift"]
                                                         * 1e-3, abs=1e-12)
        K, Ks = np.array(out["K"]), np.array(lqr["K"])
        assert out["relative_error"] == pytest.approx(np.linalg.norm(K - Ks)
                                                      / np.linalg.norm(Ks), rel=1e-12)
    else:
        assert code == 1 and out["K"] is None and out["reason"]


@settings(deadline=None, max_examples=50)
@given(u=unit7, w=unit7)
def test_the_compiled_panda_is_the_library(panda, library, u, w):
    """The casadi model of the URDF (compiled, batched) equals the library at random states:
    frame position, Jacobian and J̇q̇, the estimated Ĥ and Ĉq̇ + Ĝ, and the plant's q̈ with the
    environment riding on the frame (the library's ABA on the same forces)."""
    model, data, fid = library
    q = _configuration(library, u)
    qd = 2.0 * (np.asarray(w) - 0.5)
    pos, J, jdq, Hh, nle = panda.controller_terms(q[None], qd[None], jit=False)
    pin.framesForwardKinematics(model, data, q)
    np.testing.assert_allclose(pos[0], data.oMf[fid].translation, atol=1e-12)
    Jl = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    np.testing.assert_allclose(J[0], Jl, atol=1e-12)
    pin.forwardKinematics(model, data, q, qd, np.zeros(7))
    a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
    np.testing.assert_allclose(jdq[0], a, atol=1e-10)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(Hh[0], 0.95 * M, atol=1e-12)
    np.testing.assert_allclose(nle[0], 0.95 * pin.rnea(model, data, q, qd, np.zeros(7)),
                               atol=1e-9)
    _, sensor = panda.plant(steps=1, h=1e-4, axis=2, runs=1, jit=False)
    tau = np.linspace(-3.0, 3.0, 7)
    env = np.array([[0.1], [2.0], [500.0], [pos[0, 2] - 0.01]])
    Hm, Cm, Gm, zc = env[:, 0]
    # the environment as an external force on the frame: F = −(H_m z̈ + C_m ż + G_m (z − z_c)),
    # solved with the library's ABA by the fixed point of z̈ (affine: two evaluations)
    def zdd_of(F):
        qdd = pin.aba(model, data, q, qd, tau - np.asarray(model.damping) * qd + Jl[2] * F)
        return Jl[2] @ qdd + a[2], qdd
    z0, _ = zdd_of(-(Cm * (Jl[2] @ qd) + Gm * (pos[0, 2] - zc)))
    z1, _ = zdd_of(-(Cm * (Jl[2] @ qd) + Gm * (pos[0, 2] - zc)) - 1.0)
    zdd = z0 / (1.0 + Hm * (z0 - z1))  # z̈ = z0 − H_m z̈ (z0 − z1), solved for z̈
    F = -(Hm * zdd + Cm * (Jl[2] @ qd) + Gm * (pos[0, 2] - zc))
    assert sensor(q[None], qd[None], tau[None], env)[0] == pytest.approx(F, rel=1e-9,
                                                                          abs=1e-9)


def test_a_batched_panda_run_is_the_run_by_run_one(panda):
    """The compiled batch equals the library's run-by-run loop (the same seeded runs), and
    the Panda's datasets carry its 7 joints."""
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.simulate import Runs, simulate_robot

    q0 = panda.inverse_kinematics([0.36, 0.0, 0.08])
    U, V, z0 = np.array([[0.0, 0.0], [0.0, -1.0]]), np.array([-0.05, 0.05]), np.ones(2)
    axis = robot_axis(Hd=1.0, Cd=46.62, Kd=618.03, Kd_ref=529.70, Lp=2000.0, Lv=62.61, Hm=0.1,
                      Cm=2.0, force_delay_samples=1, reference=(U, V, z0))
    runs = Runs([500.0, 1500.0], [0.0, 1.0], 1.0, noise=True, seed=3)

    def setup(robot):
        return RobotSetup.of(robot, q0=q0, task_axis="z", noise_std=0.1).with_(rk4_steps=2)

    fast = simulate_robot(setup(panda), axis, runs)
    slow_robot = UrdfRobot.packaged("panda")
    slow_robot._m["casadi"] = slow_robot._m["casadi_jit"] = None  # the library, run by run
    slow = simulate_robot(setup(slow_robot), axis, runs)
    np.testing.assert_allclose(fast.x, slow.x, atol=1e-12)
    np.testing.assert_allclose(fast.J2, slow.J2, rtol=1e-9)
    assert fast.to_dataset().sizes["joint"] == 7
