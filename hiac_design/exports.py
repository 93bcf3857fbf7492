"""The controllers' parameter files by name, in one registry.

``export --to`` offers these names, a sign-off writes each beside its report, and the docs
list them (their tables are generated from this registry when the site is built). Each export
is a function ``writer(signed, ctx, *, node_name, **options) -> str`` in a module of its own
(or beside its kin, :mod:`hiac_design.signoff.controllers`): ``signed`` the signed gains of a
report, ``ctx`` its controller context, ``options`` the ones it declares of the command's
``--base``, ``--target``, ``--release`` (and ``diff``, a list the changed keys' diff is
appended to). The registry names each by "module:function" so that the command line does
not import a writer to know its name; adding an export is its function and one line here.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from .exceptions import ParameterError

__all__ = ["EXPORTS", "OPTIONS", "Export", "export_names", "markdown", "writer_of"]

OPTIONS = ("base", "target", "release", "diff")  # what a writer may take besides node_name


@dataclass(frozen=True)
class Export:
    """One controller's parameter file.

    Attributes
    ----------
    writer : "module:function" of the function that writes the file's text.
    file : its name beside a sign-off report.
    node : the node name it writes by default (``--ros-node`` overrides it).
    signs : the ``[controller] kind`` whose passed sign-off signs this file off (None:
        never signed off: its controller's loop is not one the sign-off judges).
    options : which of :data:`OPTIONS` it takes.
    required : whether a sign-off fails when it cannot be written (the HIAC node's file);
        another export the gains cannot be carried into is reported, not raised.
    summary : one line for ``--to``'s help and the docs.
    """

    writer: str
    file: str
    node: str
    signs: str | None = None
    options: tuple[str, ...] = ()
    required: bool = False
    summary: str = ""


EXPORTS: dict[str, Export] = {
    "hiac": Export("hiac_design.signoff.controllers:hiac_file", "gains.yaml",
                   "hiac_controller", signs="hiac", required=True,
                   summary="the toolbox's HIAC node: every gain, the verdicts, the digest"),
    "ros2-admittance": Export(
        "hiac_design.signoff.controllers:ros2_admittance_file", "ros2_admittance.yaml",
        "admittance_controller", signs="ros2-admittance", options=("base", "release", "diff"),
        summary="ros2_controllers' admittance_controller (the alpha = 1 loop)"),
    "cartesian-impedance": Export(
        "hiac_design.signoff.controllers:cartesian_impedance_file", "cartesian_impedance.yaml",
        "cartesian_impedance_example_controller", options=("target",),
        summary="Franka's cartesian_impedance_example_controller (never signed off)"),
}


def export_names() -> tuple[str, ...]:
    """The exports' names, in the registry's order."""
    return tuple(EXPORTS)


def writer_of(name: str):
    """The writer of the export ``name`` (imported on first use)."""
    if name not in EXPORTS:
        raise ParameterError(f"must be one of {', '.join(EXPORTS)}, got {name!r}",
                             parameter="--to")
    module, func = EXPORTS[name].writer.split(":")
    return getattr(importlib.import_module(module), func)


def markdown() -> str:
    """The registry as the docs' table (generated into docs/controllers.md)."""
    rows = ["| `--to` | file | node | signed off when |", "|---|---|---|---|"]
    for name, e in EXPORTS.items():
        when = (f'the sign-off passed judging `kind = "{e.signs}"`' if e.signs is not None
                else "never")
        rows.append(f"| `{name}` | `{e.file}` | `{e.node}` (`--ros-node`) | {when} |")
    return "\n".join(rows)
