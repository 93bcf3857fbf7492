"""A fuzzer over the logs ``--samples`` reads: the toolbox's CSV, libfranka's logToCSV file and
a ROS 2 bag, each a clean log with one thing corrupted (a value's type, a NaN, a missing
field, columns or joints reordered, a duplicated column or message, another frame, another
message type, a byte-order mark).

What must hold for every case, as the command line sees it:

- the reader and the learning raise nothing but the toolbox's own errors (exit 2 for bad
  input, exit 1 for a result that does not exist): never an internal error (exit 3);
- a corruption that makes the data wrong is refused (exit 2), naming ``--samples`` or the
  ``[log]`` key at fault: no answer is computed from corrupt data;
- a change that leaves the data the same (columns or joints in another order, matched by name;
  a BOM) gives the same samples as the clean log, to the last bit.

Every kind is tried on every format; where it strikes is hypothesis's draw, from the suite's
fixed seed (the same examples on every machine and run).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hiac_design import default_config, load_config
from hiac_design.design import robot_of
from hiac_design.exceptions import HiacError, SolverError
from hiac_design.robots.logs import read_robot_log
from hiac_design.stage1.from_log import learn_from_log, learn_from_samples

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = 8  # per (format, kind): 31 kinds, 248 examples (>= 200, the acceptance's floor)

# the keys a refusal of a log may name (what the user must change)
LOG_KEYS = {"--samples", "log.joint_states", "log.wrench", "log.command",
            "implementation.sample_time"}

CSV_CORRUPT = ("nan", "text", "empty", "short_row", "duplicated_column", "unknown_column",
               "duplicated_row", "swapped_rows")
CSV_SAME = ("reordered_columns", "bom")
BAG_CORRUPT = ("nan_position", "nan_force", "short_velocity", "short_position",
               "renamed_once", "duplicated_stamp", "frame_once", "frame_unknown",
               "wrench_is_joint_state", "no_command_topic")
BAG_SAME = ("reordered_joints",)


def _outcome(read, learn):
    """("refused", parameter) | ("no result", None) | ("answer", samples): anything else is
    an internal error and fails the test."""
    try:
        samples = read()
    except SolverError:
        return "no result", None
    except HiacError as exc:
        return "refused", exc.parameter
    try:
        learn(samples)
    except SolverError:
        pass
    except HiacError as exc:
        return "refused", exc.parameter
    return "answer", samples


def _check(kind: str, same: bool, outcome, clean) -> None:
    what, value = outcome
    if same:
        assert what == clean[0], (kind, outcome)
        if what == "answer":
            for a, b in zip(value, clean[1], strict=True):
                np.testing.assert_array_equal(a, b)
    else:
        assert what == "refused", f"{kind}: corrupt data gave {what}"
        assert value in LOG_KEYS, f"{kind}: refused naming {value!r}"


# --- the toolbox's CSV ------------------------------------------------------------------------

@functools.cache
def csv_base():
    lines = (ROOT / "examples" / "medium_1khz.csv").read_text().splitlines()
    return lines[:601]  # the header and 600 samples (enough for Algorithm 1's intervals)


def _corrupt(head, rows, kind: str, row: int, col: int, *, fixed: int, sep: str,
             other_column: str | None = None, rename=lambda h: h + "_old") -> str:
    """The log text with one ``kind`` of corruption at (``row``, ``col``), the first ``fixed``
    columns (time and the like) left alone; a duplicated column is ``other_column`` (default:
    the same name again), an unknown one ``rename``'s."""
    head, rows = list(head), [list(r) for r in rows]
    row %= len(rows)
    col = fixed + col % (len(head) - fixed)
    if kind == "nan":
        rows[row][col] = "nan"
    elif kind == "text":
        rows[row][col] = "0.1.2"
    elif kind == "empty":
        rows[row][col] = ""
    elif kind == "short_row":
        rows[row] = rows[row][:-1]
    elif kind == "duplicated_column":
        head = [*head, other_column or head[col]]
        rows = [[*r, r[col]] for r in rows]
    elif kind == "unknown_column":
        head[col] = rename(head[col])
    elif kind == "duplicated_row":
        rows.insert(row, list(rows[row]))
    elif kind == "swapped_rows":
        j = row + 1 if row + 1 < len(rows) else row - 1
        rows[row], rows[j] = rows[j], rows[row]
    elif kind == "reordered_columns":
        perm = [*range(fixed), *list(np.roll(np.arange(fixed, len(head)), col + 1))]
        head = [head[i] for i in perm]
        rows = [[r[i] for i in perm] for r in rows]
    text = sep.join(head) + "\n" + "\n".join(",".join(r) for r in rows) + "\n"
    return ("\ufeff" + text) if kind == "bom" else text


