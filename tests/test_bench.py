"""Every bench in ``bench/`` runs: its ``--quick`` mode (seconds, every code path once) as a
subprocess, so that a bench the code has moved away from fails the test run (and CI) instead
of rotting until someone needs its numbers. The numbers themselves are not checked (speed
belongs to the benches, not to tests).

Each run gets scratch data, build, results and figure folders, so nothing in the repository is
read from or written to but the code.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from conftest import GL_REASON
from paper_repro.paths import BUILD_ENV, DATA_ENV, FIGURES_ENV, REPO_ROOT, RESULTS_ENV

BENCH_DIR = REPO_ROOT / "bench"
BENCHES = sorted(p.name for p in BENCH_DIR.glob("[!_]*.py"))
NEEDS_GL = {"sample.py"}  # renders its meshes


def test_every_bench_has_a_quick_mode():
    assert {"dataset.py", "evaluate.py", "faults.py", "sample.py", "sdf.py", "train_step.py"} <= set(BENCHES)
    lacking = [name for name in BENCHES if "--quick" not in (BENCH_DIR / name).read_text()
               and "parse_with_quick" not in (BENCH_DIR / name).read_text()]
    assert not lacking, f"benches without --quick: {lacking}"


@pytest.mark.bench
@pytest.mark.slow
@pytest.mark.parametrize("name", BENCHES)
def test_bench_runs_quick(name, tmp_path):
    if name in NEEDS_GL and GL_REASON is not None:
        pytest.skip(f"no offscreen GL: {GL_REASON}")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO_ROOT), os.environ.get("PYTHONPATH", "")])}
    for var, folder in ((DATA_ENV, "data"), (BUILD_ENV, "build"), (RESULTS_ENV, "results"), (FIGURES_ENV, "figures")):
        env[var] = str(tmp_path / folder)
    run = subprocess.run([sys.executable, str(BENCH_DIR / name), "--quick"], cwd=BENCH_DIR, env=env,
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, f"{name} --quick exit {run.returncode}:\n{run.stdout[-2000:]}\n{run.stderr[-3000:]}"
    assert run.stdout.strip(), f"{name} --quick printed nothing"
