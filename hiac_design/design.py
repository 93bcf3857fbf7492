"""One resolved design: the only place a configuration becomes the objects the engines take.

Data flows one way: TOML → :class:`~hiac_design.config.Config` → :func:`resolve` →
:class:`Design` → engines (stage 1, stage 2, certificates, tuning) → results → CLI output or
sign-off report. Below the CLI and the sign-off no module reads a configuration; every
decision that several commands share is taken here, once:

- the target stage 2 implements: ``[target]`` if given, else the LQR-optimal one (27);
- the per-axis implementation models (:class:`~hiac_design.stage2.implementation.AxisModel`);
- the duty cycle: ``[switching] duty_cycle`` (or the ``alpha`` a command was given), where
  ``"optimal"`` means α* of the duty-cycle choice, computed once per design
  (:attr:`Design.alpha_choice`);
- the environment-stiffness range and its grid;
- the n-DOF policy. The axes of an n-DOF configuration must be independent (diagonal
  matrices). Stability is the worst axis'; J2 is the sum over axes; α* is reported per axis,
  and because the axes share one switching schedule the α used is the one stable on every
  axis with the least total J2. Engines that are per axis by nature (the duty-cycle map, the
  tuning, the nonlinear loop) refuse n > 1 with that reason, through :meth:`Design.one_axis`.

Everything is computed lazily and cached: ``hiac-design lqr`` never builds a period map, and
one sign-off resolves α* once.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .config import Config
from .exceptions import ParameterError, SolverError
from .params import Target
from .stage1.lqr import LqrResult, lqr_target
from .stage2 import duty_map as _duty_map
from .stage2.implementation import AxisModel, snap_alpha
from .stage2.sweeps import stiffness_grid

__all__ = ["Design", "NoStableDutyCycleError", "axis_models", "resolve"]


class NoStableDutyCycleError(SolverError):
    """No duty cycle is stable: α* does not exist (a result, not invalid input)."""


def _diag_axis(a: np.ndarray, i: int, name: str) -> float:
    off = a - np.diag(np.diag(a))
    if np.any(off != 0):
        raise ParameterError("must be diagonal for the per-axis implementation model "
                             "(independent axes)", parameter=name)
    return float(a[i, i])


def axis_models(config: Config, target: Target) -> tuple[AxisModel, ...]:
    """The implementation model of every axis of a configuration, for a target (27)."""
    im, env, il, ref = config.implementation, config.environment, config.inner_loop, \
        config.reference
    N = config.samples_per_period
    axes = tuple(AxisModel(
        m=im.robot_inertia, mhat=im.inertia_estimate, b=im.viscous_friction,
        Hm=_diag_axis(env.inertia, i, "environment.inertia"),
        Cm=_diag_axis(env.damping, i, "environment.damping"),
        Gm=_diag_axis(env.stiffness, i, "environment.stiffness"),
        Hd=_diag_axis(target.inertia, i, "target.inertia"),
        Cd=_diag_axis(target.damping, i, "target.damping"),
        Kd=_diag_axis(target.stiffness, i, "target.stiffness"),
        Kd_ref=_diag_axis(target.reference_stiffness, i, "target.reference_stiffness"),
        Lp=_diag_axis(il.Lp, i, "inner_loop.Lp"), Lv=_diag_axis(il.Lv, i, "inner_loop.Lv"),
        ts=im.sample_time, d=im.force_delay_samples, N=N, Ur=ref.U, Vr=ref.required("V")[i],
        z0=ref.z0, x_init=im.x_init, integrator=im.desired_integrator,
        force_sampling=im.force_sampling, substeps=im.controller_substeps, plant=im.plant,
        force_filter=im.filter_coefficient)
        for i in range(config.n))
    if im.disturbance_force:  # a constant force the controller does not compensate
        axes = tuple(a.with_constant_force(im.disturbance_force) for a in axes)
    return axes


@dataclass(frozen=True, eq=False)
class Design:
    """A configuration resolved into what the engines take (see the module notes).

    Construct with :func:`resolve`. Properties are computed on first use and kept.
    """

    config: Config
    alpha_requested: float | str          # a number or "optimal"
    stiffness_range: tuple[float, float]  # [signoff] environment_stiffness unless overridden

    # --- the configuration's sections, typed ------------------------------------------------
    @property
    def n(self) -> int:
        return self.config.n

    @property
    def environment(self):
        return self.config.environment

    @property
    def adaptation(self):
        return self.config.adaptation

    @property
    def inner_loop(self):
        return self.config.inner_loop

    @property
    def implementation(self):
        return self.config.implementation

    @property
    def conventions(self) -> dict[str, object]:
        """The implementation conventions (docs/models.md), echoed by every output."""
        return self.implementation.conventions

    @property
    def horizon(self) -> float:
        """Cost horizon of (60)."""
        return self.config.cost.horizon

    @property
    def period(self) -> float:
        """Switching period δ."""
        return self.config.switching.period

    @property
    def samples_per_period(self) -> int:
        """N = δ / t_s."""
        return self.config.samples_per_period

    @property
    def desired_stiffness(self) -> np.ndarray:
        """The duty-cycle map's grid of k_d*."""
        return self.config.duty_map.desired_stiffness

    # --- decisions, each taken once ---------------------------------------------------------
    @cached_property
    def lqr(self) -> LqrResult:
        """The LQR solution (11)–(12) and target (27) of the configured environment."""
        return lqr_target(self.environment, self.adaptation)

    @cached_property
    def target(self) -> Target:
        """The target stage 2 implements: ``[target]`` if given, else the LQR-optimal one."""
        if self.config.target is not None:
            return self.config.target
        return self.lqr.target.as_target()

    @property
    def target_source(self) -> str:
        return "configured [target]" if self.config.target is not None else "LQR-optimal (27)"

    @cached_property
    def axes(self) -> tuple[AxisModel, ...]:
        """The implementation model of every axis, for :attr:`target`."""
        return axis_models(self.config, self.target)

    def one_axis(self, what: str) -> AxisModel:
        """The single axis of a 1-DOF design; for n > 1 a clear refusal naming ``what``."""
        if self.n != 1:
            raise ParameterError(f"{what} is per axis; give a 1-DOF configuration "
                                 f"(this one has {self.n} axes)", parameter="environment")
        return self.axes[0]

    @cached_property
    def alpha_choice(self) -> _duty_map.DutyCycleChoice:
        """α* over j/N for the configured environment and target (every axis), once."""
        return _duty_map.optimal_alpha(self.axes, horizon=self.horizon)

    @cached_property
    def alpha(self) -> float:
        """The duty cycle to evaluate (not yet snapped; see :attr:`alpha_snapped`)."""
        if self.alpha_requested == "optimal":
            a = self.alpha_choice.alpha_opt
            if not np.isfinite(a):
                raise NoStableDutyCycleError(
                    "no duty cycle is stable for this target and environment"
                    + (" on every axis" if self.n > 1 else "") + ', so there is no α* for '
                    'duty_cycle = "optimal"; the target or the inner loop must change',
                    parameter="switching.duty_cycle")
            return a
        return float(self.alpha_requested)

    @property
    def has_stable_alpha(self) -> bool:
        """False only when the duty cycle is "optimal" and no α is stable (no α*)."""
        return not (self.alpha_is_optimal and not np.isfinite(self.alpha_choice.alpha_opt))

    @property
    def alpha_snapped(self) -> float:
        """:attr:`alpha` on the grid j/N."""
        return snap_alpha(self.alpha, self.samples_per_period)[0]

    @property
    def alpha_is_optimal(self) -> bool:
        return self.alpha_requested == "optimal"

    def duty_map(self, *, desired_stiffness=None, alphas=None):
        """The duty-cycle map of this design (1-DOF): ``[duty_map]`` grid unless given."""
        kd = self.desired_stiffness if desired_stiffness is None else desired_stiffness
        return _duty_map.duty_map(self.environment, self.adaptation,
                                  self.one_axis("the duty-cycle map"), desired_stiffness=kd,
                                  horizon=self.horizon, alphas=alphas)

    @cached_property
    def robot(self):
        """The ``[robot]`` of the configuration, built once
        (:class:`~hiac_design.robots.setup.RobotSetup`), or None."""
        if self.config.robot is None:
            return None
        from .robots.setup import RobotSetup

        return RobotSetup.from_settings(self.config.robot,
                                        contact=self.config.environment.contact)

    @cached_property
    def robot_poses(self):
        """The per-axis model at every pose of the task (``[robot] poses`` or the default
        ones), or None without a robot."""
        if self.robot is None:
            return None
        return self.robot.poses(self.one_axis("the robot's poses"), horizon=self.horizon)

    @cached_property
    def box_sources(self) -> dict[str, str]:
        """Where each quantity of the uncertainty box comes from (key → source)."""
        return {k: s for k, (_, s) in self._box_ranges.items()}

    @cached_property
    def _box_ranges(self) -> dict[str, tuple[tuple, str]]:
        so = self.config.signoff
        out: dict[str, tuple[tuple, str]] = {}
        if so.box_source == "none":
            return out
        # without a box (no key, no source) the default one is assessed: a PASS on the
        # nominal model alone reads stronger than it is
        if so.box_source == "default" or (so.box_source == "given" and not so.box):
            a = self.axes[0]
            out = {"force_delay_samples": ((max(a.d - 1, 0), a.d + 1), "default"),
                   "inertia_estimate_ratio": ((0.9, 1.1), "default")}
            if a.b != 0 and all(x.b == a.b for x in self.axes):  # one range for every axis
                out["viscous_friction"] = ((0.5 * a.b, 2.0 * a.b) if a.b >= 0
                                           else (2.0 * a.b, 0.5 * a.b), "default")
        elif so.box_source == "robot":
            if self.robot is None:
                raise ParameterError('= "robot" needs a [robot] section to take the box from',
                                     parameter="signoff.box")
            src = f"robot poses ({self.robot_poses.source})"
            out = {k: (r, src) for k, r in self.robot_poses.box().items()}
        out.update({k: (v, "[signoff]") for k, v in so.box.items()})
        return out

    @property
    def box(self):
        """The uncertainty box (:class:`~hiac_design.stage2.robust.UncertaintyBox`): the
        ``[signoff]`` keys, over those of ``[signoff] box`` ("default": delay ±1 sample,
        m̂/m in [0.9, 1.1], b x [0.5, 2]; "robot": m, m̂/m, b and f over the robot's poses;
        "none": no box). Empty when there is none."""
        from .stage2.robust import UncertaintyBox

        return UncertaintyBox(**{k: v for k, (v, _) in self._box_ranges.items()})

    def stiffness_grid(self, points: int) -> np.ndarray:
        """The environment-stiffness range gridded with ``points`` points."""
        return stiffness_grid(*self.stiffness_range, points)


def resolve(config: Config, *, alpha: float | str | None = None,
            stiffness: tuple[float, float] | None = None) -> Design:
    """Resolve a configuration into a :class:`Design`.

    Parameters
    ----------
    config : Config
        A validated configuration.
    alpha : float or "optimal", optional
        Overrides ``[switching] duty_cycle`` (a command's ``--alpha``).
    stiffness : (float, float), optional
        Overrides ``[signoff] environment_stiffness`` (a command's ``--environment-stiffness``).
    """
    a = config.switching.duty_cycle if alpha is None else alpha
    if a != "optimal":
        a = float(a)
    k = config.signoff.environment_stiffness if stiffness is None else stiffness
    return Design(config, a, (float(k[0]), float(k[1])))
