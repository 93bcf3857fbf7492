"""Write examples/two_link_bag/: a ROS 2 bag (sqlite3) of Algorithm 1's exploration on the
two-link arm of examples/two_link_bag.toml, by rosbags' own writer.

The seeded run is the toolbox's (``RobotSetup.adapt``); the bag holds its first t_l seconds
(the exploration, as an experiment would log it): ``/joint_states`` (sensor_msgs/JointState,
the arm's two joints), ``/ft_sensor/wrench`` (geometry_msgs/WrenchStamped, F_e on x, frame
"base") and ``/hiac/command`` (stage 1's input u as a WrenchStamped on x).

    python examples/make_bag.py
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from hiac_design import load_config, resolve
from hiac_design.design import robot_of
from hiac_design.robots.adaptation import exploration_time

HERE = Path(__file__).resolve().parent
OUT = HERE / "two_link_bag"


def main() -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    cfg = load_config(HERE / "two_link_bag.toml")
    ad, ax = cfg.adaptation, resolve(cfg).axes[0]
    setup = robot_of(cfg.robot)
    r = setup.adapt(ad, cfg.environment, ax,
                    horizon=exploration_time(ad, ax.ts) + ad.transition_time + 0.1)
    k = round(r.t_l[0] / ax.ts) + 1  # the exploration, up to and including t_l
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    if OUT.exists():
        shutil.rmtree(OUT)
    with Writer(OUT, version=9) as w:
        cj = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        cw = w.add_connection("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped",
                              typestore=ts)
        cc = w.add_connection("/hiac/command", "geometry_msgs/msg/WrenchStamped", typestore=ts)
        V3 = T["geometry_msgs/msg/Vector3"]
        for i in range(k):
            ns = round(r.t[i] * 1e9) + 1_700_000_000 * 10**9  # a wall-clock epoch
            hdr = T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                frame_id="base")
            js = T["sensor_msgs/msg/JointState"](
                header=hdr, name=["joint1", "joint2"], position=r.q[0, i].copy(),
                velocity=r.qd[0, i].copy(), effort=np.zeros(2))
            w.write(cj, ns, ts.serialize_cdr(js, "sensor_msgs/msg/JointState"))
            for conn, fx in ((cw, r.force[0, i]), (cc, r.u[0, i])):
                msg = T["geometry_msgs/msg/WrenchStamped"](
                    header=hdr, wrench=T["geometry_msgs/msg/Wrench"](
                        force=V3(x=float(fx), y=0.0, z=0.0), torque=V3(x=0.0, y=0.0, z=0.0)))
                w.write(conn, ns, ts.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))
    print(f"wrote {OUT} ({k} samples, online K = {r.results[0].K[0]})")


if __name__ == "__main__":
    main()
