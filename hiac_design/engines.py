"""The robot's engines (plants) by name, in one registry.

The configuration accepts these names (``[robot] engine``, with ``"both"``: the sign-off
and ``simulate --robot`` run every engine side by side and compare each with the first), the
command line offers them (``--engine``), the robot loop builds its plant from them, the
robot's period map places it at a loop state, and a cluster's workers are checked for the
libraries they need. Each engine is an :class:`Engine`: a function
``plant(robot, *, steps, h, runs, axis, env, q0, contact, side, work) -> (hold, sensor)`` —
``hold(q, q̇, τ, env)`` advances a batch of runs (runs, n) by ``steps`` RK4 steps of ``h``
with the torque held, ``sensor(q, q̇, τ, env)`` gives the environment's force along ``axis``
— and, for an engine whose environment is a body of its own (MuJoCo's slide), a function
``placed(robot, *, steps, h, axis, env, q0, state) -> (hold, sensor)`` that builds the plant
with its environment placed at the loop state ``state`` (the period map starts every run
there). The registry names each by "module:function" so that neither the configuration nor
the command line imports an engine to know its name; adding an engine is its module and one
line here.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._lazy import load
from .exceptions import ParameterError

__all__ = ["BOTH", "PLANTS", "Engine", "engine_names", "engine_of", "libraries", "markdown",
           "placed_plant_of", "plant_of"]


@dataclass(frozen=True)
class Engine:
    """One robot engine.

    Attributes
    ----------
    plant : "module:function" of its plant builder (see the module notes).
    placed : "module:function" of its plant placed at a loop state, for the robot's period
        map (None: the plant as :attr:`plant` builds it; its environment is the sensor's at
        every call).
    libraries : the Python modules it needs (a cluster's workers are checked for them).
    summary : one line for the docs.
    """

    plant: str
    placed: str | None = None
    libraries: tuple[str, ...] = ()
    summary: str = ""


PLANTS: dict[str, Engine | str] = {
    "native": Engine("hiac_design.robots.native_engine:native_plant",
                     summary="the robot's own dynamics"),
    "mujoco": Engine("hiac_design.robots.mujoco_engine:plant",
                     placed="hiac_design.robots.mujoco_engine:placed_plant",
                     libraries=("mujoco",), summary="MuJoCo, contact included"),
}
BOTH = "both"  # [robot] engine = "both": every engine above runs, each compared with the first


def engine_names(*, both: bool = False) -> tuple[str, ...]:
    """The engines' names (with ``both``: and "both", the side-by-side comparison)."""
    return (*PLANTS, BOTH) if both else tuple(PLANTS)


def engine_of(name: str) -> Engine:
    """The registered engine ``name`` (a bare "module:function" entry is its plant)."""
    if name not in PLANTS:
        raise ParameterError(f"must be one of {', '.join(PLANTS)}, got {name!r}",
                             parameter="engine")
    entry = PLANTS[name]
    return Engine(entry) if isinstance(entry, str) else entry


def plant_of(name: str):
    """The plant builder of the engine ``name`` (imported on first use)."""
    return load(engine_of(name).plant)


def placed_plant_of(name: str):
    """The engine's plant placed at a loop state (:attr:`Engine.placed`), or None."""
    placed = engine_of(name).placed
    return None if placed is None else load(placed)


def libraries() -> tuple[str, ...]:
    """Every library an engine needs, in the registry's order, once each."""
    out: list[str] = []
    for name in PLANTS:
        out += [lib for lib in engine_of(name).libraries if lib not in out]
    return tuple(out)


def markdown() -> str:
    """The registry as the docs' table (generated into docs/contact.md)."""
    rows = ["| `engine` | its plant |", "|---|---|"]
    rows += [f"| `{name}` | `{engine_of(name).plant}` |" for name in PLANTS]
    rows.append(f"| `{BOTH}` | the sign-off's approach check and `simulate --robot` run every "
                "engine above and compare each with the first |")
    return "\n".join(rows)
