"""The robot's engines (plants) by name, in one registry.

The configuration accepts these names (``[robot] engine``, with ``"both"``: the sign-off runs
the native plant and MuJoCo side by side), the command line offers them (``--engine``) and
the robot loop builds its plant from them. Each engine is one module with a function
``plant(robot, *, steps, h, runs, axis, env, q0, contact, side, work) -> (hold, sensor)``:
``hold(q, q̇, τ, env)`` advances a batch of runs (runs, n) by ``steps`` RK4 steps of ``h``
with the torque held, ``sensor(q, q̇, τ, env)`` gives the environment's force along ``axis``.
The registry names each by "module:function" so that neither the configuration nor the
command line imports an engine to know its name; adding an engine is its module and one
line here.
"""

from __future__ import annotations

import importlib

from .exceptions import ParameterError

__all__ = ["BOTH", "PLANTS", "engine_names", "markdown", "plant_of"]

PLANTS: dict[str, str] = {
    "native": "hiac_design.robots.loop:native_plant",       # the robot's own dynamics
    "mujoco": "hiac_design.robots.mujoco_engine:plant",      # MuJoCo, contact included
}
BOTH = "both"  # [robot] engine = "both": the sign-off runs "native" and "mujoco" and compares


def engine_names(*, both: bool = False) -> tuple[str, ...]:
    """The engines' names (with ``both``: and "both", the sign-off's comparison)."""
    return (*PLANTS, BOTH) if both else tuple(PLANTS)


def plant_of(name: str):
    """The plant builder of the engine ``name`` (imported on first use)."""
    if name not in PLANTS:
        raise ParameterError(f"must be one of {', '.join(PLANTS)}, got {name!r}",
                             parameter="engine")
    module, func = PLANTS[name].split(":")
    return getattr(importlib.import_module(module), func)


def markdown() -> str:
    """The registry as the docs' table (generated into docs/contact.md)."""
    rows = ["| `engine` | its plant |", "|---|---|"]
    rows += [f"| `{name}` | `{where}` |" for name, where in PLANTS.items()]
    rows.append(f"| `{BOTH}` | the sign-off's approach check runs every engine above and "
                "compares them |")
    return "\n".join(rows)
