"""The sign-off's figures that are drawn from a model, not from a check's own numbers: the
tracking error of the implementation model at impedance, admittance and the chosen α.
"""

from __future__ import annotations

import numpy as np

__all__ = ["time_figure"]


def time_figure(design, stiffness: float):
    """x − x_ref over the horizon for impedance, admittance and the chosen α (linear loop,
    the worst axis' ρ decides which axis is drawn)."""
    import matplotlib.pyplot as plt

    from ..stage2.implementation import evaluate, simulate_loop

    axis = max(design.axes, key=lambda a: evaluate(a.with_(Gm=stiffness), design.alpha,
                                                   horizon=design.horizon).spectral_radius)
    axis = axis.with_(Gm=stiffness)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
    runs = []
    for a, label in ((0.0, "impedance (α = 0)"), (1.0, "admittance (α = 1)"),
                     (design.alpha, f"chosen α = {design.alpha_snapped:g}")):
        with np.errstate(over="ignore", invalid="ignore"):  # an unstable trace diverges
            r = simulate_loop(axis, a, horizon=design.horizon)
        runs.append((r.t, r.x - r.x_ref, label, evaluate(axis, a, horizon=design.horizon).stable))
    # the scale of the stable traces: a diverging one would fill the axes and hide them
    finite = [np.max(np.abs(e[np.isfinite(e)])) for _, e, _, ok in runs if ok and
              np.isfinite(e).any()]
    scale = 1.15 * max(finite) if finite else 1.0
    for t, e, label, ok in runs:
        if ok:
            ax.plot(t, e, label=label)
            continue
        out = np.flatnonzero(~(np.abs(e) <= scale))
        shown = e.astype(float).copy()
        if out.size:  # drawn until it first leaves the scale of the stable ones
            shown[int(out[0]):] = np.nan
        line, = ax.plot(t, shown, ls="--", label=label + " — diverges")
        if out.size:  # where it leaves the scale, marked
            k = int(out[0])
            y = np.clip(e[k], -scale, scale) if np.isfinite(e[k]) else scale
            ax.plot([t[k]], [y], "x", color=line.get_color(), ms=9,
                    label=f"leaves the scale at t = {t[k]:.3g} s")
    ax.set_ylim(-1.05 * scale, 1.05 * scale)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x − x_ref [m]")
    ax.set_title(f"tracking error at G_m = {stiffness:.4g} N/m, on the scale of the stable "
                 "traces", fontsize=8)
    ax.legend(fontsize=8)
    return fig
