"""Old names kept for a release: they warn, naming the new one, and give it."""

from __future__ import annotations

import warnings
from collections.abc import Callable

__all__ = ["renamed"]


def renamed(module: str, names: dict[str, str], namespace: dict, *,
            why: str = "") -> Callable[[str], object]:
    """A module ``__getattr__`` (PEP 562) for renamed objects.

    Parameters
    ----------
    module : the module's name (``__name__``).
    names : old name → new name, both of that module.
    namespace : the module's ``globals()``, where the new names live.
    why : said after the new name in the warning.

    Returns
    -------
    callable
        The ``__getattr__``: an old name warns (DeprecationWarning, at the caller) and gives
        the new object; any other name is an AttributeError.
    """
    def getattr_(name: str) -> object:
        if name in names:
            warnings.warn(f"{module}.{name} is deprecated; use {names[name]}{why}",
                          DeprecationWarning, stacklevel=2)
            return namespace[names[name]]
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return getattr_
