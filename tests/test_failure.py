"""Failure you can trust: exit codes, outputs checked before the work and written atomically,
verdicts that say what happened.

Exit codes (docs/reference/cli.md): 0 pass, 1 a check failed or a result is not usable,
2 invalid input (one line naming the key or flag), 3 an internal error (one line; the
traceback only with --debug).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiac_design.cli import main
from hiac_design.params import Exploration

# A refusal "up front" is checked by what the command did, never by a clock: the peak of
# the memory Python allocated while it ran (the refused work would need gigabytes), and, for
# work that is long rather than large, the functions it must not reach (they raise if called).
SMALL = 256 * 2**20  # bytes: a refusal after loading and resolving needs well under this
SIGNOFF = ("hiac_design.signoff:run_signoff",)      # the sign-off's 30-50 s of checks
DESIGN = ("hiac_design.design:resolve",)            # anything past loading the configuration
ROBOT_RUN = ("hiac_design.robots.loop:_terms",)     # any sample of a robot run


class WorkStartedError(AssertionError):
    """A function the refusal should have come before was called."""


def _run(argv, capsys, *, forbid=()):
    """(exit code, stdout, stderr, the peak of the memory allocated while it ran, in bytes);
    each "module:function" of ``forbid`` raises :class:`WorkStartedError` if the command calls it
    (the command line reports that as an internal error, exit 3)."""
    import importlib
    import tracemalloc

    saved = []
    for target in forbid:
        module, name = target.split(":")
        mod = importlib.import_module(module)
        saved.append((mod, name, getattr(mod, name)))

        def trip(*_a, _what=target, **_k):
            raise WorkStartedError(f"{_what} was called before the refusal")

        setattr(mod, name, trip)
    tracemalloc.start()
    try:
        code = main(argv)
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        for mod, name, fn in saved:
            setattr(mod, name, fn)
    out, err = capsys.readouterr()
    return code, out, err, peak


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture
def report_dir_is_a_folder(tmp_path):
    d = tmp_path / "rep"
    (d / "report.html").mkdir(parents=True)
    return d


@pytest.mark.parametrize("case", ["file", "proc", "report_html_dir"])
def test_invalid_signoff_output_is_refused_before_the_work(case, tmp_path, capsys,
                                                           report_dir_is_a_folder):
    target = {"file": tmp_path / "afile", "proc": "/proc/hiac-x",
              "report_html_dir": report_dir_is_a_folder}[case]
    if case == "file":
        target.write_text("mine")
    code, _, err, peak = _run(["signoff", "-o", str(target)], capsys, forbid=SIGNOFF)
    assert code == 2
    assert "--output" in _one_line(err)
    assert peak < SMALL  # found before the 30-50 s of checks, not after


@pytest.mark.parametrize("flag", ["--plot", "--netcdf"])
def test_region_output_into_a_missing_folder(flag, tmp_path, capsys):
    code, _, err, peak = _run(["region", flag, str(tmp_path / "missing" / "x.out")], capsys,
                              forbid=DESIGN)
    assert code == 2 and flag in _one_line(err) and "does not exist" in err
    assert peak < SMALL


@pytest.mark.parametrize(("argv", "flag"), [
    (["simulate", "--seed", "-1"], "--seed"),
    (["tune", "--design-points", "0"], "--design-points"),
    (["tune", "--check-points", "0"], "--check-points"),
    (["cost", "--alpha", "1.2"], "--alpha"),
    (["certify", "--environment-stiffness=-5:10"], "--environment-stiffness"),
])
def test_bad_flags_name_the_flag(argv, flag, capsys):
    code, _, err, _ = _run(argv, capsys)
    assert code == 2 and flag in _one_line(err)


@pytest.mark.parametrize(("text", "key", "command"), [
    ("[cost]\nhorizon = 1e6\n", "cost.horizon", "cost"),
    ("[cost]\nhorizon = 1e6\n", "cost.horizon", "simulate"),
    ("[implementation]\nforce_delay_samples = 100000\n",
     "implementation.force_delay_samples", "cost"),
    ('[environment]\nstiffness = "150"\n', "environment.stiffness", "lqr"),
])
def test_bad_configs_are_refused_with_the_key(text, key, command, tmp_path, capsys):
    p = tmp_path / "c.toml"
    p.write_text(text)
    code, _, err, peak = _run([command, str(p)], capsys)
    assert code == 2 and key in _one_line(err)
    assert peak < SMALL  # the memory estimate comes before the allocation


def test_a_huge_problem_names_the_memory_it_would_need(tmp_path, capsys):
    p = tmp_path / "c.toml"
    p.write_text("[implementation]\nforce_delay_samples = 100000\n")
    _, _, err, _ = _run(["cost", str(p)], capsys)
    assert "GiB" in err


def test_a_non_utf8_config(tmp_path, capsys):
    p = tmp_path / "latin1.toml"
    p.write_bytes("[environment]\nstiffness = 150.0 # \xe9\n".encode("latin-1"))
    code, _, err, _ = _run(["lqr", str(p)], capsys)
    assert code == 2 and "UTF-8" in _one_line(err)


@pytest.mark.parametrize("command", [["lqr"], ["adp"], ["signoff", "-o", "IGNORED"]])
def test_a_zero_cost_is_one_rule_stated_once(command, tmp_path, capsys):
    p = tmp_path / "c.toml"
    p.write_text("[adaptation]\nQ1 = 0.0\nQ2 = 0.0\n")
    argv = [command[0], str(p), *command[1:]]
    if "IGNORED" in argv:
        argv[argv.index("IGNORED")] = str(tmp_path / "r")
    code, _, err, _ = _run(argv, capsys)
    assert code == 2 and "adaptation.Q2" in _one_line(err) and "weighs nothing" in err


def test_an_internal_error_is_exit_3_with_one_line_and_a_traceback_on_debug(monkeypatch,
                                                                            capsys):
    from hiac_design import cli

    def broken(args, cfg):
        raise RuntimeError("something the toolbox did not expect")

    monkeypatch.setitem(cli._COMMANDS, "lqr", broken)
    code, _, err, _ = _run(["lqr"], capsys)
    assert code == 3
    assert "internal error: RuntimeError" in _one_line(err) and "--debug" in err
    code, _, err, _ = _run(["lqr", "--debug"], capsys)
    assert code == 3 and "Traceback" in err


def test_an_unstable_simulation_says_so(capsys):
    code, out, _, _ = _run(["simulate", "--alpha", "1.0", "--json"], capsys)
    res = json.loads(out)
    assert code == 1
    assert res["stable"] is False and res["J2"] is None and res["verdict"] == "unstable"
    code, out, _, _ = _run(["simulate", "--alpha", "0.4", "--json"], capsys)
    assert code == 0 and json.loads(out)["stable"] is True


def test_a_target_with_no_stable_duty_cycle_is_a_failing_report(tmp_path, capsys):
    """Negative target gains: no duty cycle is stable. That is a result (a failing sign-off,
    exit 1), not invalid input; the report is written and says why."""
    p = tmp_path / "neg.toml"
    p.write_text("[target]\ninertia = 1.0\ndamping = -4.0\nstiffness = -10.0\n"
                 "reference_stiffness = 5.0\n"
                 '[switching]\nperiod = 0.02\nduty_cycle = "optimal"\n')
    code, out, _, _ = _run(["signoff", str(p), "-o", str(tmp_path / "r"), "--json"], capsys)
    report = json.loads(out)
    assert code == 1 and report["passed"] is False
    check = {c["name"]: c for c in report["checks"]}["a stable duty cycle exists"]
    assert check["passed"] is False and "no duty cycle is stable" in check["detail"]
    # and the commands that need α say the result does not exist (exit 1), not "bad input"
    code, _, err, _ = _run(["cost", str(p)], capsys)
    assert code == 1 and "result not usable" in _one_line(err)


def test_a_diverging_cost_is_said_to_diverge(tmp_path, capsys):
    """k_e = 1e9: the chosen α is not stable; the report says "diverges", never prints a
    number like 1e211 as a cost."""
    p = tmp_path / "stiff.toml"
    p.write_text("[environment]\nstiffness = 1e9\n")
    code, out, _, _ = _run(["signoff", str(p), "-o", str(tmp_path / "r"), "--json"], capsys)
    report = json.loads(out)
    assert code == 1
    check = {c["name"]: c for c in report["checks"]}["chosen α against the duty-cycle map's α*"]
    assert check["passed"] is False
    assert "diverges" in check["detail"] or "no duty cycle is stable" in check["detail"]
    assert "e+2" not in check["detail"] and "inf" not in check["detail"]


def test_tuning_that_did_not_converge_is_not_signed(capsys):
    code, out, err, _ = _run(["tune", "--design-points", "2", "--check-points", "2",
                              "--coarse", "0", "--json"], capsys)
    res = json.loads(out)
    if res["ipopt_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level") or \
            res["ipopt_status"].startswith("coarse grid"):
        assert code == (0 if res["all_stable"] else 1)
    else:
        assert code == 1 and res["ipopt_status"] in err


def test_adp_refuses_noise_as_excitation(tmp_path, capsys):
    """A log with no exploration and 0.01 N of force noise meets the rank (14) numerically;
    Algorithm 1 refuses it instead of returning K ≈ 0."""
    from hiac_design import default_config, sample_experiment, stage1_model
    from hiac_design.stage1.from_log import log_header

    cfg = default_config()
    ad = cfg.adaptation
    model = stage1_model(cfg.environment, ad)
    x0 = np.concatenate([np.zeros(2), ad.z0])
    t, xi, u = sample_experiment(model.A, model.B, ad.K0, x0,
                                 exploration=Exploration([0.0], [1.0]), duration=2.0,
                                 sample_time=1e-3,
                                 u_noise=0.01, seed=0)
    log = tmp_path / "noise.csv"
    np.savetxt(log, np.column_stack([t, xi, u]), delimiter=",", header=log_header(1, 1),
               comments="")
    code, _, err, _ = _run(["adp", "--samples", str(log)], capsys)
    assert code == 2 and "only through noise" in _one_line(err) and "amplitude" in err


# --- the report is written atomically --------------------------------------------------------


def test_a_failed_write_leaves_the_old_report_intact(tmp_path, capsys, monkeypatch):
    """A full disk at the swap (either way of swapping): an OutputError (an OSError, exit 2
    at the command line) saying the old report is intact, the old report whole, and no
    temporary folder left beside it."""
    from hiac_design import _outputs, default_config, run_signoff
    from hiac_design.exceptions import OutputError

    out = tmp_path / "r"
    report = run_signoff(default_config())
    report.write(out)
    (out / "my_notes.txt").write_text("mine")
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def full(a, b):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_outputs, "_exchange", full)
    with pytest.raises(OutputError, match=r"No space.*intact"):
        report.write(out, node_name="another_node")  # different content, same folder
    real = os.rename

    def failing(src, dst):
        if str(dst) == str(out) and ".tmp-" in str(src):  # the new report into place
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(_outputs, "_exchange", lambda a, b: False)  # two renames instead
    monkeypatch.setattr(_outputs.os, "rename", failing)
    with pytest.raises(OSError, match="No space"):
        report.write(out, node_name="another_node")
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after == before
    assert sorted(q.name for q in tmp_path.iterdir()
                  if q.name.startswith(".") and not q.name.endswith(".lock")) == []


def test_a_kill_between_the_two_renames_is_undone_by_the_next_run(tmp_path):
    """Where the system has no atomic exchange: a kill -9 right after the old report was
    moved aside (injected: the process exits there) leaves it under .r.old-PID; the next
    write puts it back and then replaces it, leaving nothing behind."""
    import subprocess
    import sys

    out = tmp_path / "r"
    out.mkdir()
    (out / "report.json").write_text("old")
    (out / "mine.txt").write_text("mine")
    code = f"""
