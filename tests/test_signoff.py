"""Sign-off report: files, exit codes, determinism, and a failing (admittance-only) case.

The failing case is independent of the report code: α = 1 at the paper's gains is unstable
in the implementation model (checked against the sample-by-sample loop in
test_implementation.py, and by the F4 determinant).
"""

from __future__ import annotations

import json

from hiac_design.cli import main


def test_default_signoff_writes_both_files(tmp_path, capsys):
    code = main(["signoff", "-o", str(tmp_path), "--json"])
    out = json.loads(capsys.readouterr().out)
    report = json.loads((tmp_path / "report.json").read_text())
    assert (tmp_path / "report.html").read_text().startswith("<!DOCTYPE html>")
    assert code == (0 if report["passed"] else 1)
    assert out["passed"] == report["passed"]
    names = [c["name"] for c in report["checks"]]
    assert "sampled implementation stability margin" in names
    assert len(report["checks"]) >= 8
    assert len(report["figures"]) >= 3
    for f in report["figures"]:
        assert (tmp_path / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f in (tmp_path / "report.html").read_text()
    for c in report["checks"]:
        assert {"name", "passed", "value", "limit"} <= set(c)
    assert len(report["config_sha256"]) == 64


def test_signoff_is_deterministic(tmp_path, capsys):
    main(["signoff", "-o", str(tmp_path / "a")])
    main(["signoff", "-o", str(tmp_path / "b")])
    capsys.readouterr()
    assert (tmp_path / "a" / "report.json").read_text() == \
        (tmp_path / "b" / "report.json").read_text()


def test_admittance_only_fails_signoff(tmp_path, capsys):
    cfg = tmp_path / "adm.toml"
    cfg.write_text("[switching]\nduty_cycle = 1.0\n")
    code = main(["signoff", str(cfg), "-o", str(tmp_path / "r"), "--json"])
    capsys.readouterr()
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert code == 1
    assert report["passed"] is False
    bad = {c["name"]: c for c in report["checks"]}["sampled implementation stability margin"]
    assert bad["passed"] is False
    assert bad["status"] in ("fail", "marginal")


def test_readme_account_of_the_default_signoff(tmp_path, capsys):
    """README: on the default exactly the target-optimality and α checks fail, the target
    costs about twice the optimum and α = 0.5 is 71 % above α* = 0.4."""
    from pathlib import Path

    main(["signoff", "-o", str(tmp_path)])
    capsys.readouterr()
    checks = {c["name"]: c for c in json.loads((tmp_path / "report.json").read_text())["checks"]}
    failed = {n for n, c in checks.items() if not c["passed"]}
    assert failed == {"target optimality (cost gap to the LQR target)",
                      "chosen α against the duty-cycle map's α*"}
    assert 0.9 < checks["target optimality (cost gap to the LQR target)"]["value"] < 1.1
    assert round(100 * checks["chosen α against the duty-cycle map's α*"]["value"]) == 71
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "71 %" in readme and "α* = 0.4" in readme
