"""Stability regions of the nominal switched system over (α, δ) and gains.

A sweep evaluates ρ(Φ(α, δ)) (52) on the Cartesian product of the grids the user gives, for
any of α, δ, L_p, L_v, C_d, K_d, H_d (target) and H_m, C_m, G_m (environment). A swept value s
of a matrix parameter means s·I (n-DOF). Results are labelled N-D arrays
(:class:`xarray.Dataset`) that save to and load from netCDF.

Three evaluators compute the same ρ:

``"structure"`` (default)
    FINDINGS F3: Φ is similar to a block-triangular matrix with diagonal blocks e^{A_i1 δ} and
    e^{A_i2 δ}, so ρ = exp(δ · max Re λ(A_i1 ∪ A_i2)). Closed-form roots for 1-DOF, batched
    2n x 2n eigenvalues otherwise. The similarity is an identity of (49)–(50), proved in
    :mod:`hiac_design.symbolic` and checked numerically on every call (block-triangularity
    residual), falling back to ``"eig"`` if the check fails.
``"eig"``
    General: eigendecompositions A = V Λ V⁻¹ of both modes once per parameter point, then for
    every (α, δ) the spectrum of e^{Λ_a αδ} W e^{Λ_i (1−α)δ} W⁻¹ with W = V_a⁻¹ V_i (similar to
    Φ), by batched ``numpy.linalg.eigvals``. Ill-conditioned eigenvectors fall back to
    ``"loop"``.
``"loop"``
    The obvious per-point loop: two ``scipy.linalg.expm`` and one ``eigvals`` per point.

Evaluation is chunked (:data:`CHUNK_POINTS` points at a time) so memory stays bounded: the
result itself holds ρ (float64), the verdict (int8) and ``stable`` (bool), 10 bytes a point,
plus one chunk of temporaries; a 10⁷-point sweep peaks near 0.1 GB above the result
(measured by ``benchmarks/regions.py``). Inside a :func:`hiac_design.compute.executing`
block the chunks (of its ``chunk_size``) are mapped by its executor (any
:class:`concurrent.futures.Executor`, a Dask cluster's ``client.get_executor()`` included).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from .._deprecation import renamed
from .._validate import check_work
from ..compute import chunk_size, current_executor, old_executor_keywords, submit
from ..exceptions import ParameterError
from ..params import Environment, InnerLoop, Target
from .sweeps import SweepResult, grid_values, sweep_dataset
from .switched import DEFAULT_TOL, switched_system, w_transform

__all__ = ["SWEEPABLE"]

SWEEPABLE = ("alpha", "delta", "Lp", "Lv", "Cd", "Kd", "Hd", "Hm", "Cm", "Gm")
# points per chunk: in this process, and per task on an executor without a chunk size
CHUNK_POINTS = 1 << 18
_MATRIX_PARAMS = ("Lp", "Lv", "Cd", "Kd", "Hd", "Hm", "Cm", "Gm")
# Block-triangularity residual accepted by the "structure" evaluator (relative to ‖A‖).
_STRUCTURE_RTOL = 1e-12
# Eigenvector condition number above which the "eig" evaluator is not trusted.
_EIG_COND_MAX = 1e8


@dataclass(frozen=True, eq=False)
class _Grid:
    """Everything a chunk needs (picklable, for process and Dask executors)."""

    dims: tuple[str, ...]
    coords: tuple[np.ndarray, ...]
    base: dict[str, np.ndarray]  # n x n matrices of the fixed parameters
    fixed_alpha: float
    fixed_delta: float
    n: int

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(c) for c in self.coords)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def values(self, name: str, flat: np.ndarray) -> np.ndarray | None:
        """Per-point values of a swept parameter at flat indices, or None if fixed."""
        if name not in self.dims:
            return None
        axis = self.dims.index(name)
        stride = math.prod(self.shape[axis + 1:])
        return self.coords[axis][(flat // stride) % self.shape[axis]]

    def matrices(self, name: str, flat: np.ndarray) -> np.ndarray:
        """(P, n, n) stack of a matrix parameter at flat indices."""
        v = self.values(name, flat)
        if v is None:
            return np.broadcast_to(self.base[name], (flat.size, self.n, self.n))
        return v[:, None, None] * np.eye(self.n)

    def system(self, flat_index: int):
        f = np.array([flat_index])
        m = {k: self.matrices(k, f)[0] for k in _MATRIX_PARAMS}
        return switched_system(Target(m["Hd"], m["Cd"], m["Kd"], np.eye(self.n)),
                               Environment(m["Hm"], m["Cm"], m["Gm"]), InnerLoop(m["Lp"], m["Lv"]))

    def alpha_delta(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = self.values("alpha", flat)
        d = self.values("delta", flat)
        return (np.full(flat.size, self.fixed_alpha) if a is None else a,
                np.full(flat.size, self.fixed_delta) if d is None else d)


def _max_real_companion(K: np.ndarray, C: np.ndarray) -> np.ndarray:
    """max Re λ of [[0, I], [−K, −C]] for stacks (P, n, n)."""
    if K.shape[1] == 1:  # s² + c s + k = 0, roots computed without cancellation
        k, c = K[:, 0, 0], C[:, 0, 0]
        disc = c * c - 4 * k
        real = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (c + np.where(c >= 0, real, -real))
        with np.errstate(divide="ignore", invalid="ignore"):
            r2 = np.where(q != 0, k / q, 0.0)
        return np.where(disc < 0, -0.5 * c, np.maximum(q, r2))
    P, n = K.shape[0], K.shape[1]
    M = np.zeros((P, 2 * n, 2 * n))
    M[:, :n, n:] = np.eye(n)
    M[:, n:, :n] = -K
    M[:, n:, n:] = -C
    return np.linalg.eigvals(M).real.max(axis=1)


def _rho_structure(grid: _Grid, flat: np.ndarray) -> np.ndarray:
    # With no matrix parameter swept, the mode spectra are the same at every point.
    pts = flat if any(k in grid.dims for k in _MATRIX_PARAMS) else flat[:1]
    g = {k: grid.matrices(k, pts) for k in _MATRIX_PARAMS}
    Hinv = np.linalg.inv(g["Hd"] + g["Hm"])
    s1 = _max_real_companion(Hinv @ (g["Kd"] + g["Gm"]), Hinv @ (g["Cd"] + g["Cm"]))
    s2 = _max_real_companion(g["Lp"], g["Lv"])
    _, delta = grid.alpha_delta(flat)
    return np.exp(np.maximum(s1, s2) * delta)


def _structure_holds(grid: _Grid) -> bool:
    """Check F3's block-triangular form numerically at the grid's corner points."""
    corners = itertools.product(*[(0, len(c) - 1) for c in grid.coords])
    for corner in corners:
        flat = int(np.ravel_multi_index(corner, grid.shape)) if grid.dims else 0
        sysm = grid.system(flat)
        n = grid.n
        T = w_transform(n)
        Tinv = np.linalg.inv(T)
        for A in (sysm.A_i, sysm.A_a):
            At = T @ A @ Tinv
            if np.linalg.norm(At[: 2 * n, 2 * n:]) > _STRUCTURE_RTOL * np.linalg.norm(A):
                return False
    return True


def _rho_loop(grid: _Grid, flat: np.ndarray) -> np.ndarray:
    alpha, delta = grid.alpha_delta(flat)
    out = np.empty(flat.size)
    cache: dict[tuple, Any] = {}
    for j, (f, a, d) in enumerate(zip(flat, alpha, delta, strict=True)):
        key = tuple(grid.values(k, np.array([f]))[0] if k in grid.dims else None
                    for k in _MATRIX_PARAMS)
        if key not in cache:
            cache[key] = grid.system(int(f))
        s = cache[key]
        Phi = sla.expm(s.A_a * (a * d)) @ sla.expm(s.A_i * ((1 - a) * d))
        out[j] = np.max(np.abs(np.linalg.eigvals(Phi)))
    return out


def _rho_eig(grid: _Grid, flat: np.ndarray) -> np.ndarray:
    alpha, delta = grid.alpha_delta(flat)
    out = np.empty(flat.size)
    # Group the points by parameter combination; one eigendecomposition per group.
    pdims = [k for k in _MATRIX_PARAMS if k in grid.dims]
    keys = (np.stack([grid.values(k, flat) for k in pdims], axis=1) if pdims
            else np.zeros((flat.size, 0)))
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    for g in range(len(uniq)):
        sel = np.nonzero(inverse.reshape(-1) == g)[0]
        s = grid.system(int(flat[sel[0]]))
        li, Vi = np.linalg.eig(s.A_i)
        la, Va = np.linalg.eig(s.A_a)
        if max(np.linalg.cond(Vi), np.linalg.cond(Va)) > _EIG_COND_MAX:
            out[sel] = _rho_loop(grid, flat[sel])
            continue
        W = np.linalg.solve(Va, Vi)
        Winv = np.linalg.inv(W)
        a, d = alpha[sel], delta[sel]
        Da = np.exp(la[None, :] * (a * d)[:, None])
        Di = np.exp(li[None, :] * ((1 - a) * d)[:, None])
        M = (Da[:, :, None] * W[None]) @ (Di[:, :, None] * Winv[None])
        out[sel] = np.abs(np.linalg.eigvals(M)).max(axis=1)
    return out


_EVALUATORS = {"structure": _rho_structure, "eig": _rho_eig, "loop": _rho_loop}


def _eval_chunk(grid: _Grid, method: str, start: int, stop: int) -> np.ndarray:
    return _EVALUATORS[method](grid, np.arange(start, stop))


def _evaluated(grid, used: str, bounds, executor, bar) -> np.ndarray:
    """ρ at every point of ``grid``, chunk by chunk: here, or one task per chunk on
    ``executor``."""
    rho = np.empty(grid.size)
    if executor is None:
        for s, e in bounds:
            rho[s:e] = _eval_chunk(grid, used, s, e)
            bar.update(e - s)
        return rho
    futures = [(s, e, submit(executor, _eval_chunk, grid, used, s, e, cells=e - s))
               for s, e in bounds]
    for s, e, fut in futures:
        rho[s:e] = fut.result()
        bar.update(e - s)
    return rho


def _nominal_grid(target: Target, environment: Environment, inner_loop: InnerLoop, *,
                  grids: Mapping[str, Any], alpha: float, delta: float, method: str,
                  chunk_size: int):
    """:func:`sweep_nominal`'s grid, its arguments checked (the sweep's size against the
    machine's memory and time included), and the evaluator that runs it."""
    if method not in _EVALUATORS:
        raise ParameterError(f"must be one of {', '.join(_EVALUATORS)}, got {method!r}",
                             parameter="method")
    for name in grids:
        if name not in SWEEPABLE:
            raise ParameterError(f"cannot be swept; sweepable: {', '.join(SWEEPABLE)}",
                                 parameter=name)
    dims = tuple(grids)
    coords = tuple(grid_values(k, grids[k]) for k in dims)
    a0 = float(grid_values("alpha", alpha)[0])
    d0 = float(grid_values("delta", delta)[0])
    switched_system(target, environment, inner_loop)  # validates dimensions
    base = {"Lp": inner_loop.Lp, "Lv": inner_loop.Lv, "Cd": target.damping,
            "Kd": target.stiffness, "Hd": target.inertia, "Hm": environment.inertia,
            "Cm": environment.damping, "Gm": environment.stiffness}
    points = float(np.prod([len(c) for c in coords]))
    n = environment.n
    # ρ, the verdict and the chunk's matrices; ~3 µs a point (benchmarks/regions.py)
    check_work(nbytes=points * (8 * 3 + 16 * (4 * n) ** 2 / max(1, points // chunk_size + 1)),
               seconds=points * 3e-6 * n ** 3, what=f"the sweep of {points:.3g} points",
               parameter="grids")
    grid = _Grid(dims, coords, base, a0, d0, environment.n)
    used = method
    if method == "structure" and not _structure_holds(grid):
        used = "eig"
    return grid, used


@old_executor_keywords
def sweep_nominal(
    target: Target,
    environment: Environment,
    inner_loop: InnerLoop,
    *,
    grids: Mapping[str, Any],
    alpha: float = 0.5,
    delta: float = 0.02,
    method: str = "structure",
    tol: float = DEFAULT_TOL,
    progress: bool | None = None,
) -> SweepResult:
    """ρ(Φ(α, δ)) of the nominal switched system on the product of ``grids``.

    Parameters
    ----------
    target, environment, inner_loop :
        Base parameters; a parameter named in ``grids`` is swept instead (s·I for matrices).
    grids : mapping
        Name (one of :data:`SWEEPABLE`) to 1-D array of values; order gives the dimensions.
    alpha, delta : float
        Values used when α or δ are not swept.
    method : {"structure", "eig", "loop"}
        Evaluator (see the module docstring); all agree to 1e-9.
    tol : float
        Marginal band |ρ − 1| <= tol (>= √eps).
    progress : bool, optional
        Show a progress bar (default: for sweeps above 10⁶ points).

    Returns
    -------
    SweepResult
        ρ(Φ), the margin, the verdict and stable over the swept dimensions (an xarray Dataset).

    Notes
    -----
    The points are evaluated in chunks of :data:`CHUNK_POINTS`, one task each on the
    executor of an enclosing :func:`hiac_design.compute.executing` block (threads,
    processes or a Dask cluster; its ``chunk_size`` points each), else here.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import lqr_target, sweep_nominal
    >>> target = lqr_target(cfg.environment, cfg.adaptation).target.as_target()
    >>> res = sweep_nominal(target, cfg.environment, cfg.inner_loop, grids={'Gm': [20.0, 1000.0]})
    >>> res.dataset['stable'].values.tolist()
    [True, True]
    """
    from .._progress import bar as tqdm

    chunk = chunk_size(CHUNK_POINTS)
    grid, used = _nominal_grid(target, environment, inner_loop, grids=grids, alpha=alpha,
                               delta=delta, method=method, chunk_size=chunk)
    dims, coords, base = grid.dims, grid.coords, grid.base
    a0, d0 = grid.fixed_alpha, grid.fixed_delta
    size = grid.size
    bounds = [(s, min(s + chunk, size)) for s in range(0, size, chunk)]
    show = progress if progress is not None else size > 1_000_000
    with tqdm(total=size, disable=not show, unit="pt", desc=f"sweep ({used})") as bar:
        rho = _evaluated(grid, used, bounds, current_executor(), bar).reshape(grid.shape)
    ds = sweep_dataset(
        dims, coords, rho, tol=tol, long_name="spectral radius of Φ(α, δ) (52)",
        attrs={"model": "nominal", "method": used,
               **{f"fixed_{k}": float(v[0, 0]) for k, v in base.items()
                  if k not in dims and v.shape == (1, 1)},
               **({"fixed_alpha": a0} if "alpha" not in dims else {}),
               **({"fixed_delta": d0} if "delta" not in dims else {})})
    return SweepResult(ds)


# the first release's name, kept for a release
__getattr__ = renamed(__name__, {"RegionResult": "SweepResult"}, globals())
