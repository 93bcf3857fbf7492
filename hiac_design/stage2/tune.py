"""Gain tuning: inner-loop gains (L_p, L_v) for the worst-case cost J2 (60) over a stiffness range.

By a direct search on the exact evaluator and casadi/IPOPT with exact derivatives.

For every environment stiffness G_m the target is the LQR-optimal one (27) and α is that
environment's α* from its duty-cycle map (a discrete choice, so the worst case over the range
is piecewise smooth in the gains). Three stages:

1. a coarse log-spaced grid of (L_p, L_v), each point judged by the exact evaluator on the
   check grid of environments;
2. a Nelder–Mead direct search on log10 (L_p, L_v) of that exact worst case (inf where an
   environment has no stable α), from the best grid point. It compares exact costs only, and
   those agree between machines to round-off, so its optimum does not depend on the BLAS
   kernel the run happens to use;
3. IPOPT rounds inside a trust box of ±0.25 decades around it. Within a round α_e is fixed
   and IPOPT solves

       min t  over (log10 L_p, log10 L_v, t)
       s.t.   log J2_e(L_p, L_v) <= t                           for every environment e,
              2^-K log ‖Ψ_e^(2^K)‖_F <= log(1 − margin)         (a smooth sufficient
                                                                  condition for ρ(Ψ_e) < 1)

   with exact first and second derivatives: the per-sample maps are affine in (L_p, L_v)
   (G = G0 + L_p G_p + L_v G_v, the three read off the exact evaluator), and J2 is built
   from them in casadi from the same period map and error rows as the exact evaluator, in
   log space (the state normalised every period), so it is finite at every point, unstable
   ones included. An exchange method handles the worst case: after a round, the worst
   environment of the check grid joins the design ones. A round's gains are kept only where
   the exact evaluator finds them better on the check grid.

The problem has several local minima along the stability boundary a few tenths of a percent
apart: IPOPT started far from them, or through a J2 that overflowed to inf, picked one by the
round-off of its path. The result is re-evaluated by the exact evaluator (eigenvalues for ρ,
not the surrogate) on the check grid, against the paper's L_p = 1e6, L_v = 500 at their own
best α.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._deprecation import regrouped
from .._json import fields_dict
from .._progress import bar as tqdm
from .._validate import as_count, check_work, samples_per
from ..exceptions import ParameterError, SolverError
from ..grids import Grids
from ..params import Adaptation, Environment
from ._tune_ipopt import ipopt_round
from .duty_map import lqr_axes
from .implementation import AxisModel, evaluate_batch
from .sweeps import stiffness_grid
from .switched import Verdict

__all__ = []

# TuneSearch's fields, 0.1's keywords of tune_inner_loop
_SEARCH_KEYWORDS = ("design_points", "check_points", "coarse", "rounds", "margin", "Lp_bounds",
                    "Lv_bounds")
_TRUST = 0.25    # IPOPT's box around the direct search's optimum, in decades of each gain


@dataclass(frozen=True)
class TuneSearch:
    """How :func:`tune_inner_loop` searches: its grids, rounds and bounds.

    Attributes
    ----------
    design_points : the environments IPOPT sees (after the Nelder–Mead direct search).
    check_points : the environments the result is judged on.
    coarse : the coarse start grid's points per gain (0: start from the baseline).
    rounds : IPOPT rounds at most; after each, the worst environment of the check grid joins
        the design ones unless they already bound it.
    margin : IPOPT's stability constraint at the design environments: the smooth bound of
        ρ(Ψ) (see the module notes) at most 1 − margin.
    Lp_bounds, Lv_bounds : the gains' bounds.
    """

    design_points: int = Grids.tune_design
    check_points: int = Grids.tune_check
    coarse: int = Grids.tune_coarse
    rounds: int = 3
    margin: float = 2e-3
    Lp_bounds: tuple[float, float] = (1e2, 1e7)
    Lv_bounds: tuple[float, float] = (1.0, 2000.0)


def _search(search, **old) -> TuneSearch:
    return replace(search or TuneSearch(), **old)


@dataclass(frozen=True, eq=False)
class TuneResult:
    """Inner-loop gains tuned for the worst-case J2 (60) over a stiffness range.

    Attributes
    ----------
    Lp, Lv : the tuned inner-loop gains.
    environment_stiffness : the dense evaluation grid of k_e.
    alpha : α* per environment at the tuned gains.
    J2 : J2 at α* per environment (tuned).
    worst_J2 : the worst J2 over the grid (tuned).
    baseline_alpha : α* per environment at the baseline gains.
    baseline_J2 : J2 at α* per environment (baseline).
    baseline_worst_J2 : the worst J2 over the grid (baseline).
    spectral_radius : ρ at α* per environment (tuned).
    all_stable : whether every environment is stable at the tuned gains.
    ipopt_status : IPOPT's return status (or "coarse grid …").
    rounds : the design-grid rounds run.
    period : the switching period δ the gains are tuned for.
    """
    Lp: float
    Lv: float
    environment_stiffness: np.ndarray     # the dense evaluation grid
    alpha: np.ndarray                     # α* per environment at the tuned gains
    J2: np.ndarray                        # J2 at α* per environment (tuned)
    worst_J2: float
    baseline_alpha: np.ndarray
    baseline_J2: np.ndarray
    baseline_worst_J2: float
    spectral_radius: np.ndarray           # ρ at α* per environment (tuned)
    all_stable: bool
    ipopt_status: str
    rounds: int
    period: float = float("nan")          # the switching period δ the gains are tuned for

    @property
    def improvement(self) -> float:
        """baseline_worst_J2 / worst_J2 (> 1: the tuned gains are better)."""
        return self.baseline_worst_J2 / self.worst_J2

    @property
    def usable(self) -> bool:
        """Every environment stable and the gains from a solve that succeeded (IPOPT's
        success or acceptable level, the direct search's convergence, or the coarse grid's
        own optimum): gains from a solver run that did not succeed are not tuned gains."""
        return self.all_stable and (self.ipopt_status.startswith(("coarse grid",
                                                                  "direct search (Nelder-Mead;"))
                                    or self.ipopt_status in ("Solve_Succeeded",
                                                             "Solved_To_Acceptable_Level"))

    def to_dict(self) -> dict:
        """Every field, the improvement and whether the result is usable."""
        return fields_dict(self, include=("improvement", "usable"))


def worst_case(environment: Environment, adaptation: Adaptation, axis: AxisModel, stiffness,
               *, Lp: float, Lv: float, horizon: float):
    """(α*, J2 at α*, ρ at α*) per environment by the exact evaluator, for gains (L_p, L_v).

    Each environment has its LQR target (27); α* and J2 are NaN where no α is stable.

    Parameters
    ----------
    environment : the environment (6); its stiffness is replaced.
    adaptation : the stage-1 weights.
    axis : the rest of the implementation model.
    stiffness : the environment stiffnesses (N/m).
    Lp, Lv : the inner-loop gains evaluated.
    horizon : the cost horizon of (60) (s).

    Returns
    -------
    tuple of numpy.ndarray
        (α*, J2 at α*, ρ at α*) per environment; NaN where no α is stable.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import resolve, worst_case
    >>> a, J2, rho = worst_case(cfg.environment, cfg.adaptation, resolve(cfg).axes[0], [20.0,
    ...     1000.0], Lp=1e6, Lv=500.0, horizon=0.2)
    >>> bool(np.all(rho < 1))
    True
    """
    axes = [a.with_(Lp=Lp, Lv=Lv) for a in lqr_axes(environment, adaptation, axis, stiffness)]
    N = axes[0].N
    ev = evaluate_batch(axes, np.arange(N + 1) / N, horizon=horizon)
    stable = ev.verdict == Verdict.STABLE
    J = np.where(stable, ev.J2, np.inf)
    j = np.argmin(J, axis=1)
    rows = np.arange(len(axes))
    ok = stable.any(axis=1)
    return (np.where(ok, ev.alpha[j], np.nan), np.where(ok, ev.J2[rows, j], np.nan),
            ev.spectral_radius[rows, j])


def _worst(J: np.ndarray) -> float:
    """The worst cost of a set; inf when one of them does not exist (for comparisons)."""
    return float(np.max(J)) if np.all(np.isfinite(J)) else float("inf")


def _coarse_worst(gains, *, environment, adaptation, axis, stiffness, horizon) -> float:
    """The worst J2 over ``stiffness`` of one coarse candidate (L_p, L_v)."""
    return _worst(worst_case(environment, adaptation, axis, stiffness, Lp=gains[0],
                             Lv=gains[1], horizon=horizon)[1])


def _direct_search(cost, x0, f0: float, bounds, *, progress: bool):
    """Nelder–Mead on log10 (L_p, L_v) of the exact worst-case J2 (inf where unstable).

    Returns (log10 gains, their worst J2, status). It compares exact costs only, which agree
    between machines to round-off, so its optimum does not depend on the BLAS kernel (IPOPT's
    path does: it reads derivatives through a surrogate that ripples near the boundary).
    """
    from scipy.optimize import minimize

    if not np.isfinite(f0):
        return np.asarray(x0, dtype=float), f0, "coarse grid (no stable start to search from)"
    bar = tqdm(desc="tune: direct search", disable=not progress, leave=False)

    def f(z):
        bar.update()
        w = cost(np.asarray(z, dtype=float))
        return float(np.log(w)) if np.isfinite(w) else np.inf

    # the simplex's first step: 0.1 decade per gain (a tenth of the coarse grid's scale)
    x0 = np.asarray(x0, dtype=float)
    simplex = np.vstack([x0, x0 + 0.1 * np.eye(2)])
    simplex = np.clip(simplex, [b[0] for b in bounds], [b[1] for b in bounds])
    res = minimize(f, x0, method="Nelder-Mead", bounds=bounds, options={
        "initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-6, "maxfev": 400})
    bar.close()
    if not np.isfinite(res.fun) or float(np.exp(res.fun)) >= f0:
        return x0, f0, "coarse grid (the direct search did not improve on it)"
    return np.asarray(res.x, dtype=float), float(np.exp(res.fun)), (
        "direct search (Nelder-Mead; IPOPT did not improve on it)" if res.success
        else f"direct search (Nelder-Mead stopped: {res.message})")


def _coarse_start(candidates, *, environment, adaptation, axis, check, horizon, progress):
    """The coarse start on the check grid: (its worst J2, log10 gains) of the first least
    (the baseline first); one task per candidate on a cluster."""
    from ..compute import each

    ws = each(_coarse_worst, candidates, environment=environment, adaptation=adaptation,
              axis=axis, stiffness=check, horizon=horizon, cells=len(check),
              desc="tune: coarse grid" if progress else None)
    best, x = np.inf, np.log10(np.array(candidates[0], dtype=float))
    for (Lp0, Lv0), w in zip(candidates, ws, strict=True):
        if w < best:
            best, x = w, np.log10([Lp0, Lv0])
    return best, x


def _checked(environment, axis, *, stiffness, horizon, coarse, check_points, design_points,
             rounds) -> tuple[float, float, int]:
    """The tuning's input refused before any work, each by its key; the range's ends and the
    coarse grid's size."""
    if environment.n != 1:
        raise ParameterError("tuning is per axis; give a 1-DOF configuration",
                             parameter="environment")
    if axis.substeps != 1 or axis.plant == "rk4":
        # The casadi model rests on per-sample maps affine in (L_p, L_v); M controller
        # evaluations per sample, or RK4's nested ones, make them polynomial.
        raise ParameterError(
            "tuning needs per-sample maps affine in L_p, L_v, which holds for "
            "controller_substeps = 1 and plant = zoh or semi-implicit-euler only; tune under "
            "one of those and check the result with cost or signoff under yours",
            parameter="implementation.plant" if axis.plant == "rk4"
            else "implementation.controller_substeps")
    if axis.Wz is not None and np.any(np.asarray(axis.Wz) != 0):
        raise ParameterError("the tuner's model has no disturbance force; tune with "
                             "disturbance_force = 0 and check the gains with cost or signoff "
                             "under yours", parameter="implementation.disturbance_force")
    lo, hi = (float(v) for v in stiffness)
    if not (0 < lo <= hi and np.isfinite(hi)):
        raise ParameterError("needs 0 < LOW <= HIGH", parameter="environment_stiffness")
    coarse = as_count(coarse, name="coarse (--coarse)", low=0)
    for name, v in (("check_points (--check-points)", check_points),
                    ("design_points (--design-points)", design_points)):
        as_count(v, name=name, low=1)
    samples = samples_per(horizon, axis.ts, name="horizon")
    per_env = 4e-4 * max(1.0, samples / 2000)  # s to evaluate one environment, ~0.4 ms at 2 s
    per_point = 8.0 * (axis.state_dim + 5) ** 2 * (axis.N + 1) * 4  # B: one environment's maps
    check_work(nbytes=check_points * per_point, seconds=60 * check_points * per_env,
               what=f"tuning judged on {check_points} environments",
               parameter="check_points (--check-points)")
    check_work(nbytes=design_points * per_point, seconds=rounds * design_points * 60 * per_env,
               what=f"IPOPT's problem over {design_points} design environments",
               parameter="design_points (--design-points)")
    check_work(seconds=coarse ** 2 * check_points * per_env,
               what=f"the coarse start grid of {coarse} x {coarse} gains",
               parameter="coarse (--coarse)")
    return lo, hi, coarse


