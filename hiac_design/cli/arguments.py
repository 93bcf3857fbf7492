"""The command line's arguments: the parser of every sub-command and the range syntax."""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

import numpy as np

from ..engines import engine_names
from ..exceptions import ParameterError
from ..exports import EXPORTS, export_names
from ..grids import Grids
from ..params import CONTACTS
from .common import EXIT_INVALID

__all__ = ["build_parser", "parse_range", "parse_stiffness"]


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        raise SystemExit(EXIT_INVALID)


def parse_range(text: str, *, name: str, low: float | None = None, high: float | None = None,
                positive: bool = False) -> np.ndarray:
    """``A0:A1:N`` → N evenly spaced points from A0 to A1 (``A`` alone is one point), each
    finite and within ``[low, high]`` (``> 0`` with ``positive``), blamed on the flag."""
    parts = text.split(":")
    values = None
    try:
        if len(parts) == 1:
            values = np.array([float(parts[0])])
        elif len(parts) == 3:
            lo, hi, num = float(parts[0]), float(parts[1]), int(parts[2])
            if num >= 1:
                values = np.linspace(lo, hi, num)
    except ValueError:
        pass
    if values is None:
        raise ParameterError(f"expected START:STOP:POINTS (e.g. 0:1:21) or one number, got "
                             f"{text!r}", parameter=name)
    if not np.all(np.isfinite(values)):
        raise ParameterError(f"must be finite numbers, got {text!r}", parameter=name)
    bad = ((low is not None and values.min() < low) or (high is not None and values.max() > high)
           or (positive and values.min() <= 0))
    if bad:
        want = ("> 0" if positive else f"in [{low:g}, {high:g}]" if low is not None
                and high is not None else f">= {low:g}" if low is not None else f"<= {high:g}")
        raise ParameterError(f"every value must be {want}, got {text!r}", parameter=name)
    return values


STIFFNESS_SYNTAX = "K, K1,K2,... or K0:K1[:N] (N/m)"


# the most environments one command line asks for (each is a period map or a run)
MAX_STIFFNESSES = 10_000


def parse_stiffness(text: str, *, name: str = "--environment-stiffness") -> np.ndarray:
    """The one syntax of a stiffness list on the command line, for every command.

    ``K`` (one), ``K1,K2,…`` (those), ``K0:K1`` (the two ends, K0 <= K1) or ``K0:K1:N``
    (N evenly spaced from K0 to K1); every value finite and >= 0 N/m (a passive
    environment). A command that takes an interval takes the one the values span.
    """
    try:
        if "," in text:
            values = np.array([float(v) for v in text.split(",")])
        else:
            parts = text.split(":")
            if len(parts) not in (1, 2, 3):
                raise ValueError
            ends = [float(p) for p in parts[:2]]
            if len(ends) == 2 and not ends[0] <= ends[1]:
                raise ParameterError(f"needs K0 <= K1, got {text!r}", parameter=name)
            if len(parts) == 3:
                num = int(parts[2])
                if num < 1:
                    raise ValueError
                if num > MAX_STIFFNESSES:  # refused before an array of that size exists
                    raise ParameterError(f"asks for {num} environments; at most "
                                         f"{MAX_STIFFNESSES} (a finer grid than that says "
                                         "nothing more)", parameter=name)
                values = np.linspace(ends[0], ends[1], num)
            else:
                values = np.array(ends)
    except ParameterError:
        raise  # the order of the ends or the count: said as it is, not as a syntax error
    except ValueError:
        raise ParameterError(f"expected {STIFFNESS_SYNTAX}, e.g. 20:1000 or 20,150,1000; got "
                             f"{text!r}", parameter=name) from None
    if values.size > MAX_STIFFNESSES:
        raise ParameterError(f"lists {values.size} environments; at most {MAX_STIFFNESSES}",
                             parameter=name)
    if not (values.size and np.all(np.isfinite(values)) and np.all(values >= 0)):
        raise ParameterError(f"must be finite and >= 0 N/m (a passive environment), got "
                             f"{text!r}", parameter=name)
    return values


