"""Output paths: checked before any work, and report folders written so nothing is lost.

A command that will write a file or a folder checks the path first (:func:`check_file`,
:func:`check_folder`), so a wrong ``-o`` is an error in a second, not after the computation.

:func:`write_folder` writes a report as a whole:

1. **Where.** A folder that is a symlink is written through: the folder it points to is the
   one replaced, and the link stays.
2. **Lock.** An exclusive lock (``flock`` on ``.NAME.lock`` beside the folder) is held for the
   whole run (:func:`report_lock`, taken before the work) and the file removed when it is
   released (nothing is left beside the folder; a run that finds the file replaced takes the
   new one). A second run into the same folder refuses at once, exit 2, instead of one
   report silently replacing the other.
3. **Recovery.** A previous run killed half-way is repaired first: temporary folders it left
   are removed, and a folder it had moved aside (``.NAME.old-PID``, only on systems without
   an atomic exchange) is put back when the folder itself is missing.
4. **The new report.** It is built in a temporary folder beside the old one: the report's
   files, then the user's own files of the old folder as *hard links* (the same files: owner,
   mode, links and size kept, nothing copied; a copy only where the file system refuses the
   link). Files a previous report wrote (its manifest) are not carried over, so no figure of
   an earlier run survives. The new folder gets the old folder's mode (and owner, where
   allowed).
5. **The swap.** On Linux it is one atomic ``renameat2(RENAME_EXCHANGE)`` of the two folders:
   there is no instant without a report. Elsewhere it is two renames, and a kill between them
   is undone by the next run (step 3).
6. **Cleaning.** Temporary folders are removed on every exit path Python sees; a ``kill -9``
   leaves them for the next run's step 3.

An I/O failure (a full disk, a file system gone read-only) leaves the old report whole, and
it is an :class:`OutputError`: one line, exit 2.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import os
import shutil
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from .exceptions import OutputError, ParameterError

__all__ = ["MANIFEST", "OutputError", "check_file", "check_folder", "report_lock",
           "write_folder"]

MANIFEST = ".hiac-report-files"  # the files a report wrote, one per line
REPORT_SPACE = 16 * 2**20  # bytes free a report folder needs (its files ~2 MB, and the swap)
_RENAME_EXCHANGE = 2  # linux/fs.h
_held: dict[Path, int] = {}  # folders this process holds the lock of (fd of the lock file)


def _writable_dir(d: Path, flag: str) -> None:
    try:
        probe = tempfile.mkdtemp(prefix=".hiac-probe-", dir=d)
    except OSError as exc:
        raise ParameterError(f"cannot write into {d} ({exc.strerror or exc}); give a folder "
                             "you can write to", parameter=flag) from exc
    os.rmdir(probe)


def check_file(path: str | os.PathLike, *, flag: str) -> Path:
    """A file to be written: its folder exists and is writable, and it is not a folder."""
    p = Path(path)
    if p.is_dir():
        raise ParameterError(f"{p} is a folder; give a file name", parameter=flag)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ParameterError(f"the folder {parent} does not exist; create it or give another "
                             "path", parameter=flag)
    _writable_dir(parent, flag)
    return p


def _real(path: Path) -> Path:
    """The folder a report replaces: a symlink's target (written through), absolute."""
    return Path(os.path.realpath(path))


