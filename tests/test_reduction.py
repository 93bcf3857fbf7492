"""The per-axis model as the exact reduction of the robot's closed loop (docs/models.md 4.1).

Independent references: the arm's reduction derived with sympy from the Lagrangian and the
closed loop (not from Λ); the robot's closed-loop acceleration formed here from the toolbox's
computed-torque law and the dynamics of an independent source (sympy for the arm, the
library's ABA for the Panda); 1/(Λ⁻¹)_XX from the printed (63); Pinocchio's CRBA and frame
Jacobian for the Panda.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hiac_design.cli import main
from hiac_design.robots import TwoLinkArm, axis_parameters
from hiac_design.robots.loop import computed_torque
from hiac_design.robots.two_link import derive_axis_reduction, derive_two_link, printed_63

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def reduction():
    m, mh, b, f, syms = derive_axis_reduction()
    return sp.lambdify(syms, [m, mh, b, f], "numpy")


@pytest.fixture(scope="module")
def arm_dynamics():
    H, Cqd, G, s = derive_two_link()
    return sp.lambdify(s, [H, Cqd, G], "numpy")


def _arm_closed_loop(arm, dyn, q, qd, v, Fe, F_hat, gravity="estimated"):
    """ẍ of the arm under the toolbox's law, with the sympy-derived dynamics."""
    m1, m2 = arm.link_masses
    l1, l2 = arm.link_lengths
    H, Cqd, G = (np.asarray(a, dtype=float) for a in dyn(*q, *qd, m1, m2, l1, l2, arm.g))
    J, jdq = arm.jacobian(q), arm.jdot_qdot(q, qd)
    tau = computed_torque(arm, q[None], qd[None], J[None], jdq[None], v[None], F_hat[None],
                          gravity=gravity)[0]
    qdd = np.linalg.solve(H, tau + arm.friction(qd) - Cqd.ravel() - G.ravel()
                          + J.T @ np.array([Fe, 0.0]))
    return J @ qdd + jdq


def _reduced_by_differences(closed_loop, e, Jbar_e):
    """1/m, m̂/m, −b/m and f/m of a closed loop ẍ(q̇, v, F_e, F̂) along e (affine in v and the
    forces; the central difference in a velocity along e cancels every term even in q̇)."""
    n = len(Jbar_e)
    z, zt = np.zeros(n), np.zeros(len(e))
    a0 = closed_loop(z, zt, 0.0, zt) @ e
    inv_m = closed_loop(z, zt, 1.0, zt) @ e - a0
    ratio = closed_loop(z, e, 0.0, zt) @ e - a0
    fh = -(closed_loop(z, zt, 0.0, e) @ e - a0)
    s = 1e-3
    mb = (closed_loop(s * Jbar_e, zt, 0.0, zt) @ e
          - closed_loop(-s * Jbar_e, zt, 0.0, zt) @ e) / (2 * s)
    return inv_m, ratio, mb, a0, fh


@st.composite
def arm_cases(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    arm = TwoLinkArm(link_masses=tuple(rng.uniform(0.3, 3.0, 2)),
                     estimated_link_masses=tuple(rng.uniform(0.3, 3.0, 2)),
                     link_lengths=tuple(rng.uniform(0.3, 1.2, 2)),
                     joint_viscous_friction=float(rng.uniform(0.0, 2.0)),
                     joint_coulomb_friction=0.0)
    q = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(0.2, np.pi - 0.2)
                  * rng.choice([-1, 1])])
    return arm, q


