"""Stability sweeps, shared by the nominal and the implementation model.

A sweep evaluates the spectral radius ρ on the Cartesian product of named 1-D grids. This
module holds what both models' sweeps share: the names, units and labels of the sweepable
quantities (one name per quantity across the code, the JSON and the figures), the validation
of grid values, the environment-stiffness grid every engine uses, and the one result type,
:class:`SweepResult` (a labelled :class:`xarray.Dataset` that saves to netCDF and plots
itself).

Names: ``alpha`` (duty cycle α), ``delta`` (switching period δ), ``Lp``, ``Lv`` (inner loop),
``Cd``, ``Kd``, ``Hd`` (target), ``Hm``, ``Cm``, ``Gm`` (environment; ``Gm`` is the environment
stiffness, k_e in (61)), ``d`` (force delay in samples), ``mhat_ratio`` (m̂/m).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._deprecation import renamed
from .._units import GAIN_UNITS
from .._validate import as_vector
from ..exceptions import ParameterError
from .switched import Verdict, classify

if TYPE_CHECKING:  # xarray is imported where a result is built (start-up)
    import xarray as xr

__all__ = ["LABELS", "UNITS", "grid_values", "sweep_dataset"]

_U = GAIN_UNITS  # the per-axis model's names for the signed quantities' units
UNITS = {"alpha": _U["duty_cycle"], "delta": _U["period"], "Lp": _U["Lp"], "Lv": _U["Lv"],
         "Cd": _U["damping"], "Kd": _U["stiffness"], "Hd": _U["inertia"],
         "Hm": _U["inertia"], "Cm": _U["damping"], "Gm": _U["stiffness"],
         "Kd_ref": _U["reference_stiffness"], "d": "samples", "mhat_ratio": "1"}
LABELS = {"alpha": "duty cycle α", "delta": "switching period δ", "Lp": "inner-loop L_p",
          "Lv": "inner-loop L_v", "Cd": "target damping C_d", "Kd": "target stiffness K_d",
          "Hd": "target inertia H_d", "Hm": "environment inertia H_m",
          "Cm": "environment damping C_m", "Gm": "environment stiffness G_m",
          "d": "force delay d", "mhat_ratio": "inertia estimate m̂/m"}
# Grid values each quantity may take (validated before any work).
_POSITIVE = ("delta", "Lp", "Lv", "Hd", "mhat_ratio")
_NONNEGATIVE = ("Hm", "Gm", "d")


def grid_values(name: str, value: Any) -> np.ndarray:
    """Validate the grid of one swept quantity and return it as a 1-D float array."""
    v = as_vector(value, name=name)
    if name == "alpha" and (v.min() < 0 or v.max() > 1):
        raise ParameterError("values must lie in [0, 1]", parameter="alpha")
    if name in _POSITIVE and v.min() <= 0:
        raise ParameterError("values must be > 0", parameter=name)
    if name in _NONNEGATIVE and v.min() < 0:
        raise ParameterError("values must be >= 0", parameter=name)
    if name == "d" and np.any(v % 1):
        raise ParameterError("values must be integers >= 0", parameter="d")
    return v


def stiffness_grid(low: float, high: float, points: int) -> np.ndarray:
    """The environment-stiffness grid of a range: geometric (linear if it starts at 0).

    Every engine that grids a stiffness range (sign-off, certificates, tuning) uses this one.

    Parameters
    ----------
    low, high : the range (N/m), 0 <= low <= high.
    points : the number of points.

    Returns
    -------
    numpy.ndarray
        The grid, from low to high.

    Examples
    --------
    >>> from hiac_design import stiffness_grid
    >>> stiffness_grid(10.0, 1000.0, 3)
    array([  10.,  100., 1000.])
    """
    lo, hi = float(low), float(high)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
        raise ParameterError("needs 0 <= LOW <= HIGH, finite", parameter="environment_stiffness")
    if hi == lo:
        return np.array([lo])
    return np.geomspace(lo, hi, points) if lo > 0 else np.linspace(lo, hi, points)


def sweep_dataset(dims: tuple[str, ...], coords, rho: np.ndarray, *, tol: float,
                  long_name: str, attrs: dict) -> xr.Dataset:
    """The labelled result of a sweep: ρ, the margin 1 − ρ, the verdict and ``stable``."""
    import xarray as xr

    verdict = np.asarray(classify(rho, tol=tol), dtype=np.int8)
    return xr.Dataset(
        {"spectral_radius": (dims, rho, {"long_name": long_name}),
         "margin": (dims, 1.0 - rho, {"long_name": "stability margin 1 − ρ"}),
         "verdict": (dims, verdict, {"flag_values": [-1, 0, 1],
                                     "flag_meanings": "unstable marginal stable"}),
         "stable": (dims, verdict == Verdict.STABLE)},
        coords={k: (k, np.asarray(c, dtype=float), {"units": UNITS.get(k, ""),
                                                    "long_name": LABELS.get(k, k)})
                for k, c in zip(dims, coords, strict=True)},
        attrs={"tol": tol, **attrs})


@dataclass(frozen=True, eq=False)
class SweepResult:
    """A stability sweep: ``dataset`` has ``spectral_radius``, ``margin``, ``verdict``
    (int8: 1 stable, 0 marginal, −1 unstable) and ``stable`` over the swept dimensions.

    Attributes
    ----------
    dataset : the labelled result (xarray): spectral_radius, margin, verdict, stable over the swept
        dimensions.
    """

    dataset: xr.Dataset

    @property
    def spectral_radius(self) -> xr.DataArray:
        return self.dataset["spectral_radius"]

    @property
    def stable(self) -> xr.DataArray:
        return self.dataset["stable"]

    @property
    def verdict(self) -> xr.DataArray:
        return self.dataset["verdict"]

    @property
    def margin(self) -> xr.DataArray:
        return self.dataset["margin"]

    def to_netcdf(self, path: str | Path) -> None:
        self.dataset.to_netcdf(path, engine="netcdf4")

    @classmethod
    def from_netcdf(cls, path: str | Path) -> SweepResult:
        import xarray as xr

        with xr.open_dataset(path, engine="netcdf4") as ds:
            return cls(ds.load())

    def plot(self, *, x: str | None = None, y: str | None = None, ax=None,
             mark: tuple[float, float] | None = None, mark_label: str = "chosen"):
        """ρ over two swept dimensions, on a diverging colour scale centred on ρ = 1 (blue
        stable, red unstable, white the boundary), with the contour ρ = 1 where there is one.

        ``mark`` = (x, y) marks a point (the chosen design). Other swept dimensions must have
        length 1. Returns the matplotlib Axes.
        """
        import matplotlib.pyplot as plt
        from matplotlib.colors import TwoSlopeNorm

        rho = self.spectral_radius.squeeze()
        dims = list(rho.dims)
        if len(dims) != 2:
            raise ParameterError(f"plot needs exactly two swept dimensions of length > 1, got "
                                 f"{dims}; select the others first", parameter="dims")
        y = y or dims[0]
        x = x or (dims[1] if dims[1] != y else dims[0])
        rho = rho.transpose(y, x)
        if ax is None:
            _, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
        X, Y, R = rho[x].values, rho[y].values, rho.values
        lo, hi = float(np.nanmin(R)), float(np.nanmax(R))
        # centred on 1 so that the margin is the colour's depth; log-compressed above 1, where
        # unstable loops can reach ρ ~ 10³⁰
        shown = np.where(R > 1, 1 + np.log10(np.maximum(R, 1)), R)
        norm = TwoSlopeNorm(vcenter=1.0, vmin=min(lo, 1 - 1e-3),
                            vmax=max(float(np.nanmax(shown)), 1 + 1e-3))
        mesh = ax.pcolormesh(X, Y, shown, shading="auto", cmap="RdBu_r", norm=norm)
        cb = ax.figure.colorbar(mesh, ax=ax)
        cb.set_label("spectral radius ρ (above 1: 1 + log10 ρ)")
        if lo < 1 < hi:
            ax.contour(X, Y, R, levels=[1.0], colors="k", linewidths=1.5)
        marg = self.verdict.squeeze().transpose(y, x).values == Verdict.MARGINAL
        if marg.any():
            yy, xx = np.nonzero(marg)
            ax.scatter(X[xx], Y[yy], s=4, c="orange", label="marginal")
        if mark is not None:
            ax.plot([mark[0]], [mark[1]], marker="*", color="gold", mec="k", ms=14, ls="",
                    label=mark_label)
        if marg.any() or mark is not None:
            ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel(f"{LABELS.get(x, x)} [{UNITS.get(x, '')}]")
        ax.set_ylabel(f"{LABELS.get(y, y)} [{UNITS.get(y, '')}]")
        fixed = {k: v for k, v in self.dataset.attrs.items() if k.startswith("fixed_")}
        title = (self.dataset.attrs.get("model", "") + " model; max ρ = " + f"{hi:.4g}"
                 + ("; black: ρ = 1" if lo < 1 < hi else
                    ("; stable everywhere" if hi < 1 else "; unstable everywhere")))
        if fixed:
            title += "\n" + ", ".join(f"{k[6:]}={v:.4g}" for k, v in fixed.items()
                                      if isinstance(v, int | float))
        ax.set_title(title, fontsize=9)
        return ax


# the first release's name, kept for a release
__getattr__ = renamed(__name__, {"RegionResult": "SweepResult"}, globals())
