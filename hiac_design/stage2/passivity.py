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

**The implementation model's port** (:func:`implementation_port`) is decided under the
measurements the controller has (:mod:`.port`): a velocity or force read as an instantaneous
sample makes a sampled channel whose harmonic sum diverges (relative to the plant's own
dissipation Re G ~ b/(m²ω²), Σ|M|²/Re G diverges for the velocity M = G and the force M = 1),
so no damping makes that port passive; the backward difference of positions converges to
Colgate's bound, and a force read through a sensor filter of order >= 2 converges. HIAC's
impedance phase then needs a finite b*; its admittance phase amplifies the measured force and
has none. Where passivity fails, the certified environments are a family:
:func:`certified_family` gives the boundary stiffness k_crit(C_m, H_m) per α, bisected.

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
from ..controllers import controller_of
from ..exceptions import NotApplicableError, ParameterError
from .switched import DEFAULT_TOL

__all__ = ["PassivityResult", "certified_family", "implementation_port", "position_port",
           "softest_destabilising", "virtual_wall", "zwidth_map"]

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


def softest_destabilising(axes, *, alpha: float, up_to: float = 1e8, tol: float = DEFAULT_TOL,
                          rtol: float = 1e-5) -> list[float | None]:
    """For each axis, the softest spring G_m (its environment's mass and damper kept) for which
    the loop's ρ >= 1 − tol at ``alpha``: the first failing point of a log grid from the
    axis' G_m (at least 1 N/m) up to ``up_to``, then bisected to ``rtol`` (a boundary, not a grid
    point); 0 where the loop is unstable with no spring at all. None where no spring on the
    grid destabilises it."""
    from .implementation import spectral_radius_batch

    axes = list(axes)
    grid = np.geomspace(1.0, up_to, 49)
    rho = spectral_radius_batch([a.with_(Gm=float(k)) for a in axes for k in grid],
                                [alpha])[:, 0].reshape(len(axes), grid.size)
    out: list[float | None] = [None] * len(axes)
    lo, hi, live = [], [], []
    for i in range(len(axes)):
        bad = np.flatnonzero(rho[i] >= 1 - tol)
        if bad.size == 0:
            continue
        if bad[0] == 0:  # unstable with 1 N/m: with no spring at all (0), or softer
            r0 = spectral_radius_batch([axes[i].with_(Gm=0.0)], [alpha])[0, 0]
            out[i] = 0.0 if r0 >= 1 - tol else float(grid[0])
            continue
        live.append(i)
        lo.append(grid[bad[0] - 1])
        hi.append(grid[bad[0]])
    lo, hi = np.array(lo), np.array(hi)
    while live and np.max(hi / lo) > 1 + rtol:
        mid = np.sqrt(lo * hi)
        r = spectral_radius_batch([axes[i].with_(Gm=float(k)) for i, k in zip(live, mid,
                                                                                strict=True)],
                                  [alpha])[:, 0]
        bad = r >= 1 - tol
        hi = np.where(bad, mid, hi)
        lo = np.where(bad, lo, mid)
    for i, h in zip(live, hi, strict=True):
        out[i] = float(h)
    return out


def certified_family(axis, *, alphas, damping, mass, up_to: float = 1e8):
    """The environments the loop is certified with when passivity fails: for each α, the
    boundary stiffness k_crit(C_m, H_m) (:func:`softest_destabilising`) over a grid of the
    environment's damping and mass. An :class:`xarray.Dataset` ``k_crit`` (NaN: no spring up
    to ``up_to`` destabilises it); every spring below k_crit is stable."""
    import xarray as xr

    alphas = np.atleast_1d(np.asarray(alphas, dtype=float))
    C = np.atleast_1d(np.asarray(damping, dtype=float))
    H = np.atleast_1d(np.asarray(mass, dtype=float))
    if np.any(C < 0) or np.any(H < 0):
        raise ParameterError("a passive environment has damping and mass >= 0",
                             parameter="damping" if np.any(C < 0) else "mass")
    k = np.full((alphas.size, C.size, H.size), np.nan)
    cells = [axis.with_(Cm=float(c), Hm=float(h), Gm=0.0) for c in C for h in H]
    for j, al in enumerate(alphas):
        v = softest_destabilising(cells, alpha=float(al), up_to=up_to)
        k[j] = np.array([np.nan if x is None else x for x in v]).reshape(C.size, H.size)
    return xr.Dataset({"k_crit": (("alpha", "damping", "mass"), k)},
                      coords={"alpha": alphas, "damping": C, "mass": H},
                      attrs={"measurement": str(axis.measurement), "up_to": up_to,
                             "method": "log grid, then bisection of ρ = 1"})


