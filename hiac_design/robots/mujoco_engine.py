"""MuJoCo as a second engine for the robot in the loop: the same controller, another plant.

Everything the toolbox simulates on a robot is written here twice: by the native plants (the
arm's casadi equations, a URDF robot through Pinocchio or its compiled casadi form) and by
MuJoCo, an engine none of it was written with. Only the plant changes: the controller, its
conventions, the noise and the sensor timing stay those of :func:`~.loop.run_robot`.

The model (built with MuJoCo's ``MjSpec``):

- the robot: a URDF robot's file with its ``<visual>`` and ``<collision>`` elements dropped
  (the dynamics need no mesh) and its locked joints made fixed (at 0, where Pinocchio locks
  them); the two-link arm as generated MJCF — point masses m1, m2 at the links' ends, hinges
  about z, gravity along −Y. Joint damping is the robot's viscous friction c_v, Coulomb
  friction MuJoCo's ``frictionloss`` (a dry-friction constraint with stiction, where the
  native plants have τ_c sign(q̇): the one term the engines model differently). Joint limits
  are enforced by neither engine (they are reported: :func:`~.reports.limits_report`). One
  motor per joint, unbounded.
- the environment of (6): a body of mass H_m on a slide joint along the task axis, with the
  joint's spring G_m (at rest where the end effector is at q0) and damper C_m — exactly the
  mass–spring–damper, in the engine's own units — compensated for gravity (the linear
  environment has none).

  A massless environment is given the mass G_m h² (h the step; 1e-6 kg at least), so that
  its own mode, ω h <= 1, stays within RK4's stability (its momentum on impact, G_m h v/2,
  is the residue a hard contact adds).

  *attached*: the environment rides on the end effector along the axis only: a taut string
  (a tendon) 100 m long along the axis, from the end effector to a point on the slide body,
  held at its length by an equality constraint made nearly hard (``solimp`` 0.9999,
  ``solref`` two time steps): it transmits the axis' force and, to δ/100 m, nothing across.
  (A point-to-point weld would also hold the hand sideways, and light sideways slides make
  MuJoCo's regulariser soften the constraint: both were measured to move J2 by percents.)
  *unilateral*: a plate on the slide body and a 5 mm sphere at the end effector meet through
  MuJoCo's contact solver (frictionless, one condition per contact, the same
  near-hard ``solimp``, critically damped): the plate can be pushed, never pulled, and may
  leave the end effector and ring on its own spring.
- integration: MuJoCo's RK4 at half the native plant's step (:data:`REFINE`); the force the
  sensor reads is the force between the end effector and the environment (MuJoCo's ``force``
  sensor on a massless face of the slide body), at the state and torque the loop asks for.

Runs advance together through ``mujoco.rollout`` (one model per run: the runs differ in k_e;
threads as the machine has cores).
"""

from __future__ import annotations

import copy
import os
import xml.etree.ElementTree as ET

import numpy as np

from .._install import install_hint
from ..exceptions import NotApplicableError, ParameterError
from ..params import CONTACTS

__all__ = ["MujocoPlant", "mujoco_spec"]

LIGHT = 1e-6           # kg: the least mass of the environment's body (MuJoCo needs one)
HARD_IMP = [0.9999, 0.9999, 0.001, 0.5, 2.0]  # solimp of the contact and the attachment
SPHERE = 0.005         # m: the end effector's contact sphere
ANCHOR = 100.0         # m: the attached environment's string length
# MuJoCo steps per native RK4 step: its constraints (the attachment, the contact) are soft
# with a time constant of two steps, a compliance ∝ step² in series with the environment
# (J2 3e-3 off at 1500 N/m with the native step, 8e-4 at half of it)
REFINE = 2
HUGE = 1e9  # N·m: a torque beyond this is a diverged run's (MuJoCo refuses 1e10)
CONTACT_DAMPRATIO = 1.0  # critically damped, as MuJoCo's default


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:  # the robots extra is not installed
        raise NotApplicableError(f"the MuJoCo engine needs mujoco: {install_hint('robots')}",
                                 parameter="engine") from exc
    return mujoco


def _coef(value: float):
    """A joint's damping or stiffness: MuJoCo 4 takes a polynomial (linear term first)."""
    return [float(value), 0.0, 0.0]