@regrouped("search", _SEARCH_KEYWORDS, _search,
           hint="search=TuneSearch(design_points=..., check_points=..., ...)")
def tune_inner_loop(environment: Environment, adaptation: Adaptation, axis: AxisModel, *,
                    horizon: float, stiffness: tuple[float, float] = (20.0, 1000.0),
                    search: TuneSearch | None = None, baseline=(1e6, 500.0),
                    progress: bool = False) -> TuneResult:
    """Tune (L_p, L_v) for the worst-case J2 over the stiffness range (1-DOF).

    Every environment G_m of the range has its LQR target (27) and its own α*; ``axis``
    gives the rest of the implementation model (its gains are the ones replaced). The
    problem is not convex, so IPOPT starts from the best point of a coarse log-spaced
    ``coarse`` x ``coarse`` grid of (L_p, L_v) (evaluated exactly), or from ``baseline``
    (the paper's gains) if that is better. ``progress``: bars on stderr (tqdm) over the
    coarse grid and the IPOPT rounds.

    Parameters
    ----------
    environment : the environment (6); its stiffness is replaced over the range.
    adaptation : the stage-1 weights (the LQR target of each environment).
    axis : the rest of the implementation model (its L_p, L_v are replaced).
    horizon : the cost horizon of (60) (s).
    stiffness : the stiffness range [k_min, k_max] (N/m).
    search : the grids, rounds and bounds (:class:`TuneSearch`; default: its defaults).
        0.1's keywords of its fields (``design_points=``, ...) warn and still work.
    baseline : the gains compared with (the paper's).
    progress : bars on stderr.

    Returns
    -------
    TuneResult
        The tuned gains with their worst-case J2 beside the baseline's; usable says whether they may
        be used.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import resolve, tune_inner_loop
    >>> from hiac_design import TuneSearch
    >>> r = tune_inner_loop(cfg.environment, cfg.adaptation, resolve(cfg).axes[0], horizon=0.1,
    ...     stiffness=(100.0, 200.0),
    ...     search=TuneSearch(design_points=1, check_points=2, rounds=1, coarse=0))
    >>> r.all_stable, r.worst_J2 <= r.baseline_worst_J2 * (1 + 1e-9)
    (True, True)
    """
    import casadi as ca

    sr = search or TuneSearch()
    design_points, check_points, coarse, rounds = (sr.design_points, sr.check_points,
                                                   sr.coarse, sr.rounds)
    margin, Lp_bounds, Lv_bounds = sr.margin, sr.Lp_bounds, sr.Lv_bounds
    lo, hi, coarse = _checked(environment, axis, stiffness=stiffness, horizon=horizon,
                              coarse=coarse, check_points=check_points,
                              design_points=design_points, rounds=rounds)
    design = list(stiffness_grid(lo, hi, design_points))
    check = stiffness_grid(lo, hi, check_points)

    def worst(ks, Lp, Lv):
        return worst_case(environment, adaptation, axis, ks, Lp=Lp, Lv=Lv, horizon=horizon)

    candidates = [tuple(baseline)] + [
        (a, b) for a in np.geomspace(*Lp_bounds, coarse) for b in np.geomspace(*Lv_bounds, coarse)]
    best, x = _coarse_start(candidates, environment=environment, adaptation=adaptation,
                            axis=axis, check=check, horizon=horizon, progress=progress)
    log_bounds = [tuple(np.log10(b)) for b in (Lp_bounds, Lv_bounds)]
    x, best, best_status = _direct_search(lambda z: _worst(worst(check, *(10 ** z))[1]), x,
                                          best, log_bounds, progress=progress)
    done = 0
    # Exchange method for the semi-infinite minimax: optimise on the design environments, add
    # the check grid's worst if it is worse. IPOPT refines inside a trust box: local minima along
    # the stability boundary lie tenths of a percent apart (a free step picks one by round-off).
    box = [(max(lo_, x0 - _TRUST), min(hi_, x0 + _TRUST))
           for (lo_, hi_), x0 in zip(log_bounds, x, strict=True)]
    for done in tqdm(range(1, rounds + 1), desc="tune: IPOPT rounds",  # noqa: B007
                     disable=not progress, leave=False):
        alphas, _, _ = worst(design, 10 ** x[0], 10 ** x[1])
        if np.any(~np.isfinite(alphas)):
            raise SolverError("no stable duty cycle for some design environment at the "
                              "starting gains; start from stabilising gains", parameter="tune")
        x_new, status = ipopt_round(ca, horizon, lqr_axes(environment, adaptation, axis, design),
                                     alphas, x, margin, box)
        _, J_check, _ = worst(check, 10 ** x_new[0], 10 ** x_new[1])
        worst_check = _worst(J_check)
        if worst_check < best:  # keep the best gains seen, judged on the check grid
            best, x, best_status = worst_check, x_new, status
        _, J_design, _ = worst(design, 10 ** x_new[0], 10 ** x_new[1])
        k_worst = float(check[int(np.argmax(np.where(np.isfinite(J_check), J_check, np.inf)))])
        if worst_check <= 1.01 * _worst(J_design) or k_worst in design:
            break
        design.append(k_worst)
    Lp, Lv = float(10 ** x[0]), float(10 ** x[1])
    a_t, J_t, r_t = worst(check, Lp, Lv)
    a_b, J_b, _ = worst(check, float(baseline[0]), float(baseline[1]))
    return TuneResult(Lp=Lp, Lv=Lv, environment_stiffness=check, alpha=a_t, J2=J_t,
                      worst_J2=float(np.max(J_t)), baseline_alpha=a_b, baseline_J2=J_b,
                      baseline_worst_J2=float(np.max(J_b)), spectral_radius=r_t,
                      all_stable=bool(np.all(np.isfinite(J_t))), ipopt_status=best_status,
                      rounds=done, period=axis.N * axis.ts)


