"""Hostile files and folders (issue 22): FIFOs and devices among the meshes, symlinked locks,
names that are not UTF-8, a mesh moved away mid-build, manifests of the wrong JSON type.

Each case ends in one line naming the file and the problem, never a hang or a traceback, and
writes nothing outside the folders it owns.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from paper_repro import paths
from paper_repro.cli import main
from paper_repro.data import build as B
from paper_repro.data import meshes as M
from paper_repro.data.dataset import DatasetError, load_manifest, load_split
from paper_repro.locks import OutputFolderError, folder_lock, lock_holder

R = 16
LINUX = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="FIFOs, /dev/zero and byte names: Linux")


def box_folder(folder: Path, n: int = 2) -> Path:
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        trimesh.creation.box((1.0, 0.5 + 0.1 * i, 0.8)).export(folder / f"box{i}.stl")
    return folder


def data_meshes(folder: Path, out: Path, *extra: str) -> int:
    return main(["data", "--source", "meshes", "--meshes", str(folder), "--class", "boxes", "--resolution", str(R),
                 "--workers", "1", "--no-progress", "--out", str(out), *extra])


# ------------------------------------------------------------------------------ row 1: FIFOs, devices


@LINUX
def test_fifos_and_device_links_are_refused_unread(tmp_path, capsys):
    folder = box_folder(tmp_path / "m")
    os.mkfifo(folder / "pipe.obj")  # opening it would block forever
    os.mkfifo(folder / "noname")
    os.symlink("/dev/zero", folder / "z.obj")  # reading it would never end
    assert data_meshes(folder, tmp_path / "ds") == 0
    err = capsys.readouterr().err
    for name, what in (("pipe.obj", "a FIFO"), ("noname", "a FIFO"), ("z.obj", "a device (through a link)")):
        assert f"skipped: boxes {name}: {what}" in err
    manifest = load_manifest(tmp_path / "ds", "boxes")
    assert sorted(e["id"] for e in manifest["shapes"]) == ["box0.stl", "box1.stl"]


def test_files_over_the_size_limit_are_refused(tmp_path, monkeypatch):
    folder = box_folder(tmp_path / "m", 1)
    (folder / "huge.obj").write_bytes(b"v 0 0 0\n" * 200)
    monkeypatch.setattr(M, "MAX_MESH_BYTES", 1000)
    listing = M.list_mesh_files(folder)
    assert [m[0] for m in listing.meshes] == ["box0.stl"]
    assert listing.refused[0][0] == "huge.obj" and "more than the" in listing.refused[0][1]


# ------------------------------------------------------------------------------ row 3: symlinked locks


@pytest.mark.parametrize("link", ["symlink", "hardlink"])
def test_a_linked_lock_file_is_refused_and_its_target_untouched(tmp_path, link):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    folder = tmp_path / "run"
    folder.mkdir()
    (os.symlink if link == "symlink" else os.link)(victim, folder / paths.LOCK_NAME)
    with pytest.raises(OutputFolderError, match=r"lock file .*\.lock is (a symbolic link|a hard link)"):
        with folder_lock(folder, what="run folder"):
            pass
    assert victim.read_text() == "precious\n"
    assert lock_holder(folder) is None  # reading the PID does not follow the link either


@LINUX
def test_a_fifo_lock_file_is_refused_without_blocking(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    os.mkfifo(folder / paths.LOCK_NAME)
    assert lock_holder(folder) is None
    with pytest.raises(OutputFolderError, match="not a regular file"):
        with folder_lock(folder):
            pass


def test_a_symlinked_lock_in_a_dataset_is_one_line_exit_2(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    class_dir = tmp_path / "ds" / "chair"
    class_dir.mkdir(parents=True)
    os.symlink(victim, class_dir / paths.LOCK_NAME)
    assert main(["data", "--classes", "chair", "--resolution", str(R), "--count", "2", "--workers", "1",
                 "--no-progress", "--out", str(tmp_path / "ds")]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert victim.read_text() == "precious\n"


# ------------------------------------------------------------------------------ row 7: non-UTF-8 names


@LINUX
def test_a_name_that_is_not_utf8_is_reported_and_the_rest_built(tmp_path, capsys):
    folder = box_folder(tmp_path / "m")
    bad = os.fsdecode(b"caf\xe9.stl")
    os.link(folder / "box0.stl", folder / bad)
    assert data_meshes(folder, tmp_path / "ds") == 0
    err = capsys.readouterr().err
    assert "caf\\xe9.stl: its name is not valid UTF-8" in err and "Traceback" not in err
    assert load_split(tmp_path / "ds", "boxes", "all").shape[0] == 2


@LINUX
def test_sdf_of_a_mesh_whose_name_is_not_utf8(tmp_path, capsys):
    folder = box_folder(tmp_path / "m", 1)
    bad = folder / os.fsdecode(b"m\xf6bel.stl")
    os.rename(folder / "box0.stl", bad)
    assert main(["sdf", str(bad), "-r", "8", "-o", str(tmp_path / "out"), "-q"]) == 0
    written = os.listdir(tmp_path / "out")
    assert sorted(os.fsencode(n) for n in written) == [b"m\xf6bel.json", b"m\xf6bel.npy"]
    record = json.loads((tmp_path / "out" / os.fsdecode(b"m\xf6bel.json")).read_text())
    assert record["source"].endswith("m\\xf6bel.stl")


# ------------------------------------------------------------------------------ row 8: missing, not bad


def test_a_mesh_moved_away_mid_build_is_built_when_it_comes_back(tmp_path, monkeypatch, capsys, jobs_in_process):
    folder = box_folder(tmp_path / "m", 3)
    away = tmp_path / "away.stl"
    real_load = B._load_input

    def load_and_move(task):
        if task.shape_id == "box1.stl" and (folder / "box1.stl").exists():
            os.rename(folder / "box1.stl", away)  # moved away between planning and loading
        return real_load(task)

    monkeypatch.setattr(B, "_load_input", load_and_move)
    assert data_meshes(folder, tmp_path / "ds") == 1  # not done: rerun when it is back
    err = capsys.readouterr().err
    assert "box1.stl: missing (moved or deleted during the build)" in err
    assert not (tmp_path / "ds" / "boxes" / paths.MANIFEST_NAME).exists()
    monkeypatch.setattr(B, "_load_input", real_load)
    os.rename(away, folder / "box1.stl")
    assert data_meshes(folder, tmp_path / "ds") == 0
    shapes = load_manifest(tmp_path / "ds", "boxes")["shapes"]
    assert [s["status"] for s in shapes] == ["ok", "ok", "ok"]


# ------------------------------------------------------------------------------ row 10: manifest types


def _built(tmp_path) -> Path:
    out = tmp_path / "ds"
    B.build_dataset("procedural", ["chair"], R, 2, out, workers=1, progress=False)
    return out


@pytest.mark.parametrize("edit", ["list", "integrity-string", "shapes-number", "rows-out-of-range"])
def test_manifests_of_the_wrong_json_type_are_refused_in_one_line(tmp_path, capsys, edit):
    out = _built(tmp_path)
    path = out / "chair" / paths.MANIFEST_NAME
    manifest = json.loads(path.read_text())
    if edit == "list":
        manifest = [manifest]
    elif edit == "integrity-string":
        manifest["integrity"] = "trust me"
    elif edit == "rows-out-of-range":
        manifest["integrity"]["sample_rows"] = [10**9]
    else:
        manifest["shapes"] = 3
        from paper_repro.data.dataset import content_hash

        manifest["manifest_hash"] = content_hash(manifest)  # a consistent but malformed manifest
    path.write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match=str(path).replace("\\", "\\\\")):
        load_split(out, "chair", "all")
    # a build over it treats it as not merged (it is rebuilt from the shape records), no traceback
    assert main(["data", "--profile", "cpu", "--classes", "chair", "--resolution", str(R), "--count", "2",
                 "--workers", "1", "--no-progress", "--out", str(out)]) == 0  # cpu: the library's data defaults
    assert "Traceback" not in capsys.readouterr().err
    assert load_split(out, "chair", "all").shape == (2, R, R, R)
    assert np.isfinite(np.asarray(load_split(out, "chair", "all"))).all()


# ------------------------------------------------------------------------------ row 9: every row checked


@pytest.mark.parametrize("damage", ["nan", "flip"])
def test_a_damaged_row_the_sample_check_skips_is_refused_naming_it(tmp_path, capsys, damage):
    from paper_repro.data.dataset import spot_check_rows

    out = tmp_path / "ds"
    B.build_dataset("procedural", ["chair"], R, 20, out, workers=1, progress=False)
    manifest = load_manifest(out, "chair")
    n = manifest["n_ok"]
    row = next(r for r in range(n) if r not in spot_check_rows(n) and manifest["splits"]["train"][0] <= r
               < manifest["splits"]["train"][1])
    array = np.load(out / "chair" / paths.SDF_NAME, mmap_mode="r+")
    if damage == "nan":
        array[row, 3, 4, 5] = np.nan
    else:
        array[row] = -array[row]
    array.flush()
    del array
    load_split(out, "chair", "train", verify="sample")  # the cheap check alone does not see it
    shape = next(e["id"] for e in manifest["shapes"] if e.get("row") == row)
    with pytest.raises(DatasetError, match=rf"row {row} \(shape {shape}\) does not match its recorded sha256"):
        load_split(out, "chair", "train")
    assert main(["train", "lfg", "--profile", "smoke", "--class", "chair", "--dataset-dir", str(out), "--out",
                 str(tmp_path / "run"), "--device", "cpu", "--no-progress", "--set", "train.steps=1"]) == 1  # bad data
    err = capsys.readouterr().err
    assert f"row {row}" in err and "Traceback" not in err


# ------------------------------------------------------------------------------ issue 23: tiny splits


def test_an_empty_or_tiny_split_is_said(tmp_path, capsys):
    folder = box_folder(tmp_path / "m", 3)
    assert data_meshes(folder, tmp_path / "ds") == 0
    err = capsys.readouterr().err
    splits = load_manifest(tmp_path / "ds", "boxes")["splits"]
    assert "warning: boxes: " in err and "split(s) of 3 shapes" in err
    assert all(f"{name} {hi - lo}" in err for name, (lo, hi) in splits.items())
