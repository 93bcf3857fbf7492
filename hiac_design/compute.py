"""Where the independent cells of a command run: in this process, or on a Dask cluster.

A command's robot runs are independent cells (environments × duty cycles × poses); with
``--scheduler`` they are cut into chunks and sent through the cluster's
``client.get_executor()`` (the engines take any :class:`concurrent.futures.Executor`), and the
results are joined in the cells' order. What travels to a worker is the resolved robot, its
axis model and the chunk's cells (a URDF robot pickles by its file and is rebuilt there), not
the configuration file.

``scheduler``: ``None`` (this process), ``"local"`` (a ``LocalCluster`` of ``workers``
processes on this machine) or the address of a running scheduler (``tcp://host:8786``).
Before any work the cluster is reached within :data:`CONNECT_TIMEOUT` seconds and every worker
is asked for its toolbox version and its robot libraries: a worker that differs is refused by
name. Dask (``distributed``) is the ``cluster`` extra (``pip install -e '.[cluster]'``).

A worker lost mid-run is Dask's to retry: its tasks go to another worker (the chunks count
as ``retried``, from the scheduler's record of tasks that were running on a worker that
died). A scheduler lost mid-run ends the run with :class:`ClusterLostError`, whether the
client notices (its futures are cancelled) or not (a heartbeat misses its answers). One
progress bar counts the cells done across the cluster. Leaving the block by an exception
(Ctrl-C included) cancels every future still pending, within a bounded wait.
"""

from __future__ import annotations

import contextlib
import contextvars
import numbers
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

from ._dask import (
    _close,
    _executor_class,
    _Heartbeat,
    _lost,
    _quiet_cluster,
    _quiet_reconnects,
    _workers_ignore_ctrl_c,
)
from ._deprecation import regrouped
from ._install import install_hint
from .exceptions import ClusterLostError, ParameterError

__all__ = ["CONNECT_TIMEOUT", "PROBE_TIMEOUT", "Compute", "chunk_size", "cluster",
           "current_executor", "each", "executing", "submit"]

CONNECT_TIMEOUT = 5.0  # seconds to reach a scheduler before it is said to be unreachable
# seconds for a scheduler to open its handshake: what listens but does not answer (an HTTP
# server, a silent port) is refused within it, so the command exits 2 within CONNECT_TIMEOUT
# of its start, its own start-up (about 1.5 s) included
PROBE_TIMEOUT = 3.0

# the executor of the enclosing :func:`executing` block (a :func:`cluster` block opens one)
# and its cells per task: the one way an executor reaches the engines, however deep (None:
# this process); context variables, so a thread or task sees its own
_EXECUTOR: contextvars.ContextVar = contextvars.ContextVar("hiac_executor", default=None)
_CHUNK_SIZE: contextvars.ContextVar = contextvars.ContextVar("hiac_chunk_size", default=None)


@contextlib.contextmanager
def executing(executor, *, chunk_size: int | None = None) -> Iterator[object]:
    """Inside the block, the engines' independent cells run on ``executor`` (any
    :class:`concurrent.futures.Executor`: a process pool, a Dask client's
    ``get_executor()``), ``chunk_size`` cells per task (None: each engine's default). The one
    way an executor reaches an engine: no engine takes one as an argument.

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> with ThreadPoolExecutor(2) as pool, executing(pool, chunk_size=4):
    ...     current_executor() is pool, chunk_size(64)
    (True, 4)
    >>> current_executor() is None
    True
    """
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(
            chunk_size, numbers.Integral) or chunk_size < 1):
        raise ParameterError(f"must be a whole number >= 1, got {chunk_size!r}",
                             parameter="chunk_size")
    tokens = (_EXECUTOR.set(executor), _CHUNK_SIZE.set(chunk_size))
    try:
        yield executor
    finally:
        _CHUNK_SIZE.reset(tokens[1])
        _EXECUTOR.reset(tokens[0])


def _old_executor(executor=None, chunk_size=None):
    return executing(executor, chunk_size=chunk_size)


# for an engine that took ``executor=`` / ``chunk_size=`` (0.1): they warn and run the call
# inside the block they stand for
old_executor_keywords = regrouped(
    None, ("executor", "chunk_size"), _old_executor,
    hint="the call inside `with hiac_design.compute.executing(executor, chunk_size=...)`")


