"""Failure you can trust, fourth pass (in part): cases of the adversarial suite that crashed,
hung, ran unbounded or were accepted and ignored. Each is refused with exit 2 and one line
naming the flag, key or file; the work it would have done is not started (checked by what
ran, never by a clock).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from hiac_design.cli import main

ROOT = Path(__file__).parents[1]


def _refused(argv, capsys, name: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert name in err and err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("address", ["foo://127.0.0.1:8786", "tcp://127.0.0.1:notaport",
                                     "tcp://:8786", "127.0.0.1:8786"])
def test_a_scheduler_address_is_parsed_before_anything_connects(address, capsys,
                                                                monkeypatch):
    """An address with a scheme distributed does not speak, no port or no host: refused
    naming --scheduler, and no client is made (it would have crashed or waited)."""
    import distributed

    def never(*a, **k):
        raise AssertionError("a client was made")

    monkeypatch.setattr(distributed, "Client", never)
    _refused(["duty-map", "--scheduler", address], capsys, "--scheduler")


def test_workers_are_bounded_by_the_machine_and_never_a_bool(tmp_path, capsys, monkeypatch):
    """--workers beyond 4 per core: refused before a LocalCluster starts; [compute] workers =
    true (Python's 1) refused naming the key; --workers without a local cluster (it would
    be ignored) refused naming the flag."""
    import distributed

    def never(*a, **k):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(distributed, "LocalCluster", never)
    cores = os.cpu_count() or 1
    _refused(["duty-map", "--scheduler", "local", "--workers", str(4 * cores + 1)], capsys,
             "--workers")
    p = tmp_path / "c.toml"
    p.write_text('[compute]\nscheduler = "local"\nworkers = true\n')
    _refused(["duty-map", str(p)], capsys, "compute.workers")
    _refused(["simulate", "--robot", "two-link", "--workers", "4"], capsys, "--workers")


def test_options_a_command_would_ignore_are_refused_by_name(capsys, tmp_path):
    """export --to hiac --release (a ros2-admittance option), adp --horizon without --robot,
    and the API's chunk_size = 0 (it was taken as the default)."""
    _refused(["export", "--to", "hiac", "--release", "humble", "-o", str(tmp_path / "g.yaml")],
             capsys, "--release")
    assert not (tmp_path / "g.yaml").exists()
    _refused(["adp", "--horizon", "5"], capsys, "--horizon")
    from concurrent.futures import ThreadPoolExecutor

    from hiac_design import default_config, resolve
    from hiac_design.config import config_from_dict
    from hiac_design.exceptions import ParameterError
    from hiac_design.robots.simulate import Runs, simulate_robot

    d = default_config().to_dict()
    d["robot"] = {"kind": "two-link"}
    design = resolve(config_from_dict(d))
    from hiac_design.compute import executing

    with ThreadPoolExecutor(1) as ex, pytest.raises(ParameterError, match="chunk_size"), \
            executing(ex, chunk_size=0):
        simulate_robot(design.robot, design.axes[0], Runs(stiffness=[150.0], alphas=[0.5],
                                                          horizon=1.0))


def test_a_stiffness_list_is_bounded_and_its_order_said(capsys, monkeypatch):
    """cost --environment-stiffness 0:1000:50000000 (a MemoryError after 50 s): refused
    before any array of that size exists and before any environment is evaluated;
    1000:20 is an order, not a syntax; validate with thousands of environments blames the
    flag that asked for them, not cost.horizon."""
    import tracemalloc

    import hiac_design.stage2.implementation.evaluator as ev

    def never(*a, **k):
        raise AssertionError("an environment was evaluated")

    monkeypatch.setattr(ev, "evaluate_batch", never)
    tracemalloc.start()
    _refused(["cost", "--environment-stiffness", "0:1000:50000000"], capsys,
             "--environment-stiffness")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 50e6  # the refused grid alone would be 400 MB
    err = _refused(["cost", "--environment-stiffness", "1000:20"], capsys,
                   "--environment-stiffness")
    assert "K0 <= K1" in err
    monkeypatch.undo()
    err = _refused(["validate", "--robot", "two-link", "--environment-stiffness",
                    "0:1000:5000"], capsys, "--environment-stiffness")
    assert "cost.horizon" not in err


