"""Every number the command line printed before the one-design refactor is printed unchanged.

Reference: ``tests/data/cli_golden/*.json``, the ``--json`` output of each sub-command on the
embedded default (and the sign-off of ``examples/optimal.toml``), recorded from main at commit
a792c2c, before the configuration was resolved in one place (``hiac_design.design``). Numbers
must agree to 1e-9 relative to the size of their key's values; booleans, verdicts, names and
the set of keys must be equal. Prose (``why``, ``detail``, ``reason``, …) may be reworded, and
keys may be added. (One recorded "why" cited a design note outside the repository; that
prose, which is not compared, now reads "the implementation model".)

What is compared, and how (docs/testing.md):

- a number is held to 1e-9 relative to the size of its key's values;
- a number recorded below ``ROUNDOFF`` = 1e-10 in magnitude is round-off (a residual, the
  relative error of an exact method, a cross-check difference) or an exact zero, and is held
  to a bound (below ``ROUNDOFF_BOUND`` = 1e-9, or 1e-9 of its key's size if that is larger),
  never to its recorded value: its digits are those of the BLAS kernel it ran on;
- a solution that is not unique (the certificate's P and the margin read off it, the tuned
  gains) is verified by its defining property, never matched.
"""

from __future__ import annotations

import json
import re
import sys
from numbers import Number
from pathlib import Path

import numpy as np
import pytest

from hiac_design.cli import main

GOLDEN = Path(__file__).parent / "data" / "cli_golden"
ROOT = Path(__file__).parent.parent
PROSE = {"why", "detail", "reason", "proves", "does_not_prove", "limit", "report_json",
         "report_html", "versions", "figures"}
RTOL = 1e-9
ROUNDOFF = 1e-10        # a recorded number below this is round-off (or an exact zero)
ROUNDOFF_BOUND = 1e-9   # ... and is held below this: a decade of room for another kernel

COMMANDS = {
    "lqr": ["lqr"],
    "stiffness_desired": ["stiffness", "--desired", "154.36", "--Q2", "30000", "--R", "1"],
    "stiffness_environment": ["stiffness", "--environment", "20"],
    "adp": ["adp"],
    "region_nominal": ["region"],
    "region_implementation": ["region", "--model", "implementation"],
    "cost": ["cost"],
    "cost_alpha": ["cost", "--alpha", "0.35"],
    "duty_map": ["duty-map"],
    "simulate": ["simulate", "--alpha", "0.4"],
    "certify_nominal": ["certify"],
    "certify_implementation": ["certify", "--model", "implementation"],
    "tune": ["tune", "--design-points", "3", "--check-points", "5", "--coarse", "3"],
    "signoff": ["signoff", str(ROOT / "examples" / "default.toml")],
    "signoff_optimal": ["signoff", str(ROOT / "examples" / "optimal.toml")],
}
# The sign-off now assesses a default uncertainty box when [signoff] gives none; the recorded
# reports had no box. They are reproduced on the same configurations with box = "none" (the
# model they were computed on; the default box is tested in test_signoff.py), and the digest
# is compared without that key.
EXIT = {"signoff": 1}  # the default sign-off fails two checks on purpose (README)
# The recorded tune ran IPOPT to its iteration limit (ipopt_status
# "Maximum_Iterations_Exceeded"): its gains were wherever IPOPT stopped. The tuner now
# starts IPOPT from a direct search's optimum (the status says which stage gave the gains)
# and its result is usable, with a lower worst-case J2. The numbers that do not depend on
# where the solver stopped (the stiffness grid, the baseline at the paper's gains, α* per
# environment) must still be unchanged; the tuned result must be no worse.
TUNED = {"Lp", "Lv", "worst_J2", "J2", "spectral_radius", "improvement", "ipopt_status"}
# The recorded ARE cross-check compared scipy's solver with python-control's lqr, which without
# slycot *is* scipy's solver: the difference was exactly 0.0 (FINDINGS F10). The second
# algorithm is now independent (the Hamiltonian's stable subspace), so the difference is a
# rounding-level number, > 0 and far below the 1e-8 limit; its check is renamed accordingly.
OLD_CROSSCHECK = "ARE cross-check (python-control)"
NEW_CROSSCHECK = "ARE cross-check (independent second algorithm)"


