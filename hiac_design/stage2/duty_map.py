"""Mapping of the optimal duty cycle (Section 3.5), on the implementation model.

For each desired stiffness k_d* on a grid: the environment stiffness G_m from (61), the
LQR-optimal target (27) for that environment, J2 (60) of the implementation model for every α
on the grid j/N, and α* = argmin J2 over the *stable* α only (marginal and unstable duty
cycles are never chosen). This is Fig. 11(a) of the paper, computed on the linear
sampled-data implementation model (docs/models.md; the nominal model cannot do it, F5).

:func:`optimal_alpha` is the same choice for given axes and one target; for independent axes
it reports every axis' α* and the common α* (the α stable on every axis with the least total
J2), since the axes share one switching schedule.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .._validate import TIME_LIMIT, check_work, samples_per
from ..exceptions import ParameterError
from ..params import Adaptation, Environment
from ..stage1.lqr import solve_are_batch, target_from_gain
from ..stage1.model import stage1_model
from ..stage1.stiffness import environment_stiffness
from .implementation import AxisModel, Evaluation, evaluate_batch, simulate_loop
from .implementation.evaluator import ENVS_PER_CHUNK, join_evaluations
from .switched import DEFAULT_TOL, Verdict

__all__ = ["stable_argmin"]


def stable_argmin(alpha: np.ndarray, J2: np.ndarray, verdict: np.ndarray) -> np.ndarray:
    """α* per row of ``J2`` (rows x alphas): the least J2 over the *stable* α only; NaN
    where no α of a row is stable. The one rule every α* of the toolbox uses."""
    stable = np.asarray(verdict) == Verdict.STABLE
    best = np.argmin(np.where(stable, J2, np.inf), axis=-1)
    return np.where(stable.any(axis=-1), np.asarray(alpha)[best], np.nan)


def _evaluate(axes, *, alphas, horizon, tol):
    return evaluate_batch(axes, alphas, horizon=horizon, tol=tol)


def _one_dof(environment: Environment, adaptation: Adaptation, what: str) -> None:
    if environment.n != 1 or adaptation.n != 1:
        raise ParameterError(f"{what} is per axis; give a 1-DOF configuration",
                             parameter="environment")


def lqr_axes(environment: Environment, adaptation: Adaptation, axis: AxisModel,
             stiffness) -> list[AxisModel]:
    """``axis`` at each environment stiffness G_m, with that environment's LQR target (27).

    One batched, verified ARE solve for all of them (1-DOF). (22) is affine in G_m,
    A(k) = A(0) + k (A(1) − A(0)), and that is exact in floating point here: the difference
    has the single entry −H_t⁻¹.

    Parameters
    ----------
    environment : the environment (6); its stiffness is replaced.
    adaptation : the stage-1 weights (the LQR target of each environment).
    axis : the implementation model; its G_m and target are replaced.
    stiffness : the environment stiffnesses G_m (N/m).

    Returns
    -------
    list of AxisModel
        One per stiffness, each with its environment's LQR target (27).

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import lqr_axes, resolve
    >>> axes = lqr_axes(cfg.environment, cfg.adaptation, resolve(cfg).axes[0], [20.0, 1000.0])
    >>> [round(a.Kd, 2) for a in axes]
    [np.float64(154.36), np.float64(14.89)]
    """
    _one_dof(environment, adaptation, "the LQR target per environment")
    ke = np.atleast_1d(np.asarray(stiffness, dtype=float))
    m0, m1 = (stage1_model(environment.with_stiffness(k), adaptation) for k in (0, 1))
    A = m0.A + ke[:, None, None] * (m1.A - m0.A)
    rep = (len(ke), 1, 1)
    _, K, _ = solve_are_batch(A, np.tile(m0.B, rep), np.tile(m0.Q, rep), np.tile(m0.R, rep))
    Hd = float(adaptation.virtual_inertia[0, 0])
    Vinv = float(1.0 / adaptation.required("V")[0, 0]) if adaptation.p == 1 else None
    out = []
    for k, Kk in zip(ke, K, strict=True):
        if Vinv is None:
            Kd_ref = float(target_from_gain(Kk, virtual_inertia=Hd,
                                            V=adaptation.required("V")).reference_stiffness[0, 0])
        else:
            Kd_ref = Kk[0, 2] * Vinv
        out.append(axis.with_(Gm=float(k), Hd=Hd, Cd=-Kk[0, 0], Kd=-Kk[0, 1], Kd_ref=Kd_ref))
    return out


@dataclass(frozen=True, eq=False)
class DutyCycleChoice:
    """α* for given axes and target: J2 (60) over every α = j/N, stable α only.

    ``J2[i, j]`` is NaN where axis i is unstable at α_j (the cost does not exist);
    ``alpha_opt_per_axis[i]`` is NaN where no α is stable on axis i. ``alpha_opt`` is the
    common choice: the α stable on every axis with the least total J2.

    Attributes
    ----------
    alpha : the grid j/N.
    J2 : J2 (60), (axes, alphas), NaN where unstable.
    J2_raw : the finite-horizon sums, also where unstable.
    verdict : the verdicts, (axes, alphas), int8.
    alpha_opt : the common α*: stable on every axis with the least total J2 (NaN: none).
    alpha_opt_per_axis : α* of each axis on its own (NaN where none is stable).
    """

    alpha: np.ndarray                      # the grid j/N
    J2: np.ndarray                         # (axes, alphas)
    J2_raw: np.ndarray                     # finite-horizon sums, also where unstable
    verdict: np.ndarray                    # (axes, alphas), int8
    alpha_opt: float
    alpha_opt_per_axis: tuple[float, ...]

    @property
    def J2_total(self) -> np.ndarray:
        """Σ over axes (NaN where any axis is unstable)."""
        return self.J2.sum(axis=0)

    @property
    def stable(self) -> np.ndarray:
        """α stable on every axis."""
        return np.all(self.verdict == Verdict.STABLE, axis=0)


def optimal_alpha(axes: AxisModel | Sequence[AxisModel], *, horizon: float,
                  tol: float = DEFAULT_TOL) -> DutyCycleChoice:
    """α* over the grid j/N for the given axes (one target), by the exact evaluator.

    When no α is stable on every axis, ``alpha_opt`` is NaN (there is no α*; the verdicts
    say why).

    Parameters
    ----------
    axes : the implementation model of each axis (one target).
    horizon : the cost horizon of (60) (s).
    tol : the marginal band |ρ − 1| <= tol.

    Returns
    -------
    DutyCycleChoice
        J2 over every α = j/N and α* (NaN when none is stable on every axis).

    Examples
    --------
    >>> from hiac_design import default_config, resolve
    >>> axis = resolve(default_config()).axes[0]
    >>> from hiac_design import optimal_alpha
    >>> choice = optimal_alpha(axis, horizon=0.2)
    >>> 0.0 <= choice.alpha_opt <= 1.0
    True
    """
    axes = [axes] if isinstance(axes, AxisModel) else list(axes)
    N = axes[0].N
    grid = np.arange(N + 1) / N
    ev = evaluate_batch(axes, grid, horizon=horizon, tol=tol)
    stable = ev.verdict == Verdict.STABLE
    per_axis = tuple(float(a) for a in stable_argmin(grid, ev.J2, ev.verdict))
    common = stable.all(axis=0)
    total = np.where(common, ev.J2_raw.sum(axis=0), np.inf)
    best = float(grid[int(np.argmin(total))]) if common.any() else float("nan")
    return DutyCycleChoice(grid, ev.J2, ev.J2_raw, ev.verdict, best, per_axis)


@dataclass(frozen=True, eq=False)
class DutyMap:
    """J2 over (k_d*, α), its verdicts, and α* per k_d* (NaN where no α is stable).

    ``spectral_radius`` is exact (eigenvalues of the period maps) and computed on first access;
    the verdicts are already decided (see
    :func:`~hiac_design.stage2.implementation.evaluate_batch`).

    Attributes
    ----------
    desired_stiffness : the grid of k_d*.
    environment_stiffness : k_e of each k_d* by (61).
    alpha : the grid j/N.
    J2 : J2 (60) over (k_d*, α), NaN where unstable.
    verdict : the verdicts over (k_d*, α).
    alpha_opt : α* per k_d* (NaN where no α is stable).
    evaluation : the evaluation it was computed from (its period maps).
    """

    desired_stiffness: np.ndarray
    environment_stiffness: np.ndarray
    alpha: np.ndarray
    J2: np.ndarray               # NaN where unstable
    verdict: np.ndarray
    alpha_opt: np.ndarray
    evaluation: Evaluation = field(repr=False)

    @property
    def spectral_radius(self) -> np.ndarray:
        return self.evaluation.spectral_radius  # cached there

    def to_dict(self) -> dict[str, object]:
        """The grids, J2 (NaN where unstable), α* per k_d* and ρ."""
        return {"desired_stiffness": self.desired_stiffness,
                "environment_stiffness": self.environment_stiffness, "alpha": self.alpha,
                "J2": self.J2, "alpha_opt": self.alpha_opt,
                "spectral_radius": self.spectral_radius}

    def alpha_for(self, desired_stiffness: float) -> float:
        """α* at the grid point nearest to a desired stiffness."""
        i = int(np.argmin(np.abs(self.desired_stiffness - desired_stiffness)))
        return float(self.alpha_opt[i])

    def plot(self, *, axes=None, paper_points: dict[str, tuple[float, float]] | None = None):
        """Left: α* over k_d* (like Fig. 11(a)); right: log10 J2 with unstable cells marked."""
        import matplotlib.pyplot as plt

        if axes is None:
            _, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
        ax1, ax2 = axes
        ax1.step(self.desired_stiffness, self.alpha_opt, where="mid", label="α* (this model)")
        if paper_points:
            for name, (kd, a) in paper_points.items():
                ax1.plot(kd, a, "o", label=f"paper, {name}")
        ax1.set_xlabel("desired stiffness k_d* [N/m]")
        ax1.set_ylabel("optimal duty cycle α* [1]")
        ax1.set_ylim(-0.05, 1.05)
        ax1.legend(fontsize=8)
        ax1.set_title("mapping of the optimal duty cycle", fontsize=9)
        with np.errstate(divide="ignore"):
            logJ = np.log10(self.J2)
        mesh = ax2.pcolormesh(self.alpha, self.desired_stiffness, logJ, shading="auto")
        ax2.figure.colorbar(mesh, ax=ax2, label="log10 J2 [m²·s]")
        unstable = self.verdict != Verdict.STABLE
        if unstable.any():
            ax2.contourf(self.alpha, self.desired_stiffness, unstable.astype(float),
                         levels=[0.5, 1.5], colors="none", hatches=["xx"])
        ax2.plot(self.alpha_opt, self.desired_stiffness, "w.", ms=3)
        ax2.set_xlabel("duty cycle α [1]")
        ax2.set_ylabel("desired stiffness k_d* [N/m]")
        ax2.set_title("J2 (60); hatched: not stable (marginal or unstable)", fontsize=9)
        return axes


def duty_map(environment: Environment, adaptation: Adaptation, axis: AxisModel, *,
             desired_stiffness, horizon: float, alphas=None,
             tol: float = DEFAULT_TOL) -> DutyMap:
    """Compute the duty-cycle map (1-DOF).

    Parameters
    ----------
    environment, adaptation :
        The stage-1 setting: (61) and the LQR target of each environment use its weights.
    axis : AxisModel
        The implementation model; its environment stiffness and target are replaced per
        grid point.
    desired_stiffness : array_like
        Grid of k_d*.
    horizon : float
        Cost horizon of (60), a multiple of t_s.
    alphas : array_like, optional
        Duty cycles (default: every j/N); others are snapped to j/N.
    tol : float
        The marginal band |ρ − 1| <= tol.

    Returns
    -------
    DutyMap
        J2 over (k_d*, α), the verdicts and α* per k_d*.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import duty_map, resolve
    >>> m = duty_map(cfg.environment, cfg.adaptation, resolve(cfg).axes[0],
    ...     desired_stiffness=[100.0, 154.36], horizon=0.2)
    >>> m.J2.shape == (2, m.alpha.size)
    True
    """
    _one_dof(environment, adaptation, "the duty-cycle map")
    kd = np.atleast_1d(np.asarray(desired_stiffness, dtype=float))
    N = axis.N
    alphas = np.arange(N + 1) / N if alphas is None else np.atleast_1d(alphas)
    cells = float(kd.size) * len(alphas)
    # ~12 µs a cell (benchmarks/duty_map.py); the cost sums' and the maps' memory per cell
    samples = samples_per(horizon, axis.ts, name="horizon")
    seconds = cells * 1.2e-5 * max(1.0, samples / 2000)
    check_work(nbytes=cells * 8 * (4 + (axis.state_dim + 5) ** 2 / 8), seconds=seconds,
               what=f"the duty-cycle map of {kd.size} x {len(alphas)} cells over {samples} "
                    "samples",
               # the horizon is to blame where the cells alone would be quick
               parameter="cost.horizon" if seconds > TIME_LIMIT and
               cells * 1.2e-5 < TIME_LIMIT / 10 else "duty_map.desired_stiffness.points")
    Q2, R = float(adaptation.Q2[0, 0]), float(adaptation.R[0, 0])
    ke = np.array([environment_stiffness(k, Q2=Q2, R=R) for k in kd])
    axes = lqr_axes(environment, adaptation, axis, ke)
    from ..compute import chunk_size, current_executor, each

    if current_executor() is None:
        ev = evaluate_batch(axes, alphas, horizon=horizon, tol=tol)
    else:  # chunks of environments on the cluster, in whole groups of the evaluator's own
        size = chunk_size(48, multiple=ENVS_PER_CHUNK)
        ev = join_evaluations(each(_evaluate, [axes[i:i + size] for i in
                                               range(0, len(axes), size)],
                                   alphas=alphas, horizon=horizon, tol=tol,
                                   cells=size * len(alphas)))
    return DutyMap(kd, ke, ev.alpha, ev.J2, ev.verdict,
                   stable_argmin(ev.alpha, ev.J2, ev.verdict), ev)


@dataclass(frozen=True, eq=False)
class NonlinearDutyCycles:
    """α* from the nonlinear loop (the cross-check of docs/models.md) beside the linear α*.

    Attributes
    ----------
    desired_stiffness : the grid of k_d*.
    environment_stiffness : k_e of each k_d* by (61).
    alpha : the grid j/N.
    J2_mean : J2 of the nonlinear loop, mean over the seeds; NaN where the linear model is not
        stable.
    alpha_opt_nonlinear : α* of the nonlinear loop per k_d*.
    alpha_opt_linear : α* of the linear model per k_d*.
    seeds : the seeds of the force noise.
    """

    desired_stiffness: np.ndarray
    environment_stiffness: np.ndarray
    alpha: np.ndarray
    J2_mean: np.ndarray           # mean over seeds; NaN where the linear model is not stable
    alpha_opt_nonlinear: np.ndarray
    alpha_opt_linear: np.ndarray
    seeds: tuple[int, ...]


def nonlinear_duty_cycles(environment: Environment, adaptation: Adaptation, axis: AxisModel,
                          *, desired_stiffness, horizon: float, coulomb_friction: float,
                          force_noise_std: float, seeds=(0, 1, 2),
                          alphas=None) -> NonlinearDutyCycles:
    """α* with Coulomb friction and seeded force noise, averaged over ``seeds``.

    Only duty cycles the linear model finds stable are candidates (the nonlinear loop adds
    disturbances, not stability).

    Parameters
    ----------
    environment : the environment (6).
    adaptation : the stage-1 weights: (61) and the LQR target of each environment.
    axis : the implementation model; G_m and the target are replaced per k_d*.
    desired_stiffness : the grid of k_d*.
    horizon : the cost horizon of (60) (s).
    coulomb_friction : f_c (N).
    force_noise_std : σ_F of the measured force (N).
    seeds : the noise's seeds (J2 is averaged over them).
    alphas : the duty cycles (default every j/N).

    Returns
    -------
    NonlinearDutyCycles
        α* of the nonlinear loop beside the linear α*, per k_d*.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import nonlinear_duty_cycles, resolve
    >>> res = nonlinear_duty_cycles(cfg.environment, cfg.adaptation, resolve(cfg).axes[0],
    ...     desired_stiffness=[154.36], horizon=0.2, coulomb_friction=0.1, force_noise_std=0.1,
    ...     seeds=(0,), alphas=[0.0, 0.5, 1.0])
    >>> res.alpha_opt_linear.shape
    (1,)
    """
    lin = duty_map(environment, adaptation, axis, desired_stiffness=desired_stiffness,
                   horizon=horizon, alphas=alphas)
    J = np.full(lin.J2.shape, np.nan)
    for i, ax in enumerate(lqr_axes(environment, adaptation, axis, lin.environment_stiffness)):
        for j, a in enumerate(lin.alpha):
            if lin.verdict[i, j] != Verdict.STABLE:
                continue
            J[i, j] = np.mean([simulate_loop(ax, a, horizon=horizon,
                                             coulomb_friction=coulomb_friction,
                                             force_noise_std=force_noise_std, seed=s).J2
                               for s in seeds])
    best = np.nanargmin(np.where(np.isnan(J), np.inf, J), axis=1)
    return NonlinearDutyCycles(lin.desired_stiffness, lin.environment_stiffness, lin.alpha, J,
                               lin.alpha[best], lin.alpha_opt, tuple(seeds))
