"""Every notebook in notebooks/ executes top to bottom (their cells assert against the paper's
tables and the sample-by-sample loop), and is stored executed: its printed output, readable
without running it, is what a fresh run prints (numbers to 1e-6 relative; refresh them with
``python tools/execute_notebooks.py``), with an absolute allowance of ``ROUNDOFF`` = 1e-11:
the round-off a BLAS kernel leaves in a quantity of order one that came through an
ill-conditioned solve (ADP's relative error on exact sampled data, 2.2e-7, moves by 3e-13
between kernels). A printed number below ``FLOOR`` = 1e-10 in magnitude is round-off entirely
(a residual, the error of an exact method): stored and fresh must both be below the floor,
and their digits, which are the kernel's, are not compared."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
FLOOR = 1e-10
ROUNDOFF = 1e-11


def _printed(nb) -> list[str]:
    """The stdout of every code cell, in order."""
    return ["".join(o.get("text", "") for o in c.get("outputs", [])
                    if o.get("output_type") == "stream" and o.get("name") == "stdout")
            for c in nb.cells if c.cell_type == "code"]


def _same(a: str, b: str) -> bool:
    if NUMBER.sub("#", a) != NUMBER.sub("#", b):
        return False
    return all(_same_number(float(x), float(y))
               for x, y in zip(NUMBER.findall(a), NUMBER.findall(b), strict=True))


def _same_number(x: float, y: float) -> bool:
    if max(abs(x), abs(y)) < FLOOR:  # both round-off
        return True
    return abs(x - y) <= 1e-6 * max(abs(x), abs(y)) + ROUNDOFF


def test_the_comparison_can_fail():
    """Not vacuous: a changed digit, a changed word and round-off grown past the floor are
    each stale; round-off's own digits are not."""
    assert _same("error 1.86e-13, K = 79.13", "error 6.07e-14, K = 79.13")
    assert not _same("error 1.86e-13, K = 79.13", "error 1.86e-13, K = 79.14")
    assert not _same("error 1.86e-13", "residual 1.86e-13")
    assert not _same("error 1.86e-13", "error 3e-9")
    assert _same("2.204377e-07", "2.204380e-07") and not _same("2.2044e-07", "2.2046e-07")


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 5


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_executed(path):
    import nbformat

    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1)), \
        f"{path.name} is not stored executed: run python tools/execute_notebooks.py"


# The BLAS kernel the notebooks' own kernel runs on: the machine's unless
# HIAC_NOTEBOOK_CORETYPE names one of OpenBLAS's (CI runs them under Sandybridge: their stored
# outputs are the kernel's they were executed on, so a fresh run under another one is what
# tells a printed digit that depends on the machine; docs/testing.md).
CORETYPE = "HIAC_NOTEBOOK_CORETYPE"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, monkeypatch):
    import nbclient
    import nbformat

    if os.environ.get(CORETYPE):  # the notebook's kernel is a process of its own: set there
        monkeypatch.setenv("OPENBLAS_CORETYPE", os.environ[CORETYPE])
    stored = nbformat.read(path, as_version=4)
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}}).execute()
    for i, (old, new) in enumerate(zip(_printed(stored), _printed(nb), strict=True)):
        assert _same(old, new), (f"{path.name}, code cell {i + 1}: the stored output is stale "
                                 f"(run python tools/execute_notebooks.py)\n{old}\n---\n{new}")
