"""Passivity of the sampled loop seen from the environment: stable with every passive one.

The port is the robot side of the contact: force F in (the environment's force on the robot),
velocity v out. If it is passive — ∫ F v dt bounded below for every input — the loop is
stable with every passive environment (Colgate & Schenkel 1997), not only with the
mass–spring–dampers of a stiffness range.

**The exact test.** A sampled loop is periodic, so its port is a harmonic operator: the
velocity at frequency ω + k ω_s depends on the input at every ω + l ω_s through the sampler.
For a robot axis G(s) = 1/(m s + b) under a zero-order-held controller that reads samples of
the *position* only, Colgate & Schenkel (1997, Theorem 1) reduce passivity to one scalar
condition: passive if and only if

    b >= b_req(ω) = (T/2) Re{(1 − e^{−jωT}) H(e^{jωT})} / (1 − cos ωT)   for 0 < ω <= π/T,

with F_c = −H(z) x_k the controller (delays included as z^{−d}); the robot's mass drops out.
:func:`position_port` computes b_req on a dense grid refined by a bounded scalar search, so
the margin b − max b_req changes sign at the boundary to ~1e-9 relative. (The test suite
checks it against Colgate's closed form b > K T/2 + |B| for the virtual wall
K + B(1 − z⁻¹)/T, and against an independent computation: the harmonic operator written
out, diagonal plus rank two, summed over thousands of harmonics.)

**Why the implementation model's port is never passive.** The HIAC controller reads the
velocity ẋ_k and the force F_e,k *as samples*. A sample is an instant: a force pulse just
before t_k that gives the mass a velocity V and takes it back right after costs the
environment no net energy as its width goes to zero, yet the controller answers V with a
force held over the whole sample. That force does work the environment can take, without
bound as V grows. In the harmonic operator this is a sampled channel whose weight does not
decay fast enough. Relative to the plant's own dissipation Re G(jω) ~ b/(m²ω²), the sum
Σ |M(j(ω + k ω_s))|² / Re G(j(ω + k ω_s)) diverges: for the velocity M = G, and for the
force M = 1. Position (M = G/s) converges. So any loop that feeds back an instantaneous
velocity or force sample is not passive, and its margin does not exist. HIAC feeds back
both (C_d ẋ and F̂ in the impedance phase, L_v ẋ and F̂ in the admittance phase).
:func:`implementation_port` says so, names the channels and their gains, and shows a
passive environment that destabilises the loop: the softest spring on a log grid up to
10⁸ N/m for which ρ >= 1. Real sensors have bandwidth: a finite margin needs the
measurement modelled (velocity by position differences, the force through an
anti-aliasing filter of second order or more). That is a change to the implementation model
this module does not make.

References
----------
J. E. Colgate, G. G. Schenkel, "Passivity of a class of sampled-data systems: application to
haptic interfaces", J. Robotic Systems 14(1), 1997.
T. Hulin, A. Albu-Schäffer, G. Hirzinger, "Passivity and stability boundaries for haptic
systems with time delay", IEEE Trans. Control Systems Technology 22(4), 2014.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._validate import as_count, as_scalar
from ..exceptions import ParameterError
from .switched import DEFAULT_TOL

__all__ = ["PassivityResult", "implementation_port", "position_port", "virtual_wall",
           "zwidth_map"]

THETA_MIN = 1e-7  # rad: b_req is continuous at ω → 0 (0/0 in the raw form); start just above


@dataclass(frozen=True, eq=False)
class PassivityResult:
    """Passivity of a port: ``margin`` = b − max_ω b_req(ω) in N·s/m (None where it does not
    exist), the frequency [rad/s] where the bound is attained, and why."""

    passive: bool
    verdict: str              # "passive", "marginal" (within tol of the boundary) or "not passive"
    margin: float | None
    frequency: float | None
    damping: float            # the robot's physical damping b
    required_damping: float | None
    reason: str
    omega: np.ndarray | None = field(default=None, repr=False)
    b_required: np.ndarray | None = field(default=None, repr=False)
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"passive": self.passive, "verdict": self.verdict, "margin": self.margin,
                "frequency": self.frequency, "damping": self.damping,
                "required_damping": self.required_damping, "reason": self.reason,
                **self.extra}

    def plot(self, *, ax=None):
        """b_req(ω) against the physical damping b (the port is passive where b is above it)."""
        import matplotlib.pyplot as plt

        if self.omega is None:
            raise ParameterError("this result has no frequency curve (" + self.reason + ")",
                                 parameter="plot")
        if ax is None:
            _, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(self.omega, self.b_required, label="required damping b_req(ω)")
        ax.axhline(self.damping, color="k", ls="--", label=f"b = {self.damping:g} N·s/m")
        ax.set_xlabel("ω [rad/s]")
        ax.set_ylabel("N·s/m")
        ax.legend()
        return ax


def _weight(theta: np.ndarray, T: float) -> np.ndarray:
    """w(θ) with b_req = Re{w H(e^{jθ})}: (T/2)(1 − e^{−jθ})/(1 − cos θ) written as
    (T/2) j e^{−jθ/2} / sin(θ/2), which does not cancel near θ = 0."""
    return (T / 2) * 1j * np.exp(-0.5j * theta) / np.sin(theta / 2)


def _verdict(margin: float, scale: float, tol: float) -> str:
    if abs(margin) <= tol * max(scale, 1e-300):
        return "marginal"
    return "passive" if margin > 0 else "not passive"


def position_port(H: Callable[[np.ndarray], np.ndarray], *, damping: float,
                  sample_time: float, points: int = 2049,
                  tol: float = DEFAULT_TOL) -> PassivityResult:
    """Passivity of a robot axis (any mass, physical damping ``damping``) under a held
    controller F_c = −H(z) x_k on position samples (Colgate–Schenkel's condition, exact).

    ``H`` maps an array of z on the unit circle to H(z) (delays as powers of z⁻¹). The bound
    b_req(ω) is evaluated at ``points`` frequencies in (0, π/T] and its maximum refined by a
    bounded scalar search; within ``tol`` (relative to b) of the boundary the verdict is
    marginal, never passive.
    """
    from scipy.optimize import minimize_scalar

    b = as_scalar(damping, name="damping", low=0.0)
    T = as_scalar(sample_time, name="sample_time", low=0.0, low_open=True)
    points = as_count(points, name="points", low=3)

    def req(theta):
        return np.real(_weight(theta, T) * H(np.exp(1j * theta)))

    theta = np.linspace(THETA_MIN, np.pi, points)
    br = req(theta)
    if not np.all(np.isfinite(br)):
        raise ParameterError("H(z) is not finite on the unit circle", parameter="H")
    i = int(np.argmax(br))
    lo, hi = theta[max(i - 1, 0)], theta[min(i + 1, points - 1)]
    best_t, best = theta[i], float(br[i])
    if hi > lo:
        opt = minimize_scalar(lambda t: -float(req(np.array([t]))[0]), bounds=(lo, hi),
                              method="bounded", options={"xatol": 1e-14})
        if -opt.fun > best:
            best_t, best = float(opt.x), float(-opt.fun)
    margin = b - best
    v = _verdict(margin, max(b, abs(best)), tol)
    return PassivityResult(
        v == "passive", v, margin, best_t / T, b, best,
        f"b = {b:g} against the largest required damping {best:.6g} N·s/m at ω = "
        f"{best_t / T:.4g} rad/s (Colgate–Schenkel)", theta / T, br)


def virtual_wall(stiffness: float, damping: float, *, delay: int = 0):
    """H(z) = (K + B (1 − z⁻¹)/T) z^{−d} of a virtual wall (for :func:`position_port`), as a
    function of z and T."""
    d = as_count(delay, name="delay", low=0)

    def make(T):
        return lambda z: (stiffness + damping * (1 - 1 / z) / T) * z ** (-d)

    return make


def zwidth_map(stiffness, damping, *, robot_damping: float, sample_time: float,
               delay: int = 0, points: int = 1025):
    """The passive region of a virtual wall over (K, B): the margin b − max_ω b_req(ω) on the
    grid, vectorised over every point and frequency at once (an :class:`xarray.Dataset` with
    ``.plot`` through :class:`ZWidthMap`)."""
    import xarray as xr

    K = np.atleast_1d(np.asarray(stiffness, dtype=float))
    B = np.atleast_1d(np.asarray(damping, dtype=float))
    T = as_scalar(sample_time, name="sample_time", low=0.0, low_open=True)
    b = as_scalar(robot_damping, name="robot_damping", low=0.0)
    d = as_count(delay, name="delay", low=0)
    theta = np.linspace(THETA_MIN, np.pi, as_count(points, name="points", low=3))

    def parts(th):  # b_req is affine in (K, B): K Re{w z⁻ᵈ} + B Re{w z⁻ᵈ (1 − z⁻¹)/T}
        z = np.exp(1j * th)
        w = _weight(th, T) * z ** (-d)
        return np.real(w), np.real(w * (1 - 1 / z) / T)

    rk, rb = parts(theta)
    req = K[:, None, None] * rk + B[None, :, None] * rb          # (K, B, ω)
    i = np.argmax(req, axis=2)
    best = np.take_along_axis(req, i[..., None], axis=2)[..., 0]
    # one parabolic step at interior maxima, evaluated exactly there (the grid's max is
    # off by O(Δω²); this by far less)
    j = np.clip(i, 1, theta.size - 2)
    y0, y1, y2 = (np.take_along_axis(req, (j + o)[..., None], axis=2)[..., 0]
                  for o in (-1, 0, 1))
    den = y0 - 2 * y1 + y2
    step = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1.0), 0.0)
    th_star = theta[j] + np.clip(step, -1, 1) * (theta[1] - theta[0])
    ak, ab = parts(th_star)
    best = np.maximum(best, K[:, None] * ak + B[None, :] * ab)
    margin = b - best
    ds = xr.Dataset({"margin": (("stiffness", "damping"), margin)},
                    coords={"stiffness": K, "damping": B},
                    attrs={"robot_damping": b, "sample_time": T, "delay": d,
                           "method": "Colgate–Schenkel, grid of ω"})
    ds["passive"] = ds["margin"] > DEFAULT_TOL * max(b, 1e-300)
    return ZWidthMap(ds)


@dataclass(frozen=True, eq=False)
class ZWidthMap:
    """The passive region over (K, B): ``dataset`` holds ``margin`` and ``passive``."""

    dataset: object

    def plot(self, *, ax=None):
        import matplotlib.pyplot as plt

        ds = self.dataset
        if ax is None:
            _, ax = plt.subplots(figsize=(5.5, 4))
        m = ds["margin"].values.T
        c = ax.pcolormesh(ds["stiffness"].values, ds["damping"].values, m, shading="auto",
                          cmap="RdBu", vmin=-abs(m).max(), vmax=abs(m).max())
        ax.contour(ds["stiffness"].values, ds["damping"].values, m, levels=[0.0], colors="k")
        ax.set_xlabel("K [N/m]")
        ax.set_ylabel("B [N·s/m]")
        ax.set_title(f"passive where the margin > 0 (b = {ds.attrs['robot_damping']:g}, "
                     f"d = {ds.attrs['delay']})")
        plt.colorbar(c, ax=ax, label="margin b − max b_req [N·s/m]")
        return ax


def _channels(axis, Ni: int) -> dict[str, str]:
    """Which sampled signals of the HIAC controller reach the held force F_c, and how
    (instantaneously, or through the desired trajectory x_d it integrates), for a schedule
    with Ni impedance samples of N."""
    a = axis
    imp, adm = Ni > 0, Ni < a.N
    out = {}
    g_force = a.force_filter * (a.mhat / a.Hd - 1.0)  # F_c = m̂ v − F̂, v ∋ F̂/H_d, both phases
    if g_force != 0:
        out["force"] = f"∂F_c/∂F̂ = {g_force:.4g}"
    elif adm:  # a_k ∋ F̂/H_d integrates into x_d, which the admittance phase's F_c reads
        out["force"] = "through the desired trajectory (a ∋ F̂/H_d)"
    if imp and a.Cd != 0:
        out["velocity"] = f"∂F_c/∂ẋ = {-a.mhat * a.Cd / a.Hd:.4g} (impedance)"
    elif adm and a.Lv != 0:
        out["velocity"] = f"∂F_c/∂ẋ = {-a.mhat * a.Lv:.4g} (admittance)"
    elif imp and adm and a.Lv != 0:
        out["velocity"] = "through the desired trajectory (a ∋ L_v ẋ)"
    return out


def implementation_port(axis, *, alpha: float, tol: float = DEFAULT_TOL,
                        stiffness_up_to: float = 1e8) -> PassivityResult:
    """The port of the implementation model (one axis, duty cycle ``alpha``).

    Not passive whenever the controller feeds back an instantaneous velocity or force sample
    (see the module notes); the result names the channels and their gains, and the softest
    spring of the axis' environment family (its mass and damper, the stiffness on a log grid
    from the axis' G_m up to ``stiffness_up_to``) for which the loop's ρ >= 1: a passive
    environment that destabilises it. Where no such channel has a nonzero gain the port is
    not of this module's classes and the result says so.
    """
    from .implementation import snap_alpha, spectral_radius_batch

    snapped, Ni = snap_alpha(alpha, axis.N)
    used = _channels(axis, Ni)
    ks = np.geomspace(max(axis.Gm, 1.0), stiffness_up_to, 61)
    rho = spectral_radius_batch([axis.with_(Gm=float(k)) for k in ks], [snapped])[:, 0]
    bad = np.flatnonzero(rho >= 1 - tol)
    destab = None if bad.size == 0 else float(ks[bad[0]])
    stable_below = None if bad.size == 0 or bad[0] == 0 else float(ks[bad[0] - 1])
    extra = {"alpha": snapped, "channels": used,
             "destabilising_stiffness": destab, "stable_at_the_grid_point_below": stable_below,
             "stiffness_grid": [float(ks[0]), float(ks[-1]), len(ks)],
             "method": "harmonic operator of the sampled port (module notes)"}
    if not used:  # α = 0, m̂ = H_d, C_d = 0: F_c = −K_d x_k + K'_d x0: Colgate's class
        Kd = axis.Kd
        res = position_port(lambda z: Kd + 0 * z, damping=axis.b, sample_time=axis.ts,
                            tol=tol)
        return PassivityResult(res.passive, res.verdict, res.margin, res.frequency, axis.b,
                               res.required_damping, "the controller reads the position "
                               "only (F_c = −K_d x_k): " + res.reason, res.omega,
                               res.b_required, extra)
    names = " and ".join(f"the {c} sample ({how})" for c, how in used.items())
    why = (f"not passive: the controller feeds back {names}"
           + ". A sample-synchronous force pulse of vanishing energy sets the sample, and the "
             "held answer does work the environment can take without bound: the margin does "
             "not exist")
    why += (f". A passive environment that destabilises the loop: a spring of "
            f"{destab:.4g} N/m (with the axis' environment mass and damper)" if destab
            else f". No spring up to {stiffness_up_to:g} N/m destabilises it on the grid")
    return PassivityResult(False, "not passive", None, None, axis.b, None, why, extra=extra)
