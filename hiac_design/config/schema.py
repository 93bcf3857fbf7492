"""The TOML schema: what a configuration section is, and how one is written back.

A section of the configuration is either one of the method's parameter objects
(:mod:`hiac_design.params`, which know nothing of TOML: their errors name their own
arguments) or a settings object of this package (``[switching]``, ``[implementation]``,
``[signoff]``, ``[robot]``, …), whose errors name their dotted key themselves.
:func:`build` makes either from a TOML table and blames every error on the dotted key the
user has to fix; :func:`to_dict` writes either back as plain TOML values.
"""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any, ClassVar

import numpy as np

from ..exceptions import HiacError
from ..params import Adaptation, Exploration

__all__ = ["Section", "build", "to_dict"]


class Section:
    """Mixin of the configuration's own sections: the dotted key of a field."""

    section: ClassVar[str] = ""

    def key(self, name: str) -> str:
        return f"{self.section}.{name}" if self.section else name

    def to_dict(self) -> dict[str, object]:
        """The section as plain Python values (matrices as nested lists), TOML-ready; a
        section written in a shape of its own ([duty_map], [signoff]) overrides this."""
        return _fields(self)


def _value(v: Any) -> Any:
    if is_dataclass(v):
        return to_dict(v)
    if isinstance(v, np.ndarray):
        # A 1 x 1 matrix is written as the scalar it came from (1-DOF).
        return float(v[0, 0]) if v.shape == (1, 1) else v.tolist()
    return v


def _fields(obj: Any) -> dict[str, object]:
    return {f.name: _value(v) for f in fields(obj) if (v := getattr(obj, f.name)) is not None}


def to_dict(obj: Any) -> dict[str, object]:
    """A section (a parameter object or a settings object) as TOML-ready plain values.

    Fields that are ``None`` are left out. Two parameter objects are written as they are
    read: an exploration signal of one channel as 1-D lists, and a Y0 that is a multiple of
    the identity as that multiple.
    """
    if isinstance(obj, Section):
        return obj.to_dict()
    if isinstance(obj, Exploration) and obj.amplitudes.shape[0] == 1:
        return {"amplitudes": obj.amplitudes[0].tolist(),
                "frequencies": obj.frequencies[0].tolist()}
    out = _fields(obj)
    if isinstance(obj, Adaptation):
        Y0 = np.asarray(obj.Y0)
        if np.allclose(Y0, Y0[0, 0] * np.eye(Y0.shape[0])):
            out["Y0"] = float(Y0[0, 0])
    return out


def build(cls: type, data: dict[str, Any], *, key: str) -> Any:
    """``cls(**data)`` for the TOML table ``[key]``, every error naming its dotted key.

    A parameter object's error names its constructor's argument (``inertia``); here it is
    blamed on ``key.inertia``. A settings object already names its dotted keys.
    """
    try:
        return cls(**data)
    except HiacError as exc:
        if issubclass(cls, Section):
            raise
        raise exc.renamed(f"{key}.{exc.parameter}" if exc.parameter else key) from None
