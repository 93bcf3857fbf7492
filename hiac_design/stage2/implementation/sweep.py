"""Stability sweeps of the implementation model: ρ of the period map over a product of grids.

Sweepable (names of :mod:`hiac_design.stage2.sweeps`): α, δ (a multiple of t_s), L_p, L_v,
G_m (the environment stiffness), d (force delay) and m̂/m. A swept value applies to every
axis; for independent axes ρ is the worst axis'. The result is the shared
:class:`~hiac_design.stage2.sweeps.SweepResult`.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..._validate import samples_per
from ...exceptions import ParameterError
from ..sweeps import SweepResult, grid_values, sweep_dataset
from ..switched import DEFAULT_TOL
from .evaluator import spectral_radius_batch
from .model import AxisModel, snap_alpha

__all__ = ["IMPLEMENTATION_SWEEPABLE", "sweep_implementation"]

IMPLEMENTATION_SWEEPABLE = ("alpha", "delta", "Lp", "Lv", "Gm", "d", "mhat_ratio")
# Names of the first release, still accepted.
_ALIASES = {"ke": "Gm"}


def sweep_implementation(axes: AxisModel | Sequence[AxisModel], *, grids: Mapping[str, Any],
                         alpha: float | None = None, tol: float = DEFAULT_TOL) -> SweepResult:
    """ρ of the implementation model's period map on the product of ``grids``.

    Parameters
    ----------
    axes : AxisModel or sequence of AxisModel
        The axes (independent); ρ is the maximum over them.
    grids : mapping
        Name (one of :data:`IMPLEMENTATION_SWEEPABLE`) to a 1-D array of values; the order
        gives the dimensions. δ values must be multiples of t_s; α values are snapped to the
        grid j/N (``alpha_snapped`` in the attributes says so).
    alpha : float, optional
        The duty cycle when α is not swept (required then).
    tol : float
        Marginal band |ρ − 1| <= tol.
    """
    axes = [axes] if isinstance(axes, AxisModel) else list(axes)
    if not axes:
        raise ParameterError("give at least one axis", parameter="axes")
    grids = {_ALIASES.get(k, k): v for k, v in grids.items()}
    for k in grids:
        if k not in IMPLEMENTATION_SWEEPABLE:
            raise ParameterError(f"cannot be swept; sweepable: "
                                 f"{', '.join(IMPLEMENTATION_SWEEPABLE)}", parameter=k)
    if "alpha" not in grids:
        if alpha is None:
            raise ParameterError("give the duty cycle when α is not swept", parameter="alpha")
        grid_values("alpha", [alpha])
    dims = tuple(grids)
    coords = {k: grid_values(k, grids[k]) for k in dims}
    Ns = ({float(dl): samples_per(float(dl), axes[0].ts, name="delta")
           for dl in coords["delta"]} if "delta" in coords else {})
    alphas = coords.get("alpha", np.array([alpha], dtype=float))
    rho = np.max([_sweep_axis(a, dims, coords, Ns, alphas) for a in axes], axis=0)
    base = axes[0]
    attrs = {"model": "implementation", "method": "period map",
             "fixed_ts": base.ts, "fixed_d": base.d, "fixed_Gm": base.Gm,
             "fixed_Lp": base.Lp, "fixed_Lv": base.Lv, "fixed_mhat": base.mhat,
             **({"fixed_delta": base.N * base.ts} if "delta" not in dims else {}),
             **({"fixed_alpha": float(alpha)} if "alpha" not in dims else {})}
    if len(axes) > 1:
        attrs["axes"] = f"maximum over axes {list(range(len(axes)))}"
    if "alpha" in dims:
        periods = sorted(set(Ns.values())) or [base.N]
        if any(abs(snap_alpha(a, N)[0] - a) > 1e-12 for a in alphas for N in periods):
            attrs["alpha_snapped"] = "alpha values were snapped to the grid j/N"
    ds = sweep_dataset(dims, [coords[k] for k in dims], rho, tol=tol,
                       long_name="spectral radius of the N-step period map "
                                 "(implementation model)", attrs=attrs)
    return SweepResult(ds)


def _sweep_axis(base: AxisModel, dims, coords, Ns, alphas) -> np.ndarray:
    """ρ of one axis over the grid: δ and d change the loop's size, so they are the outer
    loops; the other quantities are batched, every α at once."""
    shape = tuple(len(coords[k]) for k in dims)
    rho = np.empty(shape)
    outer = [k for k in dims if k in ("delta", "d")]
    inner = [k for k in dims if k not in ("delta", "d", "alpha")]
    for okey in itertools.product(*[range(len(coords[k])) for k in outer]):
        changes: dict[str, Any] = {}
        for k, i in zip(outer, okey, strict=True):
            if k == "delta":
                changes["N"] = Ns[float(coords[k][i])]
            else:
                changes["d"] = int(coords[k][i])
        ikeys = list(itertools.product(*[range(len(coords[k])) for k in inner]))
        batch = []
        for ikey in ikeys:
            ch = dict(changes)
            for k, i in zip(inner, ikey, strict=True):
                val = float(coords[k][i])
                if k == "mhat_ratio":
                    ch["mhat"] = val * base.m
                else:
                    ch[k] = val
            batch.append(base.with_(**ch))
        r = spectral_radius_batch(batch, alphas)  # (len(ikeys), len(alphas))
        for row, ikey in zip(r, ikeys, strict=True):
            for j in range(len(alphas)):
                idx = []
                for k in dims:
                    if k in outer:
                        idx.append(okey[outer.index(k)])
                    elif k == "alpha":
                        idx.append(j)
                    else:
                        idx.append(ikey[inner.index(k)])
                rho[tuple(idx)] = row[j]
    return rho