def _csv_variant(lines, kind: str, row: int, col: int) -> str:
    return _corrupt(lines[0].split(", "), [r.split(",") for r in lines[1:]], kind, row, col,
                    fixed=0, sep=", ")


def _csv_outcome(path: Path):
    cfg = default_config()

    def read():
        return learn_from_log(cfg.environment, cfg.adaptation, path, bootstrap=0)

    outcome = _outcome(read, lambda lg: None)
    if outcome[0] == "answer":  # the learned K is what a changed-but-same log must repeat
        return "answer", (outcome[1].result.K,)
    return outcome


# --- libfranka's logToCSV ---------------------------------------------------------------------

def _franka_lines(rows: int = 400) -> list[list[str]]:
    """A plausible 2-joint log: the arm's start pose and a slow motion, 1 ms apart."""
    q0 = np.array([2.1, -2.3])
    cols = ["time", "success_rate", *[f"{n}[{i}]" for n in ("state.q", "state.dq",
                                                            "cmd.tau_J_d") for i in range(2)]]
    out = [cols]
    for k in range(rows):
        t = k * 1e-3
        q = q0 + 0.01 * np.sin(2 * np.pi * np.array([1.0, 1.3]) * t)
        dq = 0.01 * 2 * np.pi * np.array([1.0, 1.3]) * np.cos(2 * np.pi * np.array([1.0, 1.3]) * t)
        tau = np.array([0.3, -0.2]) * np.cos(3.0 * t)
        out.append([repr(k * 1.0), "1.0", *[repr(float(v)) for v in (*q, *dq, *tau)]])
    return out


def _franka_variant(kind: str, row: int, col: int) -> str:
    lines = _franka_lines()  # a duplicated joint column is a third joint: another robot's log
    return _corrupt(lines[0], lines[1:], kind, row, col, fixed=2, sep=",",
                    other_column="state.q[2]", rename=lambda h: h.replace("[", "_["))


@functools.cache
def bag_config():
    cfg = load_config(ROOT / "examples" / "two_link_bag.toml")
    return cfg, robot_of(cfg.robot)


def _robot_outcome(path: Path, cfg, setup):
    def read():
        rl = read_robot_log(path, setup=setup, adaptation=cfg.adaptation, log=cfg.log,
                            sample_time=cfg.implementation.sample_time)
        return rl.t, rl.xi, rl.u

    def learn(samples):
        learn_from_samples(cfg.environment, cfg.adaptation, *samples, method="held",
                           bootstrap=0)

    return _outcome(read, learn)


# --- ROS 2 bags -------------------------------------------------------------------------------

