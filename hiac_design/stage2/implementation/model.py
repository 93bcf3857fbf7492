"""The implementation model (docs/models.md): one axis, its schedule and its per-sample maps.

Per axis, the controller runs at t_k = k t_s on a plant discretised exactly under a
zero-order hold:

- plant (m + H_m) ẍ = F_c − (C_m + b) ẋ − G_m x; F_e = −(H_m ẍ + C_m ẋ + G_m x) measured at
  t_k⁻ (state at t_k, input of the previous interval) and used d samples late;
- impedance phase (first N_i samples of each period of N = δ/t_s, :func:`snap_alpha`):
  v = H_d⁻¹(F̂ − C_d ẋ − K_d x + K'_d x0), F_c = m̂ v − F̂, a = v + L_v(ẋ − ẋd) + L_p(x − xd);
- admittance phase: a = H_d⁻¹(F̂ − C_d ẋd − K_d xd + K'_d x0) (31),
  v = a − L_v(ẋ − ẋd) − L_p(x − xd) (33), F_c = m̂ v − F̂;
- desired trajectory by semi-implicit Euler: ẋd⁺ = ẋd + t_s a, xd⁺ = xd + t_s ẋd⁺;
- reference x0 = V_r z, ż = U_r z, sampled exactly; ideal x_ref the exact solution of (38).

The closed loop is linear and N-periodic. With the augmented state
X = [x, ẋ, xd, ẋd, F_c,k−1, F_e,k−1 … F_e,k−d, z, x_ref, ẋ_ref] it is X_{k+1} = G_k X_k with
G_k ∈ {G_imp, G_adm} (:func:`sample_maps`); the first S = 5 + d entries are the homogeneous
loop whose period map decides stability. :mod:`.loop` runs the same controller sample by
sample (the reference), :mod:`.evaluator` computes J2 and ρ from these maps (fast, exact).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla

from ..._linalg import expm_batch
from ..._validate import as_scalar
from ...exceptions import ParameterError

__all__ = ["AxisModel", "initial_state", "reference_map", "sample_maps", "snap_alpha",
           "tracking_transform"]


@dataclass(frozen=True)
class AxisModel:
    """One axis of the implementation model (docs/models.md): every number it needs.

    Built from a configuration by :func:`hiac_design.design.resolve` (or directly, in a
    notebook); every engine of stage 2 takes these, never a configuration.
    """

    m: float          # robot inertia
    mhat: float       # inertia estimate m̂
    b: float          # viscous friction
    Hm: float
    Cm: float
    Gm: float
    Hd: float
    Cd: float
    Kd: float
    Kd_ref: float     # K'_d
    Lp: float
    Lv: float
    ts: float
    d: int            # force delay in samples
    N: int            # samples per switching period
    Ur: np.ndarray
    Vr: np.ndarray    # this axis' row of V_r
    z0: np.ndarray
    x_init: float = 0.0
    integrator: str = "semi-implicit-euler"

    def __post_init__(self) -> None:
        if self.m + self.Hm <= 0:
            raise ParameterError("m + H_m must be > 0", parameter="implementation.robot_inertia")
        if self.Hd <= 0:
            raise ParameterError("must be > 0", parameter="target.inertia")
        if self.d < 0:
            raise ParameterError("must be >= 0", parameter="implementation.force_delay_samples")
        if self.mhat <= 0:
            raise ParameterError("must be > 0", parameter="implementation.inertia_estimate")

    @property
    def state_dim(self) -> int:
        """Dimension of the homogeneous loop state [x, ẋ, xd, ẋd, F_c,k−1, d force samples]."""
        return 5 + self.d

    def with_(self, **changes) -> AxisModel:
        return replace(self, **changes)


def snap_alpha(alpha: float, N: int) -> tuple[float, int]:
    """Snap α to the grid j/N; return (snapped α, N_i = number of impedance samples)."""
    a = as_scalar(alpha, name="switching.duty_cycle", low=0.0, high=1.0)
    j = round(a * N)
    return j / N, N - j


def reference_map(axis: AxisModel) -> np.ndarray:
    """Exact one-sample map of [x_ref, ẋ_ref, z]: (38) driven by the exosystem."""
    q = axis.Ur.shape[0]
    Ht = axis.Hd + axis.Hm
    ref = np.zeros((2 + q, 2 + q))
    ref[0, 1] = 1.0
    ref[1, 0], ref[1, 1] = -(axis.Kd + axis.Gm) / Ht, -(axis.Cd + axis.Cm) / Ht
    ref[1, 2:] = axis.Kd_ref * axis.Vr / Ht
    ref[2:, 2:] = axis.Ur
    return sla.expm(ref * axis.ts)


def _stack(axes: list[AxisModel], name: str) -> np.ndarray:
    return np.array([getattr(a, name) for a in axes], dtype=float)


def sample_maps(axes: list[AxisModel]) -> tuple[np.ndarray, np.ndarray, int]:
    """Per-sample maps G_imp, G_adm (B, D, D) of the augmented state, and the loop size S.

    All axes must share d, N, t_s and the reference dimension.
    """
    a0 = axes[0]
    d, q, ts = a0.d, a0.Ur.shape[0], a0.ts
    for a in axes:
        if (a.d, a.N, a.ts, a.Ur.shape[0], a.integrator) != (d, a0.N, ts, q, a0.integrator):
            raise ParameterError("a batch must share d, N, t_s and the reference",
                                 parameter="batch")
    B = len(axes)
    S = 5 + d
    D = S + q + 2
    iz, ir = S, S + q  # offsets of z and of [x_ref, ẋ_ref]
    g = {k: _stack(axes, k) for k in ("m", "mhat", "b", "Hm", "Cm", "Gm", "Hd", "Cd", "Kd",
                                      "Kd_ref", "Lp", "Lv")}
    M = g["m"] + g["Hm"]
    # Exact ZOH of the plant, batched.
    aug = np.zeros((B, 3, 3))
    aug[:, 0, 1] = 1.0
    aug[:, 1, 0] = -g["Gm"] / M
    aug[:, 1, 1] = -(g["Cm"] + g["b"]) / M
    aug[:, 1, 2] = 1.0 / M
    E = expm_batch(aug * ts)
    Ad, Bd = E[:, :2, :2], E[:, :2, 2]
    # Exact map of [x_ref, ẋ_ref, z] (38) and of z.
    Ht = g["Hd"] + g["Hm"]
    R = np.zeros((B, 2 + q, 2 + q))
    R[:, 0, 1] = 1.0
    R[:, 1, 0] = -(g["Kd"] + g["Gm"]) / Ht
    R[:, 1, 1] = -(g["Cd"] + g["Cm"]) / Ht
    R[:, 1, 2:] = (g["Kd_ref"] / Ht)[:, None] * np.stack([a.Vr for a in axes])
    R[:, 2:, 2:] = np.stack([a.Ur for a in axes])
    Eref = expm_batch(R * ts)

    def row() -> np.ndarray:
        return np.zeros((B, D))

    X, XD, XDD, XDDOT, FC = 0, 1, 2, 3, 4
    # F_e,k as a row over X.
    fe = row()
    fe[:, X] = -g["Gm"] + g["Hm"] * g["Gm"] / M
    fe[:, XD] = -g["Cm"] + g["Hm"] * (g["Cm"] + g["b"]) / M
    fe[:, FC] = -g["Hm"] / M
    fhat = fe.copy() if d == 0 else row()
    if d:
        fhat[:, 5 + d - 1] = 1.0  # F_e,k−d is the oldest history entry
    x0 = row()
    x0[:, iz:iz + q] = np.stack([a.Vr for a in axes])

    def unit(j: int) -> np.ndarray:
        r = row()
        r[:, j] = 1.0
        return r

    col = lambda v: v[:, None]  # noqa: E731
    ex, exd, exdd, exddot = unit(X), unit(XD), unit(XDD), unit(XDDOT)

    def build(v: np.ndarray, a: np.ndarray) -> np.ndarray:
        G = np.zeros((B, D, D))
        fc = col(g["mhat"]) * v - fhat
        # plant
        G[:, X] = Ad[:, 0, 0, None] * ex + Ad[:, 0, 1, None] * exd + Bd[:, 0, None] * fc
        G[:, XD] = Ad[:, 1, 0, None] * ex + Ad[:, 1, 1, None] * exd + Bd[:, 1, None] * fc
        # desired trajectory
        xddot_next = exddot + ts * a
        G[:, XDDOT] = xddot_next
        if a0.integrator == "semi-implicit-euler":
            G[:, XDD] = exdd + ts * xddot_next
        else:
            G[:, XDD] = exdd + ts * exddot
        G[:, FC] = fc
        if d:  # history shifts: newest F_e,k first
            G[:, 5] = fe
            for j in range(1, d):
                G[:, 5 + j, 5 + j - 1] = 1.0
        G[:, ir:ir + 2, ir:ir + 2] = Eref[:, :2, :2]
        G[:, ir:ir + 2, iz:iz + q] = Eref[:, :2, 2:]
        G[:, iz:iz + q, iz:iz + q] = Eref[:, 2:, 2:]
        return G

    Hd = col(g["Hd"])
    v_imp = (fhat - col(g["Cd"]) * exd - col(g["Kd"]) * ex + col(g["Kd_ref"]) * x0) / Hd
    a_imp = v_imp + col(g["Lv"]) * (exd - exddot) + col(g["Lp"]) * (ex - exdd)
    a_adm = (fhat - col(g["Cd"]) * exddot - col(g["Kd"]) * exdd + col(g["Kd_ref"]) * x0) / Hd
    v_adm = a_adm - col(g["Lv"]) * (exd - exddot) - col(g["Lp"]) * (ex - exdd)
    return build(v_imp, a_imp), build(v_adm, a_adm), S


def initial_state(axes: list[AxisModel]) -> np.ndarray:
    """X_0: x = x_init, ẋ = 0, xd = x, ẋd = 0, F_c,−1 = 0, history = F_e,0, z0, x_ref = x."""
    a0 = axes[0]
    g = {k: _stack(axes, k) for k in ("m", "Hm", "Gm", "x_init")}
    x = g["x_init"]
    fe0 = -(g["Gm"] - g["Hm"] * g["Gm"] / (g["m"] + g["Hm"])) * x
    z0 = np.stack([a.z0 for a in axes])
    zero = np.zeros_like(x)
    return np.column_stack([x, zero, x, zero, zero, *([fe0] * a0.d), z0, x, zero])


def tracking_transform(d: int, q: int) -> np.ndarray:
    """T from the augmented state of :func:`sample_maps` to the *tracking coordinates*.

    [x, ẋ, xd, ẋd, F_c,k−1, F_e history, z, x_ref, ẋ_ref] becomes
    [x, ẋ, x − xd, ẋ − ẋd, F_c,k−1, F_e history, z, x − x_ref, ẋ − ẋ_ref]. The inner-loop gain
    L_p (10⁶ by default) multiplies x − xd, and J2 sums (x − x_ref)²; in the original
    coordinates both are differences of O(1) numbers, and products of the period map
    (Ψ², Ψ⁴, …) commit those cancellations again (~1e-9 relative on J2). In these coordinates
    the small quantities are states of their own. T is integer and an involution (T² = I).
    """
    S = 5 + d
    D = S + q + 2
    T = np.eye(D)
    T[2, 0] = T[3, 1] = 1.0
    T[2, 2] = T[3, 3] = -1.0
    ie = S + q
    T[ie, 0] = T[ie + 1, 1] = 1.0
    T[ie, ie] = T[ie + 1, ie + 1] = -1.0
    return T


# Cheap certificates on Ψ_S^m (m = 2^s >= 256) that decide most verdicts without eigenvalues:
# ρ^m <= ‖Ψ_S^m‖_F, and |tr Ψ_S^m| = |Σ λ^m| <= S ρ^m. A factor of 2 either way keeps the
# certified cells far from the boundary, where rounding in Ψ^m cannot matter.
