"""Old names kept for a release: they warn, naming the new one, and give it."""

from __future__ import annotations

import warnings
from collections.abc import Callable

__all__ = ["keyword", "renamed"]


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


def keyword(new_value, old_value, *, old: str, new: str, where: str):
    """The value of a renamed keyword argument: the new one, or, when a caller still gives the
    old one, that value with a DeprecationWarning naming the new keyword.

    Parameters
    ----------
    new_value : the value given under the new name (or its default).
    old_value : the value given under the old name (None: not given).
    old, new : the two names.
    where : the function, for the warning.

    Returns
    -------
    object
        The value to use.
    """
    if old_value is None:
        return new_value
    warnings.warn(f"{where}({old}=...) is deprecated; use {new}= (the same value)",
                  DeprecationWarning, stacklevel=3)
    return old_value
