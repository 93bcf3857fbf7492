"""Nominal switched system (48)–(53): matrices, period map, A_eq, verdicts and sweeps.

Independent references: the per-point loop (two scipy expm and one eigvals per point) for
every fast evaluator; the closed form ρ = exp(−(C_d + C_m) δ / (2 H_t)) of F3 for the
Section 4.2 parameters; scipy's expm for A_eq.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given
from hypothesis import strategies as st

from hiac_design import Environment, InnerLoop, ParameterError, ShapeError, Target
from hiac_design.cli import main
from hiac_design.compute import executing
from hiac_design.stage2.regions import SweepResult, sweep_nominal
from hiac_design.stage2.switched import (
    DEFAULT_TOL,
    Verdict,
    classify,
    discrete_equivalent,
    period_map,
    spectral_radius,
    stability,
    switched_system,
)

from .conftest import PAPER_STIFFNESS, spd

ALPHAS = np.linspace(0.0, 1.0, 11)
DELTAS = np.geomspace(0.002, 0.2, 9)


def section_42(cfg, ke):
    """Section 4.2: H_d = 1, C_d = 4, K_d = 10, K'_d = 5, L_p = 1e6, L_v = 500; H_m = 0.1,
    C_m = 1 and G_m = k_e of (64)."""
    return cfg.target, cfg.environment.with_stiffness(ke), cfg.inner_loop


@st.composite
def random_switched(draw, n=2, slow=False):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    target = Target(spd(rng, n, low=0.5, high=2.0), spd(rng, n, low=1.0, high=20.0),
                    spd(rng, n, low=5.0, high=200.0), np.eye(n))
    env = Environment(spd(rng, n, low=0.01, high=0.5),
                      spd(rng, n, low=0.1, high=3.0) + 0.2 * rng.standard_normal((n, n)),
                      spd(rng, n, low=1.0, high=1000.0))
    high = (30.0, 10.0) if slow else (1e6, 600.0)
    inner = InnerLoop(spd(rng, n, low=10.0, high=high[0]), spd(rng, n, low=5.0, high=high[1]))
    return target, env, inner


def _loop_rho(system, alphas, deltas):
    return np.array([[spectral_radius(system, a, d) for d in deltas] for a in alphas])


@pytest.mark.parametrize("ke", sorted(PAPER_STIFFNESS.values()))
@pytest.mark.parametrize("method", ["structure", "eig"])
def test_sweep_matches_loop_section_42(cfg, ke, method):
    t, e, i = section_42(cfg, ke)
    res = sweep_nominal(t, e, i, grids={"alpha": ALPHAS, "delta": DELTAS}, method=method)
    ref = _loop_rho(switched_system(t, e, i), ALPHAS, DELTAS)
    assert res.dataset.attrs["method"] == method
    np.testing.assert_allclose(res.spectral_radius.values, ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("ke", sorted(PAPER_STIFFNESS.values()))
def test_F3_closed_form_section_42(cfg, ke):
    """F3: ρ(Φ) = exp(−(C_d + C_m) δ / (2 H_t)) for every α (A_i1 underdamped, slowest)."""
    t, e, i = section_42(cfg, ke)
    s = switched_system(t, e, i)
    expected = math.exp(-(4.0 + 1.0) * 0.02 / (2 * 1.1))
    for a in ALPHAS:
        assert spectral_radius(s, a, 0.02) == pytest.approx(expected, abs=1e-12)
    assert round(expected, 5) == 0.95556  # the value FINDINGS F3 states


@given(random_switched(), st.sampled_from(["structure", "eig"]))
def test_sweep_matches_loop_random_2dof(system, method):
    t, e, i = system
    res = sweep_nominal(t, e, i, grids={"alpha": ALPHAS[::2], "delta": DELTAS[::2]},
                        method=method)
    ref = _loop_rho(switched_system(t, e, i), ALPHAS[::2], DELTAS[::2])
    np.testing.assert_allclose(res.spectral_radius.values, ref, rtol=0, atol=1e-9)


@given(random_switched(), st.floats(1e-3, 0.2))
def test_period_map_end_points(system, delta):
    s = switched_system(*system)
    np.testing.assert_allclose(period_map(s, 0.0, delta), sla.expm(s.A_i * delta),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(period_map(s, 1.0, delta), sla.expm(s.A_a * delta),
                               rtol=1e-12, atol=1e-12)


@given(random_switched())
def test_modes_share_spectrum(system):
    """F3: spec(A_i) = spec(A_a) = spec(A_i1) ∪ spec(A_i2)."""
    s = switched_system(*system)
    li = np.sort_complex(np.linalg.eigvals(s.A_i))
    la = np.sort_complex(np.linalg.eigvals(s.A_a))
    lb = np.sort_complex(np.concatenate([np.linalg.eigvals(s.A_i1), np.linalg.eigvals(s.A_i2)]))
    scale = np.abs(li).max()
    np.testing.assert_allclose(li, lb, atol=1e-7 * scale)
    np.testing.assert_allclose(la, lb, atol=1e-7 * scale)


@given(random_switched(), st.floats(2e-3, 0.2))
def test_rho_independent_of_alpha(system, delta):
    """F3 by brute force: ρ of the full product Φ does not depend on α."""
    s = switched_system(*system)
    rhos = [spectral_radius(s, a, delta) for a in ALPHAS]
    assert max(rhos) - min(rhos) <= 1e-9


@given(random_switched(slow=True), st.floats(0.0, 1.0), st.floats(2e-3, 0.05))
def test_discrete_equivalent_reproduces_period_map(system, alpha, delta):
    s = switched_system(*system)
    de = discrete_equivalent(s, alpha, delta)
    if de.A_eq is None:
        assert de.reason
        return
    Phi = period_map(s, alpha, delta)
    np.testing.assert_allclose(sla.expm(de.A_eq * delta), Phi, rtol=1e-8, atol=1e-10)
    # Theorem 3.1 in its exact form: A_eq Hurwitz iff ρ(Φ) < 1.
    assert de.hurwitz == (de.spectral_radius < 1)


def test_discrete_equivalent_reported_for_slow_modes():
    s = switched_system(Target(1.0, 4.0, 10.0, 5.0), Environment(0.1, 1.0, 20.0),
                        InnerLoop(100.0, 20.0))
    de = discrete_equivalent(s, 0.5, 0.02)
    assert de.A_eq is not None and de.hurwitz


def test_discrete_equivalent_refused_when_aliasing(cfg):
    """Paper gains: L_p = 1e6 gives 968 rad/s modes, above π/δ = 157 rad/s at δ = 0.02."""
    de = discrete_equivalent(switched_system(*section_42(cfg, 150.0)), 0.5, 0.02)
    assert de.A_eq is None and "π/δ" in de.reason
    assert de.spectral_radius < 1


@given(st.floats(0.0, 2.0))
def test_verdict_consistent_with_margin(rho):
    v = classify(rho)
    margin = 1 - rho
    if margin > DEFAULT_TOL:
        assert v is Verdict.STABLE
    elif margin < -DEFAULT_TOL:
        assert v is Verdict.UNSTABLE
    else:
        assert v is Verdict.MARGINAL


def test_marginal_is_never_stable():
    assert classify(1 - 0.5 * DEFAULT_TOL) is Verdict.MARGINAL
    assert classify(1 + 0.5 * DEFAULT_TOL) is Verdict.MARGINAL
    with pytest.raises(ParameterError, match="tol"):
        classify(0.5, tol=1e-12)


def test_unstable_modes_give_unstable_verdict():
    # C_d + C_m < 0: the target mode A_i1 is unstable.
    s = switched_system(Target(1.0, -3.0, 10.0, 5.0), Environment(0.1, 1.0, 20.0),
                        InnerLoop(1e6, 500.0))
    v = stability(s, 0.5, 0.02)
    assert v.verdict is Verdict.UNSTABLE and v.margin < 0 and not v.stable


def test_sweep_over_gains_and_stiffness(cfg):
    t, e, i = section_42(cfg, 150.0)
    grids = {"Lp": np.geomspace(1e2, 1e6, 5), "Lv": np.linspace(1.0, 500.0, 4),
             "Gm": [20.0, 1000.0]}
    res = sweep_nominal(t, e, i, grids=grids, alpha=0.3, delta=0.02)
    assert res.spectral_radius.dims == ("Lp", "Lv", "Gm")
    pt = {"Lp": 3, "Lv": 2, "Gm": 1}
    f = {k: float(res.dataset[k][v]) for k, v in pt.items()}
    s = switched_system(t, e.with_stiffness(f["Gm"]), InnerLoop(f["Lp"], f["Lv"]))
    assert float(res.spectral_radius.isel(pt)) == pytest.approx(
        spectral_radius(s, 0.3, 0.02), abs=1e-10)


def test_netcdf_round_trip(cfg, tmp_path):
    res = sweep_nominal(*section_42(cfg, 20.0), grids={"alpha": ALPHAS, "delta": DELTAS})
    path = tmp_path / "region.nc"
    res.to_netcdf(path)
    back = SweepResult.from_netcdf(path)
    np.testing.assert_array_equal(back.spectral_radius.values, res.spectral_radius.values)
    np.testing.assert_array_equal(back.stable.values, res.stable.values)
    assert back.stable.dtype == bool
    assert back.dataset["delta"].attrs["units"] == "s"


def test_executor_thread_pool_and_chunks(cfg):
    args = section_42(cfg, 1000.0)
    g = {"alpha": ALPHAS, "delta": DELTAS}
    ref = sweep_nominal(*args, grids=g, method="eig")
    with ThreadPoolExecutor(2) as ex, executing(ex, chunk_size=7):
        res = sweep_nominal(*args, grids=g, method="eig")
    np.testing.assert_array_equal(res.spectral_radius.values, ref.spectral_radius.values)
    # 0.1's keywords: a DeprecationWarning naming the block, and the same answer
    with ThreadPoolExecutor(2) as ex, pytest.warns(DeprecationWarning, match="executing"):
        old = sweep_nominal(*args, grids=g, method="eig", chunk_size=7, executor=ex)
    np.testing.assert_array_equal(old.spectral_radius.values, ref.spectral_radius.values)


def test_executor_dask_local_cluster(cfg):
    distributed = pytest.importorskip("distributed")
    args = section_42(cfg, 150.0)
    g = {"alpha": ALPHAS, "delta": DELTAS}
    ref = sweep_nominal(*args, grids=g, method="loop")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client, executing(client.get_executor(), chunk_size=20):
        res = sweep_nominal(*args, grids=g, method="eig")
    np.testing.assert_allclose(res.spectral_radius.values, ref.spectral_radius.values,
                               atol=1e-9)


def test_plot_labels_units_and_boundary(cfg):
    import matplotlib

    matplotlib.use("Agg")
    # An unstable target damping region makes the ρ = 1 contour appear over (Cd, alpha).
    t, e, i = section_42(cfg, 150.0)
    res = sweep_nominal(t, e, i, grids={"Cd": np.linspace(-3.0, 3.0, 13), "alpha": ALPHAS})
    ax = res.plot(x="alpha", y="Cd")
    assert "[1]" in ax.get_xlabel() and "N·s/m" in ax.get_ylabel()
    assert len(ax.collections) >= 2  # the mesh and the boundary contour
    assert "delta=0.02" in ax.get_title()


@pytest.mark.parametrize(("kwargs", "exc", "key"), [
    ({"grids": {"alpha": [-0.1, 0.5]}}, ParameterError, "alpha"),
    ({"grids": {"alpha": [0.5, 1.1]}}, ParameterError, "alpha"),
    ({"grids": {"delta": [0.0, 0.02]}}, ParameterError, "delta"),
    ({"grids": {"Lp": [np.nan]}}, ParameterError, "Lp"),
    ({"grids": {"Q9": [1.0]}}, ParameterError, "Q9"),
    ({"grids": {}, "method": "magic"}, ParameterError, "method"),
])
def test_sweep_bad_input(cfg, kwargs, exc, key):
    with pytest.raises(exc, match=key):
        sweep_nominal(*section_42(cfg, 150.0), **kwargs)


def test_single_point_bad_input(cfg):
    s = switched_system(*section_42(cfg, 150.0))
    with pytest.raises(ParameterError, match=r"^alpha: "):
        period_map(s, 1.5, 0.02)
    with pytest.raises(ParameterError, match=r"^delta: "):
        period_map(s, 0.5, -0.02)
    with pytest.raises(ShapeError):
        switched_system(Target(np.eye(2), np.eye(2), np.eye(2), np.eye(2)),
                        Environment(0.1, 1.0, 20.0), InnerLoop(1.0, 1.0))
    with pytest.raises(ParameterError, match=r"^Lp: "):
        InnerLoop(float("inf"), 1.0)


def test_cli_region_json(capsys):
    import json

    assert main(["region", "--model", "nominal", "--alpha", "0:1:5", "--delta",
                 "0.002:0.2:3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.asarray(out["spectral_radius"]).shape == (5, 3)
    assert all(isinstance(b, bool) for row in out["stable"] for b in row)
    assert len(out["alpha"]) == 5 and len(out["delta"]) == 3


def test_cli_region_implementation_default_grid(capsys):
    import json

    assert main(["region", "--model", "implementation", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["delta"], np.arange(2, 42, 2) * 1e-3, rtol=1e-12)
    assert np.asarray(out["spectral_radius"]).shape == (21, 20)


def test_cli_region_saves_netcdf_and_plot(tmp_path, capsys):
    nc, png = tmp_path / "r.nc", tmp_path / "r.png"
    assert main(["region", "--model", "implementation", "--alpha", "0:1:5", "--delta",
                 "0.01:0.02:2", "--netcdf", str(nc), "--plot", str(png)]) == 0
    capsys.readouterr()
    back = SweepResult.from_netcdf(nc)
    assert back.dataset.attrs["model"] == "implementation"
    assert back.spectral_radius.shape == (5, 2)
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv", [
    ["region", "--alpha", "0:1.5:3"], ["region", "--delta=-1:0.2:3"],
    ["region", "--model", "exact"],
    ["region", "--alpha", "zero:1:3"],
])
def test_cli_region_bad_input(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