def _urdf_text(robot) -> str:
    """The robot's URDF with no meshes and its locked joints fixed, kept body by body."""
    root = ET.parse(robot.path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for j in root.iter("joint"):
        if j.get("name") in robot.locked:
            j.set("type", "fixed")
    for e in root.findall("mujoco"):
        root.remove(e)
    c = ET.SubElement(ET.SubElement(root, "mujoco"), "compiler")
    c.set("fusestatic", "false")   # keep every link a body: the frame stays one
    c.set("discardvisual", "true")
    return ET.tostring(root, encoding="unicode")


def _arm_text(arm) -> str:
    """The two-link arm of (63) as MJCF: point masses at the links' ends."""
    (m1, m2), (l1, l2) = arm.link_masses, arm.link_lengths
    tiny = "1e-9 1e-9 1e-9"  # a point mass (MuJoCo needs a positive inertia)
    return f"""<mujoco model="two_link">
  <worldbody>
    <body name="link1">
      <joint name="joint1" type="hinge" axis="0 0 1"/>
      <inertial pos="{l1!r} 0 0" mass="{m1!r}" diaginertia="{tiny}"/>
      <body name="link2" pos="{l1!r} 0 0">
        <joint name="joint2" type="hinge" axis="0 0 1"/>
        <inertial pos="{l2!r} 0 0" mass="{m2!r}" diaginertia="{tiny}"/>
        <body name="end_effector" pos="{l2!r} 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>"""


def mujoco_spec(robot, *, q0, axis: int, contact: str = "attached", surface: float,
                side: float = 1.0, timestep: float, stiffness: float = 0.0,
                environment_inertia: float = 0.0, environment_damping: float = 0.0):
    """The MjSpec of ``robot`` with the environment of (6) along task ``axis`` (see the
    module notes). ``surface``: the environment's rest position along the axis (world, m);
    ``side``: +1 if the environment lies toward +axis of the surface (the end effector pushes
    it along +axis), −1 toward −axis."""
    from .two_link import TwoLinkArm

    mj = _mujoco()
    if contact not in CONTACTS:
        raise ParameterError(f"must be one of {', '.join(CONTACTS)}, got {contact!r}",
                             parameter="contact")
    arm = isinstance(robot, TwoLinkArm)
    spec = mj.MjSpec.from_string(_arm_text(robot) if arm else _urdf_text(robot))
    spec.option.timestep = float(timestep)
    spec.option.integrator = mj.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, -robot.g, 0.0] if arm else [0.0, 0.0, -9.81]
    frame = "end_effector" if arm else robot.frame
    ee = spec.body(frame)
    if ee is None:
        raise ParameterError(f"{frame!r} is not a link of the URDF, so MuJoCo has no body for "
                             "it; give a link as the frame", parameter="robot.frame")
    cv = np.diag(robot.viscous_friction())
    tc = float(robot.joint_coulomb_friction)
    joints = list(spec.joints)
    if len(joints) != robot.dof:
        raise ParameterError(f"MuJoCo reads {len(joints)} moving joints, Pinocchio {robot.dof};"
                             " give a serial chain of revolute or prismatic joints",
                             parameter="robot.path")
    for j, c in zip(joints, cv, strict=True):
        j.damping = _coef(c)
        j.frictionloss = tc
        j.limited = mj.mjtLimited.mjLIMITED_FALSE  # reported, not enforced (as natively)
        j.armature = 0.0
        spec.add_actuator(name=f"tau_{j.name}", target=j.name,
                          trntype=mj.mjtTrn.mjTRN_JOINT,
                          ctrllimited=mj.mjtLimited.mjLIMITED_FALSE)
    # where the end effector is at q0 (world coordinates), and the environment's axis
    probe = spec.compile()
    d = mj.MjData(probe)
    d.qpos[:] = np.asarray(q0, dtype=float)
    mj.mj_kinematics(probe, d)
    p_ee = d.xpos[probe.body(frame).id].copy()
    e = np.eye(3)[axis]
    rest = p_ee.copy()
    rest[axis] = float(surface)
    step2 = 2.0 * float(timestep)
    env = spec.worldbody.add_body(name="environment", pos=rest.tolist())
    env.mass, env.inertia, env.explicitinertial = max(environment_inertia, LIGHT), [LIGHT] * 3, True
    env.gravcomp = 1.0
    env.add_joint(name="environment_slide", type=mj.mjtJoint.mjJNT_SLIDE, axis=e.tolist(),
                  stiffness=_coef(stiffness), damping=_coef(environment_damping),
                  springref=0.0, limited=mj.mjtLimited.mjLIMITED_FALSE)
    face = env.add_body(name="environment_face")
    # the face is welded to the slide body and massless: the force sensor on it reads the
    # end effector's force on the environment and nothing else
    face.add_site(name="environment_sensor")
    spec.add_sensor(name="environment_force", type=mj.mjtSensor.mjSENS_FORCE,
                    objtype=mj.mjtObj.mjOBJ_SITE, objname="environment_sensor")
    ee.add_site(name="ee_site")
    if contact == "attached":
        # a taut string along the axis from the end effector to a point ANCHOR m away on the
        # environment, held at its length: it transmits the force along the axis only (a
        # sideways motion δ changes its length by δ²/(2·ANCHOR), its direction by δ/ANCHOR)
        face.add_site(name="environment_anchor", pos=(e * ANCHOR).tolist())
        t = spec.add_tendon(name="environment_string")
        t.wrap_site("ee_site")
        t.wrap_site("environment_anchor")
        eq = spec.add_equality(type=mj.mjtEq.mjEQ_TENDON, objtype=mj.mjtObj.mjOBJ_TENDON,
                               name1="environment_string", solref=[step2, 1.0],
                               solimp=HARD_IMP)
        # MuJoCo holds l − l(qpos0) = data[0]; the string's length at q0 is ANCHOR
        m0 = spec.compile()
        d0 = mj.MjData(m0)
        mj.mj_forward(m0, d0)
        data = np.zeros(len(eq.data))
        data[0] = ANCHOR - float(d0.ten_length[0])
        eq.data = data
        spec.option.disableflags |= int(mj.mjtDisableBit.mjDSBL_CONTACT)
    else:
        # the plate's face at the surface, toward the end effector (−side); the sphere's
        # surface touches it when the end effector's point is at the surface
        half = 0.05
        face.add_geom(name="environment_plate", type=mj.mjtGeom.mjGEOM_BOX,
                      size=[half if i != axis else 0.005 for i in range(3)],
                      pos=(e * side * (0.005 + SPHERE)).tolist(),
                      contype=1, conaffinity=2, condim=1, solref=[step2, CONTACT_DAMPRATIO],
                      solimp=HARD_IMP, density=0.0, margin=0.0)
        ee.add_geom(name="ee_sphere", type=mj.mjtGeom.mjGEOM_SPHERE, size=[SPHERE, 0, 0],
                    contype=2, conaffinity=1, condim=1, solref=[step2, CONTACT_DAMPRATIO],
                    solimp=HARD_IMP,
                    density=0.0, margin=0.0)
    return spec