def _tune_at(axis, *, environment, adaptation, **kwargs):
    return tune_inner_loop(environment, adaptation, axis, **kwargs)


def tune_with_period(environment: Environment, adaptation: Adaptation, axis: AxisModel, *,
                     periods, horizon: float, **kwargs) -> TuneResult:
    """Tune (L_p, L_v) for each switching period δ in ``periods`` and keep the best.

    δ changes the model's dimension (N = δ/t_s), so it is searched over the given candidates
    (each a multiple of t_s) rather than by IPOPT. The baseline is the paper's gains at the
    period of ``axis``, each environment at its own best α.

    Parameters
    ----------
    environment : the environment (6).
    adaptation : the stage-1 weights.
    axis : the rest of the implementation model.
    periods : the candidate switching periods δ (s), multiples of t_s.
    horizon : the cost horizon of (60) (s).
    kwargs : passed on to tune_inner_loop.

    Returns
    -------
    TuneResult
        The best period's tuned gains (its period field says which).

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import resolve, tune_with_period
    >>> from hiac_design import TuneSearch
    >>> r = tune_with_period(cfg.environment, cfg.adaptation, resolve(cfg).axes[0], periods=[0.01,
    ...     0.02], horizon=0.1, stiffness=(100.0, 200.0),
    ...     search=TuneSearch(design_points=1, check_points=2, rounds=1, coarse=0))
    >>> r.period in (0.01, 0.02)
    True
    """
    from dataclasses import replace as dc_replace

    if not len(periods):
        raise ParameterError("give at least one switching period", parameter="periods")
    from ..compute import current_executor, each

    # one tuning per period: one task each on a cluster (each runs in its worker's process,
    # its bars off: a worker has no terminal; the cluster's own bar counts the periods)
    if current_executor() is not None:
        kwargs = {**kwargs, "progress": False}
    results = each(_tune_at, [axis.with_(N=samples_per(float(dl), axis.ts, name="--periods"))
                              for dl in periods], environment=environment,
                   adaptation=adaptation, horizon=horizon, **kwargs)
    best = min(results, key=lambda r: _worst(np.atleast_1d(r.worst_J2)))
    base = kwargs.get("baseline", (1e6, 500.0))
    a_b, J_b, _ = worst_case(environment, adaptation, axis, best.environment_stiffness,
                             Lp=float(base[0]), Lv=float(base[1]), horizon=horizon)
    return dc_replace(best, baseline_alpha=a_b, baseline_J2=J_b,
                      baseline_worst_J2=float(np.max(J_b)))
