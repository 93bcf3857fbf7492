"""Exports for the controllers people run (docs/controllers.md).

Independent references: ros2_controllers' admittance_controller as its source computes its
damping (``admittance_rule_impl.hpp``: D = ζ · 2 · √(M K)) and as its parameter schema bounds
its values (``admittance_controller_parameters.yaml``, both written out below), the LQR target
(27) computed separately, the Cartesian impedance rule D = 2√K on an inertia m, and the
sample-by-sample loop's period map for the α = 1 loop.
"""

from __future__ import annotations

import json
import math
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
    is within the controller's own bounds; joint damping 0; no filter where none is set."""
    cfg, design, ctx = optimal
    t = lqr_target(cfg.environment, cfg.adaptation).target  # the LQR target (27), again
    H, C, K = (float(np.asarray(v).reshape(-1)[0])
               for v in (t.inertia, t.damping, t.stiffness))
    doc = _check_ros2_file(export_file("ros2-admittance", _unsigned(design), ctx))
    p = doc["admittance_controller"]["ros__parameters"]
    adm = p["admittance"]
    for key, rule in SCHEMA.items():
        assert len(adm[key]) == rule["size"]
        if rule["bounds"]:
            lo, hi = rule["bounds"]
            assert all(lo <= v <= hi for v in adm[key])
    assert adm["selected_axes"] == [False, False, True, False, False, False]
    M, S, zeta = adm["mass"][2], adm["stiffness"][2], adm["damping_ratio"][2]
    assert abs(M - H) <= 1e-12 * H and abs(S - K) <= 1e-12 * K
    assert abs(zeta - C / (2 * math.sqrt(H * K))) <= 1e-12
    assert abs(zeta * 2 * math.sqrt(M * S) - C) <= 1e-12 * C  # as the controller computes D
    assert adm["joint_damping"] == 0.0
    assert p["ft_sensor"]["filter_coefficient"] == 1.0
    meta = doc["hiac_design_signoff"]["ros__parameters"]
    assert meta["signed_off"] is False and "alpha = 1" in meta["loop"]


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


def test_the_admittance_file_is_signed_only_for_alpha_one():
    design = resolve(load_config(EXAMPLES / "ros2_admittance.toml"))
    ctx = controller_context(design)
    passed = {**gains(design), "verdict": {"stability": "pass", "performance": "pass"},
              "signed_off": True}
    doc = yaml.safe_load(export_file("ros2-admittance", passed, ctx))
    assert doc["hiac_design_signoff"]["ros__parameters"]["signed_off"] is True
    other = {**passed, "duty_cycle": 0.4}
    text = export_file("ros2-admittance", other, ctx)
    assert yaml.safe_load(text)["hiac_design_signoff"]["ros__parameters"]["signed_off"] is False
    assert "NOT signed off: the sign-off assessed alpha = 0.4" in text
    assert doc["admittance_controller"]["ros__parameters"]["ft_sensor"][
        "filter_coefficient"] == 0.05


def test_the_cartesian_file_states_the_damping_ratio_its_rule_gives():
    """translational_stiffness = K_d; D = 2√K on the axis' inertia m gives ζ = 1/√m
    (m = 4 kg: 0.5), stated beside the signed C_d / (2√(H_d K_d)); never signed off."""
    design = resolve(_config(implementation={"robot_inertia": 4.0, "inertia_estimate": 3.8}))
    text = export_file("cartesian-impedance", _unsigned(design), controller_context(design))
    doc = _check_ros2_file(text)
    t = design.target
    H, C, K = (float(np.asarray(v).reshape(-1)[0]) for v in (t.inertia, t.damping, t.stiffness))
    assert doc["cartesian_impedance_controller"]["ros__parameters"][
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


@pytest.mark.parametrize(("kind", "target", "says"), [
    ("cartesian-impedance", {"stiffness": 5000.0}, "10, 3000"),
    ("cartesian-impedance", {"stiffness": 5.0}, "10, 3000"),
    ("ros2-admittance", {"inertia": 2e6}, "admittance.mass"),
    ("ros2-admittance", {"stiffness": 2e8}, "admittance.stiffness"),
])
def test_values_beyond_the_controllers_bounds_are_refused(kind, target, says):
    full = {"inertia": 1.0, "damping": 4.0, "stiffness": 100.0, "reference_stiffness": 100.0,
            **target}
    design = resolve(_config(target=full))
    with pytest.raises(ParameterError, match=says):
        export_file(kind, _unsigned(design), controller_context(design))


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
                 "-o", str(out), "--json"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 1 and payload["signed_off"] is False  # α = 0.4 is not this loop's α = 1
    assert payload["verdict"]["stability"] == "pass" and payload["file"] == str(out)
    doc = yaml.safe_load(out.read_text())
    assert doc["hiac_design_signoff"]["ros__parameters"]["config_sha256"] == \
        load_config(EXAMPLES / "optimal.toml").digest()
    assert not list(tmp_path.glob(".adm.yaml.tmp-*"))  # no temporary file left


def test_a_report_has_the_three_files_beside_it(tmp_path):
    """Every sign-off report writes gains.yaml (hiac), ros2_admittance.yaml and
    cartesian_impedance.yaml, each a ROS 2 parameter file, and lists them in report.json."""
    from hiac_design.signoff import run_signoff

    rep = run_signoff(load_config(EXAMPLES / "ros2_admittance.toml"))
    files = rep.files()
    for name in ("gains.yaml", "ros2_admittance.yaml", "cartesian_impedance.yaml"):
        _check_ros2_file(files[name].decode())
    ex = {e["kind"]: e for e in rep.to_json()["exports"]}
    assert all(e["written"] for e in ex.values())
    assert ex["ros2-admittance"]["file"] == "ros2_admittance.yaml"
    # what docs/controllers.md states about this sign-off
    assert rep.verdict == {"stability": "pass", "performance": "fail"}
    by = {c.name: c for c in rep.checks}
    assert 1 - by["sampled implementation stability margin"].value == pytest.approx(0.931,
                                                                                  abs=5e-4)
    alpha = by["chosen α against the duty-cycle map's α*"]
    assert not alpha.passed and "duty_cycle = 0.85" in alpha.remedy
    assert round(alpha.value + 1) == 17  # J2(α = 1) / J2(α*)
    assert rep.controller["alpha_one"]["verdict"] == "pass"
