"""ros2_controllers' ``admittance_controller``: the signed gains as a parameter file it loads.

Two ways (docs/controllers.md):

- **complete** (no base file): every parameter the controller requires is set — the signed
  ones, and from the robot the joints (the URDF's), the interfaces (position command,
  position and velocity state), the KDL kinematics plugin with the URDF's base link and the
  signed frame as tip, ``ft_sensor.frame.id`` from ``[robot] sensor_frame`` and
  ``ft_sensor.name`` from ``[robot] sensor_name`` (refused when either is not set: the sensor
  is rarely at the controlled frame, and its name is never guessed from its link),
  the control and world frames at the base, gravity compensation at the sensor frame with the
  weight and CoG of the URDF's links below it (:func:`hiac_design.robots.payload.load_below`:
  the hand, the fingers, a tool). The five axes that are not the task axis are written deliberately:
  unselected (no force enters them), with the task axis' M, D, K — the rule still runs there
  (``selected_axes`` masks only the force), and the robots and the coupled check ran the
  robot's task axes so — except where the design's own controller file (``[controller]
  parameters``) gives the robot's task axes gains of their own: those are written with
  them, selected as the file selects them.
- **changed** (``--base FILE``): the user's own controller file with the signed keys changed
  and nothing else — the task axis' entries of ``admittance.mass``, ``damping_ratio``,
  ``stiffness`` and ``selected_axes``, ``admittance.joint_damping``, ``kinematics.alpha`` and
  ``ft_sensor.filter_coefficient`` — its comments, order, frames, joints, interfaces and
  plugins kept (ruamel.yaml's round trip); the diff is returned beside it. Its gravity
  compensation is checked as the controller applies it (``process_wrench_measurements``:
  ``CoG.force`` added along ``fixed_world_frame``'s z): a file whose compensation leaves so
  much of the weight below the sensor in the measured force along the task axis that the
  admittance would hold the robot more than :data:`DRIFT_LIMIT` off its reference out of
  contact (weight / K) is refused, naming the weight the URDF gives.

Either file is checked against the controller's own parameter definitions
(:mod:`hiac_design.ros2_params`) before it is written: a file that would not load is refused
with every failure named.
"""

from __future__ import annotations

import difflib
import io

import numpy as np

from ..exceptions import ParameterError
from ..ros2_params import CARTESIAN, check, flatten, node_parameters
from .export import _diag

__all__ = ["KDL", "admittance_file", "signed_keys"]

KDL = ("kinematics_interface_kdl/KinematicsInterfaceKDL", "kinematics_interface")
# the offset out of contact (m) that a weight left in the measured force may cause (F / K)
# before the sign-off, which assumed it compensated, refuses the file that leaves it
DRIFT_LIMIT = 1e-3


def signed_keys(signed: dict, ctx: dict) -> dict[str, object]:
    """The keys the sign-off signs, flat: the task axes' (index → value) entries of the
    6-vectors, and the scalars of the rule."""
    n = len(ctx["axes"])
    H = _diag(signed["inertia"], n, "inertia")
    C = _diag(signed["damping"], n, "damping")
    K = _diag(signed["stiffness"], n, "stiffness")
    if np.any(K <= 0):
        raise ParameterError(
            "ros2-admittance cannot carry K_d = 0: the admittance_controller computes its "
            "damping as D = 2 ζ √(M K), so a zero stiffness gets no damping whatever ζ is; "
            "give a target stiffness > 0, or export --to hiac", parameter="target.stiffness")
    if np.any(C < 0):
        raise ParameterError("a negative damping has no damping ratio", parameter="target.damping")
    zeta = C / (2.0 * np.sqrt(H * K))
    idx = [CARTESIAN.index(a) for a in ctx["axes"]]
    rule = ctx.get("rule") or {}
    out: dict[str, object] = {
        "admittance.selected_axes": dict.fromkeys(idx, True),
        "admittance.mass": {j: float(v) for j, v in zip(idx, H, strict=True)},
        "admittance.damping_ratio": {j: float(v) for j, v in zip(idx, zeta, strict=True)},
        "admittance.stiffness": {j: float(v) for j, v in zip(idx, K, strict=True)},
        "admittance.joint_damping": float(rule.get("joint_damping", 0.0)),
        "ft_sensor.filter_coefficient": float(ctx["force_filter"]),
    }
    # the other task axes with the design's controller file's gains, which the coupled check
    # ran (docs/models.md, 4.5): written as signed, selected as the file selects them
    for name, g in (ctx.get("other_axes") or {}).items():
        j = CARTESIAN.index(name)
        out["admittance.selected_axes"][j] = bool(g["selected"])
        out["admittance.mass"][j] = float(g["inertia"])
        out["admittance.damping_ratio"][j] = float(g["damping"]
                                                   / (2.0 * np.sqrt(g["inertia"] * g["stiffness"])))
        out["admittance.stiffness"][j] = float(g["stiffness"])
    if "alpha" in rule:
        out["kinematics.alpha"] = float(rule["alpha"])
    return out


