"""ros2_controllers' ``admittance_controller`` on one axis, as its rule runs.

Its rule (``admittance_rule_impl.hpp``, ``calculate_admittance_rule``): the stiffness on the
measured offset of the sensor frame from its reference, the damping on the admittance velocity,
the damped pseudo-inverse, ``joint_damping``, its force filter from zero, and a joint loop
downstream with no −F̂ term (docs/controllers.md). """

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from ..ros2_params import pinv_factor
from ._base import Controller, Export, ReferenceTask, TaskSpec

__all__ = ["AdmittanceTask", "Ros2Admittance", "ros2_admittance_law"]


def ros2_admittance_law(x, xdot, p, p_dot, F_hat, reference, *, h, gains):
    """One update of ros2_controllers' admittance rule on the axis, and its joint loop.

    Per axis: the stiffness acts on the *measured* offset of the sensor frame from its
    reference, X = x − x0; the damping on the admittance velocity ṗ (the integrated one, not
    the measured); the Cartesian acceleration goes to the joints through the damped
    pseudo-inverse (JᵀJ + α I)⁻¹Jᵀ, whose gain along the axis is ``pinv_factor`` =
    eᵀJ(JᵀJ + αI)⁻¹Jᵀe (1/(1 + α) for J = 1); ``joint_damping`` subtracts from the joint
    acceleration:

        p̈ = g H_d⁻¹(F̂ − C_d ṗ − K_d (x − x0)) − c_j ṗ,
        ṗ⁺ = ṗ + h p̈,  p⁺ = p + h ṗ⁺   (semi-implicit Euler, as the controller integrates)

    The joint controller downstream tracks x0 + p⁺, ẋ0 + ṗ⁺ with no −F̂ term: a PD,
    F_c = m̂(L_p(x0 + p⁺ − x) + L_v(ẋ0 + ṗ⁺ − ẋ)), or with the acceleration fed forward
    (``downstream = "inverse-dynamics"``: + m̂(ẍ0 + p̈)).

    Parameters
    ----------
    x, xdot : the measured position and velocity.
    p, p_dot : the admittance offset and its velocity before this update.
    F_hat : the force the rule reads (delayed, filtered).
    reference : (x0, ẋ0, ẍ0), the reference and its derivatives at this update.
    h : the update period.
    gains : a mapping with the admittance's mass, damping and stiffness ``Hd``, ``Cd``,
        ``Kd``; the pseudo-inverse's gain along the axis ``pinv_factor`` and
        ``joint_damping`` (``admittance.joint_damping``); the joint loop's gains ``Lp``,
        ``Lv``, the inertia it assumes ``mhat`` and ``downstream`` ("pd" or
        "inverse-dynamics").

    Returns
    -------
    (F_c, p⁺, ṗ⁺, p̈) : the plant's input and the rule's new state and acceleration.
    """
    g = gains
    x0, x0_dot, x0_ddot = reference
    acc = (g["pinv_factor"] * (F_hat - g["Cd"] * p_dot - g["Kd"] * (x - x0)) / g["Hd"]
           - g["joint_damping"] * p_dot)
    p_dot = p_dot + h * acc
    p = p + h * p_dot
    Fc = g["mhat"] * (g["Lp"] * (x0 + p - x) + g["Lv"] * (x0_dot + p_dot - xdot))
    if g["downstream"] == "inverse-dynamics":
        Fc = Fc + g["mhat"] * (x0_ddot + acc)
    return Fc, p, p_dot, acc


