"""ros2_controllers' admittance_controller as its rule runs ([controller] kind =
"ros2-admittance"; docs/controllers.md).

The independent reference is written here, sample by sample in plain floats, from
``admittance_rule_impl.hpp`` (ros2_controllers 94e74de3, ``calculate_admittance_rule``) and
``admittance_controller.cpp`` (``update_and_write_commands``): the stiffness on the measured
offset of the sensor frame from its reference, the damping on the admittance velocity, the
Cartesian acceleration through the damped pseudo-inverse (JᵀJ + αI)⁻¹Jᵀ (J = 1 on the
axis), ``joint_damping`` on the joint velocity, ``joint_vel += acc dt; joint_pos +=
joint_vel dt``, the command written being the reference plus the *updated* offset, the
exponential filter y = a F + (1 − a) y from zero, and a joint loop downstream with no −F̂.
Its plant is the exact zero-order hold of (m + H_m) ẍ = u − (C_m + b) ẋ − G_m x, built here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from hiac_design import load_config, resolve
from hiac_design.stage2.implementation import evaluate, simulate_loop, spectral_radius_batch

EXAMPLE = "examples/ros2_admittance.toml"


def _axis(**changes):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    a = resolve(load_config(root / EXAMPLE)).axes[0]
    assert a.controller == "ros2-admittance" and a.joint_damping == 5.0
    return a.with_(**changes)


CASES = {
    "example, PD downstream": {},
    "inverse dynamics, no delay, no filter, stiff": {
        "downstream": "inverse-dynamics", "force_delay_samples": 0, "force_filter": 1.0,
        "joint_damping": 0.0,
        "pinv_factor": 1.0, "Gm": 1000.0},
    "soft joint loop, delay 3, filter 0.2": {
        "Lp": 100.0, "Lv": 20.0, "force_delay_samples": 3, "force_filter": 0.2, "Gm": 20.0,
        "pinv_factor": 1.0 / 1.1, "joint_damping": 2.0},
    "backward-difference velocity": {
        "velocity_measurement": "backward-difference", "force_delay_samples": 1, "Gm": 400.0},
}


class Rule:
    """The controller and the robot's axis, one update at a time (see the module notes)."""

    def __init__(self, a):
        self.a = a
        Mt = a.m + a.Hm
        G = np.array([[0.0, 1.0, 0.0], [-a.Gm / Mt, -(a.Cm + a.b) / Mt, 1.0 / Mt],
                      [0.0, 0.0, 0.0]])
        E = sla.expm(G * a.ts)
        self.Ad, self.Bd = E[:2, :2], E[:2, 2]

    def reference(self, z, power):
        a = self.a
        return float(a.Vr @ np.linalg.matrix_power(a.Ur, power) @ z)

    def force(self, x, xdot, u):
        a = self.a
        acc = (u - (a.Cm + a.b) * xdot - a.Gm * x) / (a.m + a.Hm)
        return -(a.Hm * acc + a.Cm * xdot + a.Gm * x)

    def update(self, s, z):
        """One controller-manager cycle: read, rule, write, and the plant over t_s."""
        a, h = self.a, self.a.ts
        Fe = self.force(s["x"], s["xdot"], s["u"])  # the sensor at t_k, the last input
        line = [Fe, *s["line"]]
        F = line[a.d]
        y = a.force_filter * F + (1.0 - a.force_filter) * s["y"]
        x = s["x"]
        v = s["xdot"]
        if a.velocity_measurement == "backward-difference":
            v = (x - s["x_last"]) / h
        x0, x0d, x0dd = (self.reference(z, k) for k in (0, 1, 2))
        X = x - x0  # the measured offset of the sensor frame from its reference
        Xddot = (y - a.Cd * s["vel"] - a.Kd * X) / a.Hd
        joint_acc = a.pinv_factor * Xddot - a.joint_damping * s["vel"]
        vel = s["vel"] + joint_acc * h
        pos = s["pos"] + vel * h
        u = a.mhat * (a.Lp * (x0 + pos - x) + a.Lv * (x0d + vel - v))
        if a.downstream == "inverse-dynamics":
            u += a.mhat * (x0dd + joint_acc)
        nxt = self.Ad @ np.array([s["x"], s["xdot"]]) + self.Bd * u
        return {"x": float(nxt[0]), "xdot": float(nxt[1]), "u": u, "line": line[:a.d],
                "y": y, "pos": pos, "vel": vel, "x_last": x}

    KEYS = ("x", "xdot", "u", "y", "pos", "vel", "x_last")

    def pack(self, s):
        return np.array([s[k] for k in self.KEYS] + list(s["line"]))

    def unpack(self, v):
        s = dict(zip(self.KEYS, v[:7], strict=True))
        s["line"] = list(v[7:])
        return s

    def period_map(self):
        """The N-update map of the homogeneous loop (x0 = 0), column by column."""
        a = self.a
        n = 7 + a.d
        z = np.zeros(a.Ur.shape[0])
        cols = []
        for j in range(n):
            s = self.unpack(np.eye(n)[j])
            for _ in range(a.N):
                s = self.update(s, z)
            cols.append(self.pack(s))
        return np.array(cols).T

    def J2(self, horizon):
        """J2 from rest at x_init (the line at the force at rest, the filter from zero, the
        offset zero), against the ideal trajectory of the same run."""
        a = self.a
        K = round(horizon / a.ts)
        x_ref = simulate_loop(a, 1.0, horizon=horizon).x_ref  # (38): not the controller
        rest = self.force(a.x_init, 0.0, 0.0)
        s = {"x": a.x_init, "xdot": 0.0, "u": 0.0, "line": [rest] * a.d, "y": 0.0,
             "pos": 0.0, "vel": 0.0, "x_last": a.x_init}
        z = np.array(a.z0, dtype=float)
        Ez = sla.expm(a.Ur * a.ts)
        J = 0.0
        for k in range(K):
            J += 0.5 * a.ts * (s["x"] - x_ref[k]) ** 2
            s = self.update(s, z)
            z = Ez @ z
        return J


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_the_model_is_the_rule_as_written(case):
    """ρ per period and J2 of the implementation model with kind = "ros2-admittance"
    against the rule written out here: 1e-9 relative."""
    a = _axis(**CASES[case])
    ref = Rule(a)
    rho_ref = float(np.max(np.abs(np.linalg.eigvals(ref.period_map()))))
    rho = float(spectral_radius_batch([a], [1.0])[0, 0])
    assert abs(rho / rho_ref - 1) < 1e-9, (rho, rho_ref)
    J = evaluate(a, 1.0, horizon=0.3).J2
    assert abs(J / ref.J2(0.3) - 1) < 1e-9


