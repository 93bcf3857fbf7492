"""MuJoCo as the second engine (robots/mujoco_engine.py): the same controller on a plant
nobody here wrote, against the native plants.

Independent references: MuJoCo's own dynamics (its URDF import, CRBA, RNE, contact solver and
RK4) against Pinocchio's and the arm's casadi equations; an energy balance for the peak force
of an impact (½ m v² = ½ k x², so F = v √(k m)) computed here from the apparent mass.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiac_design import load_config, parse_config, resolve
from hiac_design.cli import main
from hiac_design.design import robot_of
from hiac_design.robots.base import axis_parameters
from hiac_design.robots.native_engine import _plant
from hiac_design.robots.reports import contact_report
from hiac_design.robots.start import approach_state
from hiac_design.robots.two_link import TwoLinkArm

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def panda():
    cfg = load_config("examples/panda.toml")
    return cfg, resolve(cfg), robot_of(cfg.robot)


def test_mujoco_reads_the_urdf_as_pinocchio_does(panda):
    """The model MuJoCo builds from the mesh-free URDF: H(q), G(q) and the frame's position
    equal Pinocchio's at random poses to machine precision."""
    from hiac_design.robots.mujoco_engine import mujoco_spec

    _, _, setup = panda
    r, q0 = setup.robot, setup.q0
    m = mujoco_spec(r, q0=q0, axis=2, surface=float(r.position(q0)[2]), timestep=5e-4,
                    stiffness=500.0, environment_inertia=0.1).compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for q in [q0, *(q0 + 0.3 * rng.standard_normal(7) for _ in range(4))]:
        d.qpos[:7], d.qvel[:] = q, 0.0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(M[:7, :7], r.inertia(q), atol=1e-13)
        np.testing.assert_allclose(d.qfrc_bias[:7], r.gravity(q), atol=1e-12)
        np.testing.assert_allclose(d.site("ee_site").xpos, r.position(q), atol=1e-14)


def _j2_both(setup, axis, alphas, horizon):
    return {e: setup.with_(engine=e).simulate(axis, alphas=alphas, horizon=horizon)
            for e in ("native", "mujoco")}


def test_the_pandas_j2_is_the_same_in_mujoco(panda):
    """Attached environment, noise off, α ∈ {0, 0.5, 1}: J2 to 1e-3 relative. Both engines
    integrate by classical RK4, the native plant at 0.5 ms, MuJoCo at 0.25 ms; the residue
    is MuJoCo's attachment, a constraint soft over two of its steps (measured: 8e-4 at
    1500 N/m over 2 s, 3e-3 at MuJoCo's step equal to the native one)."""
    _, design, setup = panda
    runs = _j2_both(setup, design.axes[0], [0.0, 0.5, 1.0], 1.0)
    n, m = runs["native"], runs["mujoco"]
    assert n.stable.all() and m.stable.all()
    np.testing.assert_allclose(m.J2, n.J2, rtol=1e-3)
    np.testing.assert_allclose(m.force, n.force, atol=1e-3 * np.abs(n.force).max())


def test_the_arms_j2_is_the_same_in_mujoco():
    """The arm as generated MJCF, Coulomb friction off (MuJoCo's frictionloss is a
    dry-friction constraint with stiction, the native plant's c sign(q̇) is not: with it on
    the engines differ by 0.7 % at α = 0): J2 to 1e-3 relative, the same verdicts."""
    from hiac_design.config import RobotSettings

    cfg = load_config("examples/two_link.toml")
    axis = resolve(cfg).axes[0]
    setup = robot_of(RobotSettings(kind="two-link",
                                                   joint_coulomb_friction=0.0))
    runs = _j2_both(setup, axis, [0.0, 0.5, 1.0], 2.0)
    n, m = runs["native"], runs["mujoco"]
    np.testing.assert_array_equal(m.stable, n.stable)
    assert n.stable[:2].all()
    np.testing.assert_allclose(m.J2[n.stable], n.J2[n.stable], rtol=1e-3)


