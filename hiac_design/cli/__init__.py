"""The command line, ``hiac-design <command> [CONFIG] [--json]`` (docs/reference/cli.md).

- :mod:`.app`: :func:`main`, the table of sub-commands and the exit codes of what happened;
- :mod:`.arguments`: the parser (one list of choices per flag);
- :mod:`.commands`: the design's commands; :mod:`.robot`: the robot commands;
  :mod:`.stack`: ``export`` and ``passivity``;
- :mod:`.common`: the exit codes, the output (one JSON object or text), the design.

A command copies nothing a result already says: the JSON of a result is its ``to_dict()``
where it has one.
"""

from .app import _COMMANDS as _COMMANDS  # the table (a test patches one entry)
from .app import main

__all__ = ["main"]
