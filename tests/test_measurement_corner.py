"""The realistic measurement where the verdicts use it: the uncertainty box's discrete corner,
the inner-loop remedy it triggers, and the robots reading a velocity from their own positions.

Independent references: an axis model built from a configuration that states the realistic
keys itself (not through the box); the sample-by-sample loop's period map for the remedy's
gains; the linear axis model of the arm (its reduction at the pose) for the robot's period
map under a measured velocity.
"""

from __future__ import annotations

import numpy as np
import pytest

from hiac_design import NotApplicableError, ParameterError, default_config, resolve
from hiac_design.params import REALISTIC_SENSOR_CUTOFF, UncertaintyBox
from hiac_design.stage2.implementation import (
    evaluate_batch,
    loop_period_map,
    spectral_radius_batch,
)
from hiac_design.stage2.robust import apply_point

AXIS = resolve(default_config()).axes[0]


def _rho(M) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def test_the_box_measurement_corner_is_the_configured_realistic_model():
    """measurement = ["configured", "realistic"]: two corners per other corner; "realistic"
    is the axis a configuration stating backward-difference and a 2nd-order antialias at the
    sensor's cutoff resolves to (the same period maps); "configured" leaves the axis alone."""
    box = UncertaintyBox(measurement=("configured", "realistic"), force_delay_samples=(5, 7))
    corners = box.corners()
    assert len(corners) == 4 and {c["measurement"] for c in corners} == {"configured",
                                                                          "realistic"}
    assert box.levels("measurement", 3) == ["configured", "realistic"]
    assert apply_point(AXIS, {"measurement": "configured"}) == AXIS
    cfg = default_config()
    imp = {**vars(cfg.implementation), "velocity_measurement": "backward-difference",
           "force_measurement": "antialias", "force_antialias_order": 2,
           "force_antialias_cutoff": REALISTIC_SENSOR_CUTOFF}
    stated = resolve(cfg.replace(implementation=type(cfg.implementation)(**imp))).axes[0]
    got = apply_point(AXIS, {"measurement": "realistic"})
    assert not got.idealised and stated.measurement == got.measurement
    alphas = [0.0, 0.5, 1.0]
    assert np.array_equal(spectral_radius_batch([got], alphas),
                          spectral_radius_batch([stated], alphas))
    with pytest.raises(ParameterError, match="measurement"):
        UncertaintyBox(measurement=("configured", "exact"))
    with pytest.raises(ParameterError, match="measurement"):
        UncertaintyBox(measurement="realistic")


def test_the_box_with_after_command_sampling_reads_a_filtered_force_before_the_command():
    """A filtered force is continuous: the realistic corner of an after-command axis reads it
    before the command (the period maps refuse a filter with after-command)."""
    after = AXIS.with_(force_sampling="after-command")
    got = apply_point(after, {"measurement": "realistic"})
    assert got.force_sampling == "before-command" and got.force_measurement == "antialias"


def test_the_inner_loop_remedy_restores_alpha_one_under_the_realistic_measurement():
    """The default at α = 1 under the realistic measurement is unstable with no environment;
    the gains restoring_gains proposes are stable, by the loop run sample by sample, at every
    stiffness of the signed range, and the configured gains are not."""
    from hiac_design.signoff.remedies import inner_loop_remedy, restoring_gains

    design = resolve(default_config())
    real = apply_point(AXIS, {"measurement": "realistic"})
    lo, hi = design.stiffness_range
    ks = np.geomspace(lo, hi, 5)
    assert max(_rho(loop_period_map(real.with_(Gm=float(k)), 1.0)) for k in ks) > 1.05
    Lp, Lv, rho = restoring_gains([real], alpha=1.0, stiffness=(lo, hi))
    assert Lp < AXIS.Lp and rho < 1
    ref = [_rho(loop_period_map(real.with_(Lp=Lp, Lv=Lv, Gm=float(k)), 1.0)) for k in ks]
    assert max(ref) == pytest.approx(rho, rel=1e-8) and max(ref) < 1
    remedy = inner_loop_remedy(design, [real], alpha=1.0, what="under that measurement")
    assert f"Lp = {Lp:.4g}" in remedy.text and f"Lv = {Lv:.4g}" in remedy.text
    # the change it names is the gains restoring_gains found, to the last digit
    assert dict(remedy.change) == {"inner_loop.Lp": Lp, "inner_loop.Lv": Lv}


