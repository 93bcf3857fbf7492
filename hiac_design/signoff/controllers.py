"""The controllers people run: the signed gains as the parameter files they load.

Three exports, each a ROS 2 parameter file (YAML, ``<node>: ros__parameters: …``) written by
PyYAML, with what the toolbox assessed in a second section ``hiac_design_signoff`` (a node of
that name does not exist, so a robot loading the file applies nothing from it):

- ``hiac`` (``gains.yaml``) — the toolbox's own HIAC controller: every gain with its unit, the
  axis, the frames, the conventions, the verdicts, the version and the digest.
- ``ros2-admittance`` (``ros2_admittance.yaml``) — ros2_controllers' ``admittance_controller``.
  It is pure admittance (α = 1): F = M ẍ + D ẋ + K x on the offset from the reference,
  D = 2 ζ √(M K) (so ζ = C_d / (2√(H_d K_d)), and K_d = 0 carries no damping: refused),
  integrated by semi-implicit Euler, the force smoothed by y = a F + (1 − a) y_prev
  (``ft_sensor.filter_coefficient``). The file carries the α = 1 loop's stability over the
  stiffness range; it is signed off only when the sign-off itself ran at α = 1.
  ``admittance.joint_damping`` (default 5 there) is written as 0: it adds a joint-space
  damping the signed loop does not have.
- ``cartesian-impedance`` (``cartesian_impedance.yaml``) — a Franka-style Cartesian
  impedance controller: ``translational_stiffness`` = K_d; such controllers set the damping
  to 2√K, which is right for a unit mass only — on this robot's axis (inertia m) it gives
  the damping ratio 1/√m, stated beside the signed C_d / (2√(H_d K_d)). Its loop has no
  force feedback and no HIAC switching, so the file is never signed off.

Bounds are those the controllers document (admittance_controller_parameters.yaml:
``admittance.mass`` in [1e-4, 1e6], ``admittance.stiffness`` in [0, 1e8]; a translational
stiffness of 10–3000 N/m for the Franka-style controller); a value outside them is refused.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from .export import GAIN_KEYS, check_node_name, signed_line

__all__ = ["FILES", "KINDS", "NODES", "cartesian_impedance_file", "controller_context",
           "export_file", "export_files", "hiac_file", "ros2_admittance_file", "signed_off"]

KINDS = ("hiac", "ros2-admittance", "cartesian-impedance")
FILES = {"hiac": "gains.yaml", "ros2-admittance": "ros2_admittance.yaml",
         "cartesian-impedance": "cartesian_impedance.yaml"}
NODES = {"hiac": "hiac_controller", "ros2-admittance": "admittance_controller",
         "cartesian-impedance": "cartesian_impedance_controller"}
CARTESIAN = ("x", "y", "z", "rx", "ry", "rz")
ADMITTANCE_MASS = (1e-4, 1e6)         # admittance_controller: admittance.mass element_bounds
ADMITTANCE_STIFFNESS = (0.0, 1e8)     # admittance.stiffness element_bounds
TRANSLATIONAL_STIFFNESS = (10.0, 3000.0)  # N/m, Franka-style Cartesian impedance
UNITS = {"inertia": "kg", "damping": "N*s/m", "stiffness": "N/m", "reference_stiffness": "N/m",
         "Lp": "1/s^2", "Lv": "1/s", "duty_cycle": "1", "period": "s", "sample_time": "s"}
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
        "robot_inertia": [a.m for a in design.axes],
        "force_filter": design.axes[0].force_filter,
        "alpha_one": {"verdict": {Verdict.STABLE: "pass", Verdict.MARGINAL: "marginal",
                                  Verdict.UNSTABLE: "fail"}[verdict],
                      "max_spectral_radius": rho, "worst_stiffness": worst,
                      "stiffness_range": list(design.stiffness_range), "points": len(ks)},
    }


def signed_off(kind: str, signed: dict) -> bool:
    """Whether the file of ``kind`` is signed off for its controller's loop: the HIAC node's
    when the sign-off passed, the admittance controller's only when it passed at α = 1, the
    Cartesian impedance controller's never (its loop is not the HIAC loop)."""
    passed = bool(signed.get("signed_off"))
    if kind == "ros2-admittance":
        return passed and signed.get("duty_cycle") == 1.0
    return passed if kind == "hiac" else False


def _diag(v, n: int, name: str) -> np.ndarray:
    """The per-axis values of a signed gain (1-DOF number or n x n diagonal matrix)."""
    a = np.atleast_2d(np.asarray(v, dtype=float))
    if a.shape != (n, n) or np.any(a != np.diag(np.diag(a))):
        raise ParameterError("a controller file carries independent axes: the gain must be "
                             "diagonal", parameter=f"target.{name}")
    return np.diag(a)


