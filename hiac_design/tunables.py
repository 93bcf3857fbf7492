"""The tunable parameters of a controller kind and the bounds a design searches them in.

A design (:mod:`hiac_design.gain_design`) searches the parameters a controller kind declares
tunable, each a dotted configuration key with its bounds: where the real controller has
validators of its own, theirs; the toolbox's own HIAC controller has none, so its bounds keep
the loop physical around the configured point. ``[design] fixed`` keeps keys at their
configured values and ``[design] bounds`` narrows or moves the rest; what a controller does
not accept is refused by the key, before any work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._lazy import load
from .config import Config
from .config.controller import ControllerSettings
from .controllers import CONTROLLERS
from .exceptions import ParameterError

__all__ = [
    "CARTESIAN_TUNABLES",
    "DUTY_CYCLE",
    "FRANKA_ROS_STIFFNESS",
    "HIAC_TUNABLES",
    "ROS2_TUNABLES",
    "AdmittanceDesign",
    "CartesianDesign",
    "HiacDesign",
    "Tunable",
    "config_change",
    "configured_values",
    "designable",
    "search_space",
]


@dataclass(frozen=True)
class Tunable:
    """One free parameter: its dotted configuration key, its bounds, log or linear, and the
    step its values are whole multiples of (0: none)."""

    key: str
    low: float
    high: float
    log: bool = True
    step: float = 0.0  # > 0: a whole multiple of it (the period, of the sample time)

    def value(self, u: float) -> float:
        """The value at ``u`` in [0, 1]."""
        u = min(max(float(u), 0.0), 1.0)
        v = (math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
             if self.log else self.low + u * (self.high - self.low))
        return float(round(v / self.step) * self.step) if self.step else float(v)

    def unit(self, value: float) -> float:
        """The inverse of :meth:`value` (clipped to [0, 1])."""
        if self.high == self.low:
            return 0.0
        u = ((math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
             if self.log else (value - self.low) / (self.high - self.low))
        return min(max(float(u), 0.0), 1.0)


# the duty cycle is chosen on the grid j/N for every candidate (not a search dimension)
DUTY_CYCLE = "switching.duty_cycle"
HIAC_TUNABLES = (DUTY_CYCLE, "switching.period", "inner_loop.Lp", "inner_loop.Lv",
                 "target.damping", "target.stiffness", "target.reference_stiffness",
                 "implementation.force_filter_cutoff", "implementation.force_filter")
# ros2_controllers' admittance rule: the keys of its file, the bounds its shipped parameter
# definitions accept (admittance_controller_parameters.yaml: mass in [1e-4, 1e6], stiffness in
# [0, 1e8], joint_damping >= 0; damping_ratio and filter_coefficient are unbounded there: a
# damping ratio in (0, 10] and the filter's (0, 1] here), and what each sets in the model
ROS2_TUNABLES = ("admittance.mass", "admittance.damping_ratio", "admittance.stiffness",
                 "ft_sensor.filter_coefficient", "admittance.joint_damping")
ROS2_ACCEPTS = {"admittance.mass": (1e-4, 1e6), "admittance.damping_ratio": (1e-6, 10.0),
                "admittance.stiffness": (0.0, 1e8), "ft_sensor.filter_coefficient": (1e-6, 1.0),
                "admittance.joint_damping": (0.0, 1e6)}


class HiacDesign:
    """What a design of the paper's HIAC controller searches: configuration keys, its duty
    cycle chosen on the grid, the target only where the file fixes a ``[target]``."""

    keys = HIAC_TUNABLES
    own_keys = False    # its tunables are configuration keys
    switches = True

    def always_fixed(self, bounds: dict) -> set[str]:
        return set()

    def tunables(self, cfg: Config) -> dict[str, Tunable]:
        """The default bounds (the toolbox's own controller has no validators of its own:
        bounds that keep the loop physical around the configured point)."""
        ts = cfg.implementation.sample_time
        N = cfg.samples_per_period
        il = cfg.inner_loop
        out = {
            "switching.period": Tunable("switching.period", max(2, N // 2) * ts, 2 * N * ts,
                                        log=False, step=ts),
            "inner_loop.Lp": Tunable("inner_loop.Lp", 1e2, max(1e7, float(il.Lp[0, 0]))),
            "inner_loop.Lv": Tunable("inner_loop.Lv", 1.0, max(1e4, float(il.Lv[0, 0]))),
        }
        im = cfg.implementation
        if im.force_filter_cutoff is not None:  # the filter the user runs: its cutoff, up to
            fc = float(im.force_filter_cutoff)  # libfranka's 1/t_s (no filter from there)
            out["implementation.force_filter_cutoff"] = Tunable(
                "implementation.force_filter_cutoff", max(0.1, min(fc, 1.0 / ts) / 10), 1.0 / ts)
        elif im.force_filter is not None:  # or its coefficient a, in (0, 1]
            a = float(im.force_filter)
            out["implementation.force_filter"] = Tunable("implementation.force_filter",
                                                         max(1e-4, a / 10), 1.0)
        if cfg.target is not None:  # the LQR target (no [target]) is stage 1's optimum: kept
            from .stage1.lqr import lqr_target

            lqr = lqr_target(cfg.environment, cfg.adaptation).target
            for key in ("damping", "stiffness", "reference_stiffness"):
                v = float(np.asarray(getattr(cfg.target, key)).reshape(-1)[0])
                w = float(np.asarray(getattr(lqr, key)).reshape(-1)[0])
                if v > 0 and w > 0:  # from a quarter of the lesser to 4x the greater of the
                    # configured and the LQR-optimal (27) value
                    out[f"target.{key}"] = Tunable(f"target.{key}", min(v, w) / 4.0,
                                                   4.0 * max(v, w))
        return out

    def bounded(self, cfg: Config, t: Tunable, lo: float, hi: float) -> Tunable:
        """``t`` with the bounds [lo, hi] of ``[design] bounds``, refused where HIAC does
        not accept them: a gain <= 0, a period not a whole number (>= 2) of samples."""
        key, ts = t.key, cfg.implementation.sample_time
        if not (lo > 0 and hi >= lo):
            raise ParameterError(f"{key} = [{lo:g}, {hi:g}] is outside what the controller "
                                 "accepts: give 0 < low <= high", parameter=f"design.bounds.{key}")
        top = {"implementation.force_filter": 1.0,
               "implementation.force_filter_cutoff": 1.0 / ts}.get(key)
        if top is not None and hi > top * (1 + 1e-12):
            raise ParameterError(f"{key} = [{lo:g}, {hi:g}] is outside what the filter accepts "
                                 f"(at most {top:g}: " + ("a = 1 is no filter" if top == 1.0 else
                                                         "libfranka's kMaxCutoffFrequency, 1/t_s")
                                 + ")", parameter=f"design.bounds.{key}")
        if key == "switching.period" and (
                lo < 2 * ts - 1e-12 or abs(lo / ts - round(lo / ts)) > 1e-9
                or abs(hi / ts - round(hi / ts)) > 1e-9):
            raise ParameterError(f"{key} = [{lo:g}, {hi:g}] must be whole multiples of "
                                 f"the sample time {ts:g} s, at least two samples",
                                 parameter=f"design.bounds.{key}")
        return Tunable(key, float(lo), float(hi), log=t.log, step=t.step)

    def configured(self, cfg: Config) -> dict[str, float]:
        out = {"switching.period": float(cfg.switching.period),
               "inner_loop.Lp": float(cfg.inner_loop.Lp[0, 0]),
               "inner_loop.Lv": float(cfg.inner_loop.Lv[0, 0])}
        if cfg.target is not None:
            for key in ("damping", "stiffness", "reference_stiffness"):
                out[f"target.{key}"] = float(np.asarray(getattr(cfg.target, key)
                                                        ).reshape(-1)[0])
        im = cfg.implementation
        for key in ("force_filter_cutoff", "force_filter"):
            if getattr(im, key) is not None:
                out[f"implementation.{key}"] = float(getattr(im, key))
        return out

    def to_config(self, cfg: Config, values: dict) -> dict:
        return dict(values)


class AdmittanceDesign:
    """What a design of ros2_controllers' admittance rule searches: the keys of its own
    file, bounded by its shipped definitions, written as the rule reads them ([target] with
    C_d = 2 ζ √(M K), [implementation] force_filter, [controller] joint_damping); the
    stiffness is the user's unless ``[design] bounds`` names it; it does not switch."""

    keys = ROS2_TUNABLES
    own_keys = True
    switches = False

    def always_fixed(self, bounds: dict) -> set[str]:
        return {DUTY_CYCLE} | ({"admittance.stiffness"} - set(bounds))

    @staticmethod
    def gains(cfg: Config) -> tuple[float, float, float]:
        """(M, ζ, K) from the [target] the rule carries (C_d = 2 ζ √(M K))."""
        t = cfg.target
        M, C, K = (float(np.asarray(getattr(t, k)).reshape(-1)[0])
                   for k in ("inertia", "damping", "stiffness"))
        return M, (C / (2.0 * math.sqrt(M * K)) if M * K > 0 else 1.0), K

    def tunables(self, cfg: Config) -> dict[str, Tunable]:
        if cfg.controller.parameters is not None:
            raise ParameterError("names the file whose gains run: design the rule's gains "
                                 "from [target] without it (mass = H_d, C_d = 2 ζ √(M K), "
                                 "stiffness = K_d = K'_d), then export --base your file",
                                 parameter="controller.parameters")
        if cfg.target is None:
            raise ParameterError("is missing: the admittance rule's gains are designed from "
                                 "it (mass = H_d, C_d = 2 ζ √(M K), stiffness = K_d = K'_d); "
                                 "give the user's [target]", parameter="target")
        c = self.configured(cfg)
        M, K, a, jd = (c[k] for k in ("admittance.mass", "admittance.stiffness",
                                      "ft_sensor.filter_coefficient",
                                      "admittance.joint_damping"))
        return {"admittance.mass": Tunable("admittance.mass", max(1e-4, M / 100),
                                           min(1e6, 100 * M)),
                "admittance.damping_ratio": Tunable("admittance.damping_ratio", 0.05, 5.0),
                "admittance.stiffness": Tunable("admittance.stiffness", K, K, log=False),
                "ft_sensor.filter_coefficient": Tunable("ft_sensor.filter_coefficient",
                                                        min(a, 1e-3), 1.0),
                "admittance.joint_damping": Tunable("admittance.joint_damping", 0.0,
                                                    max(50.0, 10 * jd), log=False)}

    def bounded(self, cfg: Config, t: Tunable, lo: float, hi: float) -> Tunable:
        """``t`` with [lo, hi], refused outside what the controller's definitions accept."""
        a, b = ROS2_ACCEPTS[t.key]
        if not (a <= lo <= hi <= b):
            raise ParameterError(f"{t.key} = [{lo:g}, {hi:g}] is outside what the admittance "
                                 f"controller accepts ([{a:g}, {b:g}])",
                                 parameter=f"design.bounds.{t.key}")
        return Tunable(t.key, float(lo), float(hi), log=t.log and lo > 0)

    def configured(self, cfg: Config) -> dict[str, float]:
        M, zeta, K = self.gains(cfg)
        jd = cfg.controller.joint_damping
        return {"admittance.mass": M, "admittance.damping_ratio": zeta,
                "admittance.stiffness": K,
                "ft_sensor.filter_coefficient": float(cfg.implementation.filter_coefficient),
                "admittance.joint_damping": 5.0 if jd is None else float(jd)}

    def to_config(self, cfg: Config, values: dict) -> dict:
        M, zeta, K = self.gains(cfg)
        v = dict(values)
        M = float(v.pop("admittance.mass", M))
        zeta = float(v.pop("admittance.damping_ratio", zeta))
        K = float(v.pop("admittance.stiffness", K))
        out = {"target.inertia": M, "target.damping": 2.0 * zeta * math.sqrt(M * K),
               "target.stiffness": K, "target.reference_stiffness": K}
        if "ft_sensor.filter_coefficient" in v:
            out["implementation.force_filter"] = float(v.pop("ft_sensor.filter_coefficient"))
        if "admittance.joint_damping" in v:
            out["controller.joint_damping"] = float(v.pop("admittance.joint_damping"))
        out.update(v)  # the duty cycle (fixed at 1)
        return out