# The configuration now states the implementation conventions (three keys of
# [implementation], at their defaults), the uncompensated disturbance force (0 by default) and
# the measurement model (samples, the sensor's second-order defaults),
# and the digest covers them: the recorded digest must be the digest of today's configuration
# without those keys.
CONVENTION_KEYS = ("plant", "force_sampling", "controller_substeps", "disturbance_force",
                   # and the measurement model (docs/models.md), at its defaults
                   "velocity_measurement", "force_measurement", "force_antialias_order",
                   "force_antialias_damping")


# [adaptation] now states stage 1's estimator and, on a robot, the data's input (at their
# defaults here): the recorded digest is today's without them.
STAGE1_KEYS = {"estimator": "least-squares", "input_source": "measured", "align_delay": True}


def _nominal_only(path: Path, tmp_path: Path) -> Path:
    """``path`` with ``[signoff] box = "none"`` (the recorded reports assessed no box)."""
    import tomli_w

    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib

    data = tomllib.loads(path.read_text())
    data.setdefault("signoff", {})["box"] = "none"
    out = tmp_path / f"nominal_{path.name}"
    out.write_text(tomli_w.dumps(data))
    return out
# The schedule is N_i = round((1 − α)N) with halves rounded up; the recorded numbers used
# Python's round (halves to even) on αN. They differ exactly where (1 − α)N is a half-integer
# (odd N·(1 − α)·2), e.g. α = 0.05 at δ = 30 t_s; those cells are checked against the
# sample-by-sample loop under the new rule instead.


def _amend_digest(out: dict, ref: dict, config) -> dict:
    import hashlib

    import tomli_w

    if "config_sha256" not in ref:
        return ref
    data = config.to_dict()
    assert all(k in data["implementation"] for k in CONVENTION_KEYS)
    for k in CONVENTION_KEYS:
        del data["implementation"][k]
    for k, default in STAGE1_KEYS.items():
        assert data["adaptation"].pop(k) == default
    assert data["signoff"].pop("box") == "none"
    assert hashlib.sha256(tomli_w.dumps(data).encode()).hexdigest() == ref["config_sha256"]
    assert out["config_sha256"] == config.digest()
    return {k: v for k, v in ref.items() if k != "config_sha256"}


def _amend_half_cells(out: dict, ref: dict) -> dict:
    """region --model implementation: the cells where the schedule rule changed."""
    from hiac_design import default_config, resolve
    from hiac_design.stage2.implementation import loop_period_map

    axis = resolve(default_config()).axes[0]
    ref = json.loads(json.dumps(ref))
    changed = 0
    for i, a in enumerate(ref["alpha"]):
        for j, dl in enumerate(ref["delta"]):
            N = round(dl / axis.ts)
            twice = round(2 * (1 - a) * N, 9)
            if twice % 2 == 1:  # a half-integer (1 − α)N
                rho = np.max(np.abs(np.linalg.eigvals(loop_period_map(axis.with_(N=N), a))))
                assert abs(out["spectral_radius"][i][j] - rho) <= 1e-9 * rho
                for key in ("spectral_radius", "margin", "verdict", "stable"):
                    ref[key][i][j] = out[key][i][j]
                changed += 1
    assert changed > 0
    return ref


def _independent_crosscheck(value: float) -> None:
    assert 0.0 < value <= 1e-12