def test_the_example_differs_from_the_hiac_loop(tmp_path, capsys):
    """examples/ros2_admittance.toml signs the admittance rule as written (its defaults:
    joint_damping 5, kinematics.alpha 0.01); the largest ρ over 20–1000 N/m (41
    environments) is the rule's, equal to the rule written here, and differs from the HIAC
    α = 1 loop's 0.9306 (the same file with kind = "hiac")."""
    from pathlib import Path

    from hiac_design.cli import main

    root = Path(__file__).resolve().parents[1]
    ks = np.linspace(20.0, 1000.0, 41)

    def largest(path):
        assert main(["cost", str(path), "--alpha", "1", "--environment-stiffness",
                     "20:1000:41", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        return out, [e["spectral_radius"] for e in out["environments"]]

    text = (root / EXAMPLE).read_text()
    assert 'kind = "ros2-admittance"' in text
    hiac = tmp_path / "hiac.toml"
    hiac.write_text(text.replace('kind = "ros2-admittance"', 'kind = "hiac"'))
    out, rho_hiac = largest(hiac)
    assert "controller" not in out["conventions"] and round(max(rho_hiac), 4) == 0.9306
    out, rule = largest(root / EXAMPLE)
    assert out["conventions"]["controller"] == {
        "kind": "ros2-admittance", "downstream": "pd", "joint_damping": 5.0,
        "pinv_factor": pytest.approx(1 / 1.01, rel=1e-12)}
    a = _axis()
    mine = [float(np.max(np.abs(np.linalg.eigvals(Rule(a.with_(Gm=float(k))).period_map()))))
            for k in ks[::10]]
    assert np.allclose(rule[::10], mine, rtol=1e-9, atol=0)
    # 0.9432 (docs/controllers.md) is at 20 N/m, ks[0]: a point the rule written here checks
    assert np.argmax(rule) == 0 and round(max(rule), 4) == 0.9432
    assert abs(max(rule) - max(rho_hiac)) > 5e-3


def test_the_rule_refuses_what_it_does_not_run():
    """α other than 1, an explicit-Euler rule, the RK4 plant: refused by name."""
    from hiac_design import ParameterError, default_config
    from hiac_design.config.controller import ControllerSettings

    cfg = default_config().replace(controller=ControllerSettings(kind="ros2-admittance"))
    with pytest.raises(ParameterError, match="duty_cycle"):
        resolve(cfg)
    with pytest.raises(ParameterError, match="--alpha"):
        resolve(cfg, alpha=0.5)
    a = _axis()
    with pytest.raises(ParameterError, match="integrator"):
        a.with_(desired_integrator="explicit-euler")
    with pytest.raises(ParameterError, match="plant"):
        a.with_(plant="rk4")
    with pytest.raises(ParameterError, match="joint_damping"):
        a.with_(joint_damping=-1.0)
    with pytest.raises(ParameterError, match="kind"):
        ControllerSettings(kind="admittance")


def test_the_controllers_own_file_is_what_is_signed(tmp_path, capsys):
    """[controller] parameters = ros2_controllers' test_params.yaml, node
    test_admittance_controller: the task axis z's M = 7.7, ζ = 2.828427, K = 214.3, its
    kinematics.alpha 0.0005 and filter 0.005 (joint_damping the controller's default 5) are
    the loop signed; a [target] that differs is refused; exporting onto the same file
    changes nothing."""
    from pathlib import Path

    from hiac_design import ParameterError
    from hiac_design.cli import main
    from hiac_design.config import config_from_dict
    from hiac_design.signoff.controllers import controller_context, export_file
    from hiac_design.signoff.export import gains

    base = Path(__file__).resolve().parent / "data" / "ros2_test_params.yaml"
    data = load_config(Path(__file__).resolve().parents[1] / EXAMPLE).to_dict()
    data.pop("target")
    data["implementation"].pop("force_filter")
    data["controller"] = {"kind": "ros2-admittance", "parameters": str(base),
                          "node": "test_admittance_controller"}
    d = resolve(config_from_dict(data))
    a = d.axes[0]
    M, zeta, K = 7.7, 2.828427, 214.3
    assert (a.Hd, a.Kd, a.Kd_ref) == (M, K, K)
    assert a.Cd == pytest.approx(2 * zeta * np.sqrt(M * K), rel=1e-14)
    assert (a.force_filter, a.joint_damping) == (0.005, 5.0)
    assert a.pinv_factor == pytest.approx(1 / 1.0005, rel=1e-14)
    ref = Rule(a)
    assert float(spectral_radius_batch([a], [1.0])[0, 0]) == pytest.approx(
        float(np.max(np.abs(np.linalg.eigvals(ref.period_map())))), rel=1e-9)
    wrong = {**data, "target": {"inertia": 5.0, "damping": 1.0, "stiffness": 200.0,
                                "reference_stiffness": 200.0}}
    with pytest.raises(ParameterError, match=r"controller\.parameters"):
        resolve(config_from_dict(wrong)).target  # noqa: B018
    diff: list = []
    export_file("ros2-admittance", {**gains(d), "verdict": None, "signed_off": False},
                controller_context(d), base=str(base), node_name="test_admittance_controller",
                diff=diff)
    changed = [ln for ln in diff[0].splitlines()[2:] if ln[:1] in "+-" and
               not ln.startswith("+#")]
    assert changed == [], changed
    # a file that is not one is refused by name
    bad = tmp_path / "bad.toml"
    bad.write_text('[controller]\nkind = "ros2-admittance"\nparameters = "nowhere.yaml"\n')
    assert main(["cost", str(bad), "--alpha", "1"]) == 2
    assert "controller.parameters" in capsys.readouterr().err


def test_the_pseudo_inverse_gain_is_kinematics_interface_kdls_at_the_sensor_frame():
    """On the Panda the rule's Cartesian acceleration goes to the joints through
    kinematics_interface_kdl's damped inverse (JᵀJ + αI)⁻¹Jᵀ of the full 6 x 7 Jacobian at the
    sensor frame (panda_link8), not the 3-row one at the tool: the gain along z computed here
    with Pinocchio from the URDF, as KDL does it (the Jacobian at the link's origin in the
    base's axes, the inverse of the damped normal matrix), equals the axis model's to 1e-9."""
    import pinocchio as pin

    from hiac_design import load_config, resolve
    from hiac_design.robots.urdf import packaged_urdf

    root = Path(__file__).resolve().parents[1]
    design = resolve(load_config(root / "examples" / "panda.toml"),
                     overrides={"controller.kind": "ros2-admittance",
                                "switching.duty_cycle": 1.0})
    alpha = design.controller_rule["alpha"]
    model = pin.buildModelFromUrdf(str(packaged_urdf("panda")))
    data = model.createData()
    q = np.zeros(model.nq)
    q[:7] = design.robot.q0
    J = pin.computeFrameJacobian(model, data, q, model.getFrameId("panda_link8"),
                                 pin.LOCAL_WORLD_ALIGNED)[:, :7]  # the 7 joints it drives
    Jinv = np.linalg.inv(J.T @ J + alpha * np.eye(7)) @ J.T
    kdl = float((J @ Jinv)[2, 2])
    assert design.axes[0].pinv_factor == pytest.approx(kdl, abs=1e-9)
    assert 0.6 < kdl < 0.7  # the 3-row tool Jacobian's gain (0.84) is not the controller's
    assert "panda_link8" in design.controller_rule["pinv_from"]
    # the plugin computes its Jacobian at every update: every pose of the task has its own
    # gain, the one the sign-off's per-pose models and the robot's period map there run
    poses = design.robot_poses.poses
    gains = []
    for pose in poses:
        q[:7] = pose.q0
        J = pin.computeFrameJacobian(model, data, q, model.getFrameId("panda_link8"),
                                     pin.LOCAL_WORLD_ALIGNED)[:, :7]
        kdl = float((J @ np.linalg.inv(J.T @ J + alpha * np.eye(7)) @ J.T)[2, 2])
        got = design.controller.spec.pose_changes(design, pose.q0)["pinv_factor"]
        assert got == pytest.approx(kdl, abs=1e-9)
        gains.append(got)
    assert len(poses) >= 2 and max(gains) - min(gains) > 1e-3, gains  # not the start's alone
    # the rule runs on every task axis: each has its own gain, the diagonal entry of its row
    # (x, y besides z here; rx, ry, rz too with task = "pose"), at every pose
    for keys, rows in (({}, (0, 1, 2)), ({"robot.task": "pose"}, range(6))):
        d = resolve(design.config.with_keys(keys)) if keys else design
        for pose in poses[::2]:
            q[:7] = pose.q0
            J = pin.computeFrameJacobian(model, data, q, model.getFrameId("panda_link8"),
                                         pin.LOCAL_WORLD_ALIGNED)[:, :7]
            P = J @ np.linalg.inv(J.T @ J + alpha * np.eye(7)) @ J.T
            others = d.controller.spec.other_axes(d.controller, d.robot, q=pose.q0,
                                                  sensor_frame="panda_link8")
            for i in rows:
                if i != 2:
                    assert others[i]["pinv_factor"] == pytest.approx(P[i, i], abs=1e-9)
                    assert others[i]["selected"] is False and "Hd" not in others[i]
        assert d.robot.other_axes == d.controller.spec.other_axes(
            d.controller, d.robot, sensor_frame="panda_link8")  # the start pose's
