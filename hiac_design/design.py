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
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .config import Config, config_key
from .exceptions import HiacError, ParameterError, SolverError
from .grids import Grids
from .params import BOX_FIELDS, Target, UncertaintyBox
from .stage1.lqr import LqrResult, lqr_target
from .stage2.implementation import AxisModel, snap_alpha
from .stage2.sweeps import stiffness_grid

if TYPE_CHECKING:
    from .stage2.duty_map import DutyCycleChoice

__all__ = ["NoStableDutyCycleError", "named"]  # and the flat API's Design, resolve, robot_of

def named(exc: HiacError) -> HiacError:
    """An engine's error named by the configuration key its argument was filled from: the
    engines' arguments have the keys' names (``force_delay_samples``, ``horizon``), so the
    key is the one section's of that name (:func:`~hiac_design.config.config_key`); any
    other error unchanged.

    Examples
    --------
    >>> from hiac_design.exceptions import ParameterError
    >>> str(named(ParameterError("must be >= 0", parameter="force_delay_samples")))
    'implementation.force_delay_samples: must be >= 0'
    """
    key = config_key(exc.parameter)
    return exc if key is None else exc.renamed(key)


class NoStableDutyCycleError(SolverError):
    """No duty cycle is stable: α* does not exist (a result, not invalid input)."""


def _diag_axis(a: np.ndarray, i: int, name: str) -> float:
    off = a - np.diag(np.diag(a))
    if np.any(off != 0):
        raise ParameterError("must be diagonal for the per-axis implementation model "
                             "(independent axes)", parameter=name)
    return float(a[i, i])


def axis_models(config: Config, target: Target) -> tuple[AxisModel, ...]:
    """The implementation model of every axis of a configuration, for a target (27).

    Parameters
    ----------
    config : the configuration.
    target : the target impedance (27) stage 2 implements.

    Returns
    -------
    tuple of AxisModel
        One per axis; an axis model's error names its configuration key.
    """
    try:
        return _axis_models(config, target)
    except HiacError as exc:
        raise named(exc) from None


def _axis_models(config: Config, target: Target) -> tuple[AxisModel, ...]:
    im, env, il, ref = config.implementation, config.environment, config.inner_loop, \
        config.reference
    N = config.samples_per_period
    axes = tuple(AxisModel(
        Hm=_diag_axis(env.inertia, i, "environment.inertia"),
        Cm=_diag_axis(env.damping, i, "environment.damping"),
        Gm=_diag_axis(env.stiffness, i, "environment.stiffness"),
        Hd=_diag_axis(target.inertia, i, "target.inertia"),
        Cd=_diag_axis(target.damping, i, "target.damping"),
        Kd=_diag_axis(target.stiffness, i, "target.stiffness"),
        Kd_ref=_diag_axis(target.reference_stiffness, i, "target.reference_stiffness"),
        Lp=_diag_axis(il.Lp, i, "inner_loop.Lp"), Lv=_diag_axis(il.Lv, i, "inner_loop.Lv"),
        N=N, Ur=ref.U, Vr=ref.required("V")[i], z0=ref.z0, **im.axis_arguments)
        for i in range(config.n))
    if im.disturbance_force:  # a constant force the controller does not compensate
        axes = tuple(a.with_constant_force(im.disturbance_force) for a in axes)
    return axes


