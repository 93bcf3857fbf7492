"""The resolved design: each decision taken once, and the n-DOF policy everywhere α* is used.

Independent references: the number of calls of the α* engine (counted by a wrapper); per-axis
α* from the sample-by-sample loop (J2) and the loop-built period maps (ρ), not the evaluator.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiac_design import Design, load_config, parse_config, resolve, run_signoff
from hiac_design.cli import main
from hiac_design.stage2 import duty_map as duty_map_module
from hiac_design.stage2.implementation import loop_period_map, simulate_loop
from hiac_design.stage2.switched import DEFAULT_TOL

from .conftest import TWO_DOF_TOML

ROOT = Path(__file__).resolve().parents[1]
TWO_DOF_OPTIMAL = TWO_DOF_TOML + '[switching]\nperiod = 0.02\nduty_cycle = "optimal"\n'


@pytest.fixture
def count_alpha_star(monkeypatch):
    calls = []
    real = duty_map_module.optimal_alpha

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(duty_map_module, "optimal_alpha", counted)
    return calls


@pytest.mark.parametrize("config", ["optimal.toml", "default.toml"])
def test_one_signoff_resolves_alpha_star_once(count_alpha_star, config):
    """α* is used by the duty cycle itself ("optimal") and by the α check; it is computed
    once per sign-off either way."""
    report = run_signoff(load_config(ROOT / "examples" / config))
    assert len(count_alpha_star) == 1
    assert any(c.name.startswith("chosen α") for c in report.checks)


def test_lazy_design_computes_nothing_it_does_not_need(count_alpha_star):
    d = resolve(load_config(ROOT / "examples" / "optimal.toml"))
    assert isinstance(d, Design)
    _ = d.target, d.axes, d.lqr
    assert not count_alpha_star
    a = d.alpha
    assert d.alpha == a and d.alpha_choice.alpha_opt == a
    assert len(count_alpha_star) == 1


def _loop_alpha_star(axis, horizon):
    """α* of one axis from the loop alone: J2 by simulate_loop, stability by the eigenvalues
    of the loop-built period map."""
    N = axis.N
    best, best_J = None, np.inf
    for j in range(N + 1):
        a = j / N
        rho = np.max(np.abs(np.linalg.eigvals(loop_period_map(axis, a))))
        if rho >= 1 - DEFAULT_TOL:
            continue
        J = simulate_loop(axis, a, horizon=horizon).J2
        if best_J > J:
            best, best_J = a, J
    return best


def _total_loop_alpha_star(axes, horizon):
    N = axes[0].N
    best, best_J = None, np.inf
    for j in range(N + 1):
        a = j / N
        if any(np.max(np.abs(np.linalg.eigvals(loop_period_map(ax, a)))) >= 1 - DEFAULT_TOL
               for ax in axes):
            continue
        J = sum(simulate_loop(ax, a, horizon=horizon).J2 for ax in axes)
        if best_J > J:
            best, best_J = a, J
    return best


@pytest.fixture(scope="module")
def two_dof():
    return resolve(parse_config(TWO_DOF_OPTIMAL))


def test_two_dof_alpha_star_per_axis_and_common(two_dof):
    """Each axis' α* and the common α* (one schedule, least total J2, stable on every axis)
    equal the loop's; the two axes' optima differ, so axis 0 alone would be wrong."""
    choice = two_dof.alpha_choice
    per_axis = [_loop_alpha_star(ax, two_dof.horizon) for ax in two_dof.axes]
    assert choice.alpha_opt_per_axis == pytest.approx(per_axis, abs=1e-12)
    assert per_axis[0] != per_axis[1]
    assert choice.alpha_opt == pytest.approx(_total_loop_alpha_star(two_dof.axes, 2.0))
    assert two_dof.alpha == choice.alpha_opt


def test_two_dof_cli_reports_every_axis(capsys, tmp_path, two_dof):
    p = tmp_path / "two.toml"
    p.write_text(TWO_DOF_OPTIMAL)
    choice = two_dof.alpha_choice
    # cost: the common α, every axis' α*, J2 and ρ per axis
    assert main(["cost", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["alpha"] == pytest.approx(choice.alpha_opt)
    assert out["alpha_opt_per_axis"] == pytest.approx(list(choice.alpha_opt_per_axis))
    assert len(out["J2_per_axis"]) == 2
    assert out["J2"] == pytest.approx(sum(out["J2_per_axis"]), rel=1e-12)
    assert out["spectral_radius"] == pytest.approx(max(out["spectral_radius_per_axis"]))
    # certify: every axis is certified at the common α
    code = main(["certify", str(p), "--model", "implementation", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == (0 if out["certified"] else 1)
    assert [a["axis"] for a in out["axes"]] == [0, 1]
    assert out["alpha_opt_per_axis"] == pytest.approx(list(choice.alpha_opt_per_axis))
    # per-axis engines refuse, with the reason, instead of using axis 0
    for argv in (["duty-map"], ["simulate"], ["tune"]):
        assert main([*argv, str(p)]) == 2
        err = capsys.readouterr().err
        assert "per axis" in err and "2 axes" in err and "Traceback" not in err
