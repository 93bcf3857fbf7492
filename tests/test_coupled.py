"""The coupled model of several task axes (hiac_design.stage2.implementation.coupled,
hiac_design.robots.coupling): against the one-axis models side by side, against the one-axis
models in the coordinates that decouple it, against the robot's own period map, and a pose
where the coupling overturns the one-axis verdict, and the admittance rule's other selected axes
with their own gains."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiac_design import default_config, load_config, resolve
from hiac_design.exceptions import ParameterError
from hiac_design.robots.base import axis_parameters
from hiac_design.robots.coupling import coupled_axes, task_coupling
from hiac_design.robots.floquet import RobotLoop, robot_floquet
from hiac_design.stage2.implementation import period_maps, sample_maps, snap_alpha
from hiac_design.stage2.implementation.coupled import (
    CoupledAxes,
    coupled_period_map,
    coupled_sample_maps,
    coupled_stability,
)
from hiac_design.stage2.switched import Verdict

EXAMPLES = Path(__file__).parents[1] / "examples"
# a warning here is a bug (a share of a mode with no motion was 0/0 once)
pytestmark = pytest.mark.filterwarnings("error")


@functools.cache
def _variants():
    """The default axis under every plant, sensor and velocity measurement, the admittance
    rule and the Cartesian impedance."""
    ax = resolve(default_config()).axes[0]
    out = [ax, ax.with_(plant="semi-implicit-euler"), ax.with_(plant="rk4"),
           ax.with_(force_measurement="antialias", force_antialias_order=1,
                    force_antialias_cutoff=200.0),
           ax.with_(force_measurement="antialias", force_antialias_order=2,
                    force_antialias_cutoff=200.0),
           ax.with_(velocity_measurement="filtered-difference", velocity_filter_cutoff=100.0)]
    ros2 = resolve(load_config(EXAMPLES / "ros2_admittance.toml")).axes[0]
    cart = resolve(default_config().with_keys({"controller.kind": "cartesian-impedance",
                                               "switching.duty_cycle": 0.0})).axes[0]
    return (*out, ros2, cart)


@pytest.mark.parametrize("axis", _variants(), ids=lambda a: f"{a.controller}-{a.plant}-"
                         f"{a.sensor_states}-{a.velocity_states}")
def test_diagonal_matrices_are_the_one_axis_models_side_by_side(axis):
    """With diagonal M, M̂, B the coupled maps are the one-axis maps of :func:`sample_maps`
    on the diagonal blocks (to round-off of the matrix exponential) and exactly zero off it,
    for three axes with their own m, environment and gains."""
    axes = [axis, axis.with_(Gm=2 * axis.Gm, robot_inertia=1.5 * axis.m),
            axis.with_(Hm=0.0, Cm=0.0, Gm=0.0)]
    Gi, Ga, S = coupled_sample_maps(CoupledAxes.decoupled(axes))
    for joint, one in zip((Gi, Ga), sample_maps(axes)[:2], strict=True):
        D = one.shape[1]
        for i in range(3):
            for j in range(3):
                block = joint[i * D:(i + 1) * D, j * D:(j + 1) * D]
                if i == j:
                    assert np.abs(block - one[i]).max() <= 1e-9 * np.abs(one[i]).max()
                else:
                    assert not block.any()
    Psi, ref = coupled_period_map(CoupledAxes.decoupled(axes), 0.5), period_maps(axes, [0.5])
    for i in range(3):
        blk = Psi[i * S:(i + 1) * S, i * S:(i + 1) * S]
        assert np.abs(blk - ref[i, 0]).max() <= 1e-9 * np.abs(ref[i, 0]).max()


def _orthogonal(angles) -> np.ndarray:
    """A 3x3 rotation from three angles (z-y-x)."""
    a, b, c = angles
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    return Rz @ Ry @ Rx


@settings(max_examples=25, deadline=None)
@given(st.tuples(*[st.floats(-np.pi, np.pi)] * 3),
       st.lists(st.floats(0.5, 8.0), min_size=3, max_size=3),
       st.lists(st.floats(0.8, 1.2), min_size=3, max_size=3),
       st.lists(st.floats(0.0, 2.0), min_size=3, max_size=3),
       st.sampled_from([0.0, 0.35, 1.0]), st.sampled_from([0, 1, 2, 4, 6, 7]))
def test_the_coupled_model_is_the_one_axis_models_in_modal_coordinates(angles, m, ratio, b,
                                                                         alpha, variant):
    """M = U diag(m) Uᵀ, M̂ = U diag(r m) Uᵀ, B = U diag(b) Uᵀ with U orthogonal, the same
    controller and environment on every axis: in y = Uᵀ x the loop is three one-axis loops
    with m_i, r_i m_i, b_i, so Ψ = (U ⊗ I) diag(Ψ_i) (U ⊗ I)ᵀ, a matrix identity (not an
    eigenvalue match)."""
    axis = _variants()[variant]
    U = _orthogonal(angles)
    one = [axis.with_(robot_inertia=mi, inertia_estimate=ri * mi, viscous_friction=bi)
           for mi, ri, bi in zip(m, ratio, b, strict=True)]
    c = CoupledAxes([axis] * 3, U @ np.diag(m) @ U.T,
                    U @ np.diag([ri * mi for mi, ri in zip(m, ratio, strict=True)]) @ U.T,
                    U @ np.diag(b) @ U.T)
    S = axis.state_dim
    blocks = period_maps(one, [alpha])[:, 0]
    ref = np.zeros((3 * S, 3 * S))
    for i in range(3):
        ref[i * S:(i + 1) * S, i * S:(i + 1) * S] = blocks[i]
    T = np.kron(U, np.eye(S))
    ref = T @ ref @ T.T
    got = coupled_period_map(c, alpha)
    assert np.abs(got - ref).max() <= 1e-8 * max(1.0, np.abs(ref).max())


def test_one_task_axis_is_the_axis_parameters():
    """task_coupling on one axis is axis_parameters' m, m̂, b (the arm and the Panda), and
    on all axes M is symmetric positive definite with the one-axis m = 1/(M⁻¹)_ii."""
    for cfg in (load_config(EXAMPLES / "two_link.toml"), load_config(EXAMPLES / "panda.toml")):
        setup = resolve(cfg).robot
        for name in setup.robot.task_axes:
            one = task_coupling(setup.robot, setup.q0, axes=[name])
            ap = axis_parameters(setup.robot, setup.q0, axis=name, gravity=setup.gravity)
            np.testing.assert_allclose([one.mass[0, 0], one.mass_estimate[0, 0],
                                        one.friction[0, 0]],
                                       [ap.robot_inertia, ap.inertia_estimate,
                                        ap.viscous_friction], rtol=1e-12, atol=1e-15)
        full = task_coupling(setup.robot, setup.q0)
        assert np.linalg.eigvalsh(full.mass).min() > 0
        i = setup.axis
        assert abs(1 / np.linalg.inv(full.mass)[i, i] / setup.axis_parameters().robot_inertia
                   - 1) < 1e-12


def test_bad_matrices_are_refused():
    ax = resolve(default_config()).axes[0]
    with pytest.raises(ParameterError, match="mass"):
        CoupledAxes([ax, ax], np.array([[1.0, 2.0], [2.0, 1.0]]), np.eye(2), np.zeros((2, 2)))
    with pytest.raises(ParameterError, match="friction"):
        CoupledAxes([ax, ax], np.eye(2), np.eye(2), np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="axes"):
        CoupledAxes([ax, ax.with_(force_delay_samples=2)], np.eye(2), np.eye(2),
                    np.zeros((2, 2)))
    with pytest.raises(ParameterError, match="axes"):
        task_coupling(resolve(load_config(EXAMPLES / "two_link.toml")).robot.robot,
                      np.zeros(2), axes=["X", "X"])


def _robot_multipliers(design, axis, k, alpha):
    """Every multiplier of the robot's monodromy matrix (central differences on its runs)."""
    loop = RobotLoop.of(design.robot, axis)
    _, Ni = snap_alpha(alpha, axis.N)
    _, J, _ = loop.fixed_point(Ni=np.array([Ni]), stiffness=np.array([k]),
                               targets=tuple(np.array([v]) for v in
                                             (axis.Hd, axis.Cd, axis.Kd, axis.Kd_ref)))
    return np.linalg.eigvals(J[0])


