"""The controllers people run: the signed gains as the parameter files they load.

Three exports, each a ROS 2 parameter file (YAML, ``<node>: ros__parameters: …``) written by
PyYAML, with what the toolbox assessed in a second section ``hiac_design_signoff`` (a node of
that name does not exist, so a robot loading the file applies nothing from it):

- ``hiac`` (``gains.yaml``) — the toolbox's own HIAC controller: every gain with its unit, the
  axis, the frames, the conventions, the verdicts, the version and the digest.
- ``ros2-admittance`` (``ros2_admittance.yaml``) — ros2_controllers' ``admittance_controller``
  (:mod:`.ros2_export`): a complete file whose every required parameter is set from the
  robot, or the user's own file (``--base``) with the signed keys changed and nothing else;
  checked against the controller's parameter definitions. Its damping is D = 2 ζ √(M K), so
  ζ = C_d / (2√(H_d K_d)) and K_d = 0 carries no damping (refused). Signed off only when the
  sign-off judged the controller's own rule (``[controller] kind = "ros2-admittance"``).
- ``cartesian-impedance`` (``cartesian_impedance.yaml``) — Franka's
  ``cartesian_impedance_example_controller`` for franka_ros or franka_ros2 (``--target``):
  ``translational_stiffness`` = K_d within the target's bounds (franka_ros clamps to
  [0, 400] N/m); its damping 2√K is right for a unit mass only — on this robot's axis
  (inertia m) it gives the damping ratio 1/√m, stated beside the signed C_d / (2√(H_d K_d)).
  Its loop has no force feedback and no HIAC switching: the file is signed off only when the
  sign-off judged that loop (``[controller] kind = "cartesian-impedance"``) and passed.

Bounds are those the controllers declare (admittance_controller_parameters.yaml,
compliance_param.cfg); a value outside them is refused.
"""

from __future__ import annotations

import numpy as np

from .._units import GAIN_UNITS, ascii_unit
from ..controllers import CartesianImpedance, Hiac, Ros2Admittance
from ..exceptions import ParameterError
from ..exports import EXPORTS, writer_of
from ..robots.payload import load_below
from .export import GAIN_KEYS, _diag, check_node_name, signed_line

__all__ = ["cartesian_impedance_file", "controller_context",
           "export_files", "hiac_file", "judged", "ros2_admittance_file", "signed_off"]

CARTESIAN = ("x", "y", "z", "rx", "ry", "rz")
ADMITTANCE_MASS = (1e-4, 1e6)         # admittance_controller: admittance.mass element_bounds
ADMITTANCE_STIFFNESS = (0.0, 1e8)     # admittance.stiffness element_bounds
TRANSLATIONAL_STIFFNESS = (10.0, 3000.0)  # N/m, Franka-style Cartesian impedance
UNITS = {k: ascii_unit(v) for k, v in GAIN_UNITS.items()}  # a parameter file's: ASCII
META = "hiac_design_signoff"


def controller_context(design) -> dict:
    """What the exports need besides the gains (JSON-ready): the task axes, the frames, the
    robot's inertia and the force filter per axis, and the α = 1 loop's stability over the
    stiffness range (the admittance controller's loop; ρ of the implementation model)."""
    from ..stage2.implementation import sweep_implementation
    from ..stage2.switched import Verdict

    robot, n = design.robot, design.n
    if robot is not None:
        names = [robot.task_axis] if n == 1 else list(robot.robot.task_axes[:n])
        source = f"[robot] axis of the {robot.name}"
    else:
        names = ["z"] if n == 1 else list(CARTESIAN[:n])
        source = "no [robot]: axis z (1-DOF) or x, y, z… in order"
    names = [a.lower() for a in names]
    ks = design.stiffness_grid("controller")
    imp = sweep_implementation(design.axes, grids={"Gm": ks, "alpha": [1.0]})
    rho = float(imp.spectral_radius.max())
    verdict = Verdict(int(imp.verdict.min()))
    worst = float(imp.dataset["Gm"][int(imp.spectral_radius.argmax("Gm").values[0])])
    return {
        "axes": names, "axes_source": source,
        "base_frame": None if robot is None else robot.base_frame,
        "tip_frame": None if robot is None or robot.base_frame is None else robot.frame,
        **_robot_frames(design),
        "other_axes": _other_axes(design),
        "kind": design.controller.kind,
        "rule": design.controller.spec.export_context(design),
        **_inertia(design),
        "force_filter": design.axes[0].force_filter,
        "alpha_one": {"verdict": {Verdict.STABLE: "pass", Verdict.MARGINAL: "marginal",
                                  Verdict.UNSTABLE: "fail"}[verdict],
                      "max_spectral_radius": rho, "worst_stiffness": worst,
                      "stiffness_range": list(design.stiffness_range), "points": len(ks)},
    }