def _amend_crosscheck(out: dict, ref: dict) -> dict:
    """Check the new cross-check (above) and return ``ref`` without the recorded one."""
    ref = json.loads(json.dumps(ref))
    if "crosscheck_error" in ref:
        assert ref["crosscheck_error"] == 0.0
        _independent_crosscheck(out["crosscheck_error"])
        assert out["crosscheck_method"].startswith("Hamiltonian")
        del ref["crosscheck_error"]
    if "checks" in ref:
        old = next(c for c in ref["checks"] if c["name"] == OLD_CROSSCHECK)
        new = next(c for c in out["checks"] if c["name"] == NEW_CROSSCHECK)
        assert old["value"] == 0.0 and new["passed"] and new["status"] == "pass"
        _independent_crosscheck(new["value"])
        i = ref["checks"].index(old)
        ref["checks"][i] = {**old, "name": NEW_CROSSCHECK, "value": new["value"]}
    return ref


# The implementation certificate's P per grid point now solves the discrete Lyapunov
# equation ΨᵀPΨ − P = −I (an LMI only where that P fails its check) instead of an LMI at
# every point: the same verdicts, another valid P, so another margin (3x faster sign-off).
# The nominal LMI certificate's value is the margin read off its P: not unique either.
CERTIFICATE_CHECKS = ("discrete Lyapunov certificate, implementation model",
                      "discrete Lyapunov certificate over the box's corners",
                      "LMI certificate, nominal model")


def _amend_certificate(out: dict, ref: dict) -> dict:
    """Check the new certificate independently and return ``ref`` with its P and margin."""
    from hiac_design import default_config, resolve
    from hiac_design.stage2.implementation import period_map_homogeneous

    ref = json.loads(json.dumps(ref))
    if "P" in ref and out.get("model") == "implementation":
        assert out["certified"] == ref["certified"] is True
        assert ref["method"].endswith("(LMI)") and "Lyapunov equation" in out["method"]
        axis = resolve(default_config()).axes[0]
        for P, k in zip(out["P"], out["grid"], strict=True):  # a Lyapunov function each
            P = np.asarray(P)
            Psi = period_map_homogeneous(axis.with_(Gm=float(k)), out["alpha"])
            assert np.linalg.eigvalsh(P).min() > 0
            assert np.linalg.eigvalsh(Psi.T @ P @ Psi - P).max() < 0
        assert 0 < out["margin"] < 1 and out["contraction"] == pytest.approx(
            1 - out["margin"], abs=1e-15)
        for key in ("P", "method", "margin", "contraction"):  # verified above, not matched
            del ref[key]
    if "P" in ref and out.get("model") == "nominal":
        _verify_nominal_certificate(out)
        for key in ("P", "margin"):  # verified, not matched
            del ref[key]
    for c in ref.get("checks", []):
        if c["name"] in CERTIFICATE_CHECKS:
            new = next(x for x in out["checks"] if x["name"] == c["name"])
            assert new["status"] == c["status"] and new["passed"] == c["passed"]
            assert (new["value"] > 0) == (c["value"] > 0)
            del c["value"]  # the margin of a P that is not unique: its sign, not its digits
    return ref


def _verify_nominal_certificate(out: dict) -> None:
    """The nominal certificate's P (an LMI's solution: not unique, its digits follow the
    solver's path) by its defining property: at each vertex of the box, P ≻ 0 and
    AᵀP + PA ≺ 0 for both modes of the switched system (48), rebuilt here."""
    from hiac_design import default_config, resolve
    from hiac_design.stage2.switched import switched_system

    cfg = default_config()
    design = resolve(cfg)
    assert out["certified"] is True and out["margin"] > 0
    vertices = out["box"]["Gm"]
    assert len(out["P"]) == len(vertices)
    for P, k in zip(out["P"], vertices, strict=True):
        P = np.asarray(P)
        assert np.allclose(P, P.T, rtol=0, atol=1e-12 * np.abs(P).max())
        # P spans ten decades in the model's coordinates: decide the signs on D·D with
        # D = diag(P)^-½ (a congruence keeps them, Sylvester) so round-off cannot decide them
        D = np.diag(1 / np.sqrt(np.diag(P)))
        assert np.linalg.eigvalsh(D @ P @ D).min() > 1e-9
        s = switched_system(design.target, cfg.environment.with_stiffness(k), cfg.inner_loop)
        for A in (s.A_i, s.A_a):
            L = D @ (A.T @ P + P @ A) @ D
            # what round-off can do to L: a bound on the error of the products (Higham 3.5)
            err = 2 * len(P) * np.finfo(float).eps * np.linalg.norm(
                np.abs(D @ A.T) @ np.abs(P @ D), 2) * 2
            assert np.linalg.eigvalsh(L).max() < -err


