"""Several task axes of one robot as one loop: the coupled implementation model.

The one-axis model (:mod:`.model`) reduces a robot to the mass the environment sees along its
axis. A controller runs on every task axis, and the robot couples them: under the computed
torque of the estimated model (:mod:`hiac_design.robots.base`) the task acceleration is

    ẍ = Λ⁻¹ Λ̂ v + Λ⁻¹ (F_e − F̂) − J H⁻¹ c_v J̄ ẋ,

so on the task axes, multiplied by the **apparent-mass matrix** M = (Λ⁻¹)⁻¹ (restricted to the
axes when they are a subset: M = ((Λ⁻¹)_SS)⁻¹),

    (M + H_m) ẍ = M̂ v − F̂ + W_z z − (C_m + B) ẋ − G_m x,   F_e = −(H_m ẍ + C_m ẋ + G_m x),

with M̂ = M (Λ⁻¹ Λ̂)_SS, B = M (J H⁻¹ c_v J̄)_SS (full matrices, off-diagonal terms kept) and the
environment's H_m, C_m, G_m diagonal: each axis its own (zero on an axis the environment does
not touch). For one axis this is the one-axis plant exactly (m = 1/(eᵀ Λ⁻¹ e), m̂, b).

Each axis keeps its own controller, gains, force sensor, delay line and filters (its
:class:`.model.AxisModel`); its command is the law's, with the estimated inertia the
coupling's: the law is affine in m̂ (F_c = m̂ v − F̂ for HIAC, m̂ v for the admittance rule's
joint loop, a force free of m̂ for the Cartesian impedance), so the plant's input is
F_c(0) + M̂ (F_c(1) − F_c(0)) with F_c(m̂) the law at that m̂.

The homogeneous loop of n axes has n S states (each axis' S of :func:`.period_maps`, axis by
axis); its period map is the product of the N per-sample maps, and ρ decides it as for one
axis. Not modelled: the pose's change over a period, the terms quadratic in q̇ and the
admittance rule's pseudo-inverse off its diagonal (each axis keeps its ``pinv_factor``, as the
robots run the rule).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ...exceptions import ParameterError
from ..switched import DEFAULT_TOL, Verdict, classify
from .maps import _Sample
from .model import AxisModel, snap_alpha

__all__ = []  # the flat API (hiac_design) lists its public names


def _square(value, n: int, name: str) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        raise ParameterError(f"must be a finite {n}x{n} matrix (one row per axis), got shape "
                             f"{a.shape}", parameter=name)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class CoupledAxes:
    """n task axes coupled by the robot (see the module notes).

    Parameters
    ----------
    axes : one :class:`AxisModel` per task axis: its controller, gains, environment (H_m,
        C_m, G_m: zero where the environment does not act) and measurements. Their own m,
        m̂, b are not read: the matrices are. They must share d, N, t_s, the reference's
        dimension and the conventions (one loop).
    mass : M, the apparent-mass matrix on these axes (n, n), symmetric positive definite.
    mass_estimate : M̂ = M (Λ⁻¹ Λ̂)_SS (n, n): what the computed torque applies per unit of v.
    friction : B (n, n), the viscous friction on these axes (the one-axis b on its diagonal
        for n = 1).
    names : the axes' names (for reports), e.g. ("x", "y", "z").
    """

    axes: tuple[AxisModel, ...]
    mass: np.ndarray
    mass_estimate: np.ndarray
    friction: np.ndarray
    names: tuple[str, ...] = ()

    def __post_init__(self):
        axes = tuple(self.axes)
        if not axes or not all(isinstance(a, AxisModel) for a in axes):
            raise ParameterError("give one AxisModel per task axis", parameter="axes")
        n = len(axes)
        key = axes[0].batch_key
        if any(a.batch_key != key for a in axes) or len({a.controller for a in axes}) > 1:
            raise ParameterError("the coupled axes must share the controller, d, N, t_s, the "
                                 "reference's dimension and the conventions (they are one "
                                 "loop)", parameter="axes")
        object.__setattr__(self, "axes", axes)
        M = _square(self.mass, n, "mass")
        if not np.allclose(M, M.T, rtol=1e-10, atol=0.0):
            raise ParameterError("the apparent-mass matrix must be symmetric",
                                 parameter="mass")
        if np.linalg.eigvalsh(0.5 * (M + M.T)).min() <= 0:
            raise ParameterError("the apparent-mass matrix must be positive definite (a "
                                 "singular pose has none)", parameter="mass")
        object.__setattr__(self, "mass", M)
        object.__setattr__(self, "mass_estimate", _square(self.mass_estimate, n,
                                                          "mass_estimate"))
        object.__setattr__(self, "friction", _square(self.friction, n, "friction"))
        names = tuple(str(s) for s in self.names) or tuple(f"axis {i}" for i in range(n))
        if len(names) != n:
            raise ParameterError(f"must give one name per axis ({n})", parameter="names")
        object.__setattr__(self, "names", names)

    @property
    def n(self) -> int:
        """The number of axes."""
        return len(self.axes)

    @property
    def state_dim(self) -> int:
        """n S: the homogeneous loop's states, axis by axis."""
        return self.n * self.axes[0].state_dim

    @classmethod
    def decoupled(cls, axes: Sequence[AxisModel], **kw) -> CoupledAxes:
        """The axes with diagonal matrices of their own m, m̂, b: n one-axis loops side by
        side (the reference the coupled model must reduce to)."""
        axes = tuple(axes)
        return cls(axes, np.diag([a.m for a in axes]), np.diag([a.mhat for a in axes]),
                   np.diag([a.b for a in axes]), **kw)