def _other_axes(design) -> dict | None:
    """The other task axes the controller runs with its own gains (its file's: the coupled
    check signed them), {axis: {inertia, damping, stiffness, selected}}, or None."""
    robot = design.robot
    if robot is None or robot.other_axes is None:
        return None
    return {str(n).lower(): {"inertia": g["Hd"], "damping": g["Cd"], "stiffness": g["Kd"],
                             "selected": g["selected"]}
            for n, g in zip(robot.robot.task_axes, robot.other_axes, strict=True)
            if g is not None and "Hd" in g} or None


def _inertia(design) -> dict:
    """The inertia along each task axis a controller file states (the Cartesian impedance's
    damping ratio 1/√m): a robot's own apparent mass at the start pose (1-DOF), else the
    axis models' ``[implementation] robot_inertia``; and where it comes from."""
    robot = design.robot
    if robot is not None and design.n == 1:
        return {"robot_inertia": [float(robot.axis_parameters().robot_inertia)],
                "robot_inertia_source": f"the {robot.name}'s apparent mass along "
                                        f"{robot.task_axis} at the start pose"}
    return {"robot_inertia": [a.m for a in design.axes],
            "robot_inertia_source": "[implementation] robot_inertia"}


def _robot_frames(design) -> dict:
    """The joints and the F/T sensor's link of a URDF robot (``[robot] sensor_frame``,
    checked against the model), for a complete admittance_controller file."""
    robot = design.robot
    urdf = robot is not None and hasattr(robot.robot, "joint_names")
    sensor = design.config.robot.sensor_frame if design.config.robot is not None else None
    if sensor is not None and urdf and not robot.robot.has_frame(sensor):
        raise ParameterError(f"{sensor!r} is not a frame of the robot's model",
                             parameter="robot.sensor_frame")
    name = design.config.robot.sensor_name if design.config.robot is not None else None
    frames = urdf and hasattr(robot.robot, "frame_names")  # a URDF model's (not the arm's)
    start = ({f: np.asarray(robot.robot.frame_rotation(robot.q0, f))
              for f in robot.robot.frame_names} if frames else {})
    return {"joints": list(robot.robot.joint_names) if urdf else None,
            "sensor_frame": sensor if urdf else None,
            "sensor_name": name if urdf else None,
            # what the sensor carries below it (the URDF's links there): the weight the
            # controller's gravity compensation must take off
            "sensor_load": (load_below(robot.robot.path, sensor).to_dict() if urdf and sensor
                            else None),
            # the frames a controller file may name (a --base file's are checked against them)
            "frames": list(robot.robot.frame_names) if frames else None,
            # each frame's orientation in the world at the start pose q0 (a --base file's
            # control frame: the gains go on its axis along the task axis)
            "frame_rotations": ({f: R.tolist() for f, R in start.items()}
                                if frames else None),
            # and at the task's other poses, the frames that turn there (the controller
            # rotates its gains by the control frame's rotation at every update)
            "pose_rotations": _pose_rotations(design, start) if frames else None}


