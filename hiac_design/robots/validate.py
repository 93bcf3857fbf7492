"""The per-axis linear model held against the robot it stands for (docs/models.md).

On the same environments (the paper's three unless given), the same duty-cycle grid, the same
targets (the LQR-optimal target of each environment, unless a fixed target is given) and the
same force delay: the duty-cycle choice of the linear implementation model — with m, m̂ and b
taken from the robot at its start configuration — beside the same choice on the robot (the
two-link arm or a URDF robot). Reported per environment: ρ of both over α, J2 of both (NaN
where unstable), α* of both, and whether their stability verdicts agree.

Every cell is decided on both sides: the linear model's by ρ of its period map (53), the
robot's by ρ_robot of its own period map (:mod:`.floquet`). The time runs give the robot's
J2 (so its α*) and check what the linearisation cannot see (Coulomb friction, amplitude): a
run that disagrees with ρ_robot is reported with the reason (``notes``), never taken as the
verdict. An α* that differs while every verdict agrees is a J2 difference, and is named so
(with Coulomb friction as its cause where the robot without it agrees).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._deprecation import regrouped
from .._validate import samples_per
from ..compute import old_executor_keywords
from ..controllers import controller_of
from ..params import Adaptation, Environment, Target
from ..stage2.duty_map import lqr_axes, stable_argmin
from ..stage2.implementation import AxisModel, evaluate_batch
from ..stage2.switched import Verdict
from .floquet import RobotFloquet
from .simulate import WINDOW, run_can_see, window_growth
from .start import check_run_work

__all__ = ["RHO_RTOL", "Validation", "validate_linear_model"]

# ρ_robot and the linear model's ρ "agree" within this, relative, on a decidable cell (the
# two-link arm without Coulomb friction reaches ±0.002; beyond 1 % the one-axis model's ρ
# does not stand for the robot's, whatever the verdicts say).
RHO_RTOL = 0.01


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
    spectral_radius_robot: np.ndarray | None = None   # ρ_robot (environments, alphas)
    stable_run: np.ndarray | None = None  # the time runs' own verdict (growth test)
    floquet: RobotFloquet | None = None   # ρ_robot's details, cell by cell (row-major)
    coulomb: dict = field(default_factory=dict)  # per environment: α* of the robot without τ_c

    @property
    def decidable(self) -> np.ndarray:
        """Cells decided on both sides: by ρ of the linear model, and by ρ_robot where the
        robot's orbit was found (elsewhere the robot has no verdict, and says why)."""
        if self.floquet is None:
            return np.ones_like(self.stable_linear, dtype=bool)
        return self.floquet.decided.reshape(self.stable_linear.shape)

    @property
    def run_visible(self) -> np.ndarray:
        """Cells where a run of the horizon can see the growth ρ_robot predicts (tenfold over
        the last 0.5 s): where ρ_robot > 1 but below that, the run cannot decide."""
        return run_can_see(self.spectral_radius_robot, self.period)

    def notes(self) -> list[str]:
        """Cells where the time run's verdict differs from ρ_robot's, with the reason."""
        out = []
        if self.stable_run is None:
            return out
        for i, k in enumerate(self.environment_stiffness):
            for j in np.flatnonzero((self.stable_run[i] != self.stable_robot[i])
                                    & self.decidable[i]):
                rho = float(self.spectral_radius_robot[i, j])
                where = f"k_e = {k:g} N/m, α = {self.alpha[j]:g}: "
                if self.stable_run[i, j]:
                    grow = float(window_growth(rho, self.period))
                    out.append(where + f"ρ_robot = {rho:.6g} (unstable) but the run's test "
                               f"passed: it grows {grow:.3g}x per {WINDOW:g} s, "
                               + ("below the tenfold the test sees (too short a run)"
                                  if not self.run_visible[i, j] else "yet stayed bounded "
                                  "(amplitude or friction limits it)"))
                else:
                    out.append(where + f"ρ_robot = {rho:.6g} (stable) but the time run grows "
                               "or diverges: what the linearisation leaves out (Coulomb "
                               "friction, amplitude, limits)")
        return out

    @property
    def alpha_opt_linear(self) -> np.ndarray:
        return stable_argmin(self.alpha, self.J2_linear,
                             np.where(self.stable_linear, Verdict.STABLE, Verdict.UNSTABLE))

    @property
    def alpha_opt_robot(self) -> np.ndarray:
        """The robot's α*: the least J2 of its runs over the α its period map calls stable
        (and whose run has a cost: a run that diverges there has none)."""
        ok = self.stable_robot & np.isfinite(self.J2_robot)
        return stable_argmin(self.alpha, self.J2_robot,
                             np.where(ok, Verdict.STABLE, Verdict.UNSTABLE))

    @property
    def verdicts_agree(self) -> np.ndarray:
        """Equal verdicts, ρ against ρ_robot (False where the robot has no verdict)."""
        return (self.stable_linear == self.stable_robot) & self.decidable

    @property
    def alpha_step(self) -> float:
        return float(np.min(np.diff(self.alpha))) if len(self.alpha) > 1 else 1.0

    def disagreements(self) -> list[str]:
        """Where the two disagree: a different verdict on a cell (ρ against ρ_robot), or α*
        more than one grid step apart (or one has a stable α and the other none), with the
        reason. Empty: they agree."""
        out = []
        for i, k in enumerate(self.environment_stiffness):
            bad = ~self.verdicts_agree[i]
            for j in np.flatnonzero(~self.decidable[i]):
                why = self.floquet.reasons()[i * len(self.alpha) + j]
                out.append(f"k_e = {k:g} N/m, α = {self.alpha[j]:g}: the robot has no verdict: "
                           f"{why}")
            for j in np.flatnonzero(bad & self.decidable[i]):
                rho = ("" if self.spectral_radius_robot is None else
                       f" (ρ {self.spectral_radius_linear[i, j]:.4g} against ρ_robot "
                       f"{self.spectral_radius_robot[i, j]:.4g})")
                out.append(f"k_e = {k:g} N/m, α = {self.alpha[j]:g}: stability: linear "
                           f"{'stable' if self.stable_linear[i, j] else 'unstable'}, robot "
                           f"{'stable' if self.stable_robot[i, j] else 'unstable'}{rho}")
            a, b = float(self.alpha_opt_linear[i]), float(self.alpha_opt_robot[i])
            if np.isfinite(a) != np.isfinite(b) or (
                    np.isfinite(a) and abs(a - b) > self.alpha_step + 1e-12):
                why = ""
                if not bad.any():
                    why = "; a J2 difference, not a stability one (every verdict agrees)"
                    c = (self.coulomb or {}).get(i)
                    if c is not None and np.isfinite(c) and abs(c - a) <= self.alpha_step \
                            + 1e-12:
                        why += (f": Coulomb friction, which the linear model has no term "
                                f"for (the robot without it has α* = {c:g})")
                out.append(f"k_e = {k:g} N/m: α* linear {a:g}, robot {b:g} (more than one "
                           f"grid step, {self.alpha_step:g}, apart){why}")
        return out

    @property
    def agree(self) -> bool:
        """The verdicts agree (:meth:`disagreements` is empty); ρ itself may still differ
        beyond :data:`RHO_RTOL` (:meth:`rho_outliers`)."""
        return not self.disagreements()

    def rho_outliers(self, rtol: float | None = None) -> list[str]:
        """Per environment, the α where |ρ_robot/ρ − 1| exceeds ``rtol``
        (:data:`RHO_RTOL`), with the largest difference and the robot's dominant mode there
        (its shares along the task axis, the other task axes and the null space): where the
        one-axis model's ρ does not stand for the robot's, even when the verdicts agree.
        Empty: ρ agrees within ``rtol`` on every decidable cell."""
        rtol = RHO_RTOL if rtol is None else rtol
        if self.spectral_radius_robot is None:
            return []
        out = []
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = self.spectral_radius_robot / self.spectral_radius_linear - 1
        for i, k in enumerate(self.environment_stiffness):
            far = np.flatnonzero(self.decidable[i] & ~(np.abs(rel[i]) <= rtol))
            if not far.size:
                continue
            j = int(far[np.argmax(np.abs(rel[i, far]))])
            split = self.floquet.split[i * len(self.alpha) + j] or {}
            mode = (" (the robot's dominant mode there: "
                    + ", ".join(f"{name.replace('_', ' ')} {share:.2f}"
                                for name, share in split.items()) + ")") if split else ""
            out.append(f"k_e = {k:g} N/m: ρ_robot/ρ − 1 beyond ±{rtol:g} at {far.size} of "
                       f"{len(self.alpha)} α (α = {self.alpha[far[0]]:g}…"
                       f"{self.alpha[far[-1]]:g}; up to {rel[i, j]:+.3g} at α = "
                       f"{self.alpha[j]:g}: ρ {self.spectral_radius_linear[i, j]:.4g}, "
                       f"ρ_robot {self.spectral_radius_robot[i, j]:.4g}){mode}")
        return out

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
                        **({} if self.spectral_radius_robot is None else {
                            "spectral_radius_robot": self.spectral_radius_robot[i],
                            "spectral_radius_relative_difference":
                                self.spectral_radius_robot[i] / self.spectral_radius_linear[i]
                                - 1,
                            "stable_run": self.stable_run[i],
                            "run_can_decide": self.run_visible[i],
                            # where the robot differs from its one-axis model, and why: the
                            # dominant mode's shares (task axis, other axes, null space)
                            "dominant_mode_split": list(self.floquet.split[
                                i * len(self.alpha):(i + 1) * len(self.alpha)])}),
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
                    # a run that grows has no peak force of its own (the horizon's end
                    # decides it, at any size): reported where the robot is stable only
                    "peak_force": [c["peak_force"] if self.stable_robot[i, j]
                                   and (self.stable_run is None or self.stable_run[i, j])
                                   else None for j, c in enumerate(self.contact[i])],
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


