"""The controllers' parameter files by name, in one registry.

``export --to`` offers these names, a sign-off writes each beside its report, and the docs
list them (their tables are generated from this registry when the site is built). Each export
is a function ``writer(signed, ctx, *, node_name, **options) -> str`` in a module of its own
(or beside its kin, :mod:`hiac_design.signoff.controllers`): ``signed`` the signed gains of a
report, ``ctx`` its controller context, ``options`` the ones it declares of the command's
``--base``, ``--target``, ``--release`` (and ``diff``, a list the changed keys' diff is
appended to). Each controller kind carries its export (an :class:`Export`, the class
attribute ``export`` of :class:`hiac_design.controllers.Controller`), so this registry is the
controllers' (:data:`EXPORTS` reads it when asked); the writer is named by
"module:function" so that the command line does not import a writer to know its name.
"""

from __future__ import annotations

from collections.abc import MutableMapping

from ._lazy import load
from .controllers import CONTROLLERS
from .controllers._base import Export
from .exceptions import ParameterError

__all__ = ["EXPORTS", "OPTIONS", "Export", "export_names", "markdown", "writer_of"]

OPTIONS = ("base", "target", "release", "diff")  # what a writer may take besides node_name


class _Exports(MutableMapping):
    """Every registered controller's export by its kind, read from the controllers'
    registry when asked (a controller registered later has its export here too), then the
    exports registered here by a line of their own (``EXPORTS["name"] = Export(...)``: a
    second file for a controller, written beside the report)."""

    def __init__(self) -> None:
        self._own: dict[str, Export] = {}

    def __getitem__(self, name: str) -> Export:
        if name in self._own:
            return self._own[name]
        return CONTROLLERS[name].export

    def __setitem__(self, name: str, export: Export) -> None:
        if name in CONTROLLERS:
            raise ValueError(f"{name!r} is a controller kind: its export is its controller's")
        self._own[name] = export

    def __delitem__(self, name: str) -> None:
        del self._own[name]

    def __iter__(self):
        return iter([*CONTROLLERS, *(k for k in self._own if k not in CONTROLLERS)])

    def __len__(self) -> int:
        return len(list(iter(self)))


EXPORTS: MutableMapping[str, Export] = _Exports()


def export_names() -> tuple[str, ...]:
    """The exports' names, in the registry's order."""
    return tuple(EXPORTS)


def writer_of(name: str):
    """The writer of the export ``name`` (imported on first use)."""
    if name not in EXPORTS:
        raise ParameterError(f"must be one of {', '.join(EXPORTS)}, got {name!r}",
                             parameter="--to")
    return load(EXPORTS[name].writer)


def markdown() -> str:
    """The registry as the docs' table (generated into docs/controllers.md)."""
    rows = ["| `--to` | file | node | signed off when |", "|---|---|---|---|"]
    for name, e in EXPORTS.items():
        when = (f'the sign-off passed judging `kind = "{e.signs}"`' if e.signs is not None
                else "never")
        rows.append(f"| `{name}` | `{e.file}` | `{e.node}` (`--ros-node`) | {when} |")
    return "\n".join(rows)
