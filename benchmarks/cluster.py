"""Benchmark: the Panda task's sign-off in this process against a Dask cluster of 2 workers.

    python benchmarks/cluster.py [--workers 2]

``hiac-design signoff examples/panda.toml`` run twice in the same run, each in a fresh
process (the baseline first): in-process, then ``--scheduler local --workers 2`` (a
``LocalCluster`` on this machine, its start-up included in the time). The two report folders
are compared file by file, report.json without its ``compute`` block (where it ran).
Final line: one JSON object with ``speedup`` (in-process seconds / cluster seconds),
``identical`` (every report file equal) and both times. A machine with fewer cores than
workers measures the cluster's overhead, not its speed-up: ``cores`` says how many there were.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _signoff(out: Path, *extra: str) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "hiac_design.cli", "signoff",
                        str(ROOT / "examples" / "panda.toml"), "-o", str(out), "--quiet",
                        *extra], capture_output=True, text=True)
    if r.returncode not in (0, 1):
        raise SystemExit(f"signoff {' '.join(extra)} failed: {r.stderr.strip()}")
    return time.perf_counter() - t0


def _same(a: Path, b: Path) -> bool:
    names = sorted(p.name for p in a.iterdir())
    if names != sorted(p.name for p in b.iterdir()):
        return False
    for name in names:
        x, y = (a / name).read_bytes(), (b / name).read_bytes()
        if name == "report.json":
            x, y = json.loads(x), json.loads(y)
            x.pop("compute")
            y.pop("compute")
        if x != y:
            return False
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    workers = ap.parse_args().workers
    with tempfile.TemporaryDirectory() as tmp:
        here, there = Path(tmp) / "here", Path(tmp) / "there"
        t_here = _signoff(here)
        t_there = _signoff(there, "--scheduler", "local", "--workers", str(workers))
        identical = _same(here, there)
        compute = json.loads((there / "report.json").read_text())["compute"]
    out = {"in_process_seconds": t_here, "cluster_seconds": t_there,
           "speedup": t_here / t_there, "identical": identical, "workers": workers,
           "cores": os.cpu_count(), "chunks": compute["chunks"],
           "retried": compute["retried"]}
    print(f"Panda sign-off: {t_here:.1f} s in this process, {t_there:.1f} s on a local "
          f"cluster of {workers} workers ({compute['chunks']} chunks): "
          f"{out['speedup']:.2f}x; reports identical: {identical}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