@dataclass(frozen=True, eq=False)
class Design:
    """A configuration resolved into what the engines take (see the module notes).

    Construct with :func:`resolve`. Properties are computed on first use and kept.

    Parameters
    ----------
    config : the configuration it resolves.
    alpha_requested : a duty cycle, or "optimal" (α* of the duty-cycle choice).
    stiffness_range : the environment-stiffness range ([signoff] environment_stiffness unless
        overridden).
    """

    config: Config
    alpha_requested: float | str          # a number or "optimal"
    stiffness_range: tuple[float, float]  # [signoff] environment_stiffness unless overridden
    grids: ClassVar[Grids] = Grids()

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
        """The implementation conventions (docs/models.md), echoed by every output; with
        another controller than HIAC, which one runs and how (``controller``)."""
        out = dict(self.implementation.conventions)
        described = self.controller.describe(self.axes[0])
        if described is not None:
            out["controller"] = described
        return out

    @property
    def horizon(self) -> float:
        """Cost horizon of (60)."""
        return self.config.cost.horizon

    @property
    def loop_disturbances(self) -> dict[str, float]:
        """What the nonlinear loop adds to the linear model: Coulomb friction f_c (N) and the
        force noise σ_F (N), from ``[implementation]`` (``simulate``'s one-axis loop)."""
        im = self.implementation
        return {"coulomb_friction": im.coulomb_friction, "force_noise_std": im.force_noise_std}

    def validation_stiffness(self, robot_kind: str) -> list[float]:
        """The environments ``validate`` compares the linear model with a robot on, when none
        are given: the arm's soft, medium and stiff environments of Section 4 (20, 150,
        1000 N/m), a URDF robot's configured one (its G_m)."""
        if robot_kind == "two-link":
            return [20.0, 150.0, 1000.0]
        return [self.one_axis("validate").Gm]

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

    @property
    def controller(self):
        """``[controller]`` (the controller that is signed; "hiac" when not given)."""
        from .config.controller import ControllerSettings

        return self.config.controller or ControllerSettings()

    @property
    def switches(self) -> bool:
        """Whether the controller that runs switches (HIAC); the others have a fixed α."""
        return self.controller.spec.fixed_alpha is None

    @property
    def no_switching(self) -> str:
        """Why a check of the duty cycle does not apply (the controller does not switch)."""
        return (f"[controller] kind = {self.controller.kind!r} does not switch (α = "
                f"{self.alpha_requested:g} always): its loop is judged by the sampled "
                "implementation model")

    @cached_property
    def controller_rule(self) -> dict | None:
        """The numbers the controller reads from its own file (ros2_controllers' admittance
        rule: its file's gains, joint damping, pseudo-inverse damping and gain, filter
        coefficient), or None for a controller that reads none."""
        return self.controller.spec.rule(self)

    @cached_property
    def target(self) -> Target:
        """The target stage 2 implements: the controller file's gains where
        ``[controller] parameters`` names one, else ``[target]`` if given, else the
        LQR-optimal one."""
        rule = self.controller_rule
        if rule is not None and rule["gains"] is not None:
            return self.controller.signed_target(rule["gains"], self.config.target)
        if self.config.target is not None:
            return self.config.target
        return self.lqr.target.as_target()

    @property
    def target_source(self) -> str:
        return "configured [target]" if self.config.target is not None else "LQR-optimal (27)"

    @cached_property
    def axes(self) -> tuple[AxisModel, ...]:
        """The implementation model of every axis, for :attr:`target`, with the controller
        that runs (``[controller]``)."""
        axes = axis_models(self.config, self.target)
        c = self.controller
        ch = c.axis_changes(self.implementation, self.controller_rule)
        same_k = c.spec.no_reference_stiffness  # K'_d = K_d: it has no reference stiffness
        if not same_k and all(getattr(a, k) == v for a in axes for k, v in ch.items()):
            return axes  # the axis models as built (the paper's scheme): nothing to change
        try:
            return tuple(a.with_(**({"Kd_ref": a.Kd} if same_k else {}), **ch) for a in axes)
        except HiacError as exc:
            raise named(exc) from None

    def one_axis(self, what: str) -> AxisModel:
        """The single axis of a 1-DOF design; for n > 1 a clear refusal naming ``what``."""
        if self.n != 1:
            raise ParameterError(f"{what} is per axis; give a 1-DOF configuration "
                                 f"(this one has {self.n} axes)", parameter="environment")
        return self.axes[0]

    @cached_property
    def alpha_choice(self) -> DutyCycleChoice:
        """α* over j/N for the configured environment and target (every axis), once."""
        from .stage2 import duty_map as _duty_map  # imported when used (start-up)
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
        from .stage2 import duty_map as _duty_map

        return _duty_map.duty_map(self.environment, self.adaptation,
                                  self.one_axis("the duty-cycle map"), desired_stiffness=kd,
                                  horizon=self.horizon, alphas=alphas)

    @cached_property
    def robot(self):
        """The ``[robot]`` of the configuration, built once
        (:class:`~hiac_design.robots.setup.RobotSetup`), or None: the only place a robot is
        built (the robot wing reads no setting)."""
        if self.config.robot is None:
            return None
        from ._robot_build import build_robot

        setup = build_robot(self.config.robot, contact=self.config.environment.contact)
        self.controller.spec.check_task(setup.robot.task_axes)
        # the other task axes the controller runs with gains of its own (its file's)
        others = self.controller.spec.other_axes(self.controller, setup,
                                                 sensor_frame=self.config.robot.sensor_frame)
        if others is not None:
            setup = setup.with_(other_axes=others)
        if setup.approach is not None and setup.contact != "unilateral":
            raise ParameterError("needs a unilateral contact (an attached environment has no "
                                 "surface to approach): add --contact unilateral or set "
                                 "[environment] contact", parameter="robot.approach")
        return setup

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
    def box_table(self) -> dict[str, dict]:
        """Every quantity a box can hold (:data:`~hiac_design.params.BOX_FIELDS`), each with
        its range (None where it is not in the box) and its source: "default", "[signoff]"
        (the file), the robot's poses, or "not assessed"."""
        ranges = self._box_ranges
        return {k: ({"range": list(ranges[k][0]), "source": ranges[k][1]} if k in ranges
                    else {"range": None, "source": "not assessed"}) for k in BOX_FIELDS}

    def default_box(self) -> dict[str, tuple]:
        """The default box of this design's axes: the force delay ±1 sample, m̂/m in
        [0.9, 1.1], the friction b x [0.5, 2] (where every axis has one b ≠ 0) and, beside a
        configured measurement that reads exact samples, the realistic one."""
        a = self.axes[0]
        out: dict[str, tuple] = {"force_delay_samples": (max(a.d - 1, 0), a.d + 1),
                                 "inertia_estimate_ratio": (0.9, 1.1)}
        if a.b != 0 and all(x.b == a.b for x in self.axes):  # one range for every axis
            out["viscous_friction"] = ((0.5 * a.b, 2.0 * a.b) if a.b >= 0
                                       else (2.0 * a.b, 0.5 * a.b))
        if a.idealised:  # what a robot reads, beside the configured samples
            out["measurement"] = ("configured", "realistic")
        return out

    @cached_property
    def _box_ranges(self) -> dict[str, tuple[tuple, str]]:
        # A box is a box (DESIGN 2.17): a [signoff] key narrows its own quantity of the
        # default box and nothing else; the quantities it does not name keep their default
        # ranges. Only box = "none" starts from nothing (then the keys are the whole box).
        so = self.config.signoff
        out: dict[str, tuple[tuple, str]] = {}
        if so.box_source != "none":
            out = {k: (r, "default") for k, r in self.default_box().items()}
        if so.box_source == "robot":
            if self.robot is None:
                raise ParameterError('= "robot" needs a [robot] section to take the box from',
                                     parameter="signoff.box")
            src = f"robot poses ({self.robot_poses.source})"
            out.update({k: (r, src) for k, r in self.robot_poses.box().items()})
        out.update({k: (v, "[signoff]") for k, v in so.box.items()})
        return out

    @property
    def box(self):
        """The uncertainty box (:class:`~hiac_design.stage2.robust.UncertaintyBox`): the
        default box (:meth:`default_box`), each ``[signoff]`` key replacing its own quantity;
        with ``[signoff] box = "robot"`` m, m̂/m, b and f over the robot's poses; with
        ``box = "none"`` the keys alone. Empty when there is none."""
        return UncertaintyBox(**{k: v for k, (v, _) in self._box_ranges.items()})

    def stiffness_grid(self, points: int | str) -> np.ndarray:
        """The environment-stiffness range gridded with ``points`` points, or with the size
        :attr:`grids` names (``"stiffness_sweep"``, ``"certificate"``, …)."""
        if isinstance(points, str):
            points = getattr(self.grids, points)
        return stiffness_grid(*self.stiffness_range, points)

    def alpha_grid(self) -> np.ndarray:
        """α = 0, 1/(P − 1), …, 1 with P = ``grids.alpha`` points."""
        return np.linspace(0.0, 1.0, self.grids.alpha)

    def delta_grid(self, name: str) -> np.ndarray:
        """The δ grid :attr:`grids` names (``"nominal_figure"``, ``"region_nominal"``,
        ``"implementation"``, ``"region_implementation"``), in seconds; those of the
        implementation model are multiples of t_s (:meth:`snap_delta`)."""
        ts = self.implementation.sample_time
        if name in ("nominal_figure", "region_nominal"):
            return np.linspace(*getattr(self.grids, f"{name}_delta"))
        if name == "implementation":
            first, last = self.grids.implementation_delta_samples
            return np.arange(first, last + 1) * ts
        if name == "region_implementation":
            first, last, points = self.grids.region_implementation_delta_samples
            return self.snap_delta(np.linspace(first * ts, last * ts, points))
        raise ParameterError(f"is not a δ grid; use nominal_figure, region_nominal, "
                             f"implementation or region_implementation, got {name!r}",
                             parameter="name")

    def snap_delta(self, delta) -> np.ndarray:
        """δ values within float noise of a multiple k t_s set to exactly k t_s (a
        ``START:STOP:N`` range in seconds, say); the others unchanged (refused later)."""
        ts = self.implementation.sample_time
        delta = np.asarray(delta, dtype=float)
        k = np.round(delta / ts)
        return np.where(np.abs(delta / ts - k) <= 1e-9 * np.maximum(k, 1), k * ts, delta)


