"""Progress on stderr, one way for every command that waits.

On a terminal a bar redraws in place (tqdm). In a log — stderr redirected to a file or a CI
console — a redrawn bar is a stream of carriage returns, so there a bar is plain lines, with
no carriage return: one every :data:`LOG_EVERY` seconds while it waits, one for each of its
stages (:func:`stage`) that lasted :data:`LOG_STAGE` seconds or more, and one when it ends
if it lasted that long: a short command writes nothing, a long one says where it is and
what took the time. ``--quiet`` (the ``TQDM_DISABLE`` it sets) silences both.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys

__all__ = ["LOG_EVERY", "LOG_STAGE", "bar", "stage"]

LOG_EVERY = 10.0  # s: the most time between two lines of a waiting bar in a log
LOG_STAGE = 2.0   # s: a stage (or a whole bar) at least this long gets a line of its own
# HIAC_DESIGN_LOG_STAGE = "0" in the environment: every stage and every bar gets its line
# (what a test reads to see that each stage has one; a value that is not a number is ignored)
with contextlib.suppress(ValueError):
    LOG_STAGE = max(0.0, float(os.environ.get("HIAC_DESIGN_LOG_STAGE", LOG_STAGE)))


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


@functools.cache  # one class: stage() tells a log's bar by it
def _log_bar_class():
    """tqdm as a log reads it: its lines every :data:`LOG_EVERY` s, and a line of its own
    for each stage and for its end where they lasted :data:`LOG_STAGE` s or more."""
    import time

    from tqdm import tqdm

    class LogBar(tqdm):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self._stage, self._stage_t = "", time.monotonic()

        def _said(self, text: str) -> None:
            if not self.disable:
                self.fp.write(f"{self.desc or 'waiting'}: {text}")
                self.fp.flush()

        def stage(self, text: str) -> None:
            now = time.monotonic()
            if self._stage and now - self._stage_t >= LOG_STAGE:
                self._said(f"{self._stage} ({now - self._stage_t:.0f} s)")
            self._stage, self._stage_t = text, now
            self.set_postfix_str(text, refresh=False)

        def close(self) -> None:
            if not self.disable and not getattr(self, "_closed_log", False):
                self._closed_log = True
                now = time.monotonic()
                if self._stage and now - self._stage_t >= LOG_STAGE:
                    self._said(f"{self._stage} ({now - self._stage_t:.0f} s)")
                if now - self.start_t_monotonic >= LOG_STAGE:
                    total = f"/{self.total}" if self.total else ""
                    self._said(f"done, {self.n}{total} {self.unit} in "
                               f"{now - self.start_t_monotonic:.0f} s")
            super().close()

    return LogBar


def bar(iterable=None, **kw):
    """A tqdm bar on stderr (its keywords), drawn for where stderr goes (see the notes)."""
    import time

    from tqdm import tqdm

    # always given: tqdm reads TQDM_DISABLE into its defaults once, when it is first imported
    # (a --quiet earlier in the process would silence every later bar)
    kw["disable"] = bool(kw.get("disable", False)) or bool(os.environ.get("TQDM_DISABLE"))
    if sys.stderr.isatty():
        return tqdm(iterable, **kw)
    kw.update(file=_Lines(sys.stderr), ascii=True, ncols=100, dynamic_ncols=False)
    kw["mininterval"] = max(LOG_EVERY, float(kw.get("mininterval", 0.0)))
    kw.setdefault("delay", LOG_EVERY)
    b = _log_bar_class()(iterable, **kw)
    b.start_t_monotonic = time.monotonic()
    return b


def stage(progress, text: str) -> None:
    """Name the stage a bar is in: redrawn at once on a terminal; in a log, the stage that
    ends gets a line of its own where it lasted :data:`LOG_STAGE` s or more."""
    if isinstance(progress, _log_bar_class()):
        progress.stage(text)
    else:
        progress.set_postfix_str(text, refresh=sys.stderr.isatty())