def _meta(signed: dict, ctx: dict, **extra) -> dict:
    v = signed.get("verdict") or {}
    return {"status": signed_line(signed), "signed_off": bool(signed.get("signed_off")),
            "signoff_duty_cycle": signed.get("duty_cycle"),
            **{f"signoff_verdict_{k}": s for k, s in v.items()},
            "tool_version": signed["tool_version"], "config_sha256": signed["config_sha256"],
            "axes": ctx["axes"], **extra}


def _dump(header: list[str], doc: dict) -> str:
    import yaml

    return "".join(f"# {h}\n" for h in header) + yaml.safe_dump(
        doc, sort_keys=False, default_flow_style=None, width=100)


def hiac_file(signed: dict, ctx: dict, *, node_name: str = NODES["hiac"]) -> str:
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
    params["signed_off"] = signed_off("hiac", signed)
    for k, v in (signed.get("verdict") or {}).items():
        params[f"verdict_{k}"] = v
    header = [signed_line(signed), f"configuration SHA-256 {signed['config_sha256']}"]
    return _dump(header, {node_name: {"ros__parameters": params}})


def ros2_admittance_file(signed: dict, ctx: dict, *,
                         node_name: str = NODES["ros2-admittance"]) -> str:
    """ros2_controllers' admittance_controller parameters (see the module notes)."""
    check_node_name(node_name)
    n = len(ctx["axes"])
    if any(a not in CARTESIAN[:3] for a in ctx["axes"]):
        raise ParameterError(f"the admittance controller's translational axes are x, y, z; "
                             f"the task axes are {ctx['axes']}", parameter="robot.axis")
    H = _diag(signed["inertia"], n, "inertia")
    C = _diag(signed["damping"], n, "damping")
    K = _diag(signed["stiffness"], n, "stiffness")
    if np.any(K <= 0):
        raise ParameterError(
            "ros2-admittance cannot carry K_d = 0: the admittance_controller computes its "
            "damping as D = 2 ζ √(M K), so a zero stiffness gets no damping whatever ζ is; "
            "give a target stiffness > 0, or export --to hiac", parameter="target.stiffness")
    zeta = C / (2.0 * np.sqrt(H * K))
    for name, vals, (lo, hi) in (("admittance.mass", H, ADMITTANCE_MASS),
                                 ("admittance.stiffness", K, ADMITTANCE_STIFFNESS)):
        if np.any(vals < lo) or np.any(vals > hi):
            raise ParameterError(f"{name} must be in [{lo:g}, {hi:g}] (the admittance_"
                                 f"controller's bounds), the signed value is {vals.tolist()}",
                                 parameter="target.inertia" if "mass" in name
                                 else "target.stiffness")
    if np.any(C < 0):
        raise ParameterError("a negative damping has no damping ratio", parameter="target.damping")
    sel = [False] * 6
    mass, ratio, stiff = [float(H[0])] * 6, [float(zeta[0])] * 6, [float(K[0])] * 6
    for i, a in enumerate(ctx["axes"]):
        j = CARTESIAN.index(a)
        sel[j], mass[j], ratio[j], stiff[j] = True, float(H[i]), float(zeta[i]), float(K[i])
    p: dict = {"admittance": {"selected_axes": sel, "mass": mass, "damping_ratio": ratio,
                              "stiffness": stiff, "joint_damping": 0.0},
               "ft_sensor": {"filter_coefficient": float(ctx["force_filter"])}}
    if ctx["base_frame"] is not None:
        p["ft_sensor"]["frame"] = {"id": ctx["tip_frame"]}
        p["kinematics"] = {"base": ctx["base_frame"], "tip": ctx["tip_frame"]}
        p["control"] = {"frame": {"id": ctx["base_frame"]}}
        p["fixed_world_frame"] = {"frame": {"id": ctx["base_frame"]}}
    a1 = ctx["alpha_one"]
    at_one = signed.get("duty_cycle") == 1.0
    signed_here = signed_off("ros2-admittance", signed)
    meta = _meta(signed, ctx, signed_off=signed_here,
                 loop="alpha = 1 (pure admittance); the HIAC switching is not carried",
                 alpha_one_stability=a1["verdict"],
                 alpha_one_max_spectral_radius=a1["max_spectral_radius"],
                 alpha_one_worst_stiffness=a1["worst_stiffness"],
                 reference_stiffness_signed=signed["reference_stiffness"],
                 not_carried=["reference_stiffness (the controller uses K'_d = K_d)",
                              "Lp, Lv (the downstream joint controller's)",
                              "the HIAC duty cycle and period"])
    what = ("signed off: the sign-off ran at alpha = 1" if signed_here else
            "NOT signed off: " + ("the sign-off did not pass" if at_one else
                                  f"the sign-off assessed alpha = {signed.get('duty_cycle')}, "
                                  "not this controller's alpha = 1"))
    header = [f"admittance_controller parameters from hiac-design {signed['tool_version']}: "
              "the alpha = 1 loop (pure admittance) only", what,
              f"alpha = 1 loop over k_e in {a1['stiffness_range']} N/m: stability "
              f"{a1['verdict']} (max rho {a1['max_spectral_radius']:.6g})",
              f"damping_ratio = C_d / (2 sqrt(H_d K_d)); joint_damping 0 (the signed loop "
              f"has none); configuration SHA-256 {signed['config_sha256']}"]
    if ctx["base_frame"] is None:
        header.append("kinematics, ft_sensor.frame, control.frame: no URDF robot is "
                      "configured; set them for your robot")
    return _dump(header, {node_name: {"ros__parameters": p}, META: {"ros__parameters": meta}})


