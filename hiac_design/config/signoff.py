"""The ``[signoff]`` section: the stiffness range and the uncertainty box a sign-off covers.

A settings object of the configuration (frozen, validated on construction, errors naming
the dotted key).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import as_scalar, as_vector
from ..exceptions import ParameterError
from ..params import CONVENTIONS
from .schema import Section

_SAMPLING = CONVENTIONS["force_sampling"]


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)  # a frozen dataclass normalising its own fields


__all__ = ["BOX_SOURCES", "Signoff"]

# [signoff] box keys -> (low bound: None means > 0, -inf any; whole numbers?)
_BOX_RANGES = {"force_delay_samples": (0.0, True), "inertia_estimate_ratio": (None, False),
               "robot_inertia": (None, False), "viscous_friction": (0.0, False),
               "environment_inertia": (0.0, False), "environment_damping": (0.0, False),
               "disturbance_force": (-np.inf, False)}
# [signoff] box: where the box comes from besides the keys given ("given": the keys given,
# and the default box when none is)
BOX_SOURCES = ("given", "default", "robot", "none")


@dataclass(frozen=True, eq=False)
class Signoff(Section):
    """What the gains must be certified for: the environment stiffness range [k_min, k_max]
    and, optionally, an uncertainty box of the implementation model (each [min, max]; the
    force-sampling conventions as a list). ``None``: that quantity is not uncertain.

    Parameters
    ----------
    environment_stiffness : [k_min, k_max] (N/m).
    force_delay_samples : [min, max] of the delay in samples.
    inertia_estimate_ratio : [min, max] of m̂/m.
    robot_inertia : [min, max] of m (kg).
    viscous_friction : [min, max] of b (N s/m).
    environment_inertia : [min, max] of H_m (kg).
    environment_damping : [min, max] of C_m (N s/m).
    force_sampling : the force-sampling conventions to cover.
    disturbance_force : [min, max] of an uncompensated force (N).
    box_source : where the box comes from besides the keys given: "given", "default", "robot" or
        "none" (the TOML key is box).
    min_decay_rate : the slowest decay −ln ρ/δ accepted (s⁻¹), or None.
    passivity : also ask the port to be passive (stable with every passive environment).
    """

    section: ClassVar[str] = "signoff"
    environment_stiffness: tuple[float, float] = (20.0, 1000.0)
    force_delay_samples: tuple[int, int] | None = None
    inertia_estimate_ratio: tuple[float, float] | None = None
    robot_inertia: tuple[float, float] | None = None
    viscous_friction: tuple[float, float] | None = None
    environment_inertia: tuple[float, float] | None = None
    environment_damping: tuple[float, float] | None = None
    force_sampling: tuple[str, ...] | None = None
    disturbance_force: tuple[float, float] | None = None
    box_source: str = "given"
    min_decay_rate: float | None = None  # s⁻¹: the slowest decay −ln ρ/δ the user accepts
    passivity: bool = False  # also ask the port to be passive (stable with every passive env.)

    def __post_init__(self) -> None:
        if not isinstance(self.passivity, bool):
            raise ParameterError(f"must be true or false, got {self.passivity!r}",
                                 parameter=self.key("passivity"))
        if self.min_decay_rate is not None:
            _set(self, "min_decay_rate", as_scalar(self.min_decay_rate,
                                                   name=self.key("min_decay_rate"), low=0.0))
        if self.box_source not in BOX_SOURCES:
            raise ParameterError(f"must be one of {', '.join(BOX_SOURCES[1:])}, got "
                                 f"{self.box_source!r}", parameter=self.key("box"))
        k = self.key("environment_stiffness")
        v = as_vector(self.environment_stiffness, name=k, size=2)
        lo = as_scalar(float(v[0]), name=k, low=0.0)
        hi = as_scalar(float(v[1]), name=k, low=lo)
        _set(self, "environment_stiffness", (lo, hi))
        for name, (low, whole) in _BOX_RANGES.items():
            value = getattr(self, name)
            if value is None:
                continue
            key = self.key(name)
            r = as_vector(value, name=key, size=2)
            a = as_scalar(float(r[0]), name=key, low=None if low is None or np.isinf(low)
                          else low, low_open=low is None)
            b = as_scalar(float(r[1]), name=key, low=a)
            if low is None and a <= 0:
                raise ParameterError("must be > 0 (an interval [min, max])", parameter=key)
            if whole:
                if a != int(a) or b != int(b):
                    raise ParameterError("must be whole numbers of samples [min, max]",
                                         parameter=key)
                a, b = int(a), int(b)
            _set(self, name, (a, b))
        if self.force_sampling is not None:
            key = self.key("force_sampling")
            fs = self.force_sampling
            if isinstance(fs, str) or not len(fs) or any(f not in _SAMPLING for f in fs):
                raise ParameterError(f"must be a non-empty list of {', '.join(_SAMPLING)}",
                                     parameter=key)
            _set(self, "force_sampling", tuple(dict.fromkeys(fs)))

    @property
    def box(self) -> dict[str, tuple]:
        """The uncertainty box: the quantities that were given."""
        return {n: getattr(self, n) for n in (*_BOX_RANGES, "force_sampling")
                if getattr(self, n) is not None}

    def to_dict(self) -> dict[str, object]:
        return {"environment_stiffness": list(self.environment_stiffness),
                **({"box": self.box_source} if self.box_source != "given" else {}),
                **({"min_decay_rate": self.min_decay_rate}
                   if self.min_decay_rate is not None else {}),
                **({"passivity": True} if self.passivity else {}),
                **{k: list(v) for k, v in self.box.items()}}
