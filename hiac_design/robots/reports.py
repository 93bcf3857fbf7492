"""What every robot run reports beside its cost: how the contact went and how near the robot
came to its limits.

Contact (from the sensor's samples of F_e, one per t_s): the onset is the first sample with a
force, a loss a sample without one after the onset (counted once per loss of contact); a
contact lost and regained within one sample is not seen. A loss while the reference x0 moves
away from the surface is a *retraction* (the reference leaves contact, as commanded); a loss
while it presses or holds is a *bounce*. An attached environment
is in contact from the start by construction, and its force may cross zero (it pulls): it
reports no losses. Limits: the peak |τ|/τ_max and |q̇|/q̇_max per joint over the run (the
URDF's ``effort`` and ``velocity``; the arm's from its configuration; not assessed where a
robot states none) and the nearest approach to a joint's position limit (negative: beyond
it). A run with a ratio above 1 or a joint beyond its range is not usable.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CONTACT_FORCE", "contact_report", "limits_report", "robot_limits"]

CONTACT_FORCE = 1e-6  # N: a sampled force below this is no contact (exact zero natively)


def contact_report(t: np.ndarray, force: np.ndarray, *, contact: str,
                   reference: np.ndarray | None = None, side: float = 1.0
                   ) -> dict[str, object]:
    """Onset time, losses after it (each a bounce or a retraction), the first of each and the
    peak |F_e| of one run.

    ``reference``: the reference x0 at the samples along the axis, and ``side`` (±1) the side
    the surface lies on; a loss while ``side`` · dx0/dt < 0 (the last :data:`RETRACT_WINDOW`
    samples before it) is a retraction. Without a reference every loss is a bounce.
    """
    f = np.abs(np.asarray(force, dtype=float))
    finite = np.isfinite(f)
    peak = float(np.max(f[finite])) if finite.any() else None
    none = {"losses": 0, "bounces": 0, "retractions": 0, "first_loss": None,
            "first_bounce": None, "first_retraction": None}
    if contact == "attached":
        return {"contact": contact, "onset": float(t[0]), **none, "peak_force": peak}
    on = finite & (f > CONTACT_FORCE)
    if not on.any():
        return {"contact": contact, "onset": None, **none, "peak_force": peak}
    k0 = int(np.argmax(on))
    after = on[k0:]
    lost = k0 + np.flatnonzero(after[:-1] & ~after[1:]) + 1  # a contact sample, then none
    retract = np.zeros(lost.size, dtype=bool)
    if reference is not None:
        r = side * np.asarray(reference, dtype=float).ravel()
        before = np.maximum(lost - RETRACT_WINDOW, 0)
        retract = r[lost] < r[before]  # the reference moved away from the surface
    bounce = lost[~retract]
    gone = lost[retract]
    return {"contact": contact, "onset": float(t[k0]), "losses": int(lost.size),
            "bounces": int(bounce.size), "retractions": int(gone.size),
            "first_loss": float(t[lost[0]]) if lost.size else None,
            "first_bounce": float(t[bounce[0]]) if bounce.size else None,
            "first_retraction": float(t[gone[0]]) if gone.size else None,
            "peak_force": peak}


# samples before a loss over which the reference's motion decides retraction or bounce
RETRACT_WINDOW = 5


def robot_limits(robot) -> dict[str, np.ndarray | None]:
    """The robot's torque, velocity and position limits (None where it states none)."""
    tau = getattr(robot, "torque_limits", None)
    vel = getattr(robot, "velocity_limits", None)
    pos = getattr(robot, "joint_limits", None)

    def clean(v):
        if v is None:
            return None
        v = np.asarray(v, dtype=float)
        return v if np.all(np.isfinite(v)) and np.all(v > 0) else None

    return {"torque": clean(tau), "velocity": clean(vel), "position": pos}


def limits_report(robot, q: np.ndarray, qd: np.ndarray, torque: np.ndarray) -> dict:
    """Peak ratios to the limits and the nearest joint-limit distance of one run (K, n)."""
    lim = robot_limits(robot)
    out: dict[str, object] = {"torque_ratio": None, "velocity_ratio": None,
                              "joint_limit_distance": None, "exceeded": []}
    names = tuple(getattr(robot, "joint_names", ())) or tuple(
        f"joint{i + 1}" for i in range(q.shape[1]))
    with np.errstate(invalid="ignore"):
        for key, series, what in (("torque_ratio", torque, "torque"),
                                  ("velocity_ratio", qd, "velocity")):
            if lim[what] is not None:
                # a joint with no finite sample (a run dead from its start) has no peak: None
                a = np.abs(np.asarray(series, dtype=float))
                seen = np.isfinite(a).any(axis=0)
                r = np.full(a.shape[1], np.nan)
                r[seen] = np.nanmax(a[:, seen], axis=0) / np.asarray(lim[what])[seen]
                out[key] = [float(v) if np.isfinite(v) else None for v in r]
                for j in np.flatnonzero(np.nan_to_num(r) > 1.0):
                    out["exceeded"].append(f"{names[j]} {what} {r[j]:.3g} x its limit")
        if lim["position"] is not None:
            lo, hi = (np.asarray(v, dtype=float) for v in lim["position"])
            ok = np.isfinite(lo) & np.isfinite(hi)
            dist = np.minimum(q - lo, hi - q)[:, ok]
            dist = np.where(np.isfinite(dist), dist, np.inf)  # a dead run's samples: none
            if ok.any() and np.isfinite(dist).any():
                near = float(dist.min())
                out["joint_limit_distance"] = near
                if near < 0:
                    j = np.flatnonzero(ok)[int(np.argmin(dist.min(axis=0)))]
                    unit = "m" if j < len(prism := getattr(robot, "prismatic", ())) and \
                        prism[j] else "rad"
                    out["exceeded"].append(f"{names[j]} beyond its position limit by "
                                           f"{-near:.3g} {unit}")
    return out
