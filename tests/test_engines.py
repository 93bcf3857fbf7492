"""The engines' registry: one module and one line make a new plant, and the configuration,
the command line and the robot loop all take it."""

from __future__ import annotations

import sys
import types

import numpy as np

from hiac_design import engines
from hiac_design.robots.native_engine import native_plant

from .conftest import robot_axis


def _toy(robot, **kw):
    """A toy engine: the native plant, counting its calls (an engine of its own module)."""
    hold, sensor = native_plant(robot, **kw)
    calls = _toy.module.calls

    def counted(q, qd, tau, env):
        calls.append(q.shape)
        return hold(q, qd, tau, env)

    return counted, sensor


def test_a_toy_plant_is_one_module_and_one_registry_line(monkeypatch):
    mod = types.ModuleType("toy_engine")
    mod.plant, mod.calls = _toy, []
    _toy.module = mod
    monkeypatch.setitem(sys.modules, "toy_engine", mod)
    monkeypatch.setitem(engines.PLANTS, "toy", "toy_engine:plant")  # the one line

    from hiac_design.cli.arguments import build_parser
    from hiac_design.config import RobotSettings
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.simulate import Runs, simulate_robot
    from hiac_design.robots.two_link import TwoLinkArm

    assert "toy" in engines.engine_names() and "toy" in engines.engine_names(both=True)
    assert RobotSettings(kind="two-link", engine="toy").engine == "toy"
    args = build_parser().parse_args(["simulate", "--robot", "two-link", "--engine", "toy"])
    assert args.engine == "toy"
    setup = RobotSetup.of(TwoLinkArm())
    axis = robot_axis(Hd=1.0, Cd=30.0, Kd=150.0, Kd_ref=150.0, Lp=1e6, Lv=500.0, Hm=0.1,
                      Cm=1.0, force_delay_samples=1,
                      reference=(np.array([[0.0]]), np.array([0.01]), np.ones(1)))
    runs = Runs([150.0], [0.5], 1.0)
    toy = simulate_robot(setup.with_(engine="toy"), axis, runs)
    native = simulate_robot(setup.with_(engine="native"), axis, runs)
    assert mod.calls and np.array_equal(toy.x, native.x) and np.array_equal(toy.J2, native.J2)


def test_an_unknown_engine_is_refused_by_name():
    import pytest

    from hiac_design.config import RobotSettings
    from hiac_design.exceptions import ParameterError

    with pytest.raises(ParameterError, match=r"robot\.engine: must be one of native, mujoco, "
                                              r"both"):
        RobotSettings(kind="two-link", engine="bullet")
    with pytest.raises(ParameterError, match="engine: must be one of native, mujoco"):
        engines.plant_of("bullet")


def test_the_docs_table_of_engines_lists_a_toy_plant(monkeypatch):
    """The engines' table of the docs is generated from the registry: a toy plant's line is
    in it (docs/architecture.md; tests/test_registries.py keeps the committed page current)."""
    from hiac_design._registry_docs import render

    monkeypatch.setitem(engines.PLANTS, "toy", "toy_engine:plant")
    page = render("<!-- registry: engines -->\n<!-- /registry -->\n")
    assert "| `toy` | `toy_engine:plant` |" in page and "| `native` |" in page


def test_a_toy_plant_gets_the_period_map_both_and_the_engine_comparison(monkeypatch, tmp_path,
                                                                        capsys):
    """The toy's one line is all it takes: the robot's period map runs on it (central
    differences through the toy's hold) and equals the native plant's (algorithmic
    differentiation) to the routes' agreement; ``engine = "both"`` runs it beside the native
    plant in ``simulate --robot`` and in the sign-off's approach check, each compared with
    the first engine; a cluster's workers are asked for its libraries."""
    import json

    from hiac_design import compute, load_config, resolve
    from hiac_design.cli import main
    from hiac_design.robots.setup import RobotSetup
    from hiac_design.robots.two_link import TwoLinkArm
    from hiac_design.signoff.robot import contact_check

    mod = types.ModuleType("toy_engine")
    mod.plant, mod.calls = _toy, []
    _toy.module = mod
    monkeypatch.setitem(sys.modules, "toy_engine", mod)
    # the registry with the native plant and the toy (MuJoCo left out: seconds, not minutes)
    monkeypatch.setattr(engines, "PLANTS", {
        "native": engines.PLANTS["native"],
        "toy": engines.Engine("toy_engine:plant", libraries=("toy_engine",))})  # the line

    axis = robot_axis(Hd=1.0, Cd=30.0, Kd=150.0, Kd_ref=150.0, Lp=1e6, Lv=500.0, Hm=0.1,
                      Cm=1.0, force_delay_samples=1)
    setup = RobotSetup.of(TwoLinkArm())
    fl_native = setup.floquet(axis, alphas=[0.5])
    mod.calls.clear()
    fl_toy = setup.with_(engine="toy").floquet(axis, alphas=[0.5])
    assert mod.calls  # the toy's hold ran the period map
    assert fl_native.route.startswith("ad") and fl_toy.route.startswith("fd")
    assert abs(fl_toy.spectral_radius[0] - fl_native.spectral_radius[0]) < 1e-6

    cfg = tmp_path / "both.toml"
    cfg.write_text('[robot]\nkind = "two-link"\nengine = "both"\n\n[switching]\n'
                   'duty_cycle = 0.5\n')
    mod.calls.clear()
    assert main(["simulate", str(cfg), "--robot", "two-link", "--json", "--quiet"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert set(payload["engines"]) >= {"native", "toy"} and payload["engines"]["agree"]
    assert payload["engines"]["toy"]["J2"] == payload["engines"]["native"]["J2"]
    assert mod.calls

    design = resolve(load_config(cfg))
    check = contact_check(design, [])
    assert "native: onset" in check.detail and "toy: onset" in check.detail
    assert "engines disagree" not in check.detail
    assert "toy_engine" in compute._worker_libraries()
