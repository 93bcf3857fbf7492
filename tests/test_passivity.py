"""Passivity of the sampled port (docs/passivity.md).

Independent references: Colgate's closed form b > K T/2 + |B| for the virtual wall; the
harmonic operator of the sampled port written out here (diagonal plus rank two, summed over
thousands of harmonics, with the robot's mass in it); the exact evaluator and a loop built
here for higher-order passive environments; the loop-built period map.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from hiac_design import Verdict, classify, default_config, resolve
from hiac_design.stage2.implementation import loop_period_map, spectral_radius_batch
from hiac_design.stage2.passivity import (
    implementation_port,
    position_port,
    virtual_wall,
    zwidth_map,
)


def _harmonic_margin(H, *, T, m, b, harmonics=3000, points=300):
    """min over ω of 1 + λ_min of the Hermitian part of the port's harmonic operator,
    diag(G) + a b*, normalised by its diagonal (0 or above: passive). Written from the
    sampled-data frequency response: v = G F − G·ZOH·u, u = K (1/T) Σ M F over the
    harmonics, M = G/s the position, K = H/(1 + H P_d) the closed discrete loop."""
    ws = 2 * np.pi / T
    worst = np.inf
    k = np.arange(-harmonics, harmonics + 1)
    for w in np.linspace(1e-4, np.pi / T * (1 - 1e-6), points):
        z = np.exp(1j * w * T)
        s = 1j * (w + k * ws)
        G = 1 / (m * s + b)
        Z = (1 - 1 / z) / s
        M = G / s
        Pd = np.sum(G * Z / s) / T
        h = H(z)
        Kc = -h / (1 + h * Pd)
        a = G * Z
        bb = np.conj(Kc * M / T)
        D = 2 * np.real(G)
        al, be = np.sum(np.abs(a) ** 2 / D), np.sum(np.abs(bb) ** 2 / D)
        ga = np.sum(np.conj(a) * bb / D)
        lam = ga.real - np.sqrt(ga.real ** 2 + al * be - abs(ga) ** 2)
        worst = min(worst, 1 + lam)
    return worst


@settings(max_examples=200, deadline=None)
@given(K=st.floats(10.0, 5000.0), B=st.floats(-5.0, 5.0), T=st.floats(1e-4, 5e-3),
       m=st.floats(0.1, 10.0))
def test_colgates_virtual_wall_boundary(K, B, T, m):
    """The margin changes sign at b = K T/2 + |B| to 1e-6 relative; the harmonic operator
    with the robot's mass in it agrees 2 % either side (the mass drops out)."""
    H = virtual_wall(K, B)(T)
    bc = K * T / 2 + abs(B)
    assert position_port(H, damping=bc * (1 + 1e-6), sample_time=T).margin > 0
    assert position_port(H, damping=bc * (1 - 1e-6), sample_time=T).margin < 0
    if K < 600 and T > 1e-3:  # a few, with the slow reference (thousands of harmonics)
        assert _harmonic_margin(H, T=T, m=m, b=bc * 1.02, points=60) >= -1e-9
        assert _harmonic_margin(H, T=T, m=m, b=bc * 0.98, points=60) < 0


@pytest.mark.parametrize(("K", "B", "d", "m"), [(1000.0, 0.0, 1, 1.0), (1000.0, 2.0, 2, 5.0),
                                                (300.0, 0.5, 3, 0.5), (2000.0, -1.0, 1, 2.0)])
def test_a_delayed_wall_matches_the_harmonic_operator(K, B, d, m):
    """With a d-sample delay the boundary b* of the toolbox equals the harmonic operator's
    (bisection on b, 2e-3 relative: the harmonic sum is truncated)."""
    T = 1e-3
    H = virtual_wall(K, B, delay=d)(T)
    b_star = position_port(H, damping=0.0, sample_time=T).required_damping
    lo, hi = 0.5 * b_star, 2.0 * b_star
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        if _harmonic_margin(H, T=T, m=m, b=mid, points=120) >= -1e-9:
            hi = mid
        else:
            lo = mid
    assert abs(hi - b_star) <= 2e-3 * b_star
    assert b_star > K * T / 2 + abs(B)  # the delay raises the bound


