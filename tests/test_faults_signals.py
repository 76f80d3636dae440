"""Ctrl-C while workers run (issue 22, row 2): pending jobs cancelled, running workers ended
even inside one long job, exit 130, no traceback on a second Ctrl-C, and a rerun resumes;
the same with one worker (``--workers 1``, ``-j 1``: the job runs in a worker process too).

The children run in their own session so that SIGINT reaches their whole process group, as a
terminal's Ctrl-C does. Times are not asserted (``bench/faults.py`` measures them); the waits
below are generous limits that only tell a stop from a hang.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from paper_repro import paths
from paper_repro.paths import REPO_ROOT

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process groups and /proc: Linux")

LONG_JOBS = textwrap.dedent(
    """
    import signal, sys, time
    from concurrent.futures import as_completed
    from paper_repro.parallel import job_pool

    try:
        with job_pool(2) as pool:
            futures = [pool.submit(time.sleep, 600) for _ in range(6)]  # six "twenty-minute meshes"
            for fut in as_completed(futures):
                fut.result()
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # as paper_repro.cli.main does
        print("interrupted", file=sys.stderr)
        sys.exit(130)
    """
)


def children(pid: int) -> list[int]:
    """Live PIDs whose parent is ``pid``."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def sigint_default() -> None:
    """In the child before it runs: SIGINT back to its default. A child inherits an ignored
    SIGINT (a job started in the background, ``nohup``), and Python then never raises
    KeyboardInterrupt, so a Ctrl-C case would not be tested at all."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def workers_of(proc: subprocess.Popen, n: int, timeout: float = 300) -> list[int]:
    """Wait until ``proc`` has ``n`` worker processes (spawned: ``spawn_main`` in the command line)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        found = [c for c in children(proc.pid) if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()
                 and b"resource_tracker" not in Path(f"/proc/{c}/cmdline").read_bytes()]
        if len(found) >= n:
            return found
        time.sleep(0.05)
    raise AssertionError("the workers never started")


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO_ROOT)}


def interrupt_twice(proc: subprocess.Popen) -> None:
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.2)
    try:
        os.killpg(proc.pid, signal.SIGINT)  # a second, impatient Ctrl-C
    except ProcessLookupError:
        pass


def stopped(cmd: list[str], n_workers: int, stop=interrupt_twice, inside=None) -> tuple[int, str, list[int]]:
    """Run ``cmd`` in its own session, wait for its ``n_workers`` workers (and ``inside(worker)``
    if given), ``stop(proc)`` it, and return (exit status, stderr, the workers' PIDs). The jobs
    would run for minutes: a generous limit tells a stop from a hang."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env(),
                            start_new_session=True, preexec_fn=sigint_default)
    try:
        workers = workers_of(proc, n_workers)
        if inside is not None:
            inside(workers[0])
        stop(proc)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, err, workers


def build_command(out: Path) -> list[str]:
    """A small two-class, two-worker ``paper-repro data`` into ``out``."""
    return [sys.executable, "-m", "paper_repro", "data", "--classes", "chair,car", "--resolution", "16", "--count",
            "6", "--workers", "2", "--no-progress", "--out", str(out)]


def test_ctrl_c_ends_workers_inside_long_jobs(tmp_path):
    returncode, err, workers = stopped([sys.executable, "-c", LONG_JOBS], 2)
    assert returncode == 130 and "interrupted" in err and "Traceback" not in err, err
    time.sleep(0.5)
    assert not [w for w in workers if alive(w)], "workers left running"


def test_ctrl_c_of_a_parallel_build_exits_130_and_a_rerun_resumes(tmp_path):
    out = tmp_path / "ds"
    cmd = build_command(out)
    returncode, err, workers = stopped(cmd, 2)
    assert returncode == 130 and "interrupted; rerun the same command to resume" in err, err
    assert "Traceback" not in err
    time.sleep(0.5)
    assert not [w for w in workers if alive(w)]
    rerun = subprocess.run(cmd, capture_output=True, text=True, env=env(), timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    for c in ("chair", "car"):
        assert (out / c / paths.MANIFEST_NAME).is_file()
    assert not list(out.rglob("*.tmp"))


def test_sigterm_of_a_parallel_build_ends_its_workers_and_exits_143(tmp_path):
    """``kill PID`` of the parent alone (a batch system's stop): the same clean-up as Ctrl-C,
    no traceback and no leaked-semaphore warning of a parent that died under its pool."""
    returncode, err, workers = stopped(build_command(tmp_path / "ds"), 2, stop=subprocess.Popen.terminate)
    assert returncode == 143 and "terminated (SIGTERM); rerun the same command to resume" in err, err
    assert "Traceback" not in err and "leaked" not in err, err
    time.sleep(0.5)
    assert not [w for w in workers if alive(w)]


def long_mesh(folder: Path) -> Path:
    """A sphere of 20480 faces: its SDF at 128^3 takes tens of seconds (a "twenty-minute mesh")."""
    import trimesh

    folder.mkdir(parents=True)
    trimesh.creation.icosphere(5).export(folder / "sphere.ply")
    return folder / "sphere.ply"


def wait_inside_the_job(worker: int, timeout: float = 300) -> None:
    """Wait until ``worker`` has loaded libigl (it imports it to run its job), then one second more."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and b"pyigl_core" not in Path(f"/proc/{worker}/maps").read_bytes():
        time.sleep(0.05)
    time.sleep(1.0)


@pytest.mark.parametrize("command", ["sdf -j 1", "data --workers 1"])
def test_ctrl_c_with_one_worker_ends_it_inside_one_long_mesh(tmp_path, command):
    """With one worker the mesh runs in a worker process too, not in the command's own (where
    Ctrl-C would wait for the current libigl call to return): it stops as with ``-j 2``."""
    mesh, out = long_mesh(tmp_path / "meshes"), tmp_path / "out"
    argv = (["sdf", str(mesh), "-r", "128", "-j", "1", "-q", "-o", str(out)] if command.startswith("sdf") else
            ["data", "--source", "meshes", "--meshes", str(mesh.parent), "--class", "long", "--resolution", "128",
             "--workers", "1", "--no-progress", "--out", str(out)])
    returncode, err, (worker,) = stopped([sys.executable, "-m", "paper_repro", *argv], 1, inside=wait_inside_the_job)
    assert returncode == 130 and "interrupted; rerun the same command to resume" in err, err
    assert "Traceback" not in err, err
    time.sleep(0.5)
    assert not alive(worker), "the worker was left running"
    assert not list(out.rglob("*.npy")) and not list(out.rglob("*.tmp"))  # stopped inside the mesh, no debris
