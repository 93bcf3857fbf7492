"""Stability sweeps of the implementation model: ρ of the period map over a product of grids.

Sweepable (names of :mod:`hiac_design.stage2.sweeps`): α, δ (a multiple of t_s), L_p, L_v,
G_m (the environment stiffness), d (force delay) and m̂/m. A swept value applies to every
axis; for independent axes ρ is the worst axis'. The result is the shared
:class:`~hiac_design.stage2.sweeps.SweepResult`.

How it is fast: the per-sample maps do not depend on δ or α, only on the other quantities.
So for every value of the force delay (which changes the loop's size) the maps of all other
grid points are built at once, their powers G^k up to the longest period once, and every
(δ, α) is one product Ψ = G_adm^{N−N_i} G_imp^{N_i} of two table entries; the spectral radii
of all period maps are computed in batches (``benchmarks/regions.py`` measures it against
the per-point loop).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..._validate import samples_per
from ...compute import chunk_size, current_executor, executing, submit
from ...exceptions import ParameterError
from ..sweeps import SweepResult, grid_values, sweep_dataset
from ..switched import DEFAULT_TOL
from .evaluator import _powers, spectral_radii
from .maps import sample_maps
from .model import AxisModel, snap_alpha

__all__ = []

IMPLEMENTATION_SWEEPABLE = ("alpha", "delta", "Lp", "Lv", "Gm", "d", "mhat_ratio")
# Names of the first release, still accepted.
_ALIASES = {"ke": "Gm"}


# Memory a sweep may use for its tables of matrix powers and period maps (bytes); above it
# the sweep is refused with the estimate, not started.
MEMORY_LIMIT = 4 * 2**30
# Rough cost per period map on this kind of machine (one small product and a share of a
# batched eigenvalue problem), for the up-front time estimate.
_SECONDS_PER_POINT = 1.4e-5


def _attributes(axes: list, dims: tuple, *, alpha, alphas, Ns: dict, estimate) -> dict:
    """The sweep's attributes: what was fixed, the estimate made before the work, the
    conventions, the axes maximised over and whether α was snapped."""
    base = axes[0]
    seconds, nbytes = estimate
    attrs = {"model": "implementation", "method": "period map",
             "fixed_ts": base.ts, "fixed_d": base.d, "fixed_Gm": base.Gm,
             "fixed_Lp": base.Lp, "fixed_Lv": base.Lv, "fixed_mhat": base.mhat,
             **({"fixed_delta": base.N * base.ts} if "delta" not in dims else {}),
             **({"fixed_alpha": float(alpha)} if "alpha" not in dims else {}),
             "estimate_seconds": seconds, "estimate_bytes": nbytes,
             **{k: str(v) for k, v in _conventions(base).items()}}
    if len(axes) > 1:
        attrs["axes"] = f"maximum over axes {list(range(len(axes)))}"
    if "alpha" in dims:
        periods = sorted(set(Ns.values())) or [base.N]
        if any(abs(snap_alpha(a, N)[0] - a) > 1e-12 for a in alphas for N in periods):
            attrs["alpha_snapped"] = "alpha values were snapped to the grid j/N"
    return attrs


def _check_memory(nbytes: float, dims: tuple, coords: dict) -> None:
    """Refuse a sweep whose tables would need more than :data:`MEMORY_LIMIT`, naming what to
    sweep fewer values of (or ``d``, when the delay line alone is too big)."""
    if nbytes <= MEMORY_LIMIT:
        return
    swept = [k for k in _inner(dims) if len(coords[k]) > 1] + (["d"] if "d" in dims else [])
    if not swept:  # nothing swept but α and δ: the state itself (its delay line) is too big
        raise ParameterError(f"makes the sweep's tables need about {nbytes / 2**30:.1f} GiB "
                             f"(limit {MEMORY_LIMIT / 2**30:.0f} GiB); reduce it",
                             parameter="d")
    raise ParameterError(
        f"needs about {nbytes / 2**30:.1f} GiB for its tables (limit "
        f"{MEMORY_LIMIT / 2**30:.0f} GiB); sweep fewer values of {', '.join(swept)} at a "
        "time", parameter="grids")


def sweep_implementation(axes: AxisModel | Sequence[AxisModel], *, grids: Mapping[str, Any],
                         alpha: float | None = None, tol: float = DEFAULT_TOL,
                         progress: bool | None = None) -> SweepResult:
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
    progress : bool, optional
        Show a progress bar and the up-front estimate of time and memory (default: for
        sweeps above 10⁵ points per axis).

    Returns
    -------
    SweepResult
        ρ, the margin, the verdict and stable over the swept dimensions (an xarray Dataset).

    Notes
    -----
    Inside a :func:`hiac_design.compute.executing` block (``--scheduler``) the δ values go
    to its executor in chunks of its ``chunk_size`` (default: 8 chunks), joined in order.

    The estimate (``estimate_seconds``, ``estimate_bytes`` in the attributes) is made before
    any work; a sweep whose tables would exceed :data:`MEMORY_LIMIT` is refused with it.

    Examples
    --------
    >>> from hiac_design import default_config, resolve
    >>> axis = resolve(default_config()).axes[0]
    >>> from hiac_design import sweep_implementation
    >>> res = sweep_implementation(axis, grids={'alpha': [0.0, 0.5, 1.0]})
    >>> res.dataset['stable'].values.tolist()
    [True, True, False]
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
    if (executor := current_executor()) is not None and len(grids.get("delta", ())) > 1:
        return _on_executor(executor, axes, grids, alpha=alpha, tol=tol)
    dims = tuple(grids)
    coords = {k: grid_values(k, grids[k]) for k in dims}
    Ns = ({float(dl): samples_per(float(dl), axes[0].ts, name="delta")
           for dl in coords["delta"]} if "delta" in coords else {})
    alphas = coords.get("alpha", np.array([alpha], dtype=float))
    seconds, nbytes = _estimate(axes[0], dims, coords, Ns, alphas)
    seconds *= len(axes)
    _check_memory(nbytes, dims, coords)
    points = int(np.prod([len(c) for c in coords.values()]))
    show = progress if progress is not None else points > 100_000
    if show:
        import sys

        sys.stderr.write(f"sweep: {points} points x {len(axes)} axes, about {seconds:.1f} s "
                         f"and {nbytes / 2**20:.0f} MiB\n")
    rho = np.max([_sweep_axis(a, dims, coords, Ns, alphas, show) for a in axes], axis=0)
    attrs = _attributes(axes, dims, alpha=alpha, alphas=alphas, Ns=Ns,
                        estimate=(seconds, nbytes))
    ds = sweep_dataset(dims, [coords[k] for k in dims], rho, tol=tol,
                       long_name="spectral radius of the N-step period map "
                                 "(implementation model)", attrs=attrs)
    return SweepResult(ds)


def _chunk(axes, grids, alpha, tol):
    """One chunk's dataset, where it is sent: in that process, whatever context sent it."""
    with executing(None):
        return sweep_implementation(axes, grids=grids, alpha=alpha, tol=tol,
                                    progress=False).dataset


