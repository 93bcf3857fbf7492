"""A robot in the loop: the force sensor, the computed torque, many runs batched.

The loop both stages of HIAC share on the robot (docs/models.md, section 4; the paper's
(62)–(64)); the plant is the engine's (:mod:`.native_engine`, :mod:`.mujoco_engine`). On the
two-link arm the environment is along X only, in permanent contact, its mass riding on the end
effector:

    (H + H_m J_Xᵀ J_X) q̈ = τ + τ_f − C q̇ − G − J_Xᵀ (H_m J̇_X q̇ + C_m Ẋ + G_m (X − X_c)),

F_e,X = −(H_m Ẍ + C_m Ẋ + G_m (X − X_c)), F_e,Y = 0, task coordinates x = [X − X_c, Y − Y_c]
from the start point (X_c, Y_c) where the environment is at rest; q(0) by inverse kinematics,
q̇(0) = 0, no torque before the first sample.

Every t_s the sensor reads F_e,k (``force_sampling``: "before-command", at t_k⁻ with the torque
of the interval that ended; "after-command", at t_k with the torque just commanded, which needs
a delay d >= 1); the controller uses F̂_k = [F_e,X,k−d + n, n] (samples before k = 0 equal the
force at rest before the first command). The controller runs M = ``controller_substeps`` times
per t_s (every h = t_s/M, F̂ held): a task controller gives the commanded task acceleration v,
and the computed torque of the estimated model with the noisy Jacobian Ĵ = J + N is

    τ = Ĥ Ĵ⁻¹ (v − J̇ q̇) + Ĉ q̇ + Ĝ − Ĵᵀ F̂,

held over h while the plant is integrated by classical RK4 (``rk4_steps`` steps per t_s). The
noise (σ per entry, drawn anew every t_s) is seeded.

Many runs advance together: every state is an array over runs. A run whose state stops being
finite or whose position leaves the task's expected position by more than 1 m has diverged;
it is frozen (so it cannot overflow the batch) and marked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .._deprecation import renamed
from ..exceptions import ParameterError
from ..params import CONTACTS, check_conventions
from .measure import VelocityReader
from .native_engine import URDF_JIT_WORK
from .start import approach_state, check_run_work

__all__ = ["LoopState", "RobotTrace", "TaskController", "run_robot"]

BOUND = 1.0  # m: a position error this large is a divergence on a 1.6 m arm


class TaskController(Protocol):
    """A batched task-space controller: the command of every run, a task acceleration
    through the computed torque or a task force (its ``output``:
    :class:`hiac_design.controllers.ReferenceTask`)."""

    def expected(self, k: int) -> np.ndarray:
        """(runs, 2) position the task asks for at sample k (the divergence test's centre)."""

    def command(self, k: int, s: int, pos: np.ndarray, xdot: np.ndarray,
                F_hat: np.ndarray) -> np.ndarray:
        """(runs, 2) command at t_k + s h (an acceleration, or a force); advances the
        controller's state."""


@dataclass(frozen=True, eq=False)
class RobotTrace:
    """What the arm did, per run and sample: positions, forces, torques, joint states."""

    t: np.ndarray
    x: np.ndarray          # (runs, K, 2) task position from the start point
    expected: np.ndarray   # (runs, K, 2) what the controller asked for (divergence centre)
    force: np.ndarray      # (runs, K) F_e,X as the sensor read it at t_k
    torque: np.ndarray     # (runs, K, 2) torque of the first controller step of each sample
    q: np.ndarray
    qd: np.ndarray
    alive: np.ndarray      # (runs,) False: diverged (non-finite or beyond BOUND)
    final: LoopState | None = None  # the loop's whole state after the last sample


@dataclass(frozen=True, eq=False)
class LoopState:
    """The loop's whole state between two samples, per run: what one sample maps to the next.

    ``q``, ``qd`` (runs, n): the robot; ``tau`` (runs, n): the torque held over the interval
    that just ended (the sensor's force at t_k⁻ depends on it); ``history`` (runs, max(d, 1)):
    the delay line of force samples, newest first; ``filtered`` (runs, task axes): the force
    filter's last output; the controller's own state (the desired trajectory) is the
    controller's (:meth:`TaskController.state`). The environment has none of its own: attached,
    its mass rides on the end effector.
    """

    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    history: np.ndarray
    filtered: np.ndarray
    # with a measured velocity: the joint angles at the controller's last instant, and the
    # velocity filter's last output (None: the velocity is read as the sample q̇)
    q_prev: np.ndarray | None = None
    qd_filtered: np.ndarray | None = None


# the null space of a redundant robot's task holds q0 with this joint stiffness and damping
# (per unit of estimated inertia: 5 rad/s, critically damped)
NULL_STIFFNESS, NULL_DAMPING = 25.0, 10.0


def _progress(steps, label: str | None):
    """``steps``, with a progress bar on stderr when a label is given (tqdm)."""
    if label is None:
        return steps
    from .._progress import bar as tqdm

    return tqdm(steps, desc=label, unit="sample", leave=False, mininterval=1.0)


def _terms(robot, q, qd, gravity: str, jit: bool):
    """(position, J, J̇ q̇, Ĥ, Ĉ q̇ + Ĝ) of a batch: one compiled call where the robot has one,
    else the robot's methods."""
    fast = getattr(robot, "controller_terms", None)
    out = fast(q, qd, gravity=gravity, jit=jit) if fast is not None else None
    if out is not None:
        return out
    Hh = robot.inertia(q, estimated=True)
    nle = (np.einsum("rij,rj->ri", robot.coriolis(q, qd, estimated=True), qd)
           + robot.gravity(q, estimated=gravity != "exact"))
    return robot.position(q), robot.jacobian(q), robot.jdot_qdot(q, qd), Hh, nle


def computed_torque(robot, q, qd, J, jdq, v, F_hat, *, q_null=None,
                    gravity: str = "estimated") -> np.ndarray:
    """The toolbox's computed-torque law on a batch of states (runs, n).

    With the estimated model Ĥ, Ĉ, Ĝ (Ĝ → G for ``gravity = "exact"``, a torque interface that
    compensates gravity with the robot's own model) and the controller's Jacobian ``J`` (Ĵ):

        τ = Ĥ Ĵ⁻¹ (v − J̇ q̇) + Ĉ q̇ + Ĝ − Ĵᵀ F̂                                    (square Ĵ)
        τ = Ĵᵀ Λ̂ (v − J̇ q̇) + Ĉ q̇ + Ĝ − Ĵᵀ F̂ + (I − Ĵᵀ J̄ᵀ) Ĥ τ₀                 (redundant)

    with Λ̂ = (Ĵ Ĥ⁻¹ Ĵᵀ)⁻¹, J̄ = Ĥ⁻¹ Ĵᵀ Λ̂ and τ₀ = −NULL_STIFFNESS (q − q_null) − NULL_DAMPING q̇
    holding the null space (it does not reach the task: Ĵ Ĥ⁻¹ (I − Ĵᵀ J̄ᵀ) = 0).
    """
    Hh = robot.inertia(q, estimated=True)
    nle = (np.einsum("rij,rj->ri", robot.coriolis(q, qd, estimated=True), qd)
           + robot.gravity(q, estimated=gravity != "exact"))
    return _torque(Hh, nle, q, qd, J, jdq, v, F_hat, q_null)


def _torque(Hh, nle, q, qd, J, jdq, v, F_hat, q_null) -> np.ndarray:
    """:func:`computed_torque` from Ĥ and Ĉ q̇ + Ĝ of the batch."""
    if J.shape[1] == J.shape[2]:
        return (np.einsum("rij,rj->ri", Hh, np.linalg.solve(J, (v - jdq)[..., None])[..., 0])
                + nle - np.einsum("rji,rj->ri", J, F_hat))
    Lam, null = _operational(Hh, q, qd, J, q_null)
    return (np.einsum("rji,rj->ri", J, np.einsum("rij,rj->ri", Lam, v - jdq) - F_hat)
            + nle + null)


def _operational(Hh, q, qd, J, q_null):
    """(Λ̂, the null-space torque) of a redundant robot's batch: Λ̂ = (Ĵ Ĥ⁻¹ Ĵᵀ)⁻¹ and
    (I − Ĵᵀ J̄ᵀ) Ĥ τ₀ with J̄ = Ĥ⁻¹ Ĵᵀ Λ̂, holding q_null (see :func:`computed_torque`)."""
    HiJt = np.linalg.solve(Hh, np.swapaxes(J, 1, 2))          # Ĥ⁻¹ Ĵᵀ
    Lam = np.linalg.inv(J @ HiJt)                              # Λ̂
    Jbar = HiJt @ Lam                                          # J̄
    q_null = q[0] if q_null is None else q_null
    tau0 = np.einsum("rij,rj->ri", Hh, -NULL_STIFFNESS * (q - q_null) - NULL_DAMPING * qd)
    null = tau0 - np.einsum("rji,rj->ri", J, np.einsum("rij,rj->ri",
                                                      np.swapaxes(Jbar, 1, 2), tau0))
    return Lam, null


def _command_torque(controller, Hh, nle, q, qd, J, jdq, u, F_hat, q_null) -> np.ndarray:
    """The torque of a task controller's command ``u`` (its ``output``): a task acceleration
    through the computed torque (with its −ĴᵀF̂ term where the controller ``cancels_force``),
    or a task force F as ĴᵀF + Ĉ q̇ + Ĝ (+ the null space held, on a redundant robot)."""
    if getattr(controller, "output", "acceleration") == "force":
        tau = np.einsum("rji,rj->ri", J, u) + nle
        return tau if J.shape[1] == J.shape[2] else tau + _operational(Hh, q, qd, J,
                                                                       q_null)[1]
    if not getattr(controller, "cancels_force", True):
        F_hat = np.zeros_like(F_hat)
    return _torque(Hh, nle, q, qd, J, jdq, u, F_hat, q_null)


def _check_loop(loop, *, runs: int, samples: int) -> None:
    """The loop's settings refused before any work, each by its key."""
    d, M, rk4_steps, robot = int(loop.d), int(loop.M), int(loop.rk4_steps), loop.robot
    if d < 0:
        raise ParameterError("must be >= 0", parameter="force_delay_samples")
    if loop.gravity not in ("estimated", "exact"):
        raise ParameterError(f"must be estimated or exact, got {loop.gravity!r}",
                             parameter="gravity")
    check_conventions({"force_sampling": loop.force_sampling}, force_delay_samples=d)
    a_f = float(loop.force_filter)
    if not (np.isfinite(a_f) and 0.0 < a_f <= 1.0):
        raise ParameterError(f"must be in (0, 1] (1: no filter), got {loop.force_filter!r}",
                             parameter="force_filter")
    if M < 1 or rk4_steps < 1 or rk4_steps % M:
        raise ParameterError(f"the plant's {rk4_steps} RK4 steps per t_s must be a multiple of "
                             f"controller_substeps = {M}",
                             parameter="controller_substeps")
    n = robot.dof
    check_run_work(runs=runs, samples=samples, rk4_steps=rk4_steps, joints=n,
                   task=len(getattr(robot, "task_axes", "xyz")))
    q_start = np.asarray(loop.q0, dtype=float)
    if q_start.shape != (n,) or not np.all(np.isfinite(q_start)):
        raise ParameterError(f"must be {n} finite joint angles", parameter="q0")
    if loop.contact not in CONTACTS:
        raise ParameterError(f"must be attached or unilateral, got {loop.contact!r}",
                             parameter="contact")


def _at_rest(Fe: np.ndarray, *, d: int, nt: int, axis: int):
    """The delay line and the force filter before the first sample: the force at rest."""
    filtered = np.zeros((Fe.size, nt))
    filtered[:, axis] = Fe
    return np.tile(Fe[:, None], (1, max(d, 1))), filtered


def _engine_plant(loop, env, *, runs: int, steps: int, h: float, work: int):
    """The engine's (hold, sensor), from the one registry of engines."""
    from ..engines import plant_of

    return plant_of(loop.engine)(loop.robot, steps=steps, h=h, runs=runs, axis=int(loop.axis),
                                 env=env, q0=np.asarray(loop.q0, dtype=float),
                                 contact=loop.contact, side=float(loop.side), work=work)


def _start(loop, p0: np.ndarray, R: int, initial: LoopState | None):
    """(q, q̇, τ, the delay line, the filter) of every run at the first sample: ``initial``'s,
    else the approach's start with the torque that balances gravity (a zero torque would let
    the robot fall, and the environment's force at t_0⁻ would kick the first samples'
    measurement, which the linear model starts at rest with); the delay line and the filter
    None: the force at rest, set at the first sample."""
    robot, n = loop.robot, loop.robot.dof
    q_init, qd_init = approach_state(robot, loop.q0, p0, axis=int(loop.axis),
                                     side=float(loop.side), approach=loop.approach,
                                     contact=loop.contact, sample_time=float(loop.ts))
    if initial is None:
        q, qd = np.tile(q_init, (R, 1)), np.tile(qd_init, (R, 1))
        tau = np.asarray(robot.gravity(q, estimated=False), dtype=float).reshape(R, n)
        return q, qd, tau, None, None
    q, qd = (np.array(v, dtype=float).reshape(R, n) for v in (initial.q, initial.qd))
    tau = np.array(initial.tau, dtype=float).reshape(R, n)
    history = np.array(initial.history, dtype=float).reshape(R, max(int(loop.d), 1))
    filtered = np.array(initial.filtered, dtype=float).reshape(R, p0.size)
    return q, qd, tau, history, filtered


def run_robot(loop, controller: TaskController, *, stiffness: np.ndarray, samples: int,
              initial: LoopState | None = None, plant=None,
              progress: str | None = None) -> RobotTrace:
    """Advance every run of ``controller`` on the robot for ``samples`` samples of t_s.

    ``loop`` is the robot's loop (:class:`~.floquet.RobotLoop`: the robot, its start
    configuration q0, the task axis, t_s, d, M, the plant's RK4 steps, the conventions, the
    force filter, the measurements, the environment's H_m and C_m, the engine, the contact,
    the approach, the side and the noise); ``stiffness`` the environment's k_e of each run.
    The environment acts along the task axis and is at rest at q0. The torque is the task
    controller's command by its ``output`` (:func:`computed_torque`, or ĴᵀF; ``loop.gravity``:
    what gravity is compensated with; a redundant robot's null space held at q0). The filter is
    the first-order y_k = a F̂_k + (1 − a) y_k−1 on the delayed, noisy force (a = 1: none);
    its past output starts at the force at rest. ``loop.engine``: "native" (the robot's own
    plant) or "mujoco" (:mod:`.mujoco_engine`). ``loop.contact``: "attached" (bilateral, from
    the start) or "unilateral" (it pushes only: :func:`~.environment.in_contact`); it lies
    toward ``loop.side`` (+1 / −1 along the axis) of its rest position, the end effector's at
    q0. ``loop.approach`` = (distance, speed), unilateral only: the run starts ``distance`` m
    before that surface, moving toward it at ``speed`` m/s (q̇ = J⁺ ẋ), the controller's
    coordinates still from the contact pose q0. ``loop.measurement``: the implementation
    model's measurement keys (:mod:`hiac_design.measurements`); the controller then reads q̇
    as the backward difference of its sampled q, (q_k − q_k−1)/h, or that through the
    first-order low-pass, and the task velocity as J that; the plant moves with the true q̇.
    The force sensor's anti-aliasing filter is not modelled on the robots (refused).

    ``initial``: the loop's whole state to start from (:class:`LoopState`; default: at rest
    at q0, the torque balancing gravity, the delay line and filter at the force at rest; the
    robot's period map, :mod:`.floquet`, starts every run from its own). ``plant``: a
    (hold, sensor) pair to use instead of the engine's (a robot without Coulomb friction).
    ``progress``: a label for a progress bar on stderr (tqdm), or None for none. The trace's
    ``final`` is the state after the last sample.
    """
    robot, axis, gravity, rk4_steps = loop.robot, int(loop.axis), loop.gravity, int(loop.rk4_steps)
    noise_std, k_e = float(loop.noise_std), np.asarray(stiffness, dtype=float)
    R, K, ts, d, M = k_e.size, int(samples), float(loop.ts), int(loop.d), int(loop.M)
    _check_loop(loop, runs=R, samples=K)
    after = loop.force_sampling == "after-command"
    a_f = float(loop.force_filter)
    n = robot.dof
    rng = np.random.default_rng(loop.seed)
    q_start = np.asarray(loop.q0, dtype=float)
    p0 = np.asarray(robot.position(q_start), dtype=float)
    nt = p0.size
    q, qd, tau, history, filtered = _start(loop, p0, R, initial)
    h, n_rk = ts / M, rk4_steps // M
    vel = VelocityReader(loop.measurement, h=h, q=q, qd=qd, initial=initial)
    xs, exp, fs = np.empty((R, K, nt)), np.empty((R, K, nt)), np.empty((R, K))
    taus, qs, qds = np.empty((R, K, n)), np.empty((R, K, n)), np.empty((R, K, n))
    alive = np.ones(R, dtype=bool)

    jit = R * K * M >= URDF_JIT_WORK
    env = np.vstack([np.full(R, float(loop.Hm)), np.full(R, float(loop.Cm)), k_e,
                     np.full(R, p0[axis]), np.full(R, float(loop.contact == "unilateral")),
                     np.full(R, float(loop.side))])
    # (hold, sensor): F_e along the axis with the state (q, q̇) and the torque τ held
    hold, sensor = plant or _engine_plant(loop, env, runs=R, steps=n_rk, h=h / n_rk,
                                          work=R * K * M)

    with np.errstate(all="ignore"):
        for k in _progress(range(K), progress):
            qs[:, k], qds[:, k] = q, qd
            Fe = sensor(q, qd, tau, env)  # before-command: at t_k⁻, the torque of the last interval
            if history is None:  # samples before k = 0: the force at rest, no command yet
                history, filtered = _at_rest(Fe, d=d, nt=nt, axis=axis)
            F_meas = history[:, d - 1] if d else Fe
            # seeded noise, one draw per run, axis by axis
            F_hat = np.column_stack([noise_std * rng.standard_normal((R,)) for _ in range(nt)])
            F_hat[:, axis] += F_meas
            if a_f < 1.0:  # the controller's force filter, every axis
                F_hat = filtered = a_f * F_hat + (1.0 - a_f) * filtered
            exp[:, k] = controller.expected(k)
            Jn_noise = noise_std * rng.standard_normal((R, nt, n))
            for s in range(M):
                qm = vel.read(q, qd)  # the joint velocity the controller reads
                pos, J, jdq, Hh, nle = _terms(robot, q, qm, gravity, jit)
                pos = pos - p0
                xdot = np.einsum("rij,rj->ri", J, qm)
                if s == 0:
                    xs[:, k] = pos
                u = controller.command(k, s, pos, xdot, F_hat)
                tau = _command_torque(controller, Hh, nle, q, qm, J + Jn_noise, jdq, u, F_hat,
                                      q_start)
                if s == 0:
                    taus[:, k] = tau
                    if after:  # at t_k with the torque just commanded
                        Fe = sensor(q, qd, tau, env)
                q, qd = hold(q, qd, tau, env)  # n_rk RK4 steps, torque held
            fs[:, k] = Fe
            if d:
                history = np.column_stack([Fe, history[:, :-1]])
            alive &= ~(~np.all(np.isfinite(q), axis=1)  # diverged: frozen from here
                       | (np.abs(xs[:, k] - exp[:, k]).max(axis=1) > BOUND))
            if not alive.any():
                xs[:, k + 1:], exp[:, k + 1:] = np.nan, np.nan
                break
            q, qd = np.where(alive[:, None], q, qs[:, k]), np.where(alive[:, None], qd, 0.0)
            vel.rest(alive, q)
    final = (LoopState(q, qd, tau, history, filtered, vel.q_prev, vel.filtered)
             if history is not None else None)
    return RobotTrace(np.arange(K) * ts, xs, exp, fs, taus, qs, qds, alive, final)


# the old name, kept for a release
__getattr__ = renamed(__name__, {"ArmTrace": "RobotTrace"}, globals(),
                      why=" (it serves every robot)")
