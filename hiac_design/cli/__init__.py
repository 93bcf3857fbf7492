"""The command line, ``hiac-design <command> [CONFIG] [--json]`` (docs/reference/cli.md).

- :mod:`.app`: :func:`main`, the table of sub-commands and the exit codes of what happened;
- :mod:`.arguments`: the parser (one list of choices per flag);
- :mod:`.commands`: the design's commands; :mod:`.robot`: the robot commands;
  :mod:`.stack`: ``export`` and ``passivity``;
- :mod:`.common`: the exit codes, the output (one JSON object or text), the design.

A command copies nothing a result already says: the JSON of a result is its ``to_dict()``
where it has one.
"""

import os

# The toolbox's linear algebra is many small matrices (a loop's state has tens of entries):
# a BLAS library's own threads only spin there, on the cores the engines' chunks and a
# cluster's workers run on (benchmarks/blas_threads.py, 2 cores idle: a default design in
# the same wall time with 30 % less CPU, 47 s against 68 s, its output the same). The command
# line runs BLAS on one thread unless the environment says otherwise; read when numpy loads,
# which is after this (the package imports it lazily).
for _variable in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")
del _variable

from .app import _COMMANDS as _COMMANDS  # noqa: E402  (the table: a test patches one entry)
from .app import main  # noqa: E402

__all__ = ["main"]
