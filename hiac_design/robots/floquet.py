"""The robot's own period map: its stability decided exactly, by the robot's monodromy matrix.

The robot in the loop (:mod:`.loop`) — its rigid-body dynamics, the computed torque with the
estimated model, the attached environment, the controller's desired trajectory, the delay
line of force samples, the force filter and the held torque — is a smooth, periodically
switched, sampled system. At its operating point (a zero reference, noise off) one switching
period δ = N t_s, from the start of the impedance phase, is a smooth map Π of the loop's whole
state X (:class:`StateLayout`):

    X = [q, q̇, τ_held, F_(k−1) … F_(k−d), y_filter, x_d, ẋ_d]

(x_d, ẋ_d: the task controller's state — HIAC's desired trajectory, the admittance rule's
offset; a controller without one, the Cartesian impedance, maps them to 0).

With the estimated model's gravity error the robot does not rest at q0: the error tends to an
offset, and the loop to a periodic orbit whose state at the phase start is the fixed point
X* = Π(X*) (found by Newton's method; with exact gravity it is the rest state at q0). The
Jacobian ∂Π/∂X at X* is the robot's monodromy matrix; its spectral radius ρ_robot decides
local exponential stability of that orbit exactly, as ρ of the period map (53) does for the
linear model. Two routes compute it:

- **central differences on the batched runner**: every perturbed state X* ± ε e_j is one run of
  one batch of :func:`~.loop.run_robot` (the same loop the time runs use), for the native
  plants and MuJoCo alike (MuJoCo's own slide is placed where the attached environment is);
- **algorithmic differentiation** for the two-link arm running HIAC: one sample of the loop
  written in casadi from the arm's equations, its Jacobian along the orbit, and the monodromy
  matrix as the product of the N per-sample Jacobians (a periodic sampled-data system is a
  product of per-sample maps).

What the linearisation leaves to the time run: Coulomb friction (τ_c sign q̇ is not smooth at
q̇ = 0; the period map is the robot's without it, and says so), a unilateral contact (it is
linearised as attached: in contact and pressing), joint limits and amplitude.

References
----------
.. [1] G. Floquet, "Sur les équations différentielles linéaires à coefficients périodiques",
   Ann. ENS 12, 1883 (the monodromy matrix of a periodic system).
.. [2] A. Cervin, B. Lincoln, "JitterTime", Lund University, 2019: a periodic sampled-data
   system as a product of per-sample maps.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np

from ..controllers import TaskSpec, controller_of
from ..engines import placed_plant_of
from ..exceptions import NotApplicableError, ParameterError
from ..stage2.switched import DEFAULT_TOL, Verdict, classify
from .environment import env_rows
from .loop import LoopState, run_robot
from .measure import robot_measurement
from .period_map import StateLayout, fixed_point

__all__ = ["CONVERGED", "FD_TOL", "RobotFloquet", "RobotLoop", "RunOptions", "robot_floquet"]

# the verdict's marginal band for the finite-difference route: the accuracy of its ρ (the two
# routes agree to ~1e-9 on the arm; the band is a thousand times that)
FD_TOL = 1e-6
CONVERGED = 1e-6  # Newton's scaled residual below which the orbit is found (MuJoCo's
#                   map is smooth to ~1e-7 only: its soft constraints)
# central-difference steps, relative to each coordinate's size (at least its unit): the
# extrapolated Jacobian's (:meth:`RobotLoop.jacobian_fd`) and Newton's iterations'
FD_STEP = 1e-3
NEWTON_STEP = 1e-6


def _zero_reference(loop, *, Ni, target, xd, xd_dot):
    """The loop's task controller at the operating point: x0 ≡ 0, its state (the loop's x_d,
    ẋ_d slots) given per run, the phase of each run from its N_i."""
    R, nt = xd.shape
    spec = TaskSpec(runs=R, N=loop.N, Ni=np.asarray(Ni), target=target, Lp=loop.Lp,
                    Lv=loop.Lv, x0=lambda k, s: np.zeros((1, nt)), Eref=np.ones((R, 1, 1)),
                    ref0=np.zeros((R, 1)), h=loop.ts / loop.M, nt=nt, axis=loop.axis,
                    axis_model=loop.axis_model, other_axes=loop.setup.other_axes)
    ctrl = controller_of(loop.controller).task_controller(spec)
    ctrl.p, ctrl.pv = np.array(xd, dtype=float), np.array(xd_dot, dtype=float)
    return ctrl


def _without_coulomb(robot):
    """The robot with τ_c = 0 (the period map is smooth only without it)."""
    if float(getattr(robot, "joint_coulomb_friction", 0.0)) == 0.0:
        return robot
    return dataclasses.replace(robot, joint_coulomb_friction=0.0)


def _read(holder: str, name: str, kind):
    """A property of the loop read where it is kept: ``kind(self.<holder>.<name>)``."""
    return property(lambda self: kind(getattr(getattr(self, holder), name)),
                    doc=f"``{holder}.{name}``")


@dataclass(frozen=True)
class RunOptions:
    """How a loop runs its setup: the period map's (smooth) unless told otherwise.

    Attributes
    ----------
    engine : the plant (None: the setup's, :attr:`~.setup.RobotSetup.plant`).
    coulomb : keep the robot's Coulomb friction (a time run); else it is left out (the
        period map is smooth only without it).
    noise : the setup's force and Jacobian noise (a time run); else none.
    seed : the noise's seed (None: the setup's).
    side : the side of the environment's rest position it lies on (+1 / −1 along the axis).
    attached : the loop linearised in contact (the period map's): an attached contact, no
        approach, the + side, no noise, whatever the setup's.
    """

    engine: str | None = None
    coulomb: bool = False
    noise: bool = False
    seed: int | None = None
    side: float = 1.0
    attached: bool = False


@dataclass(frozen=True, eq=False)
class RobotLoop:
    """The robot's loop at its operating point, as a map of its whole state (module notes).

    It holds, by reference, the :class:`~.setup.RobotSetup` it runs, the per-axis
    implementation model whose settings the loop runs (t_s, δ, d, gains, the conventions)
    and its :class:`RunOptions`; every quantity the loop reads is a property of those three,
    read where it is kept. Build it with :meth:`of`; the target of each run is given where
    it is mapped (one per run).
    """

    setup: object        # RobotSetup
    axis_model: object   # AxisModel
    options: RunOptions = field(default_factory=RunOptions)

    @classmethod
    def of(cls, setup, axis_model, *, engine: str | None = None, coulomb: bool = False,
           noise: bool = False, seed: int | None = None, side: float = 1.0) -> RobotLoop:
        """The loop of ``setup`` (a RobotSetup) with the settings of ``axis_model``: the
        period map's (smooth: without Coulomb friction, noise off) unless ``coulomb`` keeps
        the robot's friction and ``noise`` the setup's noise, as a time run has them
        (``seed``: the setup's by default; ``side``: where the environment lies)."""
        return cls(setup, axis_model, RunOptions(engine, coulomb, noise, seed, float(side)))

    def attached(self) -> RobotLoop:
        """This loop linearised in contact (:attr:`RunOptions.attached`)."""
        return dataclasses.replace(self, options=dataclasses.replace(self.options,
                                                                     attached=True))

    # --- the robot, from the setup ---------------------------------------------------------

    @functools.cached_property
    def robot(self):
        """The setup's robot, without Coulomb friction unless the options keep it."""
        robot = self.setup.robot
        return robot if self.options.coulomb else _without_coulomb(robot)

    @property
    def coulomb_left_out(self) -> float:
        """The τ_c the linearisation leaves to the time run."""
        return 0.0 if self.options.coulomb else float(
            getattr(self.setup.robot, "joint_coulomb_friction", 0.0))

    q0 = _read("setup", "q0", lambda q: np.asarray(q, dtype=float))
    axis = _read("setup", "axis", int)
    gravity = _read("setup", "gravity", str)

    @property
    def engine(self) -> str:
        return self.options.engine or self.setup.plant

    @property
    def contact(self) -> str:
        return "attached" if self.options.attached else self.setup.contact

    @property
    def approach(self) -> tuple[float, float] | None:
        return None if self.options.attached else self.setup.approach

    @property
    def side(self) -> float:
        return 1.0 if self.options.attached else float(self.options.side)

    @property
    def noise_std(self) -> float:
        on = self.options.noise and not self.options.attached
        return float(self.setup.noise_std) if on else 0.0

    @property
    def seed(self) -> int:
        return int(self.setup.seed if self.options.seed is None else self.options.seed)

    @property
    def rk4_steps(self) -> int:
        """The plant's RK4 steps per t_s."""
        return self.setup.plant_steps(self.M)

    # --- the loop's settings, from the axis model ------------------------------------------

    ts = _read("axis_model", "ts", float)
    N = _read("axis_model", "N", int)
    d = _read("axis_model", "d", int)
    M = _read("axis_model", "substeps", int)
    force_sampling = _read("axis_model", "force_sampling", str)
    force_filter = _read("axis_model", "force_filter", float)
    Lp = _read("axis_model", "Lp", float)
    Lv = _read("axis_model", "Lv", float)
    Hm = _read("axis_model", "Hm", float)
    Cm = _read("axis_model", "Cm", float)
    controller = _read("axis_model", "controller", str)  # its kind (hiac_design.controllers)

    @property
    def measurement(self) -> dict | None:
        """The axis model's measurement keys (velocity only)."""
        return robot_measurement(self.axis_model)

    @property
    def velocity_states(self) -> int:
        kind = (self.measurement or {}).get("velocity_measurement", "sample")
        return {"sample": 0, "backward-difference": 1, "filtered-difference": 2}[kind]

    @property
    def layout(self) -> StateLayout:
        return StateLayout(self.robot.dof, len(self.robot.task_axes), self.d,
                           self.force_filter < 1.0, self.velocity_states)

    # --- the map ---------------------------------------------------------------------------

    def rest(self, runs: int) -> np.ndarray:
        """X at rest at q0 (the torque balancing gravity, the delay line and the filter at
        the force at rest, x_d = ẋ_d = 0): where a run starts."""
        n, nt = self.robot.dof, len(self.robot.task_axes)
        q = np.tile(self.q0, (runs, 1))
        tau = np.asarray(self.robot.gravity(q, estimated=False), dtype=float).reshape(runs, n)
        F0 = np.zeros(runs)  # attached at rest at q0: the spring is at its rest length
        state = LoopState(q, np.zeros((runs, n)), tau, np.tile(F0[:, None], (1, max(self.d, 1))),
                          np.zeros((runs, nt)), q.copy() if self.velocity_states else None,
                          np.zeros((runs, n)) if self.velocity_states == 2 else None)
        return self.layout.pack(state, np.zeros((runs, nt)), np.zeros((runs, nt)))

    def run(self, X: np.ndarray, *, Ni, stiffness, targets, samples: int):
        """Every row of X run for ``samples`` samples from the start of the impedance phase
        by :func:`~.loop.run_robot` (zero reference, noise off). ``Ni``: the impedance samples
        of each run; ``targets`` = (H_d, C_d, K_d, K'_d), one per run. Returns (the trace,
        X after the last sample, NaN where a run diverged)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        R = X.shape[0]
        lay = self.layout
        state, xd, xdd = lay.unpack(X)
        tg = tuple(np.broadcast_to(np.asarray(v, dtype=float), (R,)).copy() for v in targets)
        ctrl = _zero_reference(self, Ni=np.broadcast_to(np.asarray(Ni), (R,)), target=tg,
                               xd=xd, xd_dot=xdd)
        k_e = np.broadcast_to(np.asarray(stiffness, dtype=float), (R,))
        plant = self._placed_plant(k_e, state)
        # the map is the attached loop's (a unilateral contact linearised in contact)
        tr = run_robot(self.attached(), ctrl, stiffness=k_e, samples=int(samples),
                       initial=state, plant=plant)
        out = np.full_like(X, np.nan)
        if tr.final is not None:
            out = lay.pack(tr.final, ctrl.p, ctrl.pv)
        out[~tr.alive] = np.nan
        return tr, out

    def period(self, X: np.ndarray, *, Ni, stiffness, targets) -> np.ndarray:
        """Π(X): every row of X advanced over one period (:meth:`run` of N samples)."""
        return self.run(X, Ni=Ni, stiffness=stiffness, targets=targets, samples=self.N)[1]

    def _placed_plant(self, k_e, state):
        """The engine's plant placed at ``state`` where it has a body of its own for the
        environment (:func:`hiac_design.engines.placed_plant_of`), else None (the loop
        builds the engine's plant itself)."""
        placed = placed_plant_of(self.engine)
        if placed is None:
            return None
        p0 = np.asarray(self.robot.position(self.q0), dtype=float)
        env = env_rows(np.vstack([np.full(k_e.size, self.Hm), np.full(k_e.size, self.Cm), k_e,
                                  np.full(k_e.size, p0[self.axis])]))
        n_rk = self.rk4_steps // self.M
        return placed(self.robot, steps=n_rk, h=self.ts / self.M / n_rk, axis=self.axis,
                      env=env, q0=self.q0, state=state)

    def jacobian_fd(self, X: np.ndarray, *, Ni, stiffness, targets,
                    extrapolate: bool = True) -> np.ndarray:
        """∂Π/∂X at each row of X by central differences, every perturbed state of every row
        one run of one batch of the runner. Returns (rows, D, D).

        ``extrapolate``: Richardson's extrapolation of three central differences of steps
        h, h/2, h/4 (h = FD_STEP = 1e-3 of each coordinate's size, at least its unit), exact to
        O(h⁶): the dominant multipliers of the loop are ill-conditioned (the inner loop makes
        the monodromy matrix far from normal: κ(λ) ~ 1e5 on the arm), so ρ needs the matrix to
        ~1e-10, below the O(h²) error of one central difference at any step that round-off
        allows. Otherwise one central difference of NEWTON_STEP (Newton's iterations).
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        R, D = X.shape
        size = np.maximum(1.0, np.abs(X))
        steps = [FD_STEP * size / f for f in (1, 2, 4)] if extrapolate else [NEWTON_STEP * size]
        E = np.eye(D)
        # per row: for each step, its D plus-states then its D minus-states
        batch = np.concatenate([X[:, None, :] + sgn * h[:, None, :] * E[None]
                                for h in steps for sgn in (1.0, -1.0)], axis=1)
        L = len(steps)
        rep = [np.repeat(np.broadcast_to(np.asarray(v, dtype=float), (R,)), 2 * L * D)
               for v in (Ni, stiffness, *targets)]
        out = self.period(batch.reshape(R * 2 * L * D, D), Ni=rep[0], stiffness=rep[1],
                          targets=tuple(rep[2:])).reshape(R, L, 2, D, D)
        # column j of each level: (Π(X + h_j e_j) − Π(X − h_j e_j)) / (2 h_j)
        Js = [np.swapaxes((out[:, i, 0] - out[:, i, 1]) / (2 * h[:, :, None]), 1, 2)
              for i, h in enumerate(steps)]
        return (64 * Js[2] - 20 * Js[1] + Js[0]) / 45 if extrapolate else Js[0]

    def fixed_point(self, *, Ni, stiffness, targets, X0=None):
        """X* = Π(X*) of every run by Newton's method (:func:`.period_map.fixed_point`, each
        Jacobian one plain central difference), then the extrapolated ∂Π/∂X at X*. Returns
        (X*, ∂Π/∂X at X*, residual)."""
        R = np.broadcast(np.asarray(Ni), np.asarray(stiffness)).size
        X0 = self.rest(R) if X0 is None else np.array(X0, dtype=float)
        cell = [np.broadcast_to(np.asarray(v, dtype=float), (R,)) for v in
                (Ni, stiffness, *targets)]

        def of(rows):
            return {"Ni": cell[0][rows], "stiffness": cell[1][rows],
                    "targets": tuple(c[rows] for c in cell[2:])}

        X, res = fixed_point(lambda X, rows: self.period(X, **of(rows)),
                             lambda X, rows: self.jacobian_fd(X, extrapolate=False, **of(rows)),
                             X0)
        return X, self.jacobian_fd(X, **of(np.arange(R))), res


@dataclass(frozen=True, eq=False)
class RobotFloquet:
    """ρ_robot of every cell (runs: one per (environment, α) pair), with its verdict.

    Attributes
    ----------
    stiffness, alpha : the cells.
    spectral_radius : ρ_robot, the largest |multiplier| of the monodromy matrix.
    multipliers : the three largest multipliers of each cell (by modulus).
    margin : 1 − ρ_robot.
    verdict : stable / marginal / unstable codes (Verdict) with ``tolerance``.
    tolerance : the marginal band (√eps for AD, FD_TOL for central differences).
    route : "ad" or "fd" (and the engine).
    residual : the fixed point's residual ‖Π(X*) − X*‖ (scaled), per cell.
    split : per cell, the dominant eigenvector's share along the task axis, the other task
        axes (of its task-space motion) and in the null space (of its joint motion).
    offset : per cell, the orbit's task-axis offset from q0 at the phase start (m).
    left_out : what the linearisation does not see (Coulomb friction, contact).
    state : per cell, the orbit's state X* at the phase start (the fixed point).
    """

    stiffness: np.ndarray
    alpha: np.ndarray
    spectral_radius: np.ndarray
    multipliers: np.ndarray
    tolerance: float
    route: str
    residual: np.ndarray
    split: tuple = ()
    offset: np.ndarray = field(default_factory=lambda: np.zeros(0))
    left_out: tuple = ()
    state: np.ndarray | None = None

    @property
    def margin(self) -> np.ndarray:
        return 1.0 - self.spectral_radius

    @property
    def decided(self) -> np.ndarray:
        """Cells whose orbit was found (Newton's residual below CONVERGED) and whose ρ_robot
        is therefore the monodromy matrix's: elsewhere there is no verdict."""
        return np.isfinite(self.spectral_radius) & (self.residual < CONVERGED)

    @property
    def verdict(self) -> np.ndarray:
        """Verdict codes; an undecided cell is marginal (never stable): see :attr:`decided`."""
        v = np.atleast_1d(classify(self.spectral_radius, tol=self.tolerance))
        return np.where(self.decided, v, Verdict.MARGINAL).astype(np.int8)

    def verdict_names(self) -> list[str]:
        names = {int(v): v.name.lower() for v in Verdict}
        return [names[int(v)] if ok else "undecided"
                for v, ok in zip(self.verdict, self.decided, strict=True)]

    def reasons(self) -> list[str]:
        """Per cell: why there is no verdict ("" where there is one)."""
        return ["" if ok else f"the orbit was not found: Newton's method stopped at a "
                f"residual of {r:.3g} (from the rest state; a multiplier near 1 and the "
                "computed torque's curvature put the orbit beyond its reach)"
                for ok, r in zip(self.decided, self.residual, strict=True)]

    @property
    def stable(self) -> np.ndarray:
        return self.verdict == Verdict.STABLE

    def to_dict(self) -> dict:
        return {"environment_stiffness": self.stiffness, "alpha": self.alpha,
                "spectral_radius_robot": np.where(self.decided, self.spectral_radius, np.nan),
                "margin": np.where(self.decided, self.margin, np.nan),
                "verdict": self.verdict_names(), "decided": self.decided,
                "reason": self.reasons(),
                "multipliers": [[{"re": float(z.real), "im": float(z.imag)} for z in row]
                                for row in self.multipliers],
                "tolerance": self.tolerance, "route": self.route,
                "fixed_point_residual": self.residual, "split": list(self.split),
                "offset": self.offset, "left_out": list(self.left_out)}


def _split(loop: RobotLoop, v: np.ndarray, q: np.ndarray) -> dict:
    """The dominant eigenvector's q part: its task-space motion J δq along the axis and the
    other axes (shares of ‖J δq‖²), and the share of ‖δq‖² in J's null space."""
    s = loop.layout.slices()
    dq = v[s["q"]]  # complex for a complex pair: the shares are of |·|²
    J = np.asarray(loop.robot.jacobian(q[None, :]), dtype=float)[0]
    dx = J @ dq
    tot = float(np.sum(np.abs(dx) ** 2)) or 1.0
    ax = float(np.abs(dx[loop.axis]) ** 2) / tot
    Jp = np.linalg.pinv(J)
    null = dq - Jp @ (J @ dq)
    nq = float(np.sum(np.abs(dq) ** 2)) or 1.0
    return {"task_axis": ax, "other_task_axes": 1.0 - ax,
            "null_space": float(np.sum(np.abs(null) ** 2)) / nq}


def robot_floquet(loop: RobotLoop, *, stiffness, alphas, targets, route: str = "fd",
                  jit: str | None = None) -> RobotFloquet:
    """ρ_robot of every (environment, α) cell (see the module notes).

    Parameters
    ----------
    loop : the robot's loop (:meth:`RobotLoop.of`).
    stiffness, alphas : one environment stiffness and one duty cycle per cell (broadcast).
    targets : (H_d, C_d, K_d, K'_d), numbers or one per cell.
    route : "fd" (central differences on the batched runner, any engine) or "ad"
        (algorithmic differentiation, the two-link arm's native plant).
    jit : the AD route's compilation ("" none, "-O0", "-O1"; None: by the batch's size).

    Returns
    -------
    RobotFloquet
        ρ_robot, the multipliers and the verdict of every cell.
    """
    from ..stage2.implementation import snap_alpha

    kind = controller_of(loop.controller)
    if not kind.robot_period_map:  # its state is not within the loop's x_d, ẋ_d slots
        raise NotApplicableError(f"the robot's period map does not run the {loop.controller} "
                                 "controller (simulate --robot runs it)",
                                 parameter="controller")
    if route == "ad" and not kind.robot_period_map_ad:
        raise NotApplicableError(f"the AD route writes the HIAC law; the {loop.controller} "
                                 'controller takes route = "fd"', parameter="route")
    k, a = np.broadcast_arrays(np.asarray(stiffness, dtype=float),
                               np.asarray(alphas, dtype=float))
    k, a = k.ravel().copy(), a.ravel().copy()
    R = k.size
    tg = tuple(np.broadcast_to(np.asarray(v, dtype=float), (R,)).copy() for v in targets)
    alpha, Ni = (np.array(v) for v in zip(*(snap_alpha(float(v), loop.N) for v in a),
                                            strict=True))
    if route == "ad":
        from .floquet_ad import ArmSampleMap

        X, J, res = ArmSampleMap(loop, cells=R, jit=jit).fixed_point(Ni=Ni, stiffness=k,
                                                                     targets=tg)
        tol = DEFAULT_TOL
    elif route == "fd":
        X, J, res = loop.fixed_point(Ni=Ni, stiffness=k, targets=tg)
        tol = FD_TOL
    else:
        raise ParameterError(f"must be fd or ad, got {route!r}", parameter="route")
    rho, mult, split = np.empty(R), [], []
    s = loop.layout.slices()
    p0 = np.asarray(loop.robot.position(loop.q0), dtype=float)
    offset = np.empty(R)
    for i in range(R):
        if not (np.all(np.isfinite(J[i])) and np.isfinite(res[i])):
            rho[i] = np.nan
            mult.append(np.full(3, np.nan + 0j))
            split.append({})
            offset[i] = np.nan
            continue
        lam, V = np.linalg.eig(J[i])
        order = np.argsort(-np.abs(lam))
        rho[i] = float(np.abs(lam[order[0]]))
        mult.append(lam[order[:3]])
        q = X[i, s["q"]]
        split.append(_split(loop, V[:, order[0]], q))
        offset[i] = float(np.asarray(loop.robot.position(q[None, :]))[0, loop.axis]
                          - p0[loop.axis])
    left = []
    if loop.coulomb_left_out:
        left.append(f"Coulomb friction τ_c = {loop.coulomb_left_out:g} N·m (not smooth at "
                    "q̇ = 0: the period map is the robot's without it; the time run keeps it)")
    if loop.contact == "unilateral":
        left.append("the unilateral contact (linearised as attached: in contact, pressing)")
    return RobotFloquet(k, alpha, rho, np.array(mult), tol,
                        f"{route} ({loop.engine})" if route == "fd" else "ad (casadi)",
                        res, tuple(split), offset, tuple(left), X)
