"""The two-link arm of Section 4: (62)–(63) with the parameters of Table I.

Point masses m1, m2 at the distal ends of links l1, l2 (that is what the printed H of (63)
is), gravity g along −Y, joint friction τ_f = −(c_v q̇ + τ_c sign q̇). The controller's model
has the estimated masses m̂_i (0.95 kg). Task coordinates are the end effector's (X, Y).

:func:`derive_two_link` derives H, C, G from the Lagrangian with sympy; the tests prove them
equal to the printed (63) (H and G exactly; the printed C gives the Lagrangian's Coriolis
vector C q̇ exactly and makes Ḣ − 2C skew-symmetric), and the numeric methods here equal the
symbolic ones on random states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_scalar, as_vector
from ..exceptions import ParameterError

__all__ = ["derive_axis_reduction"]

GRAVITY = 9.81


@dataclass(frozen=True)
class TwoLinkArm:
    """Table I: link masses and lengths, estimated masses, joint friction."""

    link_masses: tuple[float, float] = (1.0, 1.0)
    estimated_link_masses: tuple[float, float] = (0.95, 0.95)
    link_lengths: tuple[float, float] = (0.8, 0.8)
    joint_viscous_friction: float = 0.4
    joint_coulomb_friction: float = 0.1
    g: float = GRAVITY
    torque_limits: tuple[float, float] | None = None    # N·m per joint (None: not given)
    velocity_limits: tuple[float, float] | None = None  # rad/s per joint

    def __post_init__(self) -> None:
        for name in ("link_masses", "estimated_link_masses", "link_lengths"):
            v = as_vector(getattr(self, name), name=name, size=2)
            if np.any(v <= 0):
                raise ParameterError("must be > 0", parameter=name)
            object.__setattr__(self, name, (float(v[0]), float(v[1])))
        for name in ("joint_viscous_friction", "joint_coulomb_friction", "g"):
            object.__setattr__(self, name, as_scalar(getattr(self, name),
                                                     name=name, low=0.0))

    dof = 2
    task_axes = ("X", "Y")
    joint_names = ("joint1", "joint2")  # as a log names them (shoulder, elbow)
    frame = "end effector (X, Y)"

    def _m(self, estimated: bool) -> tuple[float, float]:
        return self.estimated_link_masses if estimated else self.link_masses

    # Every method takes one state (q of shape (2,)) or a batch (shape (..., 2)).

    def inertia(self, q, *, estimated: bool = False) -> np.ndarray:
        """H(q) of (63)."""
        m1, m2 = self._m(estimated)
        l1, l2 = self.link_lengths
        c2 = np.cos(np.asarray(q)[..., 1])
        h11 = m2 * l2**2 + 2 * m2 * l1 * l2 * c2 + (m1 + m2) * l1**2
        h12 = m2 * l2**2 + m2 * l1 * l2 * c2
        return _mat(h11, h12, h12, m2 * l2**2)

    def coriolis(self, q, qd, *, estimated: bool = False) -> np.ndarray:
        """C(q, q̇) of (63)."""
        _, m2 = self._m(estimated)
        l1, l2 = self.link_lengths
        q, qd = np.asarray(q), np.asarray(qd)
        h = m2 * l1 * l2 * np.sin(q[..., 1])
        return _mat(-h * qd[..., 1], -h * (qd[..., 0] + qd[..., 1]), h * qd[..., 0], 0.0)

    def gravity(self, q, *, estimated: bool = False) -> np.ndarray:
        """G(q) of (63), gravity along −Y."""
        m1, m2 = self._m(estimated)
        l1, l2 = self.link_lengths
        q = np.asarray(q)
        c1, c12 = np.cos(q[..., 0]), np.cos(q[..., 0] + q[..., 1])
        return np.stack([m2 * l2 * self.g * c12 + (m1 + m2) * l1 * self.g * c1,
                         m2 * l2 * self.g * c12], axis=-1)

    def viscous_friction(self) -> np.ndarray:
        return self.joint_viscous_friction * np.eye(2)

    def friction(self, qd) -> np.ndarray:
        """τ_f = −(c_v q̇ + τ_c sign q̇)."""
        qd = np.asarray(qd, dtype=float)
        return -(self.joint_viscous_friction * qd + self.joint_coulomb_friction * np.sign(qd))

    def position(self, q) -> np.ndarray:
        l1, l2 = self.link_lengths
        q = np.asarray(q)
        return np.stack([l1 * np.cos(q[..., 0]) + l2 * np.cos(q[..., 0] + q[..., 1]),
                         l1 * np.sin(q[..., 0]) + l2 * np.sin(q[..., 0] + q[..., 1])], axis=-1)

    def jacobian(self, q) -> np.ndarray:
        """J of (63) without the noise: ∂(X, Y)/∂q."""
        l1, l2 = self.link_lengths
        q = np.asarray(q)
        s1, c1 = np.sin(q[..., 0]), np.cos(q[..., 0])
        s12, c12 = np.sin(q[..., 0] + q[..., 1]), np.cos(q[..., 0] + q[..., 1])
        return _mat(-(l1 * s1 + l2 * s12), -l2 * s12, l1 * c1 + l2 * c12, l2 * c12)

    def jdot_qdot(self, q, qd) -> np.ndarray:
        """J̇ q̇, the task acceleration at q̈ = 0."""
        l1, l2 = self.link_lengths
        q, qd = np.asarray(q), np.asarray(qd)
        w1, w12 = qd[..., 0], qd[..., 0] + qd[..., 1]
        a1, a12 = q[..., 0], q[..., 0] + q[..., 1]
        return np.stack([-l1 * np.cos(a1) * w1**2 - l2 * np.cos(a12) * w12**2,
                         -l1 * np.sin(a1) * w1**2 - l2 * np.sin(a12) * w12**2], axis=-1)

    def inverse_kinematics(self, position, *, q_start=None) -> np.ndarray:
        """q with the end effector at ``position`` (X, Y) on the elbow branch of ``q_start``:
        q2 ∈ [0, π] (the default) or, when q_start has q2 < 0, q2 ∈ [−π, 0]."""
        X, Y = as_vector(position, name="robot.start", size=2)
        l1, l2 = self.link_lengths
        c2 = (X**2 + Y**2 - l1**2 - l2**2) / (2 * l1 * l2)
        if not -1.0 <= c2 <= 1.0:
            raise ParameterError(f"({X:g}, {Y:g}) m is outside the arm's workspace "
                                 f"(reach {l1 + l2:g} m)", parameter="robot.start")
        q2 = float(np.arccos(c2))
        if q_start is not None and float(np.asarray(q_start, dtype=float)[1]) < 0:
            q2 = -q2
        q1 = float(np.arctan2(Y, X) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2)))
        return np.array([q1, q2])


def _mat(a, b, c, d) -> np.ndarray:
    """[[a, b], [c, d]] for scalars or batches (the last two axes are the matrix)."""
    a, b, c, d = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a, b, c, d)))
    return np.stack([np.stack([a, b], axis=-1), np.stack([c, d], axis=-1)], axis=-2)


def derive_two_link():
    """H, C q̇ and G of the arm from its Lagrangian (sympy), and the symbols used.

    Returns (H, Cqd, G, symbols) with ``symbols`` = (q1, q2, qd1, qd2, m1, m2, l1, l2, g).
    """
    import sympy as sp

    q1, q2, qd1, qd2 = sp.symbols("q1 q2 qd1 qd2", real=True)
    m1, m2, l1, l2, g = sp.symbols("m1 m2 l1 l2 g", positive=True)
    t = sp.Symbol("t")
    th1, th2 = sp.Function("th1")(t), sp.Function("th2")(t)
    p1 = sp.Matrix([l1 * sp.cos(th1), l1 * sp.sin(th1)])           # mass 1: end of link 1
    p2 = p1 + sp.Matrix([l2 * sp.cos(th1 + th2), l2 * sp.sin(th1 + th2)])
    v1, v2 = p1.diff(t), p2.diff(t)
    T = sp.Rational(1, 2) * (m1 * v1.dot(v1) + m2 * v2.dot(v2))
    V = g * (m1 * p1[1] + m2 * p2[1])                                # gravity along −Y
    L = T - V
    qs = [th1, th2]
    eqs = [sp.diff(L.diff(q.diff(t)), t) - L.diff(q) for q in qs]    # = τ
    acc = [q.diff(t, 2) for q in qs]
    H = sp.Matrix(2, 2, lambda i, j: sp.expand(eqs[i]).coeff(acc[j]))
    rest = sp.Matrix([sp.expand(e - sum(H[i, j] * acc[j] for j in range(2)))
                      for i, e in enumerate(eqs)])
    G = rest.subs({qs[0].diff(t): 0, qs[1].diff(t): 0})
    Cqd = rest - G
    sub = {qs[0].diff(t): qd1, qs[1].diff(t): qd2}
    sub2 = {th1: q1, th2: q2}
    H, Cqd, G = (sp.simplify(M.subs(sub).subs(sub2)) for M in (H, Cqd, G))
    return H, Cqd, G, (q1, q2, qd1, qd2, m1, m2, l1, l2, g)


def printed_63(symbols):
    """H, C and G exactly as printed in (63), in the symbols of :func:`derive_two_link`."""
    import sympy as sp

    q1, q2, qd1, qd2, m1, m2, l1, l2, g = symbols
    c2, s2 = sp.cos(q2), sp.sin(q2)
    c1, c12 = sp.cos(q1), sp.cos(q1 + q2)
    H = sp.Matrix([[m2 * l2**2 + 2 * m2 * l1 * l2 * c2 + (m1 + m2) * l1**2,
                    m2 * l2**2 + m2 * l1 * l2 * c2],
                   [m2 * l2**2 + m2 * l1 * l2 * c2, m2 * l2**2]])
    C = sp.Matrix([[-m2 * l1 * l2 * s2 * qd2, -m2 * l1 * l2 * s2 * (qd1 + qd2)],
                   [m2 * l1 * l2 * s2 * qd1, 0]])
    G = sp.Matrix([m2 * l2 * g * c12 + (m1 + m2) * l1 * g * c1, m2 * l2 * g * c12])
    return H, C, G


def derive_axis_reduction():
    """The per-axis model of the arm along X, derived with sympy from the closed loop.

    The arm's joint dynamics (:func:`derive_two_link`, true masses m_i) under the computed
    torque of the estimated masses m̂_i with the exact Jacobian,
    τ = Ĥ J⁻¹ (v − J̇ q̇) + Ĉ q̇ + Ĝ − Jᵀ F̂, and an environment force F_e along X give the task
    acceleration ẍ = J q̈ + J̇ q̇. Along X: 1/m = ∂ẍ_X/∂F_e, m̂/m = ∂ẍ_X/∂v_X, −b/m the
    derivative along the velocity q̇ = J⁻¹ e_X ẋ_X at q̇ = 0, and f/m its value at rest with
    v = 0 and no force. Returns sympy expressions (m, m̂, b, f) and the symbols
    (q1, q2, m1, m2, m̂1, m̂2, l1, l2, g, c_v).
    """
    import sympy as sp

    H, Cqd, G, (q1, q2, qd1, qd2, m1, m2, l1, l2, g) = derive_two_link()
    mh1, mh2, cv = sp.symbols("mh1 mh2 c_v", positive=True)
    est = {m1: mh1, m2: mh2}
    Hh, Cqdh, Gh = H.subs(est), Cqd.subs(est), G.subs(est)
    v1, v2, Fe, F1, F2, s = sp.symbols("v1 v2 F_e Fh1 Fh2 s", real=True)
    X = l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2)
    Y = l1 * sp.sin(q1) + l2 * sp.sin(q1 + q2)
    qv = sp.Matrix([q1, q2])
    J = sp.Matrix([X, Y]).jacobian(qv)
    qd = sp.Matrix([qd1, qd2])
    jdq = (J * qd).jacobian(qv) * qd
    Jinv = J.inv()
    tau = Hh * Jinv * (sp.Matrix([v1, v2]) - jdq) + Cqdh + Gh - J.T * sp.Matrix([F1, F2])
    qdd = H.inv() * (tau - cv * qd - Cqd - G + J.T * sp.Matrix([Fe, 0]))
    xdd = (J * qdd + jdq)[0]
    rest = {qd1: 0, qd2: 0, v1: 0, v2: 0, Fe: 0, F1: 0, F2: 0}
    inv_m = sp.diff(xdd, Fe).subs(rest)
    m = 1 / inv_m
    mhat = m * sp.diff(xdd, v1).subs(rest)
    along = Jinv * sp.Matrix([s, 0])  # q̇ of a motion along X at speed s
    b = -m * sp.diff(xdd.subs({qd1: along[0], qd2: along[1]}), s).subs({s: 0, **rest})
    f = m * xdd.subs(rest)
    return m, mhat, b, f, (q1, q2, m1, m2, mh1, mh2, l1, l2, g, cv)
