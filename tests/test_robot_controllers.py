"""The robots run the controllers people run: ros2_controllers' admittance rule and Franka's
Cartesian impedance, in the time runs, the robot's own period map and the sign-off's robot
check, as they run HIAC.

Independent references: the linear per-axis model (the exact evaluator's ρ and J2, with the
arm's m, m̂, b and f at the pose) where the per-axis reduction holds; and the long run's own
growth, period after period, against the period map's ρ_robot (Newton's orbit, central
differences, eigenvalues).
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from hiac_design import load_config, resolve
from hiac_design.cli import main
from hiac_design.robots import TwoLinkArm
from hiac_design.stage2.implementation import evaluate_batch

ROOT = Path(__file__).resolve().parents[1]
KS = np.array([20.0, 150.0, 1000.0])
# a reference the arm can follow: x0 = 1 cm (1 + sin 8t) (the paper's 1 m is the linear
# model's scale, beyond a 1.6 m arm)
SMALL_REFERENCE = "[reference]\nV = [[0.01, 0.01, 0.0]]\n"
CARTESIAN = ('[controller]\nkind = "cartesian-impedance"\n[switching]\nduty_cycle = 0.0\n'
             "[target]\ninertia = 1.0\ndamping = 20.0\nstiffness = 100.0\n"
             "reference_stiffness = 100.0\n")


def _design(tmp_path, text: str):
    p = tmp_path / "c.toml"
    p.write_text(text)
    return resolve(load_config(p)), p


def _admittance(robot: str = '[robot]\nkind = "two-link"\n') -> str:
    return (ROOT / "examples" / "ros2_admittance.toml").read_text() + "\n" + robot \
        + SMALL_REFERENCE


def _linear_at_start(design, alpha: float, horizon: float):
    """The linear per-axis model with the robot's m, m̂, b and f at the start pose (as the
    sign-off's robot check builds it), on the environments KS."""
    axis, pose = design.axes[0], design.robot_poses.poses[0]
    base = axis.with_(robot_inertia=pose.robot_inertia, inertia_estimate=pose.inertia_estimate,
                      viscous_friction=pose.viscous_friction)
    if pose.disturbance_force or base.Wz is not None:
        base = base.with_disturbance(pose.disturbance_force)
    return evaluate_batch([base.with_(Gm=float(k)) for k in KS], np.array([alpha]),
                          horizon=horizon)


def _decoupled_start() -> list[float]:
    """A start point of the arm where its task inverse mass J H⁻¹ Jᵀ is diagonal: there a
    task force on X moves X alone, and the per-axis model of a controller that applies a
    force (no inertia shaping) is the robot's to first order."""
    arm = TwoLinkArm()
    a, b = np.array([-0.9, 0.5]), np.array([-0.6, 0.9])

    def coupling(t):
        q = arm.inverse_kinematics(a + t * (b - a))
        H, J = arm.inertia(q[None])[0], arm.jacobian(q[None])[0]
        return float((J @ np.linalg.solve(H, J.T))[0, 1])

    assert coupling(0.0) * coupling(1.0) < 0  # not vacuous: the coupling changes sign
    t = brentq(coupling, 0.0, 1.0, xtol=1e-13)
    return [float(v) for v in a + t * (b - a)]


def _long_run(loop, fl, i: int, *, nudge: float, seed: int):
    """The loop's state period after period from cell ``i``'s orbit X* nudged along every
    state (relative to each coordinate's size): yields (X*, the scale, the state)."""
    X = fl.state[i][None, :]
    rng = np.random.default_rng(seed)
    scale = np.maximum(1.0, np.abs(X))
    Y = X + nudge * scale * rng.standard_normal(X.shape)
    a = loop.axis_model
    tg = tuple(np.array([v]) for v in (a.Hd, a.Cd, a.Kd, a.Kd_ref))
    while True:
        Y = loop.period(Y, Ni=[round(fl.alpha[i] * loop.N)], stiffness=[fl.stiffness[i]],
                        targets=tg)
        yield X, scale, Y


