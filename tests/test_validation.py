"""Bad input gets a clear error, never a wrong number.

Each case asserts the exception type (and its built-in base) and that the message names the
parameter: a parameter object built directly names its constructor's argument
(``damping``), the configuration names the key (``environment.damping``); the same input
through the CLI exits 2 with one stderr line and no traceback.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from hiac_design import (
    Adaptation,
    ConfigError,
    Environment,
    Implementation,
    InnerLoop,
    ParameterError,
    ShapeError,
    SolverError,
    Switching,
    Target,
    lqr_target,
    parse_config,
)
from hiac_design.cli import main

from .conftest import TWO_DOF_TOML

GOOD_AD = {"virtual_inertia": 1.0, "Q1": 1.0, "Q2": 3e4, "R": 1.0, "U": -0.5, "V": 0.3}

# (constructor, kwargs, exception type, key named in the message)
CASES = [
    ("non-finite", lambda: Environment(0.1, float("nan"), 150.0), ParameterError,
     "damping"),
    ("inf", lambda: Environment(0.1, 1.0, float("inf")), ParameterError,
     "stiffness"),
    ("shape", lambda: Environment(np.eye(2) * 0.1, 1.0, np.eye(2)), ShapeError,
     "damping"),
    ("inertia not psd", lambda: Environment(-0.1, 1.0, 1.0), ParameterError,
     "inertia"),
    ("Q1 asymmetric", lambda: Adaptation(**{**GOOD_AD, "virtual_inertia": np.eye(2),
                                            "Q1": [[1, 2], [0, 1]], "Q2": np.eye(2),
                                            "R": np.eye(2), "V": [[1.0], [0.0]]}),
     ParameterError, "Q1"),
    ("R not pd", lambda: Adaptation(**{**GOOD_AD, "R": 0.0}), ParameterError, "R"),
    ("Q2 not psd", lambda: Adaptation(**{**GOOD_AD, "Q2": -1.0}), ParameterError,
     "Q2"),
    ("H_d not pd", lambda: Adaptation(**{**GOOD_AD, "virtual_inertia": -1.0}), ParameterError,
     "virtual_inertia"),
    ("VtV singular", lambda: Adaptation(**{**GOOD_AD, "U": -np.eye(2), "V": [[1.0, 2.0]]}),
     ParameterError, "V"),
    ("K0 shape", lambda: Adaptation(**GOOD_AD, K0=[[1.0, 2.0]]), ShapeError, "K0"),
    ("Lv not pd", lambda: InnerLoop(1e6, -500.0), ParameterError, "Lv"),
    ("alpha > 1", lambda: Switching(0.02, 1.5), ParameterError, "switching.duty_cycle"),
    ("alpha < 0", lambda: Switching(0.02, -0.1), ParameterError, "switching.duty_cycle"),
    ("alpha word", lambda: Switching(0.02, "best"), ParameterError, "switching.duty_cycle"),
    ("delta <= 0", lambda: Switching(0.0, 0.5), ParameterError, "switching.period"),
    ("delay < 0", lambda: Implementation(force_delay_samples=-1), ParameterError,
     "implementation.force_delay_samples"),
    ("m_hat <= 0", lambda: Implementation(inertia_estimate=0.0), ParameterError,
     "implementation.inertia_estimate"),
    ("target H_d", lambda: Target(0.0, 4.0, 10.0, 5.0), ParameterError, "inertia"),
    ("bool", lambda: Environment(True, 1.0, 1.0), ParameterError, "inertia"),
    ("text", lambda: Environment("heavy", 1.0, 1.0), ParameterError, "inertia"),
]


@pytest.mark.parametrize(("label", "make", "exc", "key"), CASES, ids=[c[0] for c in CASES])
def test_invalid_parameters_raise_named_errors(label, make, exc, key):
    with pytest.raises(exc) as info:
        make()
    assert key in str(info.value)
    assert info.value.parameter == key
    assert isinstance(info.value, ValueError)


# the same bad values through the configuration: the error names the dotted key
TOML_CASES = [
    ("[environment]\ndamping = nan\n", "environment.damping"),
    ("[environment]\ninertia = -0.1\n", "environment.inertia"),
    ("[adaptation]\nR = 0.0\n", "adaptation.R"),
    ("[adaptation]\nQ2 = -1.0\n", "adaptation.Q2"),
    ("[inner_loop]\nLv = -500.0\n", "inner_loop.Lv"),
    ("[target]\ninertia = 0.0\ndamping = 4.0\nstiffness = 10.0\n"
     "reference_stiffness = 5.0\n", "target.inertia"),
    ("[adaptation.exploration]\namplitudes = [1.0]\nfrequencies = [-1.0]\n",
     "adaptation.exploration.frequencies"),
]


@pytest.mark.parametrize(("text", "key"), TOML_CASES, ids=[c[1] for c in TOML_CASES])
def test_the_configuration_names_the_key(text, key):
    with pytest.raises(ParameterError) as info:
        parse_config(text)
    assert info.value.parameter == key
    assert str(info.value).startswith(f"{key}: ")


def test_lqr_refuses_unstable_reference_generator():
    ad = Adaptation(**{**GOOD_AD, "U": 0.5})
    with pytest.raises(ParameterError, match=r"adaptation\.U.*Hurwitz"):
        lqr_target(Environment(0.1, 1.0, 150.0), ad)


def test_solve_are_refuses_unstabilisable_system():
    from hiac_design import solve_are

    with pytest.raises(SolverError) as info:
        solve_are(np.eye(2), np.zeros((2, 1)), np.eye(2), np.eye(1))
    assert isinstance(info.value, ArithmeticError)


# TOML snippets: (text, key that must be named)
BAD_TOML = [
    ("[environment]\nstifness = 150.0\n", "stifness"),
    ("[enviroment]\nstiffness = 150.0\n", "enviroment"),
    ("[environment]\nstiffness = nan\n", "stiffness"),
    ("[adaptation]\nR = 0.0\n", "R"),
    ("[adaptation]\nQ2 = -5.0\n", "Q2"),
    ("[adaptation]\nexploration = { amplitudes = [1.0], frequencies = [1.0], phase = [0] }\n",
     "adaptation.exploration.phase"),
    ("[switching]\nduty_cycle = 1.2\n", "switching.duty_cycle"),
    ("[switching]\nperiod = 0.0205\n", "switching.period"),
    ("[implementation]\nforce_delay_samples = -2\n", "implementation.force_delay_samples"),
    ("[implementation]\ninertia_estimate = 0.0\n", "implementation.inertia_estimate"),
    ("[implementation]\ndesired_integrator = \"rk4\"\n", "implementation.desired_integrator"),
    ("[target]\ninertia = 1.0\n", "target"),
    ("[duty_map]\ndesired_stiffness = { start = 10.0, stop = 170.0, step = 1 }\n",
     "duty_map.desired_stiffness.step"),
    ("[environment\n", "config"),
    ("[adaptation]\nvirtual_inertia = 0.05\n[environment]\ninertia = -0.06\n",
     "inertia"),
    ("[adaptation]\nvirtual_inertia = -1.0\n", "virtual_inertia"),
    ("[adaptation]\nU = [[-0.5, 0.0], [0.0, -0.5]]\nV = [[0.3, 0.3]]\n", "V"),
    ("[adaptation]\nK0 = [[1.0, 2.0]]\n", "K0"),
    ("[inner_loop]\nLv = -500.0\n", "Lv"),
    ("[target]\ninertia = 0.0\ndamping = 4.0\nstiffness = 10.0\nreference_stiffness = 5.0\n",
     "inertia"),
    ("[environment]\ninertia = true\n", "inertia"),
    (TWO_DOF_TOML.replace("Q1 = [[1.0, 0.0], [0.0, 1.0]]", "Q1 = [[1.0, 2.0], [0.0, 1.0]]"),
     "Q1"),
]


@pytest.mark.parametrize(("text", "key"), BAD_TOML)
def test_bad_toml_names_the_key(text, key):
    with pytest.raises(ParameterError) as info:
        parse_config(text)
    assert key in str(info.value)


@pytest.mark.parametrize(("text", "key"), BAD_TOML)
def test_cli_exits_2_with_one_line(tmp_path, capsys, text, key):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["lqr", str(path), "--json"])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert key in err
    assert "Traceback" not in err


def test_unknown_key_is_a_config_error():
    with pytest.raises(ConfigError):
        parse_config("[cost]\nhorizon = 2.0\nweight = 1.0\n")


@pytest.mark.parametrize("argv", [
    ["lqr", "/nonexistent/config.toml"],
    ["stiffness", "--desired", "-1"],
    ["stiffness", "--environment", "10", "--R", "0"],
    ["stiffness"],
    ["no-such-command"],
])
def test_console_script_no_traceback(argv):
    """The installed entry point, in a real process: exit 2, one line, no traceback."""
    proc = subprocess.run([sys.executable, "-m", "hiac_design.cli", *argv],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr
