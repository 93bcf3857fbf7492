"""The per-axis linear model held against the robot it stands for (docs/models.md).

On the same environments (the paper's three unless given), the same duty-cycle grid, the same
targets (the LQR-optimal target of each environment, unless a fixed target is given) and the
same force delay: the duty-cycle choice of the linear implementation model — with m, m̂ and b
taken from the robot at its start configuration — beside the same choice on the robot (the
two-link arm or a URDF robot) in the time domain. Reported per environment: J2 of both over α
(NaN where unstable), α* of both, and whether their stability verdicts agree.

A run of finite length sees a growing mode only when it grows enough: the arm's test (see
:mod:`.simulate`) needs the envelope to grow tenfold over 0.5 s, i.e. ρ >= 10^(δ/0.5 s) per
period (1.096 at δ = 20 ms). Where the linear model's ρ lies in [1, that), the run is too short
to decide; those cells are reported (``decidable`` False) and left out of the agreement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import Adaptation, Environment, Target
from ..stage2.duty_map import lqr_axes, stable_argmin
from ..stage2.implementation import AxisModel, evaluate_batch
from ..stage2.switched import Verdict
from .simulate import GROWTH as GROWTH_VISIBLE
from .simulate import WINDOW

__all__ = ["Validation", "validate_linear_model"]


@dataclass(frozen=True, eq=False)
class Validation:
    """The linear model's duty-cycle choice beside the robot's, per environment."""

    environment_stiffness: np.ndarray
    alpha: np.ndarray
    J2_linear: np.ndarray          # (environments, alphas), NaN where unstable
    J2_robot: np.ndarray
    stable_linear: np.ndarray
    stable_robot: np.ndarray
    axis: object                   # AxisParameters of the robot
    spectral_radius_linear: np.ndarray
    period: float                  # δ, s
    contact: tuple = ()            # per environment, per α: reports.contact_report
    limits: tuple = ()             # per environment, per α: reports.limits_report

    @property
    def decidable(self) -> np.ndarray:
        """Cells whose linear verdict a run can confirm: ρ < 1, or growth it can see."""
        visible = GROWTH_VISIBLE ** (self.period / WINDOW)
        return self.stable_linear | (self.spectral_radius_linear >= visible)

    @property
    def alpha_opt_linear(self) -> np.ndarray:
        return stable_argmin(self.alpha, self.J2_linear,
                             np.where(self.stable_linear, Verdict.STABLE, Verdict.UNSTABLE))

    @property
    def alpha_opt_robot(self) -> np.ndarray:
        return stable_argmin(self.alpha, self.J2_robot,
                             np.where(self.stable_robot, Verdict.STABLE, Verdict.UNSTABLE))

    @property
    def verdicts_agree(self) -> np.ndarray:
        """Equal verdicts on every decidable cell (True on the others)."""
        return (self.stable_linear == self.stable_robot) | ~self.decidable

    @property
    def alpha_step(self) -> float:
        return float(np.min(np.diff(self.alpha))) if len(self.alpha) > 1 else 1.0

    def disagreements(self) -> list[str]:
        """Where the two disagree: a different verdict on a decidable cell, or α* more than
        one grid step apart (or one has a stable α and the other none). Empty: they agree."""
        out = []
        for i, k in enumerate(self.environment_stiffness):
            bad = ~self.verdicts_agree[i]
            for j in np.flatnonzero(bad):
                out.append(f"k_e = {k:g} N/m, α = {self.alpha[j]:g}: linear "
                           f"{'stable' if self.stable_linear[i, j] else 'unstable'}, robot "
                           f"{'stable' if self.stable_robot[i, j] else 'unstable'}")
            a, b = float(self.alpha_opt_linear[i]), float(self.alpha_opt_robot[i])
            if np.isfinite(a) != np.isfinite(b) or (
                    np.isfinite(a) and abs(a - b) > self.alpha_step + 1e-12):
                out.append(f"k_e = {k:g} N/m: α* linear {a:g}, robot {b:g} (more than one "
                           f"grid step, {self.alpha_step:g}, apart)")
        return out

    @property
    def agree(self) -> bool:
        return not self.disagreements()

    def environments(self) -> list[dict]:
        """Per environment, the keys of the ``validate`` command's JSON."""
        out = []
        for i, k in enumerate(self.environment_stiffness):
            both = self.stable_linear[i] & self.stable_robot[i]
            out.append({"environment_stiffness": float(k), "alpha": self.alpha,
                        "J2_linear": self.J2_linear[i], "J2_robot": self.J2_robot[i],
                        "J2_ratio": np.where(both, self.J2_linear[i] / self.J2_robot[i],
                                             np.nan),
                        "alpha_opt_linear": float(self.alpha_opt_linear[i]),
                        "alpha_opt_robot": float(self.alpha_opt_robot[i]),
                        "stable_linear": self.stable_linear[i],
                        "stable_robot": self.stable_robot[i],
                        "decidable": self.decidable[i],
                        "spectral_radius_linear": self.spectral_radius_linear[i],
                        "verdicts_agree": bool(self.verdicts_agree[i].all()),
                        "alpha_opt_agree": bool(
                            np.isfinite(self.alpha_opt_linear[i])
                            == np.isfinite(self.alpha_opt_robot[i])
                            and not abs(self.alpha_opt_linear[i] - self.alpha_opt_robot[i])
                            > self.alpha_step + 1e-12)})
            if self.contact:  # the robot runs' contact and limits, per α
                out[-1].update({
                    "contact_losses": [c["losses"] for c in self.contact[i]],
                    "contact_onset": [c["onset"] for c in self.contact[i]],
                    "peak_force": [c["peak_force"] for c in self.contact[i]],
                    "limits_exceeded": sorted({x for lim in self.limits[i]
                                               for x in lim["exceeded"]})})
        return out

    def plot(self, *, axes=None):
        """J2 over α, linear (lines) and robot (markers), per environment."""
        import matplotlib.pyplot as plt

        if axes is None:
            _, axes = plt.subplots(1, 1, figsize=(6.4, 4.2), layout="constrained")
        ax = axes
        for i, k in enumerate(self.environment_stiffness):
            ax.semilogy(self.alpha, self.J2_linear[i], "-", color=f"C{i}",
                        label=f"linear, k_e = {k:g} (α* = {self.alpha_opt_linear[i]:g})")
            ax.semilogy(self.alpha, self.J2_robot[i], "o", color=f"C{i}", ms=4,
                        label=f"robot, k_e = {k:g} (α* = {self.alpha_opt_robot[i]:g})")
        ax.set_xlabel("duty cycle α [1]")
        ax.set_ylabel("J2 (60) [m²·s] (no point: not stable)")
        ax.legend(fontsize=7)
        return ax