def _panda(keys):
    return resolve(load_config(EXAMPLES / "panda.toml").with_keys(keys))


@pytest.mark.parametrize(("keys", "k", "alpha"), [
    ({}, 45000.0, 0.5),
    ({"controller.kind": "cartesian-impedance", "switching.duty_cycle": 0.0}, 500.0, 0.0),
    ({"controller.kind": "ros2-admittance", "switching.duty_cycle": 1.0,
      "implementation.desired_integrator": "semi-implicit-euler"}, 5000.0, 1.0),
], ids=["hiac", "cartesian-impedance", "ros2-admittance"])
def test_panda_three_axes_coupled_rho_is_the_robots(keys, k, alpha):
    """examples/panda.toml on its three translational axes, where one task mode dominates the
    robot's monodromy matrix (above its null-space modes, 0.93): the coupled model's ρ equals
    ρ_robot of the robot's own period map to 1e-3, and every multiplier of the coupled model
    above 0.3 is one of the robot's to 1e-3. The Cartesian impedance runs on every axis
    with one stiffness: there the one-axis model misses ρ by more than 1e-2."""
    design = _panda(keys)
    axis = design.axes[0]
    axis = axis.with_(Gm=k, **design.controller.spec.pose_changes(design, design.robot.q0))
    robot = _robot_multipliers(design, axis, k, alpha)
    lam = np.linalg.eigvals(coupled_period_map(coupled_axes(design.robot, axis), alpha))
    rho_robot = float(np.abs(robot).max())
    assert rho_robot > 0.95  # a task mode, not the null space's 0.93, dominates
    assert abs(float(np.abs(lam).max()) / rho_robot - 1) < 1e-3
    for z in lam[np.abs(lam) > 0.3]:
        assert np.abs(robot - z).min() < 1e-3 * abs(z)
    one = float(np.abs(np.linalg.eigvals(period_maps(axis, [alpha])[0, 0])).max())
    if axis.controller == "cartesian-impedance":
        assert abs(one / rho_robot - 1) > 1e-2


