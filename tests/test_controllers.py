"""Exports for the controllers people run (docs/controllers.md).

Independent references: ros2_controllers' admittance_controller as its source computes its
damping (``admittance_rule_impl.hpp``: D = ζ · 2 · √(M K)) and as its parameter definitions
declare its parameters (``admittance_controller_parameters.yaml``, parsed here by a checker
written in this file, not the toolbox's), ros2_controllers' own ``test/test_params.yaml`` as a
user's base file, the LQR target (27) computed separately, the Cartesian impedance rule
D = 2√K on an inertia m, franka_ros's ``compliance_param.cfg`` bounds, and the
sample-by-sample loop's period map for the α = 1 loop.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from hiac_design import ParameterError, load_config, lqr_target, resolve
from hiac_design.config import config_from_dict
from hiac_design.signoff.controllers import controller_context, export_file, export_files
from hiac_design.signoff.export import gains
from hiac_design.stage2.implementation import loop_period_map

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "tests" / "data" / "ros2_test_params.yaml"  # ros2_controllers' own test file
BASE_NODE = "test_admittance_controller"

# admittance_controller_parameters.yaml (ros2_controllers): the admittance vectors' validation
SCHEMA = {"mass": {"size": 6, "bounds": (0.0001, 1000000.0)},
          "damping_ratio": {"size": 6, "bounds": None},
          "stiffness": {"size": 6, "bounds": (0.0, 100000000.0)},
          "selected_axes": {"size": 6, "bounds": None}}


def _unsigned(design) -> dict:
    return {**gains(design), "verdict": None, "signed_off": False}


def _config(**sections):
    base = load_config(EXAMPLES / "optimal.toml").to_dict()
    for name, values in sections.items():
        base[name] = {**base.get(name, {}), **values}
    return config_from_dict(base)


@pytest.fixture(scope="module")
def optimal():
    cfg = load_config(EXAMPLES / "optimal.toml")
    design = resolve(cfg)
    return cfg, design, controller_context(design)


def _check_ros2_file(text: str) -> dict:
    """A ROS 2 parameter file: node → ros__parameters → parameters whose leaves are scalars
    or flat lists of one type."""
    doc = yaml.safe_load(text)
    for node, body in doc.items():
        assert set(body) == {"ros__parameters"}, node

        def leaves(d):
            for v in d.values():
                if isinstance(v, dict):
                    yield from leaves(v)
                else:
                    yield v

        for v in leaves(body["ros__parameters"]):
            if isinstance(v, list):
                assert len({type(x) for x in v}) <= 1 and not any(
                    isinstance(x, list | dict) for x in v)
            else:
                assert isinstance(v, bool | int | float | str)
    return doc


def test_the_admittance_file_carries_the_target_as_the_controller_reads_it(optimal):
    """mass = H_d, stiffness = K_d, and the damping the controller computes from the ratio,
    D = ζ · 2 · √(M K), is C_d, to 1e-12 on the selected axis (z: no [robot]); every vector
    is within the controller's own bounds; joint damping 0 (the HIAC loop has none); no
    filter where none is set. Without a robot the file is the user's (--base)."""
    cfg, design, ctx = optimal
    t = lqr_target(cfg.environment, cfg.adaptation).target  # the LQR target (27), again
    H, C, K = (float(np.asarray(v).reshape(-1)[0])
               for v in (t.inertia, t.damping, t.stiffness))
    text = export_file("ros2-admittance", _unsigned(design), ctx, base=str(BASE),
                       node_name=BASE_NODE)
    doc = _check_ros2_file(text)
    p = doc[BASE_NODE]["ros__parameters"]
    adm = p["admittance"]
    for key, rule in SCHEMA.items():
        assert len(adm[key]) == rule["size"]
        if rule["bounds"]:
            lo, hi = rule["bounds"]
            assert all(lo <= v <= hi for v in adm[key])
    M, S, zeta = adm["mass"][2], adm["stiffness"][2], adm["damping_ratio"][2]
    assert adm["selected_axes"][2] is True
    assert abs(M - H) <= 1e-12 * H and abs(S - K) <= 1e-12 * K
    assert abs(zeta - C / (2 * math.sqrt(H * K))) <= 1e-12
    assert abs(zeta * 2 * math.sqrt(M * S) - C) <= 1e-12 * C  # as the controller computes D
    assert adm["joint_damping"] == 0.0
    assert p["ft_sensor"]["filter_coefficient"] == 1.0
    assert "NOT signed off" in text.splitlines()[1] and "HIAC loop" in text.splitlines()[1]
    # without a robot and a base, no complete file: refused naming what it lacks
    with pytest.raises(ParameterError, match="sensor_frame"):
        export_file("ros2-admittance", _unsigned(design), ctx)


