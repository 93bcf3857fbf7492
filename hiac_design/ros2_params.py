"""ros2_controllers' ``admittance_controller`` parameters: its definitions, a user's file.

The controller declares its parameters with generate_parameter_library from
``admittance_controller_parameters.yaml``; a copy of that file for each supported release
ships with the toolbox (``data/ros2_controllers/``, Apache 2.0, its NOTICE names the
commits). :func:`check` applies what the library does when the controller is initialised:
a parameter without a default that the file does not set is an error, a value of another
type is an error (a double written without its ".0" is an integer), and the validations
``fixed_size``, ``element_bounds`` and ``gt_eq`` hold. :func:`read_node` reads a user's
parameter file (``<node>: ros__parameters: …``) as flat dotted keys, typed as ROS 2's own
parameter parser types them.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import cache, lru_cache
from importlib import resources
from pathlib import Path

from .exceptions import ParameterError

__all__ = ["CARTESIAN", "RELEASES", "Definition", "check", "definitions", "flatten",
           "pinv_factor", "read_node"]

CARTESIAN = ("x", "y", "z", "rx", "ry", "rz")
RELEASES = ("rolling", "humble")
_NO_DEFAULT = object()


@dataclass(frozen=True)
class Definition:
    """One declared parameter: its dotted name, type, default (or none) and validations."""

    name: str
    type: str
    default: object = _NO_DEFAULT
    fixed_size: int | None = None
    bounds: tuple[float, float] | None = None
    gt_eq: float | None = None

    @property
    def required(self) -> bool:
        return self.default is _NO_DEFAULT


def flatten(tree: dict, prefix: str = "") -> dict[str, object]:
    """Nested mappings as one mapping of dotted keys (lists and scalars are leaves)."""
    out: dict[str, object] = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


@cache
def definitions(release: str = "rolling") -> dict[str, Definition]:
    """The admittance controller's declared parameters in ``release`` ("rolling": the
    master branch; "humble"), by dotted name."""
    import yaml

    if release not in RELEASES:
        raise ParameterError(f"must be one of {', '.join(RELEASES)}, got {release!r}",
                             parameter="release")
    text = (resources.files("hiac_design") / "data" / "ros2_controllers" / release /
            "admittance_controller_parameters.yaml").read_text()
    tree = yaml.safe_load(text)["admittance_controller"]
    out: dict[str, Definition] = {}

    def walk(node: dict, prefix: str) -> None:
        for k, v in node.items():
            if isinstance(v, dict) and "type" in v:
                val = v.get("validation") or {}
                bounds = val.get("element_bounds<>")
                gt = val.get("gt_eq")
                out[prefix + k] = Definition(
                    prefix + k, v["type"], v.get("default_value", _NO_DEFAULT),
                    val.get("fixed_size<>"), None if bounds is None else tuple(bounds),
                    None if gt is None else float(gt[0]))
            elif isinstance(v, dict):
                walk(v, f"{prefix}{k}.")

    walk(tree, "")
    return out


def _type_ok(kind: str, v: object) -> bool:
    scalar = {"double": lambda x: isinstance(x, float),
              "bool": lambda x: isinstance(x, bool),
              "string": lambda x: isinstance(x, str),
              "int": lambda x: isinstance(x, int) and not isinstance(x, bool)}
    if kind.endswith("_array"):
        one = scalar[kind[:-6]]
        return isinstance(v, list) and len(v) > 0 and all(one(x) for x in v)
    return scalar[kind](v)


def check(params: dict[str, object], *, release: str = "rolling") -> list[str]:
    """What the controller would refuse in ``params`` (flat dotted keys), one line each
    (empty: it loads). Keys it does not declare are not checked (it ignores them)."""
    fails = []
    for name, d in definitions(release).items():
        if name not in params:
            if d.required:
                fails.append(f"{name}: required ({d.type}, no default) and not set")
            continue
        v = params[name]
        if not _type_ok(d.type, v):
            fails.append(f"{name}: must be a {d.type.replace('_', ' ')}, got {v!r}")
            continue
        vals = v if isinstance(v, list) else [v]
        if d.fixed_size is not None and len(vals) != d.fixed_size:
            fails.append(f"{name}: must have {d.fixed_size} elements, has {len(vals)}")
        if d.bounds is not None and any(not d.bounds[0] <= x <= d.bounds[1] for x in vals):
            fails.append(f"{name}: every element must be in [{d.bounds[0]:g}, "
                         f"{d.bounds[1]:g}], got {v!r}")
        if d.gt_eq is not None and any(x < d.gt_eq for x in vals):
            fails.append(f"{name}: must be >= {d.gt_eq:g}, got {v!r}")
    return fails


def node_parameters(tree: dict, node: str) -> dict | None:
    """The ``ros__parameters`` mapping of ``node`` in a parsed parameter file (also under a
    namespace, ``/ns/node``), or None."""
    for key, sec in (tree or {}).items():
        if (key == node or str(key).lstrip("/").split("/")[-1] == node) and \
                isinstance(sec, dict) and isinstance(sec.get("ros__parameters"), dict):
            return sec["ros__parameters"]
    return None


@lru_cache(maxsize=16)
def _parsed(text: str, parameter: str, name: str, release: str = "rolling"):
    """A parameter file's text parsed once, as ROS 2 types it (a configuration reads its
    file where it is validated and again where its gains are taken)."""
    from ._files import load_yaml

    return load_yaml(text, parameter=parameter, name=name, release=release)


def read_node(path: str | Path, node: str, *, parameter: str,
              release: str = "rolling") -> dict[str, object]:
    """The parameters of ``node`` in the ROS 2 parameter file ``path``, as dotted keys, each
    value typed as ROS 2's parameter parser types it (``hiac_design._files``: ``mass: 7`` is
    an integer, ``1.0e300`` a double, an alias refused)."""
    from ._files import read_text

    text = read_text(path, parameter=parameter, what="controller's parameter file")
    tree = copy.deepcopy(_parsed(text, parameter, str(path), release))  # the caller's copy
    got = node_parameters(tree if isinstance(tree, dict) else {}, node)
    if got is None:
        nodes = [str(k) for k in (tree or {})] if isinstance(tree, dict) else []
        raise ParameterError(f"{str(path)!r} has no node {node!r} with ros__parameters "
                             f"(its nodes: {', '.join(nodes) or 'none'}); set "
                             "[controller] node", parameter=parameter)
    return flatten(got)


def pinv_factor(jacobian, row: int, alpha: float) -> float:
    """The gain along task row ``row`` of the Cartesian step through the controller's damped
    pseudo-inverse: eᵀ J (JᵀJ + αI)⁻¹ Jᵀ e (kinematics_interface_kdl; 1/(1 + α) for J = 1).

    Examples
    --------
    >>> round(pinv_factor([[1.0]], 0, 0.01), 12)
    0.990099009901
    """
    import numpy as np

    J = np.atleast_2d(np.asarray(jacobian, dtype=float))
    e = np.zeros(J.shape[0])
    e[row] = 1.0
    Jp = np.linalg.solve(J.T @ J + float(alpha) * np.eye(J.shape[1]), J.T)
    return float(e @ J @ Jp @ e)
