"""Exceptions raised by hiac_design.

Every exception subclasses a built-in (so ``except ValueError`` keeps working in user code)
and :class:`HiacError` (so the command line can tell our errors from bugs). Each message names
the offending parameter by its configuration key and says how to fix it.
"""

from __future__ import annotations

__all__ = ["ClusterLostError", "OutputError"]


class HiacError(Exception):
    """Base of every error hiac_design raises on purpose.

    Parameters
    ----------
    message : str
        What is wrong and how to fix it.
    parameter : str, optional
        The parameter's name, as a dotted configuration key where one exists
        (``"adaptation.R"``).
    """

    def __init__(self, message: str, *, parameter: str | None = None) -> None:
        self.parameter = parameter
        self.message = message  # without the parameter's prefix
        if parameter is not None and not message.startswith(parameter):
            message = f"{parameter}: {message}"
        super().__init__(message)

    def renamed(self, parameter: str, *, prefix: str = "") -> HiacError:
        """The same error blamed on another name (a flag for an argument it filled), its
        message preceded by ``prefix``."""
        return type(self)(prefix + self.message, parameter=parameter)


class ParameterError(HiacError, ValueError):
    """A parameter has an invalid value (not finite, not definite, out of range, ...)."""


class ShapeError(ParameterError):
    """A matrix has the wrong shape, or two parameters disagree on the dimension."""


class ConfigError(ParameterError):
    """A TOML configuration is malformed: unknown key or section, wrong type."""


class NotApplicableError(HiacError, ValueError):
    """A formula does not apply to the given values (e.g. (61) with k_d* <= 0)."""


class NotStabilizingError(HiacError, ValueError):
    """A gain that must stabilise the system does not (e.g. the initial gain K0)."""


class RankConditionError(HiacError, ValueError):
    """The data of Algorithm 1 misses the rank condition (14): not enough excitation."""


class SolverError(HiacError, ArithmeticError):
    """A numerical solver failed or returned a solution that does not verify."""


class ConvergenceError(SolverError):
    """An iteration did not converge within its budget."""


class ClusterLostError(HiacError, ConnectionError):
    """The Dask scheduler (or every worker) was lost mid-run: the result does not exist, and
    nothing was written."""


class OutputError(HiacError, OSError):
    """An output could not be written (a full disk, a folder gone read-only); the previous
    output, if any, is intact."""
