"""Failure you can trust on the newer surfaces (robot runs, poses, URDFs, logs, approach,
engines): each case a careless or unlucky user tried, each one clean by docs/reference/cli.md —
a bad input exits 2 with one line naming the flag or key at fault, before any work; a result
that does not exist exits 1; nothing silently wrong.

The log fuzzer is tests/test_log_fuzz.py; the concurrent export, the ROS node name, the
libfranka log of another robot and the JointState on the wrench topic are in test_logs.py and
test_controllers.py.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from .test_failure import DESIGN, ROBOT_RUN, SMALL, _one_line, _run

ROOT = Path(__file__).resolve().parents[1]


def _toml(tmp_path, text: str, name: str = "c.toml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


# --- messages that blamed the wrong thing -------------------------------------------------

@pytest.mark.parametrize(("argv", "flag"), [
    (["region", "--alpha", "2"], "--alpha"),
    (["region", "--alpha", "nan"], "--alpha"),
    (["region", "--alpha", "0:1.5:4"], "--alpha"),
    (["passivity", "--alpha", "-1"], "--alpha"),
    (["passivity", "--alpha", "nan"], "--alpha"),
    (["region", "--delta", "-1"], "--delta"),
    (["region", "--delta", "0:0.01:3"], "--delta"),
])
def test_a_bad_flag_is_blamed_not_the_files_valid_value(argv, flag, tmp_path, capsys):
    """The file's duty cycle and period are valid: the flag is at fault (it used to blame
    switching.duty_cycle / switching.period)."""
    cfg = _toml(tmp_path, "[switching]\nduty_cycle = 0.5\nperiod = 0.01\n")
    code, _, err, _ = _run([argv[0], cfg, *argv[1:]], capsys)
    assert code == 2
    line = _one_line(err)
    assert f"error: {flag}:" in line and "switching." not in line


@pytest.mark.parametrize(("toml", "key", "says"), [
    ("[implementation]\nforce_delay_samples = 100000\n",
     "implementation.force_delay_samples", "delay line"),
    ("[implementation]\nforce_filter_cutoff = 5000.0\n",
     "implementation.force_filter_cutoff", "kMaxCutoffFrequency"),
    ("[implementation]\nvelocity_measurement = \"filtered-difference\"\n"
     "velocity_filter_cutoff = 500.0\n",
     "implementation.velocity_filter_cutoff", "Nyquist"),
])
@pytest.mark.parametrize("command", [["cost", "--alpha", "0.5"], ["signoff", "--quiet"]])
def test_an_implementation_value_is_blamed_on_its_key_before_any_work(toml, key, says, command,
                                                                      tmp_path, capsys):
    """A 10⁵-sample delay (3 TB of period maps) named its own key, not "grids"; a force
    filter cutoff of 5 kHz at 1 kHz (where libfranka filters nothing) was accepted. Both
    refused at load, before the design is resolved."""
    argv = [command[0], _toml(tmp_path, toml), *command[1:]]
    if command[0] == "signoff":
        argv += ["-o", str(tmp_path / "out")]
    code, _, err, peak = _run(argv, capsys, forbid=DESIGN)
    assert code == 2
    line = _one_line(err)
    assert f"error: {key}:" in line and says in line
    assert peak < SMALL
    assert not (tmp_path / "out").exists()


def test_a_swept_delay_too_large_names_the_sweep(capsys):
    """Where the delay is swept, the sweep's grids are at fault; where nothing but α and δ is
    swept, the delay itself (the engine's d, the configuration's force_delay_samples)."""
    from hiac_design import default_config, resolve
    from hiac_design.exceptions import ParameterError
    from hiac_design.stage2.implementation import sweep_implementation

    axes = resolve(default_config()).axes
    with pytest.raises(ParameterError) as exc:
        sweep_implementation(axes, grids={"alpha": [0.5], "d": [0, 60000]})
    assert exc.value.parameter == "grids" and "sweep fewer values of d" in str(exc.value)


# --- the approach -------------------------------------------------------------------------

@pytest.mark.parametrize(("approach", "says"), [
    ("1e9,0.05", "a distance of 1e+09 m puts the start where the robot cannot reach"),
    ("0.01,1e9", "give at most 1 m/s"),
])
def test_an_impossible_approach_is_blamed_on_the_flag(approach, says, capsys):
    """--approach 1e9,… blamed robot.start; --approach 0.01,1e9 "diverged" with no limit."""
    code, _, err, _ = _run(["simulate", "--robot", "two-link", "--contact", "unilateral",
                            "--approach", approach, "--quiet"], capsys, forbid=ROBOT_RUN)
    assert code == 2
    line = _one_line(err)
    assert "error: --approach:" in line and says in line


def test_the_approach_step_limit_is_what_a_run_resolves():
    """The limit of one sample's travel, and the speed it allows at a sample time: the
    refusal's numbers are the limit's, not a copy."""
    from hiac_design.exceptions import ParameterError
    from hiac_design.robots.start import APPROACH_STEP_LIMIT, approach_state
    from hiac_design.robots.two_link import TwoLinkArm

    arm = TwoLinkArm()
    q0 = arm.inverse_kinematics((-0.9, 0.5))
    p0 = np.asarray(arm.position(q0))
    ts = 2e-3
    ok = APPROACH_STEP_LIMIT / ts  # exactly at the limit: accepted, moving at that speed
    q, qd = approach_state(arm, q0, p0, axis=0, side=1.0, approach=(0.01, ok),
                           contact="unilateral", sample_time=ts)
    np.testing.assert_allclose(np.asarray(arm.jacobian(q)) @ qd, [ok, 0.0], rtol=1e-9,
                               atol=1e-12)
    with pytest.raises(ParameterError, match=f"give at most {ok:g} m/s"):
        approach_state(arm, q0, p0, axis=0, side=1.0, approach=(0.01, 1.01 * ok),
                       contact="unilateral", sample_time=ts)


# --- oversized robot work -----------------------------------------------------------------

@pytest.mark.parametrize(("argv", "toml", "key"), [
    (["adp", "--robot", "two-link", "--horizon", "1e6"], None, "--horizon"),
    (["simulate", "--robot", "two-link"], "[cost]\nhorizon = 2e4\n", "cost.horizon"),
    (["validate", "--robot", "two-link"], "[cost]\nhorizon = 2e4\n", "cost.horizon"),
    (["axis"], "[robot]\nkind = \"two-link\"\n"
     "poses = { from = [-0.9, 0.5], to = [-0.8, 0.5], points = 1000000 }\n", "robot.poses"),
    (["signoff", "--quiet"], "[robot]\nkind = \"two-link\"\n"
     "poses = { from = [-0.9, 0.5], to = [-0.8, 0.5], points = 1000000 }\n", "robot.poses"),
])
def test_oversized_robot_work_is_refused_up_front_naming_its_key(argv, toml, key, tmp_path,
                                                                  capsys):
    """Robot runs of 10⁹ or 2·10⁷ samples and a task of 10⁶ poses: each ran for minutes (or
    died of MemoryError, exit 3); now exit 2 naming what asked for it, before a robot's
    sample is computed or its memory allocated."""
    cmd = [argv[0]] + ([_toml(tmp_path, toml)] if toml else []) + argv[1:]
    if argv[0] == "signoff":
        cmd += ["-o", str(tmp_path / "out")]
    code, _, err, peak = _run(cmd, capsys, forbid=ROBOT_RUN)
    assert code == 2, err
    line = _one_line(err)
    assert f"error: {key}:" in line and ("GiB" in line or " h (limit" in line)
    assert peak < SMALL


def test_the_run_estimate_counts_what_a_run_records():
    """The estimate's bytes are the trace a run keeps (task position, exploration, force,
    torque, q, q̇ per sample), twice over: a run just under the limit passes, twice as many
    runs do not — the estimate scales with runs × samples, as the trace does."""
    from hiac_design._validate import MEMORY_LIMIT
    from hiac_design.exceptions import ParameterError
    from hiac_design.robots.start import check_run_work

    per = 2 * 8.0 * (3 * 2 + 1 + 3 * 2)  # the arm: 2 task axes, 2 joints
    runs = int(0.9 * MEMORY_LIMIT / (per * 1000))
    check_run_work(runs=runs, samples=1000, rk4_steps=0, joints=2, task=2)
    with pytest.raises(ParameterError, match="GiB"):
        check_run_work(runs=2 * runs, samples=1000, rk4_steps=0, joints=2, task=2)


def test_the_reference_samples_by_doubling_equal_the_matrix_exponential():
    """The exosystem's samples (now by doubling, so a long horizon is not a Python loop)
    against expm(U k t_s) z0 of every sampled k: the second implementation."""
    import scipy.linalg as sla

    from hiac_design._linalg import exosystem_samples

    U = np.array([[0.0, 2.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, -0.5]])
    z0 = np.array([1.0, 0.0, 0.3])
    Z = exosystem_samples(U, z0, 1e-3, 5000)
    ks = [0, 1, 2, 3, 4, 5, 63, 64, 65, 1023, 1024, 4999]
    want = np.array([sla.expm(U * (k * 1e-3)) @ z0 for k in ks])
    # round-off: at most log2(k) products and squarings of E, each a few ulps of |z| ~ 1,
    # where the per-sample loop took k products (k eps = 1.1e-12 at k = 4999)
    err = np.abs(Z[ks] - want).max(axis=1)
    assert np.all(err <= 64 * np.finfo(float).eps * np.maximum(1.0, np.log2(np.maximum(ks, 1))
                                                                ** 2)), err


# --- URDFs --------------------------------------------------------------------------------

def _panda_urdf() -> Path:
    from hiac_design.robots.urdf import packaged_urdf

    return Path(packaged_urdf("panda"))


def test_a_urdf_with_unaligned_joints_runs_through_its_own_joint_models():
    """The Panda with its fingers unlocked (panda_finger_joint2 is Pinocchio's prismatic
    unaligned joint, axis (0, -1, 0)): the casadi model of every joint (what the AD routes
    use) reads the axis of the concrete joint model — it raised "'JointModel' object has no
    attribute 'axis'" — and its forward kinematics equal Pinocchio's at seeded random q."""
    import pinocchio as pin

    from hiac_design.robots.urdf_casadi import _joint, supported

    model = pin.buildModelFromUrdf(str(_panda_urdf()))
    kinds = [_joint(model.joints[i]) for i in range(1, model.njoints)]
    assert supported(model) and kinds[-1][0] == "P"
    np.testing.assert_array_equal(kinds[-1][1], [0.0, -1.0, 0.0])
    from hiac_design.robots.urdf import UrdfRobot

    robot = UrdfRobot(str(_panda_urdf()), frame="panda_hand_tcp", locked=())
    assert robot.dof == 9 and robot.prismatic == (False,) * 7 + (True, True)
    rng = np.random.default_rng(7)
    lo, hi = (np.asarray(v) for v in robot.joint_limits)
    q = rng.uniform(lo, hi, size=(3, 9))
    qd = rng.standard_normal((3, 9))
    pos, J, _, H, _ = robot.controller_terms(q, qd, gravity="exact", jit=False)
    for i in range(3):  # casadi's chain (with the unaligned axis) against Pinocchio's
        np.testing.assert_allclose(np.asarray(pos[i]).ravel(),
                                   np.asarray(robot.position(q[i])).ravel(), atol=1e-12)
        np.testing.assert_allclose(J[i], np.asarray(robot.jacobian(q[i]))[:3], atol=1e-12)
        np.testing.assert_allclose(H[i], robot.inertia(q[i], estimated=True), rtol=1e-9,
                                   atol=1e-12)


