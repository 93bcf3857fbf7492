"""The Dask side of :func:`hiac_design.compute.cluster`: its executor (Dask's
``ClientExecutor``, keeping what it sent and counting cells on one bar), the heartbeat that
tells a lost scheduler the client did not notice, and the quiet of distributed's logs. Private:
``distributed`` is the ``cluster`` extra, imported by these functions when a cluster is used.
"""

from __future__ import annotations

import contextlib
import functools
import os

from .exceptions import ClusterLostError

# a run on a cluster asks the scheduler who it is every HEARTBEAT s; MISSES answers missed in a
# row (each given HEARTBEAT_TIMEOUT s) and the scheduler is lost: a SIGKILLed scheduler can
# reset the client's connection in a way distributed's client does not notice (CI, 715f81c:
# the sign-off waited on its futures for ever), so the toolbox does not rely on it alone
HEARTBEAT = 2.0
HEARTBEAT_TIMEOUT = 5.0
MISSES = 2


def _suspicious(keys, dask_scheduler=None) -> int:
    """Run on the scheduler: how many of ``keys`` were running on a worker that died."""
    return sum(1 for k in keys if (ts := dask_scheduler.tasks.get(k)) is not None
               and ts.suspicious > 0)


def _executor_class():
    """The cluster's executor: Dask's ``ClientExecutor``, which keeps every future it sent
    (so the scheduler remembers the tasks until they are counted) and counts cells on one bar.
    Defined on first use: ``distributed`` is an extra."""
    from distributed.cfexecutor import ClientExecutor

    class Executor(ClientExecutor):
        def __init__(self, client, *, progress: bool, workers: int):
            super().__init__(client, pure=False)  # a chunk with a seed is not a pure function
            self.workers = workers  # the engines' default chunks: two or more per worker
            self.sent: list = []
            self.waiting: list = []  # what the engines wait on (concurrent futures)
            self.lost: ClusterLostError | None = None  # set by the heartbeat
            self.bar = None
            if progress:
                from ._progress import bar as tqdm

                self.bar = tqdm(total=0, desc="cluster", unit="cell", leave=False)

        def submit(self, fn, /, *args, **kwargs):
            return self.submit_cells(1, fn, *args, **kwargs)

        def submit_cells(self, cells: int, fn, /, *args, **kwargs):
            if self.lost is not None:
                raise self.lost
            # the task's own keywords bound first: none can be taken for one of Dask's
            # (key, workers, priority, retries, ...)
            future = self._client.submit(functools.partial(fn, *args, **kwargs),
                                         **self._kwargs)
            self.sent.append(future)
            self._futures.add(future)
            out = self._wrap_future(future)
            self.waiting.append(out)
            if self.bar is not None:
                self.bar.total += cells  # drawn at its next update (a log: every 10 s at most)
                out.add_done_callback(lambda _: self.bar.update(cells))
            return out

        def lose(self, error: ClusterLostError) -> None:
            """The scheduler is gone: every wait on a future ends with ``error`` (set, not
            cancelled: cancelling would ask the lost scheduler)."""
            self.lost = error
            for f in self.waiting:
                with contextlib.suppress(Exception):  # done meanwhile
                    f.set_exception(error)

        def retried(self) -> int:
            keys = [f.key for f in self.sent]
            return int(self._client.run_on_scheduler(_suspicious, keys)) if keys else 0

        def cancel(self) -> None:
            """Cancel what is still pending, waiting at most HEARTBEAT_TIMEOUT s: a
            scheduler gone unnoticed would hold the request (and the command) for ever."""
            import threading

            pending = [f for f in self.sent if not f.done()]
            if pending:
                t = threading.Thread(target=self._client.cancel, args=(pending,), daemon=True)
                t.start()
                t.join(HEARTBEAT_TIMEOUT)

        def close(self) -> None:
            if self.bar is not None:
                self.bar.close()
            self.sent.clear()

    return Executor


