"""The sign-off's coupled check: every task axis of the robot, coupled, at every pose.

The one-axis model the other verdicts rest on reduces the robot to the mass the environment
sees along its axis. The controller runs on every task axis (HIAC and the Cartesian
impedance; the admittance rule holds the others at their reference), and the robot couples
them through its apparent-mass matrix and its estimate
(:class:`hiac_design.stage2.implementation.CoupledAxes`). On every cell — every pose of the
task x every environment of the signed range (its ends and the configured one) x every duty
cycle j/N (the controller's own where it does not switch) — this check decides the coupled
loop of all the robot's task axes and puts it beside the one-axis model's verdict.

The coupled verdict is taken: the check fails where the design's α is not stable on the
coupled loop at some pose or environment, and where the one-axis model calls a cell stable
that the coupled loop does not (a verdict elsewhere in the report that the coupling
overturns). A cell the one-axis model calls unstable and the coupled loop stable is named,
not failed (the one-axis verdicts err on the safe side there).
"""

from __future__ import annotations

import numpy as np

from ..design import Design
from ..robots.coupling import coupled_axes
from ..stage2.implementation import spectral_radius_batch
from ..stage2.implementation.coupled import coupled_stability
from ..stage2.switched import Verdict, classify
from .checks import Check, not_applicable, robot_cells, with_pose

__all__ = ["NAME", "coupled_check"]

NAME = "robot: every task axis, coupled by the robot, stable at the design's α"
WHY = ("The one-axis model sees the robot's mass along the environment's axis only; the "
       "controller runs on every task axis and the robot's apparent-mass matrix and its "
       "estimate couple them: the coupled loop must be stable, and must not overturn a "
       "one-axis verdict.")


def not_assessed(reason: str) -> Check:
    return not_applicable(NAME, WHY, reason)


def _pose_axis(design: Design, pose):
    """The design's axis at one pose: what the controller computes there, and the pose's
    one-axis m, m̂, b (the coupled model reads the matrices instead)."""
    axis = design.axes[0]
    return with_pose(axis.with_(**design.controller.spec.pose_changes(design, pose.q0)),
                     pose)


def coupled_map(design: Design) -> dict:
    """ρ of the coupled loop and of the one-axis model on every cell (see the module notes):
    per pose, arrays (environments, duty cycles)."""
    setup = design.robot
    ks, alphas = robot_cells(design)
    rows = []
    for pose in design.robot_poses.poses:
        base = _pose_axis(design, pose)
        one = spectral_radius_batch([base.with_(Gm=float(k)) for k in ks], alphas)
        # the controller's own kinematics on every axis at this pose
        others = design.controller.spec.other_axes(
            design.controller, setup, sensor_frame=design.config.robot.sensor_frame,
            q=pose.q0)
        res = [coupled_stability(coupled_axes(setup, base.with_(Gm=float(k)), q=pose.q0,
                                              others=others), alphas) for k in ks]
        rows.append({"pose": pose, "one_axis": one,
                     "coupled": np.array([r.spectral_radius for r in res]),
                     "share": np.array([r.dominant_share for r in res]),
                     "names": res[0].names, "tol": res[0].tolerance})
    return {"stiffness": ks, "alpha": alphas, "rows": rows}


def _roles(design: Design, names) -> str:
    """What runs on each task axis: the design's target or the controller file's own gains
    (and whether the file selects the axis: its force enters there)."""
    setup = design.robot
    own = setup.other_axes or (None,) * len(names)
    parts = []
    for i, n in enumerate(names):
        if i == setup.axis:
            parts.append(f"{n} the design's target, in contact")
        elif own[i] is not None and "Hd" in own[i]:
            g = own[i]
            parts.append(f"{n} the file's own M = {g['Hd']:g}, D = {g['Cd']:.4g}, K = "
                         f"{g['Kd']:g}" + ("" if g["selected"] else " (unselected: no force)"))
        else:
            parts.append(f"{n} the design's target, free")
    return "; ".join(parts)


def _beyond(design: Design, beyond: dict) -> str:
    """The axes the controller runs on that the robot's task lacks (``beyond``, none
    selected: a statement, not a verdict)."""
    setup = design.robot
    if not beyond:
        return ""
    said = ", ".join(beyond)
    return (f"; not modelled: {said}, where the controller runs too (unselected: no force, "
            f"its M, D, K act on the measured offset), which the {setup.name}'s task "
            f"({', '.join(setup.robot.task_axes)}) does not have"
            + ('; [robot] task = "pose" models the rotations'
               if hasattr(setup.robot, "frame_jacobian") else ""))


def _unmodelled(design: Design, lacking) -> Check:
    """Fail: the controller's file selects axes the robot's task does not have (they run on
    the robot, and nothing here judges them)."""
    setup, said = design.robot, ", ".join(lacking)
    task = ", ".join(setup.robot.task_axes)
    return Check(NAME, False, float(len(lacking)), "every axis the controller runs is a "
                 "task axis of the robot's model", WHY,
                 detail=(f"the controller file {design.controller.parameters!r} selects "
                         f"{said}, which the {setup.name}'s task ({task}) does not have: the "
                         "controller runs its admittance there with the file's gains, and no "
                         "model here judges those loops"),
                 remedy=(f"set admittance.selected_axes false on {said} in the controller "
                         "file (the sign-off signs the axes the robot's task has; the "
                         "complete file the export writes selects those only), or give "
                         '[robot] task = "pose" (a URDF robot: its rotation too)'))