def test_an_estimated_model_of_another_robot_is_refused_by_name(tmp_path):
    """robot.estimated_path naming a model with the same nv but another nq (a continuous
    joint: nq = 2, nv = 1) or other joints: one line naming both models' sizes, not
    Pinocchio's 851-character "expected 9, got 6"."""
    from hiac_design.exceptions import ParameterError
    from hiac_design.robots.urdf import UrdfRobot

    src = _panda_urdf().read_text()
    other = tmp_path / "other.urdf"
    other.write_text(src.replace('name="panda_joint4" type="revolute"',
                                 'name="panda_joint4" type="continuous"'))
    with pytest.raises(ParameterError) as exc:
        UrdfRobot(str(_panda_urdf()), frame="panda_hand_tcp", estimated_path=str(other))
    msg = str(exc.value)
    assert exc.value.parameter == "robot.estimated_path"
    assert "describes another robot: nq = 10" in msg and "nq = 9" in msg and len(msg) < 400


# --- logs ---------------------------------------------------------------------------------

def test_a_folder_that_is_not_a_bag_says_what_it_lacks(tmp_path, capsys):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "x.db3").write_bytes(b"")
    for path, says in ((tmp_path / "bag", "a folder without metadata.yaml, not a ROS 2 bag"),
                       (tmp_path / "bag" / "x.db3", "without the metadata.yaml of its folder")):
        code, _, err, _ = _run(["adp", "--samples", str(path)], capsys)
        assert code == 2
        line = _one_line(err)
        assert "--samples" in line and says in line and "no such file" not in line