# Franka's Cartesian impedance example: franka_ros's dynamic_reconfigure (compliance_param.cfg)
# clamps translational_stiffness to [0, 400] N/m; its damping is 2√K, not a parameter
CARTESIAN_TUNABLES = ("translational_stiffness",)
FRANKA_ROS_STIFFNESS = (0.0, 400.0)


class CartesianDesign:
    """What a design of Franka's Cartesian impedance example searches: its one translational
    stiffness, within franka_ros's [0, 400] N/m, written as the target it signs (K_d = K'_d;
    its damping is the controller's 2√K whatever the target's C_d); it does not switch."""

    keys = CARTESIAN_TUNABLES
    own_keys = True
    switches = False

    def always_fixed(self, bounds: dict) -> set[str]:
        return {DUTY_CYCLE}

    def tunables(self, cfg: Config) -> dict[str, Tunable]:
        if cfg.target is None:
            raise ParameterError("is missing: the Cartesian impedance's stiffness is designed "
                                 "as the target's K_d = K'_d (its H_d and C_d set the ideal "
                                 "trajectory it is judged against); give the user's [target]",
                                 parameter="target")
        return {"translational_stiffness": Tunable("translational_stiffness", 1.0,
                                                   FRANKA_ROS_STIFFNESS[1])}

    def bounded(self, cfg: Config, t: Tunable, lo: float, hi: float) -> Tunable:
        a, b = FRANKA_ROS_STIFFNESS
        if not (a <= lo <= hi <= b):
            raise ParameterError(f"{t.key} = [{lo:g}, {hi:g}] is outside what franka_ros "
                                 f"accepts ([{a:g}, {b:g}] N/m)",
                                 parameter=f"design.bounds.{t.key}")
        return Tunable(t.key, float(lo), float(hi), log=lo > 0)

    def configured(self, cfg: Config) -> dict[str, float]:
        return {"translational_stiffness":
                float(np.asarray(cfg.target.stiffness).reshape(-1)[0])}

    def to_config(self, cfg: Config, values: dict) -> dict:
        v = dict(values)
        k = float(v.pop("translational_stiffness", self.configured(cfg)[
            "translational_stiffness"]))
        return {"target.stiffness": k, "target.reference_stiffness": k, **v}