def _free_impact(robot, q0, axis, k, v, engine, *, side, steps, dist, ts=1e-3, T=0.3):
    """The controller off (τ = G(q) of the robot's own model), no damping anywhere: the
    force samples of an approach at v onto a spring k."""
    from hiac_design.robots.mujoco_engine import MujocoPlant

    p0 = np.asarray(robot.position(q0))
    q, qd = approach_state(robot, q0, p0, axis=axis, side=side, approach=(dist, v),
                           contact="unilateral", sample_time=ts)
    env = np.array([[0.0], [0.0], [k], [p0[axis]], [1.0], [side]])
    if engine == "native":
        hold, sensor = _plant(robot, steps, ts / steps, 1, axis)
    else:
        plant = MujocoPlant(robot, steps=steps, h=ts / steps, axis=axis, env=env, q0=q0,
                            contact="unilateral", side=side)
        hold, sensor = plant.hold, plant.sensor
    Q, V, F = q[None].copy(), qd[None].copy(), []
    for _ in range(round(T / ts)):
        tau = np.asarray(robot.gravity(Q[0])).reshape(1, -1)
        Q, V = hold(Q, V, tau, env)
        F.append(float(sensor(Q, V, tau, env)[0]))
    return np.arange(len(F)) * ts, np.array(F)


@pytest.mark.parametrize("engine", ["native", "mujoco"])
@pytest.mark.parametrize("robot_kind", ["panda", "arm"])
def test_the_peak_force_of_an_impact_is_the_energy_balance(engine, robot_kind, panda):
    """Unilateral contact, controller off, no damping, no joint friction, a massless
    environment: the peak force is v √(k m) with m the apparent mass at the surface, to 5 %
    in both engines; the spring throws the robot back, so the contact is lost after onset."""
    if robot_kind == "panda":
        from hiac_design.robots.urdf import UrdfRobot

        robot = UrdfRobot.packaged("panda", joint_viscous_friction=0.0)
        q0, axis, name, k, v, side, steps, dist = panda[2].q0, 2, "z", 1500.0, 0.05, -1.0, 2, 5e-3
    else:
        robot = TwoLinkArm(joint_viscous_friction=0.0, joint_coulomb_friction=0.0)
        q0 = robot.inverse_kinematics([-0.9, 0.5])
        axis, name, k, v, side, steps, dist = 0, "X", 1000.0, 0.1, 1.0, 10, 1e-2
    m = axis_parameters(robot, q0, axis=name, gravity="exact").robot_inertia
    t, F = _free_impact(robot, q0, axis, k, v, engine, side=side, steps=steps, dist=dist)
    assert np.abs(F).max() == pytest.approx(v * np.sqrt(k * m), rel=0.05)
    report = contact_report(t, F, contact="unilateral")
    assert report["onset"] == pytest.approx(dist / v, abs=3e-3)
    assert report["losses"] >= 1 and report["first_loss"] > report["onset"]