def _growth(loop, fl, i: int, *, periods: int = 40) -> float:
    """ρ of cell ``i`` read off the long run: the deviation from the orbit's growth per
    period over the last of ``periods`` periods, where one mode has come to dominate."""
    run = _long_run(loop, fl, i, nudge=1e-7, seed=7)
    norms = [float(np.linalg.norm((Y - X) / scale))
             for X, scale, Y in itertools.islice(run, periods)]
    return norms[-1] / norms[-2]


def _growth_of_a_pair(loop, fl, i: int, *, settle: int = 150, fit: int = 60) -> float:
    """|λ| of cell ``i``'s dominant complex pair read off the long run: after ``settle``
    periods (the next mode, 0.86 against 0.90 here, has faded to ~1e-3 of it) one scalar
    y_k of the change over period k (free of the error of the orbit X* itself) obeys
    y_k+2 = 2 Re λ y_k+1 − |λ|² y_k; the least-squares fit of that recurrence over ``fit``
    more periods gives |λ| (Prony's method, one pair). The nudge is large (1e-2) so that the
    deviation stays far above round-off that long; it starts nonlinear, and its quadratic
    part decays twice as fast."""
    run = _long_run(loop, fl, i, nudge=1e-2, seed=11)
    c = np.random.default_rng(12).standard_normal(fl.state.shape[1])
    states = [(scale, Y) for _, scale, Y in itertools.islice(run, settle, settle + fit + 1)]
    y = np.array([float(c @ ((b - a) / scale)[0])
                  for (scale, a), (_, b) in itertools.pairwise(states)])
    (a1, a2), *_ = np.linalg.lstsq(np.column_stack([y[1:-1], y[:-2]]), y[2:], rcond=None)
    assert a1 ** 2 + 4 * a2 < 0  # a complex pair, as the period map says
    return float(np.sqrt(-a2))


def test_the_admittance_rule_runs_on_the_arm_as_the_linear_model_says(tmp_path):
    """ros2_controllers' admittance rule on the two-link arm (examples/ros2_admittance.toml,
    a 1 cm reference), on both task axes as the controller runs it (Y with the design's
    M, D, K and no force: selected_axes masks only the force). ρ_robot of the robot's own
    period map equals the coupled linear model's to 1e-2 on every environment, and the
    per-axis model's ρ of X is one of the robot's three largest multipliers to 1e-2 (the
    joint loop's computed torque makes the reduction exact to first order; Y's free mode,
    0.949, dominates from 150 N/m on). The time runs are stable and their J2 within 2 % of the
    linear model's, and the long run's growth per period is ρ_robot to 1e-3."""
    from hiac_design.robots.coupling import coupled_axes
    from hiac_design.robots.floquet import RobotLoop
    from hiac_design.stage2.implementation.coupled import coupled_stability

    design, _ = _design(tmp_path, _admittance())
    setup, axis = design.robot, design.axes[0]
    assert design.alpha_snapped == 1.0
    lin = _linear_at_start(design, 1.0, 2.0)
    fl = setup.floquet(axis, stiffness=KS, alphas=[1.0] * KS.size)
    assert fl.route.startswith("fd") and np.all(fl.decided)
    at = axis.with_(**design.controller.spec.pose_changes(design, setup.q0))
    coupled = [coupled_stability(coupled_axes(setup, at.with_(Gm=float(k))),
                                 [1.0]).spectral_radius[0] for k in KS]
    np.testing.assert_allclose(fl.spectral_radius, coupled, rtol=1e-2)
    for i, r in enumerate(lin.spectral_radius.ravel()):
        assert np.min(np.abs(np.abs(fl.multipliers[i]) / r - 1)) < 1e-2
    runs = setup.simulate(axis, stiffness=KS, alphas=[1.0] * KS.size, horizon=2.0)
    assert np.all(runs.stable)
    np.testing.assert_allclose(runs.J2, lin.J2.ravel(), rtol=2e-2)
    loop = RobotLoop.of(setup, axis)
    i = 2  # k_e = 1000: one real multiplier dominates (Y's 0.949 against X's pair, 0.85)
    assert abs(fl.multipliers[i][0].imag) < 1e-9
    assert abs(fl.multipliers[i][1]) < 0.9 * fl.spectral_radius[i]
    # 120 periods: the pair has faded to (0.85/0.949)^120 ~ 2e-6 of the dominant mode
    assert _growth(loop, fl, i, periods=120) == pytest.approx(fl.spectral_radius[i], rel=1e-3)


