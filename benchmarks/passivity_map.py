"""Benchmark: the Z-width map of a virtual wall over 101 x 101 gains (K, B) at one delay,
against a per-point frequency sweep loop (``position_port`` at each gain), in the same run.

The loop is timed on a seeded random subset of the grid and its per-point time scaled; the
largest |Δ margin| is taken over that subset. Prints a final JSON line
``{"speedup": …, "max_abs_error": …, "points": …, ...}``.
"""

from __future__ import annotations

import json
import time

import numpy as np

from hiac_design.stage2.passivity import position_port, virtual_wall, zwidth_map


def main() -> None:
    T, b, d, side, subset = 1e-3, 1.0, 2, 101, 400
    K = np.linspace(10.0, 3000.0, side)
    B = np.linspace(-2.0, 2.0, side)
    rng = np.random.default_rng(20261216)
    ik, ib = rng.integers(0, side, subset), rng.integers(0, side, subset)
    t0 = time.perf_counter()
    loop = np.array([position_port(virtual_wall(K[i], B[j], delay=d)(T), damping=b,
                                   sample_time=T, points=1025).margin
                     for i, j in zip(ik, ib, strict=True)])
    per_point = (time.perf_counter() - t0) / subset
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        zmap = zwidth_map(K, B, robot_damping=b, sample_time=T, delay=d, points=1025)
        runs.append(time.perf_counter() - t0)
    elapsed = sorted(runs)[1]
    err = float(np.max(np.abs(zmap.dataset["margin"].values[ik, ib] - loop)))
    print(f"per-point loop: {per_point * 1e3:.3f} ms/point; map: {elapsed * 1e3:.1f} ms for "
          f"{side * side} points")
    print(json.dumps({"speedup": per_point * side * side / elapsed, "max_abs_error": err,
                      "points": side * side, "loop_seconds_per_point": per_point,
                      "map_seconds": elapsed, "delay": d, "sample_time": T}))


if __name__ == "__main__":
    main()
