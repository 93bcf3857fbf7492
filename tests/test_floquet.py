"""The robot's own period map (hiac_design.robots.floquet): ρ_robot against long runs of the
robot, the algorithmic-differentiation route against central differences, MuJoCo against the
native plant, and every robot verdict decided by it."""

from __future__ import annotations

import numpy as np
import pytest

from hiac_design import default_config, resolve
from hiac_design.design import robot_of
from hiac_design.robots import TwoLinkArm
from hiac_design.robots.floquet import FD_TOL, RobotLoop, robot_floquet
from hiac_design.robots.setup import RobotSetup
from hiac_design.stage2.implementation import evaluate_batch, snap_alpha

# Table II's LQR targets (H_d = 1; C_d, K_d, K'_d), as notebook 07 prints them
TABLE_II_LQR = {20.0: (17.48, 154.36, 48.95), 150.0: (12.27, 79.13, 38.13),
                1000.0: (4.90, 14.89, 8.84)}
ALPHAS = np.arange(21) / 20


@pytest.fixture(scope="module")
def arm_loop():
    """The arm of Table I without Coulomb friction, noise off, at (−0.9, 0.5) m, with the
    embedded default's implementation settings (1 kHz, δ = 20 ms, d = 6, L_p = 1e6)."""
    setup = RobotSetup.of(TwoLinkArm(joint_coulomb_friction=0.0), start=(-0.9, 0.5))
    return RobotLoop.of(setup, resolve(default_config()).axes[0])


def _cells():
    ks = np.repeat(list(TABLE_II_LQR), len(ALPHAS))
    tg = np.array([(1.0, *TABLE_II_LQR[k]) for k in ks]).T
    return ks, np.tile(ALPHAS, len(TABLE_II_LQR)), tuple(tg)


@pytest.fixture(scope="module")
def arm_cells(arm_loop):
    ks, al, tg = _cells()
    return (ks, al, tg, robot_floquet(arm_loop, stiffness=ks, alphas=al, targets=tg,
                                      route="ad"))


def _growth_of_long_runs(loop, X, *, Ni, stiffness, targets, periods: int):
    """The growth per period of runs of the robot, measured on their samples.

    The per-period change of every sampled quantity (task position, joint angles and
    velocities, torque, force, at every sample of the period), Δ_m = y_(m+1) − y_m, cancels the
    offset the estimated gravity leaves. Over the periods where the change lies between
    round-off and the linear range (1e-13 … 1e-6 m) the snapshots Δ_m are fitted by one linear
    map Δ_(m+1) = A Δ_m (dynamic mode decomposition: the SVD of the snapshots, truncated at
    1e-6 of the largest singular value); the growth is the modulus of the eigenvalue of A
    whose mode carries the most of the last snapshot. Returns (growth, separation): the
    relative gap between the two largest distinct moduli of A, which says whether one mode
    dominates the run at all."""
    tr, _ = loop.run(X, Ni=Ni, stiffness=stiffness, targets=targets, samples=periods * loop.N)
    R, N = X.shape[0], loop.N
    growth, separation = np.full(R, np.nan), np.zeros(R)
    for r in range(R):
        obs = np.concatenate([o.reshape(periods, N, -1) for o in
                              (tr.x[r], tr.q[r], tr.qd[r], tr.torque[r],
                               tr.force[r][:, None])], axis=2).reshape(periods, -1)
        d = np.diff(obs, axis=0)
        size = np.abs(np.diff(tr.x[r].reshape(periods, -1), axis=0)).max(axis=1)
        good = np.isfinite(size) & (size > 1e-13) & (size < 1e-6)
        good[:3] = False                              # the fast modes' transient
        idx = np.flatnonzero(good)
        if idx.size < 20:
            continue
        seg = max(np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1), key=len)
        if seg.size < 20:
            continue
        Y = (d[seg] / np.sqrt(np.mean(d[seg] ** 2, axis=0) + 1e-300)).T
        Y0, Y1 = Y[:, :-1], Y[:, 1:]
        U, S, Vt = np.linalg.svd(Y0, full_matrices=False)
        k = int(np.sum(1e-6 * S[0] < S))
        A = U[:, :k].T @ Y1 @ Vt[:k].T / S[:k]
        lam, W = np.linalg.eig(A)
        b = np.linalg.lstsq(W, U[:, :k].T @ Y0[:, 0], rcond=None)[0]
        late = np.abs(b) * np.abs(lam) ** Y0.shape[1] * np.linalg.norm(W, axis=0)
        growth[r] = float(np.abs(lam[int(np.argmax(late))]))
        mods = np.unique(np.round(np.abs(lam), 12))[::-1]
        separation[r] = (mods[0] - mods[1]) / mods[0] if mods.size > 1 else 1.0
    return growth, separation


