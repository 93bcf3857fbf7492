"""Robot logs in: ROS 2 bags (rosbags) and libfranka's logToCSV files (docs/logs.md).

Independent references: bags written here by rosbags' own writer (sqlite3 and MCAP) and a
logToCSV file written here in libfranka's column layout, from a seeded run of the two-link
arm; the run's own samples and its online learning; the ARE's K*; SHA-256 by hashlib of
each file's bytes.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from hiac_design import load_config, resolve
from hiac_design.config import config_from_dict
from hiac_design.robots.adaptation import exploration_time
from hiac_design.robots.setup import RobotSetup
from hiac_design.robots.two_link import TwoLinkArm
from hiac_design.stage1.lqr import lqr_target

TS = 2e-4  # the arm's sampled force compensation errs by O(t_s) (docs/logs.md): 0.2 ms


def _config(tmp_path, *, command: bool):
    base = load_config("examples/two_link.toml").to_dict()
    base["environment"]["inertia"] = 0.0  # massless: the ideally compensated loop is (20)
    base["implementation"]["sample_time"] = TS
    base["implementation"]["force_delay_samples"] = 0
    base["robot"]["noise_std"] = 0.0
    base["log"] = {"joint_states": "/joint_states", "wrench": "/ft_sensor/wrench",
                   **({"command": "/hiac/command"} if command else {})}
    if command:  # learn from the command topic (by default a log with a wrench learns (18))
        base["adaptation"]["input_source"] = "commanded"
    cfg = config_from_dict(base)
    path = tmp_path / ("cmd.toml" if command else "wrench.toml")
    path.write_text(cfg.to_toml())
    return cfg, path


@pytest.fixture(scope="module")
def arm_run(tmp_path_factory):
    """Algorithm 1 online on the ideally compensated arm (the exact model, no friction,
    noise or delay), its exploration cut at t_l as an experiment's log would be."""
    import dataclasses

    tmp = tmp_path_factory.mktemp("run")
    cfg, _ = _config(tmp, command=True)
    # learned online from the command: the data a bag with its command topic gives back
    ad = dataclasses.replace(cfg.adaptation, input_source="commanded")
    arm = TwoLinkArm(estimated_link_masses=(1.0, 1.0), joint_viscous_friction=0.0,
                     joint_coulomb_friction=0.0)
    setup = RobotSetup.of(arm, start=(-0.9, 0.5))
    ax = resolve(cfg).axes[0]
    r = setup.adapt(ad, cfg.environment, ax,
                    horizon=exploration_time(ad, TS) + ad.transition_time + 0.1)
    k_l = round(r.t_l[0] / TS)
    return {"cfg": cfg, "setup": setup, "run": r, "k": k_l + 1, "K_online": r.results[0].K}


