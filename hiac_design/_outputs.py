"""Output paths: checked before any work, and folders written atomically.

A command that will write a file or a folder checks the path first (:func:`check_file`,
:func:`check_folder`), so a wrong ``-o`` is an error in a second, not after the computation.
:func:`write_folder` writes a report's files into a temporary folder beside the target and
renames it into place: an interrupted or failed write leaves the old report (or none), never
a mix of old and new files. Files of the user in the target folder are carried over; files a
previous report wrote (listed in its manifest) are not, so no figure of an earlier run
survives into a new report.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from .exceptions import ParameterError

__all__ = ["MANIFEST", "check_file", "check_folder", "write_folder"]

MANIFEST = ".hiac-report-files"  # the files a report wrote, one per line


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


def check_folder(path: str | os.PathLike, *, flag: str, files: Iterable[str] = ()) -> Path:
    """A folder to be (re)written with ``files``: not a file, no ``files`` entry is a folder,
    and the folder (or its nearest existing ancestor) is writable."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ParameterError(f"{p} is a file; give a folder", parameter=flag)
    for name in files:
        if (p / name).is_dir():
            raise ParameterError(f"{p / name} is a folder, where the report writes a file; "
                                 "remove it or give another folder", parameter=flag)
    ancestor = p
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ParameterError(f"{ancestor} is not a folder; give a folder path", parameter=flag)
    _writable_dir(ancestor, flag)
    return p


def write_folder(target: str | os.PathLike, files: dict[str, bytes]) -> Path:
    """Write ``files`` (name → content) as the folder ``target``, atomically (see above)."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    backup = None
    try:
        for name, content in files.items():
            (tmp / name).write_bytes(content)
        (tmp / MANIFEST).write_text("\n".join(sorted(files)) + "\n")
        if target.exists():
            owned = set(files) | {MANIFEST}
            if (target / MANIFEST).is_file():
                owned |= set((target / MANIFEST).read_text().split())
            for item in target.iterdir():  # the user's files come along
                if item.name not in owned:
                    dest = tmp / item.name
                    if item.is_dir():
                        shutil.copytree(item, dest, symlinks=True)
                    else:
                        shutil.copy2(item, dest, follow_symlinks=False)
            backup = target.with_name(f".{target.name}.old-{os.getpid()}")
            os.rename(target, backup)
        try:
            os.rename(tmp, target)
        except OSError:
            if backup is not None:  # put the old report back
                os.rename(backup, target)
                backup = None
            raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        if backup is not None and backup.exists():
            shutil.rmtree(backup, ignore_errors=True)
    return target
