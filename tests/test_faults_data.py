"""The dataset builder and reader under faults and bad arguments: nothing lost, nothing silent.

Environment faults (a write that fails, a dead worker) are retried by the next run and never
recorded as bad input; bad arguments are one-line errors with exit status 2 and no output;
edited inputs are rebuilt; corrupted arrays are refused on load; one writer per class folder.
"""

from __future__ import annotations

import errno
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from paper_repro import paths
from paper_repro.cli import main
from paper_repro.config import DEFAULT_PROFILE, load_profile
from paper_repro.data.plan import dataset_folder
from paper_repro.data import build as B
from paper_repro.data import procedural
from paper_repro.data.dataset import DatasetError, load_manifest, load_split
from paper_repro.locks import FolderLockedError, folder_lock

R = 16


def build(out, categories=("chair",), count=3, **kw):
    kw.setdefault("workers", 1)
    kw.setdefault("progress", False)
    return B.build_dataset("procedural", list(categories), R, count, out, **kw)


def data_cli(out, *extra):
    return main(["data", "--classes", "chair", "--resolution", str(R), "--count", "3", "--workers", "1",
                 "--no-progress", "--out", str(out), *extra])


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*.tmp"))


# ------------------------------------------------------------------------------ environment faults


def test_a_failed_write_is_retried_not_recorded_as_bad_input(tmp_path, monkeypatch, capsys, jobs_in_process):
    out = tmp_path / "ds"
    real = B.atomic_save_npy
    calls = {"n": 0}

    def full_disk(path, array):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, array)

    monkeypatch.setattr(B, "atomic_save_npy", full_disk)
    assert data_cli(out) == 1  # work left to do: non-zero
    err = capsys.readouterr().err
    assert "No space left on device" in err and "rerun" in err
    shapes = out / "chair" / paths.SHAPES_DIRNAME
    assert len(list(shapes.glob("*.json"))) == 2  # the failed shape has no record ...
    assert not (out / "chair" / paths.MANIFEST_NAME).exists() and leftovers(out) == []
    monkeypatch.setattr(B, "atomic_save_npy", real)
    assert data_cli(out) == 0  # ... so the next run builds it
    manifest = load_manifest(out, "chair")
    assert manifest["n_ok"] == 3 and manifest["n_skipped"] == 0


