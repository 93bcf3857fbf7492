"""A registry's reference to code it does not import until used: ``"module:attribute"``.

The engines' plants, the exports' writers, the controllers' design objects and the docs'
tables are named this way, so that the configuration and the command line know their names
without importing them (and their heavy libraries)."""

from __future__ import annotations

import importlib

__all__ = ["load"]


def load(where: str):
    """The object ``"module:attribute"`` names, its module imported on first use.

    Examples
    --------
    >>> load("math:pi") > 3
    True
    """
    module, name = where.split(":")
    return getattr(importlib.import_module(module), name)