def _wall_axis(K, b):
    """The implementation model's impedance phase reading the position only: α = 0,
    m̂ = H_d, C_d = 0, so F_c = −K_d x_k + K'_d x0 — a virtual wall of stiffness K."""
    base = resolve(default_config()).axes[0]
    return base.with_(inertia_estimate=1.0, robot_inertia=1.0, Hd=1.0, Cd=0.0, Kd=K, Kd_ref=0.0,
                      viscous_friction=b, Hm=0.0, Cm=0.0,
                      Gm=0.0)


@settings(max_examples=60, deadline=None)
@given(Hm=st.floats(0.0, 10.0), Cm=st.floats(0.0, 1000.0), Gm=st.floats(0.0, 1e6))
def test_a_passive_port_is_stable_with_every_passive_environment(Hm, Cm, Gm):
    """A wall the toolbox calls passive (K = 200 N/m, b = 0.2 > K T/2 = 0.1) is stable with
    every mass–spring–damper of positive parameters (the exact evaluator)."""
    ax = _wall_axis(200.0, 0.2)
    res = implementation_port(ax, alpha=0.0)
    assert res.passive and res.margin == pytest.approx(0.1, rel=1e-9)
    rho = spectral_radius_batch([ax.with_(Hm=Hm, Cm=Cm, Gm=Gm)], [0.0])[0, 0]
    assert rho < 1


def _chain_rho(K_wall, b, T, m1, k1, c1, m2, k2, c2):
    """ρ of the robot (mass 1, damping b) held by the wall F_c = −K x_k (ZOH) against a
    two-mass passive chain robot–k1,c1–m1–k2,c2–m2, built here from its exact ZOH map."""
    # state [x, v, y1, w1, y2, w2]
    A = np.zeros((6, 6))
    A[0, 1] = A[2, 3] = A[4, 5] = 1.0
    A[1] = [-k1, -b - c1, k1, c1, 0, 0]
    A[3] = [k1 / m1, c1 / m1, -(k1 + k2) / m1, -(c1 + c2) / m1, k2 / m1, c2 / m1]
    A[5] = [0, 0, k2 / m2, c2 / m2, -k2 / m2, -c2 / m2]
    Bm = np.zeros((6, 1))
    Bm[1, 0] = 1.0
    E = sla.expm(np.block([[A, Bm], [np.zeros((1, 7))]]) * T)
    Ad, Bd = E[:6, :6], E[:6, 6:]
    Kfb = np.zeros((1, 6))
    Kfb[0, 0] = -K_wall
    return float(np.max(np.abs(np.linalg.eigvals(Ad + Bd @ Kfb))))


@settings(max_examples=40, deadline=None)
@given(m1=st.floats(0.01, 5.0), k1=st.floats(1.0, 1e5), c1=st.floats(0.0, 50.0),
       m2=st.floats(0.01, 5.0), k2=st.floats(1.0, 1e5), c2=st.floats(0.0, 50.0))
def test_a_passive_wall_is_stable_with_higher_order_passive_chains(m1, k1, c1, m2, k2, c2):
    K, b, T = 200.0, 0.2, 1e-3
    assert position_port(virtual_wall(K, 0.0)(T), damping=b, sample_time=T).passive
    # never unstable: a lossless chain (c1 = c2 = 0) is passive too, and a stiff lossless
    # mode barely coupled to the robot's damping decays by less than a rounding error per
    # sample (ρ = 1 + 2e-16 at m2 = 0.25, k2 = 36374): marginal in floating point, not
    # growing; with dissipation in the chain the loop is strictly stable
    rho = _chain_rho(K, b, T, m1, k1, c1, m2, k2, c2)
    assert classify(rho) != Verdict.UNSTABLE
    if c1 > 0.1 and c2 > 0.1:
        assert rho < 1


