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

:func:`run_jobs` is the one place that decides where the jobs run: in this process for one
worker or one job (what a library caller gets by default: no process is spawned behind its
back), or in a :func:`job_pool`. The commands (``paper-repro data``, ``paper-repro sdf``) ask
for ``isolate=True``: even one job then runs in a worker of a one-process pool, so Ctrl-C
stops ``--workers 1`` / ``-j 1`` as fast as a parallel run, instead of when the current
libigl or numpy call returns (minutes, on a big mesh). The pool is created once per call
(the spawn costs one interpreter start and one import of the job's module).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any, Callable, Iterable, Iterator

__all__ = ["TERMINATE_GRACE", "worker_pool", "job_pool", "run_jobs", "stop_pool", "default_workers",
           "available_memory"]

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


def run_jobs(fn: Callable[..., Any], jobs: Iterable[tuple], workers: int, note: Callable[[Any], None], *,
             isolate: bool = False) -> None:
    """Call ``fn(*job)`` for each of ``jobs``, ``workers`` at a time, and ``note`` each result
    in this process as it comes (in the order the jobs finish).

    Parameters
    ----------
    fn : a module-level function (it is pickled to the workers), with picklable arguments and result.
    jobs : the argument tuples.
    workers : processes at most (never more than there are jobs).
    note : called with each result, in this process.
    isolate : run the jobs in worker processes even for ``workers=1`` or a single job (what the
        commands do, so that Ctrl-C stops within a second even inside one long job); False
        (default): one worker or one job runs in this process, spawning nothing.

    Raises
    ------
    Whatever ``fn`` or ``note`` raises, after the workers are ended (see :func:`job_pool`);
    ``concurrent.futures.process.BrokenProcessPool`` when a worker died (killed, out of memory).
    """
    jobs = list(jobs)
    if not jobs:
        return
    if not isolate and (workers <= 1 or len(jobs) <= 1):
        for job in jobs:
            note(fn(*job))
        return
    with job_pool(max(1, min(workers, len(jobs)))) as pool:  # Ctrl-C: pending cancelled, workers ended
        futures = [pool.submit(fn, *job) for job in jobs]
        for fut in as_completed(futures):
            note(fut.result())
