"""The ``[signoff]`` section: the stiffness range and the uncertainty box a sign-off covers.

A settings object of the configuration (frozen, validated on construction, errors naming
the dotted key). The box's quantities are written flat in ``[signoff]``
(``robot_inertia = [0.9, 1.1]``) and held as one
:class:`~hiac_design.params.UncertaintyBox` (:attr:`Signoff.uncertainty`), whose fields are
the one list :data:`~hiac_design.params.BOX_FIELDS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from .._validate import as_scalar, as_vector
from ..exceptions import ParameterError
from ..params import BOX_FIELDS, DISCRETE_BOX, UncertaintyBox
from .schema import Section

__all__ = []

# [signoff] box: what the keys given narrow ("given", the key left out, is "default": the
# default box, each key replacing its own quantity; "robot": that box with m, m̂/m, b and f
# over the robot's poses; "none": the keys alone, and without keys the nominal model)
BOX_SOURCES = ("given", "default", "robot", "none")


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)  # a frozen dataclass normalising its own fields


@dataclass(frozen=True, eq=False)
class Signoff(Section):
    """What the gains must be certified for: the environment stiffness range [k_min, k_max]
    and, optionally, an uncertainty box of the implementation model.

    Parameters
    ----------
    environment_stiffness : [k_min, k_max] (N/m).
    uncertainty : the box of the keys given (each [min, max]; the force-sampling
        conventions as a list); a quantity left out is not uncertain.
    box_source : what the keys given narrow: "given" (the key left out) or "default" (the
        default box), "robot" (the default box with the robot's poses) or "none" (nothing:
        the keys are the box); the TOML key is box.
    min_decay_rate : the slowest decay −ln ρ/δ accepted (s⁻¹), or None.
    passivity : also ask the port to be passive (stable with every passive environment).
    """

    section: ClassVar[str] = "signoff"
    environment_stiffness: tuple[float, float] = (20.0, 1000.0)
    uncertainty: UncertaintyBox = field(default_factory=UncertaintyBox)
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
        if not isinstance(self.uncertainty, UncertaintyBox):
            raise ParameterError("must be an UncertaintyBox", parameter=self.key("uncertainty"))
        # a configured range is a physical one: the lowest value each quantity may take
        for name, r in self.uncertainty.ranges.items():
            low = BOX_FIELDS[name][2]
            if name in DISCRETE_BOX:  # named cases, not a range
                continue
            if low is None and r[0] <= 0:
                raise ParameterError("must be > 0 (an interval [min, max])",
                                     parameter=self.key(name))
            if low is not None and r[0] < low:
                raise ParameterError(f"must be >= {low:g} (an interval [min, max])",
                                     parameter=self.key(name))

    @property
    def box(self) -> dict[str, tuple]:
        """The uncertainty box: the quantities that were given."""
        return self.uncertainty.ranges

    def to_dict(self) -> dict[str, object]:
        return {"environment_stiffness": list(self.environment_stiffness),
                **({"box": self.box_source} if self.box_source != "given" else {}),
                **({"min_decay_rate": self.min_decay_rate}
                   if self.min_decay_rate is not None else {}),
                **({"passivity": True} if self.passivity else {}),
                **{k: list(v) for k, v in self.box.items()}}
