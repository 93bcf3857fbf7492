"""Benchmark: a Franka Panda run (Pinocchio, stage 2 of Section 5), seconds per simulated second.

    python benchmarks/panda_run.py

One run of 2 s and a batch of 4 runs of 2 s (soft and stiff objects, α = 0.3 and 0.7) with
the settings of examples/panda.toml; the baseline in the same run is the two-link arm's batch
of 4 runs of 2 s. The URDF plant is integrated run by run through the library (no compiled
batch); the batch shares the controller's array work. Final line: one JSON object.
"""

from __future__ import annotations

import json
import time

import numpy as np

from hiac_design import default_config
from hiac_design.robots import TwoLinkArm
from hiac_design.robots.simulate import simulate_robot
from hiac_design.robots.urdf import UrdfRobot


def main() -> None:
    panda = UrdfRobot.packaged("panda")
    q0 = panda.inverse_kinematics([0.36, 0.0, 0.08])
    U, V, z0 = np.array([[0.0, 0.0], [0.0, -1.0]]), np.array([-0.05, 0.05]), np.ones(2)
    kw = {"target": (1.0, 46.62, 618.03, 529.70), "Lp": 2000.0, "Lv": 62.61,
          "environment_inertia": 0.1, "environment_damping": 2.0, "sample_time": 1e-3,
          "period": 0.02, "force_delay_samples": 1, "horizon": 2.0, "reference": (U, V, z0)}

    def timed(robot, ks, alphas, **extra):
        t0 = time.perf_counter()
        r = simulate_robot(robot, stiffness=ks, alphas=alphas, **kw, **extra)
        return time.perf_counter() - t0, r

    one_s, one = timed(panda, [500.0], [0.5], q0=q0, axis=2, substeps=2)
    four_s, four = timed(panda, [500.0, 500.0, 1500.0, 1500.0], [0.3, 0.7, 0.3, 0.7], q0=q0,
                         axis=2, substeps=2)
    ref = default_config().reference
    arm_kw = dict(kw, target=(1.0, 4.0, 10.0, 5.0), Lp=1e6, Lv=500.0, environment_damping=1.0,
                  force_delay_samples=6, reference=(ref.U, ref.V[0], ref.z0))
    t0 = time.perf_counter()
    simulate_robot(TwoLinkArm(), stiffness=[20.0, 150.0, 1000.0, 150.0],
                   alphas=[0.3, 0.3, 0.3, 0.7], **arm_kw)
    arm_s = time.perf_counter() - t0
    assert one.stable[0] and four.stable.all()
    out = {"panda_seconds_per_simulated_second": one_s / 2.0,
           "panda_batch4_seconds_per_run_second": four_s / (4 * 2.0),
           "arm_batch4_seconds_per_run_second": arm_s / (4 * 2.0),
           "panda_vs_arm": (four_s / 4) / (arm_s / 4)}
    print(f"Panda: {out['panda_seconds_per_simulated_second']:.2f} s per simulated second "
          f"(one run), {out['panda_batch4_seconds_per_run_second']:.2f} s per run-second in a "
          f"batch of 4; the two-link arm {out['arm_batch4_seconds_per_run_second']:.3f}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