def robot_of(settings, *, contact: str | None = None):
    """The robot a ``[robot]`` table gives, built by a design of the default configuration
    with it (notebooks, tests; a command's robot is its design's :attr:`Design.robot`).

    Parameters
    ----------
    settings : a :class:`~hiac_design.config.RobotSettings` (``RobotSettings()``: the arm of
        Table I).
    contact : the environment's contact, "attached" or "unilateral" (None: attached).

    Returns
    -------
    RobotSetup
        The robot, its start configuration q0 and its task axis.
    """
    from .config import default_config

    if settings is None:
        raise ParameterError("give the [robot] settings (RobotSettings(): the arm of "
                             "Table I)", parameter="robot")
    cfg = default_config().replace(robot=settings)
    return resolve(cfg, overrides={"environment.contact": contact} if contact else None).robot


def resolve(config: Config, *, alpha: float | str | None = None,
            stiffness: tuple[float, float] | None = None,
            overrides: dict[str, object] | None = None) -> Design:
    """Resolve a configuration into a :class:`Design`.

    Parameters
    ----------
    config : Config
        A validated configuration.
    alpha : float or "optimal", optional
        Overrides ``[switching] duty_cycle`` (a command's ``--alpha``).
    stiffness : (float, float), optional
        Overrides ``[signoff] environment_stiffness`` (a command's ``--environment-stiffness``).
    overrides : dict, optional
        Configuration keys by their dotted names (a command's ``--robot``, ``--engine``,
        ``--contact``, ``--approach``), applied by :meth:`Config.with_keys
        <hiac_design.config.Config.with_keys>`: the one override path.

    Returns
    -------
    Design
        The configuration resolved: the target, α, the axis models and the grids, each computed on
        first use.
    """
    if overrides:
        config = config.with_keys(overrides)
    a = config.switching.duty_cycle if alpha is None else alpha
    if a != "optimal":
        a = float(a)
    if config.controller is not None:
        config.controller.check_alpha(a, "switching.duty_cycle" if alpha is None else "--alpha")
    k = config.signoff.environment_stiffness if stiffness is None else stiffness
    return Design(config, a, (float(k[0]), float(k[1])))