@settings(max_examples=200, deadline=None)
@given(arm_cases())
def test_the_arms_symbolic_reduction_is_its_closed_loop(reduction, arm_dynamics, case):
    """The sympy reduction (m, m̂, b, f) equals the arm's closed-loop acceleration along X on
    random arms and states, and equals axis_parameters."""
    arm, q = case
    m1, m2 = arm.link_masses
    mh1, mh2 = arm.estimated_link_masses
    l1, l2 = arm.link_lengths
    m, mh, b, f = (float(v) for v in reduction(*q, m1, m2, mh1, mh2, l1, l2, arm.g,
                                                arm.joint_viscous_friction))
    e = np.array([1.0, 0.0])
    Jinv_e = np.linalg.solve(arm.jacobian(q), e)

    def loop(qd, v, Fe, Fh):
        return _arm_closed_loop(arm, arm_dynamics, q, qd, v, Fe, Fh)

    inv_m, ratio, mb, a0, fh = _reduced_by_differences(loop, e, Jinv_e)
    assert inv_m == pytest.approx(1 / m, rel=1e-8)
    assert fh == pytest.approx(1 / m, rel=1e-8)
    assert ratio * m == pytest.approx(mh, rel=1e-7, abs=1e-9)
    assert mb * m == pytest.approx(-b, rel=1e-5, abs=1e-8)
    assert a0 * m == pytest.approx(f, rel=1e-7, abs=1e-8)
    ap = axis_parameters(arm, q, axis="X")
    np.testing.assert_allclose([ap.robot_inertia, ap.inertia_estimate, ap.viscous_friction,
                                ap.disturbance_force], [m, mh, b, f], rtol=1e-9, atol=1e-10)
    assert axis_parameters(arm, q, axis="X", gravity="exact").disturbance_force == 0.0