def test_a_csv_with_a_byte_order_mark_reads_as_without(tmp_path, capsys):
    """Excel's "CSV UTF-8" starts with a BOM: the first column is still ``t`` (it was
    "unknown \\ufefft"); the answer is the one of the same file without it."""
    text = (ROOT / "examples" / "medium_1khz.csv").read_text()
    (tmp_path / "bom.csv").write_text("\ufeff" + text, encoding="utf-8")
    answers = []
    for p in (ROOT / "examples" / "medium_1khz.csv", tmp_path / "bom.csv"):
        code, out, err, _ = _run(["adp", "--samples", str(p), "--json", "--quiet"], capsys)
        assert code in (0, 1), err
        answers.append(json.loads(out)["K"])
    assert answers[0] == answers[1]


def test_a_libfranka_row_cut_short_names_its_row(tmp_path, capsys):
    """A row with fewer fields than the header (a logger killed mid-line) said "not a
    number"; an empty field likewise: each now names the row."""
    cfg = str(ROOT / "examples" / "two_link_bag.toml")  # the two-link arm of the log
    head = ["time", "success_rate", *[f"{n}[{i}]" for n in ("state.q", "state.dq",
                                                            "cmd.tau_J_d") for i in range(2)]]
    rows = [[repr(float(k)), "1.0", "2.1", "-2.3", "0", "0", "0.1", "0.1"] for k in range(20)]
    for bad, says in ((lambda r: r[:-2], "data row 6 has 6 fields, the header 8"),
                      (lambda r: [*r[:3], "", *r[4:]], "state.q[1] at data row 6 is empty")):
        body = [bad(r) if k == 5 else r for k, r in enumerate(rows)]
        p = tmp_path / "f.csv"
        p.write_text("\n".join(",".join(r) for r in [head, *body]) + "\n")
        code, _, err, _ = _run(["adp", cfg, "--samples", str(p)], capsys)
        assert code == 2
        line = _one_line(err)
        assert "--samples" in line and says in line