def parse_approach(text: str) -> tuple[float, float]:
    """``D,V`` → (distance m, speed m/s), both finite and >= 0 (an argparse type)."""
    try:
        d, v = (float(x) for x in text.split(","))
        if np.isfinite(d) and np.isfinite(v) and d >= 0 and v >= 0:
            return d, v
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected DISTANCE,SPEED (m, m/s, >= 0), e.g. 0.01,0.05;"
                                     f" got {text!r}")


def _robot_run_flags(p: argparse.ArgumentParser) -> None:
    """--engine, --contact and --approach of the commands that run a robot."""
    p.add_argument("--engine", choices=engine_names(), default=None,
                   help="the plant (default: [robot] engine, else native)")
    p.add_argument("--contact", choices=CONTACTS, default=None,
                   help="how the robot meets the environment (default: [environment] "
                        "contact, else attached)")
    p.add_argument("--approach", type=parse_approach, default=None, metavar="D,V",
                   help="unilateral contact: start D m before the surface at V m/s")


def _cluster_flags(p: argparse.ArgumentParser) -> None:
    """--scheduler, --workers, --chunk-size of the commands whose cells a cluster can run."""
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the command's cells on a Dask cluster: a scheduler's address "
                        "(tcp://host:8786), local (a LocalCluster on this machine) or none "
                        "(this process); default: [compute] scheduler, else this process; "
                        "needs the cluster extra")
    p.add_argument("--workers", type=int, default=None,
                   help="processes of a --scheduler local cluster (default: [compute] "
                        "workers, else 2)")
    p.add_argument("--chunk-size", type=int, default=None,
                   help="cells per task on the cluster (default: [compute] chunk_size, "
                        "else the command's own: 64 robot runs, 48 environments of a map)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hiac-design",
                     description="Design and verify hybrid impedance and admittance control.")
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"hiac-design {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def add(name: str, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("config", nargs="?", default=None,
                       help="TOML configuration (default: the embedded Section 4 setup)")
        p.add_argument("--json", action="store_true", help="one JSON object on stdout")
        p.add_argument("--debug", action="store_true",
                       help="print the traceback of an internal error")
        p.add_argument("--quiet", action="store_true", help="no progress bars on stderr")
        p.add_argument("--explain", action="store_true",
                       help="say where each section of the configuration comes from and "
                            "which target would run, and stop (nothing is computed)")
        return p

    for group in (_stage1_commands, _stage2_commands, _robot_commands, _report_commands):
        group(add)  # in this order: the help lists them so
    return parser


def _stage1_commands(add) -> None:
    """Stage 1: ``lqr``, ``adp``, ``stiffness``."""
    add("lqr", "LQR-optimal target impedance (11), (12), (27)")
    p = add("adp", "impedance adaptation by ADP (Algorithm 1), checked against the ARE")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--samples", default=None, metavar="LOG",
                   help="learn from a logged experiment: the toolbox's CSV (t, xdot…, x…, "
                        "z…, u…), a ROS 2 bag folder ([log] topics) or a libfranka "
                        "logToCSV file (both through [robot]'s kinematics)")
    g.add_argument("--robot", choices=("two-link", "urdf"), default=None,
                   help="run Algorithm 1 online on the robot of [robot] (or the arm of "
                        "Table I), beside the LQR gain on the same robot")
    p.add_argument("--horizon", type=float, default=None,
                   help="seconds of the robot run (default: exploration + transition + 2 s)")
    p.add_argument("--effects", action="store_true",
                   help="with --robot: also run the experiment on the ideal robot and with "
                        "each effect alone (always done where the result is not trusted)")
    p.add_argument("--engine", choices=engine_names(), default=None,
                   help="with --robot: the plant (default: [robot] engine, else native)")
    p = add("stiffness", "environment <-> desired stiffness by (61)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--desired", type=float, help="desired stiffness k_d* (gives k_e)")
    g.add_argument("--environment", type=float, help="environment stiffness k_e (gives k_d*)")
    p.add_argument("--Q2", type=float, default=None, help="weight Q2 (default: config)")
    p.add_argument("--R", type=float, default=None, help="weight R (default: config)")