def test_a_reference_beyond_the_torque_limits_is_not_usable(tmp_path, capsys):
    """A reference 40 times the Panda's (x0 → 2 m into the stiff object) asks more than the
    URDF's joint torques: the run names the joint and its ratio, and is not usable (exit 1)."""
    from pathlib import Path

    text = Path("examples/panda.toml").read_text().replace("V = [[-0.05, 0.05]]",
                                                           "V = [[-2.0, 2.0]]")
    p = tmp_path / "far.toml"
    p.write_text(text + "\n")
    code = main(["simulate", str(p), "--robot", "urdf", "--json", "--quiet"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["usable"] is False
    assert any("panda_joint" in x and "torque" in x for x in out["limits"]["exceeded"])
    assert max(out["limits"]["torque_ratio"]) > 1


def test_the_robot_run_flags(capsys):
    code = main(["simulate", "--robot", "two-link", "--engine", "mujoco", "--json",
                 "--quiet"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["engine"] == "mujoco" and out["contact"] == "attached"
    assert out["contact_report"]["losses"] == 0
    assert main(["simulate", "--robot", "two-link", "--approach", "0.01,0.1"]) == 2
    assert "--approach" in capsys.readouterr().err
    assert main(["simulate", "--engine", "mujoco"]) == 2
    assert "--engine" in capsys.readouterr().err


def test_a_retraction_is_not_a_bounce():
    """The arm's shipped reference (x0 = 1 + sin 8t scaled, oscillating about its start)
    leaves the unilateral surface where it retracts: each loss of contact falls where the
    reference moves away from the surface (read here from the run's own x0 samples), the
    approach check names them retractions and passes. A constant reference that presses
    into the surface and still loses contact bounces: that fails, and says so."""
    from hiac_design.config import apply_change
    from hiac_design.robots.simulate import contact_side
    from hiac_design.signoff.robot import approach_runs, contact_check

    design = resolve(load_config("examples/two_link.toml"))
    run = approach_runs(design)["native"].result()
    c = run.contact[0]
    assert c["losses"] >= 1 and c["retractions"] == c["losses"] and c["bounces"] == 0
    # every loss where x0 moves away from the surface (the reference as the run sampled it)
    a = design.axes[0]
    t = run.t
    from hiac_design._linalg import exosystem_samples

    x0 = exosystem_samples(a.Ur, a.z0, a.ts, t.size) @ a.Vr
    side = contact_side(x0)
    on = np.abs(run.force[0]) > 1e-6
    k0 = int(np.argmax(on))
    lost = k0 + np.flatnonzero(on[k0:-1] & ~on[k0 + 1:]) + 1
    assert lost.size == c["losses"]
    assert all(side * (x0[k] - x0[k - 1]) < 0 for k in lost)
    figures = []
    check = contact_check(design, figures)
    assert check.passed and "a retraction the reference commands" in check.detail
    assert "bounces" not in check.detail
    assert figures and figures[0][0] == "robot_approach.png"
    # a reference that presses (x0 = 1 cm into the surface, held): a loss is a bounce
    text = apply_change(Path("examples/two_link.toml").read_text(),
                        {"reference.U": [[0.0]], "reference.V": [[1.0]],
                         "reference.z0": [0.01]})
    pressing = resolve(parse_config(text))
    c = approach_runs(pressing)["native"].result().contact[0]
    assert c["bounces"] >= 1 and c["retractions"] == 0
    check = contact_check(pressing, [])
    assert not check.passed and "it bounces" in check.detail


def test_the_contact_page_table_panda_native_row():
    """docs/contact.md's table: the Panda row of the native engine, recomputed."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("contact_onset",
                                                  Path("examples/contact_onset.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    att = mod.alpha_curve("panda.toml", "native", "attached")
    uni = mod.alpha_curve("panda.toml", "native", "unilateral")
    row = (f"| Panda (examples/panda.toml) | native | {att[2]:g} | {uni[2]:g} | "
           f"{int(np.sum(uni[3] > 0))} of {len(uni[0])} |")
    assert row in Path("docs/contact.md").read_text()


def test_validate_reports_the_contact_of_its_robot_runs(capsys):
    """validate with an approach: per α the losses, the onset and the peak force of the
    robot's runs (the arm's reference pulls it off the surface: it loses contact)."""
    code = main(["validate", "--robot", "two-link", "--environment-stiffness", "150",
                 "--contact", "unilateral", "--approach", "0.005,0.02", "--json", "--quiet"])
    env = json.loads(capsys.readouterr().out)["environments"][0]
    assert code in (0, 1) and len(env["contact_losses"]) == len(env["alpha"])
    assert all(o is not None and o > 0 for o in env["contact_onset"])
    assert max(env["contact_losses"]) >= 1 and env["limits_exceeded"] == []


def test_both_engines_in_the_sign_off_are_compared():
    """[robot] engine = "both": the approach check runs the native plant and MuJoCo and
    reports each; on the arm they agree on the onset (the same sample)."""
    from pathlib import Path

    from hiac_design import parse_config
    from hiac_design.signoff.robot import approach_runs, contact_check

    text = Path("examples/two_link.toml").read_text().replace(
        'kind = "two-link"', 'kind = "two-link"\nengine = "both"', 1)
    design = resolve(parse_config(text))
    runs = {e: r.result() for e, r in approach_runs(design).items()}
    assert set(runs) == {"native", "mujoco"}
    assert runs["native"].contact[0]["onset"] == runs["mujoco"].contact[0]["onset"]
    check = contact_check(design, [])
    assert "native:" in check.detail and "mujoco:" in check.detail
