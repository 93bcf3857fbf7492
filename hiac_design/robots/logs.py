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

from pathlib import Path

import numpy as np

from ..exceptions import ParameterError
from .franka_log import FRANKA_HEAD, read_franka
from .log_samples import (
    RobotLog,
    _axis_index,
    _efforts_to_u,
    _hashes,
    _samples,
    _task,
    _uniform,
)

__all__ = ["RobotLog", "log_kind", "read_robot_log"]

_MCAP_MAGIC = b"\x89MCAP0\r\n"
# the frame names a robot without named frames (the two-link arm) takes as its base
_BASE_NAMES = ("", "base", "base_link", "world")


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
            head = fh.read(len(FRANKA_HEAD) + 3)
        head = head.removeprefix(b"\xef\xbb\xbf")  # a BOM (a file saved by a spreadsheet)
        if head.startswith(FRANKA_HEAD.encode()):
            return "libfranka"
        if head.startswith(_MCAP_MAGIC):  # a bare MCAP file: rosbags reads it alone
            return "ros2-bag"
    return None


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


def _joint_states(states, topic: str, names, n: int, *, log):
    """(stamps in ns, seconds from the first, q, q̇, notes) of the joint states, by the robot's
    joint names; q̇ by central differences where none is logged and the log allows it."""
    st_ns, rows, jnames, _ = states
    if st_ns.size < 3:
        raise ParameterError(f"{topic} holds {st_ns.size} messages; a log "
                             "needs many intervals", parameter="--samples")
    origin = int(st_ns[0])  # seconds from the first joint state (exact in int nanoseconds)
    st = (st_ns - origin) * 1e-9
    order = _order(jnames, list(names), n, topic=topic)
    _check_fields(rows, 0, len(jnames), topic=topic, what="position")
    q = np.array([r[0][order] for r in rows])
    notes = []
    if all(r[1].size == 0 for r in rows):  # no velocities logged: from the positions
        if log.joint_velocity != "from-positions":
            raise ParameterError(f"{topic} logs no velocity (its field is "
                                 "empty); log it, or set [log] joint_velocity = "
                                 '"from-positions" to difference the positions',
                                 parameter="log.joint_states")
        qd = np.gradient(q, st, axis=0)
        notes.append(f"{topic}: no velocity logged; q̇ by central "
                     "differences of the positions on their stamps")
    elif any(r[1].size != len(r[0]) for r in rows):
        raise ParameterError(f"{topic}: the velocity field must have one "
                             "value per joint in every message (or be empty in all of them)",
                             parameter="log.joint_states")
    else:
        qd = np.array([r[1][order] for r in rows])
    return st_ns, st, q, qd, notes


def _inputs(held: dict, topics: dict, setup, adaptation, t, x, xdot, J):
    """Stage 1's input from the held topics, as ``[adaptation] input_source`` asks: (its
    source, t, ξ, u, the force offset, the other input or None)."""
    ax = _axis_index(setup)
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
    return src, t0, xi, u, offset, other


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
        return read_franka(p, setup, adaptation, n, sample_time)
    if log is None:
        raise ParameterError("a ROS 2 bag needs a [log] section naming its topics "
                             "(joint_states, and command or wrench)", parameter="log")
    _axis_index(setup)  # a task axis a log cannot map, refused before the bag is read
    topics = {k: v for k, v in (("joint_states", log.joint_states), ("wrench", log.wrench),
                                ("command", log.command)) if v is not None}
    data, frames, offsets = _read_bag(p, topics)
    st_ns, st, q, qd, notes = _joint_states(data["joint_states"], topics["joint_states"],
                                            names, n, log=log)
    origin = int(st_ns[0])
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
    src, t0, xi, u, offset, other = _inputs(held, topics, setup, adaptation, t, x, xdot, J)
    u_other = None if other is None else other[3][:u.size]
    files = p if p.is_dir() else (p.parent if (p.parent / "metadata.yaml").is_file() else p)
    return RobotLog(t0, xi, u, "ros2-bag", str(p), _hashes(files), topics, src, resampled,
                    (origin * 1e-9, int(st_ns[-1]) * 1e-9), frames, tuple(notes),
                    dict(offsets), u_other, "" if other is None else other[0], offset)