class Ros2Admittance(Controller):
    """ros2_controllers' admittance rule and the joint loop after it (α = 1 always); its
    state on the axis is x_d = x0 + p, ẋ_d = ẋ0 + ṗ."""

    kind = "ros2-admittance"
    summary = "ros2_controllers' admittance_controller, its rule as written"
    fixed_alpha = 1.0
    plants = ("zoh", "semi-implicit-euler")
    substeps = False
    settings_keys = ("parameters", "node", "joint_damping", "kinematics_alpha")
    no_reference_stiffness = True
    filter_from_zero = True
    robot_period_map = True
    export = Export(
        "hiac_design.signoff.controllers:ros2_admittance_file", "ros2_admittance.yaml",
        "admittance_controller", signs="ros2-admittance", options=("base", "release", "diff"),
        summary="ros2_controllers' admittance_controller (the alpha = 1 loop)")
    design = "hiac_design.tunables:AdmittanceDesign"

    def command(self, g, ref, t, h, x, xm, xd, xd_dot, F_hat, impedance):
        # its state is the offset from the reference
        r0, r1, r2 = ref.x0(t), ref.rate(t, 1), ref.rate(t, 2)
        fc, p, p_dot, _ = ros2_admittance_law(x, xm, xd - r0, xd_dot - r1, F_hat,
                                              (r0, r1, r2), h=h, gains=g)
        return fc, (p, p_dot)

    def advance(self, g, ref, t, h, xd, xd_dot, memo):
        p, p_dot = memo  # x_d = x0 + p, ẋ_d = ẋ0 + ṗ at the next update
        return ref.x0(t + h) + p, ref.rate(t + h, 1) + p_dot

    def start(self, x_init, x0, x0_dot, zero):
        return x0, x0_dot  # at its reference, offset 0

    def check_axis(self, axis) -> None:
        super().check_axis(axis)
        if axis.integrator != "semi-implicit-euler":
            raise ParameterError('the admittance rule integrates by semi-implicit Euler '
                                 '(joint_vel += acc dt; joint_pos += joint_vel dt): set '
                                 'desired_integrator = "semi-implicit-euler"',
                                 parameter="desired_integrator")
        if not (np.isfinite(axis.joint_damping) and axis.joint_damping >= 0):
            raise ParameterError("must be finite and >= 0 (admittance.joint_damping)",
                                 parameter="joint_damping")
        if not (np.isfinite(axis.pinv_factor) and 0 < axis.pinv_factor <= 1):
            raise ParameterError("the damped pseudo-inverse's gain along the axis is in "
                                 "(0, 1]", parameter="pinv_factor")

    def rule(self, design) -> dict:
        """The rule's numbers (its file's gains, joint damping, pseudo-inverse damping,
        filter coefficient, the pseudo-inverse's gain along the axis ``pinv_factor``) for the
        design's task axis; the file's joints the robot's."""
        if design.n != 1:
            raise ParameterError("the admittance controller is signed per axis here; give a "
                                 "1-DOF configuration (its [robot] axis)", parameter="controller")
        settings, robot = design.controller, design.robot
        axis = "z" if robot is None else str(robot.task_axis).lower()
        rule = settings.rule(axis)
        if robot is not None:  # the file's joints must be this robot's
            settings.check_joints(rule, getattr(robot.robot, "joint_names", ()))
        # the damped pseudo-inverse's gain along the task axis, as kinematics_interface_kdl
        # computes it: the full 6-row Jacobian at the sensor frame (its file's ft_sensor.frame
        # .id, else [robot] sensor_frame) at the start pose; a robot without a sensor frame
        # (the two-link arm) its task Jacobian; no robot: J = 1
        gain, where = _pinv_gain(design, rule, None if robot is None else robot.q0)
        return {**rule, "pinv_factor": gain, "pinv_from": where}

    def pose_changes(self, design, q) -> dict:
        """The damped pseudo-inverse's gain along the axis at the configuration ``q``: the
        plugin computes its Jacobian at every update, so a pose of the task has its own."""
        return {"pinv_factor": _pinv_gain(design, design.controller_rule, q)[0]}

    def axis_changes(self, settings, implementation, rule) -> dict:
        """The joint damping, the pseudo-inverse's gain ``rule["pinv_factor"]`` and the filter
        coefficient (the file's where ``[implementation]`` gives none; one that differs from
        the file's is refused)."""
        ch: dict = {"joint_damping": rule["joint_damping"], "pinv_factor": rule["pinv_factor"]}
        im = implementation
        if im.force_filter is None and im.force_filter_cutoff is None:
            ch["force_filter"] = rule["filter_coefficient"]
        elif settings.parameters is not None and abs(im.filter_coefficient
                                                     - rule["filter_coefficient"]) > 1e-12:
            raise ParameterError(
                f"[implementation] force_filter ({im.filter_coefficient:g}) differs from the "
                f"controller file's ft_sensor.filter_coefficient "
                f"({rule['filter_coefficient']:g}); the file is what runs",
                parameter="implementation.force_filter")
        return ch

    def describe(self, settings, axis) -> dict:
        out = super().describe(settings, axis)
        out.update(joint_damping=axis.joint_damping, pinv_factor=axis.pinv_factor)
        out.update({k: v for k, v in (("parameters", settings.parameters),
                                      ("node", settings.node)) if v is not None})
        return out

    def other_axes(self, settings, setup, *, sensor_frame=None, q=None) -> tuple:
        """Every other task axis as the rule runs it there: with its file's M, D, K (the rule
        runs on all six axes; ``selected_axes`` masks only the force: admittance_rule
        _impl.hpp, F_control.cwiseProduct(selected_axes), while −D Ẋ − K X act on every
        axis), whether the file selects it, and the damped pseudo-inverse's gain along it at
        ``q`` (default q0). Without a file the design's gains, unselected, as the complete
        file the export writes gives the other axes the task axis' values."""
        from ..ros2_params import CARTESIAN

        names = [str(n).lower() for n in setup.robot.task_axes]
        rule = settings.rule(names[setup.axis])
        settings.check_joints(rule, getattr(setup.robot, "joint_names", ()))  # its frames next
        gains, _ = _pinv_gains(setup, *_sensor(settings, rule, sensor_frame), rule["alpha"],
                               setup.q0 if q is None else q)
        got = settings.axis_gains(names) if all(c in CARTESIAN for c in names) else None
        out = []
        for i, c in enumerate(names):
            own = None if got is None else got[c]
            out.append(None if i == setup.axis else {
                "pinv_factor": gains[i], "selected": bool(own and own["selected"]),
                **({} if own is None else {"Hd": own["inertia"], "Cd": own["damping"],
                                           "Kd": own["stiffness"], "Kd_ref": own["stiffness"]})})
        return tuple(out)

    def unmodelled_axes(self, settings, names) -> dict[str, bool]:
        from ..ros2_params import CARTESIAN

        got = settings.axis_gains(CARTESIAN)
        have = {str(n).lower() for n in names}
        return {c: got is not None and got[c]["selected"] for c in CARTESIAN if c not in have}

    def task_controller(self, spec: TaskSpec):
        return AdmittanceTask(spec)

    def export_context(self, design) -> dict:
        return {"joint_damping": design.axes[0].joint_damping,
                "alpha": design.controller_rule["alpha"]}


