"""What the robot runs read: the joint velocity as the sample or by differences.

The measurements of docs/models.md: the joint velocity as the sample q̇, or the backward
difference of the sampled joint angles, (q_k − q_k−1)/h, or that through a first-order low-pass
(β = e^{−2π f_c h}). The force sensor's anti-aliasing filter is modelled in the linear axis
model and the port, not on the robots: refused here, before any run or linearisation starts.
The robots run the controllers that have a task controller (the registry's). """

from __future__ import annotations

import numpy as np

from ..controllers import controller_of
from ..exceptions import NotApplicableError, ParameterError

__all__ = ["VelocityReader", "check_force_measurement", "robot_measurement"]

KINDS = ("sample", "backward-difference", "filtered-difference")


def check_force_measurement(measurement: dict) -> None:
    if measurement.get("force_measurement", "sample") != "sample":
        raise ParameterError('"antialias" (the force sensor\'s filter) is modelled in the '
                             "linear model and the port, not on the robots: their runs would "
                             'be another loop; use "sample" for robot runs',
                             parameter="force_measurement")


def robot_measurement(axis_model) -> dict:
    """The measurement keys of an axis model that the robot runs read (the same names):
    the velocity's, and the force's (a sample only)."""
    kind = getattr(axis_model, "controller", "hiac")
    if not controller_of(kind).runs_on_robots:
        raise NotApplicableError(f"the robots do not run the {kind} controller; it is "
                                 "modelled on the linear axis model only (cost, region, "
                                 "signoff)", parameter="controller")
    out = {k: getattr(axis_model, k) for k in ("velocity_measurement", "force_measurement")}
    check_force_measurement(out)
    if axis_model.velocity_measurement == "filtered-difference":
        out["velocity_filter_cutoff"] = float(axis_model.velocity_filter_cutoff)
    return out


class VelocityReader:
    """The joint velocity the controller reads, for every run at once.

    Its states (with a measured velocity): q at the controller's last instant — at rest, or
    on an approach as if it had been moving at q̇ already — and the low-pass's last output.
    """

    def __init__(self, measurement: dict | None, *, h: float, q, qd, initial=None) -> None:
        meas = dict(measurement or {})
        self.kind = meas.get("velocity_measurement", "sample")
        if self.kind not in KINDS:
            raise ParameterError(f"must be {', '.join(KINDS)}, got {self.kind!r}",
                                 parameter="velocity_measurement")
        check_force_measurement(meas)
        self.h = h
        self.q_prev = self.filtered = None
        if self.kind == "sample":
            return
        R, n = q.shape
        self.q_prev = (q - qd * h if initial is None or initial.q_prev is None else
                       np.array(initial.q_prev, dtype=float).reshape(R, n))
        self.filtered = (qd.copy() if initial is None or initial.qd_filtered is None else
                         np.array(initial.qd_filtered, dtype=float).reshape(R, n))
        self.beta = (float(np.exp(-2 * np.pi * float(meas["velocity_filter_cutoff"]) * h))
                     if self.kind == "filtered-difference" else 0.0)

    def read(self, q, qd):
        """The velocity read at this controller evaluation (and the states advanced)."""
        if self.kind == "sample":
            return qd
        qm = (q - self.q_prev) / self.h
        if self.kind == "filtered-difference":
            qm = self.filtered = self.beta * self.filtered + (1.0 - self.beta) * qm
        self.q_prev = q
        return qm

    def rest(self, alive, q) -> None:
        """A dead run rests where it stopped."""
        if self.q_prev is not None:
            self.q_prev = np.where(alive[:, None], self.q_prev, q)
            self.filtered = np.where(alive[:, None], self.filtered, 0.0)
