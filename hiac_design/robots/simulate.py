"""Stage 2 of HIAC on a robot, in the time domain (`simulate_robot`).

Switching impedance and admittance control at a duty cycle — or the controller the axis model
names: ros2_controllers' admittance rule, Franka's Cartesian impedance — with the robot, its
friction and the environment in the loop.

The arm, the sensor and the computed torque are :mod:`.loop`'s. The task controller is the
kind's (:meth:`hiac_design.controllers.Controller.task_controller`). HIAC's applies the laws of
the implementation model per task axis (docs/models.md, section 2): impedance in the first N_i
samples of each period, admittance after (the phase changes on the t_s grid), the same target
on X and Y, x0 = [V_r z, 0] sampled at the controller's times, and the desired trajectory
integrated by semi-implicit Euler every h = t_s/M.

J2 is (60) on X against the ideal trajectory x_ref of (38) with G_m = k_e. A run that diverged
(see :mod:`.loop`) or whose tracking error grows over the last 0.5 s (ten times the 0.5 s
before; a horizon of at least 1 s) is reported unstable, with no cost (NaN), never as a huge
J2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .._deprecation import first_release_call, renamed
from .._linalg import exosystem_samples
from .._validate import samples_per
from ..compute import chunk_size, current_executor, executing, old_executor_keywords, submit
from ..controllers import TaskSpec, controller_of
from ..exceptions import ParameterError
from .loop import run_robot
from .start import (
    check_run_work,
    default_rk4_steps,  # noqa: F401 (the old default_substeps' target)
)

__all__ = ["RobotRuns", "Runs", "simulate_robot"]

WINDOW = 0.5  # s: the window of the growing-oscillation test
GROWTH = 10.0  # an envelope this much larger than the window before it is growing


def window_growth(rho, period: float):
    """ρ^(WINDOW/δ): how much a mode of ρ per period grows over the run test's window (inf
    where that leaves the floating-point range)."""
    with np.errstate(over="ignore"):
        return np.power(np.asarray(rho, dtype=float), WINDOW / period)


def run_can_see(rho, period: float):
    """Whether the run's growth test can see a mode of ρ per period: it decays, or grows at
    least GROWTH over WINDOW."""
    rho = np.asarray(rho, dtype=float)
    return (rho < 1) | (window_growth(rho, period) >= GROWTH)



@dataclass(frozen=True, eq=False)
class RobotRuns:
    """Trajectories of many runs: ``J2`` (NaN where unstable), ``stable`` and the samples."""

    stiffness: np.ndarray
    alpha: np.ndarray
    J2: np.ndarray
    stable: np.ndarray
    t: np.ndarray
    x: np.ndarray          # (runs, K, 2) task position from the start point
    x_ref: np.ndarray      # (runs, K) ideal X trajectory of (38)
    force: np.ndarray      # (runs, K) F_e,X at the samples
    torque: np.ndarray     # (runs, K, 2) torque held over each interval
    q: np.ndarray          # (runs, K, 2)
    qd: np.ndarray         # (runs, K, 2)
    details: dict = field(default_factory=dict)
    axis: int = 0                     # the task axis the environment acts along
    task_axes: tuple = ("X", "Y")
    contact: tuple = ()               # per run: reports.contact_report
    limits: tuple = ()                # per run: reports.limits_report

    @property
    def usable(self) -> np.ndarray:
        """Per run: stable and within the robot's limits."""
        within = np.array([not lim["exceeded"] for lim in self.limits], dtype=bool) \
            if self.limits else np.ones(len(self.J2), dtype=bool)
        return self.stable & within

    def to_dataset(self):
        """The runs as a labelled :class:`xarray.Dataset` (netCDF- and CSV-ready)."""
        import xarray as xr

        return xr.Dataset(
            {"x": (("run", "t", "task"), self.x), "x_ref": (("run", "t"), self.x_ref),
             "force": (("run", "t"), self.force), "torque": (("run", "t", "joint"), self.torque),
             "J2": ("run", self.J2), "stable": ("run", self.stable)},
            coords={"run": np.arange(len(self.J2)), "t": self.t, "task": list(self.task_axes),
                    "joint": np.arange(1, self.q.shape[2] + 1),
                    "environment_stiffness": ("run", self.stiffness),
                    "alpha": ("run", self.alpha)},
            attrs={k: str(v) for k, v in self.details.items()})

    def plot(self, *, ax=None):
        """X − x_ref over time for every run (unstable runs dashed)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
        for i in range(len(self.J2)):
            e = self.x[i, :, self.axis] - self.x_ref[i]
            ax.plot(self.t, e, ls="-" if self.stable[i] else "--",
                    label=f"k_e = {self.stiffness[i]:g}, α = {self.alpha[i]:g}"
                          + ("" if self.stable[i] else " (unstable)"))
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{self.task_axes[self.axis]} − x_ref [m]")
        ax.legend(fontsize=7)
        return ax


def contact_side(x0) -> float:
    """The side of its rest position a unilateral environment lies on: the side the
    reference x0(t) (samples over the horizon) presses furthest toward (+1 when it is 0)."""
    x0 = np.asarray(x0, dtype=float).ravel()
    return -1.0 if x0.size and x0[int(np.argmax(np.abs(x0)))] < 0 else 1.0


@dataclass(frozen=True, eq=False)
class Runs:
    """The runs of one batch on a robot: one environment stiffness k_e and one duty cycle α
    per run (broadcast together) over ``horizon`` seconds.

    Parameters
    ----------
    stiffness, alphas : array_like
        k_e and α of each run (broadcast together).
    horizon : the runs' length (s), a multiple of t_s and at least 1 s (the growth test).
    targets : (H_d, C_d, K_d, K'_d), numbers or one value per run (None: the axis model's).
    noise : whether the setup's force and Jacobian noise is on (else none).
    seed : the noise's seed (None: the setup's).
    """

    stiffness: object
    alphas: object
    horizon: float
    targets: tuple | None = None
    noise: bool = False
    seed: int | None = None

    def cells(self) -> tuple[np.ndarray, np.ndarray]:
        """(k_e, α) of every run, broadcast and flat."""
        k, a = np.broadcast_arrays(np.asarray(self.stiffness, dtype=float),
                                   np.asarray(self.alphas, dtype=float))
        return k.ravel(), a.ravel()

    def part(self, rows: slice, *, seed: int) -> Runs:
        """The runs ``rows`` (a chunk), their targets cut alike, seeded ``seed``."""
        k, a = self.cells()
        tg = None if self.targets is None else tuple(
            np.broadcast_to(np.asarray(v, dtype=float), k.shape)[rows] for v in self.targets)
        return Runs(k[rows], a[rows], self.horizon, tg, self.noise, seed)


@old_executor_keywords
@first_release_call
def simulate_robot(setup, axis_model, runs: Runs, *, progress: str | None = None) -> RobotRuns:
    """Stage 2 on a robot for every (stiffness, α) pair of ``runs`` (see the module notes).

    Parameters
    ----------
    setup : RobotSetup
        The robot, its start configuration q0, the task axis the environment acts along,
        gravity, the engine, the contact and approach, the noise and the plant's RK4 steps
        (:class:`~.setup.RobotSetup`; ``RobotSetup.of(robot)`` for a robot object).
    axis_model : AxisModel
        What the controller runs with (docs/models.md, section 2): t_s, δ = N t_s, d, the
        inner loop L_p, L_v, the target (27), the environment's H_m and C_m, the reference
        (U_r, V_r, z0), the conventions, the force filter and the measurements. Its m, m̂ and
        b are the linear model's: on a robot the robot's own dynamics stand in their place.
    runs : Runs
        The runs: k_e and α each, the horizon, targets per run, noise and seed.
    progress : a label for a progress bar on stderr, or None.

    Inside a :func:`hiac_design.compute.executing` block (a process pool, or a Dask cluster's
    ``client.get_executor()``; ``--scheduler`` opens one) the runs are split into chunks of
    its ``chunk_size`` (default: two or more chunks per worker, at most 64 runs each)
    simulated in parallel, each chunk batched; the result is the same as one batch (the
    noise is drawn per chunk, seeded ``seed + j`` for chunk j: several runs with noise differ
    from the unchunked ones, and with the default chunks from one worker count to another,
    but stay seeded — give ``chunk_size`` to repeat them). Called with the first release's
    keywords, it is a TypeError that says where each went; with ``executor=`` /
    ``chunk_size=`` (0.1's), a DeprecationWarning, and it runs as in that block.

    Returns
    -------
    RobotRuns
        J2 (NaN where unstable), the verdicts and the samples of every run.
    """
    from ..stage2.implementation import reference_generator, snap_alpha
    from .floquet import RobotLoop

    a_m = axis_model
    seed = int(setup.seed if runs.seed is None else runs.seed)
    if (executor := current_executor()) is not None:
        return _chunked(executor, setup, a_m, runs, seed)

    k, a = runs.cells()
    R = k.size
    ts, horizon = float(a_m.ts), float(runs.horizon)
    N = int(a_m.N)
    K = samples_per(horizon, ts, name="horizon")
    if horizon < 2 * WINDOW - 1e-12:
        raise ParameterError(f"= {horizon:g} s is too short to tell a growing oscillation from "
                             f"a transient (the test compares the last {WINDOW:g} s with the "
                             f"{WINDOW:g} s before); give at least {2 * WINDOW:g} s",
                             parameter="horizon")
    M = int(a_m.substeps)
    rk4_steps = setup.plant_steps(M)
    # refused before the reference is sampled
    check_run_work(runs=R, samples=K, rk4_steps=rk4_steps, joints=setup.robot.dof,
                   task=len(getattr(setup.robot, "task_axes", "xyz")))
    # the target of each run (one for all, or one per run)
    target = runs.targets if runs.targets is not None else (a_m.Hd, a_m.Cd, a_m.Kd,
                                                             a_m.Kd_ref)
    Hd, Cd, Kd, Kdr = (np.broadcast_to(np.asarray(v, dtype=float), (R,)).copy()
                       for v in target)
    Ni = np.array([snap_alpha(v, N)[1] for v in a])
    alpha = np.array([snap_alpha(v, N)[0] for v in a])
    Ur, Vr, z0 = (np.asarray(v, dtype=float) for v in (a_m.Ur, a_m.Vr, a_m.z0))
    # ideal trajectory (38) on the axis with G_m = k_e, exact per sample, and the exosystem
    A = reference_generator(Hd=Hd, Cd=Cd, Kd=Kd, Kd_ref=Kdr, Gm=k, Cm=a_m.Cm, Hm=a_m.Hm,
                            Ur=Ur, Vr=Vr)
    Eref = sla.expm(A * ts)  # one batched call for every run
    ref0 = np.tile(np.concatenate([[0.0, 0.0], z0]), (R, 1))
    h = ts / M
    Ez = [sla.expm(Ur * (s * h)) for s in range(M)]
    Z = exosystem_samples(Ur, z0, ts, K)  # z(t_k), exact samples of the exosystem

    loop = RobotLoop.of(setup, a_m, coulomb=True, noise=runs.noise, seed=seed,
                        side=contact_side(Z @ Vr))
    nt, axis = len(setup.robot.task_axes), int(setup.axis)
    x0, x0_rate = _reference_on_axis(Vr, Ur, Ez, Z, np.eye(nt)[axis])
    ctrl = controller_of(a_m.controller).task_controller(TaskSpec(
        runs=R, N=N, Ni=Ni, target=(Hd, Cd, Kd, Kdr), Lp=a_m.Lp, Lv=a_m.Lv, x0=x0, Eref=Eref,
        ref0=ref0, h=h, nt=nt, axis=axis, x0_rate=x0_rate, axis_model=a_m,
        other_axes=setup.other_axes))
    tr = run_robot(loop, ctrl, stiffness=k, samples=K, progress=progress)
    xs, xr = tr.x, tr.expected[:, :, axis]
    stable, J2 = _judged(xs[:, :, axis] - xr, tr.alive, ts)
    from .reports import contact_report, limits_report

    robot = setup.robot
    return RobotRuns(k, alpha, J2, stable, tr.t, xs, xr, tr.force, tr.torque, tr.q, tr.qd,
                     _settings(loop), axis, tuple(robot.task_axes),
                     tuple(contact_report(tr.t, tr.force[i], contact=setup.contact,
                                          reference=Z @ Vr, side=loop.side)
                           for i in range(R)),
                     tuple(limits_report(robot, tr.q[i], tr.qd[i], tr.torque[i])
                           for i in range(R)))


def _reference_on_axis(Vr, Ur, Ez, Z, e_axis):
    """(x0(k, s), x0_rate(k, s, power)): x0 = V_r z(t_k + s h) and its derivatives
    V_r U_r^p z on the environment's axis ``e_axis``, 0 on the others."""
    VU = {p: Vr @ np.linalg.matrix_power(Ur, p) for p in (1, 2)}  # V_r U_r^p, once

    def x0(kk, s):
        return (Vr @ (Ez[s] @ Z[kk])) * e_axis[None, :]

    def x0_rate(kk, s, power):
        return (VU[power] @ (Ez[s] @ Z[kk])) * e_axis[None, :]

    return x0, x0_rate


def _settings(loop) -> dict:
    """What a robot run ran with, as its result states it."""
    setup, a_m = loop.setup, loop.axis_model
    return {"sample_time": loop.ts, "period": loop.N * loop.ts,
            "force_delay_samples": int(a_m.d), "rk4_steps": loop.rk4_steps,
            "controller_substeps": loop.M, "force_sampling": a_m.force_sampling,
            "noise_std": loop.noise_std, "seed": loop.seed,
            "start": tuple(setup.start_position.tolist()),
            "gravity": setup.gravity, "force_filter": float(a_m.force_filter),
            "engine": loop.engine, "contact": setup.contact,
            "approach": None if setup.approach is None else tuple(setup.approach),
            "measurement": dict(loop.measurement or {
                "velocity_measurement": "sample", "force_measurement": "sample"})}


def _judged(err: np.ndarray, alive: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """(stable, J2) of runs from their tracking errors (runs, K): stable where the run is
    alive, finite and its last WINDOW s do not grow on the WINDOW s before; J2 NaN where
    not."""
    W = round(WINDOW / ts)  # the last 0.5 s against the 0.5 s before
    growing = np.zeros(err.shape[0], dtype=bool)
    if err.shape[1] >= 2 * W:
        with np.errstate(invalid="ignore"):  # a diverged run's windows are NaN: unstable
            last = np.max(np.abs(err[:, -W:]), axis=1)
            before = np.max(np.abs(err[:, -2 * W:-W]), axis=1)
        growing = ~(last <= GROWTH * before + 1e-9)
    stable = alive & ~growing & np.all(np.isfinite(err), axis=1)
    return stable, np.where(stable, 0.5 * ts * np.nansum(err**2, axis=1), np.nan)


def _chunk(setup, axis_model, runs: Runs) -> RobotRuns:
    """One chunk, where it is sent: in this process whatever context it was sent from."""
    with executing(None):
        return simulate_robot(setup, axis_model, runs)


def _chunked(executor, setup, axis_model, runs: Runs, seed: int) -> RobotRuns:
    """Split the runs into chunks, simulate each on ``executor``, and join them in order."""
    R = runs.cells()[0].size
    # by default every worker gets at least two chunks (of at most 64 runs)
    workers = getattr(executor, "workers", None) or getattr(executor, "_max_workers", 2)
    size = chunk_size(max(1, min(64, -(-R // (2 * workers)))))
    futures = [submit(executor, _chunk, setup, axis_model,
                      runs.part(slice(i, i + size), seed=seed + j), cells=min(size, R - i))
               for j, i in enumerate(range(0, R, size))]
    parts = [f.result() for f in futures]
    cat = {name: np.concatenate([getattr(p, name) for p in parts])
           for name in ("stiffness", "alpha", "J2", "stable", "x", "x_ref", "force", "torque",
                        "q", "qd")}
    details = dict(parts[0].details, seed=seed, chunk_size=size)
    return RobotRuns(cat["stiffness"], cat["alpha"], cat["J2"], cat["stable"], parts[0].t,
                     cat["x"], cat["x_ref"], cat["force"], cat["torque"], cat["q"], cat["qd"],
                     details, parts[0].axis, parts[0].task_axes,
                     sum((p.contact for p in parts), ()), sum((p.limits for p in parts), ()))


# the old name, kept for a release
__getattr__ = renamed(__name__, {"simulate_two_link": "simulate_robot",
                                 "default_substeps": "default_rk4_steps"}, globals(),
                      why=" (the old name did not say what it is for every robot)")
