"""A box is a box (DESIGN 2.17): a [signoff] key narrows its own quantity of the default box
and nothing else; box = "none" with keys is exactly the keys, alone the nominal model; the
report lists every quantity with its range and source; every remedy that names a change
prints the TOML lines that make it, and applied to a copy of the file the check moves as
the remedy says while no box quantity it does not mention is dropped.

The default box is derived here from the axis the design builds (the delay ±1 sample, m̂/m in
[0.9, 1.1], b x [0.5, 2], the measurement corner beside exact samples), not read back from
the code that builds it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hiac_design import parse_config, resolve
from hiac_design.cli import main
from hiac_design.config import apply_change, toml_lines
from hiac_design.params import BOX_FIELDS
from hiac_design.stage2.robust import apply_point, box_stability
from hiac_design.stage2.switched import DEFAULT_TOL

from .conftest import assert_headlines_match

ROOT = Path(__file__).parents[1]
ONE_LINE = "[signoff]\nviscous_friction = [0.35, 0.45]\n"


def _expected_default(axis) -> dict:
    return {"force_delay_samples": (axis.d - 1, axis.d + 1),
            "inertia_estimate_ratio": (0.9, 1.1),
            "viscous_friction": (0.5 * axis.b, 2.0 * axis.b),
            "measurement": ("configured", "realistic")}


def test_a_key_narrows_its_own_quantity_only():
    """The one-line friction file is assessed over the default delay, m̂/m and measurement
    corner with the narrowed b: 2 x 2 x 2 x 2 corners, each one the loop's."""
    d = resolve(parse_config(ONE_LINE))
    want = {**_expected_default(d.axes[0]), "viscous_friction": (0.35, 0.45)}
    assert d.box.ranges == want
    assert d.box_sources == {"force_delay_samples": "default",
                             "inertia_estimate_ratio": "default", "measurement": "default",
                             "viscous_friction": "[signoff]"}
    assert len(d.box.corners()) == 16
    # a corner of the box is the axis at those values (not the nominal one)
    corner = {"force_delay_samples": 7, "inertia_estimate_ratio": 1.1,
              "viscous_friction": 0.35, "measurement": "configured"}
    p = apply_point(d.axes[0], corner)
    assert (p.d, p.b) == (7, 0.35) and p.mhat == pytest.approx(1.1 * p.m)
    # the sign-off's box stability is over all sixteen
    st = box_stability(d.axes, d.box, alpha=d.alpha, stiffness=d.stiffness_range)
    assert len(st.corners) == 16 * 2  # x the two ends of the stiffness range
    # a key of the default box's own quantity replaces it; another key adds one
    d2 = resolve(parse_config("[signoff]\nrobot_inertia = [0.8, 1.2]\n"))
    assert d2.box.ranges == {**_expected_default(d2.axes[0]), "robot_inertia": (0.8, 1.2)}


