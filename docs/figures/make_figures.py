"""Regenerate the figures of the README and the docs (seeded, deterministic).

    python docs/figures/make_figures.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hiac_design import (
    default_config,
    desired_stiffness,
    resolve,
    sweep_implementation,
    sweep_nominal,
)

HERE = Path(__file__).parent


def main() -> None:
    cfg = default_config()
    design = resolve(cfg)
    alpha = np.linspace(0, 1, 21)
    delta = np.arange(2, 41) * 1e-3
    nom = sweep_nominal(cfg.target, cfg.environment, cfg.inner_loop,
                        grids={"alpha": alpha, "delta": delta})
    ax = nom.plot(x="delta", y="alpha")
    ax.figure.savefig(HERE / "region_nominal.png", dpi=110)
    plt.close(ax.figure)
    imp = sweep_implementation(design.axes, grids={"alpha": alpha, "delta": delta})
    ax = imp.plot(x="delta", y="alpha")
    ax.figure.savefig(HERE / "region_implementation.png", dpi=110)
    plt.close(ax.figure)
    dm = design.duty_map()
    paper = {name: (desired_stiffness(ke, Q2=3e4, R=1.0), a) for name, ke, a in
             (("soft", 20.0, 0.85), ("medium", 150.0, 0.55), ("stiff", 1000.0, 0.3))}
    axes = dm.plot(paper_points=paper)
    axes[0].figure.savefig(HERE / "duty_map.png", dpi=110)
    plt.close(axes[0].figure)


if __name__ == "__main__":
    main()