def _numbers(obj) -> list[float]:
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return []
    if isinstance(obj, Number):
        return [float(obj)]
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in _numbers(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in _numbers(v)]
    return []


def _compare(new, ref, path: str, scale: float, record: list | None = None) -> None:
    """Compare ``new`` with the recorded ``ref`` (rules in the module docstring); each
    number compared by value is appended to ``record`` as (path, recorded value, tolerance)."""
    if isinstance(ref, dict):
        assert isinstance(new, dict), path
        missing = set(ref) - set(new)
        assert not missing, f"{path}: keys {sorted(missing)} are no longer printed"
        for k, v in ref.items():
            if k in PROSE:
                continue
            sub = max((abs(x) for x in _numbers(v)), default=0.0)
            _compare(new[k], v, f"{path}.{k}", sub, record)
    elif isinstance(ref, list):
        assert isinstance(new, list) and len(new) == len(ref), f"{path}: length changed"
        for i, (a, b) in enumerate(zip(new, ref, strict=True)):
            _compare(a, b, f"{path}[{i}]", scale, record)
    elif isinstance(ref, bool) or ref is None or isinstance(ref, str):
        assert new == ref, f"{path}: {new!r} != {ref!r}"
    else:
        assert isinstance(new, Number) and not isinstance(new, bool), f"{path}: {new!r}"
        if abs(ref) < ROUNDOFF:  # round-off (or an exact zero): a bound, not a value
            bound = max(ROUNDOFF_BOUND, RTOL * scale)
            assert abs(new) < bound, f"{path}: {new!r} is not below {bound:g}"
        else:
            tol = RTOL * max(abs(ref), scale, 1e-300)
            assert abs(new - ref) <= tol, f"{path}: {new!r} != {ref!r}"
            if record is not None:
                record.append((path, float(ref), tol))


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_cli_numbers_unchanged(name, capsys, tmp_path):
    argv = list(COMMANDS[name])
    if argv[0] == "signoff":
        argv[1] = str(_nominal_only(Path(argv[1]), tmp_path))
        argv += ["-o", str(tmp_path / "out")]
    code = main([*argv, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == EXIT.get(name, 0)
    ref = json.loads((GOLDEN / f"{name}.json").read_text())
    if name == "tune":
        assert ref["ipopt_status"] == "Maximum_Iterations_Exceeded"
        assert out["usable"] is True
        assert out["worst_J2"] <= ref["worst_J2"] <= out["baseline_worst_J2"]
        assert out["all_stable"]
        ref = {k: v for k, v in ref.items() if k not in TUNED}
    ref = _amend_crosscheck(out, ref)
    ref = _amend_certificate(out, ref)
    if argv[0] == "signoff":
        from hiac_design import load_config

        ref = _amend_digest(out, ref, load_config(argv[1]))
    if name == "region_implementation":
        ref = _amend_half_cells(out, ref)
    if name == "certify_nominal":
        # The recorded decay-rate bound left out the time scaling the LMI is solved in (it
        # was λ_min/(2‖P‖) in time scaled by ‖Â‖); the bound P implies in seconds is that
        # times the scaling. tests/test_certify.py derives it again from P and the
        # transformation; here: the same certificate, a bound in s⁻¹ that is larger.
        assert out["decay_rate_bound"] > 100 * ref["decay_rate_bound"]
        ref = {k: v for k, v in ref.items() if k != "decay_rate_bound"}
    if argv[0] == "signoff":  # checks that do not apply are now listed too (not applicable)
        known = {c["name"] for c in ref["checks"]}
        listed = [c for c in out["checks"] if c["name"] in known]
        assert all(c["status"] == "not applicable" for c in out["checks"]
                   if c["name"] not in known)
        out = {**out, "checks": listed}
    record: list = []
    _compare(out, ref, "", 0.0, record)
    assert _on_roundoff_or_certificates(record) == []
    if argv[0] == "signoff":  # the written report carries the same checks
        written = json.loads((tmp_path / "out" / "report.json").read_text())
        _compare({"checks": out["checks"]}, {"checks": ref["checks"]}, "", 0.0)
        assert [c for c in written["checks"] if c["name"] in known] == out["checks"]


def _on_roundoff_or_certificates(record: list) -> list[str]:
    """The by-value comparisons of a value below ROUNDOFF or of a certificate's P: there
    must be none."""
    return [f"{p} = {v!r}" for p, v, _ in record
            if abs(v) < ROUNDOFF or re.search(r"\.P(\[|$)", p)]


def test_no_comparison_on_roundoff_or_certificates():
    """Statically over every recorded file: with the certificates' P removed as the
    amendments remove them, no number below ROUNDOFF is compared by value (count: zero)."""
    listed = []
    for path in sorted(GOLDEN.glob("*.json")):
        ref = json.loads(path.read_text())
        ref.pop("P", None)  # verified by its defining property (_amend_certificate)
        record: list = []
        _compare(ref, ref, "", 0.0, record)
        listed += [f"{path.stem}{x}" for x in _on_roundoff_or_certificates(record)]
    print(f"golden comparisons on round-off or a certificate's P: {len(listed)}")
    assert listed == []
    # the listing itself is not vacuous
    assert _on_roundoff_or_certificates([(".are_residual", 2e-11, 2e-20),
                                         (".P[0][0][0]", 5.8e9, 5.8)]) != []


def test_golden_comparison_can_fail():
    """The comparison is not vacuous: a change in the 10th digit, a missing key or a flipped
    verdict are each caught."""
    ref = json.loads((GOLDEN / "cost.json").read_text())
    for bad in ({**ref, "J2": ref["J2"] * (1 + 1e-8)}, {k: v for k, v in ref.items()
                                                       if k != "J2"},
                {**ref, "stable": not ref["stable"]}):
        with pytest.raises(AssertionError):
            _compare(bad, ref, "", 0.0)
    assert np.isfinite(ref["J2"])
    # round-off is held to a bound: its own digits pass, a residual grown past it does not
    lqr = json.loads((GOLDEN / "lqr.json").read_text())
    _compare({**lqr, "are_residual": lqr["are_residual"] * 3}, lqr, "", 0.0)
    with pytest.raises(AssertionError):
        _compare({**lqr, "are_residual": 1e-6}, lqr, "", 0.0)


def test_cost_names_the_target_that_ran(tmp_path, capsys):
    """cost --alpha 0.5 names its target and where it came from: without [target] the LQR
    target (27) of the configured environment, with its values (the LQR computed again
    here); with [target], the file that holds it."""
    import json

    from hiac_design import load_config, lqr_target
    from hiac_design.cli import main

    lqr = tmp_path / "lqr.toml"
    lqr.write_text("[switching]\nduty_cycle = 0.5\n")
    assert main(["cost", str(lqr), "--alpha", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["target"]
    cfg = load_config(lqr)
    t = lqr_target(cfg.environment, cfg.adaptation).target.as_target()
    assert out["source"].startswith("LQR-optimal (27) for k_e = 150 N/m")
    assert abs(out["damping"] - float(t.damping[0, 0])) <= 1e-12 * out["damping"]
    assert abs(out["stiffness"] - float(t.stiffness[0, 0])) <= 1e-12 * out["stiffness"]
    fixed = tmp_path / "fixed.toml"
    fixed.write_text("[target]\ninertia = 1.0\ndamping = 4.0\nstiffness = 10.0\n"
                     "reference_stiffness = 5.0\n")
    assert main(["cost", str(fixed), "--alpha", "0.5"]) == 0
    text = capsys.readouterr().out
    assert f"target: [target] of {fixed}: H_d = 1, C_d = 4, K_d = 10, K'_d = 5" in text
