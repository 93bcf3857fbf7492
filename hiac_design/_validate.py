"""Validation at the boundary: one matrix validator every parameter object calls with `name=`.

One matrix validator, in the manner of python-control's
``mateqn._check_shape``, that every parameter object and public function calls with ``name=``.

A scalar is accepted where a matrix is expected and means the 1-DOF (1 x 1) case.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Integral, Real
from typing import Literal

import numpy as np

from .exceptions import ParameterError, ShapeError

__all__ = ["MEMORY_LIMIT", "TIME_LIMIT", "as_count", "as_matrix", "as_scalar", "as_vector",
           "check_memory", "check_work", "freeze", "samples_per"]

# Memory one computation may ask for (bytes); above it the work is refused up front, with the
# estimate, instead of failing inside numpy after minutes.
MEMORY_LIMIT = 4 * 2**30


# Seconds one computation may be estimated to take; above it the work is refused up front
# (a run of hours is a typo in a grid size far more often than an intent).
TIME_LIMIT = 3600.0


def check_work(*, nbytes: float = 0.0, seconds: float = 0.0, what: str,
               parameter: str) -> None:
    """The one estimator every engine calls before it allocates: refuse work above
    :data:`MEMORY_LIMIT` bytes or :data:`TIME_LIMIT` seconds, naming the key that drives it."""
    check_memory(nbytes, what=what, parameter=parameter)
    if seconds > TIME_LIMIT:
        raise ParameterError(
            f"makes {what} take about {seconds / 3600:.3g} h (limit {TIME_LIMIT / 3600:g} h); "
            "reduce it", parameter=parameter)


def check_memory(nbytes: float, *, what: str, parameter: str) -> None:
    """Refuse work that would need more than :data:`MEMORY_LIMIT` bytes."""
    if nbytes > MEMORY_LIMIT:
        raise ParameterError(
            f"makes {what} need about {nbytes / 2**30:.3g} GiB (limit "
            f"{MEMORY_LIMIT / 2**30:.0f} GiB); reduce it", parameter=parameter)

Definiteness = Literal["pd", "psd", None]

# Relative tolerance for symmetry and for semidefiniteness: a matrix typed in a TOML file
# is symmetric to the last digit, so a few ulps of the largest entry is enough slack.
_SYM_RTOL = 1e-12


def freeze(a: np.ndarray) -> np.ndarray:
    """Return ``a`` made read-only, so frozen dataclasses are immutable all the way down."""
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _has_text(value: object) -> bool:
    if isinstance(value, str | bytes):
        return True
    if isinstance(value, list | tuple):
        return any(_has_text(v) for v in value)
    return isinstance(value, np.ndarray) and value.dtype.kind in "USO" and any(
        isinstance(v, str | bytes) for v in value.ravel())


def _to_array(value: object, name: str) -> np.ndarray:
    if isinstance(value, bool) or (
        isinstance(value, np.ndarray) and value.dtype == bool
    ):
        raise ParameterError("expected a number or a matrix of numbers, got a boolean",
                             parameter=name)
    if _has_text(value):  # TOML "150" is a string: a number typed as text is a mistake
        raise ParameterError(f"expected a number, got the text {value!r}; write it without "
                             "quotes", parameter=name)
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"expected a number or a nested list of numbers, got {value!r}", parameter=name
        ) from exc
    return a


def as_matrix(
    value: object,
    *,
    name: str,
    shape: tuple[int | None, int | None] | None = None,
    square: bool = False,
    symmetric: bool = False,
    definite: Definiteness = None,
    invertible: bool = False,
) -> np.ndarray:
    """Validate ``value`` as a finite 2-D float matrix and return a read-only copy.

    Parameters
    ----------
    value : scalar or array_like
        A scalar is the 1 x 1 matrix (1-DOF).
    name : str
        Configuration key of the parameter, used in every message.
    shape : tuple, optional
        Required shape; ``None`` in a position accepts any size there.
    square, symmetric : bool
        Structural requirements.
    definite : {"pd", "psd", None}
        Positive definite or semidefinite (implies ``symmetric``).
    invertible : bool
        Require a condition number below 1/eps.

    Raises
    ------
    ShapeError
        Wrong number of dimensions or wrong shape.
    ParameterError
        Non-finite entries, asymmetry or failed definiteness.
    """
    a = _to_array(value, name)
    if a.ndim == 0:
        a = a.reshape(1, 1)
    elif a.ndim == 1 and shape is not None and shape[0] == 1:
        a = a.reshape(1, -1)
    elif a.ndim == 1 and shape is not None and shape[1] == 1:
        a = a.reshape(-1, 1)
    if a.ndim != 2:
        raise ShapeError(
            f"expected a scalar or a matrix (nested list of rows), got an array with "
            f"{a.ndim} dimension(s) and shape {a.shape}", parameter=name)
    if a.size == 0:
        raise ShapeError("is empty; give at least one entry", parameter=name)
    if shape is not None:
        for axis, want in enumerate(shape):
            if want is not None and a.shape[axis] != want:
                raise ShapeError(
                    f"has shape {a.shape[0]}x{a.shape[1]} but must be "
                    f"{_fmt_shape(shape)} to match the other parameters", parameter=name)
    if not np.all(np.isfinite(a)):
        raise ParameterError("contains a non-finite entry (nan or inf); give finite numbers",
                             parameter=name)
    if (square or symmetric or definite or invertible) and a.shape[0] != a.shape[1]:
        raise ShapeError(f"must be square, got {a.shape[0]}x{a.shape[1]}", parameter=name)
    scale = max(float(np.max(np.abs(a))), np.finfo(float).tiny)
    if symmetric or definite:
        if np.max(np.abs(a - a.T)) > _SYM_RTOL * scale * a.shape[0]:
            raise ParameterError("must be symmetric; make it equal to its transpose",
                                 parameter=name)
        a = 0.5 * (a + a.T)
    if definite:
        eig = np.linalg.eigvalsh(a)
        tol = _SYM_RTOL * scale * a.shape[0]
        if definite == "pd" and eig.min() <= tol:
            raise ParameterError(
                f"must be positive definite, but its smallest eigenvalue is {eig.min():.6g}; "
                "make every eigenvalue strictly positive", parameter=name)
        if definite == "psd" and eig.min() < -tol:
            raise ParameterError(
                f"must be positive semidefinite, but its smallest eigenvalue is "
                f"{eig.min():.6g}; make every eigenvalue >= 0", parameter=name)
    if invertible and np.linalg.cond(a) > 1.0 / np.finfo(float).eps:
        raise ParameterError("is singular (or numerically so); give an invertible matrix",
                             parameter=name)
    return freeze(a)


def _fmt_shape(shape: Sequence[int | None]) -> str:
    return "x".join("?" if s is None else str(s) for s in shape)


def as_vector(value: object, *, name: str, size: int | None = None) -> np.ndarray:
    """Validate a finite 1-D vector (a scalar is a vector of length 1)."""
    a = _to_array(value, name)
    a = a.reshape(-1) if a.ndim <= 1 or (a.ndim == 2 and 1 in a.shape) else a
    if a.ndim != 1:
        raise ShapeError(f"expected a vector, got shape {a.shape}", parameter=name)
    if size is not None and a.size != size:
        raise ShapeError(f"has {a.size} entries but must have {size}", parameter=name)
    if not np.all(np.isfinite(a)):
        raise ParameterError("contains a non-finite entry (nan or inf); give finite numbers",
                             parameter=name)
    return freeze(a)


def as_scalar(
    value: object,
    *,
    name: str,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Validate a finite real number in [low, high] (open ends where asked)."""
    if isinstance(value, bool) or not isinstance(value, Real | np.floating | np.integer):
        raise ParameterError(f"expected a real number, got {value!r}", parameter=name)
    x = float(value)
    if not math.isfinite(x):
        raise ParameterError(f"must be finite, got {x}", parameter=name)
    if low is not None and (x < low or (low_open and x == low)):
        rel = ">" if low_open else ">="
        raise ParameterError(f"must be {rel} {low:g}, got {x:g}", parameter=name)
    if high is not None and (x > high or (high_open and x == high)):
        rel = "<" if high_open else "<="
        raise ParameterError(f"must be {rel} {high:g}, got {x:g}", parameter=name)
    return x


