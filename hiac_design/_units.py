"""The unit of every signed quantity, stated once.

The report and the sign-off's tables print them as people read them (``N·s/m``, ``s⁻²``);
a parameter file carries their ASCII form (:func:`ascii_unit`: ``N*s/m``, ``1/s^2``), which
every YAML reader and terminal shows the same. The sweeps label their axes from the same
table (their names are the per-axis model's: C_d is a damping, G_m a stiffness).
"""

from __future__ import annotations

__all__ = ["GAIN_UNITS", "ascii_unit"]

# the unit of every signed gain (1-DOF; n-DOF matrices carry the same units entry-wise)
GAIN_UNITS = {"inertia": "kg", "damping": "N·s/m", "stiffness": "N/m",
              "reference_stiffness": "N/m", "Lp": "s⁻²", "Lv": "s⁻¹", "duty_cycle": "1",
              "period": "s", "sample_time": "s"}

_ASCII = {"s⁻²": "1/s^2", "s⁻¹": "1/s"}


def ascii_unit(unit: str) -> str:
    """The ASCII form of a unit of :data:`GAIN_UNITS` (``N·s/m`` → ``N*s/m``)."""
    return _ASCII.get(unit, unit.replace("·", "*"))
