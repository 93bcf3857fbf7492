"""Stage 1 of HIAC on a robot, online: Algorithm 1 as it runs on the robot.

On the environment's task axis a (X for the arm, z for the Panda) the robot is driven by
impedance control (Remark 2) realising the input of the stage-1 model (20): with
ξ = [ȧ, a, z] (a from the start point, ż = U z, x0 = V z) the commanded task acceleration is
v_a = H_d⁻¹ (F̂_a − u), so that F_ev = F_e − H_d ä (18) is u whenever the computed torque
cancels the robot. The input follows Algorithm 1 in time:

1. exploration, 0 <= t <= t_l: u = −K0 ξ + v(t), v the configured sum of sines; the data (13)
   come from the samples of ξ and of the input (:func:`held_input_data`). At
   t_l = l · interval (l = ``intervals``) the rank condition (14) is checked; if it is not met
   the exploration goes on, checking at every further interval;
2. at t_l the iteration (15)–(16) runs on the data from K0 (:func:`~hiac_design.stage1.adp.learn`);
3. transition (17) over T_s = ``transition_time``: u = −K'(t) ξ + v'(t);
4. afterwards u = −K_k ξ.

Which input the data hold is ``adaptation.input_source``. The command u reaches the
environment only as far as the robot obeys it: the computed torque of an estimated model,
joint friction, a noisy Jacobian and the delayed, noisy force it compensates all make the
realised F_ev = F_e − H_d ä of (18) differ from it, and Algorithm 1 then learns from data that
do not satisfy (20) (on the Table I arm, 18.6 % off the ARE's K, or nothing at all). The
"measured" input is (18) itself, from what the controller reads: over hold j,
u_j = F̂_(j+s) − H_d (ȧ_(j+1) − ȧ_j)/t_s, the force read s samples later (s =
:func:`input_shift`: the sensor's delay d, plus one where the force is sampled before the
command, so that it is the force of hold j; the controller's force filter inverted) less the
virtual inertia times the acceleration over the hold. It is what the environment met, so the
data satisfy (20) whatever the robot made of the command. At t_l the last s samples' holds
wait for their force and are left out.

The other task axes keep the start point by the impedance of the gain in force (C_d = −K₁,
K_d = −K₂, no reference, no exploration). Beside each adaptive run the robot runs the LQR gain
K* of the configured environment from t = 0 (the comparison of Figs. 8–9). The robot, the
sensor (delay, noise) and the computed torque are :mod:`.loop`'s. A run whose learning fails
(rank never met, no convergence, a Y_k not positive definite) keeps K0 without exploration
and says why.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .._deprecation import first_release_call, renamed
from .._linalg import exosystem_samples
from .._validate import samples_per
from ..exceptions import HiacError, ParameterError, RankConditionError
from ..params import Adaptation
from ..stage1.adp import AdpResult, learn, required_rank, transition_gain, transition_noise
from ..stage1.data import held_input_data
from .loop import run_robot
from .start import check_run_work

__all__ = ["LearningFailure", "RobotAdaptation", "adapt_on_robot", "exploration_time",
           "held_input_data", "input_shift", "measured_input"]


class LearningFailure(enum.Enum):
    """Why a run learned nothing (the reason's text says it to a person; this, to code)."""

    DIVERGED = "diverged"   # the robot left its reach: no data to learn from
    RANK = "rank"           # the rank condition (14) never met, or met through noise only
    LEARNING = "learning"   # the iteration (15)–(16) failed: a Y_k not positive definite,
    #                         no convergence (the data mislead it: the effects say why)
    DATA = "data"           # the samples could not make the data (13) (not finite)


def _exploration_samples(adaptation: Adaptation, sample_time: float) -> tuple[int, int]:
    """(samples per interval, samples before the first rank check (14)): ``intervals``
    intervals, never fewer than (14) needs."""
    step = samples_per(adaptation.interval, sample_time, name="adaptation.interval")
    m = adaptation.K0.shape[1] if adaptation.K0 is not None else 0
    return step, max(adaptation.intervals, required_rank(m, 1)) * step


def input_shift(adaptation: Adaptation, *, force_delay_samples: int,
                force_sampling: str) -> int:
    """How many samples later the force of hold j is read for the measured input (18): the
    sensor's delay d, and one more where the force is sampled before the command (F̂_k is then
    the force at the end of hold k − 1); 0 with ``align_delay`` false."""
    if not adaptation.align_delay:
        return 0
    return int(force_delay_samples) + (force_sampling == "before-command")


def measured_input(force_read, velocity, *, shift: int, force_filter: float,
                   virtual_inertia: float, sample_time: float) -> np.ndarray:
    """F_ev of (18) over each hold j from a run's samples (see the module notes).

    u_j = F_(j+shift) − H_d (ẋ_(j+1) − ẋ_j)/t_s for every hold whose force has been read:
    j < n = K − max(shift, 1) for K samples. ``force_read`` is the force along the axis as
    the controller read it (after its first-order filter of coefficient ``force_filter``,
    inverted here: F_k = (y_k − (1 − a) y_(k−1))/a), ``velocity`` ẋ along the axis.
    """
    y = np.asarray(force_read, dtype=float)
    a_f = float(force_filter)
    if a_f < 1.0:  # y_k = a F_k + (1 − a) y_k−1; y_−1 ≈ y_0 (at rest), never used for shift > 0
        y = np.concatenate([y[:1], (y[1:] - (1.0 - a_f) * y[:-1]) / a_f])
    xd = np.asarray(velocity, dtype=float)
    n = xd.size - max(int(shift), 1)
    return y[shift:shift + n] - float(virtual_inertia) * np.diff(xd[:n + 1]) / sample_time


def exploration_time(adaptation: Adaptation, sample_time: float) -> float:
    """t_l if the rank (14) holds at once: ``intervals`` intervals (never fewer than (14) needs)."""
    return _exploration_samples(adaptation, sample_time)[1] * float(sample_time)


@dataclass(frozen=True, eq=False)
class RobotAdaptation:
    """Algorithm 1 on the arm, per environment, beside the LQR gain run on the arm."""

    stiffness: np.ndarray          # (R,)
    t: np.ndarray                  # (K,)
    x0: np.ndarray                 # (K,) virtual equilibrium V z(t)
    x: np.ndarray                  # (R, K) X of the adaptive run
    x_lqr: np.ndarray              # (R, K) X with the LQR gain from t = 0
    force: np.ndarray              # (R, K) F_e,X
    torque: np.ndarray             # (R, K, 2)
    gain: np.ndarray               # (R, K, m) the gain in force at each sample
    t_l: np.ndarray                # (R,) end of exploration (NaN: the rank was never met)
    transition_time: float
    results: tuple                 # AdpResult per run, or None
    reasons: tuple                 # why a run's learning failed ("" when it did not)
    K_lqr: np.ndarray              # (R, m)
    virtual_inertia: float
    V: np.ndarray
    data: tuple = ()               # the data (13) each run learned from (None: not learned)
    adaptation: Adaptation | None = None
    Q: np.ndarray | None = None    # the weight (24) the runs learned with
    q: np.ndarray | None = None    # (R, K, n) joint positions of the adaptive runs
    qd: np.ndarray | None = None   # (R, K, n) joint velocities
    u: np.ndarray | None = None    # (R, K) the command u_k, held over [t_k, t_k+1)
    failures: tuple = ()           # per run: a LearningFailure, or None where it learned
    xi: np.ndarray | None = None   # (R, K, m) ξ = [ȧ, a, z] as the controller read it
    force_read: np.ndarray | None = None  # (R, K) the force along a the controller read
    sampling: dict | None = None  # the measured input's force sampling (trust.known_bias)

    def trust(self, i: int, *, bootstrap: int = 100, seed: int = 0):
        """How far run i's learned K can be trusted from its data alone
        (:func:`~hiac_design.stage1.trust.assess`), the measured input's force-sampling
        bias counted (:func:`~hiac_design.stage1.trust.sampling_bias`); None where it
        learned nothing."""
        from ..stage1.trust import assess, known_bias

        if self.results[i] is None or not self.data or self.data[i] is None:
            return None
        return assess(self.data[i], self.results[i], self.adaptation, self.Q, n=1,
                      bootstrap=bootstrap, seed=seed,
                      **known_bias(self.results[i].K, self.adaptation, self.sampling))

    @property
    def learned(self) -> np.ndarray:
        return np.array([r is not None for r in self.results])

    @property
    def K(self) -> np.ndarray:
        """(R, m) learned gains (NaN where learning failed)."""
        m = self.K_lqr.shape[1]
        return np.array([r.K[0] if r is not None else np.full(m, np.nan) for r in self.results])

    @property
    def relative_error(self) -> np.ndarray:
        return np.linalg.norm(self.K - self.K_lqr, axis=1) / np.linalg.norm(self.K_lqr, axis=1)

    def impedance(self, gain: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """C_d, K_d, K'_d of (27) for a gain (…, m) (default: the gain in force over time)."""
        from ..stage1.lqr import impedance_of_gain

        G = self.gain if gain is None else np.asarray(gain, dtype=float)
        Cd, Kd, Kd_ref = impedance_of_gain(G[..., None, :], V=self.V.reshape(1, -1))
        return {"damping": Cd[..., 0, 0], "stiffness": Kd[..., 0, 0],
                "reference_stiffness": Kd_ref[..., 0, 0]}

    def target(self, i: int) -> dict | None:
        """The learned target (27) of run i (None where learning failed)."""
        from ..stage1.lqr import target_from_gain

        r = self.results[i]
        if r is None:
            return None
        return target_from_gain(r.K, virtual_inertia=np.array([[self.virtual_inertia]]),
                                V=self.V.reshape(1, -1)).to_dict()

    def to_dataset(self):
        """The runs as a labelled :class:`xarray.Dataset`."""
        import xarray as xr

        imp = self.impedance()
        return xr.Dataset(
            {"x": (("run", "t"), self.x), "x_lqr": (("run", "t"), self.x_lqr),
             "x0": ("t", self.x0), "force": (("run", "t"), self.force),
             "torque": (("run", "t", "joint"), self.torque),
             "damping": (("run", "t"), imp["damping"]),
             "stiffness": (("run", "t"), imp["stiffness"]),
             "reference_stiffness": (("run", "t"), imp["reference_stiffness"]),
             "t_l": ("run", self.t_l)},
            coords={"run": np.arange(len(self.stiffness)), "t": self.t,
                    "joint": np.arange(1, self.torque.shape[2] + 1),
                    "environment_stiffness": ("run", self.stiffness)})

    def _shade(self, ax, i):
        tl = self.t_l[i]
        if np.isfinite(tl):
            ax.axvspan(0, tl, color="gold", alpha=0.15, lw=0)
            ax.axvspan(tl, tl + self.transition_time, color="tab:blue", alpha=0.1, lw=0)
            ax.axvspan(tl + self.transition_time, self.t[-1], color="tab:green", alpha=0.08,
                       lw=0)

    def plot_trajectories(self, *, axes=None):
        """Fig. 8: x0, X of the adaptive run and of LQR, the three stages shaded."""
        import matplotlib.pyplot as plt

        R = len(self.stiffness)
        if axes is None:
            _, axes = plt.subplots(1, R, figsize=(4.2 * R, 3.4), layout="constrained",
                                   squeeze=False)
            axes = axes[0]
        for i, ax in enumerate(np.atleast_1d(axes)):
            self._shade(ax, i)
            ax.plot(self.t, self.x0, "k:", lw=1, label="x0 (virtual equilibrium)")
            ax.plot(self.t, self.x_lqr[i], "C0-", lw=1.2, label="LQR")
            ax.plot(self.t, self.x[i], "C3-", lw=0.8, label="Algorithm 1 on the arm")
            ax.set_title(f"k_e = {self.stiffness[i]:g} N/m", fontsize=9)
            ax.set_xlabel("t [s]")
        np.atleast_1d(axes)[0].set_ylabel("X − X_c [m]")
        np.atleast_1d(axes)[0].legend(fontsize=7)
        return axes

    def plot_impedance(self, *, axes=None):
        """Fig. 9: C_d, K_d, K'_d in force over time beside the LQR values."""
        import matplotlib.pyplot as plt

        names = ("damping", "stiffness", "reference_stiffness")
        R = len(self.stiffness)
        if axes is None:
            _, axes = plt.subplots(3, R, figsize=(4.2 * R, 6.0), layout="constrained",
                                   squeeze=False, sharex=True)
        imp, star = self.impedance(), self.impedance(self.K_lqr)
        for i in range(R):
            for j, (name, sym) in enumerate(zip(names, ("C_d", "K_d", "K'_d"), strict=True)):
                ax = axes[j][i]
                self._shade(ax, i)
                ax.plot(self.t, imp[name][i], "C3-", lw=1, label=sym)
                ax.axhline(star[name][i], color="C0", ls="--", lw=1, label=sym + "* (LQR)")
                ax.legend(fontsize=7)
            axes[0][i].set_title(f"k_e = {self.stiffness[i]:g} N/m", fontsize=9)
            axes[-1][i].set_xlabel("t [s]")
        return axes

    def plot_convergence(self, *, ax=None):
        """Fig. 16: ‖K_k − K*‖ over the iterations of each run."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5.0, 3.6), layout="constrained")
        for i, r in enumerate(self.results):
            if r is None:
                continue
            err = [np.linalg.norm(Kk[0] - self.K_lqr[i]) for Kk in r.iterations]
            ax.semilogy(range(len(err)), err, "o-", ms=3, label=f"k_e = {self.stiffness[i]:g}")
        ax.set_xlabel("iteration k")
        ax.set_ylabel("‖K_k − K*‖")
        ax.legend(fontsize=7)
        return ax


class _Adaptive:
    """The batched task controller of Algorithm 1 (see the module notes)."""

    def __init__(self, *, adaptation: Adaptation, Q, K_start, adaptive, stiffness, axis_model,
                 K, nt=2, axis=0, measured=None):
        ad = adaptation
        ts, M = float(axis_model.ts), int(axis_model.substeps)  # t_s and the controller's M
        self.measured = measured  # None: learn from the commanded u; else (shift, a_f)
        # the measured input of a hold waits ``shift`` samples for its force: learn when the
        # data end on an interval boundary (l whole intervals at the first check)
        self.wait = measured[0] if measured is not None else 0
        self.nt, self.axis = nt, axis
        self.ad, self.ts, self.h = ad, ts, ts / M
        self.R, self.m = K_start.shape
        self.Hd = float(ad.virtual_inertia[0, 0])
        self.Q = Q  # the weights (24): Q depends on Q1, Q2 and V only, not on the plant
        self.gain0 = K_start.copy()
        self.K_now = K_start.copy()
        self.adaptive = adaptive
        self.k_e = stiffness
        self.amp = ad.exploration.amplitudes[0] if ad.exploration is not None else np.zeros(1)
        self.freq = ad.exploration.frequencies[0] if ad.exploration is not None else np.ones(1)
        self.EU = [sla.expm(ad.U * (s * self.h)) for s in range(M)]
        self.Z = exosystem_samples(ad.U, ad.z0, ts, K)
        self.xi = np.full((self.R, K, self.m), np.nan)
        self.u = np.full((self.R, K), np.nan)
        self.gain = np.full((self.R, K, self.m), np.nan)
        self.F = np.full((self.R, K), np.nan)
        self.step, self.first = _exploration_samples(ad, ts)
        self.t_l = np.full(self.R, np.nan)
        self.v_tl = np.zeros(self.R)
        self.Kk = self.gain0.copy()  # the learned gain of each run (K0 until learned)
        self.results = [None] * self.R
        self.data = [None] * self.R
        self.reasons = [""] * self.R
        self.failures: list = [None] * self.R
        self.stop = np.zeros(self.R, dtype=bool)  # exploration ended (learned or failed)

    def _v(self, t):
        return float(np.sum(self.amp * np.sin(self.freq * t)))

    def _learn(self, i, k):
        """At sample k (an interval boundary): check the rank (14), learn if it holds."""
        ad = self.ad
        try:
            xi, u = ((self.xi[i, :k + 1], self.u[i, :k + 1]) if self.measured is None
                     else self._measured_input(i, k))
            data = held_input_data(xi, u, ts=self.ts, step=self.step)
        except HiacError as exc:  # e.g. a run whose samples stopped being finite
            self.reasons[i], self.failures[i] = str(exc), LearningFailure.DATA
            self.stop[i] = True
            return True
        if data.rank < required_rank(self.m, 1):
            return False
        try:
            res: AdpResult = learn(data, self.Q, ad.R, self.gain0[i:i + 1],
                                   threshold=ad.threshold, Y0=ad.Y0,
                                   name="adaptation.exploration", estimator=ad.estimator)
        except RankConditionError as exc:  # met only through noise
            self.reasons[i], self.failures[i] = str(exc), LearningFailure.RANK
            self.stop[i] = True
            return True
        except HiacError as exc:
            self.reasons[i], self.failures[i] = str(exc), LearningFailure.LEARNING
            self.stop[i] = True
            return True
        self.results[i], self.data[i] = res, data
        self.Kk[i] = res.K[0]
        self.t_l[i] = k * self.ts
        self.stop[i] = True
        return True

    def _measured_input(self, i, k):
        """ξ_0 … ξ_n and the measured input of the holds j < n from the samples up to t_k."""
        shift, a_f = self.measured
        u = measured_input(self.F[i, :k + 1], self.xi[i, :k + 1, 0], shift=shift,
                           force_filter=a_f, virtual_inertia=self.Hd, sample_time=self.ts)
        return self.xi[i, :u.size + 1], np.r_[u, 0.0]  # the last sample's input: never used

    def expected(self, k):
        # quasi-static equilibrium of the impedance in force on the true environment:
        # (k_e − K₂) X = K₃ z − v  (the divergence test's centre)
        K = self.K_now
        z = self.Z[k]
        num = K[:, 2:] @ z - self._v_now(k * self.ts)
        out = np.zeros((self.R, self.nt))
        out[:, self.axis] = num / (self.k_e - K[:, 1])
        return out

    def _v_now(self, t):
        """The exploration in force: v while exploring, v' of (17) after t_l, else 0."""
        v = np.where(self.adaptive & ~self.stop, self._v(t), 0.0)
        done = self.adaptive & np.isfinite(self.t_l)
        if done.any():
            fade = transition_noise(t, v_tl=1.0, t_l=self.t_l[done], T_s=self.ad.transition_time)
            v[done] = self.v_tl[done] * fade
        return v

    def _gain_now(self, t):
        """The gain in force: K0 until t_l, K'(t) of (17), then the learned K_k."""
        K = self.gain0.copy()
        done = self.adaptive & np.isfinite(self.t_l)
        if done.any():
            K[done] = transition_gain(t, K0=self.gain0[done, None], Kk=self.Kk[done, None],
                                      t_l=self.t_l[done], T_s=self.ad.transition_time)[:, 0]
        return K

    def command(self, k, s, pos, xdot, F_hat):
        t = k * self.ts + s * self.h
        z = self.EU[s] @ self.Z[k]
        a = self.axis
        xi = np.column_stack([xdot[:, a], pos[:, a], np.tile(z, (self.R, 1))])
        K = self._gain_now(t)
        u = -np.einsum("rj,rj->r", K, xi) + self._v_now(t)
        if s == 0:
            self.xi[:, k], self.u[:, k], self.gain[:, k] = xi, u, K
            self.F[:, k] = F_hat[:, a]
            if (k - self.wait) % self.step == 0 and k - self.wait >= self.first:
                # data up to and including t_k; u is continuous at t_l (K'(t_l) = K0,
                # v'(t_l) = v(t_l)), so the input just logged is the one applied
                for i in np.flatnonzero(self.adaptive & ~self.stop):
                    if self._learn(i, k) and np.isfinite(self.t_l[i]):
                        self.v_tl[i] = self._v(t)
        self.K_now = K
        # the other task axes keep the start point with the impedance of the gain in force
        v = (F_hat + K[:, :1] * xdot + K[:, 1:2] * pos) / self.Hd
        v[:, a] = (F_hat[:, a] - u) / self.Hd
        return v


@first_release_call
def adapt_on_robot(setup, axis_model, adaptation: Adaptation, *, stiffness=None,
                   horizon: float, progress: str | None = None) -> RobotAdaptation:
    """Algorithm 1 online on a robot in every environment, with the LQR run beside it.

    Parameters
    ----------
    setup : RobotSetup
        The robot, its start configuration, the task axis, gravity, the engine, the noise and
        its seed (:class:`~.setup.RobotSetup`; ``RobotSetup.of(robot)`` for a robot object).
    axis_model : AxisModel
        What the controller runs with: t_s, d, M, the conventions, the force filter, the
        measurements (the velocity the controller and the data read) and H_m, C_m.
    adaptation : Adaptation
        Algorithm 1's settings (1-DOF): Q2, R, H_d, K0, the exploration, input and estimator.
    stiffness : array_like, optional
        The environments' k_e, one run each (default: the axis model's G_m).
    horizon : the runs' length (s).
    progress : a label for a progress bar on stderr, or None.

    Called with the first release's keywords, it is a TypeError that says where each went.

    Returns
    -------
    RobotAdaptation
        The learned gains, the trajectories and the LQR runs beside them.
    """
    from ..params import Environment
    from ..stage1.lqr import lqr_target
    from ..stage1.model import stage1_model
    from .floquet import RobotLoop

    a_m, arm, axis = axis_model, setup.robot, int(setup.axis)
    rk4_steps = setup.plant_steps(a_m.substeps)
    stiffness = [a_m.Gm] if stiffness is None else stiffness
    ad = adaptation
    if ad.virtual_inertia.shape != (1, 1):
        raise ParameterError("the arm's environment (64) is along X: give a 1-DOF "
                             "[adaptation]", parameter="adaptation.virtual_inertia")
    if ad.K0 is None or ad.exploration is None:  # a robot's runs learn from K0's data
        raise ParameterError("needs K0 and an exploration signal", parameter="adaptation.K0")
    ks = np.atleast_1d(np.asarray(stiffness, dtype=float))
    ts = float(a_m.ts)
    Kn = samples_per(horizon, ts, name="horizon")
    check_run_work(runs=2 * ks.size, samples=Kn, rk4_steps=rk4_steps, joints=arm.dof,
                   task=len(getattr(arm, "task_axes", "xyz")))
    measured = None
    if ad.input_source == "measured":
        measured = (input_shift(ad, force_delay_samples=int(a_m.d),
                                force_sampling=a_m.force_sampling), float(a_m.force_filter))
    need = _exploration_samples(ad, ts)[1] + (measured[0] if measured else 0)
    if Kn * ts < need * ts + ad.transition_time:
        raise ParameterError(f"= {horizon:g} s ends before the exploration ({need * ts:g} s) "
                             f"and the transition ({ad.transition_time:g} s) are over",
                             parameter="horizon")
    R = ks.size
    envs = [Environment(inertia=a_m.Hm, damping=a_m.Cm, stiffness=float(k)) for k in ks]
    K_lqr = np.array([lqr_target(env, ad).K[0] for env in envs])
    K_start = np.concatenate([np.tile(ad.K0[0], (R, 1)), K_lqr])
    adaptive = np.r_[np.ones(R, bool), np.zeros(R, bool)]
    kk = np.concatenate([ks, ks])
    ctrl = _Adaptive(adaptation=ad, Q=stage1_model(envs[0], ad).Q, K_start=K_start,
                     adaptive=adaptive, stiffness=kk, axis_model=a_m, K=Kn,
                     nt=len(arm.task_axes), axis=axis, measured=measured)
    loop = RobotLoop.of(setup, a_m, coulomb=True, noise=True)
    tr = run_robot(loop, ctrl, stiffness=kk, samples=Kn, progress=progress)
    reasons, failures = list(ctrl.reasons[:R]), list(ctrl.failures[:R])
    for i in range(R):
        if reasons[i]:
            reasons[i] += (f" (on the robot the task axis moved up to "
                           f"{np.nanmax(np.abs(tr.x[i, :, axis])):.3g} m"
                           f" from the start point; x0(0) = V z0 = "
                           f"{float(ad.V[0] @ ad.z0):.3g} m)")
        if not tr.alive[i]:
            reasons[i], failures[i] = ("the arm diverged during the adaptation",
                                       LearningFailure.DIVERGED)
        elif ctrl.results[i] is None and not reasons[i]:
            reasons[i] = (f"the rank condition (14) was not met within {horizon:g} s; add "
                          "exploration frequencies or amplitude")
            failures[i] = LearningFailure.RANK
    results = tuple(r if tr.alive[i] else None for i, r in enumerate(ctrl.results[:R]))
    x0 = ctrl.Z @ ad.V[0]
    return RobotAdaptation(ks, tr.t, x0, tr.x[:R, :, axis], tr.x[R:, :, axis], tr.force[:R],
                         tr.torque[:R], ctrl.gain[:R], ctrl.t_l[:R], float(ad.transition_time),
                         results, tuple(reasons), K_lqr, float(ad.virtual_inertia[0, 0]),
                         np.asarray(ad.V[0], dtype=float),
                         tuple(d if results[i] is not None else None
                               for i, d in enumerate(ctrl.data[:R])), ad, ctrl.Q,
                         tr.q[:R], tr.qd[:R], ctrl.u[:R],
                         tuple(f if results[i] is None else None
                               for i, f in enumerate(failures)), ctrl.xi[:R], ctrl.F[:R],
                         None if measured is None else {
                             # read index k holds the force of t_(k−d): hold j's force is
                             # read at j + shift, shift − d − ½ samples from its middle
                             "offset": measured[0] - int(a_m.d) - 0.5, "sample_time": ts,
                             "inertia": float(a_m.Hm), "damping": float(a_m.Cm)})


__getattr__ = renamed(__name__, {"adapt_on_two_link": "adapt_on_robot",
                                 "ArmAdaptation": "RobotAdaptation"}, globals(),
                      why=" (it serves every robot)")
