"""Start-up time of the light commands, against the floor of the same run.

    python benchmarks/cli_startup.py [--repeats 5]

Each command is run as a fresh process (``python -m hiac_design.cli ...``), so the time is
what a user waits for: interpreter start, imports, the work, the output. The baseline measured
in the same run is a process that only imports numpy and scipy.linalg (the floor any command
of the toolbox pays). Reported: the median wall time of each command, its ratio to the
baseline, and the import time of the heaviest modules for ``lqr`` (``-X importtime``).
The final line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

COMMANDS = {
    "lqr": ["lqr", "--json"],
    "stiffness": ["stiffness", "--environment", "20", "--json"],
    "cost": ["cost", "--json"],
}
BASELINE = [sys.executable, "-c", "import numpy, scipy.linalg"]


def _wall(argv: list[str], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _heaviest_imports(argv: list[str], top: int = 5) -> dict[str, float]:
    err = subprocess.run([sys.executable, "-X", "importtime", "-m", "hiac_design.cli", *argv],
                         check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True).stderr
    rows = []
    for line in err.splitlines():
        if line.startswith("import time:") and "|" in line:
            _, cumulative, name = line[len("import time:"):].split("|")
            if cumulative.strip().isdigit() and not name.startswith("  "):
                rows.append((int(cumulative) / 1e6, name.strip()))
    return {name: round(s, 3) for s, name in sorted(rows, reverse=True)[:top]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    _wall(BASELINE, 1)  # warm the file cache
    base = _wall(BASELINE, args.repeats)
    out = {"baseline_seconds": base}
    for name, argv in COMMANDS.items():
        _wall([sys.executable, "-m", "hiac_design.cli", *argv], 1)
        s = _wall([sys.executable, "-m", "hiac_design.cli", *argv], args.repeats)
        out[f"{name}_seconds"] = s
        out[f"{name}_ratio"] = s / base
        print(f"{name:10s}: {s:.3f} s median of {args.repeats} ({s / base:.2f}x the floor "
              f"of {base:.3f} s)")
    out["lqr_heaviest_imports"] = _heaviest_imports(COMMANDS["lqr"])
    print("lqr, heaviest top-level imports [s]:", out["lqr_heaviest_imports"])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
