"""The fast exact evaluator of the implementation model: period maps, J2 (60) and ρ.

- :func:`period_maps` is the one period-map primitive: Ψ = G_adm^{N_a} G_imp^{N_i} of the
  homogeneous loop for every axis x duty cycle; :func:`spectral_radii` is the one route from
  period maps to ρ. Sweeps, certificates and the tuning's re-evaluation use both.
- :func:`evaluate_batch` is exact and fast: the per-sample maps, one period map Ψ and the N
  error rows of a period, batched over axes and duty cycles; J2 = ½ t_s Σ_p y_pᵀ W y_p with
  y_p = Ψ^p X_0 and W the Gram matrix of the error rows (no ODE solver). All of it runs in
  *tracking coordinates* (x − xd and x − x_ref as states, :func:`~.model.tracking_transform`).
  In the original coordinates the inner-loop term L_p (x − xd), L_p = 10⁶, and the error
  x − x_ref are differences of O(1) numbers: powers of Ψ and quadratic forms cancel there
  (Σ|y|ᵀ|W||y| is ~10⁵ times yᵀWy on the paper's gains; squaring Ψ puts J2 off by ~1e-9).
  In tracking coordinates it is at most ~3 over the default map (both tested), so the
  evaluator may sum four periods per quadratic form and build the states by doubling
  (batched matrix–matrix products); it agrees with a 40-digit propagation to ~1e-13 (tested).

Stability of the implementation is ρ of the N-step period map of the homogeneous loop, with
the verdict of :func:`hiac_design.stage2.switched.classify`; the fast evaluator certifies most
verdicts from Ψ^m, a by-product of the doubling, and computes eigenvalues only where that is
not decisive.

A cost that does not exist (the loop is unstable) is NaN, with the verdict beside it; the JSON
output writes it as null. ``J2_raw`` keeps the finite-horizon sum for diagnostics.

n-DOF: with diagonal matrices the axes are independent; :func:`evaluate` sums J2 over them and
takes the worst ρ.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..._linalg import similarity_unimodular
from ..._validate import as_count, check_memory, samples_per
from ..switched import DEFAULT_TOL, Verdict, classify
from .layout import axis_tracking_transform, initial_state
from .maps import sample_maps
from .model import AxisModel, snap_alpha

__all__ = []


def _map_chunks(work, size: int, *, min_chunk: int = 256) -> None:
    """Run ``work(lo, hi)`` over [0, size) in one chunk per core, on threads."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    cores = max(1, min(os.cpu_count() or 1, size // min_chunk))
    if cores == 1:
        work(0, size)
        return
    edges = np.linspace(0, size, cores + 1).astype(int)
    with ThreadPoolExecutor(cores) as ex:
        for f in [ex.submit(work, lo, hi) for lo, hi in itertools.pairwise(edges)]:
            f.result()


def _powers(G: np.ndarray, upto: int) -> np.ndarray:
    """G^j for j = 0..upto (batched)."""
    B, D, _ = G.shape
    P = np.empty((upto + 1, B, D, D))
    P[0] = np.eye(D)
    for j in range(upto):
        np.matmul(G, P[j], out=P[j + 1])
    return P


_UNDECIDED = 2
_CERTIFICATE_POWER = 256
_SUPER_PERIOD = 4  # periods summed by one quadratic form (see _period_sums)


def _super_period(periods: int) -> int:
    """m, the periods one quadratic form sums: _SUPER_PERIOD, or less for short horizons."""
    m = 1
    while m < _SUPER_PERIOD and 2 * m <= periods:
        m *= 2
    return m


def _certify(Pm: np.ndarray, m: int, tol: float) -> np.ndarray:
    S = Pm.shape[-1]
    with np.errstate(over="ignore", invalid="ignore"):
        fro = np.sqrt(np.einsum("cij,cij->c", Pm, Pm))
        tr = np.abs(np.trace(Pm, axis1=1, axis2=2))
        out = np.full(len(Pm), _UNDECIDED, dtype=np.int8)
        out[fro <= 0.5 * (1 - tol) ** m] = Verdict.STABLE      # ρ <= 0.5^(1/m) (1 − tol)
        # ρ >= 2^(1/m) (1 + tol); an overflowed power proves nothing and goes to eigenvalues
        out[np.isfinite(Pm).all(axis=(1, 2)) & (tr >= 2 * S * (1 + tol) ** m)] = Verdict.UNSTABLE
    return out