def test_a_zero_stiffness_is_refused_with_the_reason():
    zero = resolve(_config(target={"inertia": 1.0, "damping": 4.0, "stiffness": 0.0,
                                   "reference_stiffness": 0.0}))
    with pytest.raises(ParameterError, match=r"target\.stiffness.*2 ζ √\(M K\)"):
        export_file("ros2-admittance", _unsigned(zero), controller_context(zero))
    # beside a report: the file is not written, and the reason is recorded
    out = export_files(_unsigned(zero), controller_context(zero))
    assert out["ros2-admittance"][1] is None and "K_d = 0" in out["ros2-admittance"][2]
    assert out["hiac"][1] is not None and out["cartesian-impedance"][1] is None  # 0 < 10 N/m


def test_the_cli_refuses_a_zero_stiffness_before_the_work(tmp_path, capsys):
    from hiac_design.cli import main

    p = tmp_path / "zero.toml"
    p.write_text("[target]\ninertia = 1.0\ndamping = 4.0\nstiffness = 0.0\n"
                 "reference_stiffness = 0.0\n")
    out = tmp_path / "adm.yaml"
    assert main(["export", str(p), "--to", "ros2-admittance", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "target.stiffness" in err and not out.exists()


def test_the_alpha_one_loop_is_judged_by_its_own_period_map():
    """The admittance file's stability is the α = 1 loop's over the stiffness range: its
    worst ρ equals the loop-built period map's at that stiffness (1e-9), and the worst of
    the grid is no better than the range's ends."""
    design = resolve(load_config(EXAMPLES / "ros2_admittance.toml"))
    ctx = controller_context(design)
    a1 = ctx["alpha_one"]
    ax = design.axes[0]

    def rho(k):
        return float(np.max(np.abs(np.linalg.eigvals(loop_period_map(ax.with_(Gm=k), 1.0)))))

    assert abs(a1["max_spectral_radius"] - rho(a1["worst_stiffness"])) <= 1e-9
    lo, hi = design.stiffness_range
    assert a1["max_spectral_radius"] >= max(rho(lo), rho(hi)) - 1e-12
    assert a1["verdict"] == ("pass" if a1["max_spectral_radius"] < 1 - 1e-8 else "fail")
    assert a1["verdict"] == "pass" and ctx["force_filter"] == 0.05


def test_the_admittance_file_is_signed_only_for_the_controllers_own_rule():
    """Signed off when the sign-off passed judging [controller] kind = "ros2-admittance";
    the HIAC α = 1 loop (K on x_d, −F̂ in the joint loop) is another loop: not signed."""
    design = resolve(load_config(EXAMPLES / "ros2_admittance.toml"))
    ctx = controller_context(design)
    passed = {**gains(design), "verdict": {"stability": "pass", "performance": "pass"},
              "signed_off": True}
    text = export_file("ros2-admittance", passed, ctx, base=str(BASE), node_name=BASE_NODE)
    assert "signed off: the sign-off judged this controller's rule" in text
    doc = yaml.safe_load(text)[BASE_NODE]["ros__parameters"]
    # the controller's default joint damping (5) is what was signed: not added to the file
    assert "joint_damping" not in doc["admittance"] and doc["kinematics"]["alpha"] == 0.01
    assert doc["ft_sensor"]["filter_coefficient"] == 0.05
    hiac = {**passed, "conventions": {k: v for k, v in passed["conventions"].items()
                                      if k != "controller"}}
    text = export_file("ros2-admittance", hiac, ctx, base=str(BASE), node_name=BASE_NODE)
    assert "NOT signed off: the sign-off judged the HIAC loop" in text


def _definitions_checker(release: str):
    """The controller's parameter definitions, parsed here (generate_parameter_library's
    rules as its documentation states them: a parameter without default_value is required;
    the YAML value's type must be the declared one; fixed_size<>, element_bounds<>,
    gt_eq)."""
    defs = yaml.safe_load((ROOT / "hiac_design" / "data" / "ros2_controllers" / release /
                           "admittance_controller_parameters.yaml").read_text())

    def leaves(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict) and "type" in v:
                yield prefix + k, v
            elif isinstance(v, dict):
                yield from leaves(v, prefix + k + ".")

    spec = dict(leaves(defs["admittance_controller"]))
    types = {"double": float, "bool": bool, "string": str}

    def failures(params: dict) -> list[str]:
        flat = dict(leaves_of(params))
        out = []
        for name, d in spec.items():
            if name not in flat:
                if "default_value" not in d:
                    out.append(f"{name} missing")
                continue
            v, t = flat[name], d["type"]
            base_t = types[t.replace("_array", "")]
            vals = v if t.endswith("_array") else [v]
            if (t.endswith("_array") and not isinstance(v, list)) or not all(
                    type(x) is base_t for x in vals):
                out.append(f"{name} type")
                continue
            val = d.get("validation") or {}
            if "fixed_size<>" in val and len(vals) != val["fixed_size<>"]:
                out.append(f"{name} size")
            if "element_bounds<>" in val:
                lo, hi = val["element_bounds<>"]
                if not all(lo <= x <= hi for x in vals):
                    out.append(f"{name} bounds")
            if "gt_eq" in val and not all(x >= val["gt_eq"][0] for x in vals):
                out.append(f"{name} gt_eq")
        return out

    def leaves_of(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from leaves_of(v, prefix + k + ".")
            else:
                yield prefix + k, v

    return failures


def test_the_complete_panda_file_loads():
    """examples/panda.toml, no base file: every parameter the controller requires is set
    (0 failures against the shipped definitions, parsed here); the joints are the URDF's,
    the sensor frame [robot] sensor_frame; the unselected axes are named."""
    design = resolve(load_config(EXAMPLES / "panda.toml"))
    ctx = controller_context(design)
    text = export_file("ros2-admittance", _unsigned(design), ctx)
    doc = yaml.safe_load(text)
    p = doc["admittance_controller"]["ros__parameters"]
    assert _definitions_checker("rolling")(p) == []
    assert _definitions_checker("humble")(p) == ["robot_description missing"]
    assert p["joints"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert p["ft_sensor"]["frame"]["id"] == "panda_link8" and p["kinematics"]["tip"] == \
        "panda_hand_tcp"
    assert p["ft_sensor"]["name"] == "flange_ft_sensor"  # [robot] sensor_name, not the link
    no_name = {**ctx, "sensor_name": None}
    with pytest.raises(ParameterError, match=r"\[robot\] sensor_name"):
        export_file("ros2-admittance", _unsigned(design), no_name)
    assert p["admittance"]["selected_axes"] == [False, False, True, False, False, False]
    meta = doc["hiac_design_signoff"]["ros__parameters"]
    assert "no force enters them" in meta["unselected_axes"]
    # the measurement model the gains were signed under, an idealisation named as one
    assert meta["measurement_velocity_measurement"] == "sample"
    assert meta["measurement_idealised"] == ["velocity_measurement", "force_measurement"]
    with pytest.raises(ParameterError, match="robot_description"):  # humble needs it
        export_file("ros2-admittance", _unsigned(design), ctx, release="humble")


def test_a_base_file_changes_only_the_signed_keys():
    """ros2_controllers' test/test_params.yaml as the base: every parameter but the signed
    ones (the task axis' entries of the admittance vectors, kinematics.alpha, the filter
    coefficient) is unchanged, its comments are kept, and it still loads."""
    design = resolve(load_config(EXAMPLES / "ros2_admittance.toml"))
    ctx = controller_context(design)
    diff: list = []
    text = export_file("ros2-admittance", _unsigned(design), ctx, base=str(BASE),
                       node_name=BASE_NODE, diff=diff)
    before = yaml.safe_load(BASE.read_text())
    after = yaml.safe_load(text)
    assert before["load_admittance_controller"] == after["load_admittance_controller"]

    def flat(d, prefix=""):
        out = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(flat(v, prefix + k + "."))
            elif isinstance(v, list):
                out.update({f"{prefix}{k}[{i}]": x for i, x in enumerate(v)})
            else:
                out[prefix + k] = v
        return out

    b = flat(before[BASE_NODE]["ros__parameters"])
    a = flat(after[BASE_NODE]["ros__parameters"])
    changed = {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)}
    # joint_damping: the signed 5 is the controller's default, which the file leaves to it
    assert changed == {"admittance.mass[2]", "admittance.damping_ratio[2]",
                       "admittance.stiffness[2]", "kinematics.alpha",
                       "ft_sensor.filter_coefficient"}
    assert a["admittance.mass[2]"] == 5.0 and a["admittance.stiffness[2]"] == 200.0
    assert "# tool0 Wrench measurements are in this frame" in text  # its comments kept
    assert _definitions_checker("rolling")(after[BASE_NODE]["ros__parameters"]) == []
    assert diff[0].startswith("--- ") and sum(ln.startswith("+") for ln in
                                              diff[0].splitlines()[2:]) == len(changed) + 3


def test_the_cartesian_file_states_the_damping_ratio_its_rule_gives():
    """translational_stiffness = K_d; D = 2√K on the axis' inertia m gives ζ = 1/√m
    (m = 4 kg: 0.5), stated beside the signed C_d / (2√(H_d K_d)); never signed off."""
    design = resolve(_config(implementation={"robot_inertia": 4.0, "inertia_estimate": 3.8}))
    text = export_file("cartesian-impedance", _unsigned(design), controller_context(design))
    doc = _check_ros2_file(text)
    t = design.target
    H, C, K = (float(np.asarray(v).reshape(-1)[0]) for v in (t.inertia, t.damping, t.stiffness))
    assert doc["cartesian_impedance_example_controller"]["ros__parameters"][
        "translational_stiffness"] == pytest.approx(K, rel=1e-12)
    meta = doc["hiac_design_signoff"]["ros__parameters"]
    m = 4.0
    D = 2 * math.sqrt(K)  # the controller's rule
    assert meta["damping_ratio_controller"][0] == pytest.approx(D / (2 * math.sqrt(m * K)),
                                                                rel=1e-12)
    assert meta["damping_ratio_controller"][0] == pytest.approx(0.5, rel=1e-12)
    assert meta["damping_ratio_signed"][0] == pytest.approx(C / (2 * math.sqrt(H * K)),
                                                            rel=1e-12)
    assert meta["signed_off"] is False


@pytest.mark.parametrize(("kind", "target", "how", "says"), [
    ("cartesian-impedance", {"stiffness": 500.0}, {"target": "franka_ros"}, r"\[0, 400\]"),
    ("ros2-admittance", {"inertia": 2e6}, {"base": str(BASE), "node_name": BASE_NODE},
     "admittance.mass"),
    ("ros2-admittance", {"stiffness": 2e8}, {"base": str(BASE), "node_name": BASE_NODE},
     "admittance.stiffness"),
])
def test_values_beyond_the_controllers_bounds_are_refused(kind, target, how, says):
    full = {"inertia": 1.0, "damping": 4.0, "stiffness": 100.0, "reference_stiffness": 100.0,
            **target}
    design = resolve(_config(target=full))
    with pytest.raises(ParameterError, match=says):
        export_file(kind, _unsigned(design), controller_context(design), **how)


def test_the_franka_ros_file_is_its_example_controllers():
    """franka_ros: the node cartesian_impedance_example_controller, the stiffness where its
    dynamic_reconfigure server reads it, within compliance_param.cfg's [0, 400] N/m; the
    Panda example's K_d = 618 N/m is refused naming that bound."""
    design = resolve(_config(target={"inertia": 1.0, "damping": 20.0, "stiffness": 300.0,
                                     "reference_stiffness": 300.0}))
    text = export_file("cartesian-impedance", _unsigned(design), controller_context(design),
                       target="franka_ros")
    doc = yaml.safe_load(text)
    node = doc["cartesian_impedance_example_controller"]
    assert node["dynamic_reconfigure_compliance_param_node"]["translational_stiffness"] == 300.0
    assert set(doc) == {"cartesian_impedance_example_controller"}
    panda = resolve(load_config(EXAMPLES / "panda.toml"))
    with pytest.raises(ParameterError, match=r"\[0, 400\] N/m.*618"):
        export_file("cartesian-impedance", _unsigned(panda), controller_context(panda),
                    target="franka_ros")
    with pytest.raises(ParameterError, match="--target"):
        export_file("ros2-admittance", _unsigned(design), controller_context(design),
                    target="franka_ros")


def test_the_cli_refuses_the_panda_stiffness_for_franka_ros(tmp_path, capsys):
    """export examples/panda.toml --to cartesian-impedance --target franka_ros: exit 2 before
    the sign-off, naming the [0, 400] N/m bound; nothing written."""
    from hiac_design.cli import main

    out = tmp_path / "cart.yaml"
    assert main(["export", str(EXAMPLES / "panda.toml"), "--to", "cartesian-impedance",
                 "--target", "franka_ros", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "[0, 400] N/m" in err and "cartesian_impedance_example_controller" in err
    assert not out.exists()


def test_the_hiac_file_says_what_every_gain_is(optimal):
    cfg, design, ctx = optimal
    doc = _check_ros2_file(export_file("hiac", _unsigned(design), ctx, node_name="arm_hiac"))
    p = doc["arm_hiac"]["ros__parameters"]
    assert p["units"]["stiffness"] == "N/m" and p["units"]["Lv"] == "1/s"
    assert p["axes"] == ["z"] and p["conventions"]["force_filter"] == 1.0
    assert p["signed_off"] is False
    assert p["config_sha256"] == cfg.digest()


def test_export_writes_the_file_and_says_whether_it_is_signed(tmp_path, capsys):
    from hiac_design.cli import main

    out = tmp_path / "adm.yaml"
    code = main(["export", str(EXAMPLES / "optimal.toml"), "--to", "ros2-admittance",
                 "-o", str(out), "--base", str(BASE), "--ros-node", BASE_NODE, "--json"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 1 and payload["signed_off"] is False  # the HIAC loop is not this rule
    assert payload["verdict"]["stability"] == "pass" and payload["file"] == str(out)
    assert payload["base"] == str(BASE) and "admittance" in payload["diff"]
    assert load_config(EXAMPLES / "optimal.toml").digest() in out.read_text().splitlines()[2]
    # the flags' names; a base that is not there is refused before the work
    assert main(["export", str(EXAMPLES / "optimal.toml"), "--to", "ros2-admittance",
                 "-o", str(out), "--base", str(tmp_path / "none.yaml")]) == 2
    assert "--base" in capsys.readouterr().err
    assert not list(tmp_path.glob(".adm.yaml.tmp-*"))  # no temporary file left
    import os
    import stat

    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask  # the user's umask, not 0600


def test_a_report_has_the_three_files_beside_it(tmp_path):
    """Every sign-off report writes gains.yaml (hiac) and cartesian_impedance.yaml, and
    ros2_admittance.yaml where a complete file can be made (a URDF robot with its sensor
    frame), else the reason; report.json lists them."""
    from hiac_design.signoff import run_signoff

    rep = run_signoff(load_config(EXAMPLES / "ros2_admittance.toml"))
    files = rep.files()
    for name in ("gains.yaml", "cartesian_impedance.yaml"):
        _check_ros2_file(files[name].decode())
    from .conftest import assert_headlines_match

    # the controller does not switch: both checks of the nominal model (52) do not apply,
    # so "assessed" does not say it (nor does the stability row)
    assert_headlines_match(rep.to_json())
    assert "nominal model" not in rep.headline.split(" — ")[0]
    ex = {e["kind"]: e for e in rep.to_json()["exports"]}
    assert ex["hiac"]["written"] and ex["cartesian-impedance"]["written"]
    assert not ex["ros2-admittance"]["written"] and "sensor_frame" in ex["ros2-admittance"][
        "reason"]
    # what docs/controllers.md states about this sign-off: the rule as written
    assert rep.verdict["stability"] == "pass"
    by = {c.name: c for c in rep.checks}
    assert 1 - by["sampled implementation stability margin"].value == pytest.approx(0.9432,
                                                                                   abs=5e-5)
    assert not by["chosen α against the duty-cycle map's α*"].applicable
    assert rep.controller["alpha_one"]["verdict"] == "pass"


def test_the_assessment_section_name_is_not_a_node(tmp_path, capsys):
    """--ros-node hiac_design_signoff would overwrite the controller's section with the
    assessment's (the file would carry the metadata only): refused before any work."""
    from hiac_design.cli import main

    out = tmp_path / "g.yaml"
    assert main(["export", "--to", "hiac", "--ros-node", "hiac_design_signoff",
                 "-o", str(out)]) == 2
    assert "--ros-node" in capsys.readouterr().err and not out.exists()


def test_two_exports_to_one_file_do_not_both_say_wrote(tmp_path, capsys):
    """While one export holds its file, a second one into the same file refuses at once
    (exit 2, --output), and leaves no lock file behind when the first is done."""
    from hiac_design._outputs import report_lock
    from hiac_design.cli import main

    out = tmp_path / "g.yaml"
    with report_lock(out):
        assert main(["export", "--to", "hiac", "-o", str(out)]) == 2
        assert "another run is writing" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_the_franka_ros2_file_is_the_fr3_examples():
    """franka_ros2 (jazzy): fr3/cartesian_impedance_example_controller's parameters — its
    translational_stiffness, and arm_id from the robot's joints <arm_id>_joint1..7 (the Panda's:
    "panda"); without a URDF robot arm_id is left to the controller's default and the file
    says so; what the example does that is not modelled is stated."""
    panda = resolve(load_config(EXAMPLES / "panda.toml"))
    ctx = controller_context(panda)
    assert ctx["joints"] == [f"panda_joint{i}" for i in range(1, 8)]
    text = export_file("cartesian-impedance", _unsigned(panda), ctx, target="franka_ros2")
    params = yaml.safe_load(text)["cartesian_impedance_example_controller"]["ros__parameters"]
    assert params["arm_id"] == "panda"
    assert params["translational_stiffness"] == pytest.approx(
        float(np.asarray(panda.target.stiffness).reshape(-1)[0]), rel=1e-12)
    assert "fr3/cartesian_impedance_example_controller (jazzy)" in text
    assert "filter_params_" in text and "carry no Cartesian" not in text
    design = resolve(_config())
    text = export_file("cartesian-impedance", _unsigned(design), controller_context(design))
    params = yaml.safe_load(text)["cartesian_impedance_example_controller"]["ros__parameters"]
    assert "arm_id" not in params and "arm_id: not set" in text
    other = {**ctx, "joints": [f"joint{i}" for i in range(1, 7)]}
    text = export_file("cartesian-impedance", _unsigned(panda), other, target="franka_ros2")
    assert "arm_id: not set" in text and "the 7 joints the example drives" in text


def test_a_base_file_naming_a_frame_the_robot_lacks_is_refused(tmp_path):
    """--base on a URDF robot: a frame key the controller looks up at every update
    (ft_sensor.frame.id, kinematics.tip, control.frame.id, …) that the robot's model does not
    have is refused naming the key and the frame; the Panda's own complete file, given back as
    the base, is accepted (every frame it names is the model's)."""
    panda = resolve(load_config(EXAMPLES / "panda.toml"))
    ctx = controller_context(panda)
    assert "panda_link8" in ctx["frames"] and "ati_sensor_link" not in ctx["frames"]
    node = "admittance_controller"
    full = export_file("ros2-admittance", _unsigned(panda), ctx)
    good = tmp_path / "good.yaml"
    good.write_text(full.split("hiac_design_signoff:")[0])
    assert export_file("ros2-admittance", _unsigned(panda), ctx, base=str(good),
                       node_name=node).count("panda_link8") >= 1
    for key in ("ft_sensor.frame.id", "kinematics.tip", "control.frame.id"):
        doc = yaml.safe_load(good.read_text())
        where = doc[node]["ros__parameters"]
        *path, last = key.split(".")
        for p in path:
            where = where[p]
        where[last] = "ati_sensor_link"
        bad = tmp_path / f"bad_{key}.yaml"
        bad.write_text(yaml.safe_dump(doc, sort_keys=False))
        with pytest.raises(ParameterError, match=rf"{re.escape(key)} = 'ati_sensor_link' is "
                                                  r"not a frame of the robot's model"):
            export_file("ros2-admittance", _unsigned(panda), ctx, base=str(bad),
                        node_name=node)


def test_a_base_files_control_frame_takes_the_gains_on_its_own_axis(tmp_path):
    """admittance_controller's M, D, K and selected_axes are diagonal in the control frame
    (it rotates them by rot_base_control). A base file whose control.frame.id is panda_link6
    gets the task axis' gains on link6's axis along base z at the start pose — found here with
    Pinocchio directly from the URDF — not on index 2; the diagonal gains stay on the task
    axis for the base frame; a control frame with no axis along the task axis is refused."""
    import pinocchio as pin

    from hiac_design.robots.urdf import packaged_urdf

    panda = resolve(load_config(EXAMPLES / "panda.toml"))
    ctx = controller_context(panda)
    node = "admittance_controller"
    good = tmp_path / "good.yaml"
    good.write_text(export_file("ros2-admittance", _unsigned(panda), ctx).split(
        "hiac_design_signoff:")[0])
    model = pin.buildModelFromUrdf(str(packaged_urdf("panda")))
    data = model.createData()
    q = np.zeros(model.nq)
    q[:7] = panda.robot.q0
    pin.framesForwardKinematics(model, data, q)
    R = data.oMf[model.getFrameId("panda_link0")].rotation.T @ data.oMf[
        model.getFrameId("panda_link6")].rotation
    j = int(np.argmax(np.abs(R[2])))  # link6's axis along base z
    assert abs(R[2, j]) > 1 - 1e-9 and j != 2

    doc = yaml.safe_load(good.read_text())
    p = doc[node]["ros__parameters"]
    p["control"]["frame"]["id"] = "panda_link6"
    p["admittance"]["stiffness"] = [11.0, 12.0, 13.0, 14.0, 15.0, 16.0]  # the user's own
    p["admittance"]["selected_axes"] = [False] * 6
    base = tmp_path / "link6.yaml"
    base.write_text(yaml.safe_dump(doc, sort_keys=False))
    text = export_file("ros2-admittance", _unsigned(panda), ctx, base=str(base), node_name=node)
    out = yaml.safe_load(text)[node]["ros__parameters"]["admittance"]
    K = float(np.asarray(panda.target.stiffness).reshape(-1)[0])
    assert out["stiffness"][j] == pytest.approx(K, rel=1e-12)
    assert [out["stiffness"][i] for i in range(6) if i != j] == [
        11.0 + i for i in range(6) if i != j]  # the other axes as the user's base has them
    assert out["selected_axes"] == [i == j for i in range(6)]
    assert out["mass"][j] == pytest.approx(float(np.asarray(panda.target.inertia
                                                            ).reshape(-1)[0]), rel=1e-12)
    assert f"z (base) is {'xyz'[j]} of panda_link6" in text
    # a control frame with no axis along base z at the start pose: refused
    tilted = next(f for f, Rf in ctx["frame_rotations"].items()
                  if np.max(np.abs((np.asarray(ctx["frame_rotations"]["panda_link0"]).T
                                    @ np.asarray(Rf))[2])) < 1 - 1e-6)
    doc[node]["ros__parameters"]["control"]["frame"]["id"] = tilted
    base.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(ParameterError, match=r"has no axis along the task axis z at the start "
                       r"pose: its nearest, ., is [0-9.]+° off it"):
        export_file("ros2-admittance", _unsigned(panda), ctx, base=str(base), node_name=node)


def test_a_control_frame_is_read_at_every_pose_of_the_task(tmp_path):
    """The controller rotates its gains by the control frame's rotation at every update, so
    the frame must stay along the task axis over the task's poses, not only at the start. The
    Panda's sign-off poses (the start and 4 along z): the context's rotations of the frames
    that turn there are Pinocchio's at each pose's q, and panda_link6 (which turns there, about
    base z) is accepted at all of them. At a pose with joint 6 turned by 5° — the flange's z tilts
    about joint 6's axis, which is perpendicular to it — a base whose control frame is
    panda_link8 (along z at the start) is refused, naming the frame, the pose and 5°."""
    import pinocchio as pin

    from hiac_design.robots.urdf import packaged_urdf

    panda = resolve(load_config(EXAMPLES / "panda.toml"))
    ctx = controller_context(panda)
    model = pin.buildModelFromUrdf(str(packaged_urdf("panda")))
    data = model.createData()

    def rotation(q7, frame):
        q = np.zeros(model.nq)
        q[:7] = q7
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[model.getFrameId(frame)].rotation

    poses = ctx["pose_rotations"]
    assert len(poses) == len(panda.robot_poses.poses) - 1 == 4
    for p in poses:
        assert {"panda_link2", "panda_link6"} <= set(p["rotations"])
        for f, R in p["rotations"].items():
            np.testing.assert_allclose(R, rotation(p["q"], f), rtol=0, atol=1e-12)
    node = "admittance_controller"
    doc = yaml.safe_load(export_file("ros2-admittance", _unsigned(panda), ctx).split(
        "hiac_design_signoff:")[0])
    doc[node]["ros__parameters"]["control"]["frame"]["id"] = "panda_link6"
    base = tmp_path / "link6.yaml"
    base.write_text(yaml.safe_dump(doc, sort_keys=False))
    text = export_file("ros2-admittance", _unsigned(panda), ctx, base=str(base), node_name=node)
    assert "at the 4 other poses of the task too" in text

    q = np.array(panda.robot.q0, dtype=float)
    q[5] += np.radians(5.0)
    R8 = rotation(q, "panda_link8")
    assert abs(R8[2, 2]) < 1 - 1e-6  # the flange's z tilted off base z
    tilted = {**ctx, "pose_rotations": [{"position": [0.4, 0.0, 0.1], "q": q.tolist(),
                                         "rotations": {"panda_link8": R8.tolist()}}]}
    doc[node]["ros__parameters"]["control"]["frame"]["id"] = "panda_link8"
    base.write_text(yaml.safe_dump(doc, sort_keys=False))
    assert "z (base) is z of panda_link8" in export_file(
        "ros2-admittance", _unsigned(panda), ctx, base=str(base), node_name=node)
    with pytest.raises(ParameterError, match=r"'panda_link8' turns away from the task axis z "
                       r"over the task's poses: at the pose \[0.4, 0.0, 0.1\] m its z axis .* "
                       r"is 5° off it"):
        export_file("ros2-admittance", _unsigned(panda), tilted, base=str(base),
                    node_name=node)


def _pinocchio_load_below_link8():
    """The mass and CoG (in panda_link8) below the Panda's flange from Pinocchio: its URDF
    with the hand's fixed joint made a revolute one (at zero), so the hand and the fingers
    are a subtree of their own, composed by the library (an independent reference for
    :func:`hiac_design.robots.payload.load_below`)."""
    import pinocchio as pin

    from hiac_design.robots.urdf import packaged_urdf

    text = packaged_urdf("panda").read_text()
    joint = text.index('<joint name="panda_hand_joint" type="fixed">')
    text = (text[:joint] + '<joint name="panda_hand_joint" type="revolute"><axis xyz="0 0 1"/>'
            '<limit effort="1" lower="-1" upper="1" velocity="1"/>'
            + text[joint + len('<joint name="panda_hand_joint" type="fixed">'):])
    model = pin.buildModelFromXML(text)
    data = model.createData()
    q = pin.neutral(model)
    pin.centerOfMass(model, data, q, True)  # every subtree's CoM, in its joint's frame
    pin.computeSubtreeMasses(model, data)
    j = model.getJointId("panda_hand_joint")
    pin.framesForwardKinematics(model, data, q)
    flange = data.oMf[model.getFrameId("panda_link8")]
    return (float(data.mass[j]), flange.actInv(data.oMi[j].act(data.com[j])),
            -model.gravity.linear[2])


def test_the_gravity_compensation_is_the_controllers_with_the_urdfs_load(tmp_path):
    """ros2_controllers' process_wrench_measurements takes the weight below the sensor off
    as configured (gravity_compensation.CoG.force along fixed_world_frame's z). The complete
    Panda file carries the weight and CoG of the URDF's links below panda_link8 (the hand and
    fingers: checked against Pinocchio's own subtree mass and CoM, 1e-12); a base file with
    them set is accepted, and the wrench the controller processes from the sensor's reading
    of that load is zero (its code applied here); one with CoG.force = 0 (its default) is
    refused, naming the weight and the offset out of contact it would hold."""
    from hiac_design.robots.payload import load_below
    from hiac_design.robots.urdf import packaged_urdf
    from hiac_design.signoff.ros2_export import weight_left

    mass, cog, g = _pinocchio_load_below_link8()
    load = load_below(packaged_urdf("panda"), "panda_link8")
    assert load.mass == pytest.approx(mass, abs=1e-12)
    np.testing.assert_allclose(load.cog, cog, atol=1e-12)
    assert abs(g - 9.81) < 1e-12 and load.weight == pytest.approx(mass * g, abs=1e-12)
    panda = resolve(load_config(EXAMPLES / "panda.toml"))
    ctx = controller_context(panda)
    node = "admittance_controller"
    full = export_file("ros2-admittance", _unsigned(panda), ctx)
    gc = yaml.safe_load(full)[node]["ros__parameters"]["gravity_compensation"]
    assert gc["frame"]["id"] == "panda_link8"
    assert gc["CoG"]["force"] == pytest.approx(mass * g, abs=1e-12)
    np.testing.assert_allclose(gc["CoG"]["pos"], cog, atol=1e-12)
    assert f"weigh {mass * g:.6g} N" in full  # Pinocchio's mass, the sensor's reading of it
    # the controller's processing of the sensor's reading of the load, as written in C++:
    # the reading rotated into the world frame, then end_effector_weight_ = (0, 0, -CoG.force)
    # subtracted, leaves nothing
    R_ws = np.asarray(ctx["frame_rotations"]["panda_link8"])
    reading = R_ws.T @ np.array([0.0, 0.0, -mass * g])  # the load's weight, sensor axes
    world = R_ws @ reading - np.array([0.0, 0.0, -gc["CoG"]["force"]])
    np.testing.assert_allclose(world, 0.0, atol=1e-12)
    present = {"gravity_compensation.CoG.force": gc["CoG"]["force"],
               "fixed_world_frame.frame.id": "panda_link0", "kinematics.base": "panda_link0"}
    np.testing.assert_allclose(weight_left(present, load.to_dict(), ctx["frame_rotations"]),
                               world, atol=1e-12)
    good = tmp_path / "good.yaml"
    good.write_text(full.split("hiac_design_signoff:")[0])
    text = export_file("ros2-admittance", _unsigned(panda), ctx, base=str(good), node_name=node)
    assert "your file's compensation checked against it" in text
    doc = yaml.safe_load(good.read_text())
    del doc[node]["ros__parameters"]["gravity_compensation"]["CoG"]["force"]  # its default 0
    bad = tmp_path / "no_weight.yaml"
    bad.write_text(yaml.safe_dump(doc, sort_keys=False))
    K = float(np.asarray(panda.target.stiffness).reshape(-1)[0])
    with pytest.raises(ParameterError, match=re.escape(
            f"CoG.force = 0 N leaves {-mass * g:+.4g} N of the load below panda_link8 in the "
            "measured force along z")) as info:
        export_file("ros2-admittance", _unsigned(panda), ctx, base=str(bad), node_name=node)
    assert f"{mass * g / K * 1e3:.3g} mm off its reference" in str(info.value)
    assert info.value.parameter == "--base"


def test_the_cartesian_file_states_the_robots_own_inertia():
    """On a robot the Cartesian file's damping ratio 1/√m uses the robot's apparent mass along
    the task axis at the start pose — 1/(eᵀ J H⁻¹ Jᵀ e), computed here from the arm's mass
    matrix and Jacobian — not the [implementation] default of 1 kg, and says so."""
    design = resolve(load_config(EXAMPLES / "two_link_bag.toml"))
    robot = design.robot
    H = np.asarray(robot.robot.inertia(robot.q0))
    J = np.asarray(robot.robot.jacobian(robot.q0))
    m = 1.0 / float((J @ np.linalg.solve(H, J.T))[0, 0])  # along X (the arm's task axis 0)
    ctx = controller_context(design)
    assert ctx["robot_inertia"][0] == pytest.approx(m, rel=1e-12) and abs(m - 1.0) > 0.1
    text = export_file("cartesian-impedance", _unsigned(design), ctx)
    assert f"m = {m:.4g} kg, the two-link arm's apparent mass along X at the start pose" in text
    meta = yaml.safe_load(text)["hiac_design_signoff"]["ros__parameters"]
    assert meta["damping_ratio_controller"][0] == pytest.approx(1 / math.sqrt(m), rel=1e-12)