def cartesian_impedance_file(signed: dict, ctx: dict, *,
                             node_name: str = NODES["cartesian-impedance"]) -> str:
    """A Franka-style Cartesian impedance controller's keys (see the module notes)."""
    check_node_name(node_name)
    n = len(ctx["axes"])
    H = _diag(signed["inertia"], n, "inertia")
    C = _diag(signed["damping"], n, "damping")
    K = _diag(signed["stiffness"], n, "stiffness")
    if np.ptp(K) != 0:
        raise ParameterError("a Cartesian impedance controller has one translational "
                             "stiffness: the axes' K_d must be equal", parameter="target.stiffness")
    k = float(K[0])
    lo, hi = TRANSLATIONAL_STIFFNESS
    if not lo <= k <= hi:
        raise ParameterError(f"translational_stiffness must be in [{lo:g}, {hi:g}] N/m for a "
                             f"Franka-style Cartesian impedance controller; K_d = {k:g}",
                             parameter="target.stiffness")
    m = np.asarray(ctx["robot_inertia"], dtype=float)
    zeta_signed = C / (2.0 * np.sqrt(H * K))
    zeta_here = 1.0 / np.sqrt(m)  # D = 2√K on inertia m: ζ = 2√K / (2√(m K))
    meta = _meta(signed, ctx, signed_off=signed_off("cartesian-impedance", signed),
                 loop="Cartesian impedance: no force feedback, inertia m, D = 2 sqrt(K)",
                 damping_ratio_signed=zeta_signed.tolist(),
                 damping_ratio_controller=zeta_here.tolist(), robot_inertia=m.tolist(),
                 translational_damping_for_signed_ratio=(2 * zeta_signed * np.sqrt(m * K)
                                                         ).tolist())
    header = [f"Cartesian impedance parameters from hiac-design {signed['tool_version']}: "
              "translational_stiffness = K_d; NOT signed off (this controller's loop is not "
              "the HIAC loop)",
              f"its damping 2 sqrt(K) gives the damping ratio 1/sqrt(m) = "
              f"{', '.join(f'{z:.4g}' for z in zeta_here)} on this robot's axis (m = "
              f"{', '.join(f'{v:.4g}' for v in m)} kg); the signed ratio is "
              f"{', '.join(f'{z:.4g}' for z in zeta_signed)}",
              "rotational_stiffness, nullspace_stiffness: not assessed, left to the controller",
              f"configuration SHA-256 {signed['config_sha256']}"]
    return _dump(header, {node_name: {"ros__parameters": {"translational_stiffness": k}},
                          META: {"ros__parameters": meta}})


_WRITERS = {"hiac": hiac_file, "ros2-admittance": ros2_admittance_file,
            "cartesian-impedance": cartesian_impedance_file}


def export_file(kind: str, signed: dict, ctx: dict, *, node_name: str | None = None) -> str:
    """The file of one export kind (raises :class:`ParameterError` with the reason where the
    controller cannot carry the gains)."""
    if kind not in KINDS:
        raise ParameterError(f"must be one of {', '.join(KINDS)}, got {kind!r}",
                             parameter="--to")
    return _WRITERS[kind](signed, ctx, node_name=node_name or NODES[kind])


def export_files(signed: dict, ctx: dict, *, node_name: str | None = None
                 ) -> dict[str, tuple[str, str | None, str]]:
    """Every export beside a report: kind → (file name, text or None, why not written).
    ``node_name`` names the HIAC node only (the controllers keep their own)."""
    out = {}
    if not ctx:  # a report built by hand, without run_signoff's controller context
        return {k: (FILES[k], None, "no controller context (the report was not made by "
                    "run_signoff)") for k in KINDS}
    for kind in KINDS:
        try:
            text = export_file(kind, signed, ctx,
                               node_name=node_name if kind == "hiac" else None)
            out[kind] = (FILES[kind], text, "")
        except ParameterError as exc:
            if kind == "hiac":
                raise
            out[kind] = (FILES[kind], None, str(exc))
    return out
