"""Benchmark: the robot's stability map from its own period map, against 2 s runs of it.

    python benchmarks/robot_floquet.py [--panda]

The two-link arm of Table I without Coulomb friction (noise off), the embedded default's
implementation settings (1 kHz, δ = 20 ms, d = 6, L_p = 1e6), Table II's LQR targets: 21 α x 3
environments (20, 150, 1000 N/m) x 7 poses (the start point (−0.9, 0.5) m and six more along
X, 5 cm apart) = 441 cells. Each cell decided two ways, in this run:

- the baseline: today's verdict, a 2 s run of the robot per cell judged by its growth test
  (:meth:`hiac_design.robots.setup.RobotSetup.simulate`, every cell of a pose in one batch);
- ρ_robot by algorithmic differentiation (:mod:`hiac_design.robots.floquet_ad`: Newton's
  fixed point and the monodromy matrix, every cell of a pose in one batch), compiled -O1;
  its compile is timed apart and reported, with the speedup with it included, in two fresh
  processes sharing one empty compile cache: the first compiles (``cold_…``), the second
  loads the machine code the first cached (the unprefixed keys; ``speedup`` is the second's,
  its load included).

The finite-difference route (central differences on the runner) is computed on the same cells
as the check of the AD route: their largest relative difference in ρ_robot is printed.
``--panda``: the Panda of examples/panda.toml too, by central differences (its only route)
against its 2 s runs, 21 α x 3 environments at its poses. Final line: one JSON object with
the times, the ratio and the routes' agreement.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hiac_design import default_config, load_config, resolve
from hiac_design.robots import TwoLinkArm
from hiac_design.robots.setup import RobotSetup

TABLE_II_LQR = {20.0: (17.48, 154.36, 48.95), 150.0: (12.27, 79.13, 38.13),
                1000.0: (4.90, 14.89, 8.84)}
ALPHAS = np.arange(21) / 20


def arm_map(*, poses: int = 7):
    setup = RobotSetup.of(TwoLinkArm(joint_coulomb_friction=0.0), start=(-0.9, 0.5))
    axis = resolve(default_config()).axes[0]
    ks = np.repeat(list(TABLE_II_LQR), ALPHAS.size)
    al = np.tile(ALPHAS, len(TABLE_II_LQR))
    tg = tuple(np.array([(1.0, *TABLE_II_LQR[k]) for k in ks]).T)
    qs = [setup.robot.inverse_kinematics([-0.9 + 0.05 * i, 0.5]) for i in range(poses)]

    t0 = time.perf_counter()
    runs = [setup.with_(q0=q).simulate(axis, stiffness=ks, alphas=al, targets=tg,
                                       horizon=2.0) for q in qs]
    runs_s = time.perf_counter() - t0
    # the AD route's compile (-O1, once per process and settings), timed apart as the
    # runs' plant compile is by benchmarks/robot_map.py: one cell, at the first pose
    t0 = time.perf_counter()
    setup.floquet(axis, stiffness=ks[:1], alphas=al[:1], targets=tuple(t[:1] for t in tg),
                  route="ad", q0=qs[0], jit="-O1")
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    ad = [setup.floquet(axis, stiffness=ks, alphas=al, targets=tg, route="ad", q0=q,
                        jit="-O1") for q in qs]
    ad_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    fd = [setup.floquet(axis, stiffness=ks, alphas=al, targets=tg, route="fd", q0=q)
          for q in qs]
    fd_s = time.perf_counter() - t0
    rho_ad = np.concatenate([r.spectral_radius for r in ad])
    rho_fd = np.concatenate([r.spectral_radius for r in fd])
    stable_ad = np.concatenate([r.stable for r in ad])
    stable_run = np.concatenate([r.stable for r in runs])
    return {"cells": int(rho_ad.size), "runs_2s_s": round(runs_s, 3),
            "ad_s": round(ad_s, 3), "ad_compile_s": round(compile_s, 3), "fd_s": round(fd_s, 3),
            "speedup_ad": round(runs_s / ad_s, 2),
            "speedup_ad_with_compile": round(runs_s / (ad_s + compile_s), 2),
            "speedup_fd": round(runs_s / fd_s, 2),
            "routes_max_relative_difference": float(np.max(np.abs(rho_fd / rho_ad - 1))),
            "cells_the_2s_run_calls_stable_but_rho_robot_does_not":
                int(np.sum(stable_run & ~stable_ad))}


def panda_map():
    cfg = load_config(Path(__file__).resolve().parents[1] / "examples" / "panda.toml")
    design = resolve(cfg)
    setup = design.robot
    axis = design.axes[0]
    ks = np.repeat([20.0, float(axis.Gm), 1500.0], axis.N + 1)
    al = np.tile(np.arange(axis.N + 1) / axis.N, 3)
    qs = [p.q0 for p in design.robot_poses.poses]
    t0 = time.perf_counter()
    for q in qs:
        setup.with_(q0=np.asarray(q)).simulate(axis, stiffness=ks, alphas=al, horizon=2.0)
    runs_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for q in qs:
        setup.floquet(axis, stiffness=ks, alphas=al, route="fd", q0=q)
    fd_s = time.perf_counter() - t0
    return {"panda_cells": int(ks.size * len(qs)), "panda_runs_2s_s": round(runs_s, 3),
            "panda_fd_s": round(fd_s, 3), "panda_speedup_fd": round(runs_s / fd_s, 2)}


def _in_a_process(cache: str, poses: int) -> dict:
    """:func:`arm_map` in a fresh Python process whose compile cache is ``cache``."""
    env = {**os.environ, "HIAC_DESIGN_CACHE": cache}
    got = subprocess.run([sys.executable, __file__, "--one-process", "--poses", str(poses)],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(got.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--panda", action="store_true", help="the Panda too (slow)")
    ap.add_argument("--poses", type=int, default=7)
    ap.add_argument("--one-process", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one_process:
        print(json.dumps(arm_map(poses=args.poses)))
        return
    # the first process compiles into an empty cache (cold), the second loads it (warm)
    with tempfile.TemporaryDirectory() as cache:
        cold = _in_a_process(cache, args.poses)
        warm = _in_a_process(cache, args.poses)
    out = {"benchmark": "robot_floquet", **warm,
           **{f"cold_{k}": v for k, v in cold.items() if k != "cells"}}
    if args.panda:
        out.update(panda_map())
    # the claim: in a second process, the period map, its compile (a cache load) included,
    # against the 2 s runs of the same cells
    out["speedup"] = out["speedup_ad_with_compile"]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