def test_rho_robot_is_the_growth_of_long_runs(arm_loop, arm_cells):
    """At every cell of the grid (3 environments x 21 α, Table II's targets, no Coulomb
    friction, noise off) ρ_robot equals the growth per period of an 80-period run of the
    robot from a small perturbation of its orbit, to 1e-3 relative, wherever one mode
    dominates the run (the two largest moduli of the fitted map 1 % apart or more: closer,
    their ratio changes by less than 1.01^80 ≈ 2 over the run, and no finite run tells
    which one grows); to 3 % on every other cell."""
    ks, al, tg, fl = arm_cells
    Ni = np.array([snap_alpha(a, arm_loop.N)[1] for a in al])
    Xs = fl.state  # the orbits ρ_robot was computed at
    rng = np.random.default_rng(0)
    # small enough to stay linear over the run (it grows ρ^80 where unstable)
    size = np.where(fl.spectral_radius > 1, 1e-12, 1e-7)[:, None]
    start = Xs + size * rng.standard_normal(Xs.shape)
    growth, sep = _growth_of_long_runs(arm_loop, start, Ni=Ni, stiffness=ks, targets=tg,
                                       periods=80)
    err = np.abs(growth / fl.spectral_radius - 1)
    measurable = sep >= 0.01
    print(f"measurable cells: {measurable.sum()} of {ks.size}; largest difference there "
          f"{err[measurable].max():.2g}, elsewhere {np.nanmax(err[~measurable]):.2g}")
    assert measurable.sum() >= 20
    assert np.all(fl.spectral_radius[measurable & (fl.spectral_radius > 1)] > 1)
    assert err[measurable].max() < 1e-3, (ks[measurable][np.argmax(err[measurable])],
                                          al[measurable][np.argmax(err[measurable])])
    assert np.all(np.isfinite(growth)) and np.nanmax(err) < 0.03


def test_the_routes_agree(arm_loop, arm_cells):
    """Central differences on the batched runner (Richardson-extrapolated) against casadi's
    algorithmic differentiation of the arm's sample map: ρ_robot to 1e-6 on every cell."""
    ks, al, tg, ad = arm_cells
    fd = robot_floquet(arm_loop, stiffness=ks, alphas=al, targets=tg, route="fd")
    rel = np.abs(fd.spectral_radius / ad.spectral_radius - 1)
    assert rel.max() < 1e-6, (ks[np.argmax(rel)], al[np.argmax(rel)], rel.max())
    assert np.all(fd.residual < 1e-8) and np.all(ad.residual < 1e-8)
    assert np.array_equal(fd.verdict, ad.verdict)


def test_the_soft_environment_at_alpha_095_is_unstable(arm_loop, arm_cells):
    """k_e = 20 N/m, α = 0.95: the arm's own period map says unstable (a 2 s run of it calls
    it stable: its growth test needs tenfold in 0.5 s), as the linear model does."""
    ks, al, _, fl = arm_cells
    i = int(np.flatnonzero((ks == 20.0) & np.isclose(al, 0.95))[0])
    assert fl.verdict[i] == -1 and 1.12 < fl.spectral_radius[i] < 1.15
    axis = resolve(default_config()).axes[0]
    ap = RobotSetup.of(TwoLinkArm(joint_coulomb_friction=0.0),
                       start=(-0.9, 0.5)).axis_parameters()
    lin = evaluate_batch([axis.with_(robot_inertia=ap.robot_inertia,
                                     inertia_estimate=ap.inertia_estimate,
                                     viscous_friction=ap.viscous_friction, Gm=20.0, Hd=1.0,
                                     Cd=TABLE_II_LQR[20.0][0], Kd=TABLE_II_LQR[20.0][1],
                                     Kd_ref=TABLE_II_LQR[20.0][2])],
                         np.array([0.95]), horizon=0.5)
    assert abs(lin.spectral_radius[0, 0] - fl.spectral_radius[i]) < 0.01
    # why the robot differs from its one-axis model: the dominant mode is along X, with
    # some of Y (the arm's cross-axis coupling), no null space (a square Jacobian)
    split = fl.split[i]
    assert split["task_axis"] > 0.5 and split["null_space"] < 1e-12


def test_coulomb_friction_is_left_out_and_named():
    setup = RobotSetup.of(TwoLinkArm(), start=(-0.9, 0.5))
    loop = RobotLoop.of(setup, resolve(default_config()).axes[0])
    assert loop.robot.joint_coulomb_friction == 0.0 and loop.coulomb_left_out == 0.1
    fl = robot_floquet(loop, stiffness=[150.0], alphas=[0.5],
                       targets=(1.0, *TABLE_II_LQR[150.0]), route="ad")
    assert any("Coulomb" in x for x in fl.left_out)
    assert fl.tolerance < FD_TOL