def _pose_rotations(design, start: dict) -> list[dict]:
    """Per pose of the task other than the start pose: its position and the rotations of
    the frames whose orientation there differs from the start pose's (``start``, frame →
    R at q0; to round-off)."""
    robot = design.robot
    out = []
    for pose in design.robot_poses.poses:
        q = np.asarray(pose.q0, dtype=float)
        if np.array_equal(q, np.asarray(robot.q0, dtype=float)):
            continue
        turned = {f: R.tolist() for f in start
                  if not np.allclose(R := np.asarray(robot.robot.frame_rotation(q, f)),
                                     start[f], rtol=0.0, atol=1e-12)}
        out.append({"position": list(pose.position), "q": list(pose.q0),
                    "rotations": turned})
    return out


def signed_off(kind: str, signed: dict) -> bool:
    """Whether the file of ``kind`` is signed off for its controller's loop: when the
    sign-off passed and judged the loop the export declares it signs (the HIAC node's by
    the HIAC loop, the admittance controller's only by its own rule); never for an export
    that signs none (the Cartesian impedance controller's loop is not the HIAC loop)."""
    passed = bool(signed.get("signed_off"))
    signs = EXPORTS[kind].signs
    return passed and signs is not None and judged(signed) == signs


def judged(signed: dict) -> str:
    """The controller kind whose loop the sign-off judged (its ``conventions.controller``;
    the paper's scheme when it names none)."""
    return ((signed.get("conventions") or {}).get("controller") or {}).get("kind", Hiac.kind)


def _meta(signed: dict, ctx: dict, **extra) -> dict:
    """The assessment every controller file carries: the verdicts, the version, the digest,
    and the measurement model the gains were signed under (an idealisation where it is one:
    ``measurement_idealised`` lists what was read as an exact sample)."""
    from ..measurements import MEASUREMENT_KEYS

    v = signed.get("verdict") or {}
    conv = signed.get("conventions") or {}
    measured = {f"measurement_{k}": conv[k] for k in MEASUREMENT_KEYS if k in conv}
    if conv.get("idealised"):
        measured["measurement_idealised"] = list(conv["idealised"])
    return {"status": signed_line(signed), "signed_off": bool(signed.get("signed_off")),
            "signoff_duty_cycle": signed.get("duty_cycle"),
            **{f"signoff_verdict_{k}": s for k, s in v.items()},
            "tool_version": signed["tool_version"], "config_sha256": signed["config_sha256"],
            "axes": ctx["axes"], **measured, **extra}


def _dump(header: list[str], doc: dict) -> str:
    import yaml

    return "".join(f"# {h}\n" for h in header) + yaml.safe_dump(
        doc, sort_keys=False, default_flow_style=None, width=100)


def hiac_file(signed: dict, ctx: dict, *, node_name: str = Hiac.export.node) -> str:
    """The toolbox's own HIAC parameter file: the signed gains, their units, the axis and
    frames, the conventions and the verdicts. Matrices are flattened row-major with their
    dimension (``<name>_rows``) beside them (ROS 2 parameters are scalars or flat arrays)."""
    check_node_name(node_name)
    params: dict = {}
    for k in GAIN_KEYS:
        v = signed[k]
        if v is None:
            continue  # no such gain (e.g. no stable duty cycle): the file does not invent one
        if isinstance(v, list):
            params[k] = [float(x) for x in np.asarray(v, dtype=float).ravel()]
            params[f"{k}_rows"] = len(v)
        else:
            params[k] = float(v)
    params["units"] = {k: UNITS[k] for k in GAIN_KEYS if signed[k] is not None}
    params["axes"] = ctx["axes"]
    if ctx["base_frame"] is not None:
        params["frame"] = {"base": ctx["base_frame"], "tip": ctx["tip_frame"]}
    params["conventions"] = dict(signed["conventions"])
    params["config_sha256"] = signed["config_sha256"]
    params["tool_version"] = signed["tool_version"]
    params["signed_off"] = signed_off(Hiac.kind, signed)
    for k, v in (signed.get("verdict") or {}).items():
        params[f"verdict_{k}"] = v
    header = [signed_line(signed), f"configuration SHA-256 {signed['config_sha256']}"]
    return _dump(header, {node_name: {"ros__parameters": params}})