def validate_linear_model(robot, axis: AxisModel, environment: Environment,
                          adaptation: Adaptation, *, start=(-0.9, 0.5), q0=None,
                          task_axis: str | None = None,
                          stiffness=(20.0, 150.0, 1000.0), alphas=None,
                          horizon: float = 2.0, target: Target | None = None,
                          executor=None, chunk_size: int | None = None,
                          disturbance: bool = True, gravity: str = "estimated",
                          progress: str | None = None) -> Validation:
    """The duty-cycle choice of the linear model beside the robot's (see the module notes).

    ``robot`` is a :class:`~.setup.RobotSetup` (its q0, task axis and gravity), or a robot
    object with ``q0`` (default: ``start`` by inverse kinematics), ``task_axis`` (default:
    its first) and ``gravity``. ``axis`` gives the implementation settings (t_s, δ, d, gains,
    the reference, the environment's inertia and damping, the conventions); its m, m̂ and b
    are replaced by the robot's at q0 and (``disturbance``) the gravity the controller leaves
    on the axis enters the linear model as a constant force. The robot runs through
    :meth:`~.setup.RobotSetup.simulate`, noise off.
    """
    from .setup import RobotSetup

    setup = robot if isinstance(robot, RobotSetup) else RobotSetup.of(
        robot, q0=q0, start=start, task_axis=task_axis, gravity=gravity)
    ap = setup.axis_parameters()
    base = axis.with_(m=ap.robot_inertia, mhat=ap.inertia_estimate, b=ap.viscous_friction)
    f = ap.disturbance_force if disturbance else 0.0
    if f or base.Wz is not None:  # the robot's force replaces any configured one
        base = base.with_disturbance(f)
    ks = np.atleast_1d(np.asarray(stiffness, dtype=float))
    if target is None:
        axes = lqr_axes(environment, adaptation, base, ks)
    else:
        axes = [base.with_(Gm=float(k), Hd=float(target.inertia[0, 0]),
                           Cd=float(target.damping[0, 0]), Kd=float(target.stiffness[0, 0]),
                           Kd_ref=float(target.reference_stiffness[0, 0])) for k in ks]
    N = base.N
    grid = np.arange(N + 1) / N if alphas is None else np.atleast_1d(alphas)
    ev = evaluate_batch(axes, grid, horizon=horizon)
    A = len(ev.alpha)
    per_run = {name: np.repeat([getattr(a, name) for a in axes], A)
               for name in ("Gm", "Hd", "Cd", "Kd", "Kd_ref")}
    runs = setup.simulate(  # every environment x every α in one batch
        base, stiffness=per_run["Gm"], alphas=np.tile(ev.alpha, len(axes)),
        targets=(per_run["Hd"], per_run["Cd"], per_run["Kd"], per_run["Kd_ref"]),
        horizon=horizon, executor=executor, chunk_size=chunk_size, progress=progress)
    J_rob, s_rob = runs.J2.reshape(len(ks), A), runs.stable.reshape(len(ks), A)
    per_env = [slice(i * A, (i + 1) * A) for i in range(len(ks))]
    return Validation(ks, ev.alpha, ev.J2, J_rob, ev.verdict == Verdict.STABLE, s_rob, ap,
                      ev.spectral_radius, N * base.ts,
                      tuple(tuple(runs.contact[sl]) for sl in per_env),
                      tuple(tuple(runs.limits[sl]) for sl in per_env))
