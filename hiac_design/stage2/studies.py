"""Studies of the duty-cycle choice: what moves α* and the admittance verdict, measured.

The tables of ``docs/duty-map.md`` are these functions' output (a test recomputes them and
compares them with the page), so every number there is generated, not typed:

- :func:`convention_table`: α* and ρ(α = 1) of the paper's three environments under each
  implementation convention (force sampling x controller substeps x plant, and the desired
  trajectory's integrator);
- :func:`parameter_table`: the same under changes of the force delay d, the robot inertia m,
  the friction b and the estimate ratio m̂/m;
- :func:`target_table`: α* for the LQR targets (27) as written, with the tables' K'_d = K3
  convention (FINDINGS F1), and for the paper's ADP targets of Table II.

Each environment has the LQR-optimal target of its own stiffness (as in the duty-cycle map)
unless a table says otherwise.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..params import CONVENTIONS, Adaptation, Environment
from .duty_map import lqr_axes, stable_argmin
from .implementation import AxisModel, evaluate_batch

__all__ = ["PAPER_ADP_TARGETS", "PAPER_ENVIRONMENTS", "StudyRow", "convention_table",
           "parameter_table", "target_table"]

# Section 4.1: the three environments (64), and Table II's "proposed method" (ADP) column:
# C_d, K_d and the printed x0 coefficient (which is K3, FINDINGS F1).
PAPER_ENVIRONMENTS = {"soft": 20.0, "medium": 150.0, "stiff": 1000.0}
PAPER_ADP_TARGETS = {"soft": (16.93, 154.43, 48.74), "medium": (11.50, 78.46, 34.91),
                     "stiff": (3.82, 14.16, 6.59)}


@dataclass(frozen=True)
class StudyRow:
    """One setting: α* (NaN: no stable α) and ρ at α = 1 (pure admittance) per environment."""

    label: str
    alpha_opt: tuple[float, ...]
    rho_admittance: tuple[float, ...]


def _row(label: str, axes: list[AxisModel], horizon: float) -> StudyRow:
    N = axes[0].N
    grid = np.arange(N + 1) / N
    ev = evaluate_batch(axes, grid, horizon=horizon)
    a = stable_argmin(grid, ev.J2, ev.verdict)
    return StudyRow(label, tuple(float(v) for v in a),
                    tuple(float(v) for v in ev.spectral_radius[:, -1]))


def _lqr(environment, adaptation, axis):
    return lqr_axes(environment, adaptation, axis, list(PAPER_ENVIRONMENTS.values()))


def convention_table(environment: Environment, adaptation: Adaptation, axis: AxisModel, *,
                     horizon: float) -> list[StudyRow]:
    """Every combination of force sampling, controller substeps M ∈ {1, 10} and plant, then
    the explicit-Euler desired trajectory under the default conventions."""
    rows = []
    for fs, M, plant in itertools.product(CONVENTIONS["force_sampling"], (1, 10),
                                          CONVENTIONS["plant"]):
        ax = axis.with_(force_sampling=fs, controller_substeps=M, plant=plant)
        rows.append(_row(f"{fs}, M = {M}, plant = {plant}",
                         _lqr(environment, adaptation, ax), horizon))
    ax = axis.with_(desired_integrator="explicit-euler")
    rows.append(_row("before-command, M = 1, plant = zoh, desired: explicit Euler",
                     _lqr(environment, adaptation, ax), horizon))
    return rows


def parameter_table(environment: Environment, adaptation: Adaptation, axis: AxisModel, *,
                    horizon: float) -> list[StudyRow]:
    """The default conventions with one parameter changed at a time."""
    rows = []
    for d in (0, 3, 6, 9):
        rows.append(_row(f"d = {d}", _lqr(environment, adaptation,
                                          axis.with_(force_delay_samples=d)), horizon))
    ratio = axis.mhat / axis.m
    for m in (0.5, 1.0, 1.9, 3.0):
        ax = axis.with_(robot_inertia=m, inertia_estimate=ratio * m)
        rows.append(_row(f"m = {m:g} kg (m̂/m = {ratio:g})", _lqr(environment, adaptation, ax),
                         horizon))
    for b in (0.0, 0.4, 1.4):
        rows.append(_row(f"b = {b:g} N·s/m", _lqr(environment, adaptation,
                                                  axis.with_(viscous_friction=b)),
                         horizon))
    for r in (0.8, 0.95, 1.1):
        ax = axis.with_(inertia_estimate=r * axis.m)
        rows.append(_row(f"m̂/m = {r:g}", _lqr(environment, adaptation, ax), horizon))
    return rows


def target_table(environment: Environment, adaptation: Adaptation, axis: AxisModel, *,
                 horizon: float) -> list[StudyRow]:
    """α* for three readings of the target: (27) as written (K'_d = K3/V), the tables'
    K'_d = K3, and the ADP targets of Table II (their x0 coefficient read as K3)."""
    lqr = _lqr(environment, adaptation, axis)
    V = float(adaptation.required("V")[0, 0])
    rows = [_row("LQR target (27), K'_d = K3 (VᵀV)⁻¹Vᵀ", lqr, horizon),
            _row("LQR target, K'_d = K3 (the tables' x0 coefficient)",
                 [a.with_(Kd_ref=a.Kd_ref * V) for a in lqr], horizon)]
    adp = [a.with_(Cd=PAPER_ADP_TARGETS[name][0], Kd=PAPER_ADP_TARGETS[name][1],
                   Kd_ref=PAPER_ADP_TARGETS[name][2] / V)
           for a, name in zip(lqr, PAPER_ENVIRONMENTS, strict=True)]
    rows.append(_row("ADP targets of Table II", adp, horizon))
    return rows


def markdown(rows: list[StudyRow]) -> str:
    """A table in the page's format (α* to two decimals, ρ to three)."""
    names = list(PAPER_ENVIRONMENTS)
    head = ("| setting | " + " | ".join(f"α* {n}" for n in names) + " | "
            + " | ".join(f"ρ(α = 1) {n}" for n in names) + " |")
    lines = [head, "|" + "---|" * (1 + 2 * len(names))]
    for r in rows:
        a = " | ".join("—" if np.isnan(v) else f"{v:.2f}" for v in r.alpha_opt)
        rho = " | ".join(f"{v:.3f}" for v in r.rho_admittance)
        lines.append(f"| {r.label} | {a} | {rho} |")
    return "\n".join(lines)
