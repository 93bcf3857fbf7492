"""Robustness of a design over an uncertainty box of the implementation model.

The per-axis model has parameters nobody knows exactly on a robot: the force delay, the
inertia and its estimate, the friction, the environment's inertia and damping, even when in
the control cycle the force is read. An :class:`UncertaintyBox` gives an interval for each
(or a list of conventions); :func:`box_stability` evaluates the sampled stability at every
corner of the box times the ends of the stiffness range, and on a grid inside it, and
:func:`box_sensitivity` asks whether α* is robust or fragile there: dα*/d(parameter) at the
box's faces, and the J2 penalty of keeping the nominal α* at each corner.

Corners are not a proof for the interior (ρ need not be monotone in the parameters): the
interior grid is evidence, and the reports say so.

Semantics of a box point: the robot inertia m takes the ``robot_inertia`` value and the
controller's estimate is m̂ = ``inertia_estimate_ratio`` x m; ``viscous_friction`` is b,
``environment_inertia`` H_m, ``environment_damping`` C_m, ``force_delay_samples`` d (whole
numbers), ``force_sampling`` the convention, ``measurement`` the measurement model
("configured", or "realistic": backward-difference velocity and a second-order anti-aliasing
filter on the force at the sensor's cutoff), ``disturbance_force`` the constant force the
controller leaves uncompensated (it moves J2 and α*, never ρ). A quantity left out keeps its
nominal value.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ParameterError
from ..params import (
    BOX_FIELDS,
    DISCRETE_BOX,
    REALISTIC_MEASUREMENT,
    REALISTIC_SENSOR_CUTOFF,
    UncertaintyBox,
)
from .duty_map import stable_argmin
from .implementation import AxisModel, alpha_index, evaluate_batch, spectral_radius_batch
from .switched import DEFAULT_TOL, Verdict, classify

__all__ = ["BOX_KEYS", "BoxSensitivity", "BoxStability", "box_points", "box_sensitivity",
           "box_stability"]

# box key -> (AxisModel field it sets, unit), from the one list
BOX_KEYS = {k: (f, unit) for k, (f, unit, _, _) in BOX_FIELDS.items()}


def apply_point(axis: AxisModel, point: dict) -> AxisModel:
    """The axis at one point of the box (see the module notes for the semantics)."""
    ch: dict = {}
    m = float(point.get("robot_inertia", axis.m))
    if "robot_inertia" in point:
        ch["robot_inertia"] = m
    ratio = point.get("inertia_estimate_ratio", axis.mhat / axis.m)
    if "inertia_estimate_ratio" in point or "robot_inertia" in point:
        ch["inertia_estimate"] = float(ratio) * m
    for key in ("viscous_friction", "environment_inertia", "environment_damping"):
        if key in point:
            ch[BOX_KEYS[key][0]] = float(point[key])
    if "force_delay_samples" in point:
        ch["force_delay_samples"] = int(point["force_delay_samples"])
    if "force_sampling" in point:
        ch["force_sampling"] = point["force_sampling"]
    if point.get("measurement") == "realistic":
        ch.update(REALISTIC_MEASUREMENT, force_antialias_cutoff=axis.force_antialias_cutoff
                  or REALISTIC_SENSOR_CUTOFF)
        if axis.force_sampling == "after-command" and "force_sampling" not in point:
            ch["force_sampling"] = "before-command"  # a filtered force is continuous
    try:
        out = axis.with_(**ch)
        if "disturbance_force" in point:
            out = out.with_disturbance(float(point["disturbance_force"]))
        return out
    except ParameterError as exc:
        raise ParameterError(f"the box point {point} is not a valid model: {exc}",
                             parameter="signoff") from exc


def _rho(axes: list[AxisModel], alpha: float) -> np.ndarray:
    """ρ of many axes, batched by what a batch must share (delay and conventions)."""
    out = np.empty(len(axes))
    groups: dict[tuple, list[int]] = {}
    for i, a in enumerate(axes):
        groups.setdefault(a.batch_key, []).append(i)
    for idx in groups.values():
        out[idx] = spectral_radius_batch([axes[i] for i in idx], [alpha])[:, 0]
    return out


@dataclass(frozen=True, eq=False)
class BoxStability:
    """Sampled stability over the box: every corner (x the stiffness range's ends, x every
    axis) and a grid inside. ``worst_corner`` names the corner of ``worst_rho``."""

    alpha: float
    corners: list[dict]          # each with its "environment_stiffness" and "axis"
    corner_rho: np.ndarray
    worst_rho: float
    worst_corner: dict
    verdict: Verdict             # of the worst corner
    interior_points: int
    interior_worst_rho: float
    interior_worst_point: dict
    tol: float = DEFAULT_TOL

    @property
    def interior_verdict(self) -> Verdict:
        return classify(self.interior_worst_rho, tol=self.tol)


def box_points(axes: AxisModel | Sequence[AxisModel], box: UncertaintyBox, *,
               stiffness: tuple[float, float], interior: int = 1,
               stiffness_points: int = 5) -> tuple[list, list, list, list]:
    """The points :func:`box_stability` evaluates, and their axis models: (corners, their
    models, the grid inside, its models). Corners: every corner of ``box`` x the ends of
    ``stiffness`` (every axis); inside: ``interior`` points between the ends of each quantity
    x ``stiffness_points`` stiffnesses (geometric) in the range."""
    from .sweeps import stiffness_grid

    axes = [axes] if isinstance(axes, AxisModel) else list(axes)
    lo, hi = stiffness
    corners, models = [], []
    for i, ax in enumerate(axes):
        for c in box.corners() or [{}]:
            for k in sorted({lo, hi}):
                corners.append({**c, "environment_stiffness": k, "axis": i})
                models.append(apply_point(ax, c).with_(Gm=float(k)))
    pts, inner = [], []
    ks = stiffness_grid(lo, hi, stiffness_points)
    for i, ax in enumerate(axes):
        for p in box.grid(interior) or [{}]:
            for k in ks:
                pts.append({**p, "environment_stiffness": float(k), "axis": i})
                inner.append(apply_point(ax, p).with_(Gm=float(k)))
    return corners, models, pts, inner


def box_stability(axes: AxisModel | Sequence[AxisModel], box: UncertaintyBox, *,
                  alpha: float, stiffness: tuple[float, float], interior: int = 1,
                  stiffness_points: int = 5, tol: float = DEFAULT_TOL) -> BoxStability:
    """ρ at every corner of ``box`` x the ends of ``stiffness`` (every axis), and on a grid
    with ``interior`` points between the ends of each quantity and ``stiffness_points``
    stiffnesses (geometric) in the range (:func:`box_points`)."""
    corners, models, pts, inner = box_points(axes, box, stiffness=stiffness,
                                             interior=interior,
                                             stiffness_points=stiffness_points)
    rho = _rho(models, alpha)
    w = int(np.argmax(rho))
    rho_in = _rho(inner, alpha)
    wi = int(np.argmax(rho_in))
    return BoxStability(alpha, corners, rho, float(rho[w]), corners[w],
                        classify(float(rho[w]), tol=tol), len(pts), float(rho_in[wi]), pts[wi],
                        tol)


@dataclass(frozen=True, eq=False)
class BoxSensitivity:
    """Is α* robust here? α* at each corner of the box (nominal environment), the J2 penalty
    of keeping the nominal α* there, and dα*/d(quantity) across each face of the box."""

    alpha_nominal: float
    corners: list[dict]
    alpha_opt: np.ndarray         # per corner (NaN: no stable α)
    penalty: np.ndarray           # J2(α*_nominal)/J2(α*_corner) − 1 (inf: α*_nominal unstable)
    derivative: dict[str, float] = field(default_factory=dict)  # dα*/d(quantity), per unit
    ends: dict[str, tuple[float, float]] = field(default_factory=dict)  # α* at low, high
    alpha_grid: np.ndarray = field(default_factory=lambda: np.zeros(0))
    worst_by_alpha: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per α of grid
    # J2(α)/J2(α* there) − 1 per corner (rows) and α of the grid (inf: α unstable there)
    corner_by_alpha: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def corner_penalty_at(self, alpha: float) -> np.ndarray:
        """J2(α)/J2(α* there) − 1 at each corner for duty cycle ``alpha`` (inf where α is
        unstable there): what keeping ``alpha`` costs at each corner (the check's worst)."""
        j = int(np.argmin(np.abs(self.alpha_grid - alpha)))
        return self.corner_by_alpha[:, j].copy()

    def penalty_at(self, alpha: float) -> float:
        """The worst of J2(α)/J2(α* there) − 1 over the nominal point and the corners for duty
        cycle ``alpha`` (inf when α is unstable at one): what keeping ``alpha`` costs across
        the box."""
        j = int(np.argmin(np.abs(self.alpha_grid - alpha)))
        return float(self.worst_by_alpha[j])

    @property
    def worst_penalty(self) -> float:
        return float(np.max(self.penalty)) if len(self.penalty) else 0.0


def _alpha_star(models: list[AxisModel], horizon: float, tol: float):
    """(α* per model, J2 rows, verdict rows) over the grid j/N, batched by shared settings."""
    N = models[0].N
    grid = np.arange(N + 1) / N
    J = np.empty((len(models), N + 1))
    V = np.empty((len(models), N + 1), dtype=np.int8)
    groups: dict[tuple, list[int]] = {}
    for i, a in enumerate(models):
        groups.setdefault(a.batch_key, []).append(i)
    for idx in groups.values():
        ev = evaluate_batch([models[i] for i in idx], grid, horizon=horizon, tol=tol)
        J[idx], V[idx] = ev.J2, ev.verdict
    return grid, stable_argmin(grid, J, V), J, V == Verdict.STABLE


def box_sensitivity(axis: AxisModel, box: UncertaintyBox, *, horizon: float,
                    tol: float = DEFAULT_TOL) -> BoxSensitivity:
    """α* of one axis (its own environment) at the nominal point, the box's corners and the
    middle of each face; see :class:`BoxSensitivity`."""
    corners = box.corners()
    grid, a_corner, J, stable = _alpha_star([axis] + [apply_point(axis, c) for c in corners],
                                            horizon, tol)
    a_nom = float(a_corner[0])
    j_nom = alpha_index(a_nom, len(grid) - 1) if np.isfinite(a_nom) else None
    penalty = np.empty(len(corners))
    for i in range(len(corners)):
        r = i + 1
        if j_nom is None or not np.isfinite(a_corner[r]) or not stable[r, j_nom]:
            penalty[i] = np.inf
        else:
            j = alpha_index(a_corner[r], len(grid) - 1)
            penalty[i] = J[r, j_nom] / J[r, j] - 1
    # worst penalty over the nominal point and the corners of every α of the grid (inf where
    # one is unstable): α* can move inside the box too, so the nominal point counts
    with np.errstate(invalid="ignore", divide="ignore"):
        best = np.array([np.min(J[r, stable[r]]) if stable[r].any() else np.nan
                         for r in range(J.shape[0])])
        ratio = np.where(stable, J / best[:, None] - 1, np.inf)  # rows: nominal, corners
    worst, by_corner = ratio.max(axis=0), ratio[1:]
    deriv, ends = {}, {}
    for key, r in box.ranges.items():
        if key in DISCRETE_BOX:
            continue
        lo, hi = float(r[0]), float(r[1])
        _, a_ends, _, _ = _alpha_star([apply_point(axis, {key: lo}),
                                       apply_point(axis, {key: hi})], horizon, tol)
        ends[key] = (float(a_ends[0]), float(a_ends[1]))
        deriv[key] = float((a_ends[1] - a_ends[0]) / (hi - lo)) if hi > lo else 0.0
    return BoxSensitivity(a_nom, corners, a_corner[1:], penalty, deriv, ends,
                          alpha_grid=grid, worst_by_alpha=worst, corner_by_alpha=by_corner)