@pytest.fixture(scope="module")
def mismatched_arm():
    """The arm of Table I whose estimated model has link masses 0.5 and 1.1 kg (not 95 % of
    both): Λ⁻¹ Λ̂ has off-diagonal terms, and the axes' commands reach each other."""
    cfg = load_config(EXAMPLES / "two_link.toml").with_keys(
        {"robot.estimated_link_masses": [0.5, 1.1], "robot.joint_coulomb_friction": 0.0,
         "robot.noise_std": 0.0, "environment.stiffness": 150.0,
         "switching.duty_cycle": 0.95})
    return resolve(cfg)


def test_a_pose_where_the_coupling_overturns_the_one_axis_verdict(mismatched_arm):
    """At the start pose, k_e = 150 N/m, α = 0.95: each axis alone (its own m, m̂, b) is
    stable; the coupled loop is not, and neither is the robot (its own period map, by
    algorithmic differentiation and by central differences, ρ within 1e-3 of the coupled
    model's). The sign-off takes the coupled verdict: its coupled check fails and names the
    cell."""
    from hiac_design.signoff.coupled import coupled_check

    design = mismatched_arm
    setup, axis = design.robot, design.axes[0]
    alone = []
    for name in setup.robot.task_axes:
        one = task_coupling(setup.robot, setup.q0, axes=[name])
        ax = axis.with_(robot_inertia=one.mass[0, 0], inertia_estimate=one.mass_estimate[0, 0],
                        viscous_friction=one.friction[0, 0])
        if name != setup.task_axis:
            ax = ax.with_(Hm=0.0, Cm=0.0, Gm=0.0)
        alone.append(coupled_stability(CoupledAxes.decoupled([ax]), [0.95]).verdict[0])
    assert alone == [Verdict.STABLE, Verdict.STABLE]
    coupled = coupled_stability(coupled_axes(setup, axis), [0.95])
    assert coupled.verdict[0] == Verdict.UNSTABLE
    loop = RobotLoop.of(setup, axis)
    for route in ("ad", "fd"):
        fl = robot_floquet(loop, stiffness=[150.0], alphas=[0.95],
                           targets=(axis.Hd, axis.Cd, axis.Kd, axis.Kd_ref), route=route)
        assert abs(fl.spectral_radius[0] / coupled.spectral_radius[0] - 1) < 1e-3
        assert fl.spectral_radius[0] > 1 + fl.tolerance
    check = coupled_check(design)
    assert check.status == "fail"
    assert "α = 0.95" in check.detail and "calls stable and the coupled loop does not" in \
        check.detail



