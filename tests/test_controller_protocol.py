"""The controllers' protocol: a controller kind is one module with one class and one
registration line, and nothing outside the registry branches on a kind's name.

A toy controller — the impedance law (30) with no desired trajectory of its own, the HIAC
loop at α = 0 written another way — runs through ``cost``, ``region --model
implementation``, ``signoff``, ``simulate --robot two-link`` and ``export`` by its one line;
its numbers are checked against the HIAC controller's at α = 0 (the same loop), computed by
the HIAC code."""

from __future__ import annotations

import ast
import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from hiac_design import controllers
from hiac_design.controllers import Controller, register, unregister
from hiac_design.controllers._base import Export, ReferenceTask

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hiac_design"


# --- the toy: one module (this one's classes), one line (register) ----------------------------
class _ToyTask(ReferenceTask):
    """The toy's task controller on a robot: v = H_d⁻¹(F̂ − C_d ẋ − K_d x + K'_d x0); the
    ideal trajectory it is judged against and its state are the base class's."""

    def command(self, k, s, pos, xdot, F_hat):
        x0 = self.spec.x0(k, s)
        return (F_hat - self.cd * xdot - self.kd * pos + self.kdr * x0) / self.hd


class ToyImpedance(Controller):
    """Impedance control (30) and nothing else: no desired trajectory (x_d, ẋ_d stay 0)."""

    kind = "toy-impedance"
    summary = "a toy: impedance (30), no desired trajectory"
    fixed_alpha = 0.0
    plants = ("zoh", "semi-implicit-euler")
    export = Export("toy_impedance_export:toy_file", "toy_impedance.yaml", "toy_impedance",
                    signs="toy-impedance", summary="a toy's file")

    def command(self, g, ref, t, h, x, xm, xd, xd_dot, F_hat, impedance):
        v = (F_hat - g["Cd"] * xm - g["Kd"] * x + g["Kd_ref"] * ref.x0(t)) / g["Hd"]
        return g["mhat"] * v - F_hat, None

    def advance(self, g, ref, t, h, xd, xd_dot, memo):
        zero = ref.zero()
        return zero, zero

    def task_controller(self, spec):
        return _ToyTask(spec)


def _toy_file(signed, ctx, *, node_name):
    k = signed["stiffness"]
    k = k[0][0] if isinstance(k, list) else k
    return f"{node_name}:\n  ros__parameters:\n    stiffness: {float(k)!r}\n"


@pytest.fixture
def toy(monkeypatch):
    mod = types.ModuleType("toy_impedance_export")
    mod.toy_file = _toy_file
    monkeypatch.setitem(sys.modules, "toy_impedance_export", mod)
    register(ToyImpedance)  # the one line
    yield ToyImpedance
    unregister(ToyImpedance.kind)


def _config(tmp_path, kind: str, extra: str = "") -> str:
    p = tmp_path / f"{kind}.toml"
    p.write_text(f'[controller]\nkind = "{kind}"\n\n[switching]\nduty_cycle = 0.0\n{extra}')
    return str(p)


def _run(capsys, argv) -> tuple[int, dict]:
    from hiac_design.cli import main

    code = main([*argv, "--json", "--quiet"])
    return code, json.loads(capsys.readouterr().out)