def coupled_check(design: Design) -> Check:
    """The coupled loop of the robot's task axes on every cell (see the module notes)."""
    setup = design.robot
    beyond = design.controller.spec.unmodelled_axes(design.controller, setup.robot.task_axes)
    if any(beyond.values()):
        return _unmodelled(design, [a for a, sel in beyond.items() if sel])
    if len(setup.robot.task_axes) < 2:
        return not_assessed(f"the {setup.name} has one task axis: the one-axis model is the "
                            "coupled one")
    m = coupled_map(design)
    ks, alphas, rows = m["stiffness"], m["alpha"], m["rows"]
    j = int(np.argmin(np.abs(alphas - design.alpha_snapped)))
    tol = rows[0]["tol"]
    names = rows[0]["names"]
    overturned, safer, worst = [], [], None
    for r in rows:
        pos = ", ".join(f"{v:.4g}" for v in r["pose"].position)
        one = np.asarray(classify(r["one_axis"], tol=tol))
        cpl = np.asarray(classify(r["coupled"], tol=tol))
        for i, k in enumerate(ks):
            for jj in range(alphas.size):
                cell = (f"pose ({pos}) m, k_e = {k:g} N/m, α = {alphas[jj]:g}: one-axis ρ "
                        f"{r['one_axis'][i, jj]:.5g}, coupled ρ {r['coupled'][i, jj]:.5g}")
                if one[i, jj] == Verdict.STABLE and cpl[i, jj] != Verdict.STABLE:
                    overturned.append(cell)
                elif one[i, jj] != Verdict.STABLE and cpl[i, jj] == Verdict.STABLE:
                    safer.append(cell)
            rho = float(r["coupled"][i, j])
            if worst is None or not rho <= worst[0]:
                share = r["share"][i, j]
                worst = (rho, pos, float(k), names[int(np.argmax(share))],
                         float(np.max(share)))
    design_ok = worst[0] < 1 - tol
    cells = len(rows) * ks.size * alphas.size

    def listed(cells_, what):
        return (f"{len(cells_)} cells {what}: " + "; ".join(cells_[:3])
                + ("; …" if len(cells_) > 3 else "")) if cells_ else ""

    said = [s for s in (listed(overturned, "the one-axis model calls stable and the "
                                           "coupled loop does not"),
                        listed(safer, "one-axis unstable, coupled stable (the coupled "
                                      "verdict taken)")) if s]
    detail = (f"{cells} cells ({len(rows)} poses x {ks.size} environments "
              f"[{', '.join(f'{k:g}' for k in ks)}] N/m x {alphas.size} α) of the "
              f"{len(names)} task axes ({', '.join(names)}: {_roles(design, names)}) coupled "
              f"by the {setup.name}'s apparent-mass matrix and its estimate at each pose; "
              + ("; ".join(said) if said else "the one-axis and coupled verdicts agree on "
                 "every cell")
              + f"; at the design's α = {alphas[j]:g} the worst cell is pose ({worst[1]}) m, "
                f"k_e = {worst[2]:g} N/m: coupled ρ = {worst[0]:.6g} (margin "
                f"{1 - worst[0]:.3g}), its dominant mode {worst[4]:.0%} on {worst[3]}"
              + _beyond(design, beyond))
    remedy = ""
    own = setup.other_axes or (None,) * len(names)
    if not design_ok and "Hd" in (own[names.index(worst[3])] or {}):
        remedy = (f"the controller file's own gains on {worst[3]} are not stable on the "
                  f"{setup.name} at pose ({worst[1]}) m (coupled ρ = {worst[0]:.4g}, its mode "
                  f"mostly on {worst[3]}): change its admittance mass, damping_ratio or "
                  f"stiffness on {worst[3]} (the rule runs there whether the axis is selected "
                  "or not: selected_axes masks only the force)")
    elif not design_ok:
        remedy = (f"the design's α is not stable with the task axes coupled at pose "
                  f"({worst[1]}) m, k_e = {worst[2]:g} N/m (its mode mostly on {worst[3]}): "
                  "choose an α stable on the coupled loop, or a better estimate of the "
                  "robot's inertia ([robot] estimated_path, mass_scale)")
    elif overturned:
        remedy = ("the one-axis verdicts do not hold with the task axes coupled at the cells "
                  "named: sign at an α and over a range where both agree, or improve the "
                  "robot's inertia estimate (its off-diagonal error is what couples them)")
    return Check(NAME, design_ok and not overturned, float(len(overturned)),
                 "the design's α stable on the coupled loop at every pose and environment, "
                 "and no one-axis stable verdict overturned", WHY, detail=detail,
                 remedy=remedy)