def _files(tmp_path: Path) -> dict[str, str]:
    """The bad files the suite tried: a Latin-1 byte, a device, a FIFO, an alias bomb."""
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(b"# caf\xe9\nadmittance_controller:\n  ros__parameters: {}\n")
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    lines, prev = ["a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]"], "a"
    for i in range(8):  # 9^8 leaves once expanded
        name = chr(ord("b") + i)
        lines.append(f"{name}: &{name} [" + ", ".join(["*" + prev] * 9) + "]")
        prev = name
    lines.append(f"admittance_controller:\n  ros__parameters:\n    bomb: *{prev}")
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("\n".join(lines) + "\n")
    return {"not UTF-8 text (byte 5": str(latin), "not a regular file": "/dev/zero",
            "not a regular file ": str(fifo), "uses a YAML alias": str(bomb)}


def test_a_controller_file_is_read_bounded_and_decoded(tmp_path, capsys):
    """As [controller] parameters and as export --base: a Latin-1 byte (a
    UnicodeDecodeError, exit 3), /dev/zero (5 GB, a MemoryError), a FIFO (blocked forever)
    and a YAML alias bomb (5.7 GB): each refused naming the key or flag and the file (the
    bomb by its first alias, which ROS 2's own parser refuses, before anything expands)."""
    example = (ROOT / "examples" / "ros2_admittance.toml").read_text()
    for why, path in _files(tmp_path).items():
        cfg = tmp_path / "c.toml"
        cfg.write_text(example.replace("[controller]\n",
                                       f'[controller]\nparameters = "{path}"\n'))
        err = _refused(["signoff", str(cfg), "-o", str(tmp_path / "r")], capsys,
                       "controller.parameters")
        assert why.strip() in err, err
        err = _refused(["export", str(ROOT / "examples" / "ros2_admittance.toml"), "--to",
                        "ros2-admittance", "--base", path, "-o", str(tmp_path / "a.yaml")],
                       capsys, "--base")
        assert why.strip() in err, err
    assert not (tmp_path / "a.yaml").exists() and not (tmp_path / "r").exists()


def test_a_base_whose_node_shares_an_anchor_is_refused(tmp_path, capsys):
    """Two nodes sharing one YAML anchor: exporting one would change the other (the suite's
    mass[2] 7.7 → 5.0 of the node not named); refused, the file untouched, by its alias,
    which ROS 2's parameter parser refuses too ("Will not support aliasing")."""
    base = tmp_path / "shared.yaml"
    text = ("admittance_controller:\n  ros__parameters: &shared\n    admittance:\n"
            "      mass: [7.7, 7.7, 7.7, 7.7, 7.7, 7.7]\n"
            "other_controller:\n  ros__parameters: *shared\n")
    base.write_text(text)
    err = _refused(["export", str(ROOT / "examples" / "ros2_admittance.toml"), "--to",
                    "ros2-admittance", "--base", str(base), "--ros-node",
                    "admittance_controller", "-o", str(tmp_path / "a.yaml")], capsys, "--base")
    assert "anchor" in err and base.read_text() == text


@pytest.mark.parametrize(("value", "why"), [
    ("7", "double array"), ("true", "double array"), (".nan", "must be in"),
    ("0.0", "must be in"), ("-7.7", "must be in"), ("1.0e300", "must be in")])
def test_a_controller_files_values_are_typed_as_the_controller_types_them(value, why,
                                                                          tmp_path, capsys):
    """mass: 7 (an int), true, NaN, 0, −7.7 or 1.0e300 (a double to ROS 2's parser, a
    string to YAML 1.1's; it crashed the sign-off with a LinAlgError) in [controller]
    parameters: the shipped definitions (double_array, its bounds) refuse each by the file's
    key, not by a key the user never wrote (inertia, damping)."""
    f = tmp_path / "m.yaml"
    f.write_text("admittance_controller:\n  ros__parameters:\n    admittance:\n"
                 f"      mass: [{', '.join([value] * 6)}]\n"
                 "      damping_ratio: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n"
                 "      stiffness: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]\n")
    text = (ROOT / "examples" / "ros2_admittance.toml").read_text()
    text = re.sub(r"\[target\].*?\n\n", "", text, flags=re.S)
    cfg = tmp_path / "c.toml"
    cfg.write_text(text.replace("[controller]\n", '[controller]\nparameters = "m.yaml"\n'))
    err = _refused(["signoff", str(cfg), "-o", str(tmp_path / "r")], capsys,
                   "controller.parameters")
    assert "admittance.mass" in err and why in err and "inertia" not in err


