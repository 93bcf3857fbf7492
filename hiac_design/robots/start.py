"""Where a robot run starts and what it will cost, decided before any work.

A run starts at rest at q0, or with an *approach* onto a unilateral contact: ``distance``
before the surface, moving toward it at ``speed``. Its cost is estimated from the runs, the
samples and the RK4 steps per sample (:func:`check_run_work`), so that an hour-long or
memory-filling run is refused in a second naming the key or flag that asked for it.
"""

from __future__ import annotations

import numpy as np

from .._validate import check_work
from ..exceptions import ParameterError

__all__ = ["APPROACH_STEP_LIMIT", "STEP_SECONDS", "approach_state", "check_run_work",
           "default_rk4_steps"]

# An approach faster than this many metres per sample crosses the contact's transient
# between two samples (1 m/s at 1 kHz): the run could not resolve the impact it is asked for.
APPROACH_STEP_LIMIT = 1e-3


def approach_state(robot, q0, p0, *, axis: int, side: float, approach, contact: str,
                   sample_time: float):
    """(q, q̇) a run starts from: at rest at q0, or for an ``approach`` = (distance, speed)
    ``distance`` before the surface (inverse kinematics from q0) moving toward it, at most
    :data:`APPROACH_STEP_LIMIT` metres per sample."""
    q0 = np.asarray(q0, dtype=float)
    if approach is None:
        return q0, np.zeros_like(q0)
    if contact != "unilateral":
        raise ParameterError("needs environment.contact = \"unilateral\" (an attached "
                             "environment has no surface to approach)",
                             parameter="approach")
    dist, speed = (float(v) for v in approach)
    if not (np.isfinite(dist) and dist >= 0 and np.isfinite(speed) and speed >= 0):
        raise ParameterError(f"distance and speed must be finite and >= 0, got {approach!r}",
                             parameter="approach")
    if speed * sample_time > APPROACH_STEP_LIMIT:
        raise ParameterError(
            f"a speed of {speed:g} m/s moves {speed * sample_time:g} m per sample of "
            f"{sample_time:g} s, more than the {APPROACH_STEP_LIMIT:g} m per sample a sampled "
            f"run resolves; give at most {APPROACH_STEP_LIMIT / sample_time:g} m/s",
            parameter="approach")
    e = np.eye(p0.size)[axis]
    start = np.asarray(p0, dtype=float) - side * dist * e
    # the position part of the task (a pose task's rotations stay those of q0)
    try:
        q = q0 if dist == 0 else robot.inverse_kinematics(start[:3], q_start=q0)
    except ParameterError as exc:  # the start is the approach's: blame the distance
        raise ParameterError(f"a distance of {dist:g} m puts the start where the robot cannot "
                             f"reach ({exc.message}); give a shorter distance",
                             parameter="approach") from None
    J = np.asarray(robot.jacobian(q), dtype=float)
    return np.asarray(q, dtype=float), np.linalg.pinv(J) @ (side * speed * e)


# A lower bound of one RK4 step of one run (measured: 67 µs on the two-link arm, 400 µs on
# the Panda through Pinocchio, one run at a time on a 2-core machine): the estimate refuses
# only work that is certainly too long.
STEP_SECONDS = 2e-5


def check_run_work(*, runs: int, samples: int, rk4_steps: int, joints: int, task: int,
                   parameter: str = "horizon") -> None:
    """Refuse a robot run whose recorded trace or whose RK4 steps exceed the work limits
    (:func:`hiac_design._validate.check_work`), blaming ``parameter``.

    The trace holds, per run and sample, the task position, the exploration, the force, the
    torque, q and q̇: ``3 task + 1 + 3 joints`` numbers, twice over for the results made from
    it; the steps cost at least :data:`STEP_SECONDS` each.
    """
    per_sample = 2 * 8.0 * (3 * task + 1 + 3 * joints)
    check_work(nbytes=runs * samples * per_sample,
               seconds=runs * samples * max(1, rk4_steps) * STEP_SECONDS,
               what=f"{runs} robot run(s) of {samples} samples ({rk4_steps} RK4 steps each)",
               parameter=parameter)


def default_rk4_steps(robot, controller_substeps: int = 1) -> int:
    """RK4 steps per t_s, a multiple of the controller's M steps: at least 10 for the arm;
    2 per controller step for a URDF robot (a test holds both against DOP853)."""
    from .two_link import TwoLinkArm

    M = int(controller_substeps)
    return M * -(-10 // M) if isinstance(robot, TwoLinkArm) else 2 * M