def _setup_of(robot, **pose):
    """0.1's robot and pose keywords (q0, start, task_axis, gravity) as one RobotSetup."""
    from .setup import RobotSetup

    if isinstance(robot, RobotSetup):
        raise TypeError("validate_linear_model() got a RobotSetup and pose keywords "
                        f"{', '.join(pose)}: give them to RobotSetup.of, or give the robot")
    return RobotSetup.of(robot, **pose)


@old_executor_keywords
@regrouped("robot", ("start", "q0", "task_axis", "gravity"), _setup_of, merge=True,
           hint="robot=RobotSetup.of(robot, q0=..., start=..., task_axis=..., gravity=...)")
def validate_linear_model(robot, axis: AxisModel, environment: Environment,
                          adaptation: Adaptation, *, stiffness=(20.0, 150.0, 1000.0),
                          alphas=None, horizon: float = 2.0, target: Target | None = None,
                          disturbance: bool = True,
                          progress: str | None = None) -> Validation:
    """The duty-cycle choice of the linear model beside the robot's (see the module notes).

    ``robot`` is a :class:`~.setup.RobotSetup` (its q0, task axis and gravity;
    ``RobotSetup.of(robot, q0=..., task_axis=..., gravity=...)``), or a robot object at its
    setup's defaults (q0 by inverse kinematics of (−0.9, 0.5), its first task axis, the
    estimated gravity). ``axis`` gives the implementation settings (t_s, δ, d, gains, the
    reference, the environment's inertia and damping, the conventions); its m, m̂ and b are
    replaced by the robot's at q0 and (``disturbance``) the gravity the controller leaves on
    the axis enters the linear model as a constant force. The robot runs through
    :meth:`~.setup.RobotSetup.simulate`, noise off, on the executor of an enclosing
    :func:`hiac_design.compute.executing` block if any. 0.1's keywords ``start``, ``q0``,
    ``task_axis``, ``gravity``, ``executor`` and ``chunk_size`` warn (DeprecationWarning)
    and still work.
    """
    from .setup import RobotSetup

    setup = robot if isinstance(robot, RobotSetup) else RobotSetup.of(robot)
    ap = setup.axis_parameters()
    base = axis.with_(robot_inertia=ap.robot_inertia, inertia_estimate=ap.inertia_estimate,
                      viscous_friction=ap.viscous_friction)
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
    fixed = controller_of(base.controller).fixed_alpha  # a controller that does not switch
    grid = (np.atleast_1d(alphas) if alphas is not None else
            np.arange(N + 1) / N if fixed is None else np.array([float(fixed)]))
    # the robot runs are the largest work: refused before the linear model's, not after it;
    # too many at the shortest horizon a run takes (2 windows) is the environments' fault
    check_run_work(runs=len(axes) * grid.size,
                   samples=samples_per(2 * WINDOW, base.ts, name="horizon"),
                   rk4_steps=setup.plant_steps(base.substeps),
                   joints=setup.robot.dof, task=len(getattr(setup.robot, "task_axes", "xyz")),
                   parameter="stiffness")
    check_run_work(runs=len(axes) * grid.size,
                   samples=samples_per(horizon, base.ts, name="horizon"),
                   rk4_steps=setup.plant_steps(base.substeps),
                   joints=setup.robot.dof, task=len(getattr(setup.robot, "task_axes", "xyz")))
    ev = evaluate_batch(axes, grid, horizon=horizon)
    A = len(ev.alpha)
    per_run = {name: np.repeat([getattr(a, name) for a in axes], A)
               for name in ("Gm", "Hd", "Cd", "Kd", "Kd_ref")}
    runs = setup.simulate(  # every environment x every α in one batch
        base, stiffness=per_run["Gm"], alphas=np.tile(ev.alpha, len(axes)),
        targets=(per_run["Hd"], per_run["Cd"], per_run["Kd"], per_run["Kd_ref"]),
        horizon=horizon, progress=progress)
    targets = (per_run["Hd"], per_run["Cd"], per_run["Kd"], per_run["Kd_ref"])
    fl = setup.floquet(base, stiffness=per_run["Gm"], alphas=np.tile(ev.alpha, len(axes)),
                       targets=targets)
    shape = (len(ks), A)
    rho_rob = np.where(fl.decided, fl.spectral_radius, np.nan).reshape(shape)
    s_rob = (fl.verdict == Verdict.STABLE).reshape(shape)
    s_run = runs.stable.reshape(shape)
    # the robot's J2 where both its period map and its run say stable
    J_rob = np.where(s_rob & s_run, runs.J2.reshape(shape), np.nan)
    per_env = [slice(i * A, (i + 1) * A) for i in range(len(ks))]
    v = Validation(ks, ev.alpha, ev.J2, J_rob, ev.verdict == Verdict.STABLE, s_rob, ap,
                   ev.spectral_radius, N * base.ts,
                   tuple(tuple(runs.contact[sl]) for sl in per_env),
                   tuple(tuple(runs.limits[sl]) for sl in per_env), rho_rob, s_run, fl, {})
    return _coulomb_cause(v, setup, base, per_run, targets, horizon)