def check_folder(path: str | os.PathLike, *, flag: str, files: Iterable[str] = ()) -> Path:
    """A folder to be (re)written with ``files``: not a file, not the folder the command runs
    in nor one that contains it, no ``files`` entry is a folder, and the folder it is
    replaced in (its parent, or the nearest existing ancestor) is writable."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ParameterError(f"{p} is a file; give a folder", parameter=flag)
    real, here = _real(p), Path(os.getcwd()).resolve()
    if real == here or real in here.parents or real.parent == real:
        raise ParameterError(f"{p} is the folder this command runs in, or contains it: a "
                             "report replaces its folder as a whole; give a folder of its own "
                             "(e.g. -o signoff-report)", parameter=flag)
    for name in files:
        if (p / name).is_dir():
            raise ParameterError(f"{p / name} is a folder, where the report writes a file; "
                                 "remove it or give another folder", parameter=flag)
    ancestor = real.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ParameterError(f"{ancestor} is not a folder; give a folder path", parameter=flag)
    _writable_dir(ancestor, flag)
    free = shutil.disk_usage(ancestor).free
    if free < REPORT_SPACE:  # known before the work: a report is a few MB, written twice over
        raise ParameterError(f"the disk of {ancestor} has {free / 2**20:.1f} MiB free; a "
                             f"report needs about {REPORT_SPACE / 2**20:.0f} MiB: free some "
                             "space or give a folder on another disk", parameter=flag)
    return p


@contextlib.contextmanager
def report_lock(path: str | os.PathLike, *, flag: str = "--output") -> Iterator[None]:
    """Hold the exclusive lock of a report folder (see the module notes); a second holder
    is refused with :class:`ParameterError` naming ``flag``."""
    import fcntl

    real = _real(Path(path))
    real.parent.mkdir(parents=True, exist_ok=True)
    lock = real.parent / f".{real.name}.lock"
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ParameterError(f"another run is writing {path} right now; wait for it or "
                                 "give another path", parameter=flag) from None
        # the holder before us removes the file when it is done: the lock is ours only if
        # the path still names the file we locked (else take the new one)
        mine = os.fstat(fd)
        try:
            now = os.stat(lock)
        except FileNotFoundError:
            now = None
        if now is not None and (now.st_ino, now.st_dev) == (mine.st_ino, mine.st_dev):
            break
        os.close(fd)
    _held[real] = fd
    try:
        yield
    finally:
        _held.pop(real, None)
        with contextlib.suppress(OSError):  # no lock file is left beside the folder
            os.unlink(lock)
        os.close(fd)  # closing releases the lock


@functools.lru_cache(maxsize=1)
def _renameat2():
    """libc's renameat2, looked up once; None where the system has none."""
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6",
                           use_errno=True).renameat2
    except (OSError, AttributeError):
        return None


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2); False where the system cannot."""
    fn = _renameat2()
    if fn is None:
        return False
    AT_FDCWD = -100
    if fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: not on this file system
        return False
    raise OSError(err, os.strerror(err), str(a))


def _recover(real: Path) -> None:
    """Undo what a killed run left beside ``real`` (see the module notes, step 3)."""
    parent = real.parent
    if not parent.is_dir():
        return
    olds = sorted(parent.glob(f".{real.name}.old-*"))
    if olds and not real.exists():
        os.rename(olds.pop(), real)  # the report a kill left moved aside
    for p in [*olds, *parent.glob(f".{real.name}.tmp-*")]:
        shutil.rmtree(p, ignore_errors=True)


def _carry(item: Path, dest: Path) -> None:
    """A user's file or folder into the new report: hard links, copies only where refused."""
    if item.is_symlink():
        os.symlink(os.readlink(item), dest)
    elif item.is_dir():
        dest.mkdir()
        for sub in item.iterdir():
            _carry(sub, dest / sub.name)
        shutil.copystat(item, dest)
    else:
        try:
            os.link(item, dest)
        except OSError:
            shutil.copy2(item, dest)


def write_folder(target: str | os.PathLike, files: dict[str, bytes]) -> Path:
    """Write ``files`` (name → content) as the folder ``target`` (see the module notes)."""
    target = Path(target)
    real = _real(target)
    with contextlib.ExitStack() as stack:
        if real not in _held:  # the caller did not take the lock before its work
            stack.enter_context(report_lock(target))
        try:
            return _write(target, real, files)
        except OSError as exc:
            raise OutputError(f"could not write the report to {target}: "
                              f"{exc.strerror or exc} (the previous report, if any, is "
                              "intact)") from exc


def _write(target: Path, real: Path, files: dict[str, bytes]) -> Path:
    real.parent.mkdir(parents=True, exist_ok=True)
    _recover(real)
    tmp = Path(tempfile.mkdtemp(prefix=f".{real.name}.tmp-", dir=real.parent))
    try:
        for name, content in files.items():
            (tmp / name).write_bytes(content)
        (tmp / MANIFEST).write_text("\n".join(sorted(files)) + "\n")
        if not real.exists():
            os.chmod(tmp, 0o777 & ~_umask())  # a fresh folder, as mkdir would make it
            os.rename(tmp, real)
            return target
        st = real.stat()
        owned = set(files) | {MANIFEST}
        if (real / MANIFEST).is_file():
            owned |= set((real / MANIFEST).read_text().split())
        for item in real.iterdir():  # the user's files come along, as they are
            if item.name not in owned:
                _carry(item, tmp / item.name)
        os.chmod(tmp, stat.S_IMODE(st.st_mode))
        with contextlib.suppress(OSError):  # only the owner (or root) may give it away
            os.chown(tmp, st.st_uid, st.st_gid)
        if _exchange(tmp, real):  # tmp now holds the old report
            return target
        backup = real.with_name(f".{real.name}.old-{os.getpid()}")
        os.rename(real, backup)
        try:
            os.rename(tmp, real)
        except OSError:
            os.rename(backup, real)  # put the old report back
            raise
        shutil.rmtree(backup, ignore_errors=True)
        return target
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_file(target: str | os.PathLike, text: str | bytes, *, mode: int | None = None
               ) -> Path:
    """``text`` (or bytes) into the file ``target`` atomically: written beside it, then
    renamed over it (never half a file); ``mode``, else the mode the file had, else the
    umask's (not mkstemp's 0600)."""
    out = Path(target)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.tmp-", dir=out.parent or ".")
    try:
        with os.fdopen(fd, "wb" if isinstance(text, bytes) else "w") as fh:
            fh.write(text)
        if mode is None:
            mode = os.stat(out).st_mode & 0o7777 if out.exists() else 0o666 & ~_umask()
        os.chmod(tmp, mode)
        os.replace(tmp, out)
    except BaseException:
        os.unlink(tmp)
        raise
    return out