def ros2_admittance_file(signed: dict, ctx: dict, *,
                         node_name: str = Ros2Admittance.export.node,
                         base: str | None = None, release: str = "rolling",
                         diff: list | None = None) -> str:
    """ros2_controllers' admittance_controller parameters (:mod:`.ros2_export`): a complete
    file, or ``base`` with the signed keys changed (its diff appended to ``diff``)."""
    from .ros2_export import admittance_file

    check_node_name(node_name)
    if any(a not in CARTESIAN[:3] for a in ctx["axes"]):
        raise ParameterError(f"the admittance controller's translational axes are x, y, z; "
                             f"the task axes are {ctx['axes']}", parameter="robot.axis")
    a1 = ctx["alpha_one"]
    rule = judged(signed) == Ros2Admittance.kind  # the loop the sign-off judged
    signed_here = signed_off(Ros2Admittance.kind, signed)
    meta = _meta(signed, ctx, signed_off=signed_here,
                 loop=("the admittance rule as written (stiffness on the measured offset, "
                       "damping on the admittance velocity, joint damping, damped "
                       "pseudo-inverse, joint loop downstream)" if rule else
                       "the HIAC alpha = 1 loop, not this controller's rule"),
                 loop_stability=a1["verdict"], loop_max_spectral_radius=a1["max_spectral_radius"],
                 loop_worst_stiffness=a1["worst_stiffness"],
                 unselected_axes=("selected_axes false: no force enters them; the rule still "
                                  "runs there, its M, D, K on the measured offset"
                                  + ("; the sign-off's coupled check ran them so on the "
                                     "robot's task axes" if rule and ctx.get("frames")
                                     is not None else "; the sign-off assumed nothing of them")),
                 not_carried=["Lp, Lv (the downstream joint controller's)"])
    what = ("signed off: the sign-off judged this controller's rule" if signed_here else
            "NOT signed off: " + ("the sign-off did not pass" if rule else
                                  'the sign-off judged the HIAC loop, not this rule: set '
                                  '[controller] kind = "ros2-admittance"'))
    header = [f"admittance_controller parameters from hiac-design {signed['tool_version']}",
              what,
              f"its loop over k_e in {a1['stiffness_range']} N/m: stability {a1['verdict']} "
              f"(max rho {a1['max_spectral_radius']:.6g}); configuration SHA-256 "
              f"{signed['config_sha256']}"]
    if (load := ctx.get("sensor_load")) is not None:
        header.append(f"gravity compensation: the URDF's links below {load['link']} "
                      f"({', '.join(load['links']) or 'none'}) weigh {load['weight']:.6g} N at "
                      f"{np.round(load['cog'], 6).tolist()} m in {load['link']}"
                      + (" (written: set your tool's if it differs)" if base is None else
                         " (your file's compensation checked against it)"))
    text, d = admittance_file(signed, ctx, node_name=node_name, header=header, meta=meta,
                              base=base, release=release)
    if diff is not None and d is not None:
        diff.append(d)
    return text


# Franka's Cartesian impedance example, per target: its node, where its stiffness lives and
# its bounds (franka_ros: dynamic_reconfigure's compliance_param.cfg, which clamps them)
FRANKA = {
    "franka_ros": {"translational": (0.0, 400.0), "rotational": (0.0, 30.0)},
    "franka_ros2": {"translational": (0.0, np.inf), "rotational": (0.0, np.inf)},
}
FRANKA_NODE = "cartesian_impedance_example_controller"