def test_another_robots_controller_file_is_refused_on_the_panda(tmp_path, capsys):
    """examples/panda.toml with [controller] parameters of ros2_controllers' test file
    (joints joint1, joint2): it was signed, exit 0; refused, naming the file's joints and
    the robot's, before any work."""
    text = (ROOT / "examples" / "panda.toml").read_text()
    text = re.sub(r"(\[switching\][^\[]*?)duty_cycle = [^\n]*", r"\1duty_cycle = 1.0", text,
                  flags=re.S)
    cfg = tmp_path / "p.toml"
    cfg.write_text('[controller]\nkind = "ros2-admittance"\nparameters = '
                   f'"{ROOT / "examples" / "my_controllers.yaml"}"\n'
                   'node = "load_admittance_controller"\n' + text)
    err = _refused(["signoff", str(cfg), "-o", str(tmp_path / "r")], capsys,
                   "controller.parameters")
    assert "joint1, joint2" in err and "panda_joint7" in err and "another robot" in err
    assert not (tmp_path / "r").exists()


def test_a_controller_files_sensor_frame_the_robot_lacks_is_refused_by_its_key(tmp_path,
                                                                             capsys):
    """examples/panda.toml with [controller] parameters whose ft_sensor.frame.id is not a
    link of the Panda's URDF: refused (exit 2, one line) naming controller.parameters and the
    frame — not [robot] sensor_frame, a key the user did not write."""
    text = (ROOT / "examples" / "panda.toml").read_text()
    text = re.sub(r"(\[switching\][^\[]*?)duty_cycle = [^\n]*", r"\1duty_cycle = 1.0", text,
                  flags=re.S)
    joints = ", ".join(f"panda_joint{i}" for i in range(1, 8))
    f = tmp_path / "m.yaml"
    f.write_text("admittance_controller:\n  ros__parameters:\n"
                 f"    joints: [{joints}]\n"
                 "    ft_sensor:\n      frame:\n        id: ati_sensor_link\n"
                 "    admittance:\n"
                 "      mass: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]\n"
                 "      damping_ratio: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n"
                 "      stiffness: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]\n")
    cfg = tmp_path / "p.toml"
    cfg.write_text(f'[controller]\nkind = "ros2-admittance"\nparameters = "{f}"\n' + text)
    err = _refused(["signoff", str(cfg), "-o", str(tmp_path / "r")], capsys,
                   "controller.parameters")
    assert "ft_sensor.frame.id 'ati_sensor_link' is not a frame" in err
    assert "robot.sensor_frame" not in err


def test_a_relative_path_is_the_configuration_files_folders(tmp_path, capsys, monkeypatch):
    """[controller] parameters = "m.yaml" beside the configuration: read from that folder
    whatever the working folder, as Cargo and pyproject resolve theirs."""
    from hiac_design import load_config

    sub = tmp_path / "project"
    sub.mkdir()
    (sub / "m.yaml").write_text(
        "admittance_controller:\n  ros__parameters:\n    admittance:\n"
        "      mass: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]\n"
        "      damping_ratio: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n"
        "      stiffness: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]\n")
    text = (ROOT / "examples" / "ros2_admittance.toml").read_text()
    text = re.sub(r"\[target\].*?\n\n", "", text, flags=re.S)
    (sub / "c.toml").write_text(text.replace("[controller]\n",
                                             '[controller]\nparameters = "m.yaml"\n'))
    monkeypatch.chdir(tmp_path)  # not the configuration's folder
    cfg = load_config("project/c.toml")
    assert Path(cfg.controller.parameters) == Path("project") / "m.yaml"
    from hiac_design import resolve

    assert float(resolve(cfg).target.inertia[0, 0]) == 5.0


def test_a_negative_horizon_is_said_to_be_negative():
    """simulate_loop(horizon=-1.0) said "a whole multiple of the sample time"; it is not
    positive, and says so."""
    from hiac_design import default_config, resolve
    from hiac_design.exceptions import ParameterError
    from hiac_design.stage2.implementation import simulate_loop

    axis = resolve(default_config()).axes[0]
    for bad in (-1.0, 0.0, float("nan"), float("inf"), True):
        with pytest.raises(ParameterError, match="positive, finite"):
            simulate_loop(axis, 0.5, horizon=bad)


