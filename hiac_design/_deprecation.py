"""Old names kept for a release: they warn, naming the new one and the release that removes them.

An old keyword given beside its new name is an error, never a choice."""

from __future__ import annotations

import functools
import inspect
import warnings
from collections.abc import Callable

__all__ = ["REMOVED_IN", "first_release_call", "keyword", "legacy_keywords", "moved",
           "old_robot_call", "regrouped", "renamed"]

REMOVED_IN = "0.3.0"  # the release every old name below is removed in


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
            warnings.warn(f"{module}.{name} is deprecated and is removed in {REMOVED_IN}; use "
                          f"{names[name]}{why}", DeprecationWarning, stacklevel=2)
            return namespace[names[name]]
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return getattr_


def moved(module: str, names: tuple[str, ...], home: str) -> Callable[[str], object]:
    """A module ``__getattr__`` (PEP 562) for objects that moved to another module.

    Parameters
    ----------
    module : the old module's name (``__name__``).
    names : the names that moved.
    home : the module they live in now (imported on first use).

    Returns
    -------
    callable
        The ``__getattr__``: an old name warns (DeprecationWarning, at the caller) and gives
        the object from its new home; any other name is an AttributeError.
    """
    def getattr_(name: str) -> object:
        if name in names:
            import importlib

            warnings.warn(f"{module}.{name} is deprecated and is removed in {REMOVED_IN}; use "
                          f"{home}.{name}", DeprecationWarning, stacklevel=2)
            return getattr(importlib.import_module(home), name)
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return getattr_


def keyword(new_value, old_value, *, old: str, new: str, where: str, default,
            stacklevel: int = 3):
    """The value of a renamed keyword argument: the new one (``default`` when neither is
    given), or, when a caller still gives the old one, that value with a DeprecationWarning
    naming the new keyword. Both given is a TypeError (the old name is not quietly preferred).

    Parameters
    ----------
    new_value : the value given under the new name (None: not given).
    old_value : the value given under the old name (None: not given).
    old, new : the two names.
    where : the function, for the warning.
    default : the new keyword's default.
    stacklevel : the warning's, from this function: 3 is the line that called the function
        calling this one (the user's call of ``where``).

    Returns
    -------
    object
        The value to use.

    Examples
    --------
    >>> keyword(None, None, old="substeps", new="rk4_steps", where="f", default=10)
    10
    >>> keyword(4, 8, old="substeps", new="rk4_steps", where="f", default=10)
    Traceback (most recent call last):
    ...
    TypeError: f() got rk4_steps=4 and its old name substeps=8: give rk4_steps only
    """
    if old_value is None:
        return default if new_value is None else new_value
    if new_value is not None:
        raise TypeError(f"{where}() got {new}={new_value!r} and its old name {old}="
                        f"{old_value!r}: give {new} only")
    warnings.warn(f"{where}({old}=...) is deprecated and is removed in {REMOVED_IN}; use "
                  f"{new}= (the same value)", DeprecationWarning, stacklevel=stacklevel)
    return old_value


def legacy_keywords(legacy: dict, renames: dict[str, str], given: dict, *,
                    where: str) -> dict:
    """The new keywords' values from old names a caller still gives (``**legacy``).

    Parameters
    ----------
    legacy : the old keywords given (a function's ``**kwargs``).
    renames : old name → new name.
    given : the new keywords' values as given (None: not given).
    where : the function, for the warning.

    Returns
    -------
    dict
        New name → value, each old one with a DeprecationWarning; an unknown keyword, or an
        old one beside its new name, is a TypeError.

    Examples
    --------
    >>> legacy_keywords({}, {"coulomb": "coulomb_friction"}, {"coulomb_friction": 0.1},
    ...                 where="f")
    {}
    """
    out = {}
    for old, value in legacy.items():
        if old not in renames:
            raise TypeError(f"{where}() got an unexpected keyword argument {old!r}")
        # the warning points at the line that called ``where`` (one frame further up)
        out[renames[old]] = keyword(given.get(renames[old]), value, old=old,
                                    new=renames[old], where=where, default=None, stacklevel=4)
    return out