def cartesian_impedance_file(signed: dict, ctx: dict, *, node_name: str = FRANKA_NODE,
                             target: str = "franka_ros2") -> str:
    """Franka's ``cartesian_impedance_example_controller`` (see the module notes): for
    franka_ros the controller's section with its dynamic_reconfigure node's
    ``translational_stiffness`` (what its server reads at start), for franka_ros2 its
    ``ros__parameters``; a stiffness outside the target's bounds is refused by name."""
    check_node_name(node_name)
    if target not in FRANKA:
        raise ParameterError(f"must be one of {', '.join(FRANKA)}, got {target!r}",
                             parameter="--target")
    n = len(ctx["axes"])
    H = _diag(signed["inertia"], n, "inertia")
    C = _diag(signed["damping"], n, "damping")
    K = _diag(signed["stiffness"], n, "stiffness")
    if np.ptp(K) != 0:
        raise ParameterError("a Cartesian impedance controller has one translational "
                             "stiffness: the axes' K_d must be equal", parameter="target.stiffness")
    k = float(K[0])
    if k <= 0:
        raise ParameterError("a Cartesian impedance with K_d = 0 has no damping either (D = "
                             "2√K): give a target stiffness > 0", parameter="target.stiffness")
    lo, hi = FRANKA[target]["translational"]
    if not lo <= k <= hi:
        raise ParameterError(f"{target}'s {node_name} takes translational_stiffness in "
                             f"[{lo:g}, {hi:g}] N/m (it clamps anything else); K_d = {k:g}",
                             parameter="target.stiffness")
    m = np.asarray(ctx["robot_inertia"], dtype=float)
    zeta_signed = C / (2.0 * np.sqrt(H * K))
    zeta_here = 1.0 / np.sqrt(m)  # D = 2√K on inertia m: ζ = 2√K / (2√(m K))
    ran = ctx.get("kind") == CartesianImpedance.kind
    signed_here = signed_off(CartesianImpedance.kind, signed) and ran
    meta = _meta(signed, ctx, signed_off=signed_here,
                 loop="Cartesian impedance: no force feedback, inertia m, D = 2 sqrt(K)",
                 target=target, damping_ratio_signed=zeta_signed.tolist(),
                 damping_ratio_controller=zeta_here.tolist(), robot_inertia=m.tolist(),
                 translational_damping_for_signed_ratio=(2 * zeta_signed * np.sqrt(m * K)
                                                         ).tolist())
    header = [f"{node_name} ({target}) parameters from hiac-design "
              f"{signed['tool_version']}: translational_stiffness = K_d in [{lo:g}, {hi:g}] "
              "N/m; " + ("signed off: the sign-off judged this controller's loop" if signed_here
                         else "NOT signed off: the sign-off did not pass" if ran else
                         "NOT signed off (this controller's loop is not the HIAC loop)"),
              f"its damping 2 sqrt(K) gives the damping ratio 1/sqrt(m) = "
              f"{', '.join(f'{z:.4g}' for z in zeta_here)} on this robot's axis (m = "
              f"{', '.join(f'{v:.4g}' for v in m)} kg, "
              f"{ctx.get('robot_inertia_source', '[implementation] robot_inertia')}); the "
              "signed ratio is "
              f"{', '.join(f'{z:.4g}' for z in zeta_signed)}",
              "rotational_stiffness, nullspace_stiffness: not assessed, left to the controller",
              f"configuration SHA-256 {signed['config_sha256']}"]
    if target == "franka_ros":
        header.insert(1, "ROS 1: load with rosparam before the controller starts; its "
                         "dynamic_reconfigure server reads the stiffness from its namespace")
        doc = {node_name: {"dynamic_reconfigure_compliance_param_node":
                           {"translational_stiffness": k}}}
        # a ROS 1 parameter file has no second node to carry the assessment: comments
        return (_dump(header, doc)
                + "".join(f"# hiac_design_signoff.{key}: {val}\n" for key, val in meta.items()))
    params, says = _franka_ros2_params(k, ctx.get("joints"))
    header[1:1] = says
    return _dump(header, {node_name: {"ros__parameters": params},
                          META: {"ros__parameters": meta}})