def test_axis_prints_the_coupling(capsys):
    """``hiac-design axis`` shows the task axes' apparent-mass matrix and its estimate
    (tests/test_reduction.py holds its JSON against the arm's exact Λ)."""
    from hiac_design.cli import main

    assert main(["axis", str(EXAMPLES / "two_link.toml")]) == 0
    out = capsys.readouterr().out
    assert "M = ((Λ⁻¹)_SS)⁻¹" in out and "    X " in out and "    Y " in out


_FILE = """panda_admittance:
  ros__parameters:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
             panda_joint6, panda_joint7]
    ft_sensor:
      frame:
        id: panda_link8
      filter_coefficient: 0.05
    admittance:
      selected_axes: [true, true, false, false, false, false]
      mass: [{m_x}, 1.5, 1.0, 1.0, 1.0, 1.0]
      damping_ratio: [{zeta_x}, 0.8, 0.9376, 1.0, 1.0, 1.0]
      stiffness: [{k_x}, 100.0, 618.0339887498986, 10.0, 10.0, 10.0]
"""


def _panda_file(tmp_path, select_x=True, **x):
    """The Panda's admittance rule from a controller file that selects x and y (their own
    M, D, K) besides the task axis z (selected by the design: the file's z is read); with
    ``select_x`` False, x unselected (the rule runs there all the same, without force)."""
    text = _FILE.format(**x).replace("[true, true, false",
                                     f"[{'true' if select_x else 'false'}, true, true")
    path = tmp_path / "panda_admittance.yaml"
    path.write_text(text)
    return _panda({"controller.kind": "ros2-admittance", "switching.duty_cycle": 1.0,
                   "implementation.desired_integrator": "semi-implicit-euler",
                   "controller.parameters": str(path), "controller.node": "panda_admittance"})


@pytest.mark.parametrize(("x", "k", "stable"), [
    ({"m_x": 2.0, "zeta_x": 1.0, "k_x": 300.0}, 5000.0, True),
    ({"m_x": 0.05, "zeta_x": 0.05, "k_x": 20000.0}, 500.0, False),
    ({"m_x": 0.05, "zeta_x": 0.05, "k_x": 20000.0, "select_x": False}, 500.0, False),
], ids=["own-gains", "unstable-x", "unstable-x-unselected"])
def test_the_files_other_axes_run_with_their_own_gains(tmp_path, x, k, stable):
    """A controller file selecting x, y and z: the robots run the rule on all three, x and y
    with the file's M, D = 2ζ√(MK), K; the coupled model does too, and its ρ and every
    multiplier above 0.3 are the robot's own period map's to 1e-3 (where a task mode
    dominates: k_e = 5000 N/m). With a light, barely damped, stiff x the robot is unstable
    at 500 N/m, the one-axis model of z is not, and the sign-off's coupled check fails naming
    x and the file's gains — with x unselected too: selected_axes masks only the force
    (admittance_rule_impl.hpp), so the rule's M, D, K run on x all the same."""
    from hiac_design.signoff.coupled import coupled_check

    design = _panda_file(tmp_path, **x)
    setup = design.robot
    M, z, K = x["m_x"], x["zeta_x"], x["k_x"]
    keys = ("Hd", "Cd", "Kd", "Kd_ref")
    assert [setup.other_axes[0][k] for k in keys] == pytest.approx(
        (M, 2 * z * np.sqrt(M * K), K, K), rel=1e-12)
    assert [setup.other_axes[1][k] for k in keys] == pytest.approx(
        (1.5, 2 * 0.8 * np.sqrt(150.0), 100.0, 100.0))
    assert setup.other_axes[2] is None  # the environment's axis: the design's target
    axis = design.axes[0].with_(Gm=k, **design.controller.spec.pose_changes(
        design, setup.q0))
    robot = _robot_multipliers(design, axis, k, 1.0)
    lam = np.linalg.eigvals(coupled_period_map(coupled_axes(setup, axis), 1.0))
    assert abs(float(np.abs(lam).max()) / float(np.abs(robot).max()) - 1) < 1e-3
    for zz in lam[np.abs(lam) > 0.3]:
        assert np.abs(robot - zz).min() < 1e-3 * abs(zz)
    one = float(np.abs(np.linalg.eigvals(period_maps(axis, [1.0])[0, 0])).max())
    check = coupled_check(design)
    assert "x the file's own M" in check.detail
    assert setup.other_axes[0]["selected"] is x.get("select_x", True)
    if stable:
        assert check.status == "pass"
    else:
        assert one < 1 < float(np.abs(robot).max())
        assert check.status == "fail" and "own gains on x" in check.remedy
        assert "masks only the force" in check.remedy


