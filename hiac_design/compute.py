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
name. Dask (``distributed``) is the ``cluster`` extra: ``pip install 'hiac-design[cluster]'``.
"""

from __future__ import annotations

import contextlib
import contextvars
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

from .exceptions import ParameterError

__all__ = ["CONNECT_TIMEOUT", "Compute", "cluster", "current_executor"]

CONNECT_TIMEOUT = 5.0  # seconds to reach a scheduler before it is said to be unreachable

# the executor of the enclosing :func:`cluster` block, for the checks deep in a sign-off that
# run cells (None: this process); a context variable, so a thread or task sees its own
_EXECUTOR: contextvars.ContextVar = contextvars.ContextVar("hiac_executor", default=None)


def current_executor():
    """The executor of the enclosing :func:`cluster` block, or None (this process)."""
    return _EXECUTOR.get()


@dataclass(frozen=True)
class Compute:
    """Where a command's cells run.

    Parameters
    ----------
    scheduler : None (this process), "local" or a scheduler's address.
    workers : the processes of a "local" cluster (None: Dask's choice).
    chunk_size : cells per task (None: the engine's default).
    """

    scheduler: str | None = None
    workers: int | None = None
    chunk_size: int | None = None

    def __post_init__(self) -> None:
        if self.scheduler is not None and not (
                self.scheduler == "local" or "://" in self.scheduler):
            raise ParameterError(f"expected local or a scheduler address such as "
                                 f"tcp://host:8786, got {self.scheduler!r}",
                                 parameter="--scheduler")
        for name in ("workers", "chunk_size"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or v < 1):
                raise ParameterError(f"must be a whole number >= 1, got {v!r}",
                                     parameter=f"--{name.replace('_', '-')}")


@dataclass
class ClusterRun:
    """What a command reports of where it ran (the JSON block ``compute``)."""

    scheduler: str | None
    workers: int = 1
    chunk_size: int | None = None
    started: float = field(default_factory=time.perf_counter)

    def line(self) -> str:
        """One line of text where the cells ran on a cluster ("" in this process)."""
        if self.scheduler is None:
            return ""
        return (f"cluster: {self.scheduler}, {self.workers} workers, "
                f"{time.perf_counter() - self.started:.1f} s\n")

    def to_dict(self) -> dict[str, object]:
        return {"scheduler": self.scheduler, "workers": self.workers,
                "chunk_size": self.chunk_size,
                "wall_time": time.perf_counter() - self.started}


def _distributed():
    try:
        import distributed
    except ImportError:  # the extra is not installed
        raise ParameterError("needs Dask's distributed, the cluster extra: pip install "
                             "'hiac-design[cluster]'", parameter="--scheduler") from None
    return distributed


def _worker_libraries() -> dict[str, str | None]:
    """Run on every worker: the toolbox's version and the robot libraries it can import."""
    import importlib

    from . import __version__

    out: dict[str, str | None] = {"hiac_design": __version__}
    for name in ("pinocchio", "mujoco"):
        try:
            out[name] = str(getattr(importlib.import_module(name), "__version__", "present"))
        except ImportError:
            out[name] = None
    return out


def _check_workers(client, *, robot: bool) -> int:
    """Every worker runs this toolbox's version (and, for a robot command, Pinocchio);
    refused naming the worker otherwise. Returns the number of workers."""
    from . import __version__

    seen = client.run(_worker_libraries)
    if not seen:
        raise ParameterError("the scheduler has no workers; start dask-worker on a machine "
                             "with hiac-design installed", parameter="--scheduler")
    for worker, libs in sorted(seen.items()):
        if libs["hiac_design"] != __version__:
            raise ParameterError(f"worker {worker} runs hiac-design {libs['hiac_design']}, "
                                 f"this is {__version__}: install the same version on every "
                                 "worker", parameter="--scheduler")
        if robot and libs["pinocchio"] is None:
            raise ParameterError(f"worker {worker} has no Pinocchio: install "
                                 "'hiac-design[robots]' on every worker",
                                 parameter="--scheduler")
    return len(seen)


@contextlib.contextmanager
def cluster(compute: Compute, *, robot: bool = True) -> Iterator[tuple[object, ClusterRun]]:
    """``(executor, run)``: an executor for the engines (None: this process) and what is
    reported of it; the cluster is closed on exit, a ``local`` one shut down.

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
            lc = stack.enter_context(distributed.LocalCluster(
                n_workers=compute.workers or 2, threads_per_worker=1, processes=True,
                dashboard_address=None))
            address = lc.scheduler_address
        else:
            address = compute.scheduler
        try:
            client = stack.enter_context(distributed.Client(
                address, timeout=f"{CONNECT_TIMEOUT}s", set_as_default=False))
        except OSError as exc:  # nothing listening, or not a Dask scheduler
            raise ParameterError(f"no Dask scheduler reached at {address} within "
                                 f"{CONNECT_TIMEOUT:g} s ({type(exc).__name__}); start one "
                                 "(dask-scheduler) or give its address",
                                 parameter="--scheduler") from None
        workers = _check_workers(client, robot=robot)
        executor = client.get_executor()
        token = _EXECUTOR.set(executor)
        try:
            yield executor, ClusterRun(compute.scheduler, workers, compute.chunk_size)
        finally:
            _EXECUTOR.reset(token)
