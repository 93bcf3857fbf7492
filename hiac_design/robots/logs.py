"""Robot logs in: ROS 2 bags and libfranka's ``logToCSV`` files, as stage 1's samples.

Stage 1 learns from samples of ξ = [ẋ, x, z] and of its input u (Algorithm 1, (13)). A robot
logs joints, a wrench and a command; this module maps them to the task axis of the
configured robot (``[robot]``):

- x = p(q)_a − p(q_0)_a and ẋ = (J(q) q̇)_a by the robot's forward kinematics and frame
  Jacobian (a the task axis, q_0 the first sample: the experiment starts at rest at the
  environment's rest point, the origin of ξ);
- z(t_k) = e^{U (t_k − t_0)} z0 from the configured exosystem, on the stamps;
- u, stage 1's input F_ev, as on the robot by ``[adaptation] input_source``: "measured"
  (the default) with a wrench topic, (18): u_k = F_e,k+1 − H_d ẍ_k, ẍ_k = (ẋ_k+1 − ẋ_k)/t_s,
  the wrench at the hold's end (what its acceleration met); otherwise the command — a task
  wrench (its component along a), or joint efforts τ through J⁻ᵀ (the pseudo-inverse for a
  redundant robot) — held to the next. A log with both keeps the other (``u_other``): the
  command is not what the environment met where the robot did not obey it.

**ROS 2 bags** (a bag folder with ``metadata.yaml``, sqlite3 or MCAP storage) are read by the
``rosbags`` library, no ROS install: ``[log] joint_states`` (sensor_msgs/JointState: position
and velocity, by joint name where the names are the robot's, else in order), ``wrench``
(geometry_msgs/WrenchStamped, in the robot's base frame: its frame_id is recorded) and
``command`` (geometry_msgs/WrenchStamped, std_msgs/Float64MultiArray or the effort of a
sensor_msgs/JointState). The joint states' header stamps are the sample times; the other
topics are taken at each of them as their latest message (zero-order hold), by their header
stamps, or by the bag's log time for a message without a header (Float64MultiArray). Where
the stamps are irregular (a step further than 1e-6 of the median from it, beyond the
stamps' nanosecond rounding) the samples are resampled onto the control grid
(``implementation.sample_time``, which must be within 1 % of the median step; linear in q
and q̇, held in the rest), and the log says so.

**libfranka** ``logToCSV`` files (``time`` in ms, ``state.q[i]``, ``state.dq[i]``,
``state.tau_ext_hat_filtered[i]``, …, ``cmd.tau_J_d[i]``): libfranka logs each robot state with
the command that was last sent, i.e. computed from the *previous* state, so the command of
row n+1 is the one computed at the state of row n; the reader pairs them so (u_k from row
k+1) and drops the last state. u is ``cmd.tau_J_d`` through J⁻ᵀ.

The mapping is exact for the run it came from: a bag written from a toolbox run gives back
the run's own samples (tested).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._linalg import exosystem_samples
from ..exceptions import ParameterError

__all__ = ["RobotLog", "log_kind", "read_robot_log"]

# stamps whose steps differ from their median by more than this (relative, or 2 ns of
# rounding) are irregular and resampled; the median must be within 1 % of the control step
UNIFORM, STEP_MATCH = 1e-6, 0.01
_FRANKA_HEAD = "time,success_rate,"  # logToCSV's first columns (the rest are read by name)
_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
_MCAP_MAGIC = b"\x89MCAP0\r\n"
# the frame names a robot without named frames (the two-link arm) takes as its base
_BASE_NAMES = ("", "base", "base_link", "world")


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


def log_kind(path: str | Path) -> str | None:
    """"ros2-bag" (a folder with metadata.yaml), "libfranka" (a logToCSV file), or None (the
    toolbox's own CSV, or not a log at all)."""
    p = Path(path)
    if p.is_dir():
        return "ros2-bag" if (p / "metadata.yaml").is_file() else None
    if p.suffix in (".db3", ".mcap") and (p.parent / "metadata.yaml").is_file():
        return "ros2-bag"
    if p.is_file():
        with open(p, "rb") as fh:
            head = fh.read(len(_FRANKA_HEAD) + 3)
        head = head.removeprefix(b"\xef\xbb\xbf")  # a BOM (a file saved by a spreadsheet)
        if head.startswith(_FRANKA_HEAD.encode()):
            return "libfranka"
        if head.startswith(_MCAP_MAGIC):  # a bare MCAP file: rosbags reads it alone
            return "ros2-bag"
    return None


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


def _held_at(stamps, values, times, *, topic: str):
    """The latest value at or before each time (zero-order hold)."""
    if stamps.size == 0:
        raise ParameterError(f"the bag has no message on {topic}", parameter="--samples")
    idx = np.searchsorted(stamps, times + 1e-9, side="right") - 1
    if idx[0] < 0:
        raise ParameterError(f"{topic} starts {stamps[0] - times[0]:.3g} s after the joint "
                             "states; log it from the start", parameter="--samples")
    return values[idx]


def _read_bag(path: Path, topics: dict[str, str]):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from .._validate import check_memory

    bare = path.is_file() and not (path.parent / "metadata.yaml").is_file()
    folder = path if path.is_dir() else path.parent
    files = [path] if bare else [f for f in folder.iterdir() if f.is_file()]
    # each message becomes a few Python objects: about 10 times its serialized bytes
    check_memory(10 * sum(f.stat().st_size for f in files), what=f"the bag {path}",
                 parameter="--samples")
    out: dict[str, tuple] = {}
    frames: dict[str, set] = {}
    offsets: dict[str, float] = {}
    try:
        with AnyReader([path if bare else folder],
                       default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as rd:
            have = {c.topic: c for c in rd.connections}
            for role, topic in topics.items():
                if topic not in have:
                    raise ParameterError(f"has no topic {topic} ({role}); it has "
                                         f"{', '.join(sorted(have)) or 'none'}",
                                         parameter=f"log.{role}")
            for role, topic in topics.items():
                conn = have[topic]
                stamps, rows, names, logs = [], [], None, []
                for c, logged, raw in rd.messages(connections=[conn]):
                    msg = rd.deserialize(raw, c.msgtype)
                    hdr = getattr(msg, "header", None)
                    # a message without a header (Float64MultiArray) has the bag's log time
                    stamps.append(int(hdr.stamp.sec) * 10**9 + int(hdr.stamp.nanosec)
                                  if hdr is not None else int(logged))
                    logs.append(int(logged))
                    rows.append(_fields(msg, conn.msgtype, role, topic))
                    if hdr is not None:
                        frames.setdefault(topic, set()).add(str(hdr.frame_id))
                    if conn.msgtype == "sensor_msgs/msg/JointState":
                        if names is not None and list(msg.name) != names:
                            raise ParameterError(f"{topic} changes its joint names between "
                                                 "messages", parameter=f"log.{role}")
                        names = list(msg.name)
                out[role] = (np.asarray(stamps, dtype=np.int64), rows, names, conn.msgtype)
                if logs:
                    offsets[topic] = float(np.median(np.asarray(stamps, dtype=np.int64)
                                                     - np.asarray(logs, dtype=np.int64))) * 1e-9
    except ParameterError:
        raise
    except Exception as exc:  # rosbags' errors: a damaged or foreign folder
        raise ParameterError(f"{path} cannot be read as a ROS 2 bag: {exc}",
                             parameter="--samples") from exc
    for topic, names in frames.items():
        if len(names) > 1:
            raise ParameterError(f"{topic} changes its frame_id between messages "
                                 f"({', '.join(sorted(names))}); log it in one frame",
                                 parameter="--samples")
    return out, {t: next(iter(f)) for t, f in frames.items()}, offsets


def _fields(msg, msgtype: str, role: str, topic: str):
    if msgtype == "sensor_msgs/msg/JointState" and role in ("joint_states", "command"):
        return (np.asarray(msg.position, dtype=float), np.asarray(msg.velocity, dtype=float),
                np.asarray(msg.effort, dtype=float))
    if msgtype == "geometry_msgs/msg/WrenchStamped" and role in ("wrench", "command"):
        f = msg.wrench.force
        return np.array([f.x, f.y, f.z])
    if msgtype == "std_msgs/msg/Float64MultiArray" and role == "command":
        return np.asarray(msg.data, dtype=float)
    raise ParameterError(f"{topic} is {msgtype}; {role} takes "
                         + ("sensor_msgs/JointState" if role == "joint_states" else
                            "geometry_msgs/WrenchStamped" if role == "wrench" else
                            "geometry_msgs/WrenchStamped, std_msgs/Float64MultiArray or "
                            "sensor_msgs/JointState"), parameter=f"log.{role}")


def _check_fields(rows, field: int, joints: int, *, topic: str, what: str) -> None:
    """Every JointState message's ``what`` array has one value per named joint."""
    for k, r in enumerate(rows):
        if np.asarray(r[field]).size != joints:
            raise ParameterError(f"{topic}: message {k + 1} has {np.asarray(r[field]).size} "
                                 f"{what} value(s) for {joints} named joints; log one per "
                                 "joint in every message", parameter="--samples")


def _order(names, robot_names, n: int, *, topic: str) -> np.ndarray:
    """Where each of the robot's joints is in the logged names; refused by name when the
    names are not the robot's (a log of another robot, or of another naming)."""
    names = list(names or [])
    if not names:
        raise ParameterError(f"{topic} names no joints; the robot's are "
                             f"{', '.join(robot_names)}", parameter="log.joint_states")
    missing = [j for j in robot_names if j not in names]
    if missing:
        extra = [j for j in names if j not in robot_names]
        raise ParameterError(f"{topic} lacks the robot's joints {', '.join(missing)}"
                             + (f" (it has {', '.join(extra)})" if extra else "")
                             + "; log the robot's own joint names", parameter="log.joint_states")
    return np.array([names.index(j) for j in robot_names])


def _rotate_into_base(setup, frame: str | None, q, values, *, topic: str):
    """A logged force in ``frame`` in the world frame the robot's positions are in (R(q) f,
    at the joint angles of each sample), and the note saying so; the two-link arm takes its
    base names only."""
    robot = setup.robot
    if frame is None:  # no header: the base frame, as the topic has no other
        return values, None
    if not hasattr(robot, "frame_rotation"):
        if frame in _BASE_NAMES:
            return values, None
        base = ", ".join(map(repr, _BASE_NAMES))
        raise ParameterError(f"{topic} is in the frame {frame!r}; the {setup.name} has no "
                             f"such frame: log it in its base ({base})", parameter="--samples")
    name = frame or robot.base_frame
    R = np.asarray(robot.frame_rotation(q, name), dtype=float).reshape(len(q), 3, 3)
    if np.allclose(R, np.eye(3), atol=1e-12):
        return values, (None if frame else f"{topic}: frame_id empty, read as {name}")
    out = np.einsum("kij,kj->ki", R, values)
    return out, (f"{topic}: frame {name!r} rotated into the world frame at the logged joint "
                 "angles" + ("" if frame else " (frame_id empty, read as the base)"))


def read_robot_log(path: str | Path, *, setup, adaptation, log=None,
                   sample_time: float | None = None) -> RobotLog:
    """Stage 1's samples from a ROS 2 bag or a libfranka log (see the module notes).

    ``setup`` is the configured :class:`~hiac_design.robots.setup.RobotSetup` (the kinematics
    and the task axis), ``adaptation`` gives the exosystem (U, z0) and H_d, ``log`` the
    :class:`~hiac_design.params.LogSettings` (topics) of a bag, ``sample_time`` the control
    grid irregular stamps are resampled onto (default: their median step).
    """
    p = Path(path)
    kind = log_kind(p)
    if kind is None:
        raise ParameterError(f"{p} is neither a ROS 2 bag folder nor a libfranka log",
                             parameter="--samples")
    robot = setup.robot
    n = robot.dof
    names = tuple(getattr(robot, "joint_names", ()) or (f"joint{i + 1}" for i in range(n)))
    if kind == "libfranka":
        return _read_franka(p, setup, adaptation, n, sample_time)
    if log is None:
        raise ParameterError("a ROS 2 bag needs a [log] section naming its topics "
                             "(joint_states, and command or wrench)", parameter="log")
    ax = _axis_index(setup)
    topics = {k: v for k, v in (("joint_states", log.joint_states), ("wrench", log.wrench),
                                ("command", log.command)) if v is not None}
    data, frames, offsets = _read_bag(p, topics)
    st_ns, rows, jnames, _ = data["joint_states"]
    if st_ns.size < 3:
        raise ParameterError(f"{topics['joint_states']} holds {st_ns.size} messages; a log "
                             "needs many intervals", parameter="--samples")
    origin = int(st_ns[0])  # seconds from the first joint state (exact in int nanoseconds)
    st = (st_ns - origin) * 1e-9
    order = _order(jnames, list(names), n, topic=topics["joint_states"])
    _check_fields(rows, 0, len(jnames), topic=topics["joint_states"], what="position")
    q = np.array([r[0][order] for r in rows])
    notes = []
    if all(r[1].size == 0 for r in rows):  # no velocities logged: from the positions
        if log.joint_velocity != "from-positions":
            raise ParameterError(f"{topics['joint_states']} logs no velocity (its field is "
                                 "empty); log it, or set [log] joint_velocity = "
                                 '"from-positions" to difference the positions',
                                 parameter="log.joint_states")
        qd = np.gradient(q, st, axis=0)
        notes.append(f"{topics['joint_states']}: no velocity logged; q̇ by central "
                     "differences of the positions on their stamps")
    elif any(r[1].size != len(r[0]) for r in rows):
        raise ParameterError(f"{topics['joint_states']}: the velocity field must have one "
                             "value per joint in every message (or be empty in all of them)",
                             parameter="log.joint_states")
    else:
        qd = np.array([r[1][order] for r in rows])
    held = {}
    for role in ("wrench", "command"):
        if role in data:
            ts_, rows_r, jn, mtype = data[role]
            if mtype == "sensor_msgs/msg/JointState":
                _check_fields(rows_r, 2, len(jn), topic=topics[role], what="effort")
                vals = np.array([r[2][_order(jn, list(names), n, topic=topics[role])]
                                 for r in rows_r])
            else:
                vals = np.array(rows_r)
            vals = _held_at((ts_ - origin) * 1e-9, vals, st, topic=topics[role])
            if mtype == "geometry_msgs/msg/WrenchStamped":
                vals, note = _rotate_into_base(setup, frames.get(topics[role]), q, vals,
                                               topic=topics[role])
                notes += [note] if note else []
            held[role] = (vals, mtype)
    step = float(np.median(np.diff(st)))
    for topic, off in offsets.items():
        if topic != topics["joint_states"] and abs(off - offsets[topics["joint_states"]]) > step:
            notes.append(f"{topic}: its header stamps are "
                         f"{abs(off - offsets[topics['joint_states']]) * 1e3:.3g} ms "
                         f"{'ahead of' if off > offsets[topics['joint_states']] else 'behind'} "
                         f"the joint states' against the bag's log times (another clock?); "
                         "the samples are paired by header stamps")
    for what, v in (("positions", q), ("velocities", qd),
                    *((f"{topics[k]}'s values", held[k][0]) for k in held)):
        bad = ~np.isfinite(np.asarray(v, dtype=float))
        if bad.any():
            raise ParameterError(f"{p}: the {what} hold {int(bad.sum())} non-finite value(s) "
                                 f"(first at sample {int(np.argwhere(bad)[0][0]) + 1}); a corrupt "
                                 "log is not learned from", parameter="--samples")
    keys = list(held)
    t, (q, qd), held_vals, resampled = _uniform(st, q, qd, step=sample_time,
                                                series_held=[held[k][0] for k in keys])
    held = {k: (v, held[k][1]) for k, v in zip(keys, held_vals, strict=True)}
    x, xdot, J = _task(setup, q, qd)
    inputs = {}  # role → (source, t, ξ, u, force offset)
    if "command" in held:
        vals, mtype = held["command"]
        if mtype == "geometry_msgs/msg/WrenchStamped":
            u, csrc = vals[:, ax], f"{topics['command']} (task wrench, {'xyz'[ax]})"
        else:
            u, csrc = (_efforts_to_u(setup, J, vals),
                       f"{topics['command']} (joint efforts, J⁻ᵀ)")
        inputs["commanded"] = (csrc, *_samples(adaptation, t, x, xdot, u=u), None)
    if "wrench" in held:
        force = held["wrench"][0][:, ax]
        inputs["measured"] = (f"{topics['wrench']} by (18): F_e − H_d ẍ (the wrench at each "
                              "hold's end)", *_samples(adaptation, t, x, xdot, force=force),
                              0.5)
    use = ("measured" if adaptation.input_source == "measured" and "measured" in inputs
           else "commanded" if "commanded" in inputs else "measured")
    src, t0, xi, u, offset = inputs.pop(use)
    other = next(iter(inputs.values()), None)  # on the first of the same stamps
    u_other = None if other is None else other[3][:u.size]
    files = p if p.is_dir() else (p.parent if (p.parent / "metadata.yaml").is_file() else p)
    return RobotLog(t0, xi, u, "ros2-bag", str(p), _hashes(files), topics, src, resampled,
                    (origin * 1e-9, int(st_ns[-1]) * 1e-9), frames, tuple(notes),
                    dict(offsets), u_other, "" if other is None else other[0], offset)


def _number(text: str, *, row: int, column: str, path: Path) -> float:
    """One field of a libfranka log, refused naming its row and column when not a number."""
    try:
        return float(text)
    except ValueError:
        what = "is empty (a missing value)" if not text.strip() else f"is {text[:20]!r}"
        raise ParameterError(f"{path}: {column} at data row {row} {what}, not a number; a "
                             "corrupt log is not learned from", parameter="--samples") from None


def _read_franka(p: Path, setup, adaptation, n: int, sample_time) -> RobotLog:
    import csv

    from .._validate import check_memory

    # csv's rows of strings take ~6x the text (measured), their floats as much: 20x is room
    check_memory(20 * p.stat().st_size, what=f"the log {p}", parameter="--samples")
    with open(p, newline="", encoding="utf-8-sig") as fh:  # -sig: a BOM is not a column
        rows = list(csv.reader(fh))
    head, body = rows[0], rows[1:]
    try:
        cols = {name: i for i, name in enumerate(head)}
        need = ["time", *[f"state.q[{i}]" for i in range(n)],
                *[f"state.dq[{i}]" for i in range(n)], *[f"cmd.tau_J_d[{i}]" for i in range(n)]]
        missing = [c for c in need if c not in cols]
        if missing:
            raise ParameterError(f"lacks the columns {', '.join(missing[:3])}… for a "
                                 f"{n}-joint robot", parameter="--samples")
        logged = sum(c.startswith("state.q[") for c in head)
        if logged > n:  # its first n columns would be read as this robot's joints
            raise ParameterError(f"logs {logged} joints; the robot has {n}: a log of another "
                                 "robot", parameter="--samples")
        idx = [cols[c] for c in need]
        for k, r in enumerate(body):
            if r and len(r) != len(head):  # a row cut short (a log whose writer was killed)
                raise ParameterError(f"{p}: data row {k + 1} has {len(r)} fields, the header "
                                     f"{len(head)}: missing columns; a corrupt log is not "
                                     "learned from", parameter="--samples")
        A = np.array([[_number(r[i], row=k + 1, column=head[i], path=p) for i in idx]
                      for k, r in enumerate(body) if r])
    except ParameterError:  # a ValueError too, already the one line to say
        raise
    except ValueError as exc:
        raise ParameterError(f"{p} has a value that is not a number: {exc}",
                             parameter="--samples") from exc
    bad = ~np.isfinite(A)
    if bad.any():
        i, j = map(int, np.argwhere(bad)[0])
        raise ParameterError(f"{p} has a non-finite value ({A[i, j]}) in {need[j]} at data row "
                             f"{i + 1} (and {int(bad.sum()) - 1} more): a corrupt log is not "
                             "learned from", parameter="--samples")
    if A.shape[0] < 3:
        raise ParameterError(f"{p} holds {A.shape[0]} rows; a log needs many intervals",
                             parameter="--samples")
    if np.any(np.diff(A[:, 0]) <= 0):  # a repeated or reordered row (checked before pairing)
        i = int(np.flatnonzero(np.diff(A[:, 0]) <= 0)[0]) + 2
        raise ParameterError(f"{p}: time does not increase at data row {i} (a repeated or "
                             "reordered row); a corrupt log is not learned from",
                             parameter="--samples")
    t = A[:, 0] * 1e-3  # libfranka's time is in ms
    q, qd, tau = A[:, 1:1 + n], A[:, 1 + n:1 + 2 * n], A[:, 1 + 2 * n:1 + 3 * n]
    # row k+1's command was computed at row k's state: pair them, drop the last state
    t, q, qd, tau = t[:-1], q[:-1], qd[:-1], tau[1:]
    t, (q, qd), (tau,), resampled = _uniform(t, q, qd, series_held=[tau], step=sample_time)
    x, xdot, J = _task(setup, q, qd)
    t0, xi, u = _samples(adaptation, t, x, xdot, u=_efforts_to_u(setup, J, tau))
    return RobotLog(t0, xi, u, "libfranka", str(p), _hashes(p),
                    {"q": "state.q", "dq": "state.dq", "command": "cmd.tau_J_d"},
                    "cmd.tau_J_d through J⁻ᵀ, paired with the previous state", resampled,
                    (float(t[0]), float(t[-1])))