def _pinv_gain(design, rule, q) -> tuple[float, str]:
    """The gain along the task axis of the Cartesian step through the rule's damped
    pseudo-inverse at the configuration ``q`` (:func:`_pinv_gains`; no robot, ``q`` None:
    J = 1), and where it came from."""
    robot = design.robot
    if q is None or robot is None:
        return pinv_factor(np.ones((1, 1)), 0, rule["alpha"]), "J = 1 (no robot)"
    fallback = design.config.robot.sensor_frame if design.config.robot is not None else None
    gains, where = _pinv_gains(robot, *_sensor(design.controller, rule, fallback),
                               rule["alpha"], q)
    return gains[robot.axis], where


def _sensor(settings, rule, fallback) -> tuple[str | None, str]:
    """The sensor frame the rule's kinematics use (its file's ft_sensor.frame.id, else
    ``[robot] sensor_frame``) and the key that names it."""
    if rule.get("sensor_frame"):
        return str(rule["sensor_frame"]), settings.key("parameters")
    return fallback, "robot.sensor_frame"


def _pinv_gains(setup, sensor, key: str, alpha: float, q) -> tuple[list[float], str]:
    """The gain along each task axis of the robot (``setup``) of the Cartesian step through
    the rule's damped pseudo-inverse at ``q``, as kinematics_interface_kdl computes it: the
    full 6-row Jacobian at the sensor frame (the file's ft_sensor.frame.id, else [robot]
    sensor_frame: ``key`` names it), row by task axis; a robot without a sensor frame (the
    two-link arm) its task Jacobian. And where it came from."""
    from ..ros2_params import CARTESIAN

    robot = setup.robot
    if sensor is not None and hasattr(robot, "frame_jacobian"):
        if not robot.has_frame(sensor):  # named by the key that gave it (``key``)
            said = ("the file's ft_sensor.frame.id" if key != "robot.sensor_frame" else
                    "the F/T sensor's frame")
            raise ParameterError(f"{said} {sensor!r} is not a frame of the robot's model: the "
                                 "controller's kinematics would fail at every update; name "
                                 "one of its links", parameter=key)
        J = robot.frame_jacobian(q, sensor)
        rows = [CARTESIAN.index(str(n).lower()) for n in robot.task_axes]
        where = f"the 6-row Jacobian at {sensor} (kinematics_interface_kdl's)"
    else:
        J, rows = robot.jacobian(q), list(range(len(robot.task_axes)))
        where = "the task Jacobian (no sensor frame)"
    return [pinv_factor(J, r, alpha) for r in rows], where


