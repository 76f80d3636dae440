"""One writer per output folder: an up-front check that a folder can be written, and a lock.

A run folder (and a dataset class folder) has one writer at a time. :func:`folder_lock`
holds an exclusive ``flock`` on ``<folder>/.lock`` (:data:`paper_repro.paths.LOCK_NAME`) and
writes its PID into the file, so that a second writer fails at once with a message naming
the holder. The kernel drops a ``flock`` when its process dies, so a lock left behind by a
killed writer (its file still naming the dead PID) is *stale* and simply taken over; there is
no PID guessing and no PID-reuse hazard. The lock file is removed when the lock is released.

:func:`check_writable` is what a command calls before doing any work on ``--out``: it turns
"is a file", "name too long" and "not writable" into one clear :class:`OutputFolderError`
instead of a traceback from deep inside the work (and creates nothing).

Hostile lock files
------------------
The lock file is opened with ``O_NOFOLLOW | O_NONBLOCK`` and must then be a regular file
with one link: a ``.lock`` that is a symbolic link, a hard link to a file elsewhere, a FIFO or
a device is refused with an :class:`OutputFolderError` naming it, and nothing outside the
folder is ever truncated or written.

Why not ``filelock``
--------------------
``filelock`` (installed with torch) also takes an ``flock`` and opens with ``O_NOFOLLOW``,
but it owns the content of its lock file (the 4.x releases write their own markers there for
their "soft" fallback), so writing the holder's PID into it, which the "in use: process N"
message reads, is not something it supports; it leaves the file in place on release, where
ours unlinks it while still holding the lock (the inode re-check below makes that safe); and
its behaviour on disk changed across the 3.x and 4.x lines that different torch installs pull
in. The part we would replace is about 40 lines (:func:`_open_locked` and the writer below), so
we keep our own.

Example
-------
>>> from paper_repro.locks import folder_lock
>>> with folder_lock("runs/lfg-chair", what="training run"):     # doctest: +SKIP
...     pass  # only this process writes into runs/lfg-chair here
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
from pathlib import Path
from typing import Iterator

from .errors import ReproError
from .paths import LOCK_NAME

__all__ = ["OutputFolderError", "FolderLockedError", "check_writable", "make_folder", "folder_lock", "lock_holder"]

_NAME_MAX = 255  # bytes per path component on the usual Linux and macOS file systems
_PATH_MAX = 4096


class OutputFolderError(ReproError):
    """An output folder cannot be used: it is a file, its name is too long, or it is not writable."""


class FolderLockedError(ReproError):
    """Another live process holds the folder's lock.

    Attributes
    ----------
    pid : the holder's PID as written in the lock file, or None when it could not be read.
    """

    def __init__(self, message: str, pid: int | None = None) -> None:
        super().__init__(message)
        self.pid = pid


def _limit(path: Path, name: str, default: int) -> int:
    try:
        return int(os.pathconf(path, name))
    except (OSError, ValueError):
        return default


def check_writable(folder: str | os.PathLike, what: str = "output folder") -> Path:
    """Check, creating nothing, that ``folder`` is or can be made a writable folder.

    Parameters
    ----------
    folder : the folder a command will write into (it need not exist yet).
    what : how the message names it (e.g. ``"run folder"``).

    Returns
    -------
    Path
        ``folder`` as given.

    Raises
    ------
    OutputFolderError
        ``folder`` (or a folder above it) is a file, a component of its name is longer than
        the file system allows, or the deepest existing folder above it is not writable.
    """
    folder = Path(folder)
    full = Path(os.path.abspath(folder))
    ancestor = full
    while not os.path.exists(ancestor) and ancestor != ancestor.parent:  # False, not ENAMETOOLONG
        ancestor = ancestor.parent
    name_max = _limit(ancestor, "PC_NAME_MAX", _NAME_MAX)
    too_long = [p for p in full.parts if len(os.fsencode(p)) > name_max]
    if too_long:
        raise OutputFolderError(f"{what} {folder}: the name {too_long[0][:40]}... is "
                                f"{len(os.fsencode(too_long[0]))} bytes long, more than the {name_max} allowed")
    if len(os.fsencode(str(full))) >= _limit(ancestor, "PC_PATH_MAX", _PATH_MAX):
        raise OutputFolderError(f"{what} {folder}: the path is too long")
    if not ancestor.is_dir():
        where = "it is" if ancestor == full else f"{ancestor} is"
        raise OutputFolderError(f"{what} {folder}: {where} a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        where = "it is not writable" if ancestor == full else f"cannot create it, {ancestor} is not writable"
        raise OutputFolderError(f"{what} {folder}: {where}")
    return folder


def make_folder(folder: str | os.PathLike, what: str = "output folder") -> Path:
    """``folder.mkdir(parents=True, exist_ok=True)``, failing with an :class:`OutputFolderError`
    that names the folder (and not a bare ``OSError``) when it cannot be created."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _cannot_write(folder, what, exc) from None
    return folder


