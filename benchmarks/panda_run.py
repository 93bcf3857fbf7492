"""Benchmark: Franka Panda runs (stage 2 of Section 5), seconds per simulated run-second.

    python benchmarks/panda_run.py

A batch of 21 runs (α = 0, 0.05, …, 1 on the soft object, 2 s each, the settings of
examples/panda.toml) on the compiled, batched dynamics (casadi, one call per step for the
batch; the one-time compile is timed separately), against the baseline measured in the same
run: the same runs through Pinocchio run by run (3 of the 21, which costs the same per
run-second). Final line: one JSON object with ``speedup`` (baseline / batched, per run-second).
"""

from __future__ import annotations

import json
import time

import numpy as np

from hiac_design import default_config, resolve
from hiac_design.robots.setup import RobotSetup
from hiac_design.robots.simulate import Runs, simulate_robot
from hiac_design.robots.urdf import UrdfRobot


def main() -> None:
    panda = UrdfRobot.packaged("panda")
    q0 = panda.inverse_kinematics([0.36, 0.0, 0.08])
    U, V, z0 = np.array([[0.0, 0.0], [0.0, -1.0]]), np.array([-0.05, 0.05]), np.ones(2)
    horizon = 2.0
    axis = resolve(default_config()).axes[0].with_(
        Hd=1.0, Cd=46.62, Kd=618.03, Kd_ref=529.70, Lp=2000.0, Lv=62.61, Hm=0.1, Cm=2.0,
        force_delay_samples=1, Ur=U, Vr=V, z0=z0)

    def setup(robot):
        return RobotSetup.of(robot, q0=q0, task_axis="z").with_(rk4_steps=2)

    alphas = np.arange(21) / 20
    t0 = time.perf_counter()
    panda.compiled(jit=True)  # the one-time compile (per process)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    fast = simulate_robot(setup(panda), axis, Runs([500.0] * 21, alphas, horizon))
    batch_s = time.perf_counter() - t0
    slow_robot = UrdfRobot.packaged("panda")
    slow_robot._m["casadi"] = slow_robot._m["casadi_jit"] = None  # the library, run by run
    t0 = time.perf_counter()
    slow = simulate_robot(setup(slow_robot), axis, Runs([500.0] * 3, alphas[:3], horizon))
    base_s = time.perf_counter() - t0
    assert np.allclose(fast.J2[:3], slow.J2, rtol=1e-9, equal_nan=True)
    per_fast, per_slow = batch_s / (21 * horizon), base_s / (3 * horizon)
    out = {"batched_seconds_per_run_second": per_fast,
           "run_by_run_seconds_per_run_second": per_slow, "speedup": per_slow / per_fast,
           "compile_seconds": compile_s, "batch21_seconds": batch_s}
    print(f"Panda, batch of 21: {per_fast:.4f} s per run-second (compile {compile_s:.1f} s "
          f"once); run by run through Pinocchio {per_slow:.3f}: {out['speedup']:.0f}x")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