def _complete(keys: dict, ctx: dict) -> dict[str, object]:
    """Every required parameter, from the robot (see the module notes)."""
    need = []
    if ctx.get("joints") is None or ctx.get("base_frame") is None:
        need.append("a URDF robot ([robot] kind = \"urdf\": joints, base and tip links)")
    if ctx.get("sensor_frame") is None:
        need.append("[robot] sensor_frame (the F/T sensor's link; the wrench is measured "
                    "there, rarely at the controlled frame)")
    if ctx.get("sensor_name") is None:
        need.append("[robot] sensor_name (the F/T sensor's name in your ros2_control "
                    "description: the controller reads <name>/force.x …; it is not guessed)")
    if need:
        raise ParameterError("a complete admittance_controller file needs " + " and ".join(need)
                             + "; or give --base FILE (your controller file: only the signed "
                               "keys are changed)", parameter="--base")
    j = next(iter(keys["admittance.mass"]))
    load = ctx.get("sensor_load")
    full: dict[str, object] = {
        "joints": list(ctx["joints"]), "command_interfaces": ["position"],
        "state_interfaces": ["position", "velocity"],
        "kinematics.plugin_name": KDL[0], "kinematics.plugin_package": KDL[1],
        "kinematics.base": ctx["base_frame"], "kinematics.tip": ctx["tip_frame"],
        "ft_sensor.name": ctx["sensor_name"], "ft_sensor.frame.id": ctx["sensor_frame"],
        "control.frame.id": ctx["base_frame"], "fixed_world_frame.frame.id": ctx["base_frame"],
        # the URDF's links below the sensor, as the controller compensates them (module notes)
        "gravity_compensation.frame.id": ctx["sensor_frame"],
        "gravity_compensation.CoG.pos": list(load["cog"]) if load else [0.0] * 3,
        "gravity_compensation.CoG.force": float(load["weight"]) if load else 0.0,
    }
    for key, value in keys.items():
        if isinstance(value, dict):
            fill = False if key.endswith("selected_axes") else value[j]
            full[key] = [value.get(i, fill) for i in range(6)]
        else:
            full[key] = value
    return full


def _nested(flat: dict) -> dict:
    out: dict = {}
    for key, v in flat.items():
        *path, last = key.split(".")
        node = out
        for p in path:
            node = node.setdefault(p, {})
        node[last] = v
    return out


def _refuse(fails: list[str], what: str, release: str) -> None:
    if fails:
        raise ParameterError(f"{what} would not load in admittance_controller ({release}): "
                             + "; ".join(fails), parameter="--to")


def admittance_file(signed: dict, ctx: dict, *, node_name: str, header: list[str],
                    meta: dict, base: str | None = None, release: str = "rolling"
                    ) -> tuple[str, str | None]:
    """(the file's text, the diff against ``base`` or None). ``header``: comment lines;
    ``meta``: the second section of a complete file (the assessment)."""
    keys = signed_keys(signed, ctx)
    if base is None:
        import yaml

        full = _complete(keys, ctx)
        _refuse(check(full, release=release), "the complete file", release)
        doc = {node_name: {"ros__parameters": _nested(full)},
               "hiac_design_signoff": {"ros__parameters": meta}}
        text = "".join(f"# {h}\n" for h in header) + yaml.safe_dump(
            doc, sort_keys=False, default_flow_style=None, width=100)
        return text, None
    return _change(base, keys, node_name=node_name, header=header, release=release,
                   frames=ctx.get("frames"), rotations=ctx.get("frame_rotations"),
                   pose_rotations=ctx.get("pose_rotations"), load=ctx.get("sensor_load"))


# the keys of an admittance_controller file that name a frame of the robot's model (the
# controller looks each up at every update: one the model lacks fails them all)
FRAME_KEYS = ("kinematics.base", "kinematics.tip", "ft_sensor.frame.id", "control.frame.id",
              "fixed_world_frame.frame.id", "gravity_compensation.frame.id")


def _check_frames(base: str, present: dict, frames) -> None:
    """Refuse a base file naming a frame the robot's model does not have (``frames``: the
    model's, None without a URDF robot: nothing to check against)."""
    if frames is None:
        return
    known = set(frames)
    for key in FRAME_KEYS:
        if key in present and str(present[key]) not in known:
            raise ParameterError(f"{base!r}: {key} = {present[key]!r} is not a frame of the "
                                 "robot's model: the controller would fail to look it up at "
                                 "every update; name one of the URDF's links",
                                 parameter="--base")