class _CoupledSample(_Sample):
    """One sample of n coupled axes: every row is over all axes' states side by side; the
    plant, its force and the computed torque mix the axes."""

    joint = True

    def __init__(self, coupled: CoupledAxes):
        axes = self.caxes = coupled.axes
        # the coupled plant first: the base reads the force sampled at t_k from it
        Hm, Cm, Gm = (np.diag([getattr(a, k) for a in axes]) for k in ("Hm", "Cm", "Gm"))
        Mti = self.Mti = np.linalg.inv(coupled.mass + Hm)
        self.C, self.G = Cm + coupled.friction, Gm
        # F_e = Fx x + Fv ẋ + Fu (u + W_z z), ẍ from the coupled plant
        self.Fx, self.Fv, self.Fu = -Gm + Hm @ Mti @ Gm, -Cm + Hm @ Mti @ self.C, -Hm @ Mti
        self.Mhat = coupled.mass_estimate
        super().__init__(list(axes))
        self.g0, self.g1 = {**self.gains, "mhat": 0.0}, {**self.gains, "mhat": 1.0}
        if self.a0.plant == "zoh":
            E = sla.expm(self._generator() * self.h)
            m = E.shape[0] - self.B
            self.Ej, self.Ejb = E[:m, :m], E[:m, m:]

    def _generator(self) -> np.ndarray:
        """The continuous generator of [x, ẋ, sensor states (by state, then axis), u]."""
        n, ns = self.B, self.ns
        m = n * (2 + ns)
        A = np.zeros((m + n, m + n))
        X, V, U = slice(0, n), slice(n, 2 * n), slice(m, m + n)
        A[X, V] = np.eye(n)
        A[V, X], A[V, V], A[V, U] = -self.Mti @ self.G, -self.Mti @ self.C, self.Mti
        if ns:
            w = np.diag(2.0 * np.pi * np.array([a.force_antialias_cutoff for a in self.caxes]))
            fe = np.zeros((n, m + n))
            fe[:, X], fe[:, V], fe[:, U] = self.Fx, self.Fv, self.Fu
            S1 = slice(2 * n, 3 * n)
            if ns == 1:
                A[S1] = w @ fe
                A[S1, S1] -= w
            else:  # s and s'/ω, as the one-axis sensor
                zeta = np.diag([a.force_antialias_damping for a in self.caxes])
                S2 = slice(3 * n, 4 * n)
                A[S1, S2] = w
                A[S2] = w @ fe
                A[S2, S1] -= w
                A[S2, S2] -= 2.0 * zeta @ w
        return A

    # rows are (axes, states): a coupling matrix mixes them by a matrix product
    def force(self, x, xv, fc):
        return self.Fx @ x + self.Fv @ xv + self.Fu @ (fc + self.wz)

    def accel(self, x, xv, fc):
        return self.Mti @ (fc + self.wz - self.C @ xv - self.G @ x)

    def plant_step(self, x, xv, sens, fc):
        if self.a0.plant == "zoh":
            Y = np.concatenate([x, xv, *sens], axis=0)
            Y = self.Ej @ Y + self.Ejb @ (fc + self.wz)
            n = self.B
            return Y[:n], Y[n:2 * n], [Y[(2 + j) * n:(3 + j) * n] for j in range(self.ns)]
        xv = xv + self.h * self.accel(x, xv, fc)
        return x + self.h * xv, xv, sens

    def law(self, x, xv, p, pv, tau, impedance: bool):
        args = (self.ref, tau, self.h, x, xv, p, pv, self.fhat, impedance)
        f0, _ = self.ctrl.command(self.g0, *args)
        f1, memo = self.ctrl.command(self.g1, *args)
        return f0 + self.Mhat @ (f1 - f0), memo