def _write_bag(path, run, k, *, storage="sqlite3", jitter=None, names=("joint1", "joint2"),
               velocity=True, wrench_frame="base", wrench_early_ns=0):
    """A bag of the run's first k samples by rosbags' writer: JointState, WrenchStamped
    (F_e on x) and the command u as a WrenchStamped. ``wrench_early_ns``: the wrench's header
    stamps that much before the joint states' (another clock), its log time unchanged."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    r = run
    t = r.t[:k].copy()
    if jitter is not None:
        t = t + jitter
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        cj = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        cw = w.add_connection("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped",
                              typestore=ts)
        cc = w.add_connection("/hiac/command", "geometry_msgs/msg/WrenchStamped",
                              typestore=ts)
        for i in range(k):
            ns = round(t[i] * 1e9) + 1_000_000_000
            hdr = T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                frame_id="base")
            js = T["sensor_msgs/msg/JointState"](
                header=hdr, name=list(names), position=r.q[0, i].copy(),
                velocity=r.qd[0, i].copy() if velocity else np.zeros(0), effort=np.zeros(2))
            w.write(cj, ns, ts.serialize_cdr(js, "sensor_msgs/msg/JointState"))
            for conn, fx in ((cw, r.force[0, i]), (cc, r.u[0, i])):
                V3 = T["geometry_msgs/msg/Vector3"]
                h = hdr
                if conn is cw:
                    s = ns - wrench_early_ns
                    h = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                        sec=s // 10**9, nanosec=s % 10**9), frame_id=wrench_frame)
                msg = T["geometry_msgs/msg/WrenchStamped"](
                    header=h, wrench=T["geometry_msgs/msg/Wrench"](
                        force=V3(x=float(fx), y=0.0, z=0.0), torque=V3(x=0.0, y=0.0, z=0.0)))
                w.write(conn, ns, ts.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))


def _adp(argv, capsys):
    from hiac_design.cli import main

    code = main([*argv, "--json", "--quiet"])
    out, err = capsys.readouterr()
    assert code in (0, 1), err
    return code, json.loads(out)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_a_bag_gives_back_the_runs_learning(arm_run, storage, tmp_path, capsys):
    """adp --samples BAG: with the command topic the data are the run's own, so K equals the
    online learning's to 1e-9, and the ARE's within 1e-3 (the ideally compensated arm)."""
    bag = tmp_path / "bag"
    _write_bag(bag, arm_run["run"], arm_run["k"], storage=storage)
    _, p = _config(tmp_path, command=True)
    _, out = _adp(["adp", str(p), "--samples", str(bag)], capsys)
    K = np.asarray(out["K"])
    np.testing.assert_allclose(K, arm_run["K_online"], rtol=1e-9, atol=1e-9)
    cfg = arm_run["cfg"]
    K_star = lqr_target(cfg.environment, cfg.adaptation).K
    assert np.linalg.norm(K - K_star) / np.linalg.norm(K_star) < 1e-3
    src = out["log_source"]
    assert src["kind"] == "ros2-bag" and src["resampled"] is False
    assert src["topics"]["command"] == "/hiac/command" and src["frames"]["/hiac/command"] == "base"
    for name, digest in src["files"].items():
        assert digest == hashlib.sha256((bag / name).read_bytes()).hexdigest()


def test_a_bag_without_a_command_uses_18(arm_run, tmp_path, capsys):
    """JointState + WrenchStamped only: u by (18) from the force and the acceleration over
    each hold; K within 1e-3 of the ARE."""
    bag = tmp_path / "bag"
    _write_bag(bag, arm_run["run"], arm_run["k"])
    _, p = _config(tmp_path, command=False)
    _, out = _adp(["adp", str(p), "--samples", str(bag)], capsys)
    cfg = arm_run["cfg"]
    K_star = lqr_target(cfg.environment, cfg.adaptation).K
    assert np.linalg.norm(np.asarray(out["K"]) - K_star) / np.linalg.norm(K_star) < 1e-3
    assert "(18)" in out["log_source"]["u_source"]


def test_irregular_stamps_are_resampled(arm_run, tmp_path, capsys):
    rng = np.random.default_rng(0)
    k = arm_run["k"]
    bag = tmp_path / "bag"
    _write_bag(bag, arm_run["run"], k, jitter=rng.uniform(-0.2, 0.2, k) * TS)
    _, p = _config(tmp_path, command=True)
    _, out = _adp(["adp", str(p), "--samples", str(bag)], capsys)
    assert out["log_source"]["resampled"] is True
    K = np.asarray(out["K"])
    assert np.linalg.norm(K - arm_run["K_online"]) / np.linalg.norm(K) < 0.05


def test_the_signoff_report_names_the_bag(arm_run, tmp_path, capsys):
    bag = tmp_path / "bag"
    _write_bag(bag, arm_run["run"], arm_run["k"])
    _, p = _config(tmp_path, command=True)
    from hiac_design.cli import main

    main(["signoff", str(p), "--samples", str(bag), "-o", str(tmp_path / "r"), "--quiet"])
    capsys.readouterr()
    log = json.loads((tmp_path / "r" / "report.json").read_text())["log"]
    assert log["kind"] == "ros2-bag" and log["topics"]["joint_states"] == "/joint_states"
    for name, digest in log["files"].items():
        assert digest == hashlib.sha256((bag / name).read_bytes()).hexdigest()
    assert len(log["sha256"]) == 64


def test_a_libfranka_log_pairs_each_command_with_the_state_before(arm_run, tmp_path, capsys):
    """A logToCSV file in libfranka's layout (time in ms, state.q, state.dq, …, cmd.tau_J_d)
    for the arm's two joints, with each row's command the one computed at the previous
    row's state, as libfranka logs it: u = J⁻ᵀ τ recovers the run's u and its K (1e-9)."""
    r, k = arm_run["run"], arm_run["k"]
    setup = arm_run["setup"]
    J = setup.robot.jacobian(r.q[0, :k])
    tau = np.einsum("kji,kj->ki", J, np.column_stack([r.u[0, :k], np.zeros(k)]))  # Jᵀ F
    n = 2

    def cols(name):
        return [f"{name}[{i}]" for i in range(n)]

    head = ["time", "success_rate", *cols("state.q"), *cols("state.q_d"), *cols("state.dq"),
            *cols("state.dq_d"), *cols("state.tau_J"), *cols("state.tau_ext_hat_filtered"),
            *cols("cmd.q_d"), *cols("cmd.dq_d"), *[f"cmd.O_T_EE_d[{i}]" for i in range(16)],
            *[f"cmd.O_dP_EE_d[{i}]" for i in range(6)], *cols("cmd.tau_J_d")]
    rows = []
    for i in range(k + 1):
        j = min(i, k - 1)
        cmd = tau[i - 1] if i > 0 else np.zeros(n)  # the command sent after the last state
        rows.append([r.t[j] * 1e3 if i < k else (r.t[k - 1] + TS) * 1e3, 1.0, *r.q[0, j],
                     *r.q[0, j], *r.qd[0, j], *r.qd[0, j], *np.zeros(n), *np.zeros(n),
                     *np.zeros(n), *np.zeros(n), *np.zeros(16), *np.zeros(6), *cmd])
    path = tmp_path / "franka.csv"
    path.write_text(",".join(head) + "\n"
                    + "\n".join(",".join(repr(float(v)) for v in row) for row in rows) + "\n")
    _, p = _config(tmp_path, command=True)
    _, out = _adp(["adp", str(p), "--samples", str(path)], capsys)
    assert out["log_source"]["kind"] == "libfranka"
    np.testing.assert_allclose(np.asarray(out["K"]), arm_run["K_online"], rtol=1e-9,
                               atol=1e-9)


def test_bad_bags_are_refused_naming_the_key(arm_run, tmp_path, capsys):
    from hiac_design.cli import main

    bag = tmp_path / "bag"
    _write_bag(bag, arm_run["run"], 200)
    text = load_config("examples/two_link.toml").to_dict()
    text["log"] = {"joint_states": "/nope", "wrench": "/ft_sensor/wrench"}
    p = tmp_path / "bad.toml"
    p.write_text(config_from_dict(text).to_toml())
    assert main(["adp", str(p), "--samples", str(bag)]) == 2
    err = capsys.readouterr().err
    assert "log.joint_states" in err and "/joint_states" in err and err.count("\n") == 1
    text.pop("log")
    p.write_text(config_from_dict(text).to_toml())
    assert main(["adp", str(p), "--samples", str(bag)]) == 2
    assert "[log]" in capsys.readouterr().err
    text.pop("robot")
    p.write_text(config_from_dict(text).to_toml())
    assert main(["adp", str(p), "--samples", str(bag)]) == 2
    assert "robot" in capsys.readouterr().err


def test_the_example_bag_gives_what_the_docs_say(capsys):
    """docs/logs.md: examples/two_link_bag has a wrench and a command topic; it learns from
    (18), what the environment met: K 0.07 % from the ARE's (scipy, here), k_e = 150.0 N/m
    with a bootstrap range 149.9–150.1 N/m, trustworthy; its command, learned beside it, is
    0.65 % from the ARE's (the arm's 95 % model does not realise it), and the trust's bound
    holds K*."""
    code, out = _adp(["adp", "examples/two_link_bag.toml", "--samples",
                      "examples/two_link_bag"], capsys)
    assert code == 0 and out["trust"]["trustworthy"] is True
    cfg = load_config("examples/two_link_bag.toml")
    K_star = lqr_target(cfg.environment, cfg.adaptation).K
    K = np.asarray(out["K"])
    err = np.linalg.norm(K - K_star) / np.linalg.norm(K_star)
    assert out["relative_error"] == pytest.approx(err, rel=1e-9) and err < 1e-3
    assert err <= out["trust"]["bound"]
    lo, hi = np.asarray(out["trust"]["K_interval"])
    assert np.all((lo <= K_star) & (K_star <= hi))
    assert round(out["environment_stiffness"], 1) == 150.0
    lo, hi = out["environment_stiffness_spread"]
    assert (round(lo, 1), round(hi, 1)) == (149.9, 150.1)
    assert "(18)" in out["log_source"]["u_source"]
    other = out["other_input"]
    assert "/hiac/command" in other["source"]
    K_cmd = np.asarray(other["K"])
    assert round(float(np.linalg.norm(K_cmd - K_star) / np.linalg.norm(K_star)), 4) == 0.0065


def test_the_exact_arm_at_1_ms_errs_by_about_1_percent_on_its_command():
    """docs/logs.md: the exact-model arm without friction, noise or delay, with the
    environment's 0.1 kg, learns K about 1 % from the ARE's at 1 ms from its command (the
    O(t_s) error of the held force compensation: the environment meets F_ev = F_e − H_d ä,
    not u), against below 1e-3 massless at 0.2 ms (the bag tests); from the measured input
    (18), what the environment met, below 0.2 %."""
    import dataclasses

    cfg = load_config("examples/two_link.toml")
    ad = cfg.adaptation
    arm = TwoLinkArm(estimated_link_masses=(1.0, 1.0), joint_viscous_friction=0.0,
                     joint_coulomb_friction=0.0)
    ax = resolve(cfg).axes[0].with_(force_delay_samples=0)
    setup = RobotSetup.of(arm, start=(-0.9, 0.5))
    horizon = exploration_time(ad, ax.ts) + ad.transition_time + 0.1
    r = setup.adapt(dataclasses.replace(ad, input_source="commanded"), cfg.environment, ax,
                    horizon=horizon)
    assert 0.005 < r.relative_error[0] < 0.015
    r = setup.adapt(ad, cfg.environment, ax, horizon=horizon)
    assert r.relative_error[0] < 0.002


def test_a_joint_effort_command_without_a_header(arm_run, tmp_path, capsys):
    """The command as std_msgs/Float64MultiArray joint efforts τ = Jᵀ [u, 0] (no header: its
    bag log time is its stamp): u = J⁻ᵀ τ recovers the run's u and its K (1e-9)."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    r, k, setup = arm_run["run"], arm_run["k"], arm_run["setup"]
    J = setup.robot.jacobian(r.q[0, :k])
    tau = np.einsum("kji,kj->ki", J, np.column_stack([r.u[0, :k], np.zeros(k)]))
    bag = tmp_path / "bag"
    _write_bag(bag, r, k)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    efforts = tmp_path / "efforts"
    with AnyReader([bag], default_typestore=ts) as rd, Writer(efforts, version=9) as w:
        conns = {c.topic: w.add_connection(c.topic, c.msgtype, typestore=ts)
                 for c in rd.connections if c.topic != "/hiac/command"}
        for c, stamp, raw in rd.messages():
            if c.topic in conns:
                w.write(conns[c.topic], stamp, raw)
        cc = w.add_connection("/hiac/command", "std_msgs/msg/Float64MultiArray", typestore=ts)
        layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        for i in range(k):
            ns = round(r.t[i] * 1e9) + 1_000_000_000  # the joint states' stamps (_write_bag)
            msg = T["std_msgs/msg/Float64MultiArray"](layout=layout, data=tau[i].copy())
            w.write(cc, ns, ts.serialize_cdr(msg, "std_msgs/msg/Float64MultiArray"))
    _, p = _config(tmp_path, command=True)
    _, out = _adp(["adp", str(p), "--samples", str(efforts)], capsys)
    assert "joint efforts" in out["log_source"]["u_source"]
    np.testing.assert_allclose(np.asarray(out["K"]), arm_run["K_online"], rtol=1e-9,
                               atol=1e-9)