def _cannot_write(folder: Path, what: str, exc: OSError) -> OutputFolderError:
    return OutputFolderError(f"{what} {folder}: cannot write into it ({exc.strerror})")


def lock_holder(folder: str | os.PathLike, name: str = LOCK_NAME) -> int | None:
    """The PID written in ``folder``'s lock file ``name``, or None (no file, or no PID in it).

    The PID says who took the lock last; whether that process still holds it is what
    :func:`folder_lock` finds out.
    """
    try:  # never follow a link, never block on a FIFO, read at most a few bytes
        fd = os.open(Path(folder) / name, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        text = os.read(fd, 32).decode("ascii", errors="replace").strip()
    except OSError:
        return None
    finally:
        os.close(fd)
    return int(text) if text.isdigit() else None


def _refuse_odd_lock(fd: int, path: Path, what: str, folder: Path) -> None:
    """Close ``fd`` and raise unless it is a regular file with one link (so that writing the
    PID into it cannot reach a file outside ``folder``)."""
    st = os.fstat(fd)
    if stat.S_ISREG(st.st_mode) and st.st_nlink == 1:
        return
    os.close(fd)
    kind = "a hard link to another file" if stat.S_ISREG(st.st_mode) else "not a regular file"
    raise OutputFolderError(f"{what} {folder}: its lock file {path} is {kind}; locks never write through "
                            "links: remove it and rerun")


def _open_locked(path: Path, folder: Path, what: str) -> int:
    """A descriptor of ``path`` holding its exclusive flock, or :class:`FolderLockedError`."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:  # O_NOFOLLOW met a symbolic link
                raise OutputFolderError(f"{what} {folder}: its lock file {path} is a symbolic link; locks never "
                                        "follow links: remove it and rerun") from None
            raise
        _refuse_odd_lock(fd, path, what, folder)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            pid = lock_holder(folder, path.name)
            holder = f"process {pid}" if pid is not None else "another process"
            raise FolderLockedError(
                f"{what} {folder} is in use: {holder} is writing into it (lock {path}); wait for it to "
                f"finish or stop it", pid
            ) from None
        # A holder that released between our open and flock has unlinked the file we locked:
        # lock the file that is now at ``path`` instead.
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike, what: str = "output folder", name: str = LOCK_NAME) -> Iterator[Path]:
    """Hold ``folder``'s lock (creating the folder) for the duration of the ``with`` block.

    Parameters
    ----------
    folder : the folder to own; created with its parents if missing.
    what : how messages name it (e.g. ``"run folder"``, ``"dataset"``).
    name : the lock file's name: writers of disjoint parts of one folder (the shards of a
        dataset build) each lock their own name.

    Yields
    ------
    Path
        The lock file, ``folder / name``, which holds this process's PID.

    Raises
    ------
    FolderLockedError
        a live process holds the lock (the message names its PID). A lock whose process
        died is taken over.
    OutputFolderError
        the folder or its lock file cannot be created.
    """
    folder = make_folder(folder, what)
    path = folder / name
    try:
        fd = _open_locked(path, folder, what)
    except OSError as exc:
        raise _cannot_write(folder, what, exc) from None
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield path
    finally:
        # Unlink while still holding the lock, so that a waiter that opened the old file
        # notices (inode check above) and locks a fresh one.
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        os.close(fd)