def test_the_one_line_file_does_not_pass(tmp_path, capsys):
    """The trap the issue names: the friction narrowed alone, at the duty cycle the report
    then recommends, is still judged over the delay, m̂/m and the measurement corner, and
    does not pass; its report lists every quantity with its source."""
    p = tmp_path / "one.toml"
    p.write_text(ONE_LINE)
    assert main(["signoff", str(p), "-o", str(tmp_path / "r"), "--json", "--quiet"]) == 1
    out = json.loads(capsys.readouterr().out)
    rec = out["recommendation"]["duty_cycle"]
    p.write_text(f"[switching]\nduty_cycle = {rec}\n" + ONE_LINE)
    assert main(["signoff", str(p), "-o", str(tmp_path / "r2"), "--json", "--quiet"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert not out["passed"]
    box = out["uncertainty_box"]
    assert box["viscous_friction"] == {"range": [0.35, 0.45], "source": "[signoff]"}
    assert box["force_delay_samples"] == {"range": [5, 7], "source": "default"}
    assert box["inertia_estimate_ratio"] == {"range": [0.9, 1.1], "source": "default"}
    assert box["measurement"] == {"range": ["configured", "realistic"], "source": "default"}
    for k in set(BOX_FIELDS) - {"viscous_friction", "force_delay_samples",
                                "inertia_estimate_ratio", "measurement"}:
        assert box[k] == {"range": None, "source": "not assessed"}, k
    cov = {c["item"]: c for c in out["coverage"]}
    assert cov["measurements"]["assessed"] and "realistic" in cov["measurements"]["detail"]
    assert "not assessed: robot_inertia" in cov["uncertainty box"]["detail"]
    assert_headlines_match(out)
    html = (tmp_path / "r2" / "report.html").read_text()
    assert 'id="box-table"' in html and "not assessed" in html


def test_box_none_with_keys_is_exactly_the_keys(tmp_path, capsys):
    d = resolve(parse_config('[signoff]\nbox = "none"\nviscous_friction = [0.35, 0.45]\n'))
    assert d.box.ranges == {"viscous_friction": (0.35, 0.45)}
    assert d.box_table["force_delay_samples"] == {"range": None, "source": "not assessed"}
    st = box_stability(d.axes, d.box, alpha=d.alpha, stiffness=d.stiffness_range)
    assert len(st.corners) == 2 * 2 and st.worst_rho < 1 - DEFAULT_TOL
    alone = resolve(parse_config('[signoff]\nbox = "none"\n'))
    assert alone.box.empty
    p = tmp_path / "none.toml"
    p.write_text('[signoff]\nbox = "none"\n')
    main(["signoff", str(p), "-o", str(tmp_path / "r"), "--json", "--quiet"])
    out = json.loads(capsys.readouterr().out)
    assert out["headline"].startswith("nominal model only")
    assert all(e["source"] == "not assessed" for e in out["uncertainty_box"].values())
    assert_headlines_match(out)


def test_a_change_is_made_in_the_files_own_text():
    """apply_change keeps every comment and key it does not name; toml_lines are the lines
    that make the change (read back, they give the same values)."""
    import tomllib

    text = (ROOT / "examples" / "default.toml").read_text()
    change = {"switching.duty_cycle": 0.45, "target": None,
              "signoff.viscous_friction": [0.35, 0.45], "new.key": "x"}
    out = apply_change(text, change)
    a, b = tomllib.loads(text), tomllib.loads(out)
    assert "target" in a and "target" not in b
    assert b["switching"] == {**a["switching"], "duty_cycle": 0.45}
    assert b["signoff"]["viscous_friction"] == [0.35, 0.45] and b["new"] == {"key": "x"}
    assert {k: v for k, v in b.items() if k not in ("switching", "signoff", "new")} == \
        {k: v for k, v in a.items() if k not in ("switching", "signoff", "target")}
    kept = [ln for ln in text.splitlines() if ln.lstrip().startswith("#")
            and "[target]" not in ln]
    assert all(ln in out for ln in kept[:5])
    lines = toml_lines({k: v for k, v in change.items() if v is not None})
    assert tomllib.loads(lines) == {"switching": {"duty_cycle": 0.45},
                                    "signoff": {"viscous_friction": [0.35, 0.45]},
                                    "new": {"key": "x"}}
    assert toml_lines({"target": None}) == "# delete [target]"
    with pytest.raises(ValueError, match="dotted TOML key"):
        toml_lines({"a..b": 1})


def _signoff(path: Path, out: Path, capsys) -> dict:
    main(["signoff", str(path), "-o", str(out), "--json", "--quiet"])
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
@pytest.mark.parametrize("example", ["default.toml", "optimal.toml"])
def test_every_printed_remedy_moves_its_check(example, tmp_path, capsys):
    """Each failing check's change (and the recommendation's), applied to a copy of the file:
    the check moves to the value the remedy states (or stops applying, where the change
    removes what it measured), and every box quantity stays as it was."""
    source = (ROOT / "examples" / example).read_text()
    base = tmp_path / "base.toml"
    base.write_text(source)
    before = _signoff(base, tmp_path / "r0", capsys)
    changes = [(c["name"], c["change"], c["expect"], c["toml"]) for c in before["checks"]
               if c["change"]]
    rec = before["recommendation"]
    if rec and rec["change"]:
        changes.append(("α* robust over the uncertainty box"
                        if rec["from"] == "α* robust over the uncertainty box" else rec["from"],
                        rec["change"], None, rec["toml"]))
    assert changes, "no remedy named a change"
    for i, (name, change, expect, lines) in enumerate(changes):
        # the printed lines are the change: set keys read back as the change's values
        import tomllib

        set_keys = {k: v for k, v in change.items() if v is not None}
        got = tomllib.loads(lines)
        for k, v in set_keys.items():
            sec, key = k.rsplit(".", 1)
            assert got[sec][key] == v
        assert all(f"# delete [{k}]" in lines for k, v in change.items() if v is None)
        p = tmp_path / f"fix{i}.toml"
        p.write_text(apply_change(source, change))
        after = _signoff(p, tmp_path / f"r{i + 1}", capsys)
        check = {c["name"]: c for c in after["checks"]}[name]
        if expect is not None:
            if check["status"] == "not applicable":  # what it measured is gone: no gap
                assert expect == 0.0 and "LQR-optimal" in check["detail"], (name, check)
            else:
                assert check["value"] == pytest.approx(expect, rel=1e-6, abs=1e-9), name
        else:
            assert check["value"] != {c["name"]: c for c in before["checks"]}[name]["value"]
        # no box quantity the change does not mention is dropped or moved
        named = {k.split(".", 1)[1] for k in change if k.startswith("signoff.")}
        for k, e in before["uncertainty_box"].items():
            if k not in named:
                assert after["uncertainty_box"][k] == e, (name, k)
