"""URDF robots through Pinocchio: any serial robot behind the robot interface of :mod:`.base`.

Why Pinocchio: it is the field's standard rigid-body dynamics library (CRBA, RNEA, ABA, frame
Jacobians and their derivatives, all analytic), maintained, and on the package index as a wheel
(``pin``) with no run-time download; the Franka Panda's description comes packaged too
(``example-robot-data``). Nothing here fetches anything.

The model: the URDF's joints (``locked`` ones — for the Panda its two finger joints — are
fixed at their reference value), the joint friction τ_f = −(c_v q̇ + τ_c sign q̇) (c_v from
the URDF's ``<dynamics damping>`` unless configured), and the estimated model of the
controller: every link's mass and rotational inertia scaled by ``mass_scale`` (0.95 as the
paper's m̂_i), or a second URDF. The task is the translation of ``frame`` in world-aligned
axes (x, y, z): a position task, J the 3 x n translational frame Jacobian; ``task = "pose"``
adds the rotation (6 x n, axes x, y, z, rx, ry, rz).

References
----------
.. [1] J. Carpentier et al., "The Pinocchio C++ library", IEEE/SICE SII 2019.
.. [2] O. Khatib, "A unified approach for motion and force control of robot manipulators:
   the operational space formulation", IEEE J. Robotics and Automation 3(1), 1987.
"""

from __future__ import annotations

import functools
import importlib.metadata
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._install import install_hint
from ..exceptions import NotApplicableError, ParameterError

__all__ = ["PACKAGED", "packaged_urdf"]

# packaged robots: (distribution, path inside it, end-effector point, joints to lock, q0); the
# Panda's point is the tool-centre point between the fingertips (FCI's end effector), 0.1034 m
# beyond the flange panda_hand
PACKAGED = {
    "panda": ("example-robot-data",
              "share/example-robot-data/robots/panda_description/urdf/panda.urdf",
              "panda_hand_tcp", ("panda_finger_joint1", "panda_finger_joint2"),
              (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)),
}


def _pin():
    try:
        import pinocchio
    except ImportError as exc:  # the robots extra is not installed
        raise NotApplicableError(f"URDF robots need Pinocchio: {install_hint('robots')}",
                                 parameter="robot.kind") from exc
    return pinocchio


def _rebuilt(fields: tuple) -> UrdfRobot:
    """The robot of ``fields`` (its constructor's arguments) unpickled in this process: one
    per thread (its Pinocchio data and compiled calls are not shared across threads)."""
    import threading

    return _rebuilt_in(fields, threading.get_ident())


@functools.lru_cache(maxsize=16)
def _rebuilt_in(fields: tuple, thread: int) -> UrdfRobot:
    return UrdfRobot(*fields)


def packaged_urdf(name: str) -> Path:
    """The path of a packaged robot's URDF (installed with its wheel, never downloaded)."""
    if name not in PACKAGED:
        raise ParameterError(f"must be one of {', '.join(PACKAGED)} (or give robot.path)",
                             parameter="robot.model")
    dist, rel = PACKAGED[name][:2]
    try:
        files = importlib.metadata.files(dist) or []
    except importlib.metadata.PackageNotFoundError as exc:
        raise NotApplicableError(f"the {name} description comes with the {dist} package: "
                                 f"{install_hint('robots')}",
                                 parameter="robot.model") from exc
    for f in files:
        if str(f).endswith(rel):
            return Path(f.locate())
    raise NotApplicableError(f"{dist} is installed without {rel}", parameter="robot.model")


