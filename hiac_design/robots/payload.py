"""What hangs below a link of a URDF: the weight a wrist force/torque sensor there reads.

A sensor between the flange and the tool measures, besides the environment's force, the
weight of everything distal to it (the hand, the fingers, the tool), which
ros2_controllers' admittance controller subtracts as it is configured
(``process_wrench_measurements``: the wrench rotated into ``fixed_world_frame``, then
``gravity_compensation.CoG.force`` added along its z and the CoG's moment taken off).
:func:`load_below` reads that load from the URDF itself: every link in the subtree below
``link``, each ``<inertial>`` mass at its CoG, composed through the joints' origins to
``link``'s frame with the moving joints at zero (a gripper's fingers move millimetres; their
masses are grams). Read from the file, not from the rigid-body library's model, which merges
fixed links into their parent's body (the hand's mass and the wrist's become one).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError

__all__ = ["Load", "load_below"]

STANDARD_GRAVITY = 9.81  # m/s², as ros2_controllers' parameter file states the weight (m g)


@dataclass(frozen=True, eq=False)
class Load:
    """The load below a link: its mass, its CoG in the link's frame and the links it is."""

    link: str
    mass: float          # kg
    cog: np.ndarray      # (3,) m, in ``link``'s frame
    links: tuple         # the links below ``link`` that have mass

    @property
    def weight(self) -> float:
        """m g (N): ``gravity_compensation.CoG.force`` that cancels it."""
        return self.mass * STANDARD_GRAVITY

    def to_dict(self) -> dict[str, object]:
        return {"link": self.link, "mass": self.mass, "weight": self.weight,
                "cog": [float(v) for v in self.cog], "links": list(self.links)}


def _rpy(rpy) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _origin(element) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of an ``<origin>`` (identity where absent)."""
    o = element.find("origin") if element is not None else None
    if o is None:
        return np.eye(3), np.zeros(3)
    xyz = [float(v) for v in o.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in o.get("rpy", "0 0 0").split()]
    return _rpy(rpy), np.asarray(xyz, dtype=float)


def load_below(urdf: str | Path, link: str) -> Load:
    """The mass, CoG (in ``link``'s frame) and links of the subtree below ``link``.

    Raises
    ------
    ParameterError
        ``link`` is not a link of the file (name the sensor's link).

    Examples
    --------
    >>> from hiac_design.robots.urdf import packaged_urdf
    >>> load = load_below(packaged_urdf("panda"), "panda_link8")
    >>> round(load.mass, 3), load.links
    (0.76, ('panda_hand', 'panda_leftfinger', 'panda_rightfinger'))
    """
    try:
        root = ET.parse(str(urdf)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ParameterError(f"{str(urdf)!r} could not be read as a URDF ({exc})",
                             parameter="robot.path") from None
    links = {e.get("name"): e for e in root.findall("link")}
    if link not in links:
        raise ParameterError(f"{link!r} is not a link of {Path(urdf).name}: the sensor's "
                             "frame must be a link to have a load below it",
                             parameter="robot.sensor_frame")
    children: dict[str, list] = {}
    for j in root.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)
    mass, moment, names = 0.0, np.zeros(3), []
    stack = [(c, np.eye(3), np.zeros(3)) for c in children.get(link, [])]
    while stack:  # each joint below, with the pose of its parent link in ``link``'s frame
        joint, R, p = stack.pop()
        Rj, pj = _origin(joint)
        R_c, p_c = R @ Rj, p + R @ pj  # the child link's frame (the joint at zero)
        child = joint.find("child").get("link")
        inertial = links[child].find("inertial")
        m = float(inertial.find("mass").get("value")) if inertial is not None and \
            inertial.find("mass") is not None else 0.0
        if m > 0:
            _, c = _origin(inertial)
            mass, moment = mass + m, moment + m * (p_c + R_c @ c)
            names.append(child)
        stack += [(c, R_c, p_c) for c in children.get(child, [])]
    cog = moment / mass if mass > 0 else np.zeros(3)
    return Load(link, mass, cog, tuple(sorted(names)))
