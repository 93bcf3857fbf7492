"""Benchmark: 21 Panda runs of stage 2 in MuJoCo's threaded rollout against the native plant.

    python benchmarks/mujoco_rollout.py [--quick]

``examples/panda.toml`` (the Section 5 pose, the soft object's target), 21 environments from
20 to 1500 N/m at the design's α, 10 s each (``--quick``: 2 s), noise off, attached contact.
Both engines run the same controller in the same loop (:func:`hiac_design.robots.loop.
run_robot`); only the plant differs: the native one is the URDF's compiled casadi model (its
one-time compile timed apart), MuJoCo's is ``mujoco.rollout`` on a thread pool of the
machine's cores. The baseline is the native run measured in this run.

The bound: the MuJoCo run's own models are rolled out once more over the whole horizon in one
``rollout`` call, open loop (zero torque, gravity off, so the robot stays where it starts at
the same cost per step). That is the stepping alone, with no controller and no Python between
samples: no placement of the controller (a C callback, a plugin) makes the run faster than
it, so ``native_s / stepping_only_s`` bounds the speedup any MuJoCo run of this accuracy can
reach. Final line: one JSON object with the times, the ratio, the bound and the largest
relative J2 difference.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time
from pathlib import Path

import numpy as np

from hiac_design import load_config, resolve
from hiac_design.design import robot_of
from hiac_design.robots import mujoco_engine


def _keep_plants(kept: list) -> None:
    """Keep every MuJoCo plant built from now on (to roll out its models once more)."""
    init = mujoco_engine.MujocoPlant.__init__

    def wrapped(self, *args, **kwargs):
        init(self, *args, **kwargs)
        kept.append(self)

    mujoco_engine.MujocoPlant.__init__ = wrapped


def stepping_only(plant, horizon: float) -> float:
    """Seconds MuJoCo takes to step ``plant``'s models over ``horizon`` in one call, open loop."""
    nstep = round(horizon / plant.h)
    models = [copy.copy(m) for m in plant.models]
    for m in models:
        m.opt.gravity[:] = 0.0
    ctrl = np.zeros((len(models), nstep, models[0].nu))
    t0 = time.perf_counter()
    plant._pool.rollout(models, plant.datas, plant.state.copy(), ctrl, nstep=nstep)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="2 s runs")
    args = ap.parse_args()
    horizon = 2.0 if args.quick else 10.0
    cfg = load_config(Path(__file__).resolve().parents[1] / "examples" / "panda.toml")
    design = resolve(cfg)
    setup = robot_of(cfg.robot)
    axis = design.axes[0]
    ks = np.linspace(20.0, 1500.0, 21)

    def run(engine: str, h: float):
        return setup.with_(engine=engine).simulate(axis, stiffness=ks,
                                                   alphas=[design.alpha_snapped], horizon=h)

    t0 = time.perf_counter()
    run("native", 1.0)  # compiles the native plant once (cached for the process)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    native = run("native", horizon)
    native_s = time.perf_counter() - t0
    plants: list = []
    _keep_plants(plants)
    t0 = time.perf_counter()
    mj = run("mujoco", horizon)
    mujoco_s = time.perf_counter() - t0
    stepping_s = stepping_only(plants[-1], horizon)
    both = native.stable & mj.stable
    rel = float(np.max(np.abs(mj.J2[both] / native.J2[both] - 1))) if both.any() else None
    print(json.dumps({"benchmark": "mujoco_rollout", "runs": int(ks.size),
                      "horizon_s": horizon, "threads": os.cpu_count(),
                      "native_s": round(native_s, 3), "native_compile_s": round(compile_s, 3),
                      "mujoco_s": round(mujoco_s, 3),
                      "speedup": round(native_s / mujoco_s, 3),
                      "mujoco_stepping_only_s": round(stepping_s, 3),
                      "speedup_bound": round(native_s / stepping_s, 3),
                      "max_relative_J2_difference": rel}))


if __name__ == "__main__":
    main()