def test_region_quiet_prints_no_bar(capsys):
    """region --quiet over a grid large enough for the sweep's own bar (10⁵ points of the
    implementation model) writes nothing to stderr."""
    assert main(["region", "--model", "implementation", "--alpha", "0:1:2600",
                 "--delta", "0.002:0.04:39", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_work_nobody_bounded_is_refused_before_it_starts(tmp_path, capsys, monkeypatch):
    """controller_substeps = 10⁸ (the per-sample maps are built run by run) and tune
    --design-points 100000 (IPOPT's problem over every design environment, 16 GiB): each
    refused naming its key or flag, before any map is built or any solve starts; the largest
    accepted substeps still builds its maps (the bound is not a cap on what works)."""
    import hiac_design.stage2.implementation.maps as maps
    import hiac_design.stage2.tune as tune
    from hiac_design import default_config, resolve

    def never(*a, **k):
        raise AssertionError("the work started")

    cfg = tmp_path / "fast.toml"
    cfg.write_text("[implementation]\ncontroller_substeps = 100000000\n")
    with monkeypatch.context() as m:
        m.setattr(maps, "sample_maps", never)
        _refused(["cost", str(cfg)], capsys, "implementation.controller_substeps")
    with monkeypatch.context() as m:
        m.setattr(tune, "ipopt_round", never)
        m.setattr(tune, "_direct_search", never)
        _refused(["tune", "--design-points", "100000"], capsys, "--design-points")
    axis = resolve(default_config()).axes[0].with_(controller_substeps=2)
    G_imp, _, _ = maps.sample_maps([axis])
    assert G_imp.shape[0] == 1  # a substep count within the bound builds (M = 2 here)


def test_a_long_horizon_is_blamed_for_a_long_duty_map(tmp_path, capsys, monkeypatch):
    """duty-map with [cost] horizon = 10⁶ s (10⁹ samples over the default's 161 × 21
    cells, hours): it blamed duty_map.desired_stiffness.points; now cost.horizon, before any
    stage-1 solve. A grid too large in itself still blames the points."""
    import hiac_design.stage2.duty_map as dm

    def never(*a, **k):
        raise AssertionError("the work started")

    long = tmp_path / "long.toml"
    long.write_text("[cost]\nhorizon = 1.0e6\n")
    wide = tmp_path / "wide.toml"
    wide.write_text("[duty_map]\ndesired_stiffness = { start = 10.0, stop = 170.0, "
                    "points = 100000000 }\n")
    with monkeypatch.context() as m:
        m.setattr(dm, "lqr_axes", never)
        err = _refused(["duty-map", str(long)], capsys, "cost.horizon")
        assert "points" not in err
        _refused(["duty-map", str(wide)], capsys, "duty_map.desired_stiffness.points")


@pytest.mark.parametrize(("argv", "name", "why"), [
    (["--candidates", "100000000"], "--candidates", "at most 16384"),
    (["--candidates", "0"], "--candidates", ">= 1"),
    (["--seed", "-1"], "--seed", ">= 0")])
def test_a_design_of_unbounded_size_is_refused_before_it_starts(argv, name, why, tmp_path,
                                                                capsys, monkeypatch):
    """design --candidates 10⁸ ran on past 60 s (the key was bounded, the flag was not);
    --candidates 0 was taken as the default 64. Each refused by its flag before any
    candidate is judged."""
    import hiac_design.gain_design as gd

    def never(*a, **k):
        raise AssertionError("the work started")

    monkeypatch.setattr(gd, "judge", never)
    err = _refused(["design", *argv, "-o", str(tmp_path / "d")], capsys, name)
    assert why in err and not (tmp_path / "d").exists()


def test_a_deprecation_warning_points_at_the_callers_line():
    """simulate_loop(coulomb=...) warns at the line that called it (so the default filters,
    which show a DeprecationWarning attributed to __main__ or a test, show it), not inside the
    library."""
    import warnings

    from hiac_design import default_config, resolve, simulate_loop

    axis = resolve(default_config()).axes[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        simulate_loop(axis, 0.5, horizon=0.01, coulomb=0.0)
    dep = [w for w in caught if issubclass(w.category, DeprecationWarning)]
    assert dep and dep[0].filename == __file__, [(w.filename, str(w.message)) for w in dep]
    assert "coulomb_friction" in str(dep[0].message)


def test_an_n_dof_target_prints_no_negative_zero():
    """An off-diagonal entry computed as −0.0 prints as 0 (the target line of an n-DOF
    design read "-0."), and the entries that are not zero keep their sign and digits."""
    import numpy as np

    from hiac_design.cli.common import _fmt

    text = _fmt(np.array([[1.5, -0.0], [-0.0, -2.25]]))
    assert "-0." not in text and "-2.25" in text and "1.5" in text
