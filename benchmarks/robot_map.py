"""Benchmark: the duty-cycle map on the two-link arm, batched, against a per-run loop.

    python benchmarks/robot_map.py [--quick] [--full]

The map of the paper's three environments x 21 duty cycles (63 runs of 2 s, the Section 4.2
target, noise off) is simulated as one batch (every run advances together) and, as the
baseline in the same run, run by run (one ``simulate_robot`` call per run, timed on a
seeded subset and scaled; single runs are below the size where the plant is compiled), and
once more in two chunks on a 2-process pool. The one-time compile of the batch's plant is
timed apart and reported; ``speedup_with_compile`` includes it. ``--full``
also times the 161 x 21 map of Fig. 11(a)'s stiffness grid in one batch. Final line: one
JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from hiac_design import default_config, desired_stiffness, environment_stiffness, resolve
from hiac_design.robots import TwoLinkArm
from hiac_design.robots.setup import RobotSetup
from hiac_design.robots.simulate import Runs, simulate_robot


def _axis():
    """The default axis model with the arm's target (1, 4, 10, 5), L_p = 10⁶, L_v = 500 and
    the environment's H_m = 0.1, C_m = 1."""
    return resolve(default_config()).axes[0].with_(Hd=1.0, Cd=4.0, Kd=10.0, Kd_ref=5.0,
                                                   Lp=1e6, Lv=500.0, Hm=0.1, Cm=1.0)


def _runs(arm, ks, alphas, horizon):
    return simulate_robot(RobotSetup.of(arm), _axis(), Runs(ks, alphas, horizon))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="1 s runs")
    ap.add_argument("--full", action="store_true", help="also the 161 x 21 map")
    args = ap.parse_args()
    horizon = 1.0 if args.quick else 2.0
    arm = TwoLinkArm()
    ks = np.repeat([20.0, 150.0, 1000.0], 21)
    alphas = np.tile(np.arange(21) / 20, 3)
    from hiac_design.robots.loop import _casadi_hold

    # the batch compiles the plant (casadi's JIT, once per process): time it on its own
    t0 = time.perf_counter()
    _casadi_hold(arm, 10, 1e-4, True)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    batch = _runs(arm, ks, alphas, horizon)
    batch_s = time.perf_counter() - t0
    rng = np.random.default_rng(20261215)
    pick = rng.choice(len(ks), 4, replace=False)
    t0 = time.perf_counter()
    err = 0.0
    for i in pick:
        one = _runs(arm, [ks[i]], [alphas[i]], horizon)
        if batch.stable[i]:
            err = max(err, abs(one.J2[0] - batch.J2[i]) / batch.J2[i])
        assert bool(one.stable[0]) == bool(batch.stable[i])
    loop_s = (time.perf_counter() - t0) / len(pick) * len(ks)
    out = {"speedup": loop_s / batch_s, "speedup_with_compile": loop_s / (batch_s + compile_s),
           "seconds_63": batch_s, "compile_seconds": compile_s,
           "loop_seconds_63_scaled": loop_s, "max_rel_error": err, "horizon": horizon}
    print(f"63-run map: {batch_s:.1f} s batched (+ {compile_s:.1f} s compiling the plant once "
          f"per process); run by run {loop_s:.1f} s (scaled from {len(pick)} runs); batch "
          f"equals single runs to {err:.1e}")
    from concurrent.futures import ProcessPoolExecutor

    from hiac_design.compute import executing

    with ProcessPoolExecutor(2) as ex, executing(ex, chunk_size=32):
        t0 = time.perf_counter()
        par = simulate_robot(RobotSetup.of(arm), _axis(), Runs(ks, alphas, horizon))
        out["seconds_63_two_processes"] = time.perf_counter() - t0
    assert np.array_equal(par.stable, batch.stable)
    print(f"63-run map on 2 processes (chunks of 32): {out['seconds_63_two_processes']:.1f} s "
          "(includes starting the workers)")
    if args.full:
        Q2, R = 3e4, 1.0
        kd = np.linspace(10.0, 170.0, 161)
        ke = np.array([environment_stiffness(k, Q2=Q2, R=R) for k in kd])
        assert np.allclose([desired_stiffness(k, Q2=Q2, R=R) for k in ke], kd)
        t0 = time.perf_counter()
        _runs(arm, np.repeat(ke, 21), np.tile(np.arange(21) / 20, 161), horizon)
        out["seconds_161x21"] = time.perf_counter() - t0
        print(f"161 x 21 map: {out['seconds_161x21']:.1f} s batched")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