def _lti_required_damping(axis, Ni: int, *, tol: float, extra: dict):
    """α = 0 or 1: ``(b*, why)`` by Colgate–Schenkel where the controller reads positions
    only, else by the sampled port's exact harmonic test; b* without the measured force's
    path and the method go into ``extra``."""
    from . import port as _port

    ss = _port.controller_maps(axis, impedance=Ni == axis.N)
    if _port.position_only(ss):  # Colgate's class: the closed form, exact
        col = position_port(_port.position_law(ss), damping=float(axis.b), sample_time=axis.ts,
                            tol=tol)
        extra["required_damping_without_force_feedback"] = col.required_damping
        extra["method"] = "Colgate–Schenkel's condition (positions only), exact"
        return col.required_damping, "Colgate–Schenkel: the controller reads positions only"
    cut = _port.controller_maps(axis, impedance=Ni == axis.N, force_feedback=False)
    b_star, why = _port.required_damping(ss, m=axis.m, T=axis.ts)
    extra["required_damping_without_force_feedback"] = _port.required_damping(
        cut, m=axis.m, T=axis.ts)[0]
    extra["method"] = "harmonic operator of the sampled port, exact (diag plus rank one)"
    return b_star, why


def _switched_required_damping(axis, alpha: float, extra: dict):
    """0 < α < 1: ``(None, why)``: not passive for any damping when an input takes energy
    out as b → ∞ (the limit form), else not decided here."""
    from . import port as _port

    extra["method"] = ("switched port: the energy form as b → ∞ (an exact harmonic test "
                       "of the periodic port, diag plus rank N, is not made here)")
    lim = _port.witness(axis, alpha=alpha, damping=np.inf)
    if lim is not None:
        return None, ("the admittance samples amplify the measured force: as b → ∞ an input "
                      f"still takes energy out (b ∫F v → {lim['energy']:.3g} J), so no "
                      "physical damping makes the switched port passive")
    return None, "not decided: the switched port has no finite-damping test here"


def implementation_port(axis, *, alpha: float, tol: float = DEFAULT_TOL,
                        stiffness_up_to: float = 1e8) -> PassivityResult:
    """Passivity of the implementation model's port (one axis, duty cycle ``alpha``) under
    the axis' measurement model (:mod:`.port`).

    α = 0 or 1 (one linear controller): the least damping b* by the exact harmonic test,
    the margin b − b* and the output-feedback index ν = b − b*, with b* without the measured
    force's path beside it; none where a fed-back channel diverges (a velocity or force read
    as a sample, a force through less than a second-order filter) or where no damping absorbs
    the force's gain. 0 < α < 1: not passive for any damping when an input takes energy out
    as b → ∞ (the limit form), else not decided here (marginal). Where it is not passive, an
    input that takes energy out at the robot's own b (when the energy form finds one) and the
    softest spring of the axis' environment family that destabilises the loop.
    """
    from . import port as _port
    from .implementation import snap_alpha

    if not controller_of(axis.controller).has_port:
        raise NotApplicableError(f"the port is modelled for the HIAC controller; this axis "
                                 f"runs {axis.controller!r}", parameter="controller")
    snapped, Ni = snap_alpha(alpha, axis.N)
    b = float(axis.b)
    extra: dict = {"alpha": snapped, **axis.measurement, "idealised": axis.idealised}
    b_star, why = (_lti_required_damping(axis, Ni, tol=tol, extra=extra)
                   if Ni in (0, axis.N) else _switched_required_damping(axis, snapped, extra))
    found = None if (b_star is not None and b > b_star) else _port.witness(axis, alpha=snapped,
                                                                        damping=b)
    if found is not None:
        extra["witness"] = {"energy": found["energy"], "step": found["step"],
                            "samples": len(found["force"])}
    if b_star is not None:
        margin = b - b_star
        verdict = _verdict(margin, max(b, b_star), tol)
        reason = (f"b = {b:g} against b* = {b_star:.6g} N·s/m ({why}); output-feedback "
                  f"passivity index ν = b − b* = {margin:.6g}")
    else:
        margin = None
        verdict = ("marginal" if why.startswith("not decided") and found is None
                   else "not passive")
        reason = (("not passive, no finite margin: " + why) if not why.startswith("not decided")
                  else why)
        if found is not None and why.startswith("not decided"):
            verdict = "not passive"
            reason = "not passive: an input takes energy out at the robot's own damping"
    extra["output_feedback_index"] = margin
    if verdict != "passive":
        destab = softest_destabilising([axis], alpha=snapped, up_to=stiffness_up_to, tol=tol)[0]
        extra["destabilising_stiffness"] = destab
        reason += (". The loop is unstable with no environment spring at all" if destab == 0
                   else f". A passive environment that destabilises the loop: a spring of "
                   f"{destab:.5g} N/m (the axis' environment mass and damper)" if destab
                   else f". No spring up to {stiffness_up_to:g} N/m destabilises it")
    if axis.idealised:
        reason += (". Measurements read as exact samples (an idealisation): "
                   + ", ".join(axis.idealised))
    return PassivityResult(verdict == "passive", verdict, margin, None, b, b_star, reason,
                           extra=extra)