def test_file_size_limit_is_an_environment_fault(tmp_path):
    # A real write failure (EFBIG under `ulimit -f`): exit 1, no record, no temp file; then a
    # run without the limit completes the dataset.
    out = tmp_path / "ds"
    args = [sys.executable, "-m", "paper_repro", "data", "--classes", "chair", "--resolution", "32", "--count", "2",
            "--workers", "1", "--no-progress", "--out", str(out)]

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))  # a 32^3 field is 131 kB

    proc = subprocess.run(args, preexec_fn=limit, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "rerun" in proc.stderr
    assert not list((out / "chair" / paths.SHAPES_DIRNAME).glob("*.json")) and leftovers(out) == []
    assert subprocess.run(args, capture_output=True, timeout=300).returncode == 0
    assert load_manifest(out, "chair")["n_ok"] == 2


def test_a_dead_worker_gives_a_nonzero_exit_and_resumes(tmp_path, monkeypatch, capsys):
    out = tmp_path / "ds"
    monkeypatch.setattr(B, "_run_tasks", lambda tasks, workers, progress, isolate=False: [])  # every worker died
    assert data_cli(out) == 1
    assert "3 failed" in capsys.readouterr().out
    monkeypatch.undo()
    assert data_cli(out) == 0


# ------------------------------------------------------------------------------ identity


def test_identity_is_the_data_not_the_code(tmp_path, monkeypatch):
    out = tmp_path / "ds"
    build(out)
    first = load_manifest(out, "chair")
    # A refactor: the same values from rearranged code. Everything is reused, nothing changes.
    real = B.geometry.mesh_to_sdf
    monkeypatch.setattr(B.geometry, "mesh_to_sdf", lambda *a, **k: np.copy(real(*a, **k)))
    again = build(out)
    assert again.built == 0 and again.classes["chair"].reused == 3
    assert load_manifest(out, "chair")["manifest_hash"] == first["manifest_hash"]
    fresh = tmp_path / "fresh"
    build(fresh)
    assert load_manifest(fresh, "chair")["manifest_hash"] == first["manifest_hash"]
    # A changed value comes with a bumped version: rebuilt, and the identity changes.
    monkeypatch.setattr(B.geometry, "mesh_to_sdf", lambda *a, **k: real(*a, **k) + np.float32(1e-3))
    monkeypatch.setattr(B.geometry, "SDF_ALGORITHM_VERSION", B.geometry.SDF_ALGORITHM_VERSION + 1)
    changed = build(out)
    assert changed.built == 3
    assert load_manifest(out, "chair")["manifest_hash"] != first["manifest_hash"]


def test_identity_survives_moving_the_source_files(tmp_path):
    # No source text enters the identity: the key names versions and parameters only.
    out = tmp_path / "ds"
    build(out, count=1)
    record = json.loads(next((out / "chair" / paths.SHAPES_DIRNAME).glob("*.json")).read_text())
    assert record["key"] == {"source": "procedural", "category": "chair", "resolution": R, "padding": 0.05,
                             "sdf_version": B.geometry.SDF_ALGORITHM_VERSION, "seed": 0, "generator_version": procedural.GENERATOR_VERSION,
                             "id": "00000", "path": None}


def test_an_edited_mesh_is_rebuilt(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    import trimesh

    trimesh.creation.box((1.0, 0.5, 0.5)).export(folder / "a.stl")
    trimesh.creation.icosphere(2).export(folder / "b.ply")
    out = tmp_path / "ds"
    args = ["data", "--source", "meshes", "--meshes", str(folder), "--class", "mine", "--resolution", str(R),
            "--workers", "1", "--no-progress", "--out", str(out)]
    assert main(args) == 0
    before = np.array(load_split(out, "mine", "all"))
    trimesh.creation.box((1.0, 0.2, 0.9)).export(folder / "a.stl")  # same path, new content
    report_args = args
    assert main(report_args) == 0
    after = np.array(load_split(out, "mine", "all"))
    manifest = load_manifest(out, "mine")
    row_a = next(e["row"] for e in manifest["shapes"] if e["id"] == "a.stl")
    row_b = next(e["row"] for e in manifest["shapes"] if e["id"] == "b.ply")
    assert not np.array_equal(before[row_a], after[row_a]) and np.array_equal(before[row_b], after[row_b])


# ------------------------------------------------------------------------------ integrity on load


def test_corrupted_or_truncated_arrays_are_refused(tmp_path):
    out = tmp_path / "ds"
    build(out, count=3)
    sdf = out / "chair" / paths.SDF_NAME
    good = sdf.read_bytes()
    assert load_split(out, "chair", "all", verify="full").shape == (3, R, R, R)
    corrupt = bytearray(good)
    corrupt[-100:-96] = np.float32(np.nan).tobytes()  # inside the last row: a sampled row
    sdf.write_bytes(bytes(corrupt))
    with pytest.raises(DatasetError, match="sampled rows"):
        load_split(out, "chair", "all")
    sdf.write_bytes(good[:-4096])
    with pytest.raises(DatasetError, match="truncated|not a readable"):
        load_split(out, "chair", "train")
    # Not one of the sampled rows: the sample check alone misses it, the row check of every
    # load (and the full check) sees it (every row is sampled at 3 rows, so use more rows).
    big = tmp_path / "big"
    build(big, count=20)
    manifest = load_manifest(big, "chair")
    spare = sorted(set(range(manifest["n_ok"])) - set(manifest["integrity"]["sample_rows"]))[0]
    path = big / "chair" / paths.SDF_NAME
    header = len(path.read_bytes()) - manifest["n_ok"] * R**3 * 4
    raw = bytearray(path.read_bytes())
    raw[header + spare * R**3 * 4] ^= 0xFF
    path.write_bytes(bytes(raw))
    load_split(big, "chair", "all", verify="sample")  # the cheap check passes
    with pytest.raises(DatasetError, match=f"row {spare} .* does not match its recorded sha256"):
        load_split(big, "chair", "all")
    with pytest.raises(DatasetError, match="sha256"):
        load_split(big, "chair", "all", verify="full")


def test_a_profile_of_another_resolution_is_refused(tmp_path):
    out = tmp_path / "ds"
    build(out, count=2)
    with pytest.raises(DatasetError, match=r"built at 16\^3.*needs 32\^3"):
        load_split(out, "chair", "train", resolution=32)


# ------------------------------------------------------------------------------ bad arguments


@pytest.mark.parametrize("extra, message", [
    (["--resolution", "0"], "--resolution must be in 8..512"),
    (["--resolution", "1025"], "--resolution must be in 8..512"),
    (["--count", "-3"], "--count must be >= 1"),
    (["--padding", "0.7"], "--padding must be"),
    (["--padding", "nan"], "--padding must be"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--shard", "3/2"], "--shard"),
    (["--classes", "sofa"], "no procedural generator for class 'sofa'"),
    (["--classes", "../up"], "bad class name"),
])
def test_bad_arguments_are_one_line_errors_and_write_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "ds"
    args = ["data", "--classes", "chair", "--resolution", str(R), "--count", "2", "--workers", "1",
            "--no-progress", "--out", str(out)]
    # later flags win in argparse, so the bad value replaces the good one
    assert main(args + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]
    assert not out.exists() or not any(out.rglob("*.npy"))


def test_bare_data_builds_the_default_profile_and_says_so(monkeypatch, capsys):
    seen = {}

    def fake_build(source, classes, resolution, count, out, **kw):
        seen.update(source=source, classes=classes, resolution=resolution, count=count, out=out)
        return B.BuildReport(out_dir=out)

    monkeypatch.setattr(B, "build_dataset", fake_build)
    assert main(["data", "--no-progress"]) == 0
    default = load_profile(DEFAULT_PROFILE).data
    assert seen == {"source": "procedural", "classes": ["chair", "table", "car"], "resolution": default.resolution,
                    "count": default.count, "out": dataset_folder("procedural", default.resolution, band=default.sdf_band,
                                                                  part_voxels=default.min_part_voxels)}
    assert f"{DEFAULT_PROFILE} profile" in capsys.readouterr().err


# ------------------------------------------------------------------------------ one writer, one dataset


def test_a_second_writer_is_refused_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "ds"
    with folder_lock(out / "chair", what="dataset class folder"):
        with pytest.raises(FolderLockedError, match=str(os.getpid())):
            build(out)
        assert data_cli(out) == 2
        assert str(os.getpid()) in capsys.readouterr().err
    assert data_cli(out) == 0  # released: the build goes ahead


def test_another_dataset_in_the_folder_needs_overwrite(tmp_path, capsys):
    out = tmp_path / "ds"
    assert data_cli(out) == 0
    assert data_cli(out, "--resolution", "32") == 2
    err = capsys.readouterr().err
    assert "resolution 16 (asked: 32)" in err and "--overwrite" in err
    assert load_manifest(out, "chair")["build"]["resolution"] == R  # untouched
    assert data_cli(out, "--resolution", "32", "--overwrite") == 0
    assert load_manifest(out, "chair")["build"]["resolution"] == 32
    shapes = out / "chair" / paths.SHAPES_DIRNAME
    assert len(list(shapes.glob("*.npy"))) == 3  # no stale shape files of the 16^3 build


# ------------------------------------------------------------------------------ your own meshes


def test_a_folder_of_meshes_is_a_class_read_by_content(tmp_path, capsys):
    import trimesh

    folder = tmp_path / "my meshes"
    (folder / "sub").mkdir(parents=True)
    trimesh.creation.box((1.0, 0.6, 0.8)).export(folder / "box.stl")
    stl_named_obj = folder / "sub" / "model.obj"
    stl_named_obj.write_bytes(trimesh.creation.cylinder(0.3, 1.0).export(file_type="stl"))
    trimesh.creation.icosphere(2).export(folder / "sphere.ply")
    (folder / "broken.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")  # truncated
    (folder / "notes.txt").write_text("not a mesh")
    (folder / "a_folder.obj").mkdir()
    out = tmp_path / "ds"
    assert main(["data", "--source", "meshes", "--meshes", str(folder), "--class", "widgets", "--resolution",
                 str(R), "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    manifest = load_manifest(out, "widgets")
    by_id = {e["id"]: e for e in manifest["shapes"]}
    assert set(by_id) == {"box.stl", "sub/model.obj", "sphere.ply", "broken.off", "a_folder.obj"}
    assert by_id["sub/model.obj"]["status"] == "ok" and by_id["sub/model.obj"]["file_type"] == "stl"
    assert by_id["sphere.ply"]["status"] == "ok" and by_id["box.stl"]["status"] == "ok"
    for bad in ("broken.off", "a_folder.obj"):
        assert by_id[bad]["status"] == "skipped" and bad in by_id[bad]["reason"] and bad in err
    assert "notes.txt" in err  # left out, and said so
    assert load_split(out, "widgets", "all").shape == (3, R, R, R)


def test_missing_mesh_folder_is_an_error(tmp_path, capsys):
    assert main(["data", "--source", "meshes", "--meshes", str(tmp_path / "nope"), "--class", "x",
                 "--resolution", str(R), "--out", str(tmp_path / "o")]) == 2
    assert "no such folder" in capsys.readouterr().err


# ------------------------------------------------------------------------------ said, not hidden


def test_huge_coordinates_are_named_not_called_degenerate():
    from paper_repro.geometry import MeshError, validate_mesh

    v = np.array([[0, 0, 0], [1e300, 0, 0], [0, 1e300, 0], [0, 0, 1e300]], float)
    f = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    with pytest.raises(MeshError, match="coordinates up to 1e\\+300"):
        validate_mesh(v, f, "big.obj")


def test_reasons_name_the_file_relative_to_a_relative_root(tmp_path, monkeypatch, capsys):
    from paper_repro.data import shapenet

    root = tmp_path / "sn"
    bad = root / shapenet.SYNSETS["chair"] / "m1" / "model.obj"
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"\x00\xff garbage")
    (root / shapenet.SYNSETS["chair"] / "m2" / "model.obj").mkdir(parents=True)  # a folder named model.obj
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "ds"
    assert main(["data", "--source", "shapenet", "--shapenet-root", "sn", "--classes", "chair", "--resolution", str(R),
                 "--workers", "1", "--no-progress", "--out", str(out)]) == 1  # nothing could be built
    manifest = load_manifest(out, "chair")
    reasons = {e["id"]: e["reason"] for e in manifest["shapes"]}
    assert set(reasons) == {"m1", "m2"}  # neither left out without a word
    for mid, reason in reasons.items():
        assert reason.startswith(f"{shapenet.SYNSETS['chair']}/{mid}/model.obj"), reason
        assert str(tmp_path) not in reason


def test_training_on_a_dataset_of_another_resolution_is_one_line(tmp_path, capsys):
    out = tmp_path / "ds"
    build(out, count=2)  # 16^3
    capsys.readouterr()  # the build's own notes (a split of 2 shapes is tiny)
    assert main(["train", "lfg", "--profile", "cpu", "--class", "chair", "--dataset-dir", str(out),
                 "--out", str(tmp_path / "run"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "built at 16^3, but the profile needs 32^3" in err[0]
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_shards_of_one_class_may_build_at_once(tmp_path):
    # A cluster array: shard 0/2 is still running (holds its lock) when shard 1/2 starts.
    out = tmp_path / "ds"
    with folder_lock(out / "chair", what="dataset class folder", name=f"{paths.LOCK_NAME}.shard-0-of-2"):
        second = build(out, count=4, shard="1/2")
        assert second.classes["chair"].built == 2 and not second.complete
        with pytest.raises(FolderLockedError, match=str(os.getpid())):
            build(out, count=4, shard="0/2")  # the same shard twice is refused
    first = build(out, count=4, shard="0/2")  # the first shard finishes and merges
    assert first.complete and load_manifest(out, "chair")["n_ok"] == 4