@functools.cache
def bag_messages():
    """The example bag's first 300 samples: (topic, msgtype, log time, message) in order."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    out, count = [], {}
    with AnyReader([ROOT / "examples" / "two_link_bag"], default_typestore=ts) as rd:
        for c, logged, raw in rd.messages():
            if count.get(c.topic, 0) >= 300:
                continue
            count[c.topic] = count.get(c.topic, 0) + 1
            out.append((c.topic, c.msgtype, int(logged), rd.deserialize(raw, c.msgtype)))
    return out


def _write_bag(path: Path, messages, kind: str, index: int) -> None:
    import copy

    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    js_msgs = [m for m in messages if m[0] == "/joint_states"]
    i = index % len(js_msgs)
    target = js_msgs[max(i, 1) if kind == "duplicated_stamp" else i][3]  # one before it
    wrench = [m for m in messages if m[0] == "/ft_sensor/wrench"]
    w_target = wrench[index % len(wrench)][3]
    prev_stamp = None
    with Writer(path, version=9) as w:
        conns = {}
        for topic, mtype, logged, msg in messages:
            if kind == "no_command_topic" and topic == "/hiac/command":
                continue
            if kind == "wrench_is_joint_state" and topic == "/ft_sensor/wrench":
                mtype, msg = "sensor_msgs/msg/JointState", copy.deepcopy(js_msgs[0][3])
            if topic not in conns:
                conns[topic] = w.add_connection(topic, mtype, typestore=ts)
            m = msg
            if msg is target or msg is w_target or (
                    kind == "reordered_joints" and mtype == "sensor_msgs/msg/JointState"):
                m = copy.deepcopy(msg)
            if msg is target:
                if kind == "nan_position":
                    m.position[index % 2] = np.nan
                elif kind == "short_velocity":
                    m.velocity = m.velocity[:1].copy()
                elif kind == "short_position":
                    m.position = m.position[:1].copy()
                elif kind == "renamed_once":
                    m.name = ["joint1", "elbow"]
                elif kind == "duplicated_stamp" and prev_stamp is not None:
                    m.header = T["std_msgs/msg/Header"](stamp=prev_stamp,
                                                        frame_id=m.header.frame_id)
            if msg is w_target:
                if kind == "nan_force":
                    m.wrench.force.x = np.nan
                elif kind == "frame_once":
                    m.header.frame_id = "tool0"
            if kind == "frame_unknown" and topic == "/ft_sensor/wrench":
                m = copy.deepcopy(msg)
                m.header.frame_id = "tool0"
            if kind == "reordered_joints" and mtype == "sensor_msgs/msg/JointState" \
                    and topic == "/joint_states":
                m.name = list(m.name)[::-1]
                for f in ("position", "velocity", "effort"):
                    setattr(m, f, np.asarray(getattr(m, f))[::-1].copy())
            if topic == "/joint_states":
                prev_stamp = msg.header.stamp
            w.write(conns[topic], logged, ts.serialize_cdr(m, mtype))


# --- the fuzzer ---------------------------------------------------------------------------

CASES = [("bag", k) for k in BAG_CORRUPT + BAG_SAME] + [
    (f, k) for f in ("csv", "libfranka") for k in CSV_CORRUPT + CSV_SAME]


@settings(max_examples=EXAMPLES, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(row=st.integers(0, 10**6), col=st.integers(0, 10**6))
@pytest.mark.parametrize(("fmt", "kind"), CASES)
def test_a_corrupt_log_is_refused_and_a_reordered_one_reads_the_same(
        fmt, kind, row, col, tmp_path_factory):
    """Every (format, kind) is tried (parametrised), at hypothesis's rows and columns."""
    tmp = tmp_path_factory.mktemp("fuzz")
    if fmt == "bag":
        cfg, setup = bag_config()
        _write_bag(tmp / "clean", bag_messages(), "clean", row)
        _write_bag(tmp / "bag", bag_messages(), kind, row)
        clean = _robot_outcome(tmp / "clean", cfg, setup)
        got = _robot_outcome(tmp / "bag", cfg, setup)
        _check(f"bag: {kind}", kind in BAG_SAME, got, clean)
        return
    if fmt == "csv":
        (tmp / "clean.csv").write_text(_csv_variant(csv_base(), "clean", row, col))
        (tmp / "log.csv").write_text(_csv_variant(csv_base(), kind, row, col), encoding="utf-8")
        clean, got = _csv_outcome(tmp / "clean.csv"), _csv_outcome(tmp / "log.csv")
    else:
        cfg, setup = bag_config()
        (tmp / "clean.csv").write_text(_franka_variant("clean", row, col))
        (tmp / "log.csv").write_text(_franka_variant(kind, row, col), encoding="utf-8")
        clean = _robot_outcome(tmp / "clean.csv", cfg, setup)
        got = _robot_outcome(tmp / "log.csv", cfg, setup)
    _check(f"{fmt}: {kind}", kind in CSV_SAME, got, clean)
