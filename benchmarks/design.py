"""Benchmark: the design's batched judge against the sign-off's box checks per candidate.

    python benchmarks/design.py [--candidates 16]

The same candidates (a seeded Sobol sample of the embedded default's search space) judged two
ways in the same run: by ``gain_design.judge`` (every duty cycle at once: the implementation
model over the stiffness range, the box's corners and grid, the nominal model, α* and its
sensitivity over the box, batched period maps), and, the baseline, by running the sign-off's
own stage-2 and box checks once per candidate at the α the judge chose (``_stage2_checks`` and
``box_checks`` of a design of that candidate: what a search would pay calling the sign-off).
Then the embedded default's whole design (``design_gains`` with its defaults) is timed.

Final line: one JSON object with ``speedup`` (baseline seconds per candidate / judge seconds
per candidate), both rates (candidates per second), ``design_seconds`` and ``cores``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import matplotlib

matplotlib.use("Agg")


def main() -> None:
    import matplotlib.pyplot as plt
    from scipy.stats import qmc

    from hiac_design import default_config, resolve
    from hiac_design.gain_design import design_gains, judge, search_space
    from hiac_design.signoff.box import box_checks
    from hiac_design.signoff.checks import stage2_checks

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", type=int, default=16)
    n = ap.parse_args().candidates
    cfg = default_config()
    space = search_space(cfg)
    points = qmc.Sobol(d=len(space), scramble=True, seed=1).random(n)
    values = [{t.key: t.value(x) for t, x in zip(space, u, strict=True)} for u in points]
    judge(cfg, values[0])  # warm: imports and caches belong to neither side
    t0 = time.perf_counter()
    judged = [judge(cfg, v) for v in values]
    t_judge = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for v, j in zip(values, judged, strict=True):
        d = resolve(cfg.with_keys({**v, "switching.duty_cycle": j.values[
            "switching.duty_cycle"]}))
        figures, tables = [], []
        stage2_checks(d, figures, tables)
        box_checks(d, figures, tables)
        for _, _, fig in figures:
            plt.close(fig)
    t_base = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    found = design_gains(cfg)
    t_design = time.perf_counter() - t0
    print(f"judge: {1 / t_judge:.3g} candidates/s; the sign-off's checks per candidate: "
          f"{1 / t_base:.3g} candidates/s; the default's design: {t_design:.1f} s "
          f"({len(found.candidates)} candidates, passed: {found.passed})")
    print(json.dumps({"speedup": t_base / t_judge, "judge_per_second": 1 / t_judge,
                      "signoff_checks_per_second": 1 / t_base, "design_seconds": t_design,
                      "design_candidates": len(found.candidates),
                      "design_passed": bool(found.passed), "candidates": n,
                      "cores": os.cpu_count()}))


if __name__ == "__main__":
    main()