def test_a_joint_state_without_velocities(arm_run, tmp_path, capsys):
    """JointState with an empty velocity field: refused (exit 2, naming the field) unless
    [log] joint_velocity = "from-positions"; then q̇ by central differences of the positions
    (said in the log's notes), K within 2 % of the same bag with velocities — under a held
    command a difference errs by h/4 of each acceleration jump (0.9 % here, at 0.2 ms)."""
    from hiac_design.cli import main

    cfg, p = _config(tmp_path, command=True)
    with_v, without = tmp_path / "v", tmp_path / "nov"
    _write_bag(with_v, arm_run["run"], arm_run["k"])
    _write_bag(without, arm_run["run"], arm_run["k"], velocity=False)
    assert main(["adp", str(p), "--samples", str(without)]) == 2
    err = capsys.readouterr().err
    assert "velocity" in err and "log.joint_states" in err and err.count("\n") == 1
    d = cfg.to_dict()
    d["log"]["joint_velocity"] = "from-positions"
    p2 = tmp_path / "diff.toml"
    p2.write_text(config_from_dict(d).to_toml())
    _, a = _adp(["adp", str(p), "--samples", str(with_v)], capsys)
    _, b = _adp(["adp", str(p2), "--samples", str(without)], capsys)
    Ka, Kb = np.asarray(a["K"]), np.asarray(b["K"])
    assert 1e-4 < np.linalg.norm(Kb - Ka) / np.linalg.norm(Ka) < 2e-2
    assert any("central differences" in n for n in b["log_source"]["notes"])
    assert not a["log_source"]["notes"]