def _coulomb_cause(v: Validation, setup, base, per_run, targets, horizon) -> Validation:
    """Where α* differ with every verdict equal and the robot has Coulomb friction, its α*
    without it (one more row of runs per such environment)."""
    from .floquet import _without_coulomb

    tc = float(getattr(setup.robot, "joint_coulomb_friction", 0.0))
    if not tc:
        return v
    A = len(v.alpha)
    for i in range(len(v.environment_stiffness)):
        a, b = float(v.alpha_opt_linear[i]), float(v.alpha_opt_robot[i])
        if not (np.isfinite(a) and np.isfinite(b) and abs(a - b) > v.alpha_step + 1e-12
                and v.verdicts_agree[i].all()):
            continue
        smooth = setup.with_(robot=_without_coulomb(setup.robot))
        sl = slice(i * A, (i + 1) * A)
        runs = smooth.simulate(base, stiffness=per_run["Gm"][sl], alphas=v.alpha,
                               targets=tuple(t[sl] for t in targets), horizon=horizon)
        J = np.where(v.stable_robot[i] & runs.stable, runs.J2, np.nan)
        v.coulomb[i] = float(stable_argmin(v.alpha, J[None, :], np.where(
            np.isfinite(J), Verdict.STABLE, Verdict.UNSTABLE)[None, :])[0])
    return v