class AdmittanceTask(ReferenceTask):
    """The admittance rule and its joint loop on a robot (a
    :class:`hiac_design.robots.loop.TaskController`): :func:`ros2_admittance_law` per run on
    every task axis, as the controller runs it — the environment's axis with the design's
    target, the others with their file's M, D, K (``TaskSpec.other_axes``; without a file the
    design's, as the complete file writes them) — and the force only on the axes selected
    (``selected_axes`` masks the force alone). The joint loop is the
    computed torque of the estimated model on v = L_p(x0 + p − x) + L_v(ẋ0 + ṗ − ẋ) (+ ẍ0 + p̈
    with ``downstream = "inverse-dynamics"``), with no −ĴᵀF̂ term: m̂ v along the axis, the
    linear model's F_c.

    Not modelled here (said where the robots run it, docs/controllers.md): the rule's
    integration in joint space — its damped pseudo-inverse enters by its gain along the axis
    at the start pose (``pinv_factor``, as in the linear model), not as the plugin's Jacobian
    at every pose — and a joint loop in joint coordinates.
    """

    cancels_force = False

    def __init__(self, spec: TaskSpec):
        super().__init__(spec)
        a = spec.axis_model
        selected = np.eye(spec.nt)[spec.axis]  # the environment's axis, and those its file
        hd, cd, kd = self.hd, self.cd, self.kd  # selects; every axis with its own gains
        pinv = np.full((1, spec.nt), float(a.pinv_factor))
        if spec.other_axes is not None:
            hd, cd, kd = (np.repeat(v, spec.nt, axis=1) for v in (hd, cd, kd))
            for i, g in enumerate(spec.other_axes):
                if g is not None and i != spec.axis:
                    selected[i] = float(g["selected"])
                    pinv[0, i] = g["pinv_factor"]
                    if "Hd" in g:
                        hd[:, i], cd[:, i], kd[:, i] = g["Hd"], g["Cd"], g["Kd"]
        self.selected = selected[None, :]
        self.gains = {"Hd": hd, "Cd": cd, "Kd": kd,
                      "pinv_factor": pinv, "joint_damping": a.joint_damping,
                      "Lp": spec.Lp, "Lv": spec.Lv, "mhat": 1.0, "downstream": a.downstream}

    def command(self, k, s, pos, xdot, F_hat):
        sp = self.spec
        ref = tuple(np.broadcast_to(v, pos.shape) for v in
                    (sp.x0(k, s), sp.rate(k, s, 1), sp.rate(k, s, 2)))
        v, self.p, self.pv, _ = ros2_admittance_law(pos, xdot, self.p, self.pv,
                                                    F_hat * self.selected, ref, h=sp.h,
                                                    gains=self.gains)
        return v
