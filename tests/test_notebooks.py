"""Every notebook in notebooks/ executes top to bottom (their cells assert against the paper's
tables and the sample-by-sample loop), and is stored executed: its printed output, readable
without running it, is what a fresh run prints (numbers to 1e-6 relative; refresh them with
``python tools/execute_notebooks.py``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def _printed(nb) -> list[str]:
    """The stdout of every code cell, in order."""
    return ["".join(o.get("text", "") for o in c.get("outputs", [])
                    if o.get("output_type") == "stream" and o.get("name") == "stdout")
            for c in nb.cells if c.cell_type == "code"]


def _same(a: str, b: str) -> bool:
    if NUMBER.sub("#", a) != NUMBER.sub("#", b):
        return False
    return all(abs(float(x) - float(y)) <= 1e-6 * max(abs(float(x)), abs(float(y)), 1e-300)
               for x, y in zip(NUMBER.findall(a), NUMBER.findall(b), strict=True))


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 5


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_executed(path):
    import nbformat

    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1)), \
        f"{path.name} is not stored executed: run python tools/execute_notebooks.py"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path):
    import nbclient
    import nbformat

    stored = nbformat.read(path, as_version=4)
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}}).execute()
    for i, (old, new) in enumerate(zip(_printed(stored), _printed(nb), strict=True)):
        assert _same(old, new), (f"{path.name}, code cell {i + 1}: the stored output is stale "
                                 f"(run python tools/execute_notebooks.py)\n{old}\n---\n{new}")
