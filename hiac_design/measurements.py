"""What the controller reads: the measurement models, their keys and their one set of rules.

The velocity as the sample ẋ_k (an idealisation), the backward difference of positions
(x_k − x_k−1)/h, or that difference through a first-order low-pass; the force as the sample
F_e(t_k) (an idealisation) or through the sensor's own anti-aliasing filter before the
sampler (docs/models.md, measurements). The same key names in ``[implementation]``,
:class:`~hiac_design.stage2.implementation.AxisModel` and the engines.
"""

from __future__ import annotations

from ._validate import as_scalar
from .exceptions import ParameterError

__all__ = ["MEASUREMENTS", "MEASUREMENT_KEYS", "check_measurements", "describe", "idealised"]

# What the controller reads (docs/models.md, measurements), the first value of each the
# default and an idealisation: "sample" reads the state at t_k as it is.
MEASUREMENTS: dict[str, tuple[str, ...]] = {
    "velocity_measurement": ("sample", "backward-difference", "filtered-difference"),
    "force_measurement": ("sample", "antialias"),
}
# The measurement model's keys: the same names in [implementation], AxisModel and the engines.
MEASUREMENT_KEYS = ("velocity_measurement", "velocity_filter_cutoff", "force_measurement",
                    "force_antialias_order", "force_antialias_cutoff", "force_antialias_damping")


def check_measurements(*, velocity_measurement: str, velocity_filter_cutoff: float | None,
                       force_measurement: str, force_antialias_order: int,
                       force_antialias_cutoff: float | None, force_antialias_damping: float,
                       plant: str, force_sampling: str,
                       names: dict[str, str] | None = None) -> None:
    """The measurement models' values and their rules, for every engine and the configuration.

    Parameters
    ----------
    velocity_measurement : ``"sample"`` (ẋ_k exact), ``"backward-difference"``
        ((x_k − x_k−1)/h) or ``"filtered-difference"`` (that difference through a first-order
        low-pass of cutoff ``velocity_filter_cutoff``).
    velocity_filter_cutoff : Hz, needed by ``"filtered-difference"`` only.
    force_measurement : ``"sample"`` (F_e at t_k exact) or ``"antialias"`` (the sensor's own
        low-pass of order ``force_antialias_order`` before the sampler).
    force_antialias_order : 1 or 2.
    force_antialias_cutoff : Hz, needed by ``"antialias"`` only.
    force_antialias_damping : ζ of the second-order sensor, > 0.
    plant : the plant convention; a measured velocity or a sensor filter needs a plant whose
        state is known only at the controller's instants (``"zoh"``; ``"semi-implicit-euler"``
        for the velocity).
    force_sampling : the force-sampling convention; a filtered force is continuous, so
        ``"after-command"`` does not apply to it.
    names : what an error calls each key (default: the key itself).

    Raises
    ------
    ParameterError
        An unknown value, a missing or non-positive cutoff or damping, or a combination that
        the conventions cannot run exactly.

    Examples
    --------
    >>> check_measurements(velocity_measurement="filtered-difference",
    ...                    velocity_filter_cutoff=None, force_measurement="sample",
    ...                    force_antialias_order=2, force_antialias_cutoff=None,
    ...                    force_antialias_damping=0.7071, plant="zoh",
    ...                    force_sampling="before-command")
    Traceback (most recent call last):
    ...
    hiac_design.exceptions.ParameterError: velocity_filter_cutoff: "filtered-difference" ...
    """
    names = names or {}

    def n(key: str) -> str:
        return names.get(key, key)

    for key, value in (("velocity_measurement", velocity_measurement),
                       ("force_measurement", force_measurement)):
        if value not in MEASUREMENTS[key]:
            raise ParameterError(f"must be one of {', '.join(MEASUREMENTS[key])}, got "
                                 f"{value!r}", parameter=n(key))
    if velocity_measurement == "filtered-difference":
        if velocity_filter_cutoff is None:
            raise ParameterError('"filtered-difference" needs the filter\'s cutoff in Hz: '
                                 "set it", parameter=n("velocity_filter_cutoff"))
        as_scalar(velocity_filter_cutoff, name=n("velocity_filter_cutoff"), low=0.0,
                  low_open=True)
    if velocity_measurement != "sample" and plant == "rk4":
        raise ParameterError('"rk4" evaluates the controller between samples, where no '
                             'position sample exists to difference: use plant = "zoh"',
                             parameter=n("velocity_measurement"))
    _check_force(force_measurement=force_measurement,
                 force_antialias_order=force_antialias_order,
                 force_antialias_cutoff=force_antialias_cutoff,
                 force_antialias_damping=force_antialias_damping, plant=plant,
                 force_sampling=force_sampling, velocity_filter_cutoff=velocity_filter_cutoff,
                 n=n)


def _check_force(*, force_measurement: str, force_antialias_order, force_antialias_cutoff,
                 force_antialias_damping, plant: str, force_sampling: str,
                 velocity_filter_cutoff, n) -> None:
    """The force sensor's half of :func:`check_measurements` (and every cutoff's sign);
    ``n`` names a key as the caller's error should."""
    # a bad value is refused even where its measurement is not selected
    if isinstance(force_antialias_order, bool) or force_antialias_order not in (1, 2):
        raise ParameterError(f"must be 1 or 2, got {force_antialias_order!r}",
                             parameter=n("force_antialias_order"))
    as_scalar(force_antialias_damping, name=n("force_antialias_damping"), low=0.0,
              low_open=True)
    for key, value in (("force_antialias_cutoff", force_antialias_cutoff),
                       ("velocity_filter_cutoff", velocity_filter_cutoff)):
        if value is not None:
            as_scalar(value, name=n(key), low=0.0, low_open=True)
    if force_measurement == "antialias":
        if force_antialias_cutoff is None:
            raise ParameterError('"antialias" needs the sensor\'s cutoff in Hz: set it',
                                 parameter=n("force_antialias_cutoff"))
        if plant != "zoh":
            raise ParameterError('"antialias" is the sensor\'s continuous dynamics, exact with '
                                 'the exact plant only: use plant = "zoh"',
                                 parameter=n("force_measurement"))
        if force_sampling != "before-command":
            raise ParameterError('does not apply to a filtered force (the filter\'s output is '
                                 'continuous, so the sample is the same before or after the '
                                 'command): use "before-command"',
                                 parameter=n("force_sampling"))


def describe(obj) -> dict[str, object]:
    """The measurement model of ``obj`` (anything with the keys as attributes): each key
    that applies (a cutoff only with its filter) and ``idealised``, the measurements read as
    exact samples, which every output names."""
    out: dict[str, object] = {"velocity_measurement": obj.velocity_measurement}
    if obj.velocity_measurement == "filtered-difference":
        out["velocity_filter_cutoff"] = float(obj.velocity_filter_cutoff)
    out["force_measurement"] = obj.force_measurement
    if obj.force_measurement == "antialias":
        out.update(force_antialias_order=int(obj.force_antialias_order),
                   force_antialias_cutoff=float(obj.force_antialias_cutoff),
                   force_antialias_damping=float(obj.force_antialias_damping))
    out["idealised"] = idealised(obj)
    return out


def idealised(obj) -> list[str]:
    """The measurements of ``obj`` read as exact samples (an idealisation)."""
    return [k for k in ("velocity_measurement", "force_measurement")
            if getattr(obj, k) == "sample"]
