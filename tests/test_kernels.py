"""The tuner's result does not depend on the BLAS kernel it runs on.

OpenBLAS picks its kernels by processor (Haswell on this kind of machine, older kernels on
older processors); ``OPENBLAS_CORETYPE`` forces one, and it must be set before numpy loads,
so each run here is a subprocess. The same ``tune`` (a 0.5 s horizon, two candidate periods)
must succeed under each kernel and give the same worst-case J2 to 1e-3 relative; before the
direct search and the log-space J2 it gave 7.21e-6 (IPOPT at its iteration limit, exit 1)
and 7.24e-6 / 7.44e-6 on the same machine.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

KERNELS = ("", "Sandybridge", "Prescott")  # "": the kernel OpenBLAS picks for this processor
pytestmark = pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"),
                                reason="the forced kernels are OpenBLAS's x86-64 ones")


def _tune(kernel: str, config) -> tuple[int, dict]:
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel}
    if not kernel:
        env.pop("OPENBLAS_CORETYPE")
    run = subprocess.run(
        [sys.executable, "-m", "hiac_design.cli", "tune", str(config), "--periods", "0.02,0.04",
         "--design-points", "2", "--check-points", "3", "--coarse", "2", "--json"],
        capture_output=True, text=True, env=env, timeout=600, check=False)
    return run.returncode, json.loads(run.stdout) if run.stdout.strip() else {}


def test_tune_is_the_same_under_every_kernel(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text("[cost]\nhorizon = 0.5\n")
    results = {k or "native": _tune(k, config) for k in KERNELS}
    for kernel, (code, out) in results.items():
        assert code == 0, f"{kernel}: tune exited {code}"
        assert out["usable"] and out["all_stable"], kernel
        assert out["worst_J2"] < out["baseline_worst_J2"], kernel
    worst = [out["worst_J2"] for _, out in results.values()]
    print({k: out["worst_J2"] for k, (_, out) in results.items()})
    assert max(worst) - min(worst) <= 1e-3 * min(worst)
    assert len({out["period"] for _, out in results.values()}) == 1
