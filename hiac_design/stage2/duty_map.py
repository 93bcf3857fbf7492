"""Mapping of the optimal duty cycle (Section 3.5), on the implementation model.

For each desired stiffness k_d* on a grid: the environment stiffness k_e from (61), the
LQR-optimal target (27) for that environment, J2 (60) of the implementation model for every α
on the grid j/N, and α* = argmin J2 over the *stable* α only (marginal and unstable duty
cycles are never chosen). This is Fig. 11(a) of the paper, computed on the linear
sampled-data model of DESIGN.md 2.3 (see FINDINGS F5 for why the nominal model cannot do it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..exceptions import ParameterError
from ..params import Target
from ..stage1.lqr import lqr_target, solve_are_batch, target_from_gain
from ..stage1.model import stage1_model
from ..stage1.stiffness import environment_stiffness
from .implementation import Evaluation, axis_models, evaluate_batch
from .switched import DEFAULT_TOL, Verdict

__all__ = ["DutyMap", "NonlinearDutyCycles", "configured_alpha", "duty_map",
           "nonlinear_duty_cycles", "optimal_alpha"]


@dataclass(frozen=True, eq=False)
class DutyMap:
    """J2 over (k_d*, α), its verdicts, and α* per k_d* (NaN where no α is stable).

    ``spectral_radius`` is exact (eigenvalues of the period maps) and computed on first access;
    the verdicts are already decided (see
    :func:`~hiac_design.stage2.implementation.evaluate_batch`).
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


def duty_map(cfg: Config, *, desired_stiffness=None, alphas=None,
             tol: float = DEFAULT_TOL) -> DutyMap:
    """Compute the duty-cycle map (1-DOF: the X axis of the configuration).

    Parameters
    ----------
    desired_stiffness : array_like, optional
        Grid of k_d* (default: ``[duty_map]`` of the configuration).
    alphas : array_like, optional
        Duty cycles (default: every j/N); others are snapped to j/N.
    """
    if cfg.n != 1:
        raise ParameterError("the duty-cycle map is per axis; give a 1-DOF configuration",
                             parameter="environment")
    kd = (cfg.duty_map.desired_stiffness if desired_stiffness is None
          else np.atleast_1d(np.asarray(desired_stiffness, dtype=float)))
    N = cfg.samples_per_period
    alphas = np.arange(N + 1) / N if alphas is None else np.atleast_1d(alphas)
    Q2, R = float(cfg.adaptation.Q2[0, 0]), float(cfg.adaptation.R[0, 0])
    ke = np.array([environment_stiffness(k, Q2=Q2, R=R) for k in kd])
    # One batched, verified ARE solve for every environment of the map. (22) is affine in
    # G_m, A(k) = A(0) + k (A(1) − A(0)), and that is exact in floating point here: the
    # difference has the single entry −H_t⁻¹.
    m0, m1 = (stage1_model(cfg.environment.with_stiffness(k), cfg.adaptation) for k in (0, 1))
    A = m0.A + ke[:, None, None] * (m1.A - m0.A)
    rep = (len(ke), 1, 1)
    _, K, _ = solve_are_batch(A, np.tile(m0.B, rep), np.tile(m0.Q, rep), np.tile(m0.R, rep))
    base = axis_models(cfg, cfg.target or Target(1.0, 1.0, 1.0, 1.0))[0]
    Hd = float(cfg.adaptation.virtual_inertia[0, 0])
    Vinv = float(1.0 / cfg.adaptation.V[0, 0]) if cfg.adaptation.p == 1 else None
    axes = []
    for k, Kk in zip(ke, K, strict=True):
        t = target_from_gain(Kk, virtual_inertia=Hd, V=cfg.adaptation.V) if Vinv is None \
            else None
        Kd_ref = float(t.reference_stiffness[0, 0]) if t is not None else Kk[0, 2] * Vinv
        axes.append(base.with_(Gm=float(k), Hd=Hd, Cd=-Kk[0, 0], Kd=-Kk[0, 1], Kd_ref=Kd_ref))
    ev = evaluate_batch(axes, alphas, cfg.cost.horizon, tol=tol)
    stable = ev.verdict == Verdict.STABLE
    masked = np.where(stable, ev.J2, np.inf)
    best = np.argmin(masked, axis=1)
    alpha_opt = np.where(stable.any(axis=1), ev.alpha[best], np.nan)
    return DutyMap(kd, ke, ev.alpha, ev.J2, ev.verdict, alpha_opt, ev)


