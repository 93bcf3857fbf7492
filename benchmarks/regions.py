"""Benchmark: the nominal (α, δ) sweep against the obvious per-point loop, in the same run.

The loop is two ``scipy.linalg.expm`` and one ``eigvals`` per point (FINDINGS F7). On the full
1000 x 1000 grid it would take over a minute, so it is timed on a seeded random subset of the
grid and its per-point time is scaled; the largest |Δρ| is taken over that subset.

Prints per-point times, then a final JSON line
``{"speedup": …, "max_abs_error": …, "points": …, ...}``. ``--quick`` uses a 200 x 200 grid.
"""

from __future__ import annotations

import argparse
import json
import time
import tracemalloc

import numpy as np

from hiac_design import default_config
from hiac_design.stage2.regions import sweep_nominal
from hiac_design.stage2.switched import spectral_radius, switched_system


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    side = 200 if args.quick else 1000
    subset = 300 if args.quick else 2000

    cfg = default_config()  # Section 4.2 target and gains, medium environment
    target, env, inner = cfg.target, cfg.environment, cfg.inner_loop
    alpha = np.linspace(0.0, 1.0, side)
    delta = np.linspace(0.002, 0.2, side)
    grids = {"alpha": alpha, "delta": delta}
    system = switched_system(target, env, inner)

    rng = np.random.default_rng(20231130)
    ia = rng.integers(0, side, subset)
    idl = rng.integers(0, side, subset)
    t0 = time.perf_counter()
    loop_rho = np.array([spectral_radius(system, alpha[i], delta[j])
                         for i, j in zip(ia, idl, strict=True)])
    loop_per_point = (time.perf_counter() - t0) / subset

    results, cold = {}, {}
    for method in ("structure", "eig"):
        t0 = time.perf_counter()
        sweep_nominal(target, env, inner, grids=grids, method=method)  # cold: one-off set-up
        cold[method] = time.perf_counter() - t0
        runs = []
        for _ in range(3):  # warm: what a sweep costs once the process is set up
            t0 = time.perf_counter()
            res = sweep_nominal(target, env, inner, grids=grids, method=method)
            runs.append(time.perf_counter() - t0)
        elapsed = sorted(runs)[1]
        rho = res.spectral_radius.values
        err = float(np.max(np.abs(rho[ia, idl] - loop_rho)))
        results[method] = (elapsed / side**2, err)
        print(f"{method:9s}: {elapsed / side**2 * 1e6:9.4f} µs/point warm (median of 3), "
              f"max |Δρ| = {err:.2e}; cold first call {cold[method]:.3f} s")
    print(f"loop     : {loop_per_point * 1e6:9.4f} µs/point ({subset} sampled points)")

    peak_mb = None
    if not args.quick:
        # Peak traced memory of a 10⁷-point sweep (G_m x α x δ), result included.
        tracemalloc.start()
        big_grids = {"Gm": np.linspace(10, 2000, 10), "alpha": alpha, "delta": delta}
        big = sweep_nominal(target, env, inner, grids=big_grids, progress=False)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        peak_mb = peak / 2**20
        result_mb = sum(v.nbytes for v in big.dataset.data_vars.values()) / 2**20
        print(f"10^7-point sweep: peak {peak_mb:.0f} MiB traced, result {result_mb:.0f} MiB")

    per_point, err = results["structure"]
    print(json.dumps({
        "speedup": loop_per_point / per_point,
        "max_abs_error": err,
        "points": side * side,
        "speedup_eig": loop_per_point / results["eig"][0],
        "max_abs_error_eig": results["eig"][1],
        "loop_us_per_point": loop_per_point * 1e6,
        "cold_seconds": cold["structure"], "warm_seconds": per_point * side * side,
        "peak_mib_1e7_points": peak_mb,
    }))


if __name__ == "__main__":
    main()