def test_the_file_writes_the_other_axes_it_signed(tmp_path):
    """The complete admittance_controller file of a design whose controller file selects x
    and y writes them selected with the gains the coupled check signed (M, ζ = D/(2√(MK)),
    K: the file's own, read back), and the task axis z with the design's; the rotational
    axes unselected. An axis the file leaves unselected is written unselected, with its
    file's gains (the rule runs there all the same, and the check ran it so)."""
    import yaml

    from hiac_design.signoff.controllers import controller_context, export_file
    from hiac_design.signoff.export import gains

    design = _panda_file(tmp_path, m_x=2.0, zeta_x=1.0, k_x=300.0)
    text = export_file("ros2-admittance", {**gains(design), "verdict": None,
                                            "signed_off": False}, controller_context(design))
    p = yaml.safe_load(text.split("hiac_design_signoff:")[0])["admittance_controller"][
        "ros__parameters"]["admittance"]
    assert p["selected_axes"] == [True, True, True, False, False, False]
    np.testing.assert_allclose(p["mass"][:3], [2.0, 1.5, design.axes[0].Hd], rtol=1e-12)
    np.testing.assert_allclose(p["damping_ratio"][:2], [1.0, 0.8], rtol=1e-12)
    np.testing.assert_allclose(p["stiffness"][:3], [300.0, 100.0, design.axes[0].Kd],
                               rtol=1e-12)
    # x unselected in the file: written unselected, with the gains the coupled check ran there
    design = _panda_file(tmp_path, select_x=False, m_x=2.0, zeta_x=1.0, k_x=300.0)
    text = export_file("ros2-admittance", {**gains(design), "verdict": None,
                                            "signed_off": False}, controller_context(design))
    p = yaml.safe_load(text.split("hiac_design_signoff:")[0])["admittance_controller"][
        "ros__parameters"]["admittance"]
    assert p["selected_axes"] == [False, True, True, False, False, False]
    np.testing.assert_allclose([p["mass"][0], p["stiffness"][0]], [2.0, 300.0], rtol=1e-12)


def test_a_file_selecting_an_axis_the_robot_lacks_is_not_signed(tmp_path):
    """The Panda's task is its translation (x, y, z). A controller file that also selects rx
    and rz runs the admittance on them with its own gains, which no model here has: the
    coupled check (a stability check: the sign-off cannot pass) fails naming the two axes and
    the file, and its remedy unselects them or models them (a pose task). The same file with
    them unselected is judged on x, y, z (and passes), and says that the rule runs on the
    rotations too, unmodelled on a position task."""
    from hiac_design.signoff.coupled import coupled_check

    design = _panda_file(tmp_path, m_x=2.0, zeta_x=1.0, k_x=300.0)
    path = Path(design.controller.parameters)
    path.write_text(path.read_text().replace("[true, true, true, false, false, false]",
                                             "[true, true, true, true, false, true]"))
    rot = resolve(design.config)
    assert rot.controller.spec.unmodelled_axes(rot.controller, rot.robot.robot.task_axes) == {
        "rx": True, "ry": False, "rz": True}
    check = coupled_check(rot)
    assert check.status == "fail"
    assert f"{str(path)!r} selects rx, rz" in check.detail
    assert "selected_axes false on rx, rz" in check.remedy
    path.write_text(path.read_text().replace("[true, true, true, true, false, true]",
                                             "[true, true, true, false, false, false]"))
    check = coupled_check(resolve(design.config))
    assert check.status == "pass"  # the rotations run there too, said, not judged
    assert "not modelled: rx, ry, rz, where the controller runs too" in check.detail
    assert 'task = "pose" models the rotations' in check.detail


