"""Fault injection against the real ``paper-repro data`` command: kill -9, Ctrl-C, a full disk.

    .venv/bin/python bench/faults.py [--resolution 32] [--count 8] [--json PATH] [--quick]

Each case runs the command in a subprocess on a scratch folder, injects the fault, checks what
it left behind, reruns the same command and checks that the dataset is byte-identical to one
built without faults:

- ``kill -9`` of the parent while two workers build: the workers must die with it (no
  orphans), and a rerun resumes;
- Ctrl-C (SIGINT to the process group): exit 130, no temporary file left, a rerun resumes;
- a full disk, here a file-size limit (``ulimit -f``, the writes fail with EFBIG exactly as
  with ENOSPC): exit 1, nothing recorded as bad input, a rerun without the limit completes.

Prints one line per case and exits non-zero if any check fails. Times are not the point.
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

from _common import parse_with_quick, write_json

from paper_repro import paths


def command(out: Path, resolution: int, count: int, workers: int) -> list[str]:
    return [sys.executable, "-m", "paper_repro", "data", "--classes", "chair,car", "--resolution", str(resolution),
            "--count", str(count), "--workers", str(workers), "--no-progress", "--out", str(out)]


def records(out: Path) -> int:
    return sum(len(list((out / c / paths.SHAPES_DIRNAME).glob("*.json"))) for c in ("chair", "car"))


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


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def tree(out: Path) -> dict[str, bytes]:
    return {c: (out / c / paths.SDF_NAME).read_bytes() for c in ("chair", "car")}


def wait_for_records(proc: subprocess.Popen, out: Path, n: int, timeout: float = 300) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None and records(out) < n:
        time.sleep(0.02)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=32)
    parser.add_argument("--count", type=int, default=8)
    parser.add_argument("--json", type=Path, default=None)
    args = parse_with_quick(parser, argv, {"resolution": 16, "count": 3})
    results, ok = {}, True

    def check(case: str, passed: bool, detail: str) -> None:
        nonlocal ok
        ok &= passed
        results[case] = {"passed": passed, "detail": detail}
        print(f"{'ok  ' if passed else 'FAIL'} {case}: {detail}")

    with tempfile.TemporaryDirectory(prefix="bench_faults_") as tmp:
        tmp = Path(tmp)
        ref = tmp / "ref"
        subprocess.run(command(ref, args.resolution, args.count, 2), check=True, capture_output=True)
        reference = tree(ref)

        # kill -9 of the parent while its workers build
        out = tmp / "kill9"
        proc = subprocess.Popen(command(out, args.resolution, args.count, 2), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        wait_for_records(proc, out, 2)
        workers = [c for c in children(proc.pid) if alive(c)]
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        time.sleep(2.0)
        orphans = [w for w in workers if alive(w)]
        for w in orphans:  # clean up whatever a failed check left running
            os.kill(w, signal.SIGKILL)
        done = records(out)
        rerun = subprocess.run(command(out, args.resolution, args.count, 2), capture_output=True, text=True)
        check("kill -9", not orphans and rerun.returncode == 0 and tree(out) == reference,
              f"{len(workers)} workers at the kill, {len(orphans)} left running; {done} shapes recorded; "
              f"rerun exit {rerun.returncode}, identical bytes: {rerun.returncode == 0 and tree(out) == reference}")

        # Ctrl-C
        out = tmp / "sigint"
        proc = subprocess.Popen(command(out, args.resolution, args.count, 2), stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        wait_for_records(proc, out, 2)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        temps = sorted(str(p.relative_to(out)) for p in out.rglob("*.tmp"))
        rerun = subprocess.run(command(out, args.resolution, args.count, 2), capture_output=True, text=True)
        check("Ctrl-C", proc.returncode == 130 and not temps and "Traceback" not in err and tree(out) == reference,
              f"exit {proc.returncode}, temp files left {temps}, traceback {'Traceback' in err}; "
              f"rerun exit {rerun.returncode}, identical bytes: {tree(out) == reference}")

        # a full disk (file-size limit: writes fail with EFBIG)
        out = tmp / "full"
        limit = 2 * args.resolution**3  # half of one float32 field

        def small_disk() -> None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

        full = subprocess.run(command(out, args.resolution, args.count, 1), preexec_fn=small_disk,
                              capture_output=True, text=True)
        recorded, temps = records(out), sorted(str(p) for p in out.rglob("*.tmp"))
        rerun = subprocess.run(command(out, args.resolution, args.count, 2), capture_output=True, text=True)
        check("disk full", full.returncode == 1 and recorded == 0 and not temps and "Traceback" not in full.stderr
              and rerun.returncode == 0 and tree(out) == reference,
              f"exit {full.returncode}, {recorded} shapes recorded as done, temp files {temps}; "
              f"rerun exit {rerun.returncode}, identical bytes: {tree(out) == reference}")
    write_json(args.json, results)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
