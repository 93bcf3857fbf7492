"""Benchmark: the full duty-cycle map of Section 4.3 by the fast exact evaluator against the
sample-by-sample loop, in the same run.

Map: k_d* ∈ [10, 170] (161 points), α on j/20, horizon 2 s at 1 kHz: 3381 cells. What is
timed on both sides is the map itself: for every cell the LQR target of its environment and
J2 (60). The fast side also decides every cell's stability verdict (the loop does not); the
exact spectral radii of all 3381 period maps, which the map computes only when asked
(``DutyMap.spectral_radius``), are timed separately and reported as ``rho_seconds``.

The fast map is run ``--repeats`` times after one warm-up call and its median is used. The
loop is timed on a seeded random subset of the cells and scaled to the full map (it would
take about a minute in full); the largest relative J2 error is taken over that subset.
Final JSON line: ``{"speedup": …, "max_rel_error": …, "seconds": …, …}``. ``--quick`` times
the loop on fewer cells.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from hiac_design import default_config, duty_map, lqr_target, resolve, simulate_loop


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    cfg = default_config()
    design = resolve(cfg)
    axis = design.one_axis("the duty-cycle map")

    def run():
        return duty_map(cfg.environment, cfg.adaptation, axis,
                        desired_stiffness=design.desired_stiffness, horizon=design.horizon)

    run()  # warm-up: imports, first-touch memory
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        dm = run()
        runs.append(time.perf_counter() - t0)
    fast_s = statistics.median(runs)
    t0 = time.perf_counter()
    rho = dm.spectral_radius
    rho_s = time.perf_counter() - t0
    cells = dm.J2.size

    rng = np.random.default_rng(20231130)
    n_sub = 20 if args.quick else 100
    picks = rng.choice(cells, n_sub, replace=False)
    t0 = time.perf_counter()
    errs = []
    for flat in picks:
        i, j = np.unravel_index(flat, dm.J2.shape)
        ke = dm.environment_stiffness[i]
        env = cfg.environment.with_stiffness(ke)
        target = lqr_target(env, cfg.adaptation, crosscheck=False).target.as_target()
        cell = axis.with_(Gm=ke, Hd=target.inertia[0, 0], Cd=target.damping[0, 0],
                          Kd=target.stiffness[0, 0], Kd_ref=target.reference_stiffness[0, 0])
        ref = simulate_loop(cell, dm.alpha[j], horizon=cfg.cost.horizon)
        if np.isfinite(dm.J2[i, j]):
            errs.append(abs(dm.J2[i, j] - ref.J2) / abs(ref.J2))
    loop_per_cell = (time.perf_counter() - t0) / n_sub
    loop_s = loop_per_cell * cells
    print(f"fast map : {fast_s * 1e3:.1f} ms median of {args.repeats} "
          f"(min {min(runs) * 1e3:.1f}, max {max(runs) * 1e3:.1f}) for {cells} cells "
          f"({fast_s / cells * 1e6:.1f} µs/cell)")
    print(f"exact ρ  : {rho_s * 1e3:.1f} ms for all cells, on demand "
          f"(ρ from {float(np.min(rho)):.3f} to {float(np.max(rho)):.3f})")
    print(f"loop     : {loop_per_cell * 1e3:.2f} ms/cell on {n_sub} sampled cells, "
          f"scaled to {loop_s:.1f} s for the map")
    print(json.dumps({"speedup": loop_s / fast_s, "max_rel_error": float(max(errs)),
                      "seconds": fast_s, "seconds_min": min(runs), "seconds_max": max(runs),
                      "rho_seconds": rho_s, "speedup_with_rho": loop_s / (fast_s + rho_s),
                      "loop_seconds_scaled": loop_s, "cells": int(cells),
                      "loop_cells_timed": n_sub}))


if __name__ == "__main__":
    main()