# --- the robots read the same measurement -----------------------------------------------------

TABLE_II_LQR = {20.0: (17.48, 154.36, 48.95), 150.0: (12.27, 79.13, 38.13),
                1000.0: (4.90, 14.89, 8.84)}


@pytest.fixture(scope="module")
def arm():
    from hiac_design.robots import TwoLinkArm
    from hiac_design.robots.setup import RobotSetup

    setup = RobotSetup.of(TwoLinkArm(joint_coulomb_friction=0.0), start=(-0.9, 0.5))
    return setup, setup.axis_parameters()


def test_the_robot_reads_its_velocity_from_its_positions(arm):
    """ρ_robot of the arm with a backward-difference velocity (central differences on its
    runs) against the linear axis model with the same measurement at the arm's reduction:
    1e-2 relative at every cell of 3 environments x α in {0, 0.5, 0.95, 1}; at α = 1 the
    measured velocity takes both from about 1.44 to above 11, as the model says."""
    from hiac_design.robots.floquet import RobotLoop, robot_floquet

    setup, ap = arm
    al = np.array([0.0, 0.5, 0.95, 1.0])
    for vm in ("sample", "backward-difference"):
        a = AXIS.with_(velocity_measurement=vm)
        loop = RobotLoop.of(setup, a)
        assert loop.velocity_states == (vm != "sample")
        for k, (C, K, Kr) in TABLE_II_LQR.items():
            fl = robot_floquet(loop, stiffness=[k] * al.size, alphas=al,
                               targets=(1.0, C, K, Kr), route="fd")
            lin = evaluate_batch([a.with_(robot_inertia=ap.robot_inertia,
                                          inertia_estimate=ap.inertia_estimate,
                                          viscous_friction=ap.viscous_friction, Gm=k,
                                          Hd=1.0, Cd=C, Kd=K, Kd_ref=Kr)], al,
                                 horizon=0.5).spectral_radius[0]
            assert np.abs(fl.spectral_radius / lin - 1).max() < 1e-2, (vm, k)
            if vm == "sample":
                assert fl.spectral_radius[-1] < 1.5
            else:
                assert fl.spectral_radius[-1] > 11 and lin[-1] > 11


def test_the_robot_routes_under_a_measured_velocity(arm):
    """The algorithmic-differentiation route reads q̇ as a sample: refused by name with a
    measured velocity, and the robot's floquet picks central differences; a filtered force
    is refused by the robot runs (their sensor is the sample)."""
    from hiac_design.robots.floquet import RobotLoop, robot_floquet
    from hiac_design.robots.measure import robot_measurement

    setup, _ = arm
    a = AXIS.with_(velocity_measurement="backward-difference")
    loop = RobotLoop.of(setup, a)
    with pytest.raises(NotApplicableError, match="route"):
        robot_floquet(loop, stiffness=[150.0], alphas=[0.5],
                      targets=(1.0, *TABLE_II_LQR[150.0]), route="ad")
    fl = setup.floquet(a, alphas=[0.5], stiffness=[150.0], targets=(1.0, *TABLE_II_LQR[150.0]))
    assert fl.route.startswith("fd")
    filtered = AXIS.with_(force_measurement="antialias", force_antialias_cutoff=500.0)
    with pytest.raises(ParameterError, match="force_measurement"):
        robot_measurement(filtered)
    with pytest.raises(ParameterError, match="force_measurement"):
        setup.floquet(filtered, alphas=[0.5], stiffness=[150.0],
                      targets=(1.0, *TABLE_II_LQR[150.0]))
