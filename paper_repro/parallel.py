"""Worker processes for the per-shape jobs (dataset builds, ``paper-repro sdf``).

Workers are started with ``spawn`` (never ``fork``: a caller may hold torch or OpenMP
threads), use one thread each (one process per core already), and die with their parent, so
that a ``kill -9`` of the command leaves no orphaned workers behind.

Ctrl-C
------
Workers ignore SIGINT (it reaches the whole process group), so that only the parent decides.
:func:`job_pool` is the ``with`` block the jobs run in: on Ctrl-C (or any error) in the parent
it cancels the jobs not started, terminates the running workers (SIGTERM, then SIGKILL after
:data:`TERMINATE_GRACE` seconds: a worker may be inside one long C call) and re-raises, so
the command stops within about a second even while a worker is inside a mesh that takes
twenty minutes. A second Ctrl-C meanwhile is ignored, not a traceback. What a killed worker
was writing is a temporary file (:mod:`paper_repro.io`), never read; its job has no record,
so a rerun builds it. (``ProcessPoolExecutor``'s own ``with`` block would wait for the running
jobs instead, and ``shutdown(cancel_futures=True)`` does not stop them.)
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Iterator

__all__ = ["TERMINATE_GRACE", "worker_pool", "job_pool", "stop_pool", "default_workers", "available_memory"]

#: Seconds a terminated worker gets to exit before it is killed.
TERMINATE_GRACE = 0.5

_THREAD_VARS = ("IGL_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def available_memory() -> int | None:
    """Bytes of physical memory free now, or None where the system does not say."""
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def _die_with_parent() -> None:
    """Ask Linux to kill this process when its parent dies."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


def _worker_init(parent: int) -> None:
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    if os.getppid() != parent:  # the parent died before the death signal was armed
        os._exit(1)


class _Pool(ProcessPoolExecutor):
    """A pool whose workers start with SIGINT blocked: a worker is spawned inside ``submit``,
    and one that got a Ctrl-C while still importing (before its initializer ignores SIGINT)
    would print a traceback. The parent's own Ctrl-C stays pending meanwhile and is raised
    as soon as ``submit`` returns."""

    def submit(self, fn, /, *args, **kwargs):
        if threading.current_thread() is not threading.main_thread():
            return super().submit(fn, *args, **kwargs)
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            return super().submit(fn, *args, **kwargs)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` single-threaded, spawned processes that die with this one."""
    return _Pool(max_workers=workers, mp_context=get_context("spawn"), initializer=_worker_init,
                 initargs=(os.getpid(),))


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel ``pool``'s pending jobs and end its workers now (SIGTERM, then SIGKILL), with
    SIGINT ignored meanwhile (a second Ctrl-C must not interrupt the clean-up)."""
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        processes = list((getattr(pool, "_processes", None) or {}).values())  # CPython's worker table
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.terminate()
        deadline = time.monotonic() + TERMINATE_GRACE
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.join(max(0.0, deadline - time.monotonic()))
                if proc.is_alive():
                    proc.kill()
                    proc.join(5)
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def job_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A :func:`worker_pool` for one ``with`` block: on leaving it normally the jobs are
    waited for; on an exception (Ctrl-C included) :func:`stop_pool` ends them at once."""
    pool = worker_pool(workers)
    try:
        yield pool
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)
