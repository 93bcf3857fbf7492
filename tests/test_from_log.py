"""The paper's pipeline from a robot log: ``adp --samples`` and ``signoff --samples``.

Independent reference: the log is generated here by scipy's DOP853 on the stage-1 closed
loop ξ' = (A − B K0) ξ + B v(t), v = Σ a sin(ω t) — not by the toolbox's ADP code or its
experiment simulator — and the learned gain is compared with the ARE solution.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hiac_design import default_config, lqr_target, stage1_model
from hiac_design.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _write_log(path: Path, *, sample_time: float = 1e-3) -> None:
    cfg = default_config()  # the paper's medium environment, k_e = 150 N/m
    ad = cfg.adaptation
    mdl = stage1_model(cfg.environment, ad)
    A, B, K0 = mdl.A, mdl.B, ad.K0
    a = np.ravel(ad.exploration.amplitudes)
    w = np.ravel(ad.exploration.frequencies)

    def v(t):
        return float(np.sum(a * np.sin(w * t)))

    def f(t, x):
        return (A - B @ K0) @ x + B[:, 0] * v(t)

    T = ad.intervals * ad.interval
    t = np.linspace(0.0, T, round(T / sample_time) + 1)
    x0 = np.concatenate([np.zeros(2), np.atleast_1d(ad.z0)])
    sol = solve_ivp(f, (0.0, T), x0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-12)
    xi = sol.y.T
    u = -(xi @ K0.T)[:, 0] + np.array([v(s) for s in t])
    np.savetxt(path, np.column_stack([t, xi, u]), delimiter=",", fmt="%.17g",
               header="t, xdot, x, z, u", comments="")


def test_adp_from_a_1khz_log_recovers_the_are_gain_and_the_stiffness(tmp_path, capsys):
    log = tmp_path / "medium.csv"
    _write_log(log)
    assert main(["adp", "--samples", str(log), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    K_star = lqr_target(default_config().environment, default_config().adaptation).K
    K = np.asarray(out["K"])
    assert np.linalg.norm(K - K_star) / np.linalg.norm(K_star) <= 1e-3
    assert abs(out["environment_stiffness"] - 150.0) <= 0.005 * 150.0
    lo, hi = out["environment_stiffness_spread"]
    assert lo <= out["environment_stiffness"] <= hi
    assert out["samples"] == 2001 and out["sample_time"] == pytest.approx(1e-3)
    assert out["target"]["stiffness"] == pytest.approx(-K[0, 1], rel=1e-12)


def test_signoff_from_a_log_signs_the_learned_target_at_its_alpha_star(tmp_path, capsys):
    example = ROOT / "examples" / "medium_1khz.csv"
    assert example.read_text().splitlines()[0].replace(" ", "").startswith("t,xdot,x,z")
    assert main(["adp", "--samples", str(example), "--json"]) == 0
    learned = json.loads(capsys.readouterr().out)
    # performance fails on one check only: α* is not robust over the default box (as for
    # examples/optimal.toml, whose model this log was recorded on)
    assert main(["signoff", "--samples", str(example), "-o", str(tmp_path / "r"),
                 "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["verdict"] == {"stability": "pass", "performance": "fail"}
    assert {c["name"] for c in report["checks"] if c["passed"] is False} == {
        "α* robust over the uncertainty box"}
    # the report names the log: its bytes' SHA-256 (as sha256sum computes it), its span
    import shutil
    import subprocess

    log = report["log"]
    if shutil.which("sha256sum"):
        want = subprocess.run(["sha256sum", str(example)], capture_output=True, text=True,
                              check=True).stdout.split()[0]
    else:  # pragma: no cover
        import hashlib

        want = hashlib.sha256(example.read_bytes()).hexdigest()
    assert log["sha256"] == want and log["path"] == str(example)
    rows = np.loadtxt(example, delimiter=",", skiprows=1)
    assert log["span"] == [rows[0, 0], rows[-1, 0]] and log["samples"] == len(rows)
    # k_e's bootstrap spread is the one adp --samples reports; K's spread is there too
    assert log["environment_stiffness_spread"] == pytest.approx(
        learned["environment_stiffness_spread"], rel=1e-12)
    assert np.shape(log["K_spread"]) == (2, *np.shape(learned["K"]))
    assert 0 < log["relative_spread"]["environment_stiffness"] < 0.05
    cov = {c["item"]: c for c in report["coverage"]}
    assert cov["log"]["assessed"] and want in cov["log"]["detail"]
    # the ADP checks are on the log's data, not on data simulated from the configuration
    names = {c["name"]: c for c in report["checks"]}
    assert "ADP against LQR (Algorithm 1)" not in names
    adp = names["ADP on the log against the LQR of the environment it implies"]
    assert adp["passed"] is True and adp["value"] < 0.05
    assert names["k_e and K from the log: spread (bootstrap, halves)"]["passed"] is True
    html = (tmp_path / "r" / "report.html").read_text()
    assert want in html and "learned from the log" in html
    g = report["gains"]
    for key in ("damping", "stiffness", "reference_stiffness"):
        assert g[key] == pytest.approx(learned["target"][key], rel=1e-12)
    assert g["duty_cycle_configured"] == "optimal"
    env = report["inputs"]["environment"]["stiffness"]
    assert env == pytest.approx(learned["environment_stiffness"], rel=1e-12)


def test_a_log_with_the_wrong_columns_is_refused(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t, x\n0, 0\n0.001, 0\n")
    assert main(["adp", "--samples", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "columns" in err and "Traceback" not in err
