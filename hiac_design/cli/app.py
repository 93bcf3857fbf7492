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
from ..exceptions import ClusterLostError, HiacError, SolverError
from .arguments import build_parser
from .common import (
    EXIT_FAILED,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_INVALID,
    FLAG_KEYS,
    explain,
)

__all__ = []

Command = Callable[[argparse.Namespace, Config], int]
# every sub-command, by name: the parser's choices and this table are the same list. Each is
# "module:function" of this package, imported when it runs (a command imports only what it
# runs: ``lqr`` does not pay for the robots or the sign-off); a callable is used as it is.
_COMMANDS: dict[str, Command | str] = {
    "lqr": "commands:cmd_lqr", "stiffness": "commands:cmd_stiffness",
    "signoff": "commands:cmd_signoff", "export": "stack:cmd_export",
    "passivity": "stack:cmd_passivity", "region": "commands:cmd_region",
    "cost": "commands:cmd_cost", "duty-map": "commands:cmd_duty_map",
    "simulate": "commands:cmd_simulate", "adp": "commands:cmd_adp",
    "certify": "commands:cmd_certify", "tune": "commands:cmd_tune", "axis": "robot:cmd_axis",
    "validate": "robot:cmd_validate", "design": "design:cmd_design",
}


def _command(name: str) -> Command:
    entry = _COMMANDS[name]
    if callable(entry):
        return entry
    import importlib

    module, function = entry.split(":")
    return getattr(importlib.import_module(f".{module}", __package__), function)


def _blame_flag(exc: HiacError, args: argparse.Namespace) -> HiacError:
    """The error named by its configuration key, or by the flag that set that key's value."""
    from ..design import named  # only when there is an error to name

    exc = named(exc)
    attr = FLAG_KEYS.get(exc.parameter or "")
    if attr is not None and getattr(args, attr, None) is not None:
        return exc.renamed("--" + attr.replace("_", "-"))
    return exc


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
        if args.explain:
            return explain(args, cfg)
        return _command(args.command)(args, cfg)
    except KeyboardInterrupt:  # Ctrl-C: a cluster's futures are cancelled, no file replaced
        sys.stderr.write(f"hiac-design {args.command}: interrupted: nothing written (a report "
                         "folder is replaced only when its run is complete)\n")
        return EXIT_INTERRUPTED
    except ClusterLostError as exc:  # the result does not exist: not usable, not bad input
        sys.stderr.write(f"hiac-design {args.command}: result not usable: {_one_line(exc)}\n")
        return EXIT_FAILED
    except SolverError as exc:  # a result that does not exist: not usable, not bad input
        sys.stderr.write(f"hiac-design {args.command}: result not usable: "
                         f"{_one_line(_blame_flag(exc, args))}\n")
        return EXIT_FAILED
    except HiacError as exc:  # named by the configuration key an engine's argument came from
        sys.stderr.write(f"hiac-design {args.command}: error: "
                         f"{_one_line(_blame_flag(exc, args))}\n")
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