def current_executor():
    """The executor of the enclosing :func:`executing` block, or None (this process)."""
    return _EXECUTOR.get()


def each(fn, items, /, *, cells: int = 1, desc: str | None = None, **kwargs) -> list:
    """``[fn(item, **kwargs) for item in items]``, in the items' order: on the enclosing
    :func:`cluster` block's workers (one task per item, ``cells`` cells each on its bar), or
    in this process with a bar named ``desc`` (None: none)."""
    executor = current_executor()
    if executor is None:
        from ._progress import bar as tqdm

        return [fn(x, **kwargs) for x in tqdm(items, desc=desc, leave=False,
                                              disable=desc is None)]
    futures = [submit(executor, fn, x, cells=cells, **kwargs) for x in items]
    return [f.result() for f in futures]


def chunk_size(default: int, *, multiple: int = 1) -> int:
    """The enclosing block's ``chunk_size`` (``--chunk-size``, ``[compute] chunk_size``),
    else ``default``, rounded up to a multiple of ``multiple`` (an engine whose results
    depend on how it groups its cells internally gets the same groups in every chunk)."""
    size = _CHUNK_SIZE.get() or default
    return -(-int(size) // multiple) * multiple


def submit(executor, fn, /, *args, cells: int = 1, **kwargs):
    """``executor.submit(fn, *args, **kwargs)``, counted as ``cells`` cells on the cluster's
    progress bar (any other executor: its plain ``submit``)."""
    if hasattr(executor, "submit_cells"):
        return executor.submit_cells(cells, fn, *args, **kwargs)
    return executor.submit(fn, *args, **kwargs)


# a local cluster of more processes than this per core only queues them (and each one starts
# an interpreter): refused before any is started
MAX_WORKERS_PER_CORE = 4
# the schemes distributed's client connects over
SCHEMES = ("tcp", "tls", "inproc", "ws", "wss", "ucx")


def _speaks(address: str, timeout: float) -> None:
    """Refuse a tcp:// address where nothing answers as a Dask scheduler does within
    ``timeout`` s: a scheduler writes its handshake as soon as a connection opens, while a
    listener that never speaks (or an HTTP server, which waits for a request) would hold
    distributed's own handshake forever. Other schemes are left to distributed."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address)
    if parts.scheme != "tcp":
        return
    why = None
    deadline = time.monotonic() + timeout  # one budget for the connect and the handshake
    try:
        with socket.create_connection((parts.hostname, parts.port), timeout=timeout) as s:
            s.settimeout(max(deadline - time.monotonic(), 0.05))
            if not s.recv(1):
                why = "it closed the connection"
    except TimeoutError:
        why = "it did not answer (it listens, but not as a scheduler)"
    except OSError as exc:
        why = f"nothing to connect to ({type(exc).__name__}: {exc.strerror or exc})"
    if why is not None:
        raise ParameterError(f"no Dask scheduler at {address} within {timeout:g} s: {why}; "
                             "start one (dask-scheduler) or give its address",
                             parameter="--scheduler")


def _check_address(address: str) -> None:
    """A scheduler address is scheme://host:port with a scheme distributed speaks and a port
    number (refused naming --scheduler, before anything connects)."""
    from urllib.parse import urlsplit

    how = "expected local, none or a scheduler address such as tcp://host:8786"
    if "://" not in address:
        raise ParameterError(f"{how}, got {address!r}", parameter="--scheduler")
    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError:
        raise ParameterError(f"{address!r} has no port number: {how}",
                             parameter="--scheduler") from None
    if parts.scheme not in SCHEMES:
        raise ParameterError(f"{address!r}: the scheme {parts.scheme!r} is not one of "
                             f"{', '.join(SCHEMES)}; {how}", parameter="--scheduler")
    if parts.scheme != "inproc" and (not parts.hostname or port is None):
        raise ParameterError(f"{address!r} needs a host and a port: {how}",
                             parameter="--scheduler")


@dataclass(frozen=True)
class Compute:
    """Where a command's cells run.

    Parameters
    ----------
    scheduler : None or "none" (this process), "local" or a scheduler's address.
    workers : the processes of a "local" cluster (None: Dask's choice).
    chunk_size : cells per task (None: the engine's default).
    """

    scheduler: str | None = None
    workers: int | None = None
    chunk_size: int | None = None

    def __post_init__(self) -> None:
        if self.scheduler == "none":  # --scheduler none: this process, whatever [compute] says
            object.__setattr__(self, "scheduler", None)
        if self.scheduler is not None and self.scheduler != "local":
            _check_address(self.scheduler)
        for name in ("workers", "chunk_size"):
            v = getattr(self, name)
            # a bool is an int to Python; "workers = true" is not a count
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise ParameterError(f"must be a whole number >= 1, got {v!r}",
                                     parameter=f"--{name.replace('_', '-')}")
        cores = os.cpu_count() or 1
        if self.workers is not None and self.workers > MAX_WORKERS_PER_CORE * cores:
            raise ParameterError(f"= {self.workers} is more processes than this machine "
                                 f"runs ({cores} cores: at most "
                                 f"{MAX_WORKERS_PER_CORE * cores} workers)",
                                 parameter="--workers")


@dataclass
class ClusterRun:
    """What a command reports of where it ran (the JSON block ``compute``)."""

    scheduler: str | None
    workers: int = 1
    chunk_size: int | None = None
    chunks: int = 0     # tasks sent to the cluster
    retried: int = 0    # of them, run again after their worker was lost
    started: float = field(default_factory=time.perf_counter)
    finished: float | None = None  # set when the cluster block is left

    @property
    def wall_time(self) -> float:
        return (self.finished or time.perf_counter()) - self.started

    def line(self) -> str:
        """One line of text where the cells ran on a cluster ("" in this process)."""
        if self.scheduler is None:
            return ""
        again = f", {self.retried} retried" if self.retried else ""
        return (f"cluster: {self.scheduler}, {self.workers} workers, {self.chunks} chunks"
                f"{again}, {self.wall_time:.1f} s\n")

    def to_dict(self) -> dict[str, object]:
        return {"scheduler": self.scheduler, "workers": self.workers,
                "chunk_size": self.chunk_size, "chunks": self.chunks,
                "retried": self.retried, "wall_time": self.wall_time}


def _distributed():
    try:
        import distributed
    except ImportError:  # the extra is not installed
        raise ParameterError(f"needs Dask's distributed: {install_hint('cluster')}",
                             parameter="--scheduler") from None
    return distributed


def _worker_libraries() -> dict[str, str | None]:
    """Run on every worker: the toolbox's version and the robot libraries it can import
    (Pinocchio, for URDF robots, and every engine's: :func:`hiac_design.engines.libraries`)."""
    import importlib

    from . import __version__
    from .engines import libraries

    out: dict[str, str | None] = {"hiac_design": __version__}
    for name in ("pinocchio", *libraries()):
        try:
            out[name] = str(getattr(importlib.import_module(name), "__version__", "present"))
        except ImportError:
            out[name] = None
    return out


def _check_workers(client, *, robot: bool) -> int:
    """Every worker runs this toolbox's version (and, for a robot command, Pinocchio);
    refused naming the worker otherwise. Returns the number of workers."""
    from . import __version__

    try:
        seen = client.run(_worker_libraries)
    except Exception as exc:  # the worker's own error (it cannot import the toolbox, ...)
        raise ParameterError(f"a worker could not import the toolbox ({type(exc).__name__}: "
                             f"{exc}); install hiac-design, this version, on every worker "
                             "(and check its preload)", parameter="--scheduler") from None
    if not seen:
        raise ParameterError("the scheduler has no workers; start dask-worker on a machine "
                             "with hiac-design installed", parameter="--scheduler")
    for worker, libs in sorted(seen.items()):
        if libs["hiac_design"] != __version__:
            raise ParameterError(f"worker {worker} runs hiac-design {libs['hiac_design']}, "
                                 f"this is {__version__}: install the same version on every "
                                 "worker", parameter="--scheduler")
        if robot and libs["pinocchio"] is None:
            raise ParameterError(f"worker {worker} has no Pinocchio; install it "
                                 f"on every worker: {install_hint('robots')}",
                                 parameter="--scheduler")
    return len(seen)


def local_cluster_note(cores: int | None) -> str:
    """What ``--scheduler local`` says on a machine of ``cores`` cores (empty: nothing)."""
    if cores is None or cores > 2:
        return ""
    return (f"note: --scheduler local on {cores} core(s): its workers share this machine's "
            "cores with this process, so it will not be faster here (measured 3.3x slower "
            "for validate examples/two_link.toml on 2 cores); it tries the cluster path. "
            "Give a remote scheduler's address for speed")


@contextlib.contextmanager
def cluster(compute: Compute, *, robot: bool = True,
            progress: bool = False) -> Iterator[tuple[object, ClusterRun]]:
    """``(executor, run)``: an executor for the engines (None: this process) and what is
    reported of it; the cluster is closed on exit, a ``local`` one shut down. ``progress``:
    one bar over the cells sent (on stderr).

    Raises
    ------
    ParameterError
        ``--scheduler`` without the cluster extra, a scheduler not reached within
        :data:`CONNECT_TIMEOUT` s, or a worker of another version or without the robot
        libraries — before any work.
    """
    if compute.scheduler is None:
        yield None, ClusterRun(None, 1, compute.chunk_size)
        return
    distributed = _distributed()
    with contextlib.ExitStack() as stack:
        if compute.scheduler == "local":
            import sys
            import tempfile

            if (note := local_cluster_note(os.cpu_count())) and not os.environ.get(
                    "TQDM_DISABLE"):  # --quiet silences it with the bars
                sys.stderr.write(note + "\n")
            # the workers' scratch space in a folder of this run's (removed when it ends),
            # and the scheduler's HTTP server on a free port (":8787" taken is not a warning)
            import dask

            scratch = stack.enter_context(tempfile.TemporaryDirectory(prefix="hiac-dask-"))
            stack.enter_context(dask.config.set({"temporary-directory": scratch}))
            stack.enter_context(_quiet_cluster())
            with _workers_ignore_ctrl_c():
                lc = stack.enter_context(distributed.LocalCluster(
                    n_workers=compute.workers or 2, threads_per_worker=1, processes=True,
                    dashboard_address=":0", local_directory=scratch))
            address = lc.scheduler_address
        else:
            address = compute.scheduler
            _speaks(address, PROBE_TIMEOUT)  # before distributed's unbounded handshake
        stack.enter_context(_quiet_reconnects())  # until the client is closed
        try:
            client = distributed.Client(address, timeout=f"{CONNECT_TIMEOUT}s",
                                        set_as_default=False)
        except OSError as exc:  # nothing listening, or not a Dask scheduler
            raise ParameterError(f"no Dask scheduler reached at {address} within "
                                 f"{CONNECT_TIMEOUT:g} s ({type(exc).__name__}); start one "
                                 "(dask-scheduler) or give its address",
                                 parameter="--scheduler") from None
        stack.callback(_close, client)
        workers = _check_workers(client, robot=robot)
        # its chunk size travels with it in the executing block below, not on the executor
        executor = _executor_class()(client, progress=progress, workers=workers)
        run = ClusterRun(compute.scheduler, workers, compute.chunk_size)
        try:
            with executing(executor, chunk_size=compute.chunk_size), \
                    _Heartbeat(client, executor, address):
                yield executor, run
        except BaseException as exc:  # Ctrl-C or a failure: nothing left running on it
            if executor.lost is not None:  # the heartbeat's, whatever the wait raised
                raise executor.lost from None
            if _lost(client, exc):  # the scheduler went away: the futures were cancelled
                raise ClusterLostError(
                    f"the Dask scheduler at {address} was lost mid-run ({type(exc).__name__}"
                    "); the result does not exist and nothing was written: rerun when it is "
                    "back, or without --scheduler", parameter="--scheduler") from None
            executor.cancel()
            raise
        else:
            if executor.lost is not None:  # a wait that did not raise it (caught below)
                raise executor.lost from None
            run.chunks, run.retried = len(executor.sent), executor.retried()
        finally:
            run.finished = time.perf_counter()
            executor.close()