def as_count(value: object, *, name: str, low: int = 0) -> int:
    """Validate an integer >= low (an integral float such as 6.0 is accepted)."""
    if isinstance(value, bool):
        raise ParameterError(f"expected an integer, got {value!r}", parameter=name)
    integral = isinstance(value, Integral | np.integer) or (
        isinstance(value, Real) and math.isfinite(value) and float(value).is_integer())
    if integral:
        k = int(value)
    else:
        raise ParameterError(f"expected an integer, got {value!r}", parameter=name)
    if k < low:
        raise ParameterError(f"must be an integer >= {low}, got {k}", parameter=name)
    return k


def as_choice(value: object, allowed: tuple, *, name: str) -> object:
    """Validate one of a vocabulary (strings), or true/false for ``allowed = (True, False)``."""
    if allowed == (True, False):
        if not isinstance(value, bool):
            raise ParameterError(f"must be true or false, got {value!r}", parameter=name)
    elif not isinstance(value, str) or value not in allowed:
        raise ParameterError(f"must be one of {', '.join(allowed)}, got {value!r}",
                             parameter=name)
    return value


# Relative tolerance for "a duration is a multiple of the sample time": the ratio of two
# decimal literals such as 0.02 / 1e-3 is an integer only to a few ulps.
_MULTIPLE_RTOL = 1e-9


def samples_per(duration: float, sample_time: float, *, name: str) -> int:
    """Return duration / sample_time as a whole number of samples, or raise naming ``name``."""
    try:
        d = float(duration)
    except (TypeError, ValueError):
        d = float("nan")
    if isinstance(duration, bool) or not (np.isfinite(d) and d > 0):
        raise ParameterError(f"must be a positive, finite number of seconds, got {duration!r}",
                             parameter=name)
    ratio = d / sample_time
    k = round(ratio)
    if k < 1 or abs(ratio - k) > _MULTIPLE_RTOL * max(1.0, ratio):
        raise ParameterError(
            f"= {duration:g} s must be a whole multiple of implementation.sample_time = "
            f"{sample_time:g} s (it is {ratio:.6g} samples); choose a multiple",
            parameter=name)
    return int(k)
