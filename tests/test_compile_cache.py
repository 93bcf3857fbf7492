"""Compiled casadi code cached on disk (robots/environment.py ``compiled``): a second call,
in this process or another, loads the machine code instead of compiling it; what it loads
computes what casadi's own virtual machine computes; a stale or corrupt entry is rebuilt,
never loaded. The compiler's runs are counted by wrapping ``subprocess.run``."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import hiac_design.robots.environment as environment

pytestmark = pytest.mark.skipif(shutil.which(os.environ.get("CC") or "cc") is None,
                                reason="no C compiler: compiled() interprets, nothing cached")


def _function(scale: float = 1.0):
    import casadi as ca

    x, y = ca.SX.sym("x", 3), ca.SX.sym("y")
    return "toy", [x, y], [ca.sin(x) * y * scale + ca.dot(x, x), ca.cos(y) * x]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HIAC_DESIGN_CACHE", str(tmp_path / "cache"))
    runs = []
    real = subprocess.run

    def counted(argv, *a, **k):
        runs.append(argv[0])
        return real(argv, *a, **k)

    monkeypatch.setattr(environment.subprocess, "run", counted)
    return tmp_path / "cache", runs


def _values(f):
    x, y = np.array([0.1, -0.4, 2.0]), 0.7
    return [np.asarray(v, dtype=float) for v in f(x, y)]


def test_the_second_call_loads_what_the_first_compiled(cache):
    import casadi as ca

    folder, runs = cache
    name, ins, outs = _function()
    first = environment.compiled(name, ins, outs, True)
    assert runs == [environment._compiler()] and first.class_name() == "External"
    second = environment.compiled(name, ins, outs, True)
    assert len(runs) == 1  # loaded, not compiled again
    reference = ca.Function(name, ins, outs)  # casadi's virtual machine
    for a, b, c in zip(_values(first), _values(second), _values(reference), strict=True):
        np.testing.assert_allclose(a, c, rtol=1e-14, atol=1e-15)
        np.testing.assert_array_equal(a, b)
    assert len(list(folder.glob("toy-*.so"))) == 1 and len(list(folder.glob("*.sha256"))) == 1


def test_another_process_loads_it_without_a_compiler(cache, tmp_path):
    """A fresh Python process with the same cache and no compiler on its PATH still gets the
    compiled function (interpreted would be an SXFunction)."""
    folder, _ = cache
    environment.compiled(*_function(), True)
    code = ("import json, hiac_design.robots.environment as e, casadi as ca\n"
            "x, y = ca.SX.sym('x', 3), ca.SX.sym('y')\n"
            "f = e.compiled('toy', [x, y], [ca.sin(x) * y * 1.0 + ca.dot(x, x), "
            "ca.cos(y) * x], True)\n"
            "print(json.dumps(f.class_name()))\n")
    env = {**os.environ, "HIAC_DESIGN_CACHE": str(folder), "PATH": str(tmp_path / "empty")}
    got = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    assert json.loads(got.stdout.strip().splitlines()[-1]) == "External"


def test_a_corrupt_entry_is_rebuilt_never_loaded(cache):
    folder, runs = cache
    environment.compiled(*_function(), True)
    so = next(folder.glob("toy-*.so"))
    data = bytearray(so.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped bit in its machine code
    so.write_bytes(bytes(data))
    f = environment.compiled(*_function(), True)
    assert len(runs) == 2  # compiled again
    assert environment.hashlib.sha256(so.read_bytes()).hexdigest() == \
        so.with_suffix(".sha256").read_text()
    so.with_suffix(".sha256").write_text("0" * 64)  # a digest that names other bytes
    environment.compiled(*_function(), True)
    assert len(runs) == 3
    import casadi as ca

    for a, c in zip(_values(f), _values(ca.Function(*_function())), strict=True):
        np.testing.assert_allclose(a, c, rtol=1e-14, atol=1e-15)


def test_a_changed_function_is_compiled_anew(cache):
    """The key is the function's own expression graph: the same name with other arithmetic
    is another entry, never the old machine code."""
    import casadi as ca

    folder, runs = cache
    environment.compiled(*_function(1.0), True)
    g = environment.compiled(*_function(2.0), True)
    assert len(runs) == 2 and len(list(folder.glob("toy-*.so"))) == 2
    for a, c in zip(_values(g), _values(ca.Function(*_function(2.0))), strict=True):
        np.testing.assert_allclose(a, c, rtol=1e-14, atol=1e-15)


def test_without_a_compiler_it_interprets(cache, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    f = environment.compiled(*_function(), True)
    assert f.class_name() == "SXFunction"