@dataclass(frozen=True, eq=False)
class UrdfRobot:
    """A URDF robot (see the module notes); methods take one state or a batch (..., n)."""

    path: str
    frame: str
    locked: tuple[str, ...] = ()
    mass_scale: float = 0.95
    estimated_path: str | None = None
    joint_viscous_friction: float | None = None   # None: the URDF's damping
    joint_coulomb_friction: float = 0.0
    task: str = "position"
    q_ready: tuple[float, ...] | None = None
    _m: object = field(init=False, repr=False)

    @classmethod
    def packaged(cls, name: str = "panda", **kw) -> UrdfRobot:
        path = packaged_urdf(name)  # refuses an unknown name
        _, _, frame, locked, q0 = PACKAGED[name]
        kw.setdefault("frame", frame)
        return cls(path=str(path), locked=locked, q_ready=q0, **kw)

    def __post_init__(self) -> None:
        pin = _pin()
        if not Path(self.path).is_file():
            raise ParameterError(f"{self.path!r} is not a file", parameter="robot.path")
        if self.task not in ("position", "pose"):
            raise ParameterError('must be "position" or "pose"', parameter="robot.task")
        if not self.mass_scale > 0:
            raise ParameterError("must be > 0", parameter="robot.mass_scale")

        def build(path):
            full = pin.buildModelFromUrdf(str(path))
            ids = []
            for name in self.locked:
                if not full.existJointName(name):
                    raise ParameterError(f"{name!r} is not a joint of {path}",
                                         parameter="robot.locked")
                ids.append(full.getJointId(name))
            return (pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full)

        model = build(self.path)
        if self.estimated_path is not None:
            est = build(self.estimated_path)
            # the estimate must describe the same robot: the same joints, in the same order,
            # with the same configuration size (a continuous joint has nq = 2, nv = 1)
            names, est_names = list(model.names)[1:], list(est.names)[1:]
            if (est.nq, est.nv) != (model.nq, model.nv) or est_names != names:
                diff = [n for n in est_names if n not in names][:3] or \
                    [n for n in names if n not in est_names][:3]
                raise ParameterError(
                    f"{self.estimated_path} describes another robot: nq = {est.nq}, nv = "
                    f"{est.nv}, {len(est_names)} joints, where {self.path} has nq = "
                    f"{model.nq}, nv = {model.nv}, {len(names)} joints"
                    + (f" (unlike: {', '.join(diff)})" if diff else " (in another order)")
                    + "; give the estimated model of the same robot",
                    parameter="robot.estimated_path")
        else:
            est = model.copy()
            for i in range(1, est.njoints):
                I = est.inertias[i]
                est.inertias[i] = pin.Inertia(I.mass * self.mass_scale, I.lever,
                                              I.inertia * self.mass_scale)
        if not model.existFrame(self.frame):
            raise ParameterError(f"{self.frame!r} is not a frame of the model",
                                 parameter="robot.frame")
        rows = 3 if self.task == "position" else 6
        if model.nv < rows:  # J (rows x n) must have full row rank for the task-space law
            raise ParameterError(
                f"{self.path} has {model.nv} moving joint(s) after locking; the {self.task} "
                f"task needs at least {rows} (J is {rows} x n); give a robot with {rows} or "
                "more joints", parameter="robot.path")
        cv = (np.asarray(model.damping, dtype=float) if self.joint_viscous_friction is None
              else np.full(model.nv, float(self.joint_viscous_friction)))
        object.__setattr__(self, "_m", {
            "pin": pin, "model": model, "data": model.createData(), "est": est,
            "est_data": est.createData(), "fid": model.getFrameId(self.frame), "cv": cv,
            "ready": np.asarray(pin.neutral(model) if self.q_ready is None else self.q_ready,
                                dtype=float)})
        # a pose task's rotation is log R R_refᵀ (R_ref: the ready pose's; log R jumps at π)
        self._m["R_ref"] = self._placement(self._m["ready"]).rotation.copy()

    def __reduce__(self):
        # the library's model is rebuilt from the URDF in the receiving process (pickling for
        # process pools and Dask workers), once per process and thread: the tasks a worker
        # runs share one robot and so its compiled model (a compile costs seconds)
        return (_rebuilt, ((self.path, self.frame, self.locked, self.mass_scale,
                            self.estimated_path, self.joint_viscous_friction,
                            self.joint_coulomb_friction, self.task, self.q_ready),))

    # --- the robot interface ---------------------------------------------------------------

    @property
    def base_frame(self) -> str:
        """The robot's root link (the first body fixed to the world), e.g. ``panda_link0``."""
        pin, model = self._m["pin"], self._m["model"]
        for f in model.frames:
            if f.parentJoint == 0 and f.type == pin.FrameType.BODY:
                return str(f.name)
        return "universe"

    @property
    def dof(self) -> int:
        return int(self._m["model"].nv)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Every frame of the model (links, joints, fixed frames), in the model's order."""
        return tuple(dict.fromkeys(str(f.name) for f in self._m["model"].frames))

    def has_frame(self, name: str) -> bool:
        """Whether ``name`` is a frame (a link, a joint, a fixed frame) of the model."""
        return bool(self._m["model"].existFrame(str(name)))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The moving joints in the model's order (as a ROS JointState names them)."""
        return tuple(str(n) for n in list(self._m["model"].names)[1:])

    @property
    def prismatic(self) -> tuple[bool, ...]:
        """Per moving joint: a prismatic joint (its position in m, not rad)."""
        return tuple("Prismatic" in j.shortname() or j.shortname().startswith("JointModelP")
                     for j in list(self._m["model"].joints)[1:])

    @property
    def task_axes(self) -> tuple[str, ...]:
        return ("x", "y", "z") + (("rx", "ry", "rz") if self.task == "pose" else ())

    def _each(self, fn, *arrays):
        """Apply fn to one state, or to each state of a batch (leading axes)."""
        a0 = np.asarray(arrays[0], dtype=float)
        if a0.ndim == 1:
            return fn(*(np.asarray(a, dtype=float) for a in arrays))
        flat = [np.asarray(a, dtype=float).reshape(-1, a0.shape[-1]) for a in arrays]
        out = np.array([fn(*row) for row in zip(*flat, strict=True)])
        return out.reshape(*a0.shape[:-1], *out.shape[1:])

    def _md(self, estimated: bool):
        m = self._m
        return (m["est"], m["est_data"]) if estimated else (m["model"], m["data"])

    def inertia(self, q, *, estimated: bool = False) -> np.ndarray:
        pin = self._m["pin"]
        model, data = self._md(estimated)

        def one(q):
            M = pin.crba(model, data, q).copy()
            return np.triu(M) + np.triu(M, 1).T  # the library fills the upper triangle
        return self._each(one, q)

    def coriolis(self, q, qd, *, estimated: bool = False) -> np.ndarray:
        pin = self._m["pin"]
        model, data = self._md(estimated)
        return self._each(lambda q, v: pin.computeCoriolisMatrix(model, data, q, v).copy(),
                          q, qd)

    def gravity(self, q, *, estimated: bool = False) -> np.ndarray:
        pin = self._m["pin"]
        model, data = self._md(estimated)
        return self._each(lambda q: pin.computeGeneralizedGravity(model, data, q).copy(), q)

    def viscous_friction(self) -> np.ndarray:
        return np.diag(self._m["cv"])

    def friction(self, qd) -> np.ndarray:
        qd = np.asarray(qd, dtype=float)
        return -(self._m["cv"] * qd + self.joint_coulomb_friction * np.sign(qd))

    def _placement(self, q):
        pin, model, data, fid = (self._m[k] for k in ("pin", "model", "data", "fid"))
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid]

    def frame_rotation(self, q, frame: str) -> np.ndarray:
        """R of ``frame`` at every q ((K,) 3 x 3): a vector v in that frame is R v in the world."""
        pin, model, data = (self._m[k] for k in ("pin", "model", "data"))
        if not model.existFrame(str(frame)):
            raise ParameterError(f"{frame!r} is not a frame of the robot's model",
                                 parameter="--samples")
        fid = model.getFrameId(str(frame))

        def one(q):
            pin.framesForwardKinematics(model, data, q)
            return data.oMf[fid].rotation.copy()
        return self._each(one, q)

    def position(self, q) -> np.ndarray:
        def one(q):
            M = self._placement(q)
            if self.task == "position":
                return M.translation.copy()
            return np.r_[M.translation, self._m["pin"].log3(M.rotation @ self._m["R_ref"].T)]
        return self._each(one, q)

    def jacobian(self, q) -> np.ndarray:
        pin, model, data, fid = (self._m[k] for k in ("pin", "model", "data", "fid"))
        rows = 3 if self.task == "position" else 6

        def one(q):
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            return J[:rows].copy()
        return self._each(one, q)

    def frame_jacobian(self, q, frame: str) -> np.ndarray:
        """The full 6 x n Jacobian of ``frame`` at q, [linear; angular], at the frame's origin
        and in the world's axes (KDL's ChainJntToJacSolver at that link, from the root)."""
        pin, model, data = (self._m[k] for k in ("pin", "model", "data"))
        if not model.existFrame(str(frame)):
            raise ParameterError(f"{frame!r} is not a frame of the robot's model",
                                 parameter="robot.sensor_frame")
        fid = model.getFrameId(str(frame))
        return self._each(lambda q: pin.computeFrameJacobian(
            model, data, q, fid, pin.LOCAL_WORLD_ALIGNED).copy(), q)

    def jdot_qdot(self, q, qd) -> np.ndarray:
        """J̇ q̇: the frame's classical acceleration at q̈ = 0 (world-aligned)."""
        pin, model, data, fid = (self._m[k] for k in ("pin", "model", "data", "fid"))

        def one(q, v):
            pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
            a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            return a.linear.copy() if self.task == "position" else np.r_[a.linear, a.angular]
        return self._each(one, q, qd)

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint position limits of the URDF."""
        model = self._m["model"]
        return (np.asarray(model.lowerPositionLimit, dtype=float).copy(),
                np.asarray(model.upperPositionLimit, dtype=float).copy())

    @property
    def torque_limits(self) -> np.ndarray:
        """|τ| per joint the URDF allows (its ``effort``)."""
        return np.asarray(self._m["model"].effortLimit, dtype=float).copy()

    @property
    def velocity_limits(self) -> np.ndarray:
        """|q̇| per joint the URDF allows (its ``velocity``)."""
        return np.asarray(self._m["model"].velocityLimit, dtype=float).copy()

    # --- for the simulator -----------------------------------------------------------------

    def nonlinear(self, q, qd) -> np.ndarray:
        """C(q, q̇) q̇ + G(q) of the true model (RNEA at q̈ = 0)."""
        pin, model, data = (self._m[k] for k in ("pin", "model", "data"))
        return self._each(lambda q, v: pin.nonLinearEffects(model, data, q, v).copy(), q, qd)

    def acceleration(self, q, qd, tau, env, axis: int) -> np.ndarray:
        """(q̈, J_a, J̇_a q̇, a) of one state with the environment along the translational task
        ``axis`` riding on the frame, env = (H_m, C_m, G_m, a_c):
        (H + H_m J_aᵀ J_a) q̈ = τ + τ_f − C q̇ − G − J_aᵀ (H_m J̇_a q̇ + C_m ȧ + G_m (a − a_c))."""
        from .environment import env_rows, in_contact

        pin, model, data, fid = (self._m[k] for k in ("pin", "model", "data", "fid"))
        pin.computeAllTerms(model, data, q, qd)
        M = np.triu(data.M) + np.triu(data.M, 1).T
        Ja = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[axis]
        pin.forwardKinematics(model, data, q, qd, np.zeros(model.nv))
        a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        jdq = a.linear[axis]
        pos = pin.updateFramePlacement(model, data, fid).translation[axis]
        Hm, Cm, Gm, ac = (float(v) for v in in_contact(env_rows(np.asarray(env)[:, None])[:, 0],
                                                       pos, float(Ja @ qd)))
        rhs = (tau + self.friction(qd) - data.nle
               - Ja * (Hm * jdq + Cm * (Ja @ qd) + Gm * (pos - ac)))
        return np.linalg.solve(M + Hm * np.outer(Ja, Ja), rhs), Ja, jdq, pos

    def compiled(self, *, jit: bool = True):
        """The model in casadi's algebra, compiled (:mod:`.urdf_casadi`), or None where it is
        not written there (joints other than 1-DOF revolute/prismatic, or ``task = "pose"``)."""
        from . import urdf_casadi

        key = "casadi_jit" if jit else "casadi"
        if key not in self._m:
            m = self._m
            ok = self.task == "position" and urdf_casadi.supported(m["model"]) \
                and urdf_casadi.supported(m["est"])
            self._m[key] = (urdf_casadi.UrdfCasadi(m["model"], m["est"], m["fid"], m["cv"],
                                                   self.joint_coulomb_friction, jit=jit)
                            if ok else None)
        return self._m[key]

    def controller_terms(self, q, qd, *, gravity: str = "estimated", jit: bool = True):
        """(position, J, J̇ q̇, Ĥ, Ĉ q̇ + Ĝ) of a batch (runs, n) in one compiled call (Ĝ → G
        for ``gravity = "exact"``), or None where the model is not compiled."""
        c = self.compiled(jit=jit)
        if c is None:
            return None
        R = q.shape[0]
        key = ("terms", R, jit)
        if key not in self._m:
            self._m[key] = c.terms.map(R)
        pos, J, jdq, Hh, nle_h, nle_g = self._m[key](q.T, qd.T)
        n = self.dof
        J = np.asarray(J).reshape(3, R, n).transpose(1, 0, 2)
        Hh = np.asarray(Hh).reshape(n, R, n).transpose(1, 0, 2)
        return (np.asarray(pos).T, J, np.asarray(jdq).T, Hh,
                np.asarray(nle_g if gravity == "exact" else nle_h).T)

    def plant(self, *, steps: int, h: float, axis: int, runs: int | None = None,
              jit: bool = True):
        """(hold, sensor) for the simulator: ``steps`` RK4 steps of ``h`` with the torque held,
        and the environment force along ``axis``; both on batches (runs, n): one compiled
        call for the batch where the model is compiled (:meth:`compiled`), else run by run
        through Pinocchio."""
        if axis not in (0, 1, 2):
            raise ParameterError("the environment acts along a translation (x, y or z)",
                                 parameter="robot.axis")
        from .environment import env_rows

        c = self.compiled(jit=jit) if runs is not None else None
        if c is not None:
            step, acc = c.hold(steps, h, runs)
            sel = np.zeros((3, runs))
            sel[axis] = 1.0

            def hold_c(Q, V, T, env):
                Qn, Vn = step(Q.T, V.T, T.T, env_rows(env), sel)
                return np.asarray(Qn).T, np.asarray(Vn).T

            def sensor_c(Q, V, T, env):
                return np.asarray(acc(Q.T, V.T, T.T, env_rows(env), sel)[1]).ravel()

            return hold_c, sensor_c

        def f(q, v, tau, env):
            return self.acceleration(q, v, tau, env, axis)[0]

        from .environment import rk4_held

        def hold(Q, V, T, env):
            Q, V = Q.copy(), V.copy()
            for r in range(Q.shape[0]):
                q, v, tau, e = Q[r], V[r], T[r], env[:, r]
                if not np.all(np.isfinite(q)):
                    continue
                q, v = rk4_held(lambda q, v, tau=tau, e=e: f(q, v, tau, e), q, v, h, steps)
                Q[r], V[r] = q, v
            return Q, V

        def sensor(Q, V, T, env):
            out = np.empty(Q.shape[0])
            for r in range(Q.shape[0]):
                e = env[:, r]
                qdd, Ja, jdq, pos = self.acceleration(Q[r], V[r], T[r], e, axis)
                out[r] = -(e[0] * (Ja @ qdd + jdq) + e[1] * (Ja @ V[r]) + e[2] * (pos - e[3]))
            return out

        return hold, sensor

    def _solve_ik(self, goal, q, iterations: int, tol: float):
        """Damped least squares on the 6-D pose error from q; (q, error norm)."""
        pin, model, data, fid = (self._m[k] for k in ("pin", "model", "data", "fid"))
        err = np.inf
        for _ in range(iterations):
            iMd = self._placement(q).actInv(goal)
            e = pin.log6(iMd).vector
            err = float(np.linalg.norm(e))
            if err < tol:
                break
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
            J = -pin.Jlog6(iMd.inverse()) @ J
            q = pin.integrate(model, q, -J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), e))
        return q, err

    def inverse_kinematics(self, position, *, q_start=None, iterations: int = 300,
                           tol: float = 1e-10, restarts: int = 200) -> np.ndarray:
        """q with the frame at ``position`` (x, y, z) and the orientation it has at the ready
        pose, within the joint limits, on the branch of ``q_start`` (default: the ready pose).

        Damped least squares from ``q_start``; when that ends outside the joint limits or
        does not converge, from ``restarts`` seeded random configurations within the limits,
        keeping the solution nearest ``q_start`` (a redundant robot has many branches: the
        Panda about 30 for one hand pose). :attr:`last_ik` says which was taken.
        """
        pin = self._m["pin"]
        target = np.asarray(position, dtype=float)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ParameterError("must be 3 finite coordinates (x, y, z) in metres",
                                 parameter="robot.position")
        ready = self._m["ready"]
        seed = ready if q_start is None else np.asarray(q_start, dtype=float)
        goal = pin.SE3(self._m["R_ref"], target)
        lo, hi = self.joint_limits

        def inside(q):
            return bool(np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9))

        q, err = self._solve_ik(goal, seed.copy(), iterations, tol)
        if err < tol and inside(q):
            self._m["last_ik"] = "continued from the seed configuration"
            return q
        rng = np.random.default_rng(0)  # seeded: the same branch every time
        found = []
        for _ in range(restarts):
            q, err = self._solve_ik(goal, rng.uniform(lo, hi), iterations, tol)
            if err < tol and inside(q):
                found.append(q)
        if not found:
            raise ParameterError(f"{target.tolist()} m is not reached within the joint limits "
                                 f"from the seed nor from {restarts} seeded starts; give q0 "
                                 "instead", parameter="robot.position")
        best = min(found, key=lambda q: float(np.linalg.norm(q - seed)))
        self._m["last_ik"] = (f"nearest the seed among {len(found)} solutions within the "
                              f"joint limits from {restarts} seeded starts")
        return best

    @property
    def last_ik(self) -> str:
        """How the last inverse kinematics chose its branch."""
        return self._m.get("last_ik", "")