def _lost(client, exc: BaseException) -> bool:
    """Whether ``exc`` is the scheduler's loss: a cancelled future or a closed connection
    while the client is no longer running (a task's own error is not)."""
    import asyncio
    import concurrent.futures

    from distributed.comm.core import CommClosedError

    if isinstance(exc, KeyboardInterrupt):
        return False
    gone = getattr(client, "status", "running") != "running"  # reconnecting, or closed
    return gone and isinstance(exc, (asyncio.CancelledError, concurrent.futures.CancelledError,
                                     CommClosedError, OSError))


class _Heartbeat:
    """A thread that asks the scheduler its identity every :data:`HEARTBEAT` s while a run
    waits on it; after :data:`MISSES` missed answers in a row the executor is told the
    scheduler is lost (:meth:`Executor.lose`), so no wait outlives it by more than about
    ``MISSES * (HEARTBEAT + HEARTBEAT_TIMEOUT)`` s. A request of distributed's own protocol,
    not a bare connection: the scheduler logs nothing for it."""

    def __init__(self, client, executor, address: str):
        import threading

        self.client, self.executor, self.address = client, executor, address
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="hiac-heartbeat", daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(HEARTBEAT + HEARTBEAT_TIMEOUT + 1.0)

    def _answers(self) -> bool:
        if self.client.status in ("closing", "closed", "failed"):
            return False
        try:
            self.client.sync(self.client.scheduler.identity,
                             callback_timeout=HEARTBEAT_TIMEOUT)
        except Exception:  # refused, reset, timed out: a missed answer
            return False
        return True

    def _run(self) -> None:
        missed = 0
        while not self.stop.wait(HEARTBEAT):
            missed = 0 if self._answers() else missed + 1
            if missed >= MISSES and not self.stop.is_set():
                self.executor.lose(ClusterLostError(
                    f"the Dask scheduler at {self.address} was lost mid-run (no answer to "
                    f"{MISSES} heartbeats); the result does not exist and nothing was "
                    "written: rerun when it is back, or without --scheduler",
                    parameter="--scheduler"))
                return


def _close(client) -> None:
    """Close the client within HEARTBEAT_TIMEOUT s, whatever the scheduler's state: the
    results are in (or the loss is said) by now, and a closing that fails changes neither."""
    with contextlib.suppress(Exception):
        client.close(timeout=HEARTBEAT_TIMEOUT)


@contextlib.contextmanager
def _quiet_reconnects():
    """distributed's client logs each reconnection attempt to a lost scheduler as an ERROR
    with its traceback, and tornado logs the reset connection's callbacks; the toolbox says
    the loss in one line instead."""
    import logging

    loggers = [logging.getLogger(n) for n in ("distributed.client", "tornado.application")]
    levels = [g.level for g in loggers]
    for g in loggers:
        g.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for g, level in zip(loggers, levels, strict=True):
            g.setLevel(level)


@contextlib.contextmanager
def _workers_ignore_ctrl_c():
    """Spawn a local cluster's worker processes with Ctrl-C ignored (they inherit it): the
    terminal sends SIGINT to every process of the run, and each worker would print its own
    KeyboardInterrupt; the toolbox says one line and closes the cluster, which ends them.
    From the main thread only (signal handlers live there)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _quiet_cluster():
    """distributed's warnings while a local cluster runs and closes (a task cancelled on
    Ctrl-C, a worker killed at shutdown) are its own housekeeping, not the run's: errors only,
    here and in the workers it spawns (they read DASK_LOGGING__DISTRIBUTED at start)."""
    import logging

    log = logging.getLogger("distributed")
    level, env = log.level, os.environ.get("DASK_LOGGING__DISTRIBUTED")
    log.setLevel(logging.ERROR)
    os.environ["DASK_LOGGING__DISTRIBUTED"] = "error"
    try:
        yield
    finally:
        log.setLevel(level)
        if env is None:
            os.environ.pop("DASK_LOGGING__DISTRIBUTED", None)
        else:
            os.environ["DASK_LOGGING__DISTRIBUTED"] = env
