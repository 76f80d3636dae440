"""Fault injection against the real commands: kill -9, Ctrl-C, a full disk, hostile files.

    .venv/bin/python bench/faults.py [--quick] [--resolution 32] [--count 8] [--json PATH]

Each case runs ``paper-repro`` in a subprocess on a scratch folder, injects the fault, checks
what it left behind and prints how long the command took to stop (seconds from the fault, or
from the start for the hostile files):

- ``kill -9`` of the parent while two workers build: the workers must die with it (no
  orphans), and a rerun resumes to bytes identical to a build without faults;
- Ctrl-C (SIGINT to the process group, twice: an impatient user) of ``data`` with two
  workers: exit 130, no traceback, no worker left, no temporary file, a rerun resumes to
  identical bytes;
- Ctrl-C of ``data --source meshes`` and of ``sdf``, with two workers and with one
  (``--workers 1``, ``-j 1``: the mesh runs in one worker process), while a worker is inside
  one long mesh (a large sphere at a high resolution, tens of seconds alone): all must stop
  within a few seconds, not when the mesh is done;
- a full disk, here a file-size limit (``ulimit -f``, the writes fail with EFBIG exactly as
  with ENOSPC): exit 1, nothing recorded as bad input, a rerun without the limit completes;
- a mesh folder holding a FIFO and a link to ``/dev/zero``: the build finishes (it used to
  block forever or spin reading zeros), naming both as refused;
- a ``.lock`` that is a symbolic link to a file elsewhere: refused, exit 2, the file intact.

``--quick`` (what CI runs) uses a smaller grid, fewer shapes and a smaller long mesh. Prints
one line per case and exits non-zero if any check fails.
"""

from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import write_json

from paper_repro import paths

CLASSES = ("chair", "car")


def command(out: Path, resolution: int, count: int, workers: int) -> list[str]:
    return [sys.executable, "-m", "paper_repro", "data", "--classes", ",".join(CLASSES), "--resolution",
            str(resolution), "--count", str(count), "--workers", str(workers), "--no-progress", "--out", str(out)]


def records(out: Path) -> int:
    return sum(len(list((out / c / paths.SHAPES_DIRNAME).glob("*.json"))) for c in CLASSES)


def children(pid: int) -> list[int]:
    """PIDs whose parent is ``pid`` (Linux /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def workers_of(pid: int) -> list[int]:
    """The spawned pool workers of ``pid`` (not multiprocessing's resource tracker)."""
    out = []
    for c in children(pid):
        try:
            cmdline = Path(f"/proc/{c}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmdline and b"resource_tracker" not in cmdline and alive(c):
            out.append(c)
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def tree(out: Path) -> dict[str, bytes]:
    return {c: (out / c / paths.SDF_NAME).read_bytes() for c in CLASSES if (out / c / paths.SDF_NAME).is_file()}


def sigint_default() -> None:
    """In the child before it runs: SIGINT back to its default. A child inherits an ignored
    SIGINT (a job started in the background, ``nohup``), and Python then never raises
    KeyboardInterrupt, so a Ctrl-C case would not be tested at all."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def wait_until(proc: subprocess.Popen, ready, timeout: float = 600) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None and not ready():
        time.sleep(0.02)


def interrupt(proc: subprocess.Popen) -> tuple[float, str]:
    """Ctrl-C twice (0.2 s apart) to ``proc``'s process group; (seconds until it exited, stderr)."""
    start = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.2)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=600)
    return time.monotonic() - start, err or ""


