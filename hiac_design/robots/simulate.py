"""Stage 2 of HIAC on the two-link arm, in the time domain: switching impedance and admittance
control at a duty cycle, with the robot, its friction and the environment in the loop.

The arm, the sensor and the computed torque are :mod:`.loop`'s. The task controller applies the
laws of the implementation model per task axis (docs/models.md, section 2): impedance in the
first N_i samples of each period, admittance after (the phase changes on the t_s grid), the same
target on X and Y, x0 = [V_r z, 0] sampled at the controller's times, and the desired
trajectory integrated by semi-implicit Euler every h = t_s/M.

J2 is (60) on X against the ideal trajectory x_ref of (38) with G_m = k_e. A run that diverged
(see :mod:`.loop`) or whose tracking error grows over the last 0.5 s (ten times the 0.5 s
before; a horizon of at least 1 s) is reported unstable, with no cost (NaN), never as a huge
J2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .._deprecation import keyword, renamed
from .._linalg import exosystem_samples
from .._validate import samples_per
from ..exceptions import ParameterError
from ..stage2.implementation.law import control_law
from .loop import run_robot
from .start import check_run_work
from .two_link import TwoLinkArm

__all__ = ["RobotRuns", "default_rk4_steps", "simulate_robot"]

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


def default_rk4_steps(robot, controller_substeps: int = 1) -> int:
    """RK4 steps per t_s, a multiple of the controller's M steps: at least 10 for the arm;
    2 per controller step for a URDF robot (a test holds both against DOP853)."""
    M = int(controller_substeps)
    return M * -(-10 // M) if isinstance(robot, TwoLinkArm) else 2 * M


class _Switching:
    """Stage 2 per task axis (docs/models.md, section 2): impedance in the first N_i samples of
    each period, admittance after; the desired trajectory by semi-implicit Euler every h."""

    def __init__(self, *, R, N, Ni, target, Lp, Lv, x0, Eref, ref0, h, nt=2, axis=0):
        self.N, self.Ni, self.Lp, self.Lv, self.x0, self.h = N, Ni, Lp, Lv, x0, h
        self.hd, self.cd, self.kd, self.kdr = (v[:, None] for v in target)
        self.Eref, self.ref, self.nt, self.axis = Eref, ref0, nt, axis
        self.p, self.pv = np.zeros((R, nt)), np.zeros((R, nt))  # x_d from the start point

    def expected(self, k):
        xr = self.ref[:, 0].copy()  # the ideal trajectory (38) at t_k, then advance it
        self.ref = np.einsum("rij,rj->ri", self.Eref, self.ref)
        out = np.zeros((len(xr), self.nt))
        out[:, self.axis] = xr
        return out

    def command(self, k, s, pos, xdot, F_hat):
        x0 = self.x0(k, s)
        imp = (k % self.N < self.Ni)[:, None]
        v, acc = control_law(pos, xdot, self.p, self.pv, F_hat, x0, impedance=imp, Hd=self.hd,
                             Cd=self.cd, Kd=self.kd, Kd_ref=self.kdr, Lp=self.Lp, Lv=self.Lv)
        self.pv = self.pv + self.h * acc
        self.p = self.p + self.h * self.pv
        return v


def contact_side(x0) -> float:
    """The side of its rest position a unilateral environment lies on: the side the
    reference x0(t) (samples over the horizon) presses furthest toward (+1 when it is 0)."""
    x0 = np.asarray(x0, dtype=float).ravel()
    return -1.0 if x0.size and x0[int(np.argmax(np.abs(x0)))] < 0 else 1.0


def simulate_robot(arm, *, stiffness, alphas, target: tuple[float, ...],
                      Lp: float, Lv: float, environment_inertia: float,
                      environment_damping: float, sample_time: float, period: float,
                      force_delay_samples: int, horizon: float, reference,
                      start=(-0.9, 0.5), noise_std: float = 0.0, seed: int = 0,
                      rk4_steps: int | None = None, controller_substeps: int = 1,
                      force_sampling: str = "before-command", chunk_size: int | None = None,
                      executor=None, q0=None, axis: int = 0, gravity: str = "estimated",
                      force_filter: float = 1.0, progress: str | None = None,
                      engine: str = "native", contact: str = "attached",
                      approach: tuple[float, float] | None = None,
                      substeps: int | None = None,
                      measurement: dict | None = None) -> RobotRuns:
    """Stage 2 on a robot for every (stiffness, α) pair (see the module notes).

    ``arm`` is the two-link arm or a :class:`~hiac_design.robots.urdf.UrdfRobot`; ``q0`` its
    start configuration (the arm's default: ``start`` by inverse kinematics) and ``axis`` the
    index of the task axis the environment acts along (the arm: 0, X; the Panda's z: 2).

    Parameters
    ----------
    stiffness, alphas : array_like
        One environment stiffness k_e and one duty cycle per run (broadcast together).
    target : (H_d, C_d, K_d, K'_d)
        The target impedance (27) of each task axis: numbers (every run), or arrays with
        one value per run.
    reference : (U_r, V_r row, z0)
        The exosystem of x0 on X (x0 on Y is 0).
    controller_substeps, force_sampling : the conventions of docs/models.md, section 2.
    rk4_steps : the plant's RK4 steps per t_s (default 10), a multiple of controller_substeps
        (:func:`default_rk4_steps`).
    substeps : the old name of ``rk4_steps`` (deprecated; it warns).
    force_filter : the coefficient a of the controller's force filter (1: none).
    engine, contact, approach : the plant (native or MuJoCo), the contact (attached or
        unilateral, on the side :func:`contact_side` of the rest position) and the approach
        (distance, speed) of :func:`~.loop.run_robot`.
    gravity : "estimated" or "exact", what the computed torque compensates gravity with.
    measurement : the axis model's measurement keys (:func:`~.loop.robot_measurement`): the
        controller's q̇ from its sampled q (backward or filtered differences), or the sample.
    progress : a label for a progress bar on stderr, or None.
    chunk_size, executor : with a :class:`concurrent.futures.Executor` (a process pool, or a
        Dask cluster's ``client.get_executor()``) the runs are split into chunks of
        ``chunk_size`` (default: two or more chunks per worker, at most 64 runs each)
        simulated in parallel, each chunk batched; the result is the same as one batch (the
        noise is drawn per chunk, seeded ``seed + j`` for chunk j: several runs with noise
        differ from the unchunked ones, and with the default chunks from one worker count to
        another, but stay seeded — give ``chunk_size`` to repeat them).
    """
    from ..stage2.implementation import reference_generator, snap_alpha

    rk4_steps = keyword(rk4_steps, substeps, old="substeps", new="rk4_steps",
                        where="simulate_robot", default=10)

    if executor is not None:
        return _chunked(executor, chunk_size, arm, stiffness=stiffness, alphas=alphas,
                        target=target, Lp=Lp, Lv=Lv, environment_inertia=environment_inertia,
                        environment_damping=environment_damping, sample_time=sample_time,
                        period=period, force_delay_samples=force_delay_samples,
                        horizon=horizon, reference=reference, start=start,
                        noise_std=noise_std, seed=seed, rk4_steps=rk4_steps,
                        controller_substeps=controller_substeps,
                        force_sampling=force_sampling, q0=q0, axis=axis, gravity=gravity,
                        force_filter=force_filter, engine=engine, contact=contact,
                        approach=approach, measurement=measurement)

    k, a = np.broadcast_arrays(np.asarray(stiffness, dtype=float),
                               np.asarray(alphas, dtype=float))
    k, a = k.ravel(), a.ravel()
    R = k.size
    ts = float(sample_time)
    N = samples_per(period, ts, name="period")
    K = samples_per(horizon, ts, name="horizon")
    if horizon < 2 * WINDOW - 1e-12:
        raise ParameterError(f"= {horizon:g} s is too short to tell a growing oscillation from "
                             f"a transient (the test compares the last {WINDOW:g} s with the "
                             f"{WINDOW:g} s before); give at least {2 * WINDOW:g} s",
                             parameter="horizon")
    # refused before the reference is sampled (arm.dof: the batched runner has it too)
    check_run_work(runs=R, samples=K, rk4_steps=rk4_steps, joints=arm.dof,
                   task=len(getattr(arm, "task_axes", "xyz")))
    M = int(controller_substeps)
    # the target of each run (one for all, or one per run)
    Hd, Cd, Kd, Kdr = (np.broadcast_to(np.asarray(v, dtype=float), (R,)).copy()
                       for v in target)
    Ni = np.array([snap_alpha(v, N)[1] for v in a])
    alpha = np.array([snap_alpha(v, N)[0] for v in a])
    Ur, Vr, z0 = (np.asarray(v, dtype=float) for v in reference)
    # ideal trajectory (38) on X with G_m = k_e, exact per sample, and the exosystem
    A = reference_generator(Hd=Hd, Cd=Cd, Kd=Kd, Kd_ref=Kdr, Gm=k, Cm=environment_damping,
                            Hm=environment_inertia, Ur=Ur, Vr=Vr)
    Eref = sla.expm(A * ts)  # one batched call for every run
    ref0 = np.tile(np.concatenate([[0.0, 0.0], z0]), (R, 1))
    h = ts / M
    Ez = [sla.expm(Ur * (s * h)) for s in range(M)]
    Z = exosystem_samples(Ur, z0, ts, K)  # z(t_k), exact samples of the exosystem

    nt = len(arm.task_axes)
    e_axis = np.eye(nt)[axis]

    def x0(kk, s):  # x0 = V_r z(t_k + s h) on the environment's axis, 0 on the others
        return (Vr @ (Ez[s] @ Z[kk])) * e_axis[None, :]

    ctrl = _Switching(R=R, N=N, Ni=Ni, target=(Hd, Cd, Kd, Kdr), Lp=Lp, Lv=Lv, x0=x0,
                      Eref=Eref, ref0=ref0, h=h, nt=nt, axis=axis)
    tr = run_robot(arm, ctrl, stiffness=k, environment_inertia=environment_inertia,
                   environment_damping=environment_damping, sample_time=ts, samples=K,
                   force_delay_samples=force_delay_samples, start=start, q0=q0, axis=axis,
                   noise_std=noise_std, seed=seed, rk4_steps=rk4_steps, controller_substeps=M,
                   force_sampling=force_sampling, gravity=gravity, force_filter=force_filter,
                   progress=progress, engine=engine, contact=contact, approach=approach,
                   side=contact_side(Z @ Vr), measurement=measurement)
    xs, xr, alive = tr.x, tr.expected[:, :, axis], tr.alive
    W = round(WINDOW / ts)  # the last 0.5 s against the 0.5 s before
    err = xs[:, :, axis] - xr
    growing = np.zeros(R, dtype=bool)
    if K >= 2 * W:
        with np.errstate(invalid="ignore"):  # a diverged run's windows are NaN: unstable
            last = np.max(np.abs(err[:, -W:]), axis=1)
            before = np.max(np.abs(err[:, -2 * W:-W]), axis=1)
        growing = ~(last <= GROWTH * before + 1e-9)
    stable = alive & ~growing & np.all(np.isfinite(err), axis=1)
    J2 = np.where(stable, 0.5 * ts * np.nansum(err**2, axis=1), np.nan)
    from .reports import contact_report, limits_report

    return RobotRuns(k, alpha, J2, stable, tr.t, xs, xr, tr.force, tr.torque, tr.q, tr.qd,
                     {"sample_time": ts, "period": period,
                      "force_delay_samples": int(force_delay_samples), "rk4_steps": rk4_steps,
                      "controller_substeps": M, "force_sampling": force_sampling,
                      "noise_std": noise_std, "seed": seed, "start": tuple(start),
                      "gravity": gravity, "force_filter": float(force_filter),
                      "engine": engine, "contact": contact,
                      "approach": None if approach is None else tuple(approach),
                      "measurement": dict(measurement or {"velocity_measurement": "sample",
                                                          "force_measurement": "sample"})},
                     axis, tuple(arm.task_axes),
                     tuple(contact_report(tr.t, tr.force[i], contact=contact) for i in range(R)),
                     tuple(limits_report(arm, tr.q[i], tr.qd[i], tr.torque[i])
                           for i in range(R)))


def _chunked(executor, chunk_size, arm, *, stiffness, alphas, target, seed, **kw) -> RobotRuns:
    """Split the runs into chunks, simulate each on ``executor``, and join them in order."""
    k, a = np.broadcast_arrays(np.asarray(stiffness, dtype=float),
                               np.asarray(alphas, dtype=float))
    k, a = k.ravel(), a.ravel()
    R = k.size
    tg = [np.broadcast_to(np.asarray(v, dtype=float), (R,)) for v in target]
    # by default every worker gets at least two chunks (of at most 64 runs)
    workers = getattr(executor, "workers", None) or getattr(executor, "_max_workers", 2)
    size = int(chunk_size) if chunk_size else max(1, min(64, -(-R // (2 * workers))))
    if size < 1:
        raise ParameterError("must be >= 1", parameter="chunk_size")
    from ..compute import submit

    futures = [submit(executor, simulate_robot, arm, stiffness=k[i:i + size],
                      alphas=a[i:i + size], target=tuple(v[i:i + size] for v in tg),
                      seed=seed + j, cells=min(size, R - i), **kw)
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