def test_the_hiac_port_is_not_passive_and_a_spring_shows_it():
    """The default loop reads velocity and force samples: not passive, no margin, the channels
    named; the spring it names is a boundary (the loop-built period map: ρ < 1 just below,
    >= 1 at it)."""
    d = resolve(default_config())
    ax = d.axes[0]
    res = implementation_port(ax, alpha=0.5)
    assert not res.passive and res.margin is None and res.verdict == "not passive"
    k = res.extra["destabilising_stiffness"]
    rho = np.max(np.abs(np.linalg.eigvals(loop_period_map(ax.with_(Gm=k), 0.5))))
    below = np.max(np.abs(np.linalg.eigvals(loop_period_map(ax.with_(Gm=0.999 * k), 0.5))))
    assert rho >= 1 - 1e-8 and below < 1
    imp = implementation_port(ax, alpha=0.0)
    assert "velocity sample" in imp.reason and "force sample" in imp.reason
    # pure admittance with m̂ = H_d still reads the force, through the desired trajectory
    adm = implementation_port(ax.with_(inertia_estimate=ax.Hd), alpha=1.0)
    assert adm.margin is None and "force sample" in adm.reason


def test_the_zwidth_map_equals_the_point_test():
    T, b = 1e-3, 1.0
    K = np.linspace(100, 3000, 7)
    B = np.linspace(-1.0, 1.0, 5)
    zmap = zwidth_map(K, B, robot_damping=b, sample_time=T, delay=1).dataset
    for i, k in enumerate(K):
        for j, bb in enumerate(B):
            m = position_port(virtual_wall(k, bb, delay=1)(T), damping=b, sample_time=T).margin
            assert zmap["margin"].values[i, j] == pytest.approx(m, abs=1e-6 * max(1, abs(m)))
    assert bool(zmap["passive"].values[0, 2]) and not bool(zmap["passive"].values[-1, -1])


def test_the_cli_and_the_signoff_say_not_passive(tmp_path, capsys):
    from hiac_design.cli import main
    from hiac_design.signoff import run_signoff

    assert main(["passivity", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["passive"] is False and out["margin"] is None and out["alpha"] == 0.5
    assert out["destabilising_stiffness"] > 0
    # where it fails: the certified family (at C_m = 1 the softest destabilising spring at
    # α = 0.5 with instantaneous samples, 1 673 N/m) and a remedy naming the idealisation
    import re

    got = re.search(r"C_m = 1: ([0-9.e+]+) N/m", out["certified_family"])
    assert got and abs(float(got.group(1)) / 1673 - 1) < 5e-3, out["certified_family"]
    assert "velocity_measurement" in out["remedy"] and "force_measurement" in out["remedy"]
    from hiac_design.signoff.passivity import NAME, passivity_checks

    cfg = default_config()
    (default,) = passivity_checks(resolve(cfg), [], [])
    name = NAME
    assert not default.applicable and "not asked" in default.detail
    on = cfg.replace(signoff=type(cfg.signoff)(**{**vars(cfg.signoff), "passivity": True}))
    rep = run_signoff(on)
    c = {c.name: c for c in rep.checks}[name]
    assert c.applicable and not c.passed and "not passive" in c.detail
    cov = {x["item"]: x for x in rep.coverage}
    assert cov["passivity"]["assessed"] and rep.verdict["stability"] == "fail"


def test_the_docs_table_of_the_certified_family():
    """docs/passivity.md: k_crit(C_m) per α under the realistic measurements, recomputed."""
    import re
    from pathlib import Path

    from hiac_design.stage2.passivity import certified_family

    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "passivity.md").read_text()
    head = re.search(r"^\| C_m \[N·s/m\] \| (.+) \|$", text, flags=re.M)
    damping = [float(v) for v in head.group(1).split(" | ")]
    rows = re.findall(r"^\| α = ([\d.]+) \| (.+) \|$", text, flags=re.M)
    assert len(rows) == 2
    ax = resolve(default_config()).axes[0].with_(
        velocity_measurement="backward-difference", force_measurement="antialias",
        force_antialias_cutoff=500.0)
    fam = certified_family(ax, alphas=[float(a) for a, _ in rows], damping=damping, mass=[0.1])
    for j, (_, cells) in enumerate(rows):
        for c, want in enumerate(cells.split(" | ")):
            got = float(fam["k_crit"].values[j, c, 0])
            if want.startswith("none"):
                assert np.isnan(got)
            else:
                w = float(want.replace(" ", ""))
                assert float(f"{got:.3g}") == pytest.approx(float(f"{w:.3g}"), rel=2e-3)
