"""What breaks stage 1 on a robot, measured one effect at a time.

When Algorithm 1 on a robot is not trustworthy (:mod:`hiac_design.stage1.trust`), the cause
is not guessed: the same experiment is run again on the ideal robot — no force noise, no
joint friction, no force delay (the smallest the convention allows), no force filter — and
then with each effect alone. What the ideal run keeps is what the excitation and the
estimated model leave. Each run reports its relative error to the LQR gain of the simulated
environment, and the trust spread of its data. The largest contributor is the effect whose
run alone is worst.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["effects_one_at_a_time", "largest"]


def _ideal_robot(robot):
    """The same robot without joint friction (both kinds)."""
    names = {f.name for f in dataclasses.fields(robot)}
    change = {k: 0.0 for k in ("joint_viscous_friction", "joint_coulomb_friction") if k in names}
    return dataclasses.replace(robot, **change)


def _has_friction(robot) -> bool:
    coulomb = getattr(robot, "joint_coulomb_friction", None) or 0.0
    return bool(np.any(np.asarray(robot.viscous_friction()) != 0) or np.any(
        np.asarray(coulomb) != 0))


def effects_one_at_a_time(setup, adaptation, environment, axis_model, *, horizon: float,
                          seed: int | None = None, progress: bool = False) -> list[dict]:
    """Algorithm 1 on ``setup``'s robot, ideal and with each present effect alone.

    Returns one dict per run: ``effect`` ("none (excitation and the estimated model)",
    "force noise", "joint friction", "force delay", "force filter"), ``relative_error``
    (‖K − K*‖/‖K*‖, None if nothing was learned), ``spread`` (the widest trust spread),
    ``reason`` (why nothing was learned), ``failure`` (its kind: a
    :class:`~.adaptation.LearningFailure` value, None where it learned). Only effects the
    configuration has are run; ``progress``: a bar on stderr over the runs (each is a whole
    Algorithm-1 run).
    """
    from .._progress import bar as tqdm
    from .._progress import stage

    a = axis_model
    min_d = 1 if a.force_sampling == "after-command" else 0
    ideal_axis = a.with_(force_delay_samples=min_d, force_filter=1.0)
    ideal = dataclasses.replace(setup, robot=_ideal_robot(setup.robot), noise_std=0.0)
    runs = [("none (excitation and the estimated model)", ideal, ideal_axis)]
    if setup.noise_std > 0:
        runs.append(("force noise", dataclasses.replace(ideal, noise_std=setup.noise_std),
                     ideal_axis))
    if _has_friction(setup.robot):
        runs.append(("joint friction", dataclasses.replace(ideal, robot=setup.robot),
                     ideal_axis))
    if a.d > min_d:
        runs.append(("force delay", ideal, ideal_axis.with_(force_delay_samples=a.d)))
    if a.force_filter < 1.0:
        runs.append(("force filter", ideal, ideal_axis.with_(force_filter=a.force_filter)))
    out = []
    bar = tqdm(runs, desc="Algorithm 1 with each effect alone", unit="run", leave=False,
               disable=not progress)
    for name, s, ax in bar:
        stage(bar, name)
        r = s.adapt(adaptation, environment, ax, horizon=horizon, seed=seed)
        tr = r.trust(0)
        out.append({"effect": name,
                    "relative_error": None if r.results[0] is None
                    else float(r.relative_error[0]),
                    "spread": None if tr is None else tr.worst,
                    "reason": r.reasons[0] or None,
                    "failure": r.failures[0].value if r.failures[0] is not None else None})
    return out


def largest(effects: list[dict]) -> dict:
    """The run with the largest error (one that learned nothing counts as the largest)."""
    def key(e):
        return np.inf if e["relative_error"] is None else e["relative_error"]

    return max(effects, key=key)