class MujocoPlant:
    """(hold, sensor) of :func:`~.loop.run_robot` by MuJoCo (see the module notes).

    The environment's slide is state the loop does not see: it is kept here between calls.
    ``env``: the rows of :data:`~.environment.ENV_ROWS` (H_m, C_m, G_m, a_c, contact, side).
    """

    def __init__(self, robot, *, steps: int, h: float, axis: int, env: np.ndarray, q0,
                 contact: str = "attached", side: float = 1.0,
                 threads: int | None = None, refine: int = REFINE):
        mj = _mujoco()
        from mujoco import rollout

        self._mj = mj
        env = np.asarray(env, dtype=float)
        R = env.shape[1]
        Hm, Cm, ac = float(env[0, 0]), float(env[1, 0]), float(env[3, 0])
        h, steps = h / int(refine), int(steps) * int(refine)
        spec = mujoco_spec(robot, q0=q0, axis=axis, contact=contact, surface=ac, side=side,
                           timestep=h, stiffness=0.0, environment_inertia=Hm,
                           environment_damping=Cm)
        base = spec.compile()
        self.models = []
        slide = base.joint("environment_slide").id
        for r in range(R):  # the runs differ in k_e (and may in H_m, C_m)
            m = copy.copy(base)
            m.jnt_stiffness[slide] = env[2, r]
            m.dof_damping[m.jnt_dofadr[slide]] = env[1, r]
            # a free plate (a unilateral contact lost) rings on its own spring at
            # ω = √(G_m/H_m): a mass below G_m h² (ω h > 1) would make RK4 unstable
            m.body_mass[m.body("environment").id] = max(env[0, r], env[2, r] * h * h, LIGHT)
            self.models.append(m)
        n = robot.dof
        self.steps = int(steps)
        nth = threads or max(1, min(R, os.cpu_count() or 1))
        self.datas = [mj.MjData(base) for _ in range(nth)]
        # one pool for the whole run (a pool per call costs more than a short rollout);
        # a single thread rolls out on the calling thread
        self._pool = rollout.Rollout(nthread=nth if nth > 1 else 0)
        # every run's state (the robot's part is the loop's at each hold; the environment's
        # slide starts at rest)
        d = mj.MjData(base)
        d.qpos[:n] = np.asarray(q0, dtype=float)
        mj.mj_forward(base, d)
        spec_state = mj.mjtState.mjSTATE_FULLPHYSICS
        s = np.empty(mj.mj_stateSize(base, spec_state))
        mj.mj_getState(base, d, s, spec_state)
        self.state = np.tile(s, (R, 1))
        self.qadr = np.array([base.jnt_qposadr[j] for j in range(base.njnt)][:n])
        self.vadr = np.array([base.jnt_dofadr[j] for j in range(base.njnt)][:n])
        self._slide = (int(base.jnt_qposadr[slide]), int(base.jnt_dofadr[slide]))
        self._robot, self._p0 = robot, np.asarray(robot.position(np.asarray(q0, dtype=float)),
                                                  dtype=float)
        self._contact = contact
        self._qpos0 = 1  # the state's layout: time, qpos, qvel, act, ...
        self._vel0 = 1 + base.nq
        self.axis = axis
        self._cache = None   # (tau, force) of the state the last hold ended in
        self.h = float(h)
        self.dead = np.zeros(R, dtype=bool)
        self.warnings: list[str] = []  # MuJoCo's messages about runs it had to reset

    def place_environment(self, Q, V) -> None:
        """Put every run's environment where an attached one is with the robot at (Q, V): its
        slide displaced and moving with the end effector along the axis. A run that starts
        anywhere but at q0 at rest (the robot's period map, :mod:`.floquet`) would otherwise
        start with the near-hard attachment stretched."""
        if self._contact != "attached":
            raise ParameterError("an environment is placed with the robot only when it is "
                                 "attached", parameter="contact")
        Q, V = np.atleast_2d(Q), np.atleast_2d(V)
        pos = np.asarray(self._robot.position(Q), dtype=float)[:, self.axis]
        J = np.asarray(self._robot.jacobian(Q), dtype=float)
        vel = np.einsum("rij,rj->ri", J, V)[:, self.axis]
        self.state[:, self._qpos0 + self._slide[0]] = pos - self._p0[self.axis]
        self.state[:, self._vel0 + self._slide[1]] = vel

    def _put(self, Q, V):
        s = self.state
        s[:, self._qpos0 + self.qadr] = Q
        s[:, self._vel0 + self.vadr] = V

    def _roll(self, T, nstep):
        # A run that diverged is dead: its torque is held at zero (MuJoCo would warn about a
        # non-finite or huge control and reset the run to its model's q = 0, which the loop
        # must not mistake for a state), and its state is reported non-finite to the loop.
        T = np.array(T, dtype=float)
        self.dead |= ~np.all(np.isfinite(T) & (np.abs(T) < HUGE), axis=1)
        T[self.dead] = 0.0
        ctrl = np.repeat(T[:, None, :], nstep, axis=1)
        t_end = self.state[:, 0] + nstep * self.h
        # MuJoCo's warning of a run it resets goes to the run's record, not to the terminal
        previous = self._mj.get_mju_user_warning()
        self._mj.set_mju_user_warning(self.warnings.append)
        try:
            state, sens = self._pool.rollout(self.models, self.datas, self.state, ctrl,
                                             nstep=nstep)
        finally:
            self._mj.set_mju_user_warning(previous)
        # MuJoCo resets a run whose accelerations blew up: its clock starts again
        self.dead |= np.abs(state[:, -1, 0] - t_end) > 0.5 * self.h
        return state, sens

    def _force(self, sens):
        # the force sensor reads, in the world-aligned frame of the massless face, the force
        # the face receives from its parent, the environment's body; the face being massless,
        # that is the opposite of the end effector's push on it, i.e. F_e, the environment's
        # force on the end effector, along the axis
        return sens[..., self.axis]

    def hold(self, Q, V, T, env):
        self._put(Q, V)
        state, sens = self._roll(T, self.steps + 1)  # one more step: its sensor is t_k⁻'s
        self.state = state[:, self.steps - 1].copy()
        self._cache = (np.array(T, dtype=float), self._force(sens[:, self.steps]))
        Qn = self.state[:, self._qpos0 + self.qadr].copy()
        Vn = self.state[:, self._vel0 + self.vadr].copy()
        Qn[self.dead], Vn[self.dead] = np.nan, np.nan
        return Qn, Vn

    def sensor(self, Q, V, T, env):
        if self._cache is not None and np.array_equal(self._cache[0], T):
            return self._cache[1].copy()
        self._put(Q, V)
        _, sens = self._roll(T, 1)  # the sensor at the state, with this torque
        return self._force(sens[:, 0])


def plant(robot, *, steps: int, h: float, runs: int, axis: int, env, q0, contact: str,
          side: float, work: int = 0):
    """The engine "mujoco" (:mod:`hiac_design.engines`): (hold, sensor) of a
    :class:`MujocoPlant` with the environment's slide and contact in MuJoCo."""
    p = MujocoPlant(robot, steps=steps, h=h, axis=axis, env=env, q0=q0, contact=contact,
                    side=side)
    return p.hold, p.sensor


def placed_plant(robot, *, steps: int, h: float, axis: int, env, q0, state):
    """The engine "mujoco" placed at a loop state (:attr:`hiac_design.engines.Engine.placed`):
    its environment's slide put where the attached environment is at ``state`` (the robot's
    period map starts every run there)."""
    p = MujocoPlant(robot, steps=steps, h=h, axis=axis, env=env, q0=q0, contact="attached")
    p.place_environment(state.q, state.qd)
    return p.hold, p.sensor
