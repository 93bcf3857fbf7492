"""The command line's one BLAS thread against the BLAS library's own threads, same run.

    python benchmarks/blas_threads.py [--command design]

The toolbox's linear algebra is many small matrices, so ``hiac_design.cli`` sets
``OPENBLAS_NUM_THREADS=1`` (unless the environment sets it). This runs one command as a fresh
process twice: as the command line runs it, and with ``OPENBLAS_NUM_THREADS`` set to the
machine's cores (what numpy's OpenBLAS does by default), and reports each one's wall time and
CPU time (its children's ``resource`` usage) and the ratios. Both runs must write the same
result (the design's ``design.json``, its output path aside). The final line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run(argv: list[str], threads: str | None, out: Path) -> tuple[float, float, dict]:
    env = dict(os.environ)
    env.pop("OPENBLAS_NUM_THREADS", None)
    if threads is not None:
        env["OPENBLAS_NUM_THREADS"] = threads
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hiac_design.cli", *argv, "-o", str(out), "--quiet"],
                   check=False, stdout=subprocess.DEVNULL, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    result = json.loads((out / "design.json").read_text()) if (out / "design.json").exists() \
        else {}
    result.pop("output", None)
    return wall, cpu, result


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--command", default="design", help="the command to run (default: design)")
    args = p.parse_args()
    cores = str(os.cpu_count() or 1)
    with tempfile.TemporaryDirectory() as tmp:
        one = _run([args.command], None, Path(tmp) / "one")
        many = _run([args.command], cores, Path(tmp) / "many")
    same = one[2] == many[2]
    print(f"{args.command}: one BLAS thread {one[0]:.1f} s wall, {one[1]:.1f} s CPU; "
          f"{cores} threads {many[0]:.1f} s wall, {many[1]:.1f} s CPU; same result: {same}")
    print(json.dumps({"command": args.command, "cores": int(cores),
                      "one_thread_wall_s": one[0], "one_thread_cpu_s": one[1],
                      "library_threads_wall_s": many[0], "library_threads_cpu_s": many[1],
                      "wall_ratio": many[0] / one[0], "cpu_ratio": many[1] / one[1],
                      "same_result": same}))


if __name__ == "__main__":
    main()
