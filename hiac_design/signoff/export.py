"""The signed gains (what a sign-off signs; :mod:`.controllers` writes them as files).

:func:`gains` is what a sign-off signs: the target impedance (27) (H_d, C_d, K_d, K'_d), the
inner-loop gains L_p, L_v, the duty cycle as it runs (resolved and snapped, also when the
configuration says "optimal"), the switching period and the sample time — with what they
were signed for (the environment-stiffness range, the uncertainty box, the conventions), the
tool version and the configuration digest.
"""

from __future__ import annotations

import re

import numpy as np

from ..design import Design
from ..exceptions import ParameterError

__all__ = ["check_node_name", "signed_line"]

GAIN_KEYS = ("inertia", "damping", "stiffness", "reference_stiffness", "Lp", "Lv",
             "duty_cycle", "period", "sample_time")


def _value(a) -> float | list:
    a = np.asarray(a, dtype=float)
    return float(a.reshape(-1)[0]) if a.size == 1 else a.tolist()


def _duty_cycle(design: Design) -> float | None:
    """The duty cycle as it runs; None when there is none (no stable α for "optimal")."""
    return design.alpha_snapped if design.has_stable_alpha else None


def gains(design: Design) -> dict:
    """The signed gains of a design (1-DOF: numbers; n-DOF: n x n nested lists)."""
    from .. import __version__

    t, il = design.target, design.inner_loop
    return {
        "inertia": _value(t.inertia), "damping": _value(t.damping),
        "stiffness": _value(t.stiffness), "reference_stiffness": _value(t.reference_stiffness),
        "Lp": _value(il.Lp), "Lv": _value(il.Lv),
        "duty_cycle": _duty_cycle(design),
        "duty_cycle_configured": design.config.switching.duty_cycle,
        "period": design.period, "sample_time": design.implementation.sample_time,
        "target": design.target_source,
        "environment_stiffness_range": list(design.stiffness_range),
        "uncertainty_box": {k: list(v) for k, v in design.box.ranges.items()},
        "conventions": design.conventions,
        "tool_version": __version__, "config_sha256": design.config.digest(),
    }


# a ROS 2 node name (rcl's rule): letters, digits and underscores, not starting with a digit
_NODE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def check_node_name(node_name: str) -> None:
    """Refuse a name ROS 2 would not accept as a node name (before any work is done)."""
    if not isinstance(node_name, str) or not _NODE_NAME.fullmatch(node_name):
        raise ParameterError(f"must be a ROS 2 node name (letters, digits and '_', not starting "
                             f"with a digit), got {node_name!r}", parameter="--ros-node")
    if node_name == "hiac_design_signoff":  # the files' own section of the assessment
        raise ParameterError("hiac_design_signoff is the section the files keep the "
                             "assessment in: name the controller's node another way",
                             parameter="--ros-node")


def signed_line(signed: dict) -> str:
    """One line saying whether these gains are signed off, and the verdicts behind it: a
    file of gains that did not pass never says "signed"."""
    v, tool = signed.get("verdict"), f"hiac-design {signed['tool_version']}"
    if v is None:
        return f"HIAC gains NOT signed off: no sign-off was run ({tool})"
    verdicts = f"stability {v['stability']}, performance {v['performance']}"
    if signed.get("signed_off"):
        return f"HIAC gains signed off by {tool} ({verdicts})"
    return (f"HIAC gains assessed by {tool}, NOT signed off ({verdicts}; the sign-off's "
            "report.json says why: hiac-design signoff)")


def _diag(v, n: int, name: str) -> np.ndarray:
    """The per-axis values of a signed gain (1-DOF number or n x n diagonal matrix)."""
    a = np.atleast_2d(np.asarray(v, dtype=float))
    if a.shape != (n, n) or np.any(a != np.diag(np.diag(a))):
        raise ParameterError("a controller file carries independent axes: the gain must be "
                             "diagonal", parameter=f"target.{name}")
    return np.diag(a)