def _on_executor(executor, axes, grids, *, alpha, tol) -> SweepResult:
    """The sweep on ``executor``: the δ values in chunks (each δ's period maps are its own),
    one task each, joined along δ in their order."""
    import xarray as xr

    delta = np.atleast_1d(np.asarray(grids["delta"], dtype=float))
    size = chunk_size(max(1, -(-delta.size // 8)))
    others = int(np.prod([np.size(v) for k, v in grids.items() if k != "delta"]))
    futures = [submit(executor, _chunk, axes, {**grids, "delta": delta[i:i + size]}, alpha,
                      tol, cells=others * delta[i:i + size].size)
               for i in range(0, delta.size, size)]
    parts = [f.result() for f in futures]
    return SweepResult(xr.concat(parts, dim="delta", combine_attrs="override"))


def _conventions(axis: AxisModel) -> dict[str, object]:
    return {"force_sampling": axis.force_sampling, "controller_substeps": axis.substeps,
            "plant": axis.plant, "desired_integrator": axis.integrator,
            "force_filter": axis.force_filter}


def _inner(dims) -> list[str]:
    return [k for k in dims if k not in ("delta", "d", "alpha")]


def _estimate(base: AxisModel, dims, coords, Ns, alphas) -> tuple[float, int]:
    """(seconds, bytes) of one axis' sweep, before any work."""
    inner = int(np.prod([len(coords[k]) for k in _inner(dims)]))
    delays = [int(v) for v in coords["d"]] if "d" in coords else [base.d]
    periods = sorted(set(Ns.values())) or [base.N]
    S = base.state_dim - base.d + max(delays)
    tables = 2 * (max(periods) + 1) * inner * S * S * 8
    maps = inner * len(alphas) * S * S * 8 * 2  # one period's maps and their eigen-work
    points = inner * len(alphas) * len(periods) * len(delays)
    return points * _SECONDS_PER_POINT, tables + maps


def _sweep_axis(base: AxisModel, dims, coords, Ns, alphas, progress: bool) -> np.ndarray:
    """ρ of one axis over the grid (see the module notes)."""
    from ..._progress import bar as tqdm

    inner = _inner(dims)
    delays = list(range(len(coords["d"]))) if "d" in coords else [None]
    periods = sorted(set(Ns.values())) if Ns else [base.N]
    ikeys = list(itertools.product(*[range(len(coords[k])) for k in inner]))
    # ρ in a canonical order (delay, period, α, inner points), rearranged to ``dims`` at the end
    R = np.empty((len(delays), len(periods), len(alphas), len(ikeys)))
    bar = tqdm(total=len(delays) * len(periods), disable=not progress, unit="table",
               desc="implementation sweep", leave=False)
    for n_d, di in enumerate(delays):
        batch = []
        for ikey in ikeys:
            ch: dict[str, Any] = {} if di is None else {"force_delay_samples": int(coords["d"][di])}
            for k, i in zip(inner, ikey, strict=True):
                val = float(coords[k][i])
                if k == "mhat_ratio":
                    ch["inertia_estimate"] = val * base.m
                else:
                    ch[k] = val
            batch.append(base.with_(**ch))
        Gi, Ga, S = sample_maps(batch)  # independent of δ and α
        top = max(periods)
        Pi = _powers(np.ascontiguousarray(Gi[:, :S, :S]), top)
        Pa = _powers(np.ascontiguousarray(Ga[:, :S, :S]), top)
        for n_p, N in enumerate(periods):
            Psi = np.empty((len(alphas), len(batch), S, S))
            for j, a in enumerate(alphas):
                _, Ni = snap_alpha(a, N)
                np.matmul(Pa[N - Ni], Pi[Ni], out=Psi[j])
            R[n_d, n_p] = spectral_radii(Psi.reshape(-1, S, S)).reshape(len(alphas),
                                                                         len(batch))
            bar.update(1)
    bar.close()
    R = R.reshape(R.shape[:3] + tuple(len(coords[k]) for k in inner))
    if "delta" in dims:  # each δ reads the table of its period
        R = R[:, [periods.index(Ns[float(dl)]) for dl in coords["delta"]]]
    order = ["d", "delta", "alpha", *inner]
    keep = [i for i, k in enumerate(order) if k in dims]
    R = R.reshape([R.shape[i] for i in keep])
    return np.transpose(R, [[order[i] for i in keep].index(k) for k in dims])