def test_the_cartesian_impedance_runs_on_the_arm_as_the_linear_model_says(tmp_path):
    """Franka's Cartesian impedance on the two-link arm, τ = JᵀF with Coriolis and gravity
    compensated: at a start pose where J H⁻¹ Jᵀ is diagonal, ρ_robot equals the linear
    per-axis model's to 1e-2 on every environment; at the paper's start point, where that
    matrix couples X and Y (0.23 of its diagonal), the force-applying law does not decouple
    the axes and the reduction is measurably off. The time runs are stable, and the long
    run's growth per period is ρ_robot to 1e-3."""
    start = _decoupled_start()
    design, _ = _design(tmp_path, CARTESIAN + f'[robot]\nkind = "two-link"\nstart = {start}\n'
                        + SMALL_REFERENCE)
    setup, axis = design.robot, design.axes[0]
    lin = _linear_at_start(design, 0.0, 2.0)
    fl = setup.floquet(axis, stiffness=KS, alphas=[0.0] * KS.size)
    assert np.all(fl.decided)
    np.testing.assert_allclose(fl.spectral_radius, lin.spectral_radius.ravel(), rtol=1e-2)
    runs = setup.simulate(axis, stiffness=KS, alphas=[0.0] * KS.size, horizon=2.0)
    assert np.all(runs.stable)
    from hiac_design.robots.floquet import RobotLoop

    assert abs(fl.multipliers[0][0].imag) > 1e-3  # k_e = 20: a complex pair dominates
    assert _growth_of_a_pair(RobotLoop.of(setup, axis), fl, 0) == pytest.approx(
        fl.spectral_radius[0], rel=1e-3)
    # the coupled start pose: the same law, the per-axis reduction no longer exact
    coupled, _ = _design(tmp_path, CARTESIAN + '[robot]\nkind = "two-link"\n'
                         + SMALL_REFERENCE)
    lin_c = _linear_at_start(coupled, 0.0, 2.0)
    fl_c = coupled.robot.floquet(coupled.axes[0], stiffness=KS[:1], alphas=[0.0])
    assert abs(fl_c.spectral_radius[0] / lin_c.spectral_radius.ravel()[0] - 1) > 5e-3


def test_the_signoff_runs_the_admittance_rule_on_the_robot(tmp_path, capsys):
    """The sign-off of a ros2-admittance file with a [robot] runs the robot's check: its
    period map on every pose and environment at the controller's own α = 1 beside the
    linear model's verdicts, and the approach onto the stiffest environment; the α* check
    is not applicable (the controller does not switch). ``simulate --robot`` gives the
    robot's period map's verdict, and ``validate`` compares the verdicts at the one α."""
    _, p = _design(tmp_path, _admittance())
    out = tmp_path / "out"
    main(["signoff", str(p), "-o", str(out), "--quiet"])
    report = json.loads((out / "report.json").read_text())
    checks = {c["name"]: c for c in report["checks"]}
    stab = checks["robot: the linear model's stability verdicts hold on it"]
    assert stab["status"] == "pass", stab
    assert "x 1 α" in stab["detail"] and "verdicts agree on every cell" in stab["detail"]
    alpha = checks["robot: the linear model's α* holds on it"]
    assert alpha["status"] == "not applicable" and "does not switch" in alpha["detail"]
    approach = checks["robot: an approach onto the stiffest environment keeps contact and "
                      "limits"]
    assert approach["status"] == "pass" and "onset" in approach["detail"]
    capsys.readouterr()
    assert main(["simulate", str(p), "--robot", "two-link", "--json", "--quiet"]) == 0
    run = json.loads(capsys.readouterr().out)
    assert run["verdict_robot"] == "stable" and 0 < run["spectral_radius_robot"] < 1
    assert run["robot_period_map"]["route"].startswith("fd")
    # validate: the one α of a controller that does not switch, no α* to compare
    assert main(["validate", str(p)]) == 0
    said = capsys.readouterr().out
    assert "(the ros2-admittance controller does not switch)" in said and "α*" not in said
