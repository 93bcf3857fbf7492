"""The port the environment sees, under the measurements the controller really has.

The robot side of the contact, one axis: m v̇ = F_c + F − b v (F the environment's force on
the robot, v the velocity), F_c the controller's held output. The controller reads, at each
t_k, the position x_k, the velocity as its measurement model gives it (the sample v_k, the
backward difference (x_k − x_k−1)/T, or that through a first-order low-pass) and the force
as a sample of F or of the sensor's anti-aliasing filter's output; :func:`controller_maps`
writes that controller, phase by phase, as a discrete state-space system on these
measurements, from the same control law (:func:`~.implementation.law.control_law`) every loop
runs.

**The least damping b\\* that makes the port passive**, for a controller that is one linear
time-invariant system (α = 0: the impedance phase; α = 1: the admittance phase). The port's
harmonic operator (velocity at ω + lω_s against force at ω + l'ω_s) is
diag(G_l) + c wᵀ with G = 1/(ms + b), c_l = G_l Z_l (Z the hold) and w the closed
discrete loop's response to the sampled channels. Its Hermitian part is non-negative at θ = ωT
if and only if

    √(T² S₁ − (Im S₂)²) − Re S₂ ≤ 2b,
    S₁ = Σ_l |w_l|² (m²ω_l² + b²),   S₂ = Σ_l w_l Z_l (b − j m ω_l),

(the least eigenvalue of the rank-two part, with Re G_l = b/(m²ω_l² + b²) and
Σ_l |Z_l|² = T²). The
sums converge only if every fed-back sampled channel decays: a velocity sample (|G|²/Re G ~ 1)
and a force read through less than a second-order filter do not, and then no finite b exists.
The harmonic sums run to ±L harmonics with the trigamma tail of their 1/ω² decay; b* is the
bisection of the condition over a θ grid refined by a bounded search. Passivity is monotone in
b (a port with more damping is the port in parallel with a damper), and the output-feedback
passivity index is ν = b − b* exactly (∫(F − νv)v ≥ 0 is the port with damping b − ν).

**The switched controller (0 < α < 1)** is periodic, its harmonic operator diag plus rank N.
This module decides it by the limit b → ∞: b ∫F v → ∫F (F + F_c⁰), F_c⁰ the controller's
answer with the robot held still, so an input for which that is negative shows that no
damping makes the port passive (:func:`energy_form` with ``damping=inf``).

**Witnesses.** :func:`energy_form` is the exact energy ∫₀ᴴ F v dt of the port started at
rest as a quadratic form in a force held over steps of T/n; an eigenvector of a negative
eigenvalue is an input that takes energy out of the robot (:func:`witness`).

References
----------
J. E. Colgate, G. G. Schenkel, "Passivity of a class of sampled-data systems: application to
haptic interfaces", J. Robotic Systems 14(1), 1997 (b > KT/2 + |B|).
T. Hulin, A. Albu-Schäffer, G. Hirzinger, "Passivity and stability boundaries for haptic
systems with time delay", IEEE Trans. Control Systems Technology 22(4), 2014.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.special import polygamma

from ..controllers import control_law
from ..exceptions import ParameterError

__all__ = ["ControllerMaps", "controller_maps", "divergent_channels", "energy_form",
           "limit_condition", "passivity_condition", "position_law", "position_only",
           "required_damping", "witness"]

HARMONICS = 1000   # ±L harmonics summed exactly, the rest by the trigamma tail
THETA_POINTS = 256


@dataclass(frozen=True, eq=False)
class ControllerMaps:
    """One phase of the controller on its measurements m_k = [x_k, v_k, f_k]:
    ξ_k+1 = A ξ_k + B m_k, F_c,k = C ξ_k + D m_k (``v_k`` read only by a velocity sample,
    ``f_k`` the force sample: of F, or of the sensor's output). ``sensor`` is the sensor's
    order (0: F itself), ``cutoff`` and ``damping`` its ω (rad/s) and ζ."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    sensor: int
    cutoff: float
    damping: float


def _check_port(axis) -> None:
    if int(axis.substeps) != 1:
        raise ParameterError("the port is modelled with the controller once per sample: "
                             "set controller_substeps = 1", parameter="controller_substeps")
    if axis.plant != "zoh":
        raise ParameterError('the port is the physical plant (exact hold): use plant = "zoh"',
                             parameter="plant")


def controller_maps(axis, *, impedance: bool, force_feedback: bool = True) -> ControllerMaps:
    """The controller of one phase as a discrete state-space system (see the module notes).

    Its state: the desired trajectory (x_d, ẋ_d), the force history, the force filter's output,
    the previous position and the velocity filter's output, as the implementation model holds
    them. ``force_feedback=False`` cuts the measured force's path (F̂ = 0): what the position
    and velocity feedback alone need.
    """
    _check_port(axis)
    a, T, d = axis, axis.ts, axis.d
    nf, nv = a.filter_states, a.velocity_states
    n = 2 + d + nf + nv
    ih, iy, ip = 2, 2 + d, 2 + d + nf   # history, filter output, previous position
    width = n + 3                       # rows over [ξ, x, v, f]

    def unit(j):
        r = np.zeros(width)
        r[j] = 1.0
        return r

    xd, xdd = unit(0), unit(1)
    x, v, f = unit(n), unit(n + 1), unit(n + 2)
    fs = unit(ih + d - 1) if d else f
    fhat = a.force_filter * fs + (1 - a.force_filter) * unit(iy) if nf else fs
    if not force_feedback:
        fhat = 0.0 * fhat
    w_new = None
    if nv == 0:
        xm = v
    else:
        diff = (x - unit(ip)) / T
        if nv == 1:
            xm = diff
        else:
            beta = np.exp(-2 * np.pi * a.velocity_filter_cutoff * T)
            w_new = beta * unit(ip + 1) + (1 - beta) * diff
            xm = w_new
    gains = {k: getattr(a, k) for k in ("Hd", "Cd", "Kd", "Kd_ref", "Lp", "Lv")}
    vc, acc = control_law(x, xm, xd, xdd, fhat, 0.0, impedance=impedance, gains=gains)
    u = a.mhat * vc - fhat
    nxt = np.zeros((n, width))
    if a.integrator == "semi-implicit-euler":
        nxt[1] = xdd + T * acc
        nxt[0] = xd + T * nxt[1]
    else:
        nxt[0], nxt[1] = xd + T * xdd, xdd + T * acc
    if d:
        nxt[ih] = f
        for j in range(1, d):
            nxt[ih + j] = unit(ih + j - 1)
    if nf:
        nxt[iy] = fhat
    if nv:
        nxt[ip] = x
    if nv == 2:
        nxt[ip + 1] = w_new
    return ControllerMaps(nxt[:, :n], nxt[:, n:], u[None, :n], u[None, n:], a.sensor_states,
                          2 * np.pi * (a.force_antialias_cutoff or 0.0),
                          float(a.force_antialias_damping))


def _transfer(ss: ControllerMaps, z: np.ndarray) -> np.ndarray:
    """C(z) (len(z), 3) of the controller: F_c = C_x x + C_v v + C_f f."""
    n = ss.A.shape[0]
    out = np.empty((z.size, 3), dtype=complex)
    for i, zi in enumerate(z):
        if n:
            out[i] = (ss.C @ np.linalg.solve(zi * np.eye(n) - ss.A, ss.B))[0] + ss.D[0]
        else:
            out[i] = ss.D[0]
    return out


def _sensor(ss: ControllerMaps, s: np.ndarray) -> np.ndarray:
    """The sensor's transfer function A(s) from F to what is sampled."""
    if ss.sensor == 0:
        return np.ones_like(s)
    w = ss.cutoff
    if ss.sensor == 1:
        return w / (s + w)
    return w * w / (s * s + 2 * ss.damping * w * s + w * w)


def _plant_zoh(m: float, b: float, T: float, z: np.ndarray):
    """g_x(z), g_v(z): x_k and v_k answering a held input (the exact ZOH of 1/(ms + b))."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, -b / m, 1.0 / m], [0.0, 0.0, 0.0]])
    E = sla.expm(A * T)
    Phi, Gam = E[:2, :2], E[:2, 2]
    gx, gv = np.empty(z.size, complex), np.empty(z.size, complex)
    for i, zi in enumerate(z):
        r = np.linalg.solve(zi * np.eye(2) - Phi, Gam)
        gx[i], gv[i] = r[0], r[1]
    return gx, gv


def _sums(ss: ControllerMaps, *, m: float, b: float, T: float, theta: np.ndarray):
    """S₁, S₂ of the module notes at each θ (harmonics ±L and the trigamma tails)."""
    z = np.exp(1j * theta)
    Cz = _transfer(ss, z)
    gx, gv = _plant_zoh(m, b, T, z)
    den = 1.0 - Cz[:, 0] * gx - Cz[:, 1] * gv
    ws = 2 * np.pi / T
    L = HARMONICS
    ell = np.arange(-L, L + 1)
    om = theta[:, None] / T + ell[None, :] * ws        # ω_l, never 0 for θ in (0, π]
    s = 1j * om
    G = 1.0 / (m * s + b)
    Z = (1.0 - np.exp(-s * T)) / s
    num = Cz[:, 0:1] * G / s + Cz[:, 1:2] * G + Cz[:, 2:3] * _sensor(ss, s)
    w = num / (T * den[:, None])
    t1 = np.abs(w) ** 2 * (m * m * om ** 2 + b * b)
    t2 = w * Z * (b - 1j * m * om)
    # tails: terms ~ c/ω_l², Σ_{l>L} 1/ω_l² = ψ'(L + 1 ± θ/2π)/ω_s²
    frac = theta / (2 * np.pi)
    up = om[:, -1] ** 2 * polygamma(1, L + 1 + frac) / ws ** 2
    dn = om[:, 0] ** 2 * polygamma(1, L + 1 - frac) / ws ** 2
    S1 = t1.sum(axis=1) + t1[:, -1] * up + t1[:, 0] * dn
    S2 = t2.sum(axis=1) + t2[:, -1] * up + t2[:, 0] * dn
    return S1, S2, den


def divergent_channels(ss: ControllerMaps) -> list[str]:
    """The fed-back sampled channels whose harmonic sum diverges: a velocity sample, and a
    force read through a filter of order < 2 (the module notes)."""
    z = np.exp(1j * np.linspace(0.05, np.pi, 16))
    Cz = _transfer(ss, z)
    scale = np.abs(Cz).max() or 1.0
    out = []
    if np.abs(Cz[:, 1]).max() > 1e-12 * scale:
        out.append("the velocity sample (read at an instant: an impulse of vanishing energy "
                   "sets it)")
    if ss.sensor < 2 and np.abs(Cz[:, 2]).max() > 1e-12 * scale:
        out.append("the force " + ("sample (no anti-aliasing filter)" if ss.sensor == 0 else
                                   "through a first-order filter (order 2 or more needed)"))
    return out


def position_only(ss: ControllerMaps) -> bool:
    """Whether the controller reads positions only (no velocity sample, no force): Colgate's
    class, where b* = max_ω b_req(ω) of :func:`~.passivity.position_port` is exact."""
    z = np.exp(1j * np.linspace(0.05, np.pi, 16))
    Cz = _transfer(ss, z)
    scale = np.abs(Cz).max() or 1.0
    return bool(np.abs(Cz[:, 1:]).max() <= 1e-12 * scale)


def position_law(ss: ControllerMaps):
    """H(z) of F_c = −H(z) x_k for a controller that reads positions only."""
    return lambda z: -_transfer(ss, np.atleast_1d(z))[:, 0].reshape(np.shape(z))


def passivity_condition(ss: ControllerMaps, *, m: float, b: float, T: float,
                        theta: np.ndarray | None = None) -> tuple[float, float]:
    """(max over θ of √(T²S₁ − (Im S₂)²) − Re S₂ − 2b, the θ of the maximum): ≤ 0 where the
    Hermitian
    part is non-negative at every frequency. Refined by a bounded search around the grid's
    best three local maxima (a narrow peak between grid points is not missed)."""
    from scipy.optimize import minimize_scalar

    if theta is None:
        theta = np.linspace(1e-4, np.pi, THETA_POINTS)

    def g(th):
        S1, S2, _ = _sums(ss, m=m, b=b, T=T, theta=np.atleast_1d(th))
        return np.sqrt(np.maximum(T * T * S1 - S2.imag ** 2, 0.0)) - S2.real - 2 * b

    vals = g(theta)
    peaks = [i for i in range(len(theta))
             if vals[i] >= vals[max(i - 1, 0)] and vals[i] >= vals[min(i + 1, len(theta) - 1)]]
    peaks = sorted(peaks, key=lambda i: -vals[i])[:3]
    best_t, best = float(theta[peaks[0]]), float(vals[peaks[0]])
    for i in peaks:
        lo, hi = theta[max(i - 1, 0)], theta[min(i + 1, len(theta) - 1)]
        opt = minimize_scalar(lambda t: -float(g(t)[0]), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12})
        if -opt.fun > best:
            best_t, best = float(opt.x), float(-opt.fun)
    return best, best_t


def limit_condition(ss: ControllerMaps, *, T: float) -> tuple[float, float]:
    """The condition as b → ∞ (b-independent): max over θ of √(|C_f|² Σ|A_l|² − (Im γ)²)
    − Re γ − 2 with γ = C_f Σ A_l Z_l / T, and its θ. Above 0: no damping makes the port
    passive."""
    theta = np.linspace(1e-4, np.pi, THETA_POINTS)
    Cf = _transfer(ss, np.exp(1j * theta))[:, 2]
    ws = 2 * np.pi / T
    ell = np.arange(-HARMONICS, HARMONICS + 1)
    s = 1j * (theta[:, None] / T + ell[None, :] * ws)
    A = _sensor(ss, s)
    Z = (1 - np.exp(-s * T)) / s
    gam = Cf * np.sum(A * Z, axis=1) / T
    val = np.sqrt(np.maximum(np.abs(Cf) ** 2 * np.sum(np.abs(A) ** 2, axis=1) - gam.imag ** 2,
                             0.0)) - gam.real - 2
    i = int(np.argmax(val))
    return float(val[i]), float(theta[i])


def _stable(ss: ControllerMaps, *, m: float, b: float, T: float) -> bool:
    """The free robot (F = 0) with the controller: the discrete closed loop's ρ < 1."""
    Aplant = np.array([[0.0, 1.0, 0.0], [0.0, -b / m, 1.0 / m], [0.0, 0.0, 0.0]])
    E = sla.expm(Aplant * T)
    Phi, Gam = E[:2, :2], E[:2, 2:]
    n = ss.A.shape[0]
    Cm = np.zeros((3, 2))
    Cm[0, 0], Cm[1, 1] = 1.0, 1.0   # f = 0: no force on a free robot
    top = np.hstack([Phi + Gam @ ss.D @ Cm, Gam @ ss.C])
    bot = np.hstack([ss.B @ Cm, ss.A])
    M = np.vstack([top, bot]) if n else top
    return bool(np.max(np.abs(np.linalg.eigvals(M))) < 1 - 1e-12)


def required_damping(ss: ControllerMaps, *, m: float, T: float, b_max: float = 1e7,
                     rtol: float = 1e-6) -> tuple[float | None, str]:
    """(b*, why): the least physical damping for which the LTI port is passive, by bisection
    of :func:`passivity_condition` (and the free loop's stability); None with the reason where
    no finite b exists (a divergent channel, or the limit b → ∞ fails)."""
    bad = divergent_channels(ss)
    if bad:
        return None, ("the controller feeds back " + " and ".join(bad)
                      + ": its harmonic sum diverges, so no physical damping makes the "
                        "port passive")
    lim, th = limit_condition(ss, T=T)
    if lim > 0:
        return None, (f"the measured force reaches the command with a gain no damping can "
                      f"absorb (as b → ∞ the condition stays {lim:.3g} above its bound at "
                      f"ω = {th / T:.4g} rad/s)")

    def ok(b):
        return _stable(ss, m=m, b=b, T=T) and passivity_condition(ss, m=m, b=b, T=T)[0] <= 0

    lo, hi = 0.0, 1.0
    while not ok(hi):
        lo, hi = hi, hi * 4
        if hi > b_max:
            return None, f"not passive for any damping up to {b_max:g} N·s/m"
    while hi - lo > rtol * hi:
        mid = np.sqrt(lo * hi) if lo > 0 else 0.5 * hi
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return float(hi), "bisection of the harmonic condition (module notes)"


def energy_form(axis, *, alpha: float, damping: float, periods: int = 5, steps: int = 4,
                force_feedback: bool = True) -> tuple[np.ndarray, float]:
    """(Q, τ): the energy ∫₀ᴴ F v dt = fᵀ Q f of the port started at rest, for a force f held
    over steps τ = T/``steps`` across ``periods`` switching periods, exact (the hold, the
    sensor and ∫v by one matrix exponential per step). ``damping=inf`` gives the limit
    b ∫F v → ∫F (F + F_c⁰) (the robot held still)."""
    from .implementation import snap_alpha

    _check_port(axis)
    _, Ni = snap_alpha(alpha, axis.N)
    imp = controller_maps(axis, impedance=True, force_feedback=force_feedback)
    adm = controller_maps(axis, impedance=False, force_feedback=force_feedback)
    T, m, b, ns = axis.ts, axis.m, float(damping), axis.sensor_states
    tau = T / steps
    limit = not np.isfinite(b)
    # continuous state [x, v, s1, s2, ∫v (or, in the limit, ∫F_c)], inputs [F_c, F]
    n = 2 + ns + 1
    Ac = np.zeros((n + 2, n + 2))
    if not limit:
        Ac[0, 1], Ac[1, 1], Ac[1, n], Ac[1, n + 1] = 1.0, -b / m, 1.0 / m, 1.0 / m
        Ac[n - 1, 1] = 1.0
    else:
        Ac[n - 1, n] = 1.0
    w, zeta = imp.cutoff, imp.damping
    if ns == 1:
        Ac[2, 2], Ac[2, n + 1] = -w, w
    elif ns == 2:
        Ac[2, 3], Ac[3, 2], Ac[3, 3], Ac[3, n + 1] = w, -w, -2 * zeta * w, w
    E = sla.expm(Ac * tau)
    Phi, Gu, Gf = E[:n, :n], E[:n, n], E[:n, n + 1]
    nc = imp.A.shape[0]
    K = axis.N * int(periods)
    P = K * steps
    # columns: the state's response to each input f_j (plant n, controller nc, held F_c, last f)
    X = np.zeros((n, P))
    Xc = np.zeros((nc, P))
    U = np.zeros(P)
    flast = np.zeros(P)
    L = np.zeros((P, P))
    for k in range(K):
        ss = imp if k % axis.N < Ni else adm
        # measurements at t_k: x, v (plant states; held still in the limit), the force sample
        meas = np.vstack([X[0], X[1], X[2] if ns else flast])
        U = (ss.C @ Xc + ss.D @ meas)[0]
        Xc = ss.A @ Xc + ss.B @ meas
        for s in range(steps):
            j = k * steps + s
            before = X[n - 1].copy()
            X = Phi @ X + np.outer(Gu, U)
            X[:, j] += Gf
            # energy of step j: f_j ∫_step v dt, or in the limit f_j ∫ (F_c + f) dt
            L[j] = X[n - 1] - before
            if limit:
                L[j, j] += tau
            flast = np.zeros(P)
            flast[j] = 1.0
    return 0.5 * (L + L.T), tau


def witness(axis, *, alpha: float, damping: float, periods: int = 5, steps: int = 4,
            force_feedback: bool = True) -> dict | None:
    """An input that takes energy out of the port: the eigenvector of the energy form's most
    negative eigenvalue, scaled to 1 N peak, with its energy (J); None where the form has no
    negative eigenvalue (no such input among these held forces)."""
    Q, tau = energy_form(axis, alpha=alpha, damping=damping, periods=periods, steps=steps,
                         force_feedback=force_feedback)
    lam, V = np.linalg.eigh(Q)
    if lam[0] >= -1e-12 * max(abs(lam).max(), 1e-300):
        return None
    f = V[:, 0] / np.abs(V[:, 0]).max()
    return {"force": f, "step": tau, "energy": float(f @ Q @ f), "damping": float(damping)}