def designable(cfg: Config):
    """The design object of ``cfg``'s controller kind (its controller's ``design``, a
    "module:Class" of an object like :class:`HiacDesign`), or a refusal naming the kind."""
    settings = cfg.controller or ControllerSettings()
    where = settings.spec.design
    if where is None:
        searched = " and ".join(k for k, c in CONTROLLERS.items() if c.design is not None)
        raise ParameterError(f"= {settings.kind!r}: design searches the {searched} "
                             "controllers in this release; sign that file as it is with "
                             "hiac-design signoff",
                             parameter="controller.kind")
    return load(where)()


def config_change(cfg: Config, values: dict) -> dict:
    """The configuration keys a design's values set."""
    return designable(cfg).to_config(cfg, values)


def search_space(cfg: Config) -> list[Tunable]:
    """The free parameters of ``cfg``'s design: the controller kind's tunables less
    ``[design] fixed``, their bounds from ``[design] bounds`` where given (refused outside
    what the controller accepts)."""
    kind = designable(cfg)
    if cfg.n != 1:
        raise ParameterError(f"is {cfg.n}-DOF: design searches 1-DOF gains in this release",
                             parameter="environment")
    settings = cfg.design
    given = set(settings.fixed) if settings is not None else set()
    bounds = dict(settings.bounds) if settings is not None else {}
    known = kind.tunables(cfg)
    for key in [*given, *bounds]:
        if key not in kind.keys:
            raise ParameterError(f"names {key!r}, which is not a tunable parameter of this "
                                 f"controller ({', '.join(kind.keys)})",
                                 parameter="design.fixed" if key in given else "design.bounds")
        if key.startswith("target.") and key not in known:
            raise ParameterError(f"names {key!r}, but the file has no [target] (the "
                                 "LQR-optimal target (27) is kept): add a [target] to design it",
                                 parameter="design.bounds" if key in bounds else "design.fixed")
        if key.startswith("implementation.force_filter") and key not in known:
            raise ParameterError(f"names {key!r}, but the file's [implementation] sets no such "
                                 "filter (force_filter, the coefficient, or force_filter_cutoff, "
                                 "in Hz): configure the filter you run to design it",
                                 parameter="design.bounds" if key in bounds else "design.fixed")
    fixed = given | kind.always_fixed(bounds)
    space = [kind.bounded(cfg, t, *bounds[key]) if key in bounds else t
             for key, t in known.items() if key not in fixed]
    if DUTY_CYCLE in bounds:
        lo, hi = bounds[DUTY_CYCLE]
        if not 0.0 <= lo <= hi <= 1.0:
            raise ParameterError(f"{DUTY_CYCLE} = [{lo:g}, {hi:g}] is outside [0, 1]",
                                 parameter=f"design.bounds.{DUTY_CYCLE}")
    space = [t for t in space if t.high > t.low]  # a point is not searched
    if not space and DUTY_CYCLE in fixed:
        raise ParameterError("fixes every tunable parameter: there is nothing to search "
                             "(sign the file as it is with hiac-design signoff)",
                             parameter="design.fixed")
    return space


def configured_values(cfg: Config, space) -> dict[str, float]:
    """The configured value of every tunable key (clipped into the bounds of ``space``)."""
    out = designable(cfg).configured(cfg)
    for t in space:  # a configured value outside the bounds starts at the nearest bound
        out[t.key] = min(max(out[t.key], t.low), t.high)
    return out
