"""libfranka's ``logToCSV`` files as stage 1's samples (:mod:`.logs`' notes).

libfranka logs each robot state with the command that was last sent, computed from the
*previous* state: the command of row n+1 is paired with the state of row n, and the last
state is dropped; u is ``cmd.tau_J_d`` through J⁻ᵀ.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import ParameterError
from .log_samples import RobotLog, _efforts_to_u, _hashes, _samples, _task, _uniform

__all__ = []

FRANKA_HEAD = "time,success_rate,"  # logToCSV's first columns (the rest are read by name)


def _number(text: str, *, row: int, column: str, path: Path) -> float:
    """One field of a libfranka log, refused naming its row and column when not a number."""
    try:
        return float(text)
    except ValueError:
        what = "is empty (a missing value)" if not text.strip() else f"is {text[:20]!r}"
        raise ParameterError(f"{path}: {column} at data row {row} {what}, not a number; a "
                             "corrupt log is not learned from", parameter="--samples") from None


def read_franka(p: Path, setup, adaptation, n: int, sample_time) -> RobotLog:
    """A libfranka log's samples, every malformed row refused naming it."""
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
