"""TOML configuration contract (docs/reference/configuration.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiac_design import default_config, load_config, parse_config
from hiac_design.cli import main

from .conftest import TWO_DOF_TOML


def test_default_is_the_paper_section_4_setup(cfg):
    # Section 4.1 and 4.2 of the paper, and Table I.
    assert cfg.environment.inertia[0, 0] == 0.1
    assert cfg.environment.damping[0, 0] == 1.0
    assert cfg.adaptation.Q2[0, 0] == 30000.0
    assert cfg.adaptation.U[0, 0] == -0.5
    np.testing.assert_array_equal(cfg.adaptation.K0, [[-1.0, -1500.0, 1500.0]])
    assert cfg.inner_loop.Lp[0, 0] == 1e6
    assert cfg.inner_loop.Lv[0, 0] == 500.0
    assert cfg.switching.period == 0.02
    assert cfg.samples_per_period == 20
    assert cfg.implementation.force_delay_samples == 6
    assert cfg.implementation.inertia_estimate == 0.95
    np.testing.assert_array_equal(cfg.adaptation.exploration.amplitudes,
                                  [[-180.0, -90.0, -60.0, -45.0]])


def test_toml_round_trip_is_exact(cfg):
    again = parse_config(cfg.to_toml())
    assert again.to_dict() == cfg.to_dict()
    assert again.digest() == cfg.digest()


def test_omitted_sections_and_keys_come_from_default():
    cfg = parse_config("[environment]\nstiffness = 1000.0\n")
    d = default_config()
    assert cfg.environment.stiffness[0, 0] == 1000.0
    assert cfg.environment.inertia[0, 0] == d.environment.inertia[0, 0]
    assert cfg.inner_loop.Lp[0, 0] == 1e6
    # [target] is optional: absent means the LQR-optimal target.
    assert cfg.target is None


def test_two_dof_configuration(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(TWO_DOF_TOML)
    cfg = load_config(path)
    assert cfg.n == 2 and cfg.adaptation.m == 6
    assert parse_config(cfg.to_toml()).to_dict() == cfg.to_dict()


def test_dimension_mismatch_between_sections():
    with pytest.raises(ValueError, match="inner_loop"):
        parse_config("[inner_loop]\nLp = [[1.0, 0.0], [0.0, 1.0]]\nLv = [[1.0, 0.0], [0.0, 1.0]]\n")


def test_cli_lqr_json_keys(capsys):
    assert main(["lqr", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"K", "Y", "target", "are_residual"} <= out.keys()
    assert set(out["target"]) >= {"inertia", "damping", "stiffness", "reference_stiffness"}
    assert np.asarray(out["K"]).shape == (1, 3)


def test_cli_stiffness_json_keys(capsys):
    assert main(["stiffness", "--environment", "20", "--Q2", "30000", "--R", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # Table II soft LQR stiffness (154.36) from k_e = 20 through the inverse of (61).
    assert round(out["desired_stiffness"], 2) == 154.36
    assert out["environment_stiffness"] == 20.0


def test_two_dof_config_needs_only_what_has_no_n_dof_default(tmp_path, capsys):
    """No 1-DOF default leaks into an n-DOF configuration: multiples of the identity extend,
    the 1-DOF ADP experiment is left out (its checks are not applicable), the n x p reference
    maps must be given where they are used; lqr, region and signoff run on
    examples/two_dof.toml (no K0)."""
    import json
    from pathlib import Path

    import numpy as np

    from hiac_design import ParameterError, lqr_target, resolve

    example = Path(__file__).resolve().parents[1] / "examples" / "two_dof.toml"
    cfg = load_config(example)
    assert cfg.adaptation.K0 is None and cfg.adaptation.exploration is None
    np.testing.assert_array_equal(cfg.adaptation.Q2, 30000.0 * np.eye(2))
    np.testing.assert_array_equal(cfg.inner_loop.Lp, 1e6 * np.eye(2))
    assert "K0" not in example.read_text()
    for argv in (["lqr"], ["region"]):
        assert main([*argv, str(example), "--json"]) == 0
        capsys.readouterr()
    # over the default box every stability check passes; α* is not robust across it (the
    # performance verdict), so the sign-off exits 1
    assert main(["signoff", str(example), "-o", str(tmp_path / "r"), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["verdict"] == {"stability": "pass", "performance": "fail"}
    assert {c["name"] for c in report["checks"] if c["passed"] is False} == {
        "α* robust over the uncertainty box"}
    status = {c["name"]: c["status"] for c in report["checks"]}
    assert status["ADP against LQR (Algorithm 1)"] == "not applicable"
    assert status["sampled implementation stability margin"] == "pass"
    # the α check names every axis' α* (the axes share one schedule)
    detail = {c["name"]: c for c in report["checks"]}[
        "chosen α against the duty-cycle map's α*"]["detail"]
    assert "per axis α*" in detail
    for a in resolve(cfg).alpha_choice.alpha_opt_per_axis:
        assert f"{a:g}" in detail
    cert = {c["name"]: c for c in report["checks"]}[
        "discrete Lyapunov certificate, implementation model"]
    assert "axis 1" in cert["detail"] or cert["status"] != "pass"
    # a 2-DOF environment without its reference maps: they are left unset, and the key to
    # give is named by what uses it (stage 1's V by the LQR, stage 2's by the loop)
    bare = parse_config("[environment]\ninertia = [[0.1, 0.0], [0.0, 0.1]]\n"
                        "damping = [[1.0, 0.0], [0.0, 1.0]]\n"
                        "stiffness = [[150.0, 0.0], [0.0, 150.0]]\n")
    assert bare.adaptation.V is None and bare.reference.V is None
    assert "V" not in bare.to_dict()["adaptation"]
    with pytest.raises(ParameterError, match=r"adaptation\.V"):
        lqr_target(bare.environment, bare.adaptation)
    from hiac_design.design import axis_models

    with pytest.raises(ParameterError, match=r"reference\.V"):
        axis_models(bare, resolve(cfg).target)


def test_the_reference_listing_is_the_embedded_default():
    """docs/reference/configuration.md's listing, read as TOML (its optional sections are
    commented out), is the embedded default: the same sections, keys and values."""
    import re
    from pathlib import Path

    from hiac_design.config.loader import tomllib  # tomli before Python 3.11

    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "reference" / "configuration.md").read_text()
    listing = max(re.findall(r"```toml\n(.*?)```", text, flags=re.S), key=len)
    default = tomllib.loads((root / "hiac_design" / "data" / "default.toml").read_text())
    assert tomllib.loads(listing) == default


def test_explain_says_where_each_section_comes_from(tmp_path, capsys):
    """``--explain``: a file overlays the embedded default key by key, its optional sections
    are its own. The sources are read off the file and the embedded default here, not off the
    command: a file restating one key of [switching] has that section from both, [target]
    absent (the LQR target runs), the rest the default's; nothing is computed."""
    import json

    import tomli_w

    from hiac_design.cli import main
    from hiac_design.config.loader import _default_dict

    p = tmp_path / "one.toml"
    p.write_bytes(tomli_w.dumps({"switching": {"duty_cycle": 0.5}}).encode())
    assert main(["cost", str(p), "--alpha", "0.5", "--explain", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    default = _default_dict()
    sw = out["sections"]["switching"]
    assert sw["source"] == "file and embedded default"
    assert sw["from_file"] == ["duty_cycle"]
    assert sw["from_default"] == sorted(k for k in default["switching"] if k != "duty_cycle")
    assert out["sections"]["target"]["source"] == "absent"
    assert out["target"]["source"].startswith("LQR-optimal (27)")
    for name in set(default) - {"switching", "target"}:
        assert out["sections"][name]["source"] == "embedded default", name
    # no file: every section is the embedded default's, its fixed [target] included
    assert main(["cost", "--explain", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sections"]["target"]["source"] == "embedded default"
    assert out["target"]["source"] == "[target] of the embedded default"
    assert main(["cost", str(p), "--explain"]) == 0
    text = capsys.readouterr().out
    assert "[switching]: the file (duty_cycle); the embedded default (" in text
    assert "[target]: absent: the LQR-optimal target (27)" in text


def test_explain_says_where_each_key_comes_from(tmp_path, capsys):
    """``--explain`` key by key: every key of the configuration, with its value and its
    source, read off the two files here (tomllib): the file's keys "file", the embedded
    default's that the file leaves out "embedded default", the rest "built-in"; a flag over
    its key names the flag and the value it replaces."""
    import json

    import tomllib

    from hiac_design import load_config
    from hiac_design.cli import main

    root = Path(__file__).resolve().parents[1]
    path = root / "examples" / "optimal.toml"
    assert main(["cost", str(path), "--alpha", "0.3", "--explain", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    mine = tomllib.loads(path.read_text())
    default = tomllib.loads((root / "hiac_design" / "data" / "default.toml").read_text())
    cfg = load_config(path).to_dict()
    got = {k["key"]: k for k in out["keys"]}
    assert set(got) == {f"{s}.{k}" for s, sec in cfg.items() for k in sec}
    for key, k in got.items():
        s, name = key.split(".", 1)
        if key == "switching.duty_cycle":
            assert k["value"] == 0.3 and k["source"] == "--alpha (over the file's 'optimal')"
        elif name in mine.get(s, {}):
            assert k["source"] == "file", key
        elif name in default.get(s, {}) and s not in ("target", "robot", "log", "controller"):
            assert k["source"] == "embedded default", key
        else:
            assert k["source"] == "built-in", key
    assert {k["source"] for k in got.values()} >= {"file", "embedded default", "built-in"}
    assert main(["cost", str(path), "--explain"]) == 0
    text = capsys.readouterr().out
    assert "    Lp = 1000000.0  (embedded default)" in text