@pytest.mark.slow
def test_panda_native_and_mujoco_agree():
    """examples/panda.toml (exact gravity, noise off): ρ_robot of the native plant and of
    MuJoCo, each by central differences on its own runs, agree to 1e-3 at α = 0, 0.5, 1."""
    from pathlib import Path

    from hiac_design import load_config

    cfg = load_config(Path(__file__).parents[1] / "examples" / "panda.toml")
    design = resolve(cfg)
    setup = robot_of(cfg.robot, contact=cfg.environment.contact)
    ax = design.axes[0]
    tg = (ax.Hd, ax.Cd, ax.Kd, ax.Kd_ref)
    rho = {}
    for engine in ("native", "mujoco"):
        loop = RobotLoop.of(setup, ax, engine=engine)
        rho[engine] = robot_floquet(loop, stiffness=[ax.Gm] * 3, alphas=[0.0, 0.5, 1.0],
                                    targets=tg, route="fd")
    a, b = rho["native"].spectral_radius, rho["mujoco"].spectral_radius
    assert np.all(np.isfinite(a)) and np.all(np.abs(a / b - 1) < 1e-3)
    # the Panda's slowest mode lies in the null space the toolbox's controller holds (the
    # one-axis model has no such mode)
    assert all(s["null_space"] > 0.9 for s in rho["native"].split)


@pytest.mark.slow
def test_simulate_robot_never_calls_an_unstable_cell_stable(tmp_path, capsys):
    """50 random cells of the arm (α on the grid, k_e in [20, 1000] N/m, the start point
    within 10 cm of (−0.9, 0.5) m, Table I without Coulomb friction, noise off):
    `simulate --robot` never calls a cell stable whose ρ_robot — computed here by the other
    route, central differences on the runner — exceeds 1 + its tolerance; it reports the
    run's verdict beside its own."""
    import json

    from hiac_design import load_config
    from hiac_design.cli import main

    rng = np.random.default_rng(7)
    seen = {"stable": 0, "unstable": 0}
    for i in range(50):
        a = float(rng.integers(0, 21)) / 20
        k = float(np.exp(rng.uniform(np.log(20.0), np.log(1000.0))))
        start = (-0.9 + rng.uniform(-0.1, 0.1), 0.5 + rng.uniform(-0.1, 0.1))
        p = tmp_path / f"cell{i}.toml"
        p.write_text(f"[environment]\nstiffness = {k!r}\n[cost]\nhorizon = 1.0\n"
                     f"[robot]\nkind = \"two-link\"\nstart = [{start[0]!r}, {start[1]!r}]\n"
                     "joint_coulomb_friction = 0.0\nnoise_std = 0.0\n")
        code = main(["simulate", str(p), "--robot", "two-link", "--alpha", str(a), "--json"])
        out = json.loads(capsys.readouterr().out)
        setup = RobotSetup.of(TwoLinkArm(joint_coulomb_friction=0.0), start=start)
        fd = setup.floquet(resolve(load_config(p)).axes[0], alphas=[a], route="fd")
        if fd.spectral_radius[0] > 1 + fd.tolerance:
            assert out["stable"] is False and code == 1, (a, k, start)
        assert out["spectral_radius_robot"] == pytest.approx(fd.spectral_radius[0], rel=1e-6)
        assert out["verdict_robot"] in ("stable", "marginal", "unstable")
        assert isinstance(out["stable_run"], bool) and out["run_note"]
        seen["stable" if out["stable"] else "unstable"] += 1
    assert min(seen.values()) >= 5, seen  # both kinds of cell were drawn


@pytest.mark.slow
def test_validate_decides_every_cell(capsys):
    """`validate` on the embedded default (the arm of Table I): every cell decided, ρ_robot on
    every cell beside ρ, and the one disagreement — α* at 150 N/m — named as a J2 difference
    that Coulomb friction causes (the arm without it agrees), not as a stability one."""
    import json

    from hiac_design.cli import main

    code = main(["validate", "--json", "--quiet"])
    out = json.loads(capsys.readouterr().out)
    for e in out["environments"]:
        assert all(e["decidable"]) and all(np.isfinite(e["spectral_radius_robot"]))
        assert e["verdicts_agree"] and len(e["dominant_mode_split"]) == len(e["alpha"])
    assert (code == 0) == out["agree"]
    # "agrees" comes with the ρ tolerance it was judged by; the cells beyond it are named
    from hiac_design.robots.validate import RHO_RTOL

    assert out["rho_tolerance"] == RHO_RTOL
    beyond = [e["environment_stiffness"] for e in out["environments"]
              if np.nanmax(np.abs(np.asarray(e["spectral_radius_robot"])
                                  / np.asarray(e["spectral_radius_linear"]) - 1)) > RHO_RTOL]
    assert out["rho_agree"] == (not beyond)
    assert [float(s.split(" N/m")[0].split("= ")[1]) for s in out["rho_outliers"]] == beyond
    for d in out["disagreements"]:
        assert "J2 difference, not a stability one" in d and "Coulomb friction" in d