def coupled_sample_maps(coupled: CoupledAxes) -> tuple[np.ndarray, np.ndarray, int]:
    """G_imp, G_adm of the n axes' whole augmented state (n D, n D), axis by axis, and S.

    Parameters
    ----------
    coupled : the axes and their coupling.

    Returns
    -------
    (G_imp, G_adm, S) : the per-sample maps of the impedance and the admittance phase, and
        each axis' homogeneous loop size; axis i's D states (:func:`.sample_maps`) are rows
        and columns i D … (i + 1) D − 1.

    Examples
    --------
    >>> from hiac_design import CoupledAxes, default_config, resolve
    >>> ax = resolve(default_config()).axes[0]
    >>> M = np.array([[1.0, 0.3], [0.3, 1.5]])
    >>> c = CoupledAxes([ax, ax.with_(Hm=0.0, Cm=0.0, Gm=0.0)], M, 0.95 * M, np.zeros((2, 2)))
    >>> G_imp, G_adm, S = coupled_sample_maps(c)
    >>> G_imp.shape, S
    ((32, 32), 11)
    """
    s = _CoupledSample(coupled)
    n, D = s.B, s.D
    return (s.build(True).reshape(n * D, n * D), s.build(False).reshape(n * D, n * D), s.S)


def _homogeneous(coupled: CoupledAxes) -> tuple[np.ndarray, np.ndarray]:
    Gi, Ga, S = coupled_sample_maps(coupled)
    D = Gi.shape[0] // coupled.n
    idx = (np.arange(coupled.n)[:, None] * D + np.arange(S)[None, :]).ravel()
    return Gi[np.ix_(idx, idx)], Ga[np.ix_(idx, idx)]


def coupled_period_map(coupled: CoupledAxes, alpha: float) -> np.ndarray:
    """Ψ = G_adm^{N_a} G_imp^{N_i} of the homogeneous coupled loop, axis by axis.

    Parameters
    ----------
    coupled : the axes and their coupling.
    alpha : the duty cycle (snapped to j/N).

    Returns
    -------
    numpy.ndarray
        Ψ, (n S, n S): axis i's S loop states (:func:`.period_maps`) are rows and columns
        i S … (i + 1) S − 1.

    Examples
    --------
    One axis with its own m, m̂, b is the one-axis model:

    >>> from hiac_design import CoupledAxes, default_config, period_maps, resolve
    >>> ax = resolve(default_config()).axes[0]
    >>> Psi = coupled_period_map(CoupledAxes.decoupled([ax]), 0.5)
    >>> ref = period_maps(ax, [0.5])[0, 0]
    >>> bool(np.abs(Psi - ref).max() < 1e-9 * np.abs(ref).max())
    True
    """
    Gi, Ga = _homogeneous(coupled)
    N = coupled.axes[0].N
    _, Ni = snap_alpha(alpha, N)
    return np.linalg.matrix_power(Ga, N - Ni) @ np.linalg.matrix_power(Gi, Ni)


