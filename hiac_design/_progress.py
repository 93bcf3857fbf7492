"""Progress on stderr, one way for every command that waits.

On a terminal a bar redraws in place (tqdm). In a log — stderr redirected to a file or a CI
console — a redrawn bar is a stream of carriage returns, so there a bar is a plain line,
written when a wait has lasted :data:`LOG_EVERY` seconds and every :data:`LOG_EVERY` seconds
after: a short command writes nothing, a long one says where it is. ``--quiet`` (the
``TQDM_DISABLE`` it sets) silences both.
"""

from __future__ import annotations

import os
import sys

__all__ = ["LOG_EVERY", "bar", "stage"]

LOG_EVERY = 15.0  # s: the first line of a bar in a log, and the time between its lines


class _Lines:
    """stderr as a log reads it: each redraw of a bar becomes one line; the blank redraw
    that clears a finished bar writes nothing."""

    def __init__(self, stream) -> None:
        self.stream = stream

    def write(self, text: str) -> None:
        text = text.replace("\r", "").replace("\x1b[A", "").strip()
        if text:
            self.stream.write(text + "\n")

    def flush(self) -> None:
        self.stream.flush()


def bar(iterable=None, **kw):
    """A tqdm bar on stderr (its keywords), drawn for where stderr goes (see the notes)."""
    from tqdm import tqdm

    # always given: tqdm reads TQDM_DISABLE into its defaults once, when it is first imported
    # (a --quiet earlier in the process would silence every later bar)
    kw["disable"] = bool(kw.get("disable", False)) or bool(os.environ.get("TQDM_DISABLE"))
    if not sys.stderr.isatty():
        kw.update(file=_Lines(sys.stderr), ascii=True, ncols=100, dynamic_ncols=False)
        kw["mininterval"] = max(LOG_EVERY, float(kw.get("mininterval", 0.0)))
        kw.setdefault("delay", LOG_EVERY)
    return tqdm(iterable, **kw)


def stage(progress, text: str) -> None:
    """Name the stage a bar is in: redrawn at once on a terminal; in a log it rides on the
    bar's next line (a redraw there would be a line of its own for every stage)."""
    progress.set_postfix_str(text, refresh=sys.stderr.isatty())