def _stage2_commands(add) -> None:
    """Stage 2: ``region``, ``cost``, ``duty-map``, ``simulate``, ``certify``, ``tune``."""
    p = add("region", "stability region over (α, δ): spectral radius of the period map")
    p.add_argument("--model", choices=("nominal", "implementation"), default="nominal")
    p.add_argument("--alpha", default=None, help="A0:A1:NA (default 0:1:21)")
    p.add_argument("--delta", default=None,
                   help="D0:D1:ND (default 0.002:0.2:21; implementation: 2 t_s … 40 t_s)")
    p.add_argument("--netcdf", default=None, help="also save the labelled result as netCDF")
    p.add_argument("--plot", default=None, help="also save ρ over (α, δ) as a PNG")
    _cluster_flags(p)
    p = add("cost", "J2 (60) and ρ of the implementation model at one duty cycle")
    p.add_argument("--alpha", type=float, default=None,
                   help="duty cycle (snapped to j/N; default: [switching] duty_cycle)")
    p.add_argument("--environment-stiffness", default=None, metavar="K1,K2,...",
                   help=f"also ρ and J2 at each of these environments, {STIFFNESS_SYNTAX} "
                        "(the configured one's stiffness replaced)")
    p = add("duty-map", "optimal duty cycle α* over desired stiffness (Section 3.5)")
    _cluster_flags(p)
    p = add("simulate", "nonlinear time-domain loop: Coulomb friction, seeded force noise")
    p.add_argument("--alpha", type=float, default=None, help="duty cycle (snapped to j/N)")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the force noise (default: [robot] seed with --robot, else 0)")
    p.add_argument("--robot", choices=("two-link", "urdf"), default=None,
                   help="run stage 2 on this robot instead of the one-axis loop")
    p.add_argument("--netcdf", default=None, help="with --robot: save the run as netCDF")
    p.add_argument("--csv", default=None,
                   help="with --robot: save t, x_X, x_Y, x_ref, F_e, τ1, τ2 as CSV")
    _robot_run_flags(p)
    _cluster_flags(p)
    p = add("certify", "LMI stability certificate (nominal or implementation model)")
    p.add_argument("--model", choices=("nominal", "implementation"), default="nominal")
    p.add_argument("--environment-stiffness", default=None, metavar="K0:K1",
                   help=f"the interval {STIFFNESS_SYNTAX} spans (default: [signoff] "
                        "environment_stiffness)")
    p = add("tune", "tune L_p, L_v for the worst-case J2 over a stiffness range (a coarse "
            "grid, a Nelder–Mead direct search, then IPOPT rounds)")
    p.add_argument("--environment-stiffness", default=None, metavar="K0:K1",
                   help=f"the interval {STIFFNESS_SYNTAX} spans (default: [signoff] "
                        "environment_stiffness)")
    p.add_argument("--design-points", type=int, default=Grids.tune_design,
                   help="environments IPOPT sees")
    p.add_argument("--check-points", type=int, default=Grids.tune_check,
                   help="environments the result is judged on")
    p.add_argument("--coarse", type=int, default=Grids.tune_coarse,
                   help="coarse start grid per gain")
    p.add_argument("--periods", default=None,
                   help="also choose δ among these comma-separated periods (multiples of t_s)")
    _cluster_flags(p)