def test_the_page_says_none_where_the_json_says_null():
    """A value that does not exist is null in report.json and "—" on the page, never "nan"
    (report.html printed nan for the log's stiffness, a table cell and a gain)."""
    from hiac_design import default_config
    from hiac_design.signoff import Check, SignoffReport

    nan = float("nan")
    rep = SignoffReport(
        checks=[Check("a check", False, nan, "a limit", "why", detail="d", remedy="r")],
        inputs={}, versions={}, config_sha256="x",
        gains={"inertia": 1.0, "damping": nan, "stiffness": 1.0, "reference_stiffness": 1.0,
               "Lp": 1.0, "Lv": 1.0, "duty_cycle": 0.5, "duty_cycle_configured": 0.5,
               "period": 0.02, "sample_time": 1e-3, "target": "t",
               "environment_stiffness_range": [1.0, 2.0], "uncertainty_box": {},
               "conventions": {}, "tool_version": "v", "config_sha256": "x"},
        coverage=[], config_toml=default_config().to_toml(),
        tables=[{"name": "t", "title": "a table", "columns": ["a", "b"],
                 "rows": [{"a": 1.0, "b": nan}]}],
        log={"path": "l.csv", "sha256": "s", "span": [0.0, 1.0], "samples": 10,
             "environment_stiffness": nan, "environment_stiffness_spread": [nan, nan],
             "relative_spread": {"K": nan}, "learned_target": {}, "K": [[1.0]]})
    files = rep.files()
    data = json.loads(files["report.json"])
    assert data["log"]["environment_stiffness"] is None and data["gains"]["damping"] is None
    html = files["report.html"].decode()
    assert not re.search(r"\bnan\b", html, flags=re.IGNORECASE)


# --- engines ------------------------------------------------------------------------------

def test_engine_both_in_simulate_runs_both_engines(tmp_path, capsys):
    """``[robot] engine = "both"`` in simulate ran the native plant alone under the label
    "both"; now MuJoCo runs too, each engine's J2 and peak force are reported, and they are
    compared by the sign-off's tolerance. The MuJoCo numbers are the ones `--engine mujoco`
    gives alone (the second route), the native ones `--engine native`'s."""
    cfg = _toml(tmp_path, "[robot]\nkind = \"two-link\"\nengine = \"both\"\n")
    code, out, err, _ = _run(["simulate", cfg, "--robot", "two-link", "--json", "--quiet"],
                             capsys)
    assert code == 0, err
    both = json.loads(out)["engines"]
    assert both["agree"] and set(both) >= {"native", "mujoco"}
    for engine in ("native", "mujoco"):
        code, out, err, _ = _run(["simulate", cfg, "--robot", "two-link", "--engine", engine,
                                  "--json", "--quiet"], capsys)
        alone = json.loads(out)
        assert alone["engines"] is None and alone["engine"] == engine
        assert both[engine]["J2"] == pytest.approx(alone["J2"], rel=1e-12)
    assert both["native"]["J2"] != both["mujoco"]["J2"]  # two plants, not one run twice
