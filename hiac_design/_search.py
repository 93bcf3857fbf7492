"""The design's search: its global sample, screened by a cheap necessary goal, and its local
stage, Hooke–Jeeves pattern search in the unit cube (:mod:`hiac_design.gain_design`).

The screen (:func:`target_screen`) is the target-optimality goal computed from the target
alone: a candidate over its limit cannot pass, and on the embedded default 94 % of the cube
is. :func:`screened_sample` keeps the points of a larger Sobol sample that it lets pass.

The local stage. The design's objective is piecewise: where every goal passes it is −margin,
smooth along most directions, but the performance goals jump where α* moves by one grid
step, so the set of passing designs is full of holes, and its best corner (the longest
period with the fastest target the target-optimality goal allows) is reached only by moving
several parameters together. A derivative-free direct search that accepts only strict
improvements suits it: exploratory moves along each coordinate, then pattern moves (x + (x −
x_base)) while they pay, the step halved when no move improves (Hooke and Jeeves 1961; the
compass search of Kolda, Lewis and Torczon 2003, with its pattern step). Nelder–Mead's
simplex, which the design used before, shrinks onto the first hole it meets.

``skip(u, f_current)`` names points that cannot improve on ``f_current`` without judging
them (the design's cheap necessary goal, see :mod:`hiac_design.gain_design`): they cost no
evaluation.

References
----------
R. Hooke, T. A. Jeeves, "Direct search solution of numerical and statistical problems",
J. ACM 8 (1961) 212–229.
T. G. Kolda, R. M. Lewis, V. Torczon, "Optimization by direct search: new perspectives on
some classical and modern methods", SIAM Review 45 (2003) 385–482.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

__all__ = ["cost_gap", "pattern_search", "screened_sample", "target_screen"]


def pattern_search(f: Callable[[np.ndarray], float], u0, *, budget: int, step: float = 0.2,
                   min_step: float = 0.004,
                   skip: Callable[[np.ndarray, float], bool] | None = None
                   ) -> tuple[np.ndarray, float, int]:
    """Minimise ``f`` over [0, 1]^d from ``u0`` by Hooke–Jeeves (module notes).

    Parameters
    ----------
    f : the objective of a point of the unit cube (each call one evaluation).
    u0 : the start.
    budget : the evaluations at most (the start's included; a point seen before is free).
    step, min_step : the first exploratory step and the one below which it stops.
    skip : a point that cannot improve on the current value, not evaluated (None: none).

    Returns
    -------
    (the best point, its value, the evaluations spent)
    """
    if budget < 1:
        raise ValueError(f"budget: must be >= 1, got {budget}")
    seen: dict[tuple, float] = {}

    def value(u: np.ndarray, current: float) -> float:
        key = tuple(np.round(u, 12))
        if key not in seen:
            if len(seen) >= budget:
                return np.inf
            if skip is not None and np.isfinite(current) and skip(u, current):
                return np.inf  # cannot improve: not evaluated, not counted
            seen[key] = float(f(u))
        return seen[key]

    def explore(x: np.ndarray, fx: float, h: float) -> tuple[np.ndarray, float]:
        x = x.copy()
        for i in range(x.size):
            for s in (h, -h):
                v = x.copy()
                v[i] = min(max(v[i] + s, 0.0), 1.0)
                if v[i] == x[i]:
                    continue
                fv = value(v, fx)
                if fv < fx:
                    x, fx = v, fv
                    break
        return x, fx

    base = np.clip(np.asarray(u0, dtype=float), 0.0, 1.0)
    fb = value(base, np.inf)
    while step >= min_step and len(seen) < budget:
        x, fx = explore(base, fb, step)
        if not fx < fb:
            step /= 2.0
            continue
        while len(seen) < budget:  # pattern moves while they pay
            pattern = np.clip(x + (x - base), 0.0, 1.0)
            base, fb = x, fx
            x, fx = explore(pattern, value(pattern, fb), step)
            if not fx < fb:
                break
    return base, fb, len(seen)


def cost_gap(lqr, adaptation, target) -> float:
    """J1(target)/J1(LQR) − 1 from x0 = (0, 0, z0): the target's cost (a Lyapunov equation of
    the stage-1 closed loop) over the LQR's, inf where the target does not stabilise it."""
    import scipy.linalg as sla

    from .stage1.lqr import gain_of_target

    m = lqr.model
    K = gain_of_target(target, V=adaptation.required("V"))
    Ac = m.A - m.B @ K
    if np.max(np.linalg.eigvals(Ac).real) >= 0:
        return math.inf
    P = sla.solve_continuous_lyapunov(Ac.T, -(m.Q + K.T @ m.R @ K))
    x0 = np.concatenate([np.zeros(2 * m.n), adaptation.z0])
    return float(x0 @ P @ x0) / float(x0 @ lqr.Y @ x0) - 1.0


def target_screen(cfg, space, *, limit: float) -> Callable[[dict], float] | None:
    """The target-optimality goal over ``limit`` (:func:`cost_gap`, the judge's) from a
    candidate's target keys alone (no resolve, no period map: microseconds), where the
    target is searched; else None. A candidate over 1 cannot pass (the soft goal is the
    worst check, this one included), and one over a feasible candidate's soft goal cannot
    beat it: the search screens by it."""
    from .design import resolve

    keys = {"target.damping", "target.stiffness", "target.reference_stiffness"}
    if cfg.target is None or not keys & {t.key for t in space} or cfg.n != 1:
        return None
    lqr = resolve(cfg).lqr  # stage 1: the candidate's keys do not move it

    def gap(values: dict) -> float:
        change = {k.split(".")[1]: np.array([[float(v)]]) for k, v in values.items()
                  if k in keys}
        return cost_gap(lqr, cfg.adaptation, replace(cfg.target, **change)) / limit

    return gap


def screened_sample(space, *, bits: int, seed: int, screen, extra_bits: int
                    ) -> tuple[np.ndarray, int]:
    """The global stage's 2**bits points of the unit cube, and how many the screen left out:
    a scrambled Sobol sample; with a ``screen``, one 2**extra_bits times larger, of
    which the points the target goal lets pass are kept in the sample's order (the rest, the
    nearest to that goal first, where fewer pass)."""
    from scipy.stats import qmc

    if screen is None:
        return qmc.Sobol(d=len(space), scramble=True, seed=seed).random_base2(bits), 0
    pool = qmc.Sobol(d=len(space), scramble=True, seed=seed).random_base2(
        bits + extra_bits)
    gaps = np.array([screen({t.key: t.value(x) for t, x in zip(space, u, strict=True)})
                     for u in pool])
    ok = gaps <= 1.0
    rest = np.flatnonzero(~ok)
    order = np.concatenate([np.flatnonzero(ok), rest[np.argsort(gaps[rest], kind="stable")]])
    return pool[order[:2 ** bits]], pool.shape[0] - 2 ** bits