# |a component| of a task axis in the control frame at least this: the axes are aligned
ALIGNED = 1.0 - 1e-9


def _in_control_frame(base: str, keys: dict, present: dict, rotations,
                      pose_rotations=None) -> tuple[dict, str]:
    """The signed keys with their task-axis indices in the control frame the base file
    names (``control.frame.id``): admittance_controller's stiffness and damping act in that
    frame (it rotates them by rot_base_control at every update), so the gains of the task axis
    go on the control-frame axis along it. Refused, naming the frame, the pose and the angle,
    where no control-frame axis is along a task axis at the start pose, or where that axis
    turns away from it at another pose of the task (``pose_rotations``: the frames that turn
    there; the diagonal gains would couple the axes). Returns (keys, what was done)."""
    control, kbase = present.get("control.frame.id"), present.get("kinematics.base")
    if rotations is None or control is None or control == kbase:
        return keys, ""
    axes = {i for v in keys.values() if isinstance(v, dict) for i in v}
    if any(i >= 3 for i in axes):
        raise ParameterError(f"{base!r}: control.frame.id = {control!r} differs from the "
                             "base; a rotational task axis is not mapped into it",
                             parameter="--base")
    move: dict[int, int] = {}
    for where, rots in _poses_of(rotations, pose_rotations):
        R = np.asarray(rots[str(control)], dtype=float)
        if kbase is not None:
            R = np.asarray(rots[str(kbase)], dtype=float).T @ R  # base → control
        for i in sorted(axes):
            v = R[i]  # the base axis i in the control frame's coordinates
            j = move.setdefault(i, int(np.argmax(np.abs(v))))
            if abs(v[j]) < ALIGNED:
                angle = float(np.degrees(np.arccos(min(1.0, abs(v[j])))))
                said = (f"has no axis along the task axis {CARTESIAN[i]} at {where}: its "
                        f"nearest, {CARTESIAN[j]}, is {angle:.4g}° off it"
                        if where == START else
                        f"turns away from the task axis {CARTESIAN[i]} over the task's poses:"
                        f" at {where} its {CARTESIAN[j]} axis (along {CARTESIAN[i]} at the "
                        f"start pose) is {angle:.4g}° off it")
                raise ParameterError(
                    f"{base!r}: the control frame {control!r} {said}: its diagonal stiffness "
                    "and damping would couple the axes; name a control frame aligned with the "
                    "task axis at every pose (the base frame is)", parameter="--base")
    out = {k: ({move[i]: x for i, x in v.items()} if isinstance(v, dict) else v)
           for k, v in keys.items()}
    said = ", ".join(f"{CARTESIAN[i]} (base) is {CARTESIAN[j]} of {control}" for i, j
                     in sorted(move.items()))
    turns = (f", at the {len(pose_rotations)} other poses of the task too"
             if pose_rotations else "")
    return out, f"the gains in the control frame at the start pose{turns}: {said}"


START = "the start pose"


def _poses_of(rotations: dict, pose_rotations) -> list[tuple[str, dict]]:
    """(where, every frame's rotation there): the start pose, then the task's other poses
    (a frame that does not turn there keeps its start-pose rotation)."""
    out = [(START, rotations)]
    for p in pose_rotations or ():
        out.append((f"the pose {np.round(p['position'], 4).tolist()} m",
                    {**rotations, **p["rotations"]}))
    return out


def weight_left(present: dict, load, rotations) -> np.ndarray:
    """The weight below the sensor that the file's gravity compensation leaves in the
    measured force, in the kinematics base's axes (N), as ``process_wrench_measurements``
    applies it: the sensor reads the load's weight, −m g along the model's z (its gravity);
    the controller adds ``gravity_compensation.CoG.force`` along the z axis of
    ``fixed_world_frame`` (the base where the file names none, its default 0 N)."""
    force = float(present.get("gravity_compensation.CoG.force", 0.0))
    world = present.get("fixed_world_frame.frame.id")
    kbase = present.get("kinematics.base")
    z_world = (np.asarray(rotations[str(world)], dtype=float)[:, 2]
               if rotations is not None and world is not None else np.array([0.0, 0.0, 1.0]))
    left = force * z_world - load["weight"] * np.array([0.0, 0.0, 1.0])
    if rotations is not None and kbase is not None:
        left = np.asarray(rotations[str(kbase)], dtype=float).T @ left
    return left