@dataclass(frozen=True, eq=False)
class CoupledResult:
    """ρ of the coupled loop at each duty cycle, and its verdict.

    Parameters
    ----------
    names : the axes' names.
    alpha : the duty cycles, snapped to j/N.
    spectral_radius : ρ of the homogeneous period map at each.
    verdict : stable, marginal (within ``tolerance`` of 1) or unstable, at each.
    dominant_share : (alphas, axes): each axis' share of the dominant mode's motion (of
        |·|² over the axis' x, ẋ, x_d, ẋ_d).
    tolerance : the marginal band.
    """

    names: tuple[str, ...]
    alpha: np.ndarray
    spectral_radius: np.ndarray
    verdict: tuple[Verdict, ...]
    dominant_share: np.ndarray   # (alphas, axes)
    tolerance: float

    def to_dict(self) -> dict:
        return {"axes": list(self.names), "alpha": self.alpha.tolist(),
                "spectral_radius": self.spectral_radius.tolist(),
                "verdict": [v.name.lower() for v in self.verdict],
                "dominant_share": {n: self.dominant_share[:, i].tolist()
                                   for i, n in enumerate(self.names)},
                "tolerance": self.tolerance}


def coupled_stability(coupled: CoupledAxes, alphas, *, tol: float = DEFAULT_TOL
                      ) -> CoupledResult:
    """ρ of the homogeneous coupled period map at every α, and its verdict.

    Parameters
    ----------
    coupled : the axes and their coupling.
    alphas : the duty cycles (each snapped to j/N).
    tol : the marginal band |ρ − 1| <= tol.

    Returns
    -------
    CoupledResult

    Examples
    --------
    The default axis in contact along X, a free axis Y, the mass coupled (0.3 kg off the
    diagonal), the estimate 95 % of it: at α = 1 the loop is unstable, its mode on X; at
    α = 0 and 0.5 stable, the slowest mode on the free axis.

    >>> from hiac_design import CoupledAxes, default_config, resolve
    >>> ax = resolve(default_config()).axes[0]
    >>> M = np.array([[1.0, 0.3], [0.3, 1.5]])
    >>> c = CoupledAxes([ax, ax.with_(Hm=0.0, Cm=0.0, Gm=0.0)], M, 0.95 * M,
    ...                 np.zeros((2, 2)), names=("X", "Y"))
    >>> res = coupled_stability(c, [0.0, 0.5, 1.0])
    >>> [v.name for v in res.verdict]
    ['STABLE', 'STABLE', 'UNSTABLE']
    >>> [res.names[int(np.argmax(s))] for s in res.dominant_share]
    ['Y', 'Y', 'X']
    """
    alphas = np.atleast_1d(np.asarray(alphas, dtype=float))
    Gi, Ga = _homogeneous(coupled)
    N, n, S = coupled.axes[0].N, coupled.n, coupled.axes[0].state_dim
    rho, share, snapped = np.empty(len(alphas)), np.empty((len(alphas), n)), []
    for j, a in enumerate(alphas):
        al, Ni = snap_alpha(float(a), N)
        snapped.append(al)
        Psi = np.linalg.matrix_power(Ga, N - Ni) @ np.linalg.matrix_power(Gi, Ni)
        lam, V = np.linalg.eig(Psi)
        k = int(np.argmax(np.abs(lam)))
        rho[j] = float(np.abs(lam[k]))
        # its motion (x, ẋ, x_d, ẋ_d): the held force and the force history are in newtons,
        # and an axis' command reaches the others' through M̂
        v = np.abs(V[:, k].reshape(n, S)) ** 2
        e = v[:, :4] if v[:, :4].sum() > 0 else v  # a mode of the forces alone: all states
        share[j] = e.sum(axis=1) / e.sum()
    verdict = tuple(classify(float(r), tol=tol) for r in rho)
    return CoupledResult(coupled.names, np.array(snapped), rho, verdict, share, tol)