def test_a_toy_controller_runs_through_every_command(toy, tmp_path, capsys):
    """cost, region --model implementation, signoff, simulate --robot two-link and export
    take the toy by its one line; each number equals the HIAC controller's at α = 0 (its
    impedance phase only: the same loop, by the HIAC code)."""
    toy_cfg, hiac_cfg = _config(tmp_path, toy.kind), _config(tmp_path, "hiac")
    code, c_toy = _run(capsys, ["cost", toy_cfg, "--alpha", "0"])
    code_h, c_hiac = _run(capsys, ["cost", hiac_cfg, "--alpha", "0"])
    assert code == code_h == 0
    assert c_toy["J2"] == pytest.approx(c_hiac["J2"], rel=1e-9)
    assert c_toy["conventions"]["controller"]["kind"] == toy.kind

    code, r_toy = _run(capsys, ["region", toy_cfg, "--model", "implementation",
                                "--alpha", "0:1:2", "--delta", "0.002:0.004:2"])
    _, r_hiac = _run(capsys, ["region", hiac_cfg, "--model", "implementation",
                              "--alpha", "0:1:2", "--delta", "0.002:0.004:2"])
    assert code == 0
    rho_toy = np.asarray(r_toy["spectral_radius"], dtype=float)
    rho_hiac = np.asarray(r_hiac["spectral_radius"], dtype=float)
    # at α = 0 the HIAC loop's x_d is a stable mode of its own; the toy has none: ρ of the
    # toy is the HIAC loop's where the plant's mode dominates, never above it
    assert np.all(rho_toy <= rho_hiac + 1e-9)

    rep_dir = tmp_path / "signoff"
    code, rep = _run(capsys, ["signoff", toy_cfg, "-o", str(rep_dir)])
    assert code in (0, 1) and rep["passed"] is (code == 0)
    report = json.loads((rep_dir / "report.json").read_text())
    assert report["conventions"]["controller"]["kind"] == toy.kind
    assert (rep_dir / "toy_impedance.yaml").read_text().startswith("toy_impedance:\n")

    out = tmp_path / "toy.yaml"
    code, exp = _run(capsys, ["export", toy_cfg, "--to", toy.kind, "-o", str(out)])
    assert code == 0 and out.read_text().startswith("toy_impedance:\n  ros__parameters:")
    assert exp["signed_off"] is rep["passed"]  # its export signs the toy's own loop

    # on the arm: the toy's task controller, the same trajectory as HIAC's at α = 0; the
    # robot's period map (HIAC's state layout) is said not to apply, never guessed
    code, s_toy = _run(capsys, ["simulate", toy_cfg, "--robot", "two-link", "--alpha", "0"])
    code_h, s_hiac = _run(capsys, ["simulate", hiac_cfg, "--robot", "two-link", "--alpha", "0"])
    assert code == code_h == 0, (s_toy, s_hiac)
    assert s_toy["J2"] == pytest.approx(s_hiac["J2"], rel=1e-9)
    assert s_toy["verdict_robot"] == "not applicable" and s_toy["spectral_radius_robot"] is None
    assert s_hiac["verdict_robot"] == "stable"


def test_a_kind_is_registered_once_and_an_unknown_one_is_refused_by_name(toy):
    from hiac_design.config import config_from_dict
    from hiac_design.exceptions import ConfigError, ParameterError

    with pytest.raises(ValueError, match="registered already"):
        register(ToyImpedance)
    with pytest.raises(TypeError, match="Controller subclass"):
        register(object)
    with pytest.raises((ParameterError, ConfigError), match=r"controller\.kind.*toy-impedance"):
        config_from_dict({"controller": {"kind": "toy"}})


# --- nothing outside the registry branches on a kind ---------------------------------------
def _kind_branches(source: str, kinds: set[str]) -> list[str]:
    """Comparisons with a kind's name, dicts keyed by kinds and subscripts by a kind."""
    def names(n):
        return {e.value for e in ast.walk(n) if isinstance(e, ast.Constant)
                and isinstance(e.value, str)}

    out = []
    for n in ast.walk(ast.parse(source)):
        if isinstance(n, ast.Compare) and any(
                names(x) & kinds for x in (n.left, *n.comparators)
                if isinstance(x, ast.Constant | ast.Tuple | ast.List | ast.Set)):
            out.append(ast.unparse(n))
        elif isinstance(n, ast.Dict) and {k.value for k in n.keys
                                          if isinstance(k, ast.Constant)} & kinds:
            out.append(ast.unparse(n)[:80])
        elif (isinstance(n, ast.Subscript) and isinstance(n.slice, ast.Constant)
              and n.slice.value in kinds):
            out.append(ast.unparse(n))
    return out


def test_no_branch_on_a_controller_kind_outside_the_registry():
    kinds = set(controllers.CONTROLLERS)
    assert kinds >= {"hiac", "ros2-admittance", "cartesian-impedance"}
    found = {str(p.relative_to(PKG)): b for p in PKG.rglob("*.py")
             if p.parent.name != "controllers" and (b := _kind_branches(p.read_text(), kinds))}
    assert not found, found
    # not vacuous: each form is found
    assert len(_kind_branches('if c.kind == "hiac": pass\nx = {"ros2-admittance": 1}\n'
                              'y = z["cartesian-impedance"]\nw = k in ("hiac", "a")', kinds)) == 4
