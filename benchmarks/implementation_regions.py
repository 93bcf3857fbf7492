"""Benchmark: the implementation model's (α, δ) sweep against its per-point loop, same run.

    python benchmarks/implementation_regions.py [--quick]

Grid: α in [0, 1] (101 values, snapped to j/N per δ) x δ = 2 t_s … 80 t_s (40 values) on the
embedded default axis, and the same grid for 4 values of L_p (16 160 period maps). Two
baselines, each timed on a seeded random subset and scaled:

- the per-point loop: the period map built column by column by the sample-by-sample
  reference loop (``loop_period_map``), then ``eigvals`` — as the duty-map benchmark times
  the sample-by-sample loop per cell (``speedup``);
- the per-point matrix route of the first release: per point the per-sample maps, two
  matrix powers and one eigenvalue problem (``speedup_matrix_route``).

Accuracy: max |Δρ| against both over their subsets. The sweep is timed as the
median of repeated warm runs (imports and first-touch memory excluded); its cold first call
is reported separately. Final line: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from hiac_design import default_config, resolve, sweep_implementation
from hiac_design.stage2.implementation import loop_period_map, period_map_homogeneous


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    axis = resolve(default_config()).axes[0]
    alphas = np.linspace(0.0, 1.0, 101)
    deltas = np.arange(2, 82, 2) * axis.ts
    grids = {"alpha": alphas, "delta": deltas, "Lp": [1e5, 3e5, 6e5, 1e6]}

    t0 = time.perf_counter()
    sweep_implementation(axis, grids=grids)
    cold = time.perf_counter() - t0
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        res = sweep_implementation(axis, grids=grids)
        runs.append(time.perf_counter() - t0)
    fast = statistics.median(runs)
    points = res.spectral_radius.size

    rng = np.random.default_rng(20261215)
    n_sub = 100 if args.quick else 400
    flat = rng.choice(points, n_sub, replace=False)
    rho = res.spectral_radius.values
    t0 = time.perf_counter()
    err = 0.0
    for f in flat:
        i, j, k = np.unravel_index(f, rho.shape)
        N = round(deltas[j] / axis.ts)
        ax = axis.with_(N=N, Lp=grids["Lp"][k])
        r = float(np.max(np.abs(np.linalg.eigvals(period_map_homogeneous(ax, alphas[i])))))
        err = max(err, abs(r - rho[i, j, k]))
    matrix_per_point = (time.perf_counter() - t0) / n_sub
    matrix = matrix_per_point * points
    n_loop = n_sub // 4
    t0 = time.perf_counter()
    for f in flat[:n_loop]:
        i, j, k = np.unravel_index(f, rho.shape)
        ax = axis.with_(N=round(deltas[j] / axis.ts), Lp=grids["Lp"][k])
        r = float(np.max(np.abs(np.linalg.eigvals(loop_period_map(ax, alphas[i])))))
        err = max(err, abs(r - rho[i, j, k]))
    loop_per_point = (time.perf_counter() - t0) / n_loop
    loop = loop_per_point * points
    print(f"sweep : {fast * 1e3:.1f} ms median of {args.repeats} warm runs for {points} points "
          f"({fast / points * 1e6:.2f} µs/point); cold first call {cold * 1e3:.1f} ms")
    print(f"loop  : {loop_per_point * 1e6:.1f} µs/point (sample-by-sample loop) on {n_loop} "
          f"points, scaled to {loop:.2f} s")
    print(f"matrix: {matrix_per_point * 1e6:.1f} µs/point (per-point maps and powers) on "
          f"{n_sub} points, scaled to {matrix:.2f} s")
    print(json.dumps({"speedup": loop / fast, "speedup_matrix_route": matrix / fast,
                      "max_abs_error": err, "points": int(points),
                      "seconds": fast, "cold_seconds": cold,
                      "loop_us_per_point": loop_per_point * 1e6,
                      "matrix_route_us_per_point": matrix_per_point * 1e6,
                      "estimate_seconds": float(res.dataset.attrs["estimate_seconds"]),
                      "estimate_bytes": int(res.dataset.attrs["estimate_bytes"])}))


if __name__ == "__main__":
    main()
