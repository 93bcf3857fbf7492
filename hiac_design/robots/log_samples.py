"""What every robot log becomes: stage 1's samples on the task axis (:class:`RobotLog`).

The shared steps of the log readers (:mod:`.logs`, :mod:`.franka_log`): the task axis' x, ẋ
and Jacobian by the robot's kinematics, joint efforts through J⁻ᵀ, the exosystem's samples
and (18), and the resampling of irregular stamps onto the control grid.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._linalg import exosystem_samples
from ..exceptions import ParameterError
from ..stage1.from_log import LogBiases

__all__ = []

# stamps whose steps differ from their median by more than this (relative, or 2 ns of
# rounding) are irregular and resampled; the median must be within 1 % of the control step
UNIFORM, STEP_MATCH = 1e-6, 0.01
_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True, eq=False)
class RobotLog:
    """Stage 1's samples from a robot log, and what the log was."""

    t: np.ndarray      # (K,) uniform sample times from 0
    xi: np.ndarray     # (K, 2 + p) [ẋ, x, z]
    u: np.ndarray      # (K,) stage 1's input, held over [t_k, t_k+1)
    kind: str          # "ros2-bag" or "libfranka"
    path: str
    sha256: dict = field(default_factory=dict)   # file name → SHA-256 of its bytes
    topics: dict = field(default_factory=dict)   # role → topic (or column) it came from
    u_source: str = ""
    resampled: bool = False
    span: tuple[float, float] = (0.0, 0.0)       # first and last stamp [s]
    frames: dict = field(default_factory=dict)   # topic → frame_id
    notes: tuple = ()  # what the reader did that the data did not say (frames, velocities)
    clock_offsets: dict = field(default_factory=dict)  # topic → median header − log time [s]
    u_other: np.ndarray | None = None  # the other input where the log has both (same t)
    u_other_source: str = ""
    force_offset: float | None = None  # the input's force, samples from each hold's middle

    @property
    def biases(self):
        """What the log says of its own biases (:class:`~hiac_design.stage1.from_log.LogBiases`)."""
        return LogBiases(self.force_offset, self.u_other, self.u_other_source)

    @property
    def digest(self) -> str:
        """One SHA-256 for the whole log: of ``name\\0digest\\n`` over its files, by name."""
        h = hashlib.sha256()
        for name in sorted(self.sha256):
            h.update(f"{name}\0{self.sha256[name]}\n".encode())
        return h.hexdigest()

    def info(self) -> dict:
        return {"kind": self.kind, "path": self.path, "sha256": self.digest,
                "files": dict(self.sha256), "topics": dict(self.topics),
                "u_source": self.u_source, "resampled": self.resampled,
                "span": list(self.span), "samples": int(self.t.size),
                "sample_time": float(self.t[1] - self.t[0]), "frames": dict(self.frames),
                "notes": list(self.notes), "clock_offsets": dict(self.clock_offsets),
                "u_other_source": self.u_other_source or None}


def _hashes(p: Path) -> dict[str, str]:
    files = sorted(f for f in p.iterdir() if f.is_file()) if p.is_dir() else [p]
    return {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in files}


def _axis_index(setup) -> int:
    name = setup.task_axis.lower()
    if name not in _AXIS_INDEX:
        raise ParameterError(f"a log maps forces along x, y or z; the task axis is {name!r}",
                             parameter="robot.axis")
    return _AXIS_INDEX[name]


def _task(setup, q, qd):
    """x, ẋ along the task axis and the Jacobian (K, nt, n) of every sample."""
    robot, a = setup.robot, setup.axis
    pos = np.asarray(robot.position(q), dtype=float)
    J = np.asarray(robot.jacobian(q), dtype=float)
    xdot = np.einsum("kij,kj->ki", J, qd)[:, a]
    return pos[:, a] - pos[0, a], xdot, J


def _efforts_to_u(setup, J, tau) -> np.ndarray:
    """Joint efforts through J⁻ᵀ (pseudo-inverse): the task wrench's component on the axis."""
    F = np.einsum("kij,kj->ki", np.linalg.pinv(np.swapaxes(J, 1, 2)), tau)  # (Jᵀ)⁺ τ
    return F[:, setup.axis]


def _samples(adaptation, t, x, xdot, *, u=None, force=None):
    """(t from 0, ξ, u) from the task axis' x, ẋ; u by (18) from the force where no command."""
    t = t - t[0]
    ts = float(np.median(np.diff(t)))
    if u is None:
        Hd = float(adaptation.virtual_inertia[0, 0])
        # (18) over hold k: the wrench at its end, the spring half a sample late (trust counts it)
        u = force[1:] - Hd * np.diff(xdot) / ts
        t, x, xdot = t[:-1], x[:-1], xdot[:-1]
    Z = exosystem_samples(adaptation.U, adaptation.z0, ts, t.size)
    return t, np.column_stack([xdot, x, Z]), np.asarray(u, dtype=float)


def _uniform(t, *series_lin, series_held=(), step: float | None = None):
    """Resample onto the control grid (``step``, default the median step) where the stamps
    are irregular (see the notes)."""
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ParameterError("the joint states' stamps must increase", parameter="--samples")
    med = round(float(np.median(dt)) * 1e9) / 1e9  # stamps are whole nanoseconds
    if np.max(np.abs(dt - med)) <= max(UNIFORM * med, 2e-9):  # uniform up to stamp rounding
        return t[0] + med * np.arange(t.size), series_lin, series_held, False
    if step is not None and abs(med - step) > STEP_MATCH * step:
        raise ParameterError(f"the log's median step is {med:.6g} s, the configuration's "
                             f"sample time {step:g} s: set implementation.sample_time to the "
                             "control rate the log was recorded at",
                             parameter="implementation.sample_time")
    med = med if step is None else float(step)
    grid = t[0] + med * np.arange(int(np.floor((t[-1] - t[0]) / med + 1e-9)) + 1)
    lin = tuple(np.stack([np.interp(grid, t, s[:, j]) for j in range(s.shape[1])], axis=1)
                for s in series_lin)
    idx = np.searchsorted(t, grid + 1e-12, side="right") - 1
    held = tuple(s[idx] for s in series_held)
    return grid, lin, held, True