@dataclass(frozen=True, eq=False)
class NonlinearDutyCycles:
    """α* from the nonlinear loop (DESIGN.md 2.4) beside the linear map's α*."""

    desired_stiffness: np.ndarray
    environment_stiffness: np.ndarray
    alpha: np.ndarray
    J2_mean: np.ndarray           # mean over seeds; NaN where the linear model is not stable
    alpha_opt_nonlinear: np.ndarray
    alpha_opt_linear: np.ndarray
    seeds: tuple[int, ...]


def nonlinear_duty_cycles(cfg: Config, desired_stiffness, *, seeds=(0, 1, 2),
                          alphas=None) -> NonlinearDutyCycles:
    """α* with Coulomb friction and seeded force noise, averaged over ``seeds``.

    Only duty cycles the linear model finds stable are candidates (the nonlinear loop adds
    disturbances, not stability).
    """
    from .implementation import simulate_loop

    lin = duty_map(cfg, desired_stiffness=desired_stiffness, alphas=alphas)
    im = cfg.implementation
    J = np.full(lin.J2.shape, np.nan)
    for i, ke in enumerate(lin.environment_stiffness):
        env = cfg.environment.with_stiffness(ke)
        target = lqr_target(env, cfg.adaptation, crosscheck=False).target.as_target()
        axis = axis_models(cfg, target, environment_stiffness=ke)[0]
        for j, a in enumerate(lin.alpha):
            if lin.verdict[i, j] != Verdict.STABLE:
                continue
            J[i, j] = np.mean([simulate_loop(axis, a, cfg.cost.horizon,
                                             coulomb=im.coulomb_friction,
                                             noise_std=im.force_noise_std, seed=s).J2
                               for s in seeds])
    best = np.nanargmin(np.where(np.isnan(J), np.inf, J), axis=1)
    return NonlinearDutyCycles(lin.desired_stiffness, lin.environment_stiffness, lin.alpha, J,
                               lin.alpha[best], lin.alpha_opt, tuple(seeds))


def optimal_alpha(cfg: Config, target: Target, *, tol: float = DEFAULT_TOL):
    """α* for the configured environment and a given target: (α*, α grid, J2, verdicts).

    J2 (60) over every α = j/N by the exact evaluator; α* minimises it over the stable α only.
    Raises :class:`~hiac_design.exceptions.ParameterError` when no α is stable.
    """
    axis = axis_models(cfg, target)[0]
    N = axis.N
    grid = np.arange(N + 1) / N
    ev = evaluate_batch([axis], grid, cfg.cost.horizon, tol=tol)
    stable = ev.verdict[0] == Verdict.STABLE
    if not stable.any():
        raise ParameterError("no duty cycle is stable for this target and environment",
                             parameter="switching.duty_cycle")
    J = np.where(stable, ev.J2[0], np.inf)
    return float(grid[int(np.argmin(J))]), grid, ev.J2_raw[0], ev.verdict[0]


def configured_alpha(cfg: Config, target: Target, alpha: float | str | None = None) -> float:
    """The duty cycle to evaluate: ``alpha`` if given, else ``[switching] duty_cycle``;
    ``"optimal"`` means α* for this target and the configured environment."""
    a = cfg.switching.duty_cycle if alpha is None else alpha
    return optimal_alpha(cfg, target)[0] if a == "optimal" else float(a)