def _robot_commands(add) -> None:
    """The robot's: ``axis``, ``validate``."""
    p = add("axis", "the per-axis model of a robot: m, m̂, b along the task axis at q0")
    p.add_argument("--robot", choices=("two-link", "urdf"), default=None,
                   help="the robot (default: [robot] kind, else the two-link arm of Table I)")
    p.add_argument("--axis", default=None, help="task axis (default: [robot] axis, else X)")
    p = add("validate", "the linear per-axis model against the robot: α* and J2 of both")
    p.add_argument("--robot", choices=("two-link", "urdf"), default=None,
                   help="the robot (default: [robot] kind, else the two-link arm of Table I)")
    p.add_argument("--environment-stiffness", default=None, metavar="K1,K2,...",
                   help=f"environments to compare on, {STIFFNESS_SYNTAX} (default: the "
                        "paper's 20,150,1000 N/m for the arm, the configured environment for "
                        "a URDF robot)")
    p.add_argument("--plot", default=None, help="also save J2 over α of both as a PNG")
    _robot_run_flags(p)
    _cluster_flags(p)


def _report_commands(add) -> None:
    """What is signed and shipped: ``signoff``, ``design``, ``passivity``, ``export``."""
    p = add("signoff", "gain sign-off report (report.html, report.json)")
    p.add_argument("-o", "--output", default="signoff-report",
                   help="output directory (default: ./signoff-report)")
    p.add_argument("--ros-node", default="hiac_controller",
                   help="node name of the ROS 2 parameter file gains.yaml")
    p.add_argument("--samples", default=None, metavar="LOG",
                   help="sign off the target learned from this log (CSV, ROS 2 bag or "
                        "libfranka; k_e by (61), α = α*)")
    p.add_argument("--require", choices=("both", "stability"), default="both",
                   help="the verdicts the exit status requires: both (exit 1 unless both "
                        "pass) or stability (exit 1 only when stability does not pass: "
                        "'unsafe' told from 'safe but not optimal')")
    _cluster_flags(p)
    p = add("design", "gains that pass the sign-off over the box (systune for HIAC), or what "
                      "must be measured better")
    p.add_argument("-o", "--output", default="design",
                   help="output directory (default: ./design): config.toml (your file with "
                        "the designed keys), its sign-off, design.json, design_tradeoff.png")
    p.add_argument("--candidates", type=int, default=None,
                   help="the Sobol sample's size (default: [design] candidates, 128)")
    p.add_argument("--refine", type=int, default=None,
                   help="the local stage's evaluations at most, 0 for none (default: "
                        "[design] refine, 160)")
    p.add_argument("--seed", type=int, default=None,
                   help="the sample's scrambling seed (default: [design] seed, 0)")
    _cluster_flags(p)  # the sample's candidates, one task each
    p = add("passivity", "passivity of the port the environment sees (stable with every "
                         "passive environment)")
    p.add_argument("--alpha", type=float, default=None,
                   help="duty cycle (default: [switching] duty_cycle, snapped to j/N)")
    p = add("export", "sign off and write one controller's parameter file")
    p.add_argument("--to", required=True, choices=export_names(),
                   help="; ".join(f"{k}: {e.summary}" for k, e in EXPORTS.items()))
    p.add_argument("-o", "--output", required=True, help="the YAML file to write")
    p.add_argument("--ros-node", default=None,
                   help="node name in the file (default: the controller's own)")
    p.add_argument("--samples", default=None, metavar="LOG",
                   help="sign off the target learned from this log (CSV, ROS 2 bag or "
                        "libfranka; k_e by (61), α = α*)")
    p.add_argument("--base", default=None, metavar="FILE",
                   help="ros2-admittance: your controller's parameter file; only the signed "
                        "keys are changed (the diff is printed)")
    p.add_argument("--release", choices=("rolling", "humble"), default=None,
                   help="ros2-admittance: the ros2_controllers release whose parameter "
                        "definitions the file is checked against (default rolling)")
    p.add_argument("--target", choices=("franka_ros", "franka_ros2"), default=None,
                   help="cartesian-impedance: Franka's software the file is for (default "
                        "franka_ros2)")


