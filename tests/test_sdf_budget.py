"""A time budget per mesh (issue 24): ``mesh_to_sdf(budget=)``, ``paper-repro sdf --max-seconds`` /
``--sdf-mode`` and ``paper-repro data --max-seconds``: a mesh past its budget is too slow, named
with its stage, not bad input, and a rerun with more time builds it; ``--quick`` of the bench.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from paper_repro import geometry as geo
from paper_repro.cli import main
from paper_repro.paths import MESHES_DIR, REPO_ROOT

R = 12  # small: these tests share two CPU cores


def _unit(name: str):
    v, f = geo.load_mesh(MESHES_DIR / name)
    return geo.normalize_mesh(v)[0], f


def test_budget_records_stages_and_stops_past_its_limit():
    v, f = _unit("spot_holes.obj")
    budget = geo.Budget()
    field = geo.mesh_to_sdf(v, f, R, budget=budget)
    assert {"distance", "winding", "certificate", "split", "refine"} <= set(budget.stages)
    assert budget.counts["pieces"] >= len(f)  # an open mesh: every face classified
    np.testing.assert_array_equal(field, geo.mesh_to_sdf(v, f, R))  # the budget changes nothing
    with pytest.raises(geo.SdfTooSlow) as err:
        geo.mesh_to_sdf(v, f, R, budget=geo.Budget(max_seconds=0.0))
    assert err.value.stage == "start" and "too slow" in str(err.value)
    assert not isinstance(err.value, geo.MeshError)  # slow is not bad input


def test_sdf_command_reports_a_slow_mesh_and_writes_the_others(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sdf", str(MESHES_DIR / "spot_holes.obj"), "-r", str(R), "-o", str(out), "--quiet",
                 "--max-seconds", "1e-9"]) == 3
    err = capsys.readouterr().err
    assert "spot_holes.obj: too slow" in err and "in stage '" in err and "failed" not in err
    assert not out.exists() or not list(out.iterdir())  # nothing written for it
    # the same command with a larger budget builds it
    assert main(["sdf", str(MESHES_DIR / "spot_holes.obj"), "-r", str(R), "-o", str(out), "--quiet",
                 "--max-seconds", "600"]) == 0
    assert (out / "spot_holes.npy").exists()


def test_sdf_mode_faces_is_the_distance_to_every_face_and_is_recorded(tmp_path):
    out = tmp_path / "out"
    assert main(["sdf", str(MESHES_DIR / "chair_6boxes.obj"), "-r", str(R), "-o", str(out), "--quiet",
                 "--sdf-mode", "faces"]) == 0
    v, f = _unit("chair_6boxes.obj")
    field = np.load(out / "chair_6boxes.npy")
    np.testing.assert_array_equal(field, geo.mesh_to_sdf(v, f, R, clip_hidden=False))
    assert not np.array_equal(field, geo.mesh_to_sdf(v, f, R))  # the chair has hidden faces
    assert json.loads((out / "chair_6boxes.json").read_text())["sdf_mode"] == "faces"
    assert main(["sdf", str(MESHES_DIR / "spot.obj"), "-r", str(R), "-o", str(out), "--quiet"]) == 0
    assert json.loads((out / "spot.json").read_text())["sdf_mode"] == "boundary"


def test_data_leaves_a_slow_mesh_for_a_rerun(tmp_path, capsys):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    shutil.copy(MESHES_DIR / "chair_6boxes.obj", meshes)
    out = tmp_path / "ds"
    args = ["data", "--source", "meshes", "--class", "parts", "--meshes", str(meshes), "--resolution", "8",
            "--out", str(out), "--workers", "1", "--no-progress"]
    assert main([*args, "--max-seconds", "1e-9"]) == 1
    err = capsys.readouterr().err
    slow = [line for line in err.splitlines() if "too slow" in line]
    assert slow and all(line.startswith("failed: parts") and "in stage '" in line for line in slow)  # not "skipped"
    assert not list((out / "parts").rglob("*.npy")) and not list((out / "parts").rglob("0*.json"))  # nothing recorded
    assert main(args) == 0  # no budget: built
    assert len(list((out / "parts" / "shapes").glob("*.npy"))) == 1


def test_bench_quick_runs_in_seconds():
    res = subprocess.run([sys.executable, str(REPO_ROOT / "bench" / "sdf.py"), "--quick"],
                         capture_output=True, text=True, timeout=300, check=True)
    # the --real table's rows (its third column says watertight or not); the other tables follow it
    rows = [line for line in res.stdout.splitlines() if line.strip().startswith(("chair_6boxes", "spot_holes", "fuze"))
            and line.split()[2] in ("yes", "no")]
    assert len(rows) == 3 and all("100.000%" in r for r in rows)