def _period_sums(PsiT: np.ndarray, RowsT: np.ndarray, y0: np.ndarray, periods: int, rem: int,
                 S: int, tol: float, Yt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Σ_k e_k² over the horizon, and the certified verdicts (or _UNDECIDED), for a chunk.

    In tracking coordinates a period's squared errors are a well-conditioned quadratic form,
    Σ_k e_{p,k}² = y_pᵀ W y_p with W = Rowsᵀ Rows (Σ |y|ᵀ|W||y| stays within ~3 yᵀ W y on the
    paper's gains; in the original coordinates it is ~10⁵ times, see the module notes). So
    four periods are summed at once, W₄ = Σ_{i<4} (Ψ^i)ᵀ W Ψ^i, and only every fourth
    period-start state y_{4q} = Ψ^{4q} y_0 is formed, by doubling
    (Yᵀ[k:2k] = Yᵀ[:k] (Ψ^{4k})ᵀ): every product is a batched matrix–matrix product.
    Works on transposes (``PsiT`` = Ψᵀ, ``RowsT`` = Rowsᵀ) so that states are contiguous
    rows; ``Yt`` is a work buffer of at least (c, P // m + 1, D), reused across chunks.
    """
    c = len(PsiT)
    Yt = Yt[:c]
    # (Transposed operands are copied: BLAS is several times faster on contiguous ones.)
    W = RowsT @ np.ascontiguousarray(np.swapaxes(RowsT, 1, 2))
    Wm, Pm, m = W, PsiT, 1  # Wm = Σ_{i<m} (Ψ^i)ᵀ W Ψ^i, Pm = (Ψ^m)ᵀ
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(_super_period(periods).bit_length() - 1):
            Wm = Wm + (Pm @ Wm) @ np.ascontiguousarray(np.swapaxes(Pm, 1, 2))
            Pm, m = Pm @ Pm, 2 * m
        Q, r = divmod(periods, m)
        need = Q + (1 if (r or rem) else 0)  # y_0, y_m, …, and y_{Qm} if anything follows
        Yt[:, 0] = y0
        Pk, mk, k = Pm, m, 1  # Pk = (Ψ^mk)ᵀ
        while k < need:
            n = min(k, need - k)
            np.matmul(Yt[:, :n], Pk, out=Yt[:, k:k + n])
            k += n
            if k < need:
                Pk, mk = Pk @ Pk, 2 * mk
        Y = Yt[:, :Q]
        J = np.einsum("cqd,cqd->c", Y @ Wm, Y)
        if r or rem:
            y = Yt[:, Q]
            for _ in range(r):  # the periods after the last full group of m
                J += np.einsum("cd,cde,ce->c", y, W, y)
                y = np.einsum("cd,cde->ce", y, PsiT)
            if rem:  # the samples of the last, partial period
                e = np.einsum("cd,cdn->cn", y, RowsT[:, :, :rem])
                J += np.einsum("cn,cn->c", e, e)
        P_S = Pk[:, :S, :S]
        while mk < _CERTIFICATE_POWER:
            P_S, mk = P_S @ P_S, 2 * mk
    return J, _certify(P_S, mk, tol)


def spectral_radii(M: np.ndarray) -> np.ndarray:
    """ρ = max |eig| of each matrix of a stack (…, S, S), on threads (LAPACK releases the GIL).

    Parameters
    ----------
    M : a stack of square matrices (…, S, S).

    Returns
    -------
    numpy.ndarray
        ρ of each matrix, shape (…).

    Examples
    --------
    >>> from hiac_design import spectral_radii
    >>> spectral_radii(np.array([np.diag([0.5, -2.0]), np.eye(2)]))
    array([2., 1.])
    """
    M = np.asarray(M)
    if M.ndim > 3:
        return spectral_radii(M.reshape(-1, *M.shape[-2:])).reshape(M.shape[:-2])
    out = np.empty(len(M))

    def work(lo: int, hi: int) -> None:
        out[lo:hi] = np.abs(np.linalg.eigvals(M[lo:hi])).max(axis=-1)

    _map_chunks(work, len(M))
    return out


@dataclass(frozen=True, eq=False)
class Evaluation:
    """J2 (60) and the stability verdict of the implementation model over axes x duty cycles.

    ``J2[b, j]`` is NaN where the loop is unstable (``J2_raw`` keeps the finite-horizon sum
    for diagnostics); ``alpha`` is snapped. ``spectral_radius`` (exact, by eigenvalues of
    ``period_maps``) is computed on first access: the verdicts do not need it (see
    :func:`evaluate_batch`).

    Attributes
    ----------
    alpha : the duty cycles, snapped to j/N.
    J2 : J2 (60) per axis and α, NaN where the loop is unstable.
    verdict : the verdict per axis and α (int8: 1 stable, 0 marginal, −1 unstable).
    J2_raw : the finite-horizon sums, also where unstable.
    period_maps : the period maps, (axes, alphas, S, S), in tracking coordinates.
    """

    alpha: np.ndarray
    J2: np.ndarray
    verdict: np.ndarray
    J2_raw: np.ndarray
    period_maps: np.ndarray = field(repr=False)  # (axes, alphas, S, S), tracking coordinates

    @cached_property
    def spectral_radius(self) -> np.ndarray:
        return spectral_radii(self.period_maps)


ENVS_PER_CHUNK = 12  # axes evaluated together by default (evaluate_batch's envs_per_chunk)


def join_evaluations(parts: Sequence[Evaluation]) -> Evaluation:
    """One :class:`Evaluation` of the axes of ``parts`` in turn (the same duty cycles)."""
    return Evaluation(parts[0].alpha, *(np.concatenate([getattr(p, n) for p in parts])
                                        for n in ("J2", "verdict", "J2_raw", "period_maps")))


def _checked_batch(axes, alphas, *, horizon, tol, envs_per_chunk, cells_per_kernel):
    """The batch's input refused before any work, each by its name, its memory bounded:
    (K samples, the snapped duty cycles, the two chunk sizes)."""
    a0 = axes[0]
    N = a0.N
    K = samples_per(horizon, a0.ts, name="horizon")
    classify(0.0, tol=tol)  # validates tol before any work
    envs_per_chunk = as_count(envs_per_chunk, name="envs_per_chunk", low=1)
    cells_per_kernel = as_count(cells_per_kernel, name="cells_per_kernel", low=1)
    snapped = [snap_alpha(a, N) for a in np.atleast_1d(alphas)]
    D_est, nb_est = 2 + a0.state_dim + a0.Ur.shape[0], min(envs_per_chunk, len(axes))
    check_memory(8 * (2 * (N + 1) * nb_est * D_est ** 2
                      + 2 * len(snapped) * nb_est * D_est * (D_est + N)),
                 what="the period maps", parameter="d")
    check_memory(8 * cells_per_kernel * (K // N // _super_period(K // N) + 2) * D_est,
                 what="the cost sums", parameter="horizon")
    return K, snapped, envs_per_chunk, cells_per_kernel


def evaluate_batch(axes: Sequence[AxisModel], alphas, *, horizon: float,
                   tol: float = DEFAULT_TOL, envs_per_chunk: int = ENVS_PER_CHUNK,
                   cells_per_kernel: int = 64) -> Evaluation:
    """Exact J2 and verdicts for every axis in ``axes`` and every α in ``alphas`` (fast).

    Per-sample maps G_imp, G_adm in tracking coordinates (:func:`tracking_transform`,
    changed without rounding by :func:`~hiac_design._linalg.similarity_unimodular`); per α the
    period map Ψ = G_adm^{N_a} G_imp^{N_i} and the N error rows of a period (row ε of G_imp^k
    for k < N_i, of G_adm^{k−N_i} G_imp^{N_i} after); then J2 = ½ t_s Σ_p ‖Rows Ψ^p y_0‖²
    (:func:`_period_sums`). Environments go ``envs_per_chunk`` at a time (x every α) and the
    sums ``cells_per_kernel`` cells at a time, so the work stays in cache; one thread (many
    small BLAS products do not scale over threads). Everything is built transposed (powers of
    Gᵀ are the transposed powers) so that states are contiguous. Against an
    extended-precision propagation of the same per-sample maps the sums agree to ~1e-13
    relative (tested).

    Verdicts: Ψ_S^m (m >= 256, a by-product of the doubling) certifies ρ <= 0.5^{1/m}(1 − tol)
    or ρ >= 2^{1/m}(1 + tol) for most cells; the rest are classified from the eigenvalues of
    Ψ_S. Both imply the verdict :func:`~hiac_design.stage2.switched.classify` gives from the
    exact ρ (tested on whole maps).

    Parameters
    ----------
    axes : list of AxisModel
        Axes sharing d, N, t_s and the reference (e.g. one per environment of a map).
    alphas : array_like
        Duty cycles; snapped to j/N (the snapped values are returned).
    horizon : float
        Cost horizon; a multiple of t_s.
    tol : float
        Verdict tolerance (>= √eps).
    envs_per_chunk : int
        Axes handled together (times every α).
    cells_per_kernel : int
        Cells summed together by :func:`_period_sums`.

    Returns
    -------
    Evaluation
        J2 (60) and the verdict per axis and α, with the period maps.

    Examples
    --------
    >>> from hiac_design import default_config, resolve
    >>> axis = resolve(default_config()).axes[0]
    >>> from hiac_design import evaluate_batch
    >>> ev = evaluate_batch([axis, axis.with_(Gm=1000.0)], [0.0, 1.0], horizon=0.2)
    >>> ev.J2.shape
    (2, 2)
    """
    axes = list(axes)
    a0 = axes[0]
    N = a0.N
    K, snapped, envs_per_chunk, cells_per_kernel = _checked_batch(
        axes, alphas, horizon=horizon, tol=tol, envs_per_chunk=envs_per_chunk,
        cells_per_kernel=cells_per_kernel)
    G_imp, G_adm, S = sample_maps(axes)
    (B, D, _), A = G_imp.shape, len(snapped)
    T = axis_tracking_transform(a0)
    ie = S + a0.Ur.shape[0]  # ε = x − x_ref
    # (BLAS is several times faster on contiguous operands; the copies keep every product so.)
    GT_imp = np.swapaxes(similarity_unimodular(G_imp, T), 1, 2).copy()
    GT_adm = np.swapaxes(similarity_unimodular(G_adm, T), 1, 2).copy()
    y0 = initial_state(axes) @ T.T
    periods, rem = divmod(K, N)
    J = np.empty((A, B))
    hint = np.empty((A, B), dtype=np.int8)
    maps = np.empty((A, B, S, S))
    # Work buffers, reused by every chunk (fresh pages cost more than the arithmetic here).
    nb_max = min(envs_per_chunk, B)
    Yt = np.empty((cells_per_kernel, periods // _super_period(periods) + 1, D))
    PsiT, RowsT = np.empty((A, nb_max, D, D)), np.empty((A, nb_max, D, N))
    for b0 in range(0, B, envs_per_chunk):  # chunks of environments x every α, in cache
        b1 = min(b0 + envs_per_chunk, B)
        nb = b1 - b0
        PT_imp, PT_adm = _powers(GT_imp[b0:b1], N), _powers(GT_adm[b0:b1], N)  # (G^j)ᵀ
        C_imp = np.ascontiguousarray(np.moveaxis(PT_imp[:N, :, :, ie], 0, -1))  # row ε of G^k
        C_adm = np.ascontiguousarray(np.moveaxis(PT_adm[:N, :, :, ie], 0, -1))
        Ps, Rs = PsiT[:, :nb], RowsT[:, :nb]
        for j, (_, ni) in enumerate(snapped):
            np.matmul(PT_imp[ni], PT_adm[N - ni], out=Ps[j])
            Rs[j, :, :, :ni] = C_imp[:, :, :ni]
            Rs[j, :, :, ni:] = PT_imp[ni] @ C_adm[:, :, :N - ni]
        Ps2, Rs2 = Ps.reshape(A * nb, D, D), Rs.reshape(A * nb, D, N)
        y2 = np.tile(y0[b0:b1], (A, 1))
        Jc, hc = np.empty(A * nb), np.empty(A * nb, dtype=np.int8)
        for c0 in range(0, A * nb, cells_per_kernel):
            c1 = min(c0 + cells_per_kernel, A * nb)
            Jc[c0:c1], hc[c0:c1] = _period_sums(Ps2[c0:c1], Rs2[c0:c1], y2[c0:c1],
                                                periods, rem, S, tol, Yt)
        J[:, b0:b1], hint[:, b0:b1] = Jc.reshape(A, nb), hc.reshape(A, nb)
        maps[:, b0:b1] = np.swapaxes(Ps[:, :, :S, :S], 2, 3)
    todo = hint == _UNDECIDED
    if todo.any():
        hint[todo] = classify(spectral_radii(maps[todo]), tol=tol)
    verdict, maps = hint.T, np.swapaxes(maps, 0, 1)
    J2 = 0.5 * a0.ts * J.T
    J2_ok = np.where(verdict == Verdict.UNSTABLE, np.nan, J2)
    return Evaluation(np.array([s[0] for s in snapped]), J2_ok, verdict, J2, maps)


@dataclass(frozen=True)
class CostResult:
    """J2 (60) and ρ of the implementation model at one duty cycle, over every axis.

    ``J2`` is the sum over axes, NaN when the loop is unstable (the cost does not exist);
    ``J2_raw`` the finite-horizon sum either way. ``spectral_radius`` is the worst axis'.

    Attributes
    ----------
    alpha : α snapped to j/N.
    alpha_requested : α as asked.
    J2 : J2 (60) summed over the axes; NaN when the loop is unstable.
    J2_raw : the finite-horizon sum either way.
    spectral_radius : the worst axis' ρ of its period map.
    verdict : the three-valued verdict.
    J2_per_axis : J2 of each axis.
    spectral_radius_per_axis : ρ of each axis.
    """

    alpha: float              # snapped to j/N
    alpha_requested: float
    J2: float
    J2_raw: float
    spectral_radius: float
    verdict: Verdict
    J2_per_axis: tuple[float, ...]
    spectral_radius_per_axis: tuple[float, ...]

    @property
    def stable(self) -> bool:
        return self.verdict is Verdict.STABLE

    def to_dict(self) -> dict[str, object]:
        """α (snapped and as asked), J2, ρ, the verdict's name, stable, and per axis."""
        return {"alpha": self.alpha, "alpha_requested": self.alpha_requested, "J2": self.J2,
                "spectral_radius": self.spectral_radius, "verdict": self.verdict.name.lower(),
                "stable": self.stable, "J2_per_axis": self.J2_per_axis,
                "spectral_radius_per_axis": self.spectral_radius_per_axis}


def evaluate(axes: AxisModel | Sequence[AxisModel], alpha: float, *, horizon: float,
             tol: float = DEFAULT_TOL) -> CostResult:
    """J2 and ρ of the implementation model of ``axes`` (independent axes) at one α.

    Parameters
    ----------
    axes : the implementation model of each axis (independent).
    alpha : the duty cycle (snapped to j/N).
    horizon : the cost horizon of (60) (s), a multiple of t_s.
    tol : the marginal band |ρ − 1| <= tol.

    Returns
    -------
    CostResult
        J2 summed over the axes (NaN when unstable), the worst ρ and the verdict.

    Examples
    --------
    >>> from hiac_design import default_config, resolve
    >>> axis = resolve(default_config()).axes[0]
    >>> from hiac_design import evaluate
    >>> res = evaluate(axis, 0.5, horizon=0.2)
    >>> res.alpha, res.verdict.name
    (0.5, 'STABLE')
    """
    axes = [axes] if isinstance(axes, AxisModel) else list(axes)
    ev = evaluate_batch(axes, [alpha], horizon=horizon, tol=tol)
    rho_axes = ev.spectral_radius[:, 0]
    rho = float(rho_axes.max())
    verdict = classify(rho, tol=tol)
    raw = float(np.sum(ev.J2_raw))
    return CostResult(float(ev.alpha[0]), float(alpha),
                      float("nan") if verdict is Verdict.UNSTABLE else raw, raw, rho, verdict,
                      tuple(float(v) for v in ev.J2[:, 0]), tuple(float(v) for v in rho_axes))


def period_maps(axes: AxisModel | Sequence[AxisModel], alphas) -> np.ndarray:
    """The N-step period maps Ψ = G_adm^{N_a} G_imp^{N_i} of the homogeneous loop.

    The one period-map primitive: shape (axes, alphas, S, S) in the loop's own coordinates
    [x, ẋ, xd, ẋd, F_c,k−1, F_e history] (x0 = 0; the exosystem and x_ref do not feed back).

    Parameters
    ----------
    axes : the implementation model of each axis.
    alphas : the duty cycles (snapped to j/N).

    Returns
    -------
    numpy.ndarray
        The period maps, (axes, alphas, S, S).

    Examples
    --------
    >>> from hiac_design import default_config, resolve
    >>> axis = resolve(default_config()).axes[0]
    >>> from hiac_design import period_maps
    >>> period_maps(axis, [0.0, 1.0]).shape
    (1, 2, 11, 11)
    """
    axes = [axes] if isinstance(axes, AxisModel) else list(axes)
    alphas = np.atleast_1d(np.asarray(alphas, dtype=float))
    N = axes[0].N
    G_imp, G_adm, S = sample_maps(axes)
    Gi, Ga = G_imp[:, :S, :S], G_adm[:, :S, :S]
    out = np.empty((len(axes), len(alphas), S, S))
    for j, a in enumerate(alphas):
        _, Ni = snap_alpha(a, N)
        out[:, j] = _mpow(Ga, N - Ni) @ _mpow(Gi, Ni)
    return out


def period_map_homogeneous(axis: AxisModel, alpha: float) -> np.ndarray:
    """The period map of one axis at one α (for certificates and inspection)."""
    return period_maps(axis, [alpha])[0, 0]


def spectral_radius_batch(axes: Sequence[AxisModel], alphas) -> np.ndarray:
    """ρ of the homogeneous period map for each axis x α (no cost computed)."""
    return spectral_radii(period_maps(axes, alphas))


def _mpow(G: np.ndarray, k: int) -> np.ndarray:
    return np.linalg.matrix_power(G, k) if k else np.broadcast_to(np.eye(G.shape[-1]), G.shape)