def _pose_panda(tmp_path, keys):
    """The Panda with task = "pose" (x, y, z, rx, ry, rz); the admittance rule from a file
    selecting all six axes (x, y and the rotations with gains of their own)."""
    text = _FILE.format(m_x=2.0, zeta_x=1.0, k_x=300.0).replace(
        "[true, true, false, false, false, false]", "[true, true, true, true, true, true]")
    path = tmp_path / "panda_admittance.yaml"
    path.write_text(text)
    files = ({"controller.parameters": str(path), "controller.node": "panda_admittance"}
             if keys.get("controller.kind") == "ros2-admittance" else {})
    return _panda({"robot.task": "pose", **files, **keys})


@pytest.mark.parametrize(("keys", "k", "alpha"), [
    ({"controller.kind": "ros2-admittance", "switching.duty_cycle": 1.0,
      "implementation.desired_integrator": "semi-implicit-euler"}, 5000.0, 1.0),
    ({}, 45000.0, 0.5),
], ids=["ros2-admittance", "hiac"])
def test_a_pose_task_couples_all_six_axes(tmp_path, keys, k, alpha):
    """task = "pose" on the Panda: the apparent-mass matrix of all six axes (the rotations'
    rows are the frame's angular velocity) couples them. The admittance rule runs on each axis
    its file selects with that axis' own M, D, K — rx, ry, rz too; HIAC runs the design's
    target on every axis. The coupled model's ρ and every multiplier above 0.3 are the
    robot's own period map's (central differences) to 1e-3; the coupled check names the six
    axes and nothing is left unmodelled; the complete file writes the rotations selected with
    the file's gains."""
    import yaml

    from hiac_design.signoff.controllers import controller_context, export_file
    from hiac_design.signoff.coupled import coupled_check
    from hiac_design.signoff.export import gains

    design = _pose_panda(tmp_path, keys)
    setup = design.robot
    assert setup.robot.task_axes == ("x", "y", "z", "rx", "ry", "rz")
    c = task_coupling(setup.robot, setup.q0)
    assert c.mass.shape == (6, 6) and np.all(np.linalg.eigvalsh(c.mass) > 0)
    # the environment's axis alone is the position task's apparent mass
    one = task_coupling(setup.robot, setup.q0, axes=["z"])
    assert one.mass[0, 0] == pytest.approx(design.robot.axis_parameters().robot_inertia,
                                           rel=1e-12)
    assert design.controller.spec.unmodelled_axes(design.controller,
                                                  setup.robot.task_axes) == {}
    axis = design.axes[0].with_(Gm=k, **design.controller.spec.pose_changes(design, setup.q0))
    robot = _robot_multipliers(design, axis, k, alpha)
    lam = np.linalg.eigvals(coupled_period_map(coupled_axes(setup, axis), alpha))
    rho_robot = float(np.abs(robot).max())
    assert rho_robot > 0.95
    assert abs(float(np.abs(lam).max()) / rho_robot - 1) < 1e-3
    for z in lam[np.abs(lam) > 0.3]:
        assert np.abs(robot - z).min() < 1e-3 * abs(z)
    check = coupled_check(design)
    assert "of the 6 task axes (x, y, z, rx, ry, rz" in check.detail
    if design.controller.kind == "ros2-admittance":
        assert "rx the file's own M = 1, D = 6.325, K = 10" in check.detail
        text = export_file("ros2-admittance", {**gains(design), "verdict": None,
                                                "signed_off": False},
                           controller_context(design))
        p = yaml.safe_load(text.split("hiac_design_signoff:")[0])["admittance_controller"][
            "ros__parameters"]["admittance"]
        assert p["selected_axes"] == [True] * 6
        np.testing.assert_allclose(p["stiffness"][3:], [10.0] * 3, rtol=1e-12)


def test_a_pose_task_refuses_what_it_does_not_model(tmp_path):
    """The Cartesian impedance example runs its own rotational stiffness on a pose task's
    rotations (not modelled: refused, naming robot.task); the environment's axis is a
    translation (rx refused, naming robot.axis)."""
    with pytest.raises(ParameterError, match="rotational_stiffness") as e:
        _ = _panda({"robot.task": "pose", "controller.kind": "cartesian-impedance",
                    "switching.duty_cycle": 0.0}).robot
    assert e.value.parameter == "robot.task"
    with pytest.raises(ParameterError, match="is a rotation") as e:
        _ = _panda({"robot.task": "pose", "robot.axis": "rx"}).robot
    assert e.value.parameter == "robot.axis"