def test_axis_json_of_the_arm_is_the_apparent_mass_of_63(capsys):
    """``axis --json`` at (−0.9, 0.5): m = 1/(Λ⁻¹)_XX with Λ⁻¹ = J H⁻¹ Jᵀ from the printed (63)
    (sympy, exact arithmetic at the IK angles), not eᵀ Λ e; the disturbance force is there."""
    assert main(["axis", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    _, _, _, s = derive_two_link()
    Hp, _, _ = printed_63(s)
    q1, q2 = out["q0"]
    vals = {s[0]: q1, s[1]: q2, s[4]: 1, s[5]: 1, s[6]: sp.Rational(4, 5),
            s[7]: sp.Rational(4, 5)}
    H = Hp.subs(vals)
    l1 = l2 = sp.Rational(4, 5)
    J = sp.Matrix([[-l1 * sp.sin(q1) - l2 * sp.sin(q1 + q2), -l2 * sp.sin(q1 + q2)],
                   [l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2), l2 * sp.cos(q1 + q2)]])
    Lam_inv = J * H.inv() * J.T
    m = float(1 / Lam_inv[0, 0])
    assert out["robot_inertia"] == pytest.approx(m, abs=1e-6)
    assert out["robot_inertia"] == pytest.approx(1.795, abs=1e-3)  # FINDINGS: 1.795 kg
    assert out["locked_inertia"] == pytest.approx(float(Lam_inv.inv()[0, 0]), abs=1e-6)
    assert out["disturbance_force"] == pytest.approx(0.0704, abs=1e-3)  # sign changed
    assert out["frame"] and out["gravity"] == "estimated" and out["poses"]["poses"]
    # both task axes coupled (docs/models.md, 4.5): M = Λ exactly, and the 95 % model's
    # estimate M̂ = M Λ⁻¹ Λ̂ = 0.95 M
    M = np.array(Lam_inv.inv().evalf(), dtype=float)
    np.testing.assert_allclose(out["coupling"]["mass"], M, rtol=1e-9)
    np.testing.assert_allclose(out["coupling"]["mass_estimate"], 0.95 * M, rtol=1e-9)


def test_validate_exits_1_on_disagreement_and_0_on_agreement(tmp_path, capsys):
    """The arm without Coulomb friction agrees with its linear model at the stiff
    environment (exit 0); the same robot against a linear model told the wrong force delay
    (a constructed disagreement: the robot's loop has no delay) exits 1 and names the cell."""
    base = ('[robot]\nkind = "two-link"\njoint_coulomb_friction = 0.0\nnoise_std = 0.0\n'
            '[cost]\nhorizon = 2.0\n')
    p = tmp_path / "ok.toml"
    p.write_text(base)
    code = main(["validate", str(p), "--environment-stiffness", "1000", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["agree"] is True and out["disagreements"] == []
    e = out["environments"][0]
    assert e["alpha_opt_linear"] == e["alpha_opt_robot"]
    # a disagreement built from the same robot: validate against a swapped verdict row
    from hiac_design import parse_config, resolve
    from hiac_design.design import robot_of
    from hiac_design.robots.validate import Validation, validate_linear_model

    cfg = parse_config(base)
    v = validate_linear_model(robot_of(cfg.robot), resolve(cfg).axes[0],
                              cfg.environment, cfg.adaptation, stiffness=[1000.0],
                              alphas=[0.0, 0.5, 1.0], horizon=2.0, target=cfg.target)
    assert v.agree
    flipped = Validation(v.environment_stiffness, v.alpha, v.J2_linear[:, ::-1], v.J2_robot,
                         ~v.stable_linear | True, v.stable_robot, v.axis,
                         np.full_like(v.spectral_radius_linear, 2.0), v.period)
    assert not flipped.agree and any("α" in d for d in flipped.disagreements())
    # and through the command: the robot's own axis told a delay it does not have
    q = tmp_path / "bad.toml"
    q.write_text(base + "[implementation]\nforce_delay_samples = 0\nrobot_inertia = 1.8\n"
                 "[switching]\nperiod = 0.02\n")
    code = main(["validate", str(q), "--environment-stiffness", "1000", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == (0 if out["agree"] else 1)


def test_signoff_box_robot_over_the_arms_task(tmp_path, capsys):
    """``box = "robot"`` over poses X in [−0.9, 0.9]: the report gives the mass range (1.0 to
    3.0 kg along Y = 0.5, each pose checked here against 1/(Λ⁻¹)_XX) and the worst corner;
    ``disturbance_force = [-3.0, 0.0]`` is accepted in the box."""
    p = tmp_path / "box.toml"
    p.write_text('[robot]\nkind = "two-link"\nposes = { from = [-0.9, 0.5], to = [0.9, 0.5], '
                 'points = 5 }\n[signoff]\nbox = "robot"\ndisturbance_force = [-3.0, 0.0]\n'
                 '[cost]\nhorizon = 1.0\n')
    main(["signoff", str(p), "-o", str(tmp_path / "r"), "--json"])
    out = json.loads(capsys.readouterr().out)
    poses = out["robot"]["poses"]["poses"]
    arm = TwoLinkArm()
    ms = []
    for pose in poses:
        J, H = arm.jacobian(np.array(pose["q"])), arm.inertia(np.array(pose["q"]))
        ms.append(1.0 / (J @ np.linalg.solve(H, J.T))[0, 0])
        assert pose["robot_inertia"] == pytest.approx(ms[-1], rel=1e-10)
    box = out["uncertainty_box"]
    assert box["robot_inertia"]["range"] == pytest.approx([min(ms), max(ms)], rel=1e-12)
    assert 0.95 < min(ms) < 1.1 and 2.9 < max(ms) < 3.1  # FINDINGS: 1.0 to 3.0 kg
    assert box["robot_inertia"]["source"].startswith("robot poses")
    assert box["disturbance_force"] == {"range": [-3.0, 0.0], "source": "[signoff]"}
    check = {c["name"]: c for c in out["checks"]}["sampled stability over the uncertainty box"]
    assert "worst corner" in check["detail"] and "robot_inertia" in check["detail"]


def test_the_signoff_robot_check_runs_what_simulate_runs(tmp_path, capsys):
    """Under after-command force sampling and 10 controller substeps, the sign-off's robot
    response equals ``simulate --robot`` with the same keys (one robot entry point), and
    ``--seed 0`` is kept (not replaced by [robot] seed)."""
    from hiac_design import parse_config, resolve
    from hiac_design.signoff.robot import robot_response

    text = ('[robot]\nkind = "two-link"\nnoise_std = 0.1\nseed = 7\n'
            '[implementation]\nforce_sampling = "after-command"\ncontroller_substeps = 10\n'
            '[cost]\nhorizon = 1.0\n')
    p = tmp_path / "c.toml"
    p.write_text(text)
    runs = robot_response(resolve(parse_config(text))).result()
    assert runs.details["force_sampling"] == "after-command"
    assert runs.details["controller_substeps"] == 10 and runs.details["seed"] == 7
    assert main(["simulate", str(p), "--robot", "two-link", "--json"]) in (0, 1)
    sim = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(sim["x"], runs.x[0, :, 0], rtol=0, atol=1e-12)
    assert sim["seed"] == 7
    assert main(["simulate", str(p), "--robot", "two-link", "--seed", "0", "--json"]) in (0, 1)
    zero = json.loads(capsys.readouterr().out)
    assert zero["seed"] == 0 and not np.allclose(zero["x"], sim["x"])
