"""``[controller]``: the controller that is signed (docs/controllers.md).

``kind = "hiac"`` is the paper's switched scheme; ``"ros2-admittance"`` is ros2_controllers'
``admittance_controller`` as its rule runs (the stiffness on the measured offset, the damping
on the admittance velocity, the damped pseudo-inverse, ``joint_damping``, its filter from
zero, a joint loop downstream without −F̂); ``"cartesian-impedance"`` is Franka's Cartesian
impedance example (D = 2√K, no force feedback). ``parameters`` (and ``node``) name the
user's own controller file: its gains are then what is signed, read from it, so that what is
signed is what runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import as_scalar
from ..controllers import CONTROLLERS, controller_of
from ..exceptions import ParameterError
from ..params import DOWNSTREAM
from .schema import Section

__all__ = ["ControllerSettings"]

# the keys of the rule whose defaults the controller's own definitions give (ros2_params)
ROS2_RULE_KEYS = ("admittance.joint_damping", "kinematics.alpha", "ft_sensor.filter_coefficient")
ROS2_NODE = "admittance_controller"
# the largest admittance gain read from a file (a mass of 1e300 kg is a typo, and its period
# maps would not be finite)
MAX_GAIN = 1e9


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


@dataclass(frozen=True, eq=False)
class ControllerSettings(Section):
    """The controller that is signed.

    Parameters
    ----------
    kind : "hiac", "ros2-admittance" or "cartesian-impedance".
    downstream : the joint loop after ros2_controllers' admittance rule: "pd"
        (F_c = m̂(L_p e + L_v ė), [inner_loop]'s gains) or "inverse-dynamics" (with the rule's
        acceleration fed forward). Neither has a −F̂ term.
    joint_damping : ``admittance.joint_damping`` (1/s; None: the parameter file's, else the
        controller's default 5).
    kinematics_alpha : ``kinematics.alpha``, the pseudo-inverse's damping (None: the file's,
        else 0.01).
    parameters : the user's controller parameter file (YAML) whose gains are signed.
    node : its node (None: ``admittance_controller``).
    """

    section: ClassVar[str] = "controller"
    kind: str = "hiac"
    downstream: str = "pd"
    joint_damping: float | None = None
    kinematics_alpha: float | None = None
    parameters: str | None = None
    node: str | None = None

    def __post_init__(self) -> None:
        spec = controller_of(self.kind, parameter=self.key("kind"))
        if self.downstream not in DOWNSTREAM:
            raise ParameterError(f"must be one of {', '.join(DOWNSTREAM)}, got "
                                 f"{self.downstream!r}", parameter=self.key("downstream"))
        for name in ("joint_damping", "kinematics_alpha"):
            v = getattr(self, name)
            if v is not None:
                _set(self, name, as_scalar(v, name=self.key(name), low=0.0))
        for name in ("parameters", "node", "joint_damping", "kinematics_alpha"):
            if getattr(self, name) is not None and name not in spec.settings_keys:
                readers = " or ".join(f'"{k}"' for k, c in CONTROLLERS.items()
                                      if name in c.settings_keys)
                raise ParameterError(f"is read for kind = {readers} only (this is "
                                     f"{self.kind!r})", parameter=self.key(name))
        if self.parameters is not None:
            from ..ros2_params import check, read_node

            got = read_node(self.parameters, self.node or ROS2_NODE,
                            parameter=self.key("parameters"))  # refuse a file that is not one
            # typed as the controller types it (its shipped definitions): what it would
            # refuse to load is refused here, by the file's own key
            bad = [f for f in check(got) if "required" not in f]
            if bad:
                raise ParameterError(f"{self.parameters!r}: {bad[0]}"
                                     + (f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""),
                                     parameter=self.key("parameters"))

    def rule(self, axis: str) -> dict[str, float]:
        """The admittance rule's numbers for one Cartesian axis ("x" … "rz"): M, D, K from the
        parameter file where one is given (else None), ``joint_damping``, ``alpha``,
        ``filter_coefficient``. The settings here win over the file's."""
        from ..ros2_params import CARTESIAN, definitions, read_node

        got: dict = {}
        if self.parameters is not None:
            got = read_node(self.parameters, self.node or ROS2_NODE,
                            parameter=self.key("parameters"))
        defs = definitions()
        out: dict = {k: got.get(k, defs[k].default) for k in ROS2_RULE_KEYS}
        if self.joint_damping is not None:
            out["admittance.joint_damping"] = self.joint_damping
        if self.kinematics_alpha is not None:
            out["kinematics.alpha"] = self.kinematics_alpha
        gains = None
        if got:
            if not self._selected(got)[CARTESIAN.index(axis)]:
                raise ParameterError(f"the file's admittance.selected_axes leaves out the task "
                                     f"axis {axis!r}: no force enters it",
                                     parameter=self.key("parameters"))
            gains = self._gains(got, CARTESIAN.index(axis))
        return {"gains": gains, "joints": list(got.get("joints") or []),
                "sensor_frame": got.get("ft_sensor.frame.id"),
                "joint_damping": float(out["admittance.joint_damping"]),
                "alpha": float(out["kinematics.alpha"]),
                "filter_coefficient": float(out["ft_sensor.filter_coefficient"])}

    def _gains(self, got: dict, j: int) -> dict[str, float]:
        """The file's M, D = 2ζ√(MK), K of the Cartesian axis j, each checked."""
        try:
            M, zeta, K = (float(got[f"admittance.{k}"][j])
                          for k in ("mass", "damping_ratio", "stiffness"))
        except (KeyError, IndexError, TypeError, ValueError):
            raise ParameterError(
                f"{self.parameters!r} needs admittance.mass, damping_ratio and stiffness "
                f"(6 numbers each) for the node {self.node or ROS2_NODE!r}",
                parameter=self.key("parameters")) from None
        for name, v in (("mass", M), ("damping_ratio", zeta), ("stiffness", K)):
            if not (np.isfinite(v) and v >= 0 and (v > 0 or name == "stiffness")
                    and v <= MAX_GAIN):
                raise ParameterError(
                    f"{self.parameters!r}: admittance.{name}[{j}] = {v!r} must be finite, "
                    + ("> 0" if name != "stiffness" else ">= 0")
                    + f" and at most {MAX_GAIN:g}", parameter=self.key("parameters"))
        return {"inertia": M, "damping": 2.0 * zeta * float(np.sqrt(M * K)), "stiffness": K}

    @staticmethod
    def _selected(got: dict) -> list:
        return list(got.get("admittance.selected_axes", [True] * 6))

    def axis_gains(self, axes) -> dict[str, dict] | None:
        """The parameter file's gains on each of the Cartesian ``axes`` ("x" … "rz") and
        whether it selects the axis (``selected``: its force enters; the rule runs on every
        axis); None without a file (the complete file the export writes selects the task
        axis only)."""
        from ..ros2_params import CARTESIAN, read_node

        if self.parameters is None:
            return None
        got = read_node(self.parameters, self.node or ROS2_NODE,
                        parameter=self.key("parameters"))
        sel = self._selected(got)
        return {a: {**self._gains(got, CARTESIAN.index(a)),
                    "selected": bool(sel[CARTESIAN.index(a)])} for a in axes}

    def check_joints(self, rule: dict, names) -> None:
        """Refuse a controller file whose ``joints`` are not the robot's (``names``, in
        order): it is another robot's file."""
        names = tuple(names or ())
        if names and rule.get("joints") and tuple(rule["joints"]) != names:
            raise ParameterError(
                f"{self.parameters!r} drives the joints {', '.join(map(str, rule['joints']))}, "
                f"and the [robot] has {', '.join(names)}: the file is another robot's",
                parameter=self.key("parameters"))

    def signed_target(self, gains: dict, configured):
        """The target the controller file carries (H_d = M, C_d = D = 2ζ√(MK), K_d = K'_d =
        K); a configured ``[target]`` that differs is refused (the file is what runs)."""
        from ..params import Target

        t = Target(inertia=gains["inertia"], damping=gains["damping"],
                   stiffness=gains["stiffness"], reference_stiffness=gains["stiffness"])
        if configured is not None and not all(
                np.allclose(getattr(configured, k), getattr(t, k), rtol=1e-9)
                for k in ("inertia", "damping", "stiffness")):
            raise ParameterError(
                f"the controller file's gains (M = {gains['inertia']:g}, D = "
                f"{gains['damping']:.6g}, K = {gains['stiffness']:g}) differ from [target]'s; "
                "the file is what runs: remove [target] or change the file",
                parameter=self.key("parameters"))
        return t

    @property
    def spec(self):
        """The registered controller of :attr:`kind` (:mod:`hiac_design.controllers`)."""
        return controller_of(self.kind, parameter=self.key("kind"))

    def axis_changes(self, implementation, rule: dict | None) -> dict:
        """What the controller changes in every axis model: its kind and joint loop, and
        what its kind changes (:meth:`~hiac_design.controllers.Controller.axis_changes`;
        for the admittance rule the joint damping, the pseudo-inverse's gain and the filter
        coefficient)."""
        return {"controller": self.kind, "downstream": self.downstream,
                **self.spec.axis_changes(self, implementation, rule)}

    def describe(self, axis) -> dict | None:
        """Which controller runs and how (every output's ``conventions.controller``; None
        for the paper's scheme, whose conventions say it all)."""
        return self.spec.describe(self, axis)

    def check_alpha(self, alpha, where: str) -> None:
        """The controllers that do not switch have one duty cycle: 1 (pure admittance) for
        the admittance rule, 0 (pure impedance) for the Cartesian impedance."""
        fixed = self.spec.fixed_alpha
        if fixed is not None and alpha != fixed:
            raise ParameterError(
                f"the {self.kind} controller does not switch: its duty cycle is {fixed:g} "
                f"({'pure admittance' if fixed else 'pure impedance'}); set it to {fixed:g} "
                f"(got {alpha!r})", parameter=where)