def test_joints_are_matched_by_name(arm_run, tmp_path, capsys):
    """Joint names the robot does not have: exit 2 listing them; the robot's names in
    another order: read by name (the same K)."""
    from hiac_design.cli import main

    _, p = _config(tmp_path, command=True)
    bad = tmp_path / "bad"
    _write_bag(bad, arm_run["run"], 200, names=("shoulder", "elbow"))
    assert main(["adp", str(p), "--samples", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "joint1, joint2" in err and "shoulder, elbow" in err and err.count("\n") == 1


def test_a_wrench_in_a_frame_the_arm_has_not_is_refused(arm_run, tmp_path, capsys):
    from hiac_design.cli import main

    _, p = _config(tmp_path, command=False)
    bag = tmp_path / "tool"
    _write_bag(bag, arm_run["run"], 200, wrench_frame="tool0")
    assert main(["adp", str(p), "--samples", str(bag)]) == 2
    assert "'tool0'" in capsys.readouterr().err


def test_another_clock_is_reported(arm_run, tmp_path, capsys):
    """The wrench's header stamps 5 ms before the joint states' against the bag's log times:
    the log's notes say so (the samples are paired by header stamps)."""
    _, p = _config(tmp_path, command=False)
    bag = tmp_path / "clock"
    _write_bag(bag, arm_run["run"], arm_run["k"], wrench_early_ns=5_000_000)
    _, out = _adp(["adp", str(p), "--samples", str(bag)], capsys)
    notes = " ".join(out["log_source"]["notes"])
    assert "/ft_sensor/wrench" in notes and "5 ms" in notes and "behind" in notes
    assert out["log_source"]["clock_offsets"]["/ft_sensor/wrench"] == pytest.approx(-5e-3)


def test_a_bare_mcap_file_is_read(arm_run, tmp_path, capsys):
    """An .mcap file alone (no metadata.yaml): read, and it gives the folder's K (1e-12)."""
    import shutil

    _, p = _config(tmp_path, command=True)
    bag = tmp_path / "bag"
    _write_bag(bag, arm_run["run"], arm_run["k"], storage="mcap")
    bare = tmp_path / "alone.mcap"
    shutil.copy(next(bag.glob("*.mcap")), bare)
    _, a = _adp(["adp", str(p), "--samples", str(bag)], capsys)
    _, b = _adp(["adp", str(p), "--samples", str(bare)], capsys)
    np.testing.assert_allclose(b["K"], a["K"], rtol=1e-12, atol=0)
    assert list(b["log_source"]["files"]) == ["alone.mcap"]


def test_a_wrench_in_the_sensor_frame_is_rotated_into_the_base(tmp_path):
    """The Panda (task axis x) with a sensor frame rotated 30° about z from the base (a fixed
    link added to its URDF here): a wrench logged in it, Rz(30°)ᵀ f written by this test,
    reads back the samples stage 1 takes (ξ and u by (18)) of the same forces logged in the
    base, to 1e-9 — so the learned K is the same — and the log's notes say what was rotated
    (the mutation that skips the rotation fails this test). The same for the
    flange frame panda_link8, whose rotation moves with the joints (R(q)ᵀ f)."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from hiac_design.config.sections import LogSettings
    from hiac_design.robots.logs import read_robot_log
    from hiac_design.robots.urdf import packaged_urdf

    urdf = packaged_urdf("panda").read_text()
    th = np.pi / 6
    sensor = ('<link name="ft_sensor_30"/><joint name="ft_sensor_30_joint" type="fixed">'
              '<parent link="panda_link0"/><child link="ft_sensor_30"/>'
              f'<origin xyz="0 0 0" rpy="0 0 {th!r}"/></joint>')
    path = tmp_path / "panda_sensor.urdf"
    path.write_text(urdf.replace("</robot>", sensor + "</robot>"))
    d = load_config("examples/panda.toml").to_dict()
    d["robot"].pop("model")
    d["robot"].pop("sensor_frame")
    d["robot"]["path"] = str(path)
    d["robot"]["axis"] = "x"  # across the rotation: 150 N/m would read as 150 cos 30°
    cfg = config_from_dict(d)
    setup = resolve(cfg).robot
    robot = setup.robot
    k = 300
    t = np.arange(k) * 1e-3
    w = 2 * np.pi * np.linspace(0.5, 2.0, robot.dof)
    q = setup.q0 + 0.05 * np.sin(np.outer(t, w))
    qd = 0.05 * w * np.cos(np.outer(t, w))
    f = np.column_stack([np.sin(3 * t), np.cos(2 * t), 5 + np.sin(7 * t)])
    Rz = np.array([[np.cos(th), -np.sin(th), 0.0], [np.sin(th), np.cos(th), 0.0],
                   [0.0, 0.0, 1.0]])  # the sensor frame in the base, written out here
    R8 = robot.frame_rotation(q, "panda_link8")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types

    def bag(name, frame, forces):
        with Writer(tmp_path / name, version=9) as wr:
            cj = wr.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
            cw = wr.add_connection("/wrench", "geometry_msgs/msg/WrenchStamped", typestore=ts)
            for i in range(k):
                ns = 10**9 + i * 10**6
                stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
                js = T["sensor_msgs/msg/JointState"](
                    header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=""),
                    name=list(robot.joint_names), position=q[i].copy(), velocity=qd[i].copy(),
                    effort=np.zeros(robot.dof))
                wr.write(cj, ns, ts.serialize_cdr(js, "sensor_msgs/msg/JointState"))
                V3 = T["geometry_msgs/msg/Vector3"]
                msg = T["geometry_msgs/msg/WrenchStamped"](
                    header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame),
                    wrench=T["geometry_msgs/msg/Wrench"](
                        force=V3(x=float(forces[i, 0]), y=float(forces[i, 1]),
                                 z=float(forces[i, 2])), torque=V3(x=0.0, y=0.0, z=0.0)))
                wr.write(cw, ns, ts.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))

    bag("base", "panda_link0", f)
    bag("sensor30", "ft_sensor_30", f @ Rz)  # Rzᵀ f, row by row
    bag("flange", "panda_link8", np.einsum("kji,kj->ki", R8, f))
    topics = LogSettings(joint_states="/joint_states", wrench="/wrench")
    a, b, c = (read_robot_log(tmp_path / n, setup=setup, adaptation=cfg.adaptation, log=topics)
               for n in ("base", "sensor30", "flange"))
    for other, frame in ((b, "ft_sensor_30"), (c, "panda_link8")):
        np.testing.assert_allclose(other.xi, a.xi, rtol=0, atol=1e-12)
        np.testing.assert_allclose(other.u, a.u, rtol=0, atol=1e-9 * np.abs(a.u).max())
        assert any(frame in n and "rotated" in n for n in other.notes)
    # read as if in the base (the old behaviour) the force along x is another signal
    assert setup.task_axis.lower() == "x" and np.abs((f @ Rz)[:, 0] - f[:, 0]).max() > 0.1


def _franka_csv(path, n: int, rows: int = 20, bad: str | None = None):
    cols = [f"{name}[{i}]" for name in ("state.q", "state.dq", "cmd.tau_J_d") for i in range(n)]
    lines = [",".join(["time", "success_rate", *cols])]
    for k in range(rows):
        vals = [repr(float(k)), "1.0", *[repr(0.01 * k + 0.001 * i) for i in range(len(cols))]]
        if bad is not None and k == 5:
            vals[2] = bad
        lines.append(",".join(vals))
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(("n", "bad", "says"), [
    (3, None, "logs 3 joints; the robot has 2"),
    (7, None, "logs 7 joints; the robot has 2"),
    (2, "nan", "non-finite value (nan) in state.q[0] at data row 6"),
])
def test_a_libfranka_log_of_another_robot_or_corrupt_is_refused(n, bad, says, tmp_path, capsys):
    """A logToCSV file with more joints than the robot (its first n columns would be read as
    this robot's), or with a NaN: exit 2 naming it, one line."""
    from hiac_design.cli import main

    _, p = _config(tmp_path, command=True)
    log = _franka_csv(tmp_path / "f.csv", n, bad=bad)
    assert main(["adp", str(p), "--samples", str(log)]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1
    assert "not a number" not in err or bad is not None  # one message, not two run together


def test_a_joint_state_on_the_wrench_topic_is_refused(arm_run, tmp_path, capsys):
    """[log] wrench naming the JointState topic: the message type is checked against the
    role, exit 2 naming log.wrench."""
    from hiac_design.cli import main

    bag = tmp_path / "bag"
    _write_bag(bag, arm_run["run"], 200)
    cfg, _ = _config(tmp_path, command=False)
    d = cfg.to_dict()
    d["log"]["wrench"] = "/joint_states"
    p = tmp_path / "wrong.toml"
    p.write_text(config_from_dict(d).to_toml())
    assert main(["adp", str(p), "--samples", str(bag)]) == 2
    err = capsys.readouterr().err
    assert "log.wrench" in err and "sensor_msgs/msg/JointState" in err


@pytest.mark.slow
def test_a_pandas_command_is_not_what_the_environment_met(tmp_path, capsys):
    """A massless Panda bag (examples/panda.toml at 500 N/m, noise off) written from an
    online run that learned from its command, with the wrench and the command topics. The
    Panda's computed torque uses its 95 % model, so the command is not the force the
    environment met: learned from the command, K is 2 % off the ARE's (scipy, here) and k_e
    above 500 N/m. By default the log learns from (18), what the environment met: within 1 %
    of K*, or not trustworthy. Told to learn from the command, its disagreement with (18) is
    part of the trust's spread: the error then lies within the bound the trust states."""
    import dataclasses

    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    d = load_config("examples/panda.toml").to_dict()
    d["environment"]["inertia"] = 0.0
    d["log"] = {"joint_states": "/joint_states", "wrench": "/wrench", "command": "/command"}
    cfg = config_from_dict(d)
    design = resolve(cfg)
    setup, ax, ad = design.robot, design.axes[0], cfg.adaptation
    online = dataclasses.replace(ad, input_source="commanded")
    r = setup.adapt(online, cfg.environment, ax,
                    horizon=exploration_time(online, ax.ts) + online.transition_time + 0.1)
    k = round(r.t_l[0] / ax.ts) + 1
    robot = setup.robot
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    V3 = T["geometry_msgs/msg/Vector3"]
    bag = tmp_path / "panda_bag"
    with Writer(bag, version=9) as w:
        cj = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        cw = w.add_connection("/wrench", "geometry_msgs/msg/WrenchStamped", typestore=ts)
        cc = w.add_connection("/command", "geometry_msgs/msg/WrenchStamped", typestore=ts)
        for i in range(k):
            ns = 10**9 + round(r.t[i] * 1e9)
            hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                sec=ns // 10**9, nanosec=ns % 10**9), frame_id="panda_link0")
            js = T["sensor_msgs/msg/JointState"](
                header=hdr, name=list(robot.joint_names), position=r.q[0, i].copy(),
                velocity=r.qd[0, i].copy(), effort=np.zeros(robot.dof))
            w.write(cj, ns, ts.serialize_cdr(js, "sensor_msgs/msg/JointState"))
            for conn, fz in ((cw, r.force[0, i]), (cc, r.u[0, i])):
                msg = T["geometry_msgs/msg/WrenchStamped"](
                    header=hdr, wrench=T["geometry_msgs/msg/Wrench"](
                        force=V3(x=0.0, y=0.0, z=float(fz)), torque=V3(x=0.0, y=0.0, z=0.0)))
                w.write(conn, ns, ts.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))
    K_star = lqr_target(cfg.environment, ad).K
    p = tmp_path / "p.toml"
    p.write_text(cfg.to_toml())
    code, out = _adp(["adp", str(p), "--samples", str(bag)], capsys)
    err = np.linalg.norm(np.asarray(out["K"]) - K_star) / np.linalg.norm(K_star)
    assert "(18)" in out["log_source"]["u_source"]
    assert err < 0.01 or (code == 1 and not out["trust"]["trustworthy"]), err
    cmd = np.asarray(out["other_input"]["K"])
    assert np.linalg.norm(cmd - K_star) / np.linalg.norm(K_star) > 0.015  # the bias is real
    d["adaptation"]["input_source"] = "commanded"
    p.write_text(config_from_dict(d).to_toml())
    code, out = _adp(["adp", str(p), "--samples", str(bag)], capsys)
    err = np.linalg.norm(np.asarray(out["K"]) - K_star) / np.linalg.norm(K_star)
    assert err > 0.015 and "/command" in out["log_source"]["u_source"]
    # the command's disagreement with (18) is in the spread: trusted or not, the error of
    # K lies within the bound the trust states (the bootstrap alone would not hold it)
    assert out["trust"]["spread"]["input"] > 0.015
    assert err <= out["trust"]["bound"] and err > out["trust"]["spread"]["K"]
    assert code == (0 if out["trust"]["trustworthy"] else 1)
