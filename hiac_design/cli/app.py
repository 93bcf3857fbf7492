"""Command line: ``hiac-design <command> [CONFIG] [--json]`` (docs/reference/cli.md).

Exit codes: 0 success; 1 a sign-off check failed or a result is not usable (unstable,
diverged, not converged); 2 invalid input (one line on stderr that names the key or flag and
the fix, no traceback); 3 an internal error (one line; the traceback with ``--debug``).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence

from ..config import Config, load_config
from ..design import blame
from ..exceptions import HiacError, SolverError
from . import commands as c
from .arguments import build_parser
from .common import EXIT_FAILED, EXIT_INTERNAL, EXIT_INVALID
from .robot import cmd_axis, cmd_validate
from .stack import cmd_export, cmd_passivity

__all__ = ["main"]

Command = Callable[[argparse.Namespace, Config], int]
# every sub-command, by name: the parser's choices and this table are the same list
_COMMANDS: dict[str, Command] = {
    "lqr": c.cmd_lqr, "stiffness": c.cmd_stiffness, "signoff": c.cmd_signoff,
    "export": cmd_export, "passivity": cmd_passivity, "region": c.cmd_region,
    "cost": c.cmd_cost, "duty-map": c.cmd_duty_map, "simulate": c.cmd_simulate,
    "adp": c.cmd_adp, "certify": c.cmd_certify, "tune": c.cmd_tune, "axis": cmd_axis,
    "validate": cmd_validate,
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (2) and --help (0) return instead of exiting
        return int(exc.code or 0)
    quiet = getattr(args, "quiet", False)
    saved = os.environ.get("TQDM_DISABLE")
    if quiet:  # every progress bar is tqdm's: one switch silences them all
        os.environ["TQDM_DISABLE"] = "1"
    try:
        cfg = load_config(args.config)
        return _COMMANDS[args.command](args, cfg)
    except SolverError as exc:  # a result that does not exist: not usable, not bad input
        sys.stderr.write(f"hiac-design {args.command}: result not usable: "
                         f"{_one_line(blame(exc))}\n")
        return EXIT_FAILED
    except HiacError as exc:  # blamed on the configuration key an engine's argument came from
        sys.stderr.write(f"hiac-design {args.command}: error: {_one_line(blame(exc))}\n")
        return EXIT_INVALID
    except Exception as exc:  # a bug: one line, the traceback only when asked for
        if getattr(args, "debug", False):
            import traceback

            traceback.print_exc()
        sys.stderr.write(f"hiac-design {args.command}: internal error: "
                         f"{type(exc).__name__}: {_one_line(exc)} (rerun with --debug for the "
                         "traceback, and please report it)\n")
        return EXIT_INTERNAL
    finally:
        if quiet:
            if saved is None:
                os.environ.pop("TQDM_DISABLE", None)
            else:
                os.environ["TQDM_DISABLE"] = saved


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())