def _franka_ros2_params(k: float, joints) -> tuple[dict, list[str]]:
    """franka_ros2's ``fr3/cartesian_impedance_example_controller`` (jazzy): its parameters
    ``arm_id`` (default "fr3", the prefix of its joints ``<arm_id>_joint1..7``) and
    ``translational_stiffness`` (>= 0; D = 2 sqrt(K)), and what the file says of them:
    arm_id from the robot's joints where they are ``<prefix>_joint1..7``, else left to the
    controller's default (said)."""
    import re

    params: dict = {"translational_stiffness": k}
    says = ["franka_ros2: fr3/cartesian_impedance_example_controller (jazzy): "
            "translational_stiffness >= 0 (it clamps below 0), damping 2 sqrt(K); its first-"
            "order smoothing of the gains and the target (filter_params_ 0.005 per update) and "
            "the example's own target motion (updateMotionTarget) are not modelled: the loop "
            "is judged about a fixed target"]
    found = [re.fullmatch(r"(.+)_joint(\d+)", str(j)) for j in (joints or [])]
    ids = {m.group(1) for m in found if m}
    if joints and len(joints) == 7 and all(found) and len(ids) == 1 and [
            int(m.group(2)) for m in found] == list(range(1, 8)):
        params = {"arm_id": ids.pop(), **params}
        says.append(f"arm_id = {params['arm_id']!r}: the prefix of this robot's joints")
    elif joints:
        says.append(f"arm_id: not set (the controller's default 'fr3'); this robot's joints "
                    f"({', '.join(map(str, joints))}) are not <arm_id>_joint1..7, the 7 joints "
                    "the example drives")
    else:
        says.append("arm_id: not set (the controller's default 'fr3'): no URDF robot")
    return params, says



def export_file(kind: str, signed: dict, ctx: dict, *, node_name: str | None = None,
                base: str | None = None, target: str | None = None,
                release: str | None = None, diff: list | None = None) -> str:
    """The file of one export (:data:`~hiac_design.exports.EXPORTS`; raises
    :class:`ParameterError` with the reason where the controller cannot carry the gains).
    ``base``: the user's admittance_controller file to change (ros2-admittance); ``target``:
    franka_ros or franka_ros2 (cartesian-impedance); ``release``: the ros2_controllers
    release (ros2-admittance; None: its writer's default, rolling); an option the export does
    not take is refused by name."""
    writer = writer_of(kind)
    export = EXPORTS[kind]
    given = {"base": base, "target": target, "release": release}
    for option, value in given.items():
        if value is not None and option not in export.options:
            takers = [k for k, e in EXPORTS.items() if option in e.options]
            raise ParameterError(f"is not an option of --to {kind}: --to "
                                 f"{' or '.join(takers)} only", parameter=f"--{option}")
    options = {"base": base, "target": target, "release": release, "diff": diff}
    return writer(signed, ctx, node_name=node_name or export.node,
                  **{k: v for k, v in options.items() if k in export.options and v is not None})


def export_files(signed: dict, ctx: dict, *, node_name: str | None = None
                 ) -> dict[str, tuple[str, str | None, str]]:
    """Every export beside a report: kind → (file name, text or None, why not written).
    ``node_name`` names the HIAC node only (the controllers keep their own)."""
    out = {}
    if not ctx:  # a report built by hand, without run_signoff's controller context
        return {k: (e.file, None, "no controller context (the report was not made by "
                    "run_signoff)") for k, e in EXPORTS.items()}
    for kind, export in EXPORTS.items():
        try:
            text = export_file(kind, signed, ctx,
                               node_name=node_name if export.renamed else None)
            out[kind] = (export.file, text, "")
        except ParameterError as exc:
            if export.required:
                raise
            out[kind] = (export.file, None, str(exc))
    return out