def _check_gravity(base: str, keys: dict, present: dict, load, rotations) -> None:
    """Refuse a base file whose gravity compensation leaves the weight below the sensor in
    the measured force along a task axis: the admittance would hold the robot weight / K off
    its reference out of contact, which the sign-off (its force the environment's) did not
    assess (module notes)."""
    if load is None:
        return
    left = weight_left(present, load, rotations)
    for i, k in keys["admittance.stiffness"].items():
        if abs(left[i]) / k > DRIFT_LIMIT:
            force = float(present.get("gravity_compensation.CoG.force", 0.0))
            raise ParameterError(
                f"{base!r}: gravity_compensation.CoG.force = {force:g} N leaves "
                f"{left[i]:+.4g} N of the load below {load['link']} in the measured force along "
                f"{CARTESIAN[i]}: out of contact the admittance would hold the robot "
                f"{abs(left[i]) / k * 1e3:.3g} mm off its reference (K = {k:g} N/m), which "
                f"the sign-off did not assess; the URDF's links below it "
                f"({', '.join(load['links']) or 'none'}) weigh {load['weight']:.6g} N at "
                f"{np.round(load['cog'], 6).tolist()} m in {load['link']}: set CoG.force and "
                "CoG.pos to them (and give your tool to the URDF if it differs)",
                parameter="--base")


def _change(base: str, keys: dict, *, node_name: str, header: list[str], release: str,
            frames=None, rotations=None, pose_rotations=None,
            load=None) -> tuple[str, str]:

    from ruamel.yaml import YAML
    from ruamel.yaml.util import load_yaml_guess_indent

    from .._files import load_yaml, read_text

    original = read_text(base, parameter="--base", what="controller's parameter file")
    # as ROS 2 reads it: an alias refused (so no two nodes share what is changed), each
    # value typed by ROS's rules; ruamel's tree below only writes
    ros_tree = load_yaml(original, parameter="--base", name=str(base), release=release)
    try:  # the file's own indentation, so that only the changed values differ
        _, indent, offset = load_yaml_guess_indent(original)
        rt = YAML()  # round trip: comments, order and flow style kept
        rt.preserve_quotes = True
        rt.width = 4096
        rt.indent(mapping=max(indent - offset, 2) if offset else indent,
                  sequence=indent, offset=offset)
        tree = rt.load(original)
    except Exception as exc:  # ruamel's parser errors share no public base class
        raise ParameterError(f"{base!r} is not YAML ({exc.__class__.__name__})",
                             parameter="--base") from None
    params = node_parameters(tree if isinstance(tree, dict) else {}, node_name)
    if params is None:
        raise ParameterError(f"{base!r} has no node {node_name!r} with ros__parameters; name "
                             "it with --ros-node", parameter="--base")
    from ..ros2_params import definitions

    defaults = {k: d.default for k, d in definitions(release).items() if not d.required}
    present = flatten(node_parameters(ros_tree if isinstance(ros_tree, dict) else {},
                                      node_name) or {})  # what the base sets, ROS-typed
    _check_frames(base, present, frames)
    _check_gravity(base, keys, present, load, rotations)
    keys, moved = _in_control_frame(base, keys, present, rotations, pose_rotations)
    if moved:
        header = [*header, moved]
    for key, value in keys.items():
        *path, last = key.split(".")
        if not isinstance(value, dict) and key not in present and defaults.get(key) == value:
            continue  # not in the file and what the controller takes without it
        node = params
        for p in path:
            if p not in node:
                node[p] = {}
            node = node[p]
        if isinstance(value, dict):
            if last not in node or not isinstance(node[last], list) or len(node[last]) != 6:
                raise ParameterError(f"{base!r}: {key} must be a list of 6 (x, y, z, rx, ry, "
                                     "rz) to change its task-axis entries", parameter="--base")
            for i, v in value.items():
                node[last][i] = v
        else:
            node[last] = value
    merged = dict(present)  # what the controller would read: the base's, the signed keys set
    for key, value in keys.items():
        if isinstance(value, dict):
            merged[key] = [value.get(i, x) for i, x in enumerate(merged[key])]
        else:
            merged[key] = value
    fails = check(merged, release=release)
    if fails:  # the base file's own values, or the signed ones, are what it would refuse
        own = {f.split(":")[0] for f in check(present, release=release)}
        theirs = any(f.split(":")[0] in own for f in fails)
        raise ParameterError(
            f"{base} with the signed keys would not load in admittance_controller ({release}): "
            + "; ".join(fails) + ("; the file's own values: fix them in it" if theirs else ""),
            parameter="--base" if theirs else "--to")
    buf = io.StringIO()
    rt.dump(tree, buf)
    text = "".join(f"# {h}\n" for h in header) + buf.getvalue()
    diff = "".join(difflib.unified_diff(original.splitlines(keepends=True),
                                        text.splitlines(keepends=True),
                                        fromfile=str(base), tofile="exported"))
    return text, diff
