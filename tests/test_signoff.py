"""Sign-off report: files, exit codes, determinism, and a failing (admittance-only) case.

The failing case is independent of the report code: α = 1 at the paper's gains is unstable
in the implementation model (checked against the sample-by-sample loop in
test_implementation.py, and by the F4 determinant).
"""

from __future__ import annotations

import json

from hiac_design.cli import main

from .conftest import assert_headlines_match


def test_default_signoff_writes_both_files(tmp_path, capsys):
    """The default: stability passes, performance fails (the README's account: the fixed
    target costs about twice the optimum, α = 0.5 is 71 % above α* = 0.4, and α* is not
    robust over the default box), exit 1; every file says the gains are NOT signed off."""
    import yaml

    code = main(["signoff", "-o", str(tmp_path), "--json"])
    out = json.loads(capsys.readouterr().out)
    report = json.loads((tmp_path / "report.json").read_text())
    assert_headlines_match(report)
    html = (tmp_path / "report.html").read_text()
    assert html.startswith("<!DOCTYPE html>")
    assert report["verdict"] == {"stability": "pass", "performance": "fail"}
    assert report["passed"] is False and code == 1
    assert out["passed"] == report["passed"] and out["verdict"] == report["verdict"]
    # every file written is named, and is there
    assert {"report.json", "report.html", "gains.json", "gains.yaml", "config.toml"} <= set(
        out["files"]) and all((tmp_path / f).is_file() for f in out["files"])
    # --require stability: safe but not optimal exits 0 (the same report)
    assert main(["signoff", "-o", str(tmp_path / "s"), "--require", "stability",
                 "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["required_passed"] is True and again["passed"] is False
    names = [c["name"] for c in report["checks"]]
    assert "sampled implementation stability margin" in names
    for f in report["figures"]:
        assert (tmp_path / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f in html
    for c in report["checks"]:
        assert {"name", "passed", "value", "limit", "kind", "remedy"} <= set(c)
        assert c["kind"] in ("stability", "performance")
    assert len(report["config_sha256"]) == 64
    # what failed, and what each says to change
    checks = {c["name"]: c for c in report["checks"]}
    failed = {n for n, c in checks.items() if c["passed"] is False}
    assert failed == {"target optimality (cost gap to the LQR target)",
                      "chosen α against the duty-cycle map's α*",
                      "α* robust over the uncertainty box"}
    assert all(checks[n]["kind"] == "performance" and len(checks[n]["remedy"]) > 20
               for n in failed)
    assert 0.9 < checks["target optimality (cost gap to the LQR target)"]["value"] < 1.1
    assert round(100 * checks["chosen α against the duty-cycle map's α*"]["value"]) == 71
    # the map's α* (0.4) and the α robust over the box (0.5, the chosen one) reconciled into
    # one recommendation: keep 0.5; the map's check points to it, its own α beside it
    rec = report["recommendation"]
    assert rec["duty_cycle"] == 0.5 and rec["text"].startswith("keep [switching] duty_cycle")
    assert "choose α = 0.4" in checks["chosen α against the duty-cycle map's α*"]["remedy"]
    # the default box (force delay ±1 sample, m̂/m in [0.9, 1.1], b x [0.5, 2]) was assessed
    cov = {c["item"]: c for c in report["coverage"]}
    assert cov["uncertainty box"]["assessed"] and "default" in cov["uncertainty box"]["detail"]
    assert not cov["passivity"]["assessed"] and not cov["robot"]["assessed"]
    assert report["uncertainty_box"] == {
        "force_delay_samples": {"range": [5, 7], "source": "default"},
        "inertia_estimate_ratio": {"range": [0.9, 1.1], "source": "default"},
        # the default reads instantaneous samples: the realistic pair is a discrete corner
        "measurement": {"range": ["configured", "realistic"], "source": "default"},
        "viscous_friction": {"range": [0.2, 0.8], "source": "default"},
        # every quantity a box can hold is listed: those not in it say so
        **{k: {"range": None, "source": "not assessed"}
           for k in ("robot_inertia", "environment_inertia", "environment_damping",
                     "force_sampling", "disturbance_force")}}
    assert cov["measurements"]["assessed"] and "realistic" in cov["measurements"]["detail"]
    assert report["headline"].startswith("assessed: nominal model")
    # the gains are assessed, not signed: in every file
    exported = json.loads((tmp_path / "gains.json").read_text())
    assert exported["signed_off"] is False and exported["passed"] is False
    assert exported["verdict"] == report["verdict"] and "NOT signed off" in exported["status"]
    text = (tmp_path / "gains.yaml").read_text()
    assert "NOT signed off" in text.splitlines()[0] and "signed off by" not in text
    assert yaml.safe_load(text)["hiac_controller"]["ros__parameters"]["signed_off"] is False
    assert "Gains assessed (not signed off)" in html and "Signed gains" not in html
    assert html.index('id="headline"') < html.index("<h1>")


def test_the_remedies_pass(capsys):
    """What a failing check says to change makes it pass (independently re-evaluated): the
    α the α check names costs within 10 % of α*; the duty cycle the admittance-only
    implementation margin names is stable over the whole range by the sample-by-sample
    period map; the LQR target the target check names is (27)."""
    import numpy as np

    from hiac_design import default_config, lqr_target, resolve
    from hiac_design.signoff.checks import _alpha_check, _stage2_at_alpha, stage1_checks
    from hiac_design.stage2.implementation import loop_period_map

    cfg = default_config()
    fixed = _alpha_check(resolve(cfg, alpha=0.4), [])
    assert fixed.passed and fixed.value == 0.0
    adm = resolve(cfg, alpha=1.0)
    margin = {c.name: c for c in _stage2_at_alpha(adm, [])}[
        "sampled implementation stability margin"]
    assert not margin.passed and "duty_cycle = " in margin.remedy
    a = float(margin.remedy.split("duty_cycle = ")[1].split(",")[0])
    assert a < 1.0
    for k in adm.stiffness_grid(12):
        ax = adm.axes[0].with_(Gm=float(k))
        assert np.max(np.abs(np.linalg.eigvals(loop_period_map(ax, a)))) < 1 - 1e-8
    t = lqr_target(cfg.environment, cfg.adaptation).target
    target = {c.name: c for c in stage1_checks(resolve(cfg), [], [])}[
        "target optimality (cost gap to the LQR target)"]
    assert f"K_d = {float(t.stiffness[0, 0]):.6g} N/m" in target.remedy


def test_a_required_decay_rate(tmp_path, capsys):
    """[signoff] min_decay_rate: the margin as a decay rate −ln ρ/δ (ρ from the sample-by-
    sample period map, here), failing with the duty cycle that meets it, or saying none does."""
    import numpy as np

    from hiac_design import load_config, resolve
    from hiac_design.stage2.implementation import loop_period_map

    p = tmp_path / "c.toml"
    p.write_text("[signoff]\nbox = \"none\"\nmin_decay_rate = 6.0\n")
    cfg = load_config(p)
    d = resolve(cfg)
    rho = max(np.max(np.abs(np.linalg.eigvals(loop_period_map(d.axes[0].with_(Gm=float(k)),
                                                                d.alpha_snapped))))
              for k in d.stiffness_grid(60))
    from hiac_design.signoff.checks import _stage2_at_alpha

    c = {c.name: c for c in _stage2_at_alpha(d, [])}[
        "decay rate at the chosen α ([signoff] min_decay_rate)"]
    assert abs(c.value - (-np.log(rho) / 0.02)) <= 1e-9 * c.value
    assert c.value < 6.0 and not c.passed and c.kind == "stability"
    if "duty_cycle = " in c.remedy:
        a = float(c.remedy.split("duty_cycle = ")[1].split(",")[0])
        worst = max(np.max(np.abs(np.linalg.eigvals(loop_period_map(
            d.axes[0].with_(Gm=float(k)), a)))) for k in d.stiffness_grid(60))
        assert -np.log(worst) / 0.02 >= 6.0
    else:
        assert "no duty cycle" in c.remedy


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


def test_readme_account_of_the_default_signoff():
    """README states the default's figures: 71 %, α* = 0.4, and the checks that fail."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "71 %" in readme and "α* = 0.4" in readme
    assert "stability passes, performance fails" in readme


def test_gains_are_signed_exported_and_reproduce_the_report(tmp_path, capsys):
    """report.json's gains are the LQR target (27) and the inner loop, to 1e-9; the report
    shows them; gains.json and gains.yaml (ROS 2) parse to the same numbers; and the exported
    config.toml reproduces the report's checks."""
    from pathlib import Path

    import yaml

    from hiac_design import load_config, lqr_target, resolve

    source = Path(__file__).resolve().parents[1] / "examples" / "optimal.toml"
    example = tmp_path / "optimal_nominal.toml"  # the nominal model only: it passes
    example.write_text(source.read_text() + '\n[signoff]\nbox = "none"\n')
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
    assert report["verdict"] == {"stability": "pass", "performance": "pass"}
    assert report["headline"].startswith("nominal model only")
    assert "<strong>nominal model only" in html.split("<h1>")[0]
    assert g["signed_off"] is True and "signed off by" in (out_dir / "gains.yaml").read_text()
    assert 'id="gains-table"' in html and "[N·s/m]" in html and "[s⁻²]" in html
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
    """With the LQR target, no [adaptation] exploration and box = "none", the target-
    optimality, ADP and box checks are listed as not applicable, with the reason, and do not
    count."""
    cfg = tmp_path / "c.toml"
    cfg.write_text('[switching]\nperiod = 0.02\nduty_cycle = "optimal"\n[signoff]\n'
                   'box = "none"\n')
    main(["signoff", str(cfg), "-o", str(tmp_path / "r"), "--json"])
    report = json.loads(capsys.readouterr().out)
    na = {c["name"]: c for c in report["checks"] if c["status"] == "not applicable"}
    assert "target optimality (cost gap to the LQR target)" in na
    assert "box = \"none\"" in na["sampled stability over the uncertainty box"]["detail"]
    for c in na.values():
        assert c["passed"] is None and c["detail"] and c["remedy"] is None
    assert report["passed"] is True


def test_optimal_over_the_default_box(tmp_path, capsys):
    """examples/optimal.toml without a box: the default box is assessed and in `coverage`;
    every stability check passes over it, while α* is not robust across it (friction b x
    [0.5, 2] moves α*): performance fails, naming the most robust α; exit 1."""
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "optimal.toml"
    assert main(["signoff", str(example), "-o", str(tmp_path / "r"), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    cov = {c["item"]: c for c in report["coverage"]}
    assert cov["uncertainty box"]["assessed"] and "default" in cov["uncertainty box"]["detail"]
    assert report["verdict"] == {"stability": "pass", "performance": "fail"}
    robust = {c["name"]: c for c in report["checks"]}["α* robust over the uncertainty box"]
    assert robust["passed"] is False and "the most robust α is" in robust["remedy"]
    assert report["recommendation"]["from"] == "α* robust over the uncertainty box"
    assert "NOT signed off" in (tmp_path / "r" / "gains.yaml").read_text().splitlines()[0]


def test_the_time_response_shows_every_stable_trace():
    """The time-response figure is scaled to the stable traces (a diverging one is drawn
    until it leaves that scale and marked there), so no trace hides the others."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from hiac_design import default_config, resolve
    from hiac_design.signoff.figures import time_figure as _time_figure
    from hiac_design.stage2.implementation import simulate_loop

    d = resolve(default_config())
    fig = _time_figure(d, 1000.0)
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    axis = d.axes[0].with_(Gm=1000.0)
    peaks = [np.max(np.abs(r.x - r.x_ref)) for r in (simulate_loop(axis, a, horizon=d.horizon)
                                                       for a in (0.0, d.alpha))]
    assert max(peaks) <= hi <= 1.3 * max(peaks) and lo == -hi
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert any("diverges" in s for s in labels) and any("leaves the scale" in s for s in labels)
    plt.close(fig)


def test_a_certificate_not_found_is_evidence_not_a_failed_verdict():
    """A sufficient-only check (a certificate) that does not hold is "not verified": it
    does not fail the stability verdict the grid check decides, and a failed grid check
    still does."""
    from hiac_design.signoff import Check, SignoffReport

    def report(*checks):
        return SignoffReport(checks=list(checks), inputs={}, versions={}, config_sha256="",
                             gains={}, coverage=[])

    grid = Check("grid", True, 0.1, "ρ < 1", "decides")
    cert = Check("certificate", False, None, "a Lyapunov function", "sufficient",
                 evidence=True)
    assert cert.status == "not verified" and not cert.passed
    assert report(grid, cert).verdict["stability"] == "pass"
    bad = Check("grid", False, -0.2, "ρ < 1", "decides")
    assert report(bad, cert).verdict["stability"] == "fail"
    assert Check("certificate", True, 0.01, "", "", evidence=True).status == "pass"


def test_one_recommended_duty_cycle_on_the_two_link_example(tmp_path, capsys):
    """examples/two_link.toml: three checks name a duty cycle (the map's α*, the α robust
    over the box, the robot's α*); the "what to change" block recommends exactly one, names
    the checks it reconciles, and each of those checks' remedies points to it."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    main(["signoff", str(root / "examples" / "two_link.toml"), "-o", str(tmp_path / "r")])
    text = capsys.readouterr().out
    block = "\n".join(ln for ln in text.splitlines()
                      if ln.startswith("recommended:") or "what to change:" in ln)
    assert len(re.findall(r"duty_cycle = ", block)) == 1, block
    rec = json.loads((tmp_path / "r" / "report.json").read_text())["recommendation"]
    named = {r["check"] for r in rec["reconciles"]}
    assert {"chosen α against the duty-cycle map's α*", "α* robust over the uncertainty box",
            "robot: the linear model's α* holds on it"} <= named
    assert len({r["alpha"] for r in rec["reconciles"]}) > 1  # they disagree: one is chosen
    checks = {c["name"]: c for c in json.loads((tmp_path / "r" / "report.json").read_text())
              ["checks"]}
    for name in named:
        assert f"duty cycle {rec['duty_cycle']:g}" in checks[name]["remedy"]
    assert rec["from"] == "α* robust over the uncertainty box"
    assert_headlines_match(json.loads((tmp_path / "r" / "report.json").read_text()))
