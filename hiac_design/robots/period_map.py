"""The loop's whole state as one vector, and the fixed point of its period map.

Shared by the two routes to the robot's monodromy matrix (:mod:`.floquet`, central
differences on the runner; :mod:`.floquet_ad`, algorithmic differentiation): where each part
of the state sits (:class:`StateLayout`), and Newton's method for the orbit's state at the
phase start, X* = Π(X*) (:func:`fixed_point`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .loop import LoopState

__all__ = ["NEWTON_ITERATIONS", "NEWTON_TOL", "StateLayout", "fixed_point"]

NEWTON_TOL = 1e-9      # ‖Π(X) − X‖ (scaled by max(1, |X|)) at the fixed point
NEWTON_ITERATIONS = 40
HALVINGS = 12          # the line search's step halvings before the Jacobian is renewed
GROWTH_ALLOWED = 30.0  # a step may raise the residual this much and still be taken
PATIENCE = 8           # iterations without a new best residual before a row stops


@dataclass(frozen=True)
class StateLayout:
    """Where each part of the loop's state X sits (``n`` joints, ``nt`` task axes, delay ``d``,
    a force filter or none)."""

    n: int
    nt: int
    d: int
    filtered: bool
    velocity_states: int = 0  # 1: the previous q (differences); 2: and the velocity filter

    @property
    def parts(self) -> tuple[tuple[str, int], ...]:
        return (("q", self.n), ("qd", self.n), ("tau", self.n), ("history", self.d),
                ("filtered", self.nt if self.filtered else 0), ("xd", self.nt),
                ("xd_dot", self.nt), ("q_prev", self.n if self.velocity_states else 0),
                ("qd_filtered", self.n if self.velocity_states == 2 else 0))

    @property
    def size(self) -> int:
        return sum(k for _, k in self.parts)

    def slices(self) -> dict[str, slice]:
        out, i = {}, 0
        for name, k in self.parts:
            out[name] = slice(i, i + k)
            i += k
        return out

    def pack(self, state: LoopState, xd, xd_dot) -> np.ndarray:
        s = self.slices()
        R = np.asarray(state.q).shape[0]
        X = np.empty((R, self.size))
        X[:, s["q"]], X[:, s["qd"]], X[:, s["tau"]] = state.q, state.qd, state.tau
        X[:, s["history"]] = np.asarray(state.history)[:, :self.d]
        X[:, s["filtered"]] = np.asarray(state.filtered)[:, :self.nt] if self.filtered else \
            np.empty((R, 0))
        X[:, s["xd"]], X[:, s["xd_dot"]] = xd, xd_dot
        if self.velocity_states:
            X[:, s["q_prev"]] = state.q_prev
        if self.velocity_states == 2:
            X[:, s["qd_filtered"]] = state.qd_filtered
        return X

    def unpack(self, X: np.ndarray):
        """(LoopState, x_d, ẋ_d) of a batch X (runs, size)."""
        s = self.slices()
        R = X.shape[0]
        hist = X[:, s["history"]] if self.d else np.zeros((R, 1))  # d = 0: unused
        filt = X[:, s["filtered"]] if self.filtered else np.zeros((R, self.nt))  # unused
        qp = X[:, s["q_prev"]].copy() if self.velocity_states else None
        qf = X[:, s["qd_filtered"]].copy() if self.velocity_states == 2 else None
        return (LoopState(X[:, s["q"]].copy(), X[:, s["qd"]].copy(), X[:, s["tau"]].copy(),
                          np.array(hist), np.array(filt), qp, qf),
                X[:, s["xd"]].copy(), X[:, s["xd_dot"]].copy())



def fixed_point(period, jacobian, X0: np.ndarray, *, chord: int = 1):
    """X* = Π(X*) of every row of X0 by Newton's method with a line search.

    ``period(X, rows)`` -> Π(X) and ``jacobian(X, rows)`` -> ∂Π/∂X (len(rows), D, D), for the
    rows ``rows`` of the batch (each row its own cell; the iteration goes on only for the rows
    not yet converged). The step solves (J − I) s = −(Π(X) − X). It is halved while it raises
    the residual more than GROWTH_ALLOWED times: not to a decrease, which would refuse the
    steps that converge through a larger residual (with L_p = 1e6 the computed torque makes
    the map nonlinear beyond ~1e-4 rad, and the slow modes' coordinates move most), but
    enough to stop a step that leaves the region where the map is nearly linear; a watchdog
    keeps the best state seen and stops a row whose best has not improved for PATIENCE
    iterations. The Jacobian is computed where a row first steps (a row at its fixed point
    needs none), renewed every ``chord`` iterations, or when no halving helps.
    Returns (X*, residual per row): a row that did not converge keeps its residual
    (> NEWTON_TOL), which the caller reports.
    """
    X = np.array(X0, dtype=float)
    R, D = X.shape
    scale = np.maximum(1.0, np.abs(X))
    every = np.arange(R)
    F = period(X, every) - X
    res = np.max(np.abs(F) / scale, axis=1)
    # the Jacobian only where a row takes a Newton step: a row at its fixed point already
    # (the loop at rest, most cells) needs none, and each costs 2D period runs
    J = np.full((R, D, D), np.nan)
    age = np.full(R, chord, dtype=int)    # iterations since each row's Jacobian
    stuck = np.zeros(R, dtype=bool)       # a fresh Jacobian gave no descent
    best_X, best_res, since = X.copy(), res.copy(), np.zeros(R, dtype=int)
    eye = np.eye(D)[None]
    for _ in range(NEWTON_ITERATIONS):
        todo = np.isfinite(res) & (res >= NEWTON_TOL) & ~stuck
        if not todo.any():
            break
        renew = todo & (age >= chord)
        if renew.any():
            J[renew], age[renew] = jacobian(X[renew], every[renew]), 0
        step = np.zeros_like(X)
        with np.errstate(all="ignore"):
            step[todo] = np.linalg.solve(J[todo] - eye, -F[todo][..., None])[..., 0]
        lam = np.ones(R)
        improved = np.zeros(R, dtype=bool)
        for _ in range(HALVINGS):
            trial = todo & ~improved
            if not trial.any():
                break
            Xt = X[trial] + lam[trial, None] * step[trial]
            Ft = period(Xt, every[trial]) - Xt
            rt = np.max(np.abs(Ft) / scale[trial], axis=1)
            # not monotone: a Newton step may raise the residual on its way (the slow modes'
            # coordinates move most); one that blows it up is halved
            better = np.isfinite(rt) & (rt < GROWTH_ALLOWED * res[trial])
            idx = np.flatnonzero(trial)
            X[idx[better]], F[idx[better]], res[idx[better]] = Xt[better], Ft[better], \
                rt[better]
            improved[idx[better]] = True
            lam[idx[~better]] *= 0.5
        failed = todo & ~improved
        stuck |= failed & (age == 0)      # even a fresh Jacobian does not descend
        age[todo] += 1
        age[failed] = chord               # renew a stale one next iteration
        # the watchdog of the non-monotone steps: the best state seen is kept, and a row
        # whose best has not improved for PATIENCE iterations goes back to it and stops
        gain = todo & (res < best_res)
        best_X[gain], best_res[gain], since[gain] = X[gain], res[gain], 0
        since[todo & ~gain] += 1
        stuck |= since >= PATIENCE
    worse = ~(res <= best_res)
    X[worse], res[worse] = best_X[worse], best_res[worse]
    return X, res
