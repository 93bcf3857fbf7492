"""The sign-off over an uncertainty box: corners, the interior grid, the sensitivity of α*.

Independent references: the loop-built period map at the corner the report names (ρ), the
sample-by-sample loop's J2 over every α at a corner (α* and the penalty), and the box
semantics written out by hand.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hiac_design import parse_config, resolve
from hiac_design.cli import main
from hiac_design.stage2.implementation import loop_period_map, simulate_loop
from hiac_design.stage2.robust import apply_point, box_sensitivity, box_stability
from hiac_design.stage2.switched import DEFAULT_TOL

# α = 0.8 is stable for the nominal robot (m = 1 kg) over G_m in [20, 150] N/m, and unstable
# where the robot is lighter: the box [0.5, 1.0] kg has one unstable corner (m = 0.5).
# box = "none": these keys are the whole box (a key alone narrows the default box).
ONE_BAD_CORNER = """[switching]
period = 0.02
duty_cycle = 0.8
[signoff]
box = "none"
environment_stiffness = [20.0, 150.0]
robot_inertia = [0.5, 1.0]
"""


def _rho_loop(axis, alpha):
    return float(np.max(np.abs(np.linalg.eigvals(loop_period_map(axis, alpha)))))


def test_box_point_semantics():
    axis = resolve(parse_config("")).axes[0]
    p = apply_point(axis, {"robot_inertia": 1.5, "inertia_estimate_ratio": 0.9,
                           "force_delay_samples": 4, "environment_damping": 2.0,
                           "force_sampling": "after-command"})
    assert (p.m, p.mhat, p.d, p.Cm, p.force_sampling) == (1.5, 0.9 * 1.5, 4, 2.0,
                                                          "after-command")
    # a lighter robot keeps the nominal relative estimate m̂/m
    q = apply_point(axis, {"robot_inertia": 0.5})
    assert q.mhat / q.m == pytest.approx(axis.mhat / axis.m)


def test_a_box_with_one_unstable_corner_fails_and_names_it(tmp_path, capsys):
    cfg = parse_config(ONE_BAD_CORNER)
    path = tmp_path / "box.toml"
    path.write_text(ONE_BAD_CORNER)
    assert main(["signoff", str(path), "-o", str(tmp_path / "out"), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    by = {c["name"]: c for c in out["checks"]}
    assert by["sampled implementation stability margin"]["passed"]  # the nominal robot is fine
    box = by["sampled stability over the uncertainty box"]
    assert not box["passed"] and box["status"] == "fail"
    assert "robot_inertia = 0.5" in box["detail"]
    assert "evidence between the corners, not proof" in box["detail"]
    assert not out["passed"]
    # the worst ρ is the loop's at the named corner
    d = resolve(cfg)
    st = box_stability(d.axes, d.box, alpha=d.alpha, stiffness=d.stiffness_range)
    c = st.worst_corner
    corner = apply_point(d.axes[0], {"robot_inertia": c["robot_inertia"]}).with_(
        Gm=c["environment_stiffness"])
    assert st.worst_rho == pytest.approx(_rho_loop(corner, d.alpha), abs=1e-9)
    assert st.worst_rho > 1 + DEFAULT_TOL
    assert 1 - box["value"] == pytest.approx(max(st.worst_rho, st.interior_worst_rho))
    # every corner's ρ is the loop's
    for p, r in zip(st.corners, st.corner_rho, strict=True):
        m = apply_point(d.axes[0], {"robot_inertia": p["robot_inertia"]}).with_(
            Gm=p["environment_stiffness"])
        assert r == pytest.approx(_rho_loop(m, d.alpha), abs=1e-9)
    # the report carries the sensitivity table, the figure and the conventions
    assert out["tables"] and out["conventions"]["force_sampling"] == "before-command"
    assert (tmp_path / "out" / "box_sensitivity.png").exists()
    assert "Sensitivity of α*" in (tmp_path / "out" / "report.html").read_text()


def test_a_stable_box_passes():
    cfg = parse_config("[signoff]\nbox = \"none\"\nenvironment_stiffness = [20.0, 1000.0]\n"
                       "force_delay_samples = [5, 7]\n"
                       'force_sampling = ["before-command", "after-command"]\n')
    d = resolve(cfg)
    st = box_stability(d.axes, d.box, alpha=d.alpha, stiffness=d.stiffness_range)
    assert len(st.corners) == 2 * 2 * 2
    assert st.worst_rho < 1 - DEFAULT_TOL and st.interior_worst_rho < 1 - DEFAULT_TOL
    assert st.interior_points == 3 * 2 * 5  # d ∈ {5, 6, 7} x 2 conventions x 5 stiffnesses


def test_sensitivity_against_the_loop():
    """α* at a corner and the penalty of the nominal α* there, from the loop alone."""
    cfg = parse_config("[signoff]\nbox = \"none\"\nrobot_inertia = [0.8, 1.8]\n")
    d = resolve(cfg)
    s = box_sensitivity(d.axes[0], d.box, horizon=d.horizon)
    heavy = apply_point(d.axes[0], {"robot_inertia": 1.8})
    N = heavy.N
    J = {}
    for j in range(N + 1):
        a = j / N
        if _rho_loop(heavy, a) < 1 - DEFAULT_TOL:
            J[a] = simulate_loop(heavy, a, horizon=d.horizon).J2
    a_star = min(J, key=J.get)
    i = [c["robot_inertia"] for c in s.corners].index(1.8)
    assert s.alpha_opt[i] == pytest.approx(a_star)
    assert s.penalty[i] == pytest.approx(J[s.alpha_nominal] / J[a_star] - 1, rel=1e-8)
    # the chosen α's penalty at that corner (what the check judges and the table and figure
    # show), for every stable α of the grid: the loop's own ratio
    for a, J_a in J.items():
        assert s.corner_penalty_at(a)[i] == pytest.approx(J_a / J[a_star] - 1, rel=1e-8, abs=1e-12)
    unstable = [j / N for j in range(N + 1) if j / N not in J]
    for a in unstable:
        assert s.corner_penalty_at(a)[i] == np.inf
    assert s.derivative["robot_inertia"] == pytest.approx(
        (s.ends["robot_inertia"][1] - s.ends["robot_inertia"][0]) / 1.0)


@pytest.mark.parametrize(("text", "key"), [
    ("robot_inertia = [1.0, 0.5]", "signoff.robot_inertia"),
    ("force_delay_samples = [5.5, 7]", "signoff.force_delay_samples"),
    ('force_sampling = ["before", "after"]', "signoff.force_sampling"),
    ("viscous_friction = [-0.1, 0.4]", "signoff.viscous_friction"),
    ("inertia_estimate_ratio = [0.0, 1.1]", "signoff.inertia_estimate_ratio"),
])
def test_bad_boxes_are_refused(tmp_path, capsys, text, key):
    p = tmp_path / "c.toml"
    p.write_text("[signoff]\n" + text + "\n")
    assert main(["signoff", str(p), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err