import os
from hiac_design import _outputs
_outputs._exchange = lambda a, b: False
real = os.rename
def kill_after_first(src, dst):
    real(src, dst)
    if ".old-" in str(dst):
        os._exit(9)
_outputs.os.rename = kill_after_first
_outputs.write_folder({str(out)!r}, {{"report.json": b"new"}})
"""
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 9
    assert not out.exists() and len(list(tmp_path.glob(".r.old-*"))) == 1
    from hiac_design._outputs import write_folder

    write_folder(out, {"report.json": b"newer"})
    assert (out / "report.json").read_text() == "newer"
    assert (out / "mine.txt").read_text() == "mine"
    assert not list(tmp_path.glob(".r.old-*")) and not list(tmp_path.glob(".r.tmp-*"))


def test_a_second_run_into_the_same_folder_refuses_at_once(tmp_path, capsys):
    from hiac_design._outputs import report_lock

    out = tmp_path / "r"
    with report_lock(out):  # a run that is writing there
        code, _, err, _ = _run(["signoff", "-o", str(out)], capsys, forbid=SIGNOFF)
    assert code == 2 and "another run is writing" in err
    assert not out.exists()


def test_the_report_keeps_the_folder_and_the_users_files_as_they_are(tmp_path):
    """A symlinked folder is written through (the link stays a link); the folder's mode and
    the user's files (same inode: owner, mode, hard links) are kept; a temporary folder a
    killed run left is removed."""
    from hiac_design._outputs import write_folder

    real = tmp_path / "real"
    real.mkdir()
    (real / "big.bin").write_bytes(b"x" * 1000)
    os.link(real / "big.bin", tmp_path / "elsewhere.bin")
    (real / "sub").mkdir()
    (real / "sub" / "a.txt").write_text("a")
    os.chmod(real, 0o750)
    link = tmp_path / "link"
    link.symlink_to(real)
    (tmp_path / ".real.tmp-left").mkdir()  # what a kill -9 during a copy leaves
    ino = (real / "big.bin").stat().st_ino
    write_folder(link, {"report.json": b"{}"})
    assert link.is_symlink() and (link / "report.json").read_bytes() == b"{}"
    assert (real / "big.bin").stat().st_ino == ino and (real / "big.bin").stat().st_nlink == 2
    assert (real / "sub" / "a.txt").read_text() == "a"
    assert oct(real.stat().st_mode & 0o777) == oct(0o750)
    assert not list(tmp_path.glob(".real.tmp-*"))


@pytest.mark.parametrize("where", [".", ".."])
def test_the_folder_one_runs_in_is_refused(where, tmp_path, capsys, monkeypatch):
    run_in = tmp_path / "work"
    run_in.mkdir()
    monkeypatch.chdir(run_in)
    code, _, err, _ = _run(["signoff", "-o", where], capsys)
    assert code == 2 and "runs in" in _one_line(err)


def test_a_smaller_report_leaves_no_orphan_figure_and_keeps_user_files(tmp_path, capsys):
    from dataclasses import replace

    from hiac_design import default_config, run_signoff

    out = tmp_path / "r"
    full = run_signoff(default_config())
    full.write(out)
    assert (out / "adp_convergence.png").exists()
    (out / "my_notes.txt").write_text("mine")
    # the same report without its ADP figure (as a configuration without an ADP experiment)
    report = replace(full, figures=[f for f in full.figures if f[0] != "adp_convergence.png"])
    report.write(out)
    names = {q.name for q in out.iterdir()}
    assert "adp_convergence.png" not in names
    assert (out / "my_notes.txt").read_text() == "mine"
    written = json.loads((out / "report.json").read_text())
    assert set(written["figures"]) <= names


# --- adversarial cases: wrong answers and crashes that are now clean refusals ----------------

@pytest.mark.parametrize(("text", "key"), [
    ("[environment]\nstiffness = -150\n", "environment.stiffness"),
    ("[environment]\ndamping = -1\n", "environment.damping"),
])
def test_a_non_passive_environment_is_refused(text, key, tmp_path, capsys):
    """A negative spring or damper is not an environment the method is for: exit 2 naming
    the key (it used to answer "stable, J2 = 3.7e-05")."""
    p = tmp_path / "c.toml"
    p.write_text(text)
    code, out, err, _ = _run(["cost", str(p)], capsys)
    assert code == 2 and not out and key in _one_line(err)


def test_stiffness_of_a_negative_environment_is_refused(capsys):
    code, out, err, _ = _run(["stiffness", "--environment", "-150"], capsys)
    assert code == 2 and not out and "--environment" in _one_line(err)


def test_cost_of_an_unstable_loop_is_not_usable(tmp_path, capsys):
    """cost exits 1 when the loop is unstable (J2 null), as simulate does: α = 1 at the
    default is unstable (independently: the sample-by-sample period map's ρ > 1)."""
    from hiac_design import default_config, resolve
    from hiac_design.stage2.implementation import loop_period_map

    axis = resolve(default_config()).axes[0]
    assert np.max(np.abs(np.linalg.eigvals(loop_period_map(axis, 1.0)))) > 1
    code, out, _, _ = _run(["cost", "--alpha", "1.0", "--json"], capsys)
    assert code == 1 and json.loads(out)["J2"] is None
    assert _run(["cost", "--alpha", "0.4"], capsys)[0] == 0


@pytest.mark.parametrize("flag", ["--csv", "--netcdf"])
def test_simulate_does_not_ignore_a_robot_file_flag(flag, tmp_path, capsys):
    code, out, err, _ = _run(["simulate", flag, str(tmp_path / "x"), "--alpha", "0.4"], capsys)
    assert code == 2 and not out and flag in _one_line(err) and "--robot" in err
    assert not (tmp_path / "x").exists()


def _log_rows(n: int = 50) -> list[list[float]]:
    return [[i * 1e-3, 0.1, 0.2, 1.0, -3.0] for i in range(n)]


@pytest.mark.parametrize(("header", "rows", "sep", "want"), [
    (None, None, ",", "no such file"),
    ("t, xdot, x, z1, u", 2, ",", "holds 2 samples"),
    ("t; xdot; x; z1; u", 50, ";", "comma-separated"),
    ("t, xdot, x, z1, u", 0, ",", "not a table of numbers"),
    ("", 0, ",", "must name the columns"),
    ("foo, bar, baz, qux, u", 50, ",", "unknown foo"),
    ("t, xdot, x, z1, u, extra", 50, ",", "unknown extra"),
])
def test_bad_logs_are_refused_naming_the_flag(header, rows, sep, want, tmp_path, capsys):
    """Logs that used to crash (exit 3) or be read by position: a missing file, 2 rows, ';' as
    separator, a header-only or empty file, a header of other names. Each is exit 2 with one
    line naming --samples (through adp and signoff)."""
    log = tmp_path / "log.csv"
    if header is not None:
        body = [sep.join(str(v) for v in r) for r in _log_rows(rows)]
        log.write_text("\n".join([header, *body]) + ("\n" if body or header else ""))
    for argv in (["adp", "--samples", str(log)],
                 ["signoff", "--samples", str(log), "-o", str(tmp_path / "r")]):
        code, out, err, _ = _run(argv, capsys)
        assert not out
        line = _one_line(err)
        assert code == 2 and "--samples" in line and want in line, line


def test_a_log_is_read_by_its_header_not_by_position(tmp_path, capsys):
    """The same log with its columns in another order (and the header saying so) learns the
    same K; read by position it would learn something else."""
    src = Path(__file__).resolve().parents[1] / "examples" / "medium_1khz.csv"
    lines = src.read_text().splitlines()
    names = [h.strip() for h in lines[0].split(",")]
    perm = [4, 2, 0, 3, 1]
    rows = [line.split(",") for line in lines[1:]]
    out = tmp_path / "shuffled.csv"
    out.write_text("\n".join([", ".join(names[i] for i in perm)]
                             + [",".join(r[i] for i in perm) for r in rows]) + "\n")
    code_a, a, _, _ = _run(["adp", "--samples", str(src), "--json"], capsys)
    code_b, b, _, _ = _run(["adp", "--samples", str(out), "--json"], capsys)
    assert code_a == code_b == 0
    np.testing.assert_allclose(json.loads(b)["K"], json.loads(a)["K"], rtol=1e-12)


@pytest.mark.parametrize("name", ["a#b&*c{d}", "1-bad.name", "bad\rname", "", "a b"])
def test_a_bad_ros_node_name_is_refused_before_the_work(name, tmp_path, capsys):
    """--ros-node is checked against ROS 2's node-name rule before the sign-off runs: exit 2
    naming the flag, and no report folder is made."""
    code, out, err, _ = _run(["signoff", "--ros-node", name, "-o", str(tmp_path / "r")], capsys)
    assert code == 2 and not out and "--ros-node" in _one_line(err)
    assert not (tmp_path / "r").exists()


def test_the_report_escapes_every_value():
    """Autoescape is on for the report template (its name ends in .j2): a string that reaches
    the page as markup is shown as text."""
    from hiac_design import default_config
    from hiac_design.signoff import Check, SignoffReport

    bad = "<script>alert(1)</script>"
    rep = SignoffReport(checks=[Check(bad, False, None, bad, bad, detail=bad, remedy=bad)],
                        inputs={}, versions={"x": bad}, config_sha256=bad,
                        gains={"inertia": 1.0, "damping": 1.0, "stiffness": 1.0,
                               "reference_stiffness": 1.0, "Lp": 1.0, "Lv": 1.0,
                               "duty_cycle": 0.5, "duty_cycle_configured": bad, "period": 0.02,
                               "sample_time": 1e-3, "target": bad,
                               "environment_stiffness_range": [1.0, 2.0],
                               "uncertainty_box": {}, "conventions": {}, "tool_version": bad,
                               "config_sha256": bad},
                        coverage=[{"item": bad, "assessed": False, "detail": bad}],
                        config_toml=default_config().to_toml(),
                        controller={"axes": ["z"], "axes_source": bad, "base_frame": bad,
                                    "tip_frame": bad, "joints": [bad], "sensor_frame": bad,
                                    "sensor_name": bad, "robot_inertia": [1.0],
                                    "force_filter": 1.0,
                                    "alpha_one": {"verdict": bad, "max_spectral_radius": 0.5,
                                                  "worst_stiffness": 1.0,
                                                  "stiffness_range": [1.0, 2.0], "points": 2}})
    files = rep.files()
    assert "ros2_admittance.yaml" in files  # the frames reach the exports (YAML-quoted)
    import yaml

    adm = yaml.safe_load(files["ros2_admittance.yaml"])["admittance_controller"]["ros__parameters"]
    assert adm["joints"] == [bad] and adm["kinematics"]["tip"] == bad
    assert adm["ft_sensor"]["name"] == bad
    html = files["report.html"].decode()
    assert bad not in html and "&lt;script&gt;" in html


def test_a_two_link_key_under_a_urdf_robot_is_refused(capsys):
    from hiac_design import ParameterError, parse_config

    with pytest.raises(ParameterError, match=r"robot\.start"):
        parse_config('[robot]\nkind = "urdf"\nstart = [0.1, 0.2]\n')


@pytest.mark.parametrize(("line", "key", "says"), [
    ("frame = 3", "robot.frame", "string"),
    ("path = 3", "robot.path", "string"),
    ('model = ["panda"]', "robot.model", "string"),
    ('path = "TEXT"', "robot.path", "XML"),
    ('path = "BAD"', "robot.path", "well-formed"),
    ('path = "NOTURDF"', "robot.path", "not a URDF"),
    ('estimated_path = "/nonexistent.urdf"', "robot.estimated_path", "not a file"),
    ("q0 = [0, 100, 0, -1.5, 0, 1.5, 0.8]", "robot.q0", "limits"),
])
def test_robot_inputs_are_checked_before_the_library(line, key, says, tmp_path, capsys):
    """A malformed URDF, a file that is not one, wrong types and a q0 beyond the joint limits:
    exit 2 naming the key, and nothing from the URDF parser on stderr."""
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="x"><link name="a"></robot')
    other = tmp_path / "other.urdf"
    other.write_text("<sdf><model/></sdf>")
    text = tmp_path / "notes.txt"
    text.write_text("not & xml at all\n")
    line = (line.replace('"BAD"', f'"{bad}"').replace('"NOTURDF"', f'"{other}"')
            .replace('"TEXT"', f'"{text}"'))
    p = tmp_path / "r.toml"
    p.write_text(f'[robot]\nkind = "urdf"\n{line}\n')
    code, _, err, _ = _run(["axis", str(p)], capsys)
    assert code == 2 and key in err and says in err, err
    assert err.count("\n") == 1


def test_a_nan_horizon_is_refused(capsys):
    code, _, err, _ = _run(["adp", "examples/two_link.toml", "--robot", "two-link",
                            "--horizon", "nan"], capsys)
    assert code == 2 and "--horizon" in err


def _fields(d, pre=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _fields(v, (*pre, k))
        else:
            yield (*pre, k)


_DEFAULT = None


def _default_dict():
    global _DEFAULT
    if _DEFAULT is None:
        from hiac_design import default_config

        _DEFAULT = default_config().to_dict()
    return _DEFAULT


_BAD = [float("nan"), float("inf"), -float("inf"), "abc", {"x": 1}, ["a", "b"], True,
        [[1.0] * 4] * 4, 1e300]


@settings(max_examples=220, deadline=None)
@given(field=st.integers(0, 10_000), bad=st.sampled_from(_BAD))
def test_a_random_field_with_a_random_bad_value_is_refused(field, bad):
    """Every field of the default configuration, replaced by a value no field takes (NaN,
    ±inf, a string, a table, a list of strings, a boolean, a 4 x 4 matrix, 1e300): never an
    internal error (3), never an answer (0) — exit 2 naming the section; 1e300 may be a legal
    value, then the answer is finite or said not to exist (exit 1)."""
    import copy
    import io
    from contextlib import redirect_stderr, redirect_stdout
    from tempfile import NamedTemporaryFile

    import tomli_w

    base = _default_dict()
    paths = list(_fields(base))
    path = paths[field % len(paths)]
    d = copy.deepcopy(base)
    cur = d
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = bad
    with NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
        fh.write(tomli_w.dumps(d))
    out, err = io.StringIO(), io.StringIO()
    try:
        with redirect_stdout(out), redirect_stderr(err):
            code = main(["lqr", fh.name, "--json"])
    finally:
        os.unlink(fh.name)
    assert code != 3, (path, bad, err.getvalue())
    if bad == 1e300 and code == 0:
        payload = json.loads(out.getvalue())
        assert all(np.isfinite(np.asarray(payload[k], dtype=float)).all() for k in ("K", "Y"))
    elif bad == 1e300 and code == 1:  # a huge legal value whose result does not exist
        assert "not usable" in _one_line(err.getvalue())
    else:
        assert code == 2, (path, bad, code)
        assert err.getvalue().count("\n") == 1 and ".".join(path[:1]) in err.getvalue()


@pytest.mark.parametrize(("argv", "toml", "key"), [
    (["region", "--alpha", "0:1:100000", "--delta", "0.002:0.2:100000"], "", "--alpha/--delta"),
    (["tune", "--check-points", "100000000"], "", "--check-points"),
    (["tune", "--coarse", "100000"], "", "--coarse"),
    (["duty-map"], "[duty_map.desired_stiffness]\nstart = 1\nstop = 1000\npoints = 10000000\n",
     "duty_map.desired_stiffness.points"),
    (["adp"], "[adaptation]\nintervals = 100000000\n", "adaptation.intervals"),
    (["cost"], "[implementation]\nforce_delay_samples = 100000\n",
     "implementation.force_delay_samples"),
])
def test_work_too_large_is_refused_up_front_naming_its_key(argv, toml, key, tmp_path, capsys):
    """Memory and time are estimated before anything is allocated (one estimator,
    _validate.check_work): exit 2 within seconds, one line naming the key or flag."""
    cmd = list(argv)
    if toml:
        p = tmp_path / "c.toml"
        p.write_text(toml)
        cmd.insert(1, str(p))
    code, _, err, peak = _run([*cmd, "--quiet"], capsys)
    assert code == 2 and key in _one_line(err) and peak < SMALL, err


def test_a_scalar_gain_in_an_n_dof_configuration_is_blamed_itself(tmp_path, capsys):
    p = tmp_path / "two.toml"
    p.write_text(Path("examples/two_dof.toml").read_text() + "\n[inner_loop]\nLp = 1e6\n")
    code, _, err, _ = _run(["lqr", str(p)], capsys)
    assert code == 2 and "inner_loop.Lp" in _one_line(err) and "2-DOF" in err


def test_a_full_disk_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    """Where the disk is known to be full, exit 2 up front (not after the sign-off's work);
    where it fills during the write, the OutputError of the writer (tested above)."""
    from collections import namedtuple

    from hiac_design import _outputs

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(_outputs.shutil, "disk_usage", lambda p: usage(10**9, 10**9, 4096))
    code, _, err, _ = _run(["signoff", "-o", str(tmp_path / "r")], capsys, forbid=SIGNOFF)
    assert code == 2 and "MiB free" in _one_line(err)
    assert not (tmp_path / "r").exists()


_TWO_DOF_ENV = ("[environment]\ninertia = [[0.1, 0.0], [0.0, 0.1]]\n"
                "damping = [[1.0, 0.0], [0.0, 2.0]]\nstiffness = [[150.0, 0.0], [0.0, 1000.0]]\n")


def test_a_section_is_required_only_by_the_commands_that_use_it(tmp_path, capsys):
    """A 2-DOF configuration without stage 2's reference map: lqr (stage 1 only) answers, and
    its K is the one of the same configuration with the reference given; stage 2 refuses,
    naming reference.V. Without stage 1's V, a fixed target's nominal region answers."""
    lqr_only = tmp_path / "lqr.toml"
    lqr_only.write_text(_TWO_DOF_ENV + "[adaptation]\nV = [[0.3, 0.0], [0.0, 0.3]]\n"
                        "U = [[-0.5, 0.0], [0.0, -0.5]]\n")
    full = tmp_path / "full.toml"
    full.write_text(lqr_only.read_text() + "[reference]\nV = [[1.0, 1.0, 0.0], [0.5, 0.0, 0.5]]\n")
    code, out, _, _ = _run(["lqr", str(lqr_only), "--json"], capsys)
    assert code == 0
    code_f, out_f, _, _ = _run(["lqr", str(full), "--json"], capsys)
    assert code_f == 0 and json.loads(out)["K"] == json.loads(out_f)["K"]
    code, out, err, _ = _run(["cost", str(lqr_only)], capsys)
    assert code == 2 and not out and "reference.V" in _one_line(err)

    fixed = tmp_path / "fixed.toml"
    fixed.write_text(_TWO_DOF_ENV + "[reference]\nV = [[1.0, 1.0, 0.0], [0.5, 0.0, 0.5]]\n"
                     "[target]\ninertia = [[1.0, 0.0], [0.0, 1.0]]\n"
                     "damping = [[40.0, 0.0], [0.0, 40.0]]\n"
                     "stiffness = [[300.0, 0.0], [0.0, 300.0]]\n"
                     "reference_stiffness = [[300.0, 0.0], [0.0, 300.0]]\n")
    code, out, _, _ = _run(["region", str(fixed), "--model", "nominal", "--alpha", "0.5",
                            "--delta", "0.02", "--json"], capsys)
    assert code == 0 and json.loads(out)["stable"] == [[True]]
    code, _, err, _ = _run(["lqr", str(fixed)], capsys)  # stage 1 needs it: named
    assert code == 2 and "adaptation.V" in _one_line(err)


def _log(tmp_path, rows, value="0.1"):
    p = tmp_path / "log.csv"
    p.write_text("t, xdot, x, z1, u\n" + "".join(
        f"{i * 1e-3}, {value}, {value}, {value}, {value}\n" for i in range(rows)))
    return p


@pytest.mark.parametrize(("rows", "value", "want"), [
    (3, "0.1", "less than one interval"),     # 3 samples: no interval of (13) at all
    (50, "1e300", "overflow"),                # products of (13) overflow
    (50, "1e200", "overflow"),
])
def test_a_log_too_short_or_too_large_is_refused(rows, value, want, tmp_path, capsys):
    """Used to be exit 3 (3 rows) or numpy and LAPACK warnings on stderr (huge values)."""
    log = _log(tmp_path, rows, value)
    for argv in (["adp", "--samples", str(log)],
                 ["signoff", "--samples", str(log), "-o", str(tmp_path / "r")]):
        code, out, err, _ = _run(argv, capsys)
        assert code == 2 and not out
        line = _one_line(err)
        assert "--samples" in line and want in line, line


def test_a_binary_or_sparse_log_is_refused_from_its_first_line(tmp_path, capsys):
    """A 1 GiB sparse file (NUL bytes) used to be read whole (4.3 GB RSS, 25 s) and echoed
    into the error line; now its first 4 KiB decide, and the line stays short."""
    log = tmp_path / "sparse.csv"
    with open(log, "wb") as fh:
        fh.truncate(2**30)
    code, _, err, peak = _run(["adp", "--samples", str(log)], capsys)
    line = _one_line(err)
    assert code == 2 and "not text" in line and len(line) < 300 and peak < SMALL
    long = tmp_path / "long.csv"
    long.write_text("t," + "x" * 10_000 + "\n1,2\n")
    code, _, err, _ = _run(["adp", "--samples", str(long)], capsys)
    assert code == 2 and "not a header" in _one_line(err) and len(err) < 300


def test_a_robot_that_cannot_do_the_task_is_refused(tmp_path, capsys):
    """Another robot's URDF: one revolute joint cannot hold a 3-D position task (Pinocchio's
    squeezed 6 x 1 Jacobian used to reach the inverse kinematics: exit 3)."""
    urdf = tmp_path / "one.urdf"
    urdf.write_text(
        '<?xml version="1.0"?><robot name="one"><link name="base"/><link name="l1">'
        '<inertial><mass value="1"/><origin xyz="0.5 0 0"/><inertia ixx="0.01" iyy="0.01" '
        'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="j1" '
        'type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit '
        'lower="-3" upper="3" effort="10" velocity="2"/></joint></robot>')
    p = tmp_path / "r.toml"
    p.write_text(f'[robot]\nkind = "urdf"\npath = "{urdf}"\nframe = "l1"\n'
                 "position = [0.5, 0.0, 0.0]\n")
    code, _, err, _ = _run(["axis", str(p)], capsys)
    assert code == 2 and "robot.path" in _one_line(err) and "1 moving joint" in err


def test_a_read_only_parent_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    """A folder the report cannot be written in (EROFS injected: the tests may run as root,
    for whom a mode bit is no barrier) is exit 2 up front naming --output."""
    import errno

    from hiac_design import _outputs

    def read_only(*a, **k):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(_outputs.tempfile, "mkdtemp", read_only)
    code, _, err, _ = _run(["signoff", "-o", str(tmp_path / "r")], capsys, forbid=SIGNOFF)
    line = _one_line(err)
    assert code == 2 and "--output" in line and "Read-only" in line
    assert not (tmp_path / "r").exists()


def test_no_report_says_inf(tmp_path, capsys):
    """A fixed target that does not stabilise stage 1: its cost gap does not exist; the
    terminal table shows "-", the JSON null, the page no "inf" (it used to print inf)."""
    p = tmp_path / "neg.toml"
    p.write_text("[target]\ninertia = 1.0\ndamping = -4.0\nstiffness = -10.0\n"
                 "reference_stiffness = 5.0\n")
    code, out, _, _ = _run(["signoff", str(p), "-o", str(tmp_path / "r")], capsys)
    assert code == 1
    import re

    rows = [ln for ln in out.splitlines() if "(limit" in ln]
    row = next(ln for ln in rows if "target optimality" in ln)
    assert ": - (limit" in row and not any(re.search(r"\binf\b", ln) for ln in rows)
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert {c["name"]: c for c in report["checks"]}[
        "target optimality (cost gap to the LQR target)"]["value"] is None
    assert not re.search(r"\binf\b", (tmp_path / "r" / "report.html").read_text())


@pytest.mark.parametrize(("argv", "flag"), [
    (["stiffness", "--desired", "-1"], "--desired"),
    (["stiffness", "--desired", "nan"], "--desired"),
    (["stiffness", "--environment", "nan"], "--environment"),
    (["stiffness", "--Q2", "-1", "--desired", "100"], "--Q2"),
    (["stiffness", "--R", "0", "--environment", "100"], "--R"),
])
def test_a_bad_flag_of_the_formula_is_blamed_on_the_flag(argv, flag, capsys):
    code, out, err, _ = _run(argv, capsys)
    assert code == 2 and not out and _one_line(err).split(": error: ")[1].startswith(flag)


def test_a_log_too_large_for_memory_is_refused_before_it_is_read(tmp_path, capsys,
                                                                monkeypatch):
    """The log's size is estimated before loading (3 bytes of memory per byte of text,
    measured 0.85 for numpy's reader): with the limit below the example log's need, exit 2
    naming --samples and the GiB, and nothing learned."""
    from hiac_design import _validate

    src = Path(__file__).resolve().parents[1] / "examples" / "medium_1khz.csv"
    monkeypatch.setattr(_validate, "MEMORY_LIMIT", src.stat().st_size)
    code, out, err, _ = _run(["adp", "--samples", str(src)], capsys)
    line = _one_line(err)
    assert code == 2 and not out and "--samples" in line and "GiB" in line


def test_a_report_leaves_nothing_beside_it_and_keeps_the_umask(tmp_path):
    """After a report is written under its lock, the parent holds the folder and nothing
    else (no lock file); its files are 0644 and the folder 0755 under umask 022; a second
    holder of the lock is still refused while the first holds it."""
    import os
    import stat

    from hiac_design import ParameterError
    from hiac_design._outputs import report_lock, write_folder

    parent = tmp_path / "p"
    parent.mkdir()
    out = parent / "OUT"
    old = os.umask(0o022)
    try:
        with report_lock(out):
            with pytest.raises(ParameterError, match="another run"), report_lock(out):
                pass
            write_folder(out, {"report.json": b"{}", "report.html": b"<html></html>"})
        assert sorted(p.name for p in parent.iterdir()) == ["OUT"]
        modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()}
        assert modes["report.json"] == modes["report.html"] == 0o644
        assert stat.S_IMODE(out.stat().st_mode) == 0o755
        with report_lock(out):  # taken again after its file was removed
            pass
        assert sorted(p.name for p in parent.iterdir()) == ["OUT"]
    finally:
        os.umask(old)


def test_a_huge_period_is_blamed_on_the_period(tmp_path, capsys):
    """[switching] period = 1e300 s: its period maps would need ~1e297 GiB, refused naming
    switching.period (the hypothesis test above found it blamed on the force delay)."""
    p = tmp_path / "c.toml"
    p.write_text("[switching]\nperiod = 1e300\n")
    assert main(["lqr", str(p)]) == 2
    err = capsys.readouterr().err
    assert "switching.period" in err and "force_delay" not in err and err.count("\n") == 1