def first_release_call(function: Callable) -> Callable:
    """``function`` that, called with the first release's keywords (those it does not take),
    says where each went (:func:`old_robot_call`) rather than Python's bare "unexpected
    keyword"; its own signature keeps its required arguments required.

    Examples
    --------
    >>> @first_release_call
    ... def simulate_robot(setup, axis_model, runs):
    ...     return runs
    >>> simulate_robot(1, 2, runs=3)
    3
    >>> simulate_robot(1, sample_time=1e-3)
    Traceback (most recent call last):
    ...
    TypeError: simulate_robot() got the first release's keywords sample_time: it takes ...
    """
    takes = set(inspect.signature(function).parameters)

    @functools.wraps(function)
    def call(*args, **kwargs):
        old = sorted(set(kwargs) - takes)
        if old:
            raise old_robot_call(function.__name__, dict.fromkeys(old))
        return function(*args, **kwargs)

    return call


def old_robot_call(where: str, legacy: dict) -> TypeError:
    """The error for a robot run called the first release's way (thirty keywords): which
    object each group of them now belongs to.

    Examples
    --------
    >>> str(old_robot_call("simulate_robot", {"sample_time": 1e-3})).split(":")[0]
    "simulate_robot() got the first release's keywords sample_time"
    """
    return TypeError(
        f"{where}() got the first release's keywords {', '.join(sorted(legacy)) or '(none)'}:"
        f" it takes (setup, axis_model, ...) — the robot, q0, task axis, gravity, engine, "
        "contact, noise and seed as a RobotSetup (RobotSetup.of(robot, q0=..., task_axis=...,"
        " noise_std=..., seed=...)); t_s, δ, d, the inner loop, the target, H_m, C_m, the "
        "reference, the conventions, the force filter and the measurements as an AxisModel "
        "(resolve(config).axes[0].with_(...)); for simulate_robot the runs' k_e, α, horizon, "
        "targets, noise and seed as Runs(...)")


def regrouped(new: str | None, old: tuple[str, ...], build: Callable, *, hint: str,
              merge: bool = False) -> Callable[[Callable], Callable]:
    """A decorator for keywords that became one object (a keyword object, or the context a
    call runs in): a caller still giving any of ``old`` gets a DeprecationWarning naming
    ``hint``, and the call goes on as the new one would.

    Parameters
    ----------
    new : the argument the old keywords became, or None (they became a context).
    old : the old keywords.
    build : with ``new``, ``build(value, **old_given)`` is the new argument's value from its
        value as given (None: not given) and the old keywords given; with None,
        ``build(**old_given)`` is a context manager the call runs in.
    hint : what to give instead, said in the warning.
    merge : the old keywords refine the argument as given (a robot and its pose): else the
        argument given beside its old keywords is a TypeError.

    Returns
    -------
    callable
        The decorator: the function keeps its own signature (``inspect.signature``), and an
        old keyword beside the argument it became is a TypeError.

    Examples
    --------
    >>> @regrouped("span", ("lo", "hi"), lambda span, lo=0, hi=1: (lo, hi), hint="span=(lo, hi)")
    ... def width(*, span=(0, 1)):
    ...     return span[1] - span[0]
    >>> width(span=(2, 5))
    3
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as seen:
    ...     warnings.simplefilter("always")
    ...     width(lo=1, hi=4), str(seen[0].message).startswith("width(lo=, hi=) is deprecated")
    (3, True)
    """
    def decorate(function: Callable) -> Callable:
        signature = inspect.signature(function)

        @functools.wraps(function)
        def call(*args, **kwargs):
            given = {k: kwargs.pop(k) for k in old if k in kwargs}
            if not given:
                return function(*args, **kwargs)
            where = function.__name__
            bound = signature.bind_partial(*args, **kwargs) if new is not None else None
            if bound is not None and bound.arguments.get(new) is not None and not merge:
                raise TypeError(f"{where}() got {new}= and its old keywords "
                                f"{', '.join(given)}: give {new} only")
            warnings.warn(f"{where}({', '.join(f'{k}=' for k in given)}) is deprecated and "
                          f"is removed in {REMOVED_IN}; give {hint}", DeprecationWarning,
                          stacklevel=2)
            if bound is None:
                with build(**given):
                    return function(*args, **kwargs)
            bound.arguments[new] = build(bound.arguments.get(new), **given)
            return function(*bound.args, **bound.kwargs)

        return call

    return decorate
