"""What contact onset does to α*: the robot's J2 over the duty cycles j/N with the environment
attached from the start (the linear model's case) and reached by an approach (unilateral
contact, 5 mm at 2 cm/s), on both robots and both engines.

    python examples/contact_onset.py [--figure docs/figures/contact_onset.png]

Prints the markdown table of docs/contact.md (tests/test_mujoco.py recomputes its Panda row).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hiac_design import load_config, resolve
from hiac_design.design import robot_of

ROOT = Path(__file__).resolve().parents[1]
APPROACH = (0.005, 0.02)
CASES = {"Panda (examples/panda.toml)": "panda.toml",
         "two-link arm (examples/two_link.toml)": "two_link.toml"}


def alpha_curve(example: str, engine: str, contact: str):
    """(α grid, J2 per α, α*, losses per α) of one robot, engine and contact."""
    cfg = load_config(ROOT / "examples" / example)
    design = resolve(cfg)
    axis = design.axes[0]
    setup = robot_of(cfg.robot).with_(
        engine=engine, contact=contact,
        approach=APPROACH if contact == "unilateral" else None)
    alphas = np.arange(axis.N + 1) / axis.N
    runs = setup.simulate(axis, alphas=alphas, horizon=design.horizon)
    J2 = np.where(runs.usable, runs.J2, np.nan)
    a_opt = float(alphas[np.nanargmin(J2)]) if np.isfinite(J2).any() else float("nan")
    return alphas, J2, a_opt, np.array([c["losses"] for c in runs.contact])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--figure", default=None)
    args = ap.parse_args()
    rows, curves = [], {}
    for name, example in CASES.items():
        for engine in ("native", "mujoco"):
            att = alpha_curve(example, engine, "attached")
            uni = alpha_curve(example, engine, "unilateral")
            curves[(name, engine)] = (att, uni)
            bounced = int(np.sum(uni[3] > 0))
            rows.append(f"| {name} | {engine} | {att[2]:g} | {uni[2]:g} | {bounced} of "
                        f"{len(uni[0])} |")
    print("| robot | engine | α* attached | α* after an approach | α with a loss of "
          "contact |\n|---|---|---|---|---|")
    print("\n".join(rows))
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), layout="constrained")
        for ax, name in zip(axes, CASES, strict=True):
            for engine, ls in (("native", "-"), ("mujoco", "--")):
                att, uni = curves[(name, engine)]
                ax.semilogy(att[0], att[1], ls, color="C0", label=f"attached, {engine}")
                ax.semilogy(uni[0], uni[1], ls, color="C1", label=f"approach, {engine}")
            ax.set_title(name.split(" (")[0], fontsize=9)
            ax.set_xlabel("α")
            ax.set_ylabel("J2 [m²·s]")
            ax.legend(fontsize=7)
        fig.savefig(args.figure, dpi=110)


if __name__ == "__main__":
    main()
