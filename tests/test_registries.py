"""The registries of exports and of the sign-off's checks: one module and one registry entry
make a new one, and the command line, the sign-off report and the docs' tables all take it
(the engines' registry: tests/test_engines.py)."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import pytest

from hiac_design import exports
from hiac_design._registry_docs import render
from hiac_design.signoff import providers

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").rglob("*.md"))


def _toy_export_module():
    """A toy export: its writer in a module of its own (a YAML node with the signed K_d)."""
    mod = types.ModuleType("toy_export")

    def toy_file(signed, ctx, *, node_name):
        k = signed["stiffness"]
        k = k[0][0] if isinstance(k, list) else k
        return f"{node_name}:\n  ros__parameters:\n    stiffness: {float(k)!r}\n"

    mod.toy_file = toy_file
    return mod


def _toy_check_module():
    """A toy check: its provider's run in a module of its own (a stability check that the
    virtual inertia is positive, a performance check that the environment is stiffer than
    100 N/m)."""
    from hiac_design.signoff.checks import Check

    mod = types.ModuleType("toy_check")

    def toy_checks(design, figures, tables):
        k = float(design.environment.stiffness[0, 0])
        h = float(design.config.adaptation.virtual_inertia[0, 0])
        return [Check("toy: H_d positive", h > 0, h, "H_d > 0", "a toy"),
                Check("toy: k_e above 100 N/m", k > 100.0, k, "k_e > 100 N/m", "a toy",
                      kind="performance")]

    mod.toy_checks = toy_checks
    return mod


@pytest.fixture
def toys(monkeypatch):
    """The toy export and the toy check, each one module and one registry entry; the
    sign-off's other providers left out so that it runs in seconds."""
    monkeypatch.setitem(sys.modules, "toy_export", _toy_export_module())
    monkeypatch.setitem(exports.EXPORTS, "toy", exports.Export(  # the one entry
        "toy_export:toy_file", "toy.yaml", "toy_node", signs="hiac", summary="a toy"))
    check = _toy_check_module()
    monkeypatch.setitem(sys.modules, "toy_check", check)
    monkeypatch.setattr(providers, "PROVIDERS", (  # the one entry, alone
        providers.Provider("toy", "toy_check:toy_checks", covers="toy item",
                           summary="a toy's check"),))


def test_a_toy_export_and_a_toy_check_are_one_module_and_one_entry_each(toys, tmp_path,
                                                                        capsys):
    """``--to`` offers the toy export and writes it; a sign-off runs the toy check (its
    verdict counts, its coverage item is assessed) and writes the toy file beside its
    report; the docs' tables list both."""
    from hiac_design.cli import main
    from hiac_design.cli.arguments import build_parser

    out = tmp_path / "toy.yaml"
    assert build_parser().parse_args(["export", "--to", "toy", "-o", str(out)]).to == "toy"
    assert main(["export", "--to", "toy", "-o", str(out), "--json", "--quiet"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["signed_off"] is True and "toy" in payload["kinds"]
    assert out.read_text().startswith("toy_node:\n  ros__parameters:\n    stiffness: 10.0\n")
    report = tmp_path / "report"
    assert main(["signoff", "-o", str(report), "--json", "--quiet"]) == 0
    rep = json.loads((report / "report.json").read_text())
    assert [c["name"] for c in rep["checks"]] == ["toy: H_d positive",
                                                  "toy: k_e above 100 N/m"]
    assert {"item": "toy item", "assessed": True, "detail": "toy: its checks apply"} \
        in rep["coverage"]
    assert (report / "toy.yaml").read_text() == out.read_text()
    assert "| `toy` | `toy.yaml` | `toy_node` (`--ros-node`) |" in exports.markdown()
    assert "| toy | a toy's check | toy item |" in providers.markdown()
    page = render("<!-- registry: exports -->\n<!-- /registry -->\n")
    assert "`toy.yaml`" in page


def test_a_failing_toy_check_fails_the_signoff(toys, monkeypatch, tmp_path, capsys):
    """The toy check's verdict is the report's: in a soft environment it fails, and the
    performance verdict with it (exit 1)."""
    from hiac_design.cli import main

    cfg = tmp_path / "soft.toml"
    cfg.write_text("[environment]\ninertia = 0.1\ndamping = 1.0\nstiffness = 20.0\n")
    assert main(["signoff", str(cfg), "-o", str(tmp_path / "r"), "--json", "--quiet"]) == 1
    rep = json.loads((tmp_path / "r" / "report.json").read_text())
    assert rep["checks"][1]["status"] == "fail" and rep["verdict"]["performance"] == "fail"


def test_an_option_the_export_does_not_take_is_refused_by_name():
    from hiac_design.exceptions import ParameterError
    from hiac_design.signoff.controllers import export_file

    with pytest.raises(ParameterError, match=r"--base: is not an option of --to hiac: --to "
                                              r"ros2-admittance only"):
        export_file("hiac", {}, {}, base="x.yaml")
    with pytest.raises(ParameterError, match=r"--target: .*--to cartesian-impedance only"):
        export_file("ros2-admittance", {}, {}, target="franka_ros")
    with pytest.raises(ParameterError, match="--to: must be one of hiac, ros2-admittance"):
        export_file("pdf", {}, {})


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_the_docs_tables_are_the_registries(page):
    """Every registry block of the docs is what the registries generate (the site's build
    regenerates them; the committed text must not fall behind)."""
    text = page.read_text()
    assert render(text) == text, f"{page}: run hiac_design._registry_docs.render on it"


def test_every_registry_is_listed_in_the_docs():
    from hiac_design._registry_docs import TABLES

    found = {name for p in PAGES for name in TABLES
             if f"<!-- registry: {name} -->" in p.read_text()}
    assert found == set(TABLES)
    with pytest.raises(ValueError, match="no registry 'plants'"):
        render("<!-- registry: plants -->\n<!-- /registry -->")
