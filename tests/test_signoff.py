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
    # the default fails two checks on purpose (README): a failing report exits 1
    assert report["passed"] is False and code == 1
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
    failed = {n for n, c in checks.items() if c["passed"] is False}
    assert failed == {"target optimality (cost gap to the LQR target)",
                      "chosen α against the duty-cycle map's α*"}
    assert 0.9 < checks["target optimality (cost gap to the LQR target)"]["value"] < 1.1
    assert round(100 * checks["chosen α against the duty-cycle map's α*"]["value"]) == 71
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "71 %" in readme and "α* = 0.4" in readme


def test_gains_are_signed_exported_and_reproduce_the_report(tmp_path, capsys):
    """report.json's gains are the LQR target (27) and the inner loop, to 1e-9; the report
    shows them; gains.json and gains.yaml (ROS 2) parse to the same numbers; and the exported
    config.toml reproduces the report's checks."""
    from pathlib import Path

    import yaml

    from hiac_design import load_config, lqr_target, resolve

    example = Path(__file__).resolve().parents[1] / "examples" / "optimal.toml"
    out_dir = tmp_path / "out"
    assert main(["signoff", str(example), "-o", str(out_dir), "--ros-node", "arm_hiac",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    cfg = load_config(example)
    lqr = lqr_target(cfg.environment, cfg.adaptation).target  # independent of the design
    g = report["gains"]
    for key, want in (("inertia", lqr.inertia), ("damping", lqr.damping),
                      ("stiffness", lqr.stiffness),
                      ("reference_stiffness", lqr.reference_stiffness),
                      ("Lp", cfg.inner_loop.Lp), ("Lv", cfg.inner_loop.Lv)):
        assert abs(g[key] - float(want[0, 0])) <= 1e-9 * abs(float(want[0, 0])), key
    # "optimal" is signed as the number that runs: α* of this target and environment
    assert g["duty_cycle_configured"] == "optimal"
    assert g["duty_cycle"] == resolve(cfg).alpha_choice.alpha_opt
    assert (g["period"], g["sample_time"]) == (0.02, 1e-3)
    assert g["config_sha256"] == report["config_sha256"]
    html = (out_dir / "report.html").read_text()
    assert 'id="gains-table"' in html
    for key in ("damping", "stiffness", "reference_stiffness", "duty_cycle"):
        assert f"{g[key]:.6g}" in html
    assert html.index("gains-table") < html.index("<h2>Checks</h2>")  # the gains come first
    exported = json.loads((out_dir / "gains.json").read_text())
    assert exported == g
    ros = yaml.safe_load((out_dir / "gains.yaml").read_text())
    params = ros["arm_hiac"]["ros__parameters"]
    assert {k: params[k] for k in ("damping", "stiffness", "Lp", "duty_cycle")} == \
        {k: g[k] for k in ("damping", "stiffness", "Lp", "duty_cycle")}
    # the complete configuration reproduces the report
    assert main(["signoff", str(out_dir / "config.toml"), "-o", str(tmp_path / "again"),
                 "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["checks"] == report["checks"]
    assert again["config_sha256"] == report["config_sha256"]


def test_checks_that_do_not_apply_are_listed(tmp_path, capsys):
    """With the LQR target and no [adaptation] exploration, the target-optimality and ADP
    checks are listed as not applicable, with the reason, and do not count."""
    cfg = tmp_path / "c.toml"
    cfg.write_text('[switching]\nperiod = 0.02\nduty_cycle = "optimal"\n')
    main(["signoff", str(cfg), "-o", str(tmp_path / "r"), "--json"])
    report = json.loads(capsys.readouterr().out)
    na = {c["name"]: c for c in report["checks"] if c["status"] == "not applicable"}
    assert "target optimality (cost gap to the LQR target)" in na
    assert "sampled stability over the uncertainty box" in na
    for c in na.values():
        assert c["passed"] is None and c["detail"]
    assert report["passed"] is True


def test_readme_counts_the_default_report(tmp_path, capsys):
    """README: the default sign-off has eleven applicable checks and five figures."""
    from pathlib import Path

    main(["signoff", "-o", str(tmp_path), "--json"])
    report = json.loads(capsys.readouterr().out)
    applicable = [c for c in report["checks"] if c["status"] != "not applicable"]
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    words = {11: "eleven checks", 5: "five figures"}
    assert len(applicable) == 11 and words[11] in readme
    assert len(report["figures"]) == 5 and words[5] in readme
