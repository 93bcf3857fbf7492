"""Robot logs for stage 1: the CSV of an Algorithm-1 experiment, read by its header.

A log has one header line and the columns ``t, ξ_1…ξ_m, u_1…u_r`` (time, the stage-1 state
ξ = [ẋ, x, z] and the input F_ev). Everything that can be wrong with a file is refused here,
before any number is computed, with the flag that named the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import ParameterError

__all__ = []


_HEADER_MAX = 4096  # characters: a header names a few columns


def load_samples_csv(path: str | Path, *, m: int, r: int, names=None,
                     name: str = "--samples"):
    r"""Read logged samples from CSV with columns t, ξ_1…ξ_m, u_1…u_r (one header line).

    With ``names`` (the expected header, e.g. :func:`~hiac_design.stage1.from_log.log_header`)
    the columns are taken by name, in any order; an unknown or missing name is refused with
    the expected header. Refused with a :class:`ParameterError` naming ``name``: a missing
    file, one too large for memory, a separator other than ",", text that is not numbers,
    non-finite values, fewer than 3 samples.

    Parameters
    ----------
    path : the CSV file.
    m : the number of state columns ξ.
    r : the number of input columns u.
    names : the expected header, to take the columns by name (None: by position).
    name : the parameter an error blames (the command-line flag).

    Returns
    -------
    tuple of numpy.ndarray
        (t, ξ, u): the times (samples,), the states (samples, m), the inputs (samples, r).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from hiac_design import load_samples_csv
    >>> p = pathlib.Path(tempfile.mkdtemp()) / 'log.csv'
    >>> _ = p.write_text('t,xi_1,u_1\n0,1,0\n0.001,2,1\n0.002,3,0\n')
    >>> t, xi, u = load_samples_csv(p, m=1, r=1)
    >>> xi.ravel().tolist()
    [1.0, 2.0, 3.0]
    """
    import warnings

    p = Path(path)
    header = _csv_header(p, path=path, name=name)
    want = 1 + m + r
    order = _column_order(header, names, want=want, path=path, name=name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an empty or header-only file warns: refuse it
        try:
            arr = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
        except (ValueError, UserWarning) as exc:
            raise ParameterError(f"{path} is not a table of numbers below its header "
                                 f"({' '.join(str(exc).split())[:120]})",
                                 parameter=name) from None
    if arr.shape[1] != want:
        raise ParameterError(f"expected {want} columns (t, ξ_1..ξ_{m}, u_1..u_{r}), got "
                             f"{arr.shape[1]}", parameter="csv" if names is None else name)
    if arr.shape[0] < 3:
        raise ParameterError(f"{path} holds {arr.shape[0]} samples; a log needs many "
                             f"intervals", parameter=name)
    if not np.all(np.isfinite(arr)):
        row = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0]) + 2
        raise ParameterError(f"{path}: line {row} holds a value that is not finite",
                             parameter=name)
    arr = arr[:, order]
    return arr[:, 0], arr[:, 1:1 + m], arr[:, 1 + m:]

def _csv_header(p: Path, *, path, name: str) -> str:
    """The header line of the CSV file ``p``, after the checks that need only the file and its
    first line: a folder or a bag's database without its metadata, a missing file, one too
    large for memory, binary text, a line too long to be a header, another separator."""
    from .._validate import check_memory

    if p.is_dir():
        raise ParameterError(f"{path} is a folder without metadata.yaml, not a ROS 2 bag; give "
                             "a bag folder (with the metadata.yaml ros2 bag record writes), a "
                             "libfranka log or a CSV file", parameter=name)
    if p.suffix == ".db3" and p.is_file():
        raise ParameterError(f"{path} is a SQLite bag file without the metadata.yaml of its "
                             "folder; give the bag folder ros2 bag record wrote",
                             parameter=name)
    if not p.is_file():
        raise ParameterError(f"{path}: no such file", parameter=name)
    check_memory(3 * p.stat().st_size, what=f"the log {path}", parameter=name)
    with p.open(encoding="utf-8-sig", errors="replace") as f:  # -sig: Excel's BOM
        header = f.readline(_HEADER_MAX + 1)
    if "\x00" in header or "\ufffd" in header:
        raise ParameterError(f"{path} is not text (its first line holds NUL or non-UTF-8 "
                             "bytes); give a CSV file", parameter=name)
    if len(header) > _HEADER_MAX:
        raise ParameterError(f"{path}: the first line is longer than {_HEADER_MAX} characters, "
                             "not a header; give a CSV file whose first line names the columns",
                             parameter=name)
    header = header.strip()
    for sep in (";", "\t", "|"):
        if sep in header and "," not in header:
            raise ParameterError(f"{path} is separated by {sep!r}; write it comma-separated "
                                 f"(CSV)", parameter=name)
    return header


def _column_order(header: str, names, *, want: int, path, name: str) -> list[int]:
    """The columns' order: by position, or by the expected header ``names`` (any order)."""
    fields = [h.strip() for h in header.split(",")]
    order = list(range(want))
    if names is not None:
        names = list(names)
        # one column of its kind may drop or add the index ("z" for "z1", "x1" for "x")
        fields = [f + "1" if f not in names and f + "1" in names else
                  f[:-1] if f not in names and f.endswith("1") and f[:-1] in names else f
                  for f in fields]
        if sorted(fields) != sorted(names):
            missing = [n for n in names if n not in fields]
            unknown = [f if len(f) <= 40 else f[:37] + "..." for f in fields if f not in names]
            raise ParameterError(
                f"{path}: the header must name the columns {', '.join(names)} (any order); "
                + (f"missing {', '.join(missing)}" if missing else "")
                + ("; " if missing and unknown else "")
                + (f"unknown {', '.join(unknown)}" if unknown else ""), parameter=name)
        order = [fields.index(n) for n in names]
    return order