def reap(pids: list[int]) -> list[int]:
    """The PIDs still running 2 s later (then killed, so a failed check leaves nothing behind)."""
    time.sleep(2.0)
    left = [p for p in pids if alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    return left


def long_mesh_folder(folder: Path, subdivisions: int) -> Path:
    """A folder of four small boxes and one sphere of ``20 * 4**subdivisions`` faces."""
    import trimesh

    folder.mkdir(parents=True)
    trimesh.creation.icosphere(subdivisions).export(folder / "0_long.ply")
    for i in range(4):
        trimesh.creation.box((1.0, 0.5 + 0.1 * i, 0.8)).export(folder / f"box{i}.stl")
    return folder


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small grids and counts (CI)")
    parser.add_argument("--resolution", type=int, default=None, help="grid of the data cases (default 32, quick 16)")
    parser.add_argument("--count", type=int, default=None, help="shapes per class (default 8, quick 4)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    res = args.resolution or (16 if args.quick else 32)
    count = args.count or (4 if args.quick else 8)
    long_res, long_sub = (128, 5) if args.quick else (256, 6)
    results, ok = {}, True

    def check(case: str, passed: bool, seconds: float | None, detail: str) -> None:
        nonlocal ok
        ok &= passed
        results[case] = {"passed": passed, "seconds": None if seconds is None else round(seconds, 2), "detail": detail}
        took = "" if seconds is None else f" [{seconds:.2f} s]"
        print(f"{'ok  ' if passed else 'FAIL'} {case}{took}: {detail}", flush=True)

    with tempfile.TemporaryDirectory(prefix="bench_faults_") as tmp:
        tmp = Path(tmp)
        ref = tmp / "ref"
        subprocess.run(command(ref, res, count, 2), check=True, capture_output=True)
        reference = tree(ref)

        # kill -9 of the parent while its workers build
        out = tmp / "kill9"
        proc = subprocess.Popen(command(out, res, count, 2), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True, preexec_fn=sigint_default)
        wait_until(proc, lambda: records(out) >= 2)
        workers = workers_of(proc.pid)
        start = time.monotonic()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        orphans = reap(workers)
        stopped = time.monotonic() - start - 2.0  # reap waited 2 s before looking
        done = records(out)
        rerun = subprocess.run(command(out, res, count, 2), capture_output=True, text=True)
        same = rerun.returncode == 0 and tree(out) == reference
        check("kill -9", not orphans and same, stopped,
              f"{len(workers)} workers at the kill, {len(orphans)} left running; {done} shapes recorded; "
              f"rerun exit {rerun.returncode}, identical bytes: {same}")

        # Ctrl-C of a parallel build
        out = tmp / "sigint"
        proc = subprocess.Popen(command(out, res, count, 2), stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=sigint_default)
        wait_until(proc, lambda: records(out) >= 2)
        workers = workers_of(proc.pid)
        seconds, err = interrupt(proc)
        left = reap(workers)
        temps = sorted(str(p.relative_to(out)) for p in out.rglob("*.tmp"))
        rerun = subprocess.run(command(out, res, count, 2), capture_output=True, text=True)
        same = rerun.returncode == 0 and tree(out) == reference
        check("Ctrl-C data", proc.returncode == 130 and not temps and not left and "Traceback" not in err and same,
              seconds, f"exit {proc.returncode}, workers left {len(left)}, temp files {temps}, traceback "
              f"{'Traceback' in err}; rerun exit {rerun.returncode}, identical bytes: {same}")

        # Ctrl-C while a worker is inside one long mesh (the first in name order): data --source
        # meshes and sdf, with two workers and with one
        folder = long_mesh_folder(tmp / "long", long_sub)
        meshes = sorted(map(str, folder.iterdir()))
        for case, argv, out, n in (
            ("Ctrl-C data, long mesh", ["data", "--source", "meshes", "--meshes", str(folder), "--class", "long",
                                        "--resolution", str(long_res), "--workers", "2", "--no-progress", "--out"],
             tmp / "long-ds", 2),
            ("Ctrl-C sdf -j 2, long mesh", ["sdf", *meshes, "-r", str(long_res), "-j", "2", "-q", "-o"],
             tmp / "long-sdf", 2),
            ("Ctrl-C data --workers 1, long mesh", ["data", "--source", "meshes", "--meshes", str(folder), "--class",
                                                    "long", "--resolution", str(long_res), "--workers", "1",
                                                    "--no-progress", "--out"], tmp / "long-ds1", 1),
            ("Ctrl-C sdf -j 1, long mesh", ["sdf", *meshes, "-r", str(long_res), "-j", "1", "-q", "-o"],
             tmp / "long-sdf1", 1),
        ):
            cmd = [sys.executable, "-m", "paper_repro", *argv, str(out)]
            begun = time.monotonic()
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                    start_new_session=True, preexec_fn=sigint_default)
            wait_until(proc, lambda: len(workers_of(proc.pid)) >= n)
            time.sleep(3.0)  # every worker busy: one inside the long mesh
            workers = workers_of(proc.pid)
            running = time.monotonic() - begun
            seconds, err = interrupt(proc)
            left = reap(workers)
            temps = sorted(str(p.relative_to(out)) for p in out.rglob("*.tmp")) if out.exists() else []
            rerun_note, passed_rerun = "", True
            if case == "Ctrl-C data, long mesh" and not args.quick:  # one rerun shows the resume
                rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
                rerun_note, passed_rerun = f"; rerun exit {rerun.returncode}", rerun.returncode == 0
            check(case, proc.returncode == 130 and len(workers) == n and not left and "Traceback" not in err
                  and not temps and passed_rerun,
                  seconds, f"interrupted {running:.1f} s after the start ({long_res}^3, {20 * 4**long_sub} faces); "
                  f"exit {proc.returncode}, {len(workers)} workers, left {len(left)}, temp files {temps}, traceback "
                  f"{'Traceback' in err}{rerun_note}")

        # a full disk (file-size limit: writes fail with EFBIG)
        out = tmp / "full"
        limit = 16 * 1024  # below one 16^3 field (16 kB + header) and one 32^3 field (131 kB)

        def small_disk() -> None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

        start = time.monotonic()
        full = subprocess.run(command(out, res, count, 1), preexec_fn=small_disk, capture_output=True, text=True)
        seconds = time.monotonic() - start
        recorded, temps = records(out), sorted(str(p) for p in out.rglob("*.tmp"))
        rerun = subprocess.run(command(out, res, count, 2), capture_output=True, text=True)
        same = rerun.returncode == 0 and tree(out) == reference
        check("disk full", full.returncode == 1 and recorded == 0 and not temps and "Traceback" not in full.stderr
              and same, seconds, f"exit {full.returncode}, {recorded} shapes recorded as done, temp files {temps}; "
              f"rerun exit {rerun.returncode}, identical bytes: {same}")

        # hostile mesh folder: a FIFO and a link to /dev/zero among the meshes
        folder = tmp / "hostile"
        long_mesh_folder(folder, 1)
        os.mkfifo(folder / "pipe.obj")
        os.symlink("/dev/zero", folder / "z.obj")
        cmd = [sys.executable, "-m", "paper_repro", "data", "--source", "meshes", "--meshes", str(folder), "--class",
               "hostile", "--resolution", str(res), "--workers", "1", "--no-progress", "--out", str(tmp / "hostile-ds")]
        start = time.monotonic()
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
            rc, err = run.returncode, run.stderr
        except subprocess.TimeoutExpired:
            rc, err = None, "timed out after 300 s"
        seconds = time.monotonic() - start
        named = "pipe.obj: a FIFO" in err and "z.obj: a device (through a link)" in err
        check("FIFO and /dev/zero link", rc == 0 and named, seconds,
              f"exit {rc}, both refused by name: {named}")

        # a .lock that is a symbolic link to a file elsewhere
        victim = tmp / "victim.txt"
        victim.write_text("precious\n")
        out = tmp / "symlock"
        (out / "chair").mkdir(parents=True)
        os.symlink(victim, out / "chair" / paths.LOCK_NAME)
        start = time.monotonic()
        argv = command(out, res, 2, 1)
        argv[argv.index("--classes") + 1] = "chair"
        run = subprocess.run(argv, capture_output=True, text=True)
        seconds = time.monotonic() - start
        intact = victim.read_text() == "precious\n"
        check("symlinked lock", run.returncode == 2 and intact and "symbolic link" in run.stderr, seconds,
              f"exit {run.returncode}, target intact: {intact}; {run.stderr.strip()[-110:]}")
    write_json(args.json, results)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
