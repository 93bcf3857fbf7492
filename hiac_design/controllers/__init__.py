"""The controllers the toolbox models, one class each behind one protocol, in one registry.

A controller kind is one module with one :class:`Controller` subclass (the law, its update
for the per-sample maps and the reference loop, how it starts, the conventions it accepts,
what it changes on the axis model, the robots' task controller, its parameter file and its
tunable parameters) and one line here: ``register(MyController)``. The configuration
(``[controller] kind``), the implementation model (``AxisModel.controller``), the exports
(``export --to``) and the design (``hiac-design design``) read the registry; nothing outside
it branches on a kind's name (docs/architecture.md, "A new controller").
"""

from __future__ import annotations

from ..exceptions import ParameterError
from ._base import Controller, Export, Reference, ReferenceTask, TaskSpec
from ._cartesian_impedance import CartesianImpedance, ImpedanceTask, cartesian_impedance_law
from ._hiac import Hiac, SwitchingController, control_law
from ._ros2_admittance import AdmittanceTask, Ros2Admittance, ros2_admittance_law

__all__ = ["CONTROLLERS", "AdmittanceTask", "CartesianImpedance", "Controller", "Hiac",
           "ImpedanceTask", "Reference", "ReferenceTask", "Ros2Admittance",
           "SwitchingController", "TaskSpec", "cartesian_impedance_law", "control_law",
           "controller_of", "markdown", "register", "ros2_admittance_law", "unregister"]

CONTROLLERS: dict[str, Controller] = {}  # kind -> its controller, in registration order


def register(cls: type[Controller]) -> type[Controller]:
    """Register a controller kind (usable as a class decorator); a kind registered twice is
    refused."""
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise TypeError(f"register takes a Controller subclass, got {cls!r}")
    if cls.kind in CONTROLLERS:
        raise ValueError(f"the controller kind {cls.kind!r} is registered already")
    CONTROLLERS[cls.kind] = cls()
    return cls


def unregister(kind: str) -> None:
    """Remove a registered kind (a test's or a notebook's own controller)."""
    CONTROLLERS.pop(kind, None)


def controller_of(kind: str, *, parameter: str = "controller") -> Controller:
    """The registered controller of ``kind``, or a refusal naming ``parameter`` and the
    kinds there are."""
    try:
        return CONTROLLERS[kind]
    except (KeyError, TypeError):
        raise ParameterError(f"must be one of {', '.join(CONTROLLERS)}, got {kind!r}",
                             parameter=parameter) from None


def markdown() -> str:
    """The registry as the docs' table (generated into docs/architecture.md)."""
    rows = ["| `kind` | what it is | duty cycle | robots | `--to` file |", "|---|---|---|---|---|"]
    for kind, c in CONTROLLERS.items():
        alpha = "switched (α designed)" if c.fixed_alpha is None else f"{c.fixed_alpha:g}"
        robots = ("runs, with the period map" + (" (and its AD route on the arm)"
                                                 if c.robot_period_map_ad else "")
                  if c.robot_period_map else
                  "runs (time runs)" if c.runs_on_robots else "not run")
        rows.append(f"| `{kind}` | {c.summary} | {alpha} | {robots} | `{c.export.file}` |")
    return "\n".join(rows)


register(Hiac)
register(Ros2Admittance)
register(CartesianImpedance)
