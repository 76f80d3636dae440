"""ShapeNet reader and dataset builder: end to end at 16^3, shards, resume, bad input, loaders."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from paper_repro import geometry
from paper_repro.cli import main
from paper_repro.config import DEFAULT_PROFILE, load_profile
from paper_repro.data import build as B
from paper_repro.data import procedural, shapenet
from paper_repro.provenance import git_revision
from paper_repro.data import build_dataset, ensure_dataset, load_manifest, load_split
from paper_repro.data.plan import SPLITS, assign_split, dataset_folder

R = 16


# ------------------------------------------------------------------------------ helpers


def write_obj(path: Path, vertices, faces=(), lines=()) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(f"v {x} {y} {z}\n" for x, y, z in vertices)
    text += "".join("f " + " ".join(str(i + 1) for i in f) + "\n" for f in faces)
    text += "".join("l " + " ".join(str(i + 1) for i in ln) + "\n" for ln in lines)
    path.write_text(text)
    return path


def box_obj(path: Path, size=(1.0, 0.6, 0.8)) -> Path:
    sx, sy, sz = (s / 2 for s in size)
    v = [(x, y, z) for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)]
    f = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
         (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    return write_obj(path, v, f)


def tree_bytes(out: Path, category: str) -> tuple[bytes, str]:
    """The merged array's bytes and the manifest hash: what must be identical across builds."""
    return (out / category / "sdf.npy").read_bytes(), load_manifest(out, category)["manifest_hash"]


def build(out, categories=("chair", "table"), count=3, **kw):
    kw.setdefault("workers", 1)
    kw.setdefault("progress", False)
    return build_dataset("procedural", list(categories), R, count, out, **kw)


BAD_OBJS = {
    # model id -> (writer, what goes wrong)
    "b_unreadable": (lambda p: p.parent.mkdir(parents=True, exist_ok=True) or p.write_bytes(b"\x00\xff\xfe garbage \x89PNG\r\n"), "unreadable"),
    "c_empty": (lambda p: write_obj(p, []), "empty"),
    "d_nan": (lambda p: write_obj(p, [(0, 0, 0), (1, 0, 0), (0, float("nan"), 0), (0, 0, 1)], [(0, 1, 2), (0, 2, 3), (0, 3, 1), (1, 3, 2)]), "nan"),
    "e_degenerate": (lambda p: write_obj(p, [(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2), (0, 0, 1)]), "degenerate"),
    "f_lines_only": (lambda p: write_obj(p, [(0, 0, 0), (1, 0, 0), (0, 1, 0)], lines=[(0, 1), (1, 2)]), "not triangles"),
}


@pytest.fixture
def shapenet_tree(tmp_path):
    """A v1 chair tree and a v2 car tree with good and bad models."""
    root = tmp_path / "ShapeNetCore"
    chair = root / shapenet.SYNSETS["chair"]
    box_obj(chair / "a_good" / "model.obj")
    box_obj(chair / "z_good" / "model.obj", size=(0.5, 1.0, 0.5))
    for mid, (writer, _) in BAD_OBJS.items():
        writer(chair / mid / "model.obj")
    (chair / "no_mesh_here").mkdir()
    car = root / shapenet.SYNSETS["car"]
    box_obj(car / "m2" / "models" / "model_normalized.obj", size=(0.8, 0.5, 2.0))
    box_obj(car / "m1" / "models" / "model_normalized.obj", size=(0.9, 0.4, 2.0))
    box_obj(car / "m1" / "model.obj")  # both layouts: v2 wins
    return root


# ------------------------------------------------------------------------------ ShapeNet reader


def test_list_models_reads_v1_and_v2_sorted(shapenet_tree):
    chairs = shapenet.list_models(shapenet_tree, "chair")
    assert [m for m, _ in chairs] == ["a_good"] + sorted(BAD_OBJS) + ["z_good"]
    assert all(p.name == "model.obj" and p.is_file() for _, p in chairs)
    cars = shapenet.list_models(shapenet_tree, "car")
    assert [m for m, _ in cars] == ["m1", "m2"]
    assert all(p.parts[-2:] == ("models", "model_normalized.obj") for _, p in cars)


def test_missing_root_or_synset_is_a_clear_error(tmp_path, shapenet_tree):
    with pytest.raises(shapenet.ShapeNetError, match="does not exist"):
        shapenet.list_models(tmp_path / "nowhere", "chair")
    with pytest.raises(shapenet.ShapeNetError, match="04379243.*table"):
        shapenet.list_models(shapenet_tree, "table")
    with pytest.raises(shapenet.ShapeNetError, match="sofa"):
        shapenet.list_models(shapenet_tree, "sofa")
    assert main(["data", "--source", "shapenet", "--classes", "table", "--shapenet-root", str(shapenet_tree),
                 "--out", str(tmp_path / "o"), "--resolution", str(R), "--no-progress"]) == 2


# ------------------------------------------------------------------------------ end to end


def test_procedural_build_end_to_end(tmp_path):
    out = tmp_path / "ds"
    report = build(out, categories=("chair", "table", "car"), count=3)
    assert report.complete and report.ok == 9 and report.built == 9 and report.skipped == 0
    for category in ("chair", "table", "car"):
        manifest = load_manifest(out, category)
        arr = np.load(out / category / "sdf.npy", mmap_mode="r")
        assert arr.shape == (3, R, R, R) and arr.dtype == np.float32
        assert manifest["array"]["shape"] == [3, R, R, R] and manifest["n_ok"] == 3
        assert manifest["build"]["resolution"] == R and manifest["build"]["seed"] == 0
        assert manifest["build"]["padding"] == 0.05
        assert manifest["provenance"]["git_revision"] == git_revision()
        assert re.fullmatch(r"[0-9a-f]{40}(\+dirty)?|unknown", manifest["provenance"]["git_revision"])
        for entry in manifest["shapes"]:
            assert entry["status"] == "ok" and entry["source"] == "procedural" and entry["seed"] == 0
            assert entry["split"] == assign_split(category, entry["id"], 0)
            assert entry["normalization"] and entry["variant"]
            assert (arr[entry["row"]] < 0).any() and entry["inside_cells"] == int((arr[entry["row"]] > 0).sum())
        # A stored row is exactly the geometry pipeline's field of that shape.
        entry = manifest["shapes"][1]
        shape = procedural.make_shape(category, entry["index"], 0, resolution=R)  # made for this grid
        v, norm = geometry.normalize_mesh(shape.vertices, padding=0.05)
        np.testing.assert_array_equal(arr[entry["row"]], geometry.mesh_to_sdf(v, shape.faces, R))
        assert entry["normalization"] == norm.to_dict()
        # Splits are contiguous row ranges; load_split maps them without copying.
        total = 0
        for split in SPLITS:
            lo, hi = manifest["splits"][split]
            part = load_split(out, category, split)
            assert part.shape == (hi - lo, R, R, R) and part.dtype == np.float32
            assert isinstance(part, np.memmap) or hi == lo
            assert sorted(e["row"] for e in manifest["shapes"] if e["split"] == split) == list(range(lo, hi))
            total += hi - lo
        assert total == 3 and load_split(out, category, "all").shape[0] == 3
    with pytest.raises(ValueError, match="split"):
        load_split(out, "chair", "dev")
    with pytest.raises(FileNotFoundError, match="table"):
        load_split(tmp_path / "not_built", "table", "train")


def test_process_pool_gives_the_same_bytes(tmp_path):
    build(tmp_path / "one", categories=["chair"], count=3, workers=1)
    report = build(tmp_path / "pool", categories=["chair"], count=3, workers=2)
    assert report.complete and report.built == 3
    assert tree_bytes(tmp_path / "one", "chair") == tree_bytes(tmp_path / "pool", "chair")


def test_the_command_builds_in_one_worker_the_same_bytes_as_the_library_in_process(tmp_path, pool_sizes):
    # build_dataset(workers=1) from Python spawns nothing; `paper-repro data --workers 1` runs the
    # shapes in a pool of one worker (so that Ctrl-C stops inside a long shape): same bytes.
    # (the command at the cpu profile, whose data settings are the library's defaults)
    build(tmp_path / "lib", categories=["chair"], count=3, workers=1)
    assert pool_sizes == []
    assert main(["data", "--profile", "cpu", "--classes", "chair", "--resolution", str(R), "--count", "3",
                 "--workers", "1", "--no-progress", "--out", str(tmp_path / "cli")]) == 0
    assert pool_sizes == [1]  # one pool for the command, not one per shape
    shapes = {p.name: p.read_bytes() for p in sorted((tmp_path / "lib" / "chair" / "shapes").iterdir())}
    assert len(shapes) == 6  # three fields and their records
    assert {p.name: p.read_bytes() for p in sorted((tmp_path / "cli" / "chair" / "shapes").iterdir())} == shapes
    assert tree_bytes(tmp_path / "cli", "chair") == tree_bytes(tmp_path / "lib", "chair")
    # everything already built: the command starts no worker
    assert main(["data", "--profile", "cpu", "--classes", "chair", "--resolution", str(R), "--count", "3",
                 "--workers", "1", "--no-progress", "--out", str(tmp_path / "cli")]) == 0
    assert pool_sizes == [1]


def test_shards_merge_into_the_unsharded_build_bit_for_bit(tmp_path):
    build(tmp_path / "full", count=3)
    out = tmp_path / "sharded"
    first = build(out, count=3, shard=(0, 2))
    assert not first.complete and first.classes["chair"].in_shard == 2 and first.classes["chair"].pending == 1
    assert not (out / "chair" / "sdf.npy").exists() and not (out / "chair" / "manifest.json").exists()
    second = build(out, count=3, shard="1/2")
    assert second.complete and second.classes["table"].built == 1 and second.classes["table"].reused == 0
    for category in ("chair", "table"):
        assert tree_bytes(out, category) == tree_bytes(tmp_path / "full", category)
    with pytest.raises(ValueError, match="shard"):
        build(out, shard=(2, 2))


def test_resume_after_losing_outputs_gives_the_same_bytes(tmp_path):
    ref, out = tmp_path / "ref", tmp_path / "out"
    build(ref, count=3)
    build(out, count=3)
    shapes = out / "chair" / "shapes"
    (out / "chair" / "sdf.npy").unlink()
    (out / "chair" / "manifest.json").unlink()
    (shapes / "00001.npy").unlink()  # record without its field: rebuilt
    (shapes / "00002.json").unlink()  # field without its record: rebuilt
    (shapes / ".00000.npy.x1y2.tmp").write_bytes(b"half a file")  # debris of a killed write
    report = build(out, count=3)
    assert report.classes["chair"].built == 2 and report.classes["chair"].reused == 1
    assert report.classes["table"].built == 0 and report.classes["table"].reused == 3
    assert report.classes["table"].merged
    for category in ("chair", "table"):
        assert tree_bytes(out, category) == tree_bytes(ref, category)
    again = build(out, count=3)  # complete: nothing rebuilt, nothing rewritten
    assert again.built == 0 and again.complete


def test_interrupted_build_leaves_no_partial_file_and_resumes(tmp_path, monkeypatch):
    ref, out = tmp_path / "ref", tmp_path / "out"
    build(ref, categories=["table"], count=4)
    real = B.atomic_write_json
    calls = {"n": 0}

    def dying(path, obj):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt  # the job is killed while shape 2 is being recorded
        return real(path, obj)

    monkeypatch.setattr(B, "atomic_write_json", dying)
    with pytest.raises(KeyboardInterrupt):
        build(out, categories=["table"], count=4)
    monkeypatch.setattr(B, "atomic_write_json", real)
    shapes = out / "table" / "shapes"
    assert sorted(p.name for p in shapes.iterdir()) == ["00000.json", "00000.npy", "00001.json", "00001.npy", "00002.npy"]
    assert not (out / "table" / "sdf.npy").exists()
    report = build(out, categories=["table"], count=4)
    assert report.classes["table"].reused == 2 and report.classes["table"].built == 2
    assert tree_bytes(out, "table") == tree_bytes(ref, "table")


def test_killed_command_resumes_to_the_same_bytes(tmp_path):
    ref, out = tmp_path / "ref", tmp_path / "out"
    args = ["data", "--profile", "cpu", "--source", "procedural", "--classes", "chair", "--resolution", "32",
            "--count", "6", "--workers", "1", "--no-progress"]  # cpu: the library's data defaults
    proc = subprocess.Popen([sys.executable, "-m", "paper_repro"] + args + ["--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    shapes = out / "chair" / "shapes"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and not list(shapes.glob("*.json")):
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)  # no clean-up of any kind runs
    proc.wait()
    done_at_kill = len(list(shapes.glob("*.json")))
    assert 1 <= done_at_kill < 6 and not (out / "chair" / "manifest.json").exists()
    report = build_dataset("procedural", ["chair"], 32, 6, out, workers=1, progress=False)
    assert report.classes["chair"].reused >= done_at_kill and report.complete
    assert main(args + ["--out", str(ref)]) == 0
    assert tree_bytes(out, "chair") == tree_bytes(ref, "chair")


# ------------------------------------------------------------------------------ bad input


def test_every_bad_input_is_reported_and_skipped(tmp_path, shapenet_tree, capsys):
    out = tmp_path / "sn"
    rc = main(["data", "--source", "shapenet", "--classes", "chair,car", "--resolution", str(R), "--out", str(out),
               "--shapenet-root", str(shapenet_tree), "--workers", "1", "--no-progress"])
    assert rc == 0
    err = capsys.readouterr().err
    manifest = load_manifest(out, "chair")
    by_id = {e["id"]: e for e in manifest["shapes"]}
    assert manifest["n_ok"] == 2 and manifest["n_skipped"] == len(BAD_OBJS)
    for mid in BAD_OBJS:
        entry = by_id[mid]
        assert entry["status"] == "skipped" and entry["row"] is None and entry["normalization"] is None
        assert entry["path"] == f"{shapenet.SYNSETS['chair']}/{mid}/model.obj"
        assert mid in entry["reason"]  # names the file
        assert mid in err  # and said so on the console
    assert by_id["a_good"]["status"] == "ok" and by_id["z_good"]["status"] == "ok"
    arr = load_split(out, "chair", "all")
    assert arr.shape == (2, R, R, R) and np.isfinite(arr).all()
    assert all((a > 0).any() for a in arr)  # no zero-filled or empty rows
    assert load_manifest(out, "car")["n_ok"] == 2
    assert "shapenet_root" in manifest["provenance"] and "root" not in json.dumps(manifest["shapes"])


def test_exit_status_is_nonzero_only_when_nothing_was_built(tmp_path):
    root = tmp_path / "bad_only"
    for mid, (writer, _) in BAD_OBJS.items():
        writer(root / shapenet.SYNSETS["table"] / mid / "model.obj")
    base = ["data", "--resolution", str(R), "--workers", "1", "--no-progress"]
    assert main(base + ["--source", "shapenet", "--classes", "table", "--shapenet-root", str(root), "--out", str(tmp_path / "a")]) == 1
    manifest = load_manifest(tmp_path / "a", "table")  # still recorded, with every reason
    assert manifest["n_ok"] == 0 and load_split(tmp_path / "a", "table", "all").shape == (0, R, R, R)
    box_obj(root / shapenet.SYNSETS["table"] / "ok" / "model.obj")
    assert main(base + ["--source", "shapenet", "--classes", "table", "--shapenet-root", str(root), "--out", str(tmp_path / "b")]) == 0
    # A shard with no shapes of its own has nothing to fail at.
    assert main(base + ["--classes", "chair", "--count", "1", "--shard", "1/2", "--out", str(tmp_path / "c")]) == 0
    assert main(base + ["--classes", "sofa", "--out", str(tmp_path / "d")]) == 2


# ------------------------------------------------------------------------------ splits, params, cache


def test_split_is_deterministic_balanced_and_stable_as_count_grows(tmp_path):
    ids = [f"{i:05d}" for i in range(3000)]
    splits = [assign_split("chair", i, 0) for i in ids]
    assert splits == [assign_split("chair", i, 0) for i in ids]
    frac = {s: splits.count(s) / len(ids) for s in SPLITS}
    assert abs(frac["train"] - 0.8) < 0.03 and abs(frac["val"] - 0.1) < 0.02 and abs(frac["test"] - 0.1) < 0.02
    assert splits != [assign_split("chair", i, 1) for i in ids]
    out = tmp_path / "grow"
    build(out, categories=["chair"], count=3)
    small = {e["id"]: e["split"] for e in load_manifest(out, "chair")["shapes"]}
    report = build(out, categories=["chair"], count=5)
    assert report.classes["chair"].built == 2 and report.classes["chair"].reused == 3
    large = {e["id"]: e["split"] for e in load_manifest(out, "chair")["shapes"]}
    assert all(large[k] == v for k, v in small.items()) and len(large) == 5


def test_changed_parameters_rebuild_instead_of_reusing(tmp_path):
    out = tmp_path / "p"
    build(out, categories=["chair"], count=2)
    h1 = load_manifest(out, "chair")["manifest_hash"]
    with pytest.raises(ValueError, match="padding 0.05 \\(asked: 0.1\\).*--overwrite"):
        build(out, categories=["chair"], count=2, padding=0.1)  # another dataset: never silently replaced
    report = build(out, categories=["chair"], count=2, padding=0.1, overwrite=True)
    assert report.classes["chair"].built == 2
    assert load_manifest(out, "chair")["manifest_hash"] != h1
    assert load_manifest(out, "chair")["build"]["padding"] == 0.1


def test_tampered_manifest_is_detected(tmp_path):
    out = tmp_path / "t"
    build(out, categories=["chair"], count=2)
    path = out / "chair" / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["splits"]["train"] = [0, 0]
    path.write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="manifest_hash"):
        load_split(out, "chair", "train")


def test_ensure_dataset_builds_once_then_is_a_no_op(tmp_path):
    profile = load_profile("smoke", data={"count": 2})
    path = ensure_dataset(profile, ["table"], root=tmp_path, workers=1, progress=False)
    assert path == tmp_path / "procedural" / f"r{profile.data.resolution}"
    manifest = path / "table" / "manifest.json"
    stamp = manifest.stat().st_mtime_ns
    assert ensure_dataset(profile, ["table"], root=tmp_path, workers=1, progress=False) == path
    assert manifest.stat().st_mtime_ns == stamp
    assert load_split(path, "table", "all").shape == (2,) + (profile.data.resolution,) * 3


def test_one_dataset_serves_every_scaling(tmp_path):
    """Stored fields are raw distances: profiles that differ only in ``data.truncation`` use the
    same dataset folder, found complete, with nothing rebuilt or rewritten."""
    narrow = load_profile("smoke", data={"truncation": 0.125})
    wide = load_profile("smoke", data={"truncation": 0.5})
    folder = ensure_dataset(narrow, ["chair"], root=tmp_path, progress=False)
    manifest = folder / "chair" / "manifest.json"
    before = (manifest.read_bytes(), manifest.stat().st_mtime_ns)
    assert ensure_dataset(wide, ["chair"], root=tmp_path, progress=False) == folder
    assert (manifest.read_bytes(), manifest.stat().st_mtime_ns) == before
    assert load_manifest(folder, "chair")["scaling"]["applied"] is False


def test_a_built_dataset_is_found_while_another_run_holds_its_lock(tmp_path):
    """Training runs started together all call ensure_dataset: on a complete dataset none of
    them needs the writer's lock, so none refuses because another holds it."""
    from paper_repro import paths
    from paper_repro.locks import FolderLockedError, folder_lock

    smoke = load_profile("smoke")
    folder = ensure_dataset(smoke, ["chair"], root=tmp_path, progress=False)
    with folder_lock(folder / "chair", what="dataset class folder", name=paths.LOCK_NAME):
        assert ensure_dataset(smoke, ["chair"], root=tmp_path, progress=False) == folder
        with pytest.raises(FolderLockedError):  # an incomplete one still needs the lock to build
            ensure_dataset(load_profile("smoke", data={"count": 13}), ["chair"], root=tmp_path, progress=False)


def test_banded_build_is_the_exact_field_within_the_band_and_its_own_dataset(tmp_path):
    """``band=b``: every stored value with ``|sdf| < b`` equals the exact build's bit for bit,
    every other is exactly ``+-b`` with the exact sign; the band is part of the key (the exact
    dataset's key and hash are as without bands), and a folder of one refuses the other."""
    exact_dir, band_dir = tmp_path / "exact", tmp_path / "band"
    band = 2.5 / R
    build(exact_dir, categories=["chair"], count=3)
    build(band_dir, categories=["chair"], count=3, band=band)
    exact = np.load(exact_dir / "chair" / "sdf.npy")
    banded = np.load(band_dir / "chair" / "sdf.npy")
    inside = np.abs(exact) < band
    assert 0.05 < inside.mean() < 0.95  # the band cuts through every shape's field
    np.testing.assert_array_equal(banded[inside], exact[inside])
    np.testing.assert_array_equal(banded[~inside], np.where(exact[~inside] > 0, band, -band).astype(np.float32))
    m_exact, m_band = load_manifest(exact_dir, "chair"), load_manifest(band_dir, "chair")
    key = lambda out: json.loads(next((out / "chair" / "shapes").glob("*.json")).read_text())["key"]  # noqa: E731
    assert "sdf_band" not in m_exact["build"] and "sdf_band" not in key(exact_dir)
    assert m_band["build"]["sdf_band"] == band and key(band_dir)["sdf_band"] == band
    assert m_band["manifest_hash"] != m_exact["manifest_hash"]
    with pytest.raises(ValueError, match="sdf_band None \\(asked: 0.15625\\)"):
        build(exact_dir, categories=["chair"], count=3, band=band)
    with pytest.raises(ValueError, match="band must be a positive"):
        build(tmp_path / "bad", categories=["chair"], count=3, band=0.0)
    # A scaling wider than the band would see clamped fields: refused, naming both.
    assert load_split(band_dir, "chair", "all", truncation=band).shape[0] == 3
    with pytest.raises(ValueError, match="exact only within 0.15625.*truncation 0.25"):
        load_split(band_dir, "chair", "train", truncation=0.25)


def test_a_profile_band_picks_its_own_folder_and_must_cover_the_truncation(tmp_path):
    profile = load_profile("smoke", data={"count": 2, "sdf_band": 0.25, "truncation": 0.125})
    path = ensure_dataset(profile, ["table"], root=tmp_path, workers=1, progress=False)
    assert path == tmp_path / "procedural" / f"r{profile.data.resolution}-band0.25"
    assert np.abs(load_split(path, "table", "all")).max() == np.float32(0.25)
    with pytest.raises(ValueError, match="sdf_band must be >= data.truncation"):
        load_profile("smoke", data={"sdf_band": 0.1, "truncation": 0.125})
    assert load_profile("paper").data.sdf_band >= load_profile("paper").data.truncation


def test_data_command_band_flags(tmp_path, monkeypatch):
    """``--band B`` builds a banded dataset into ``r<R>-band<B>``; ``--exact`` overrides a
    profile's band; a bad band is a user error (exit 2), not a traceback."""
    monkeypatch.setenv("PAPER_REPRO_DATA", str(tmp_path / "data"))
    base = ["data", "--classes", "chair", "--count", "1", "--resolution", str(R), "--workers", "1", "--no-progress"]
    assert main(base + ["--profile", "cpu", "--band", "0.125"]) == 0  # cpu: no band, the default part floor
    banded = tmp_path / "data" / "procedural" / f"r{R}-band0.125"
    assert load_manifest(banded, "chair")["build"]["sdf_band"] == 0.125
    assert np.abs(load_split(banded, "chair", "all")).max() == np.float32(0.125)
    assert main(base + ["--profile", "paper", "--exact"]) == 0  # paper's band 0.125, overridden
    assert "sdf_band" not in load_manifest(tmp_path / "data" / "procedural" / f"r{R}", "chair")["build"]
    assert main(base + ["--band", "-1", "--out", str(tmp_path / "bad")]) == 2
    # the default profile's band names the folder when neither flag is given
    assert main(base) == 0
    default = load_profile(DEFAULT_PROFILE).data
    assert load_manifest(dataset_folder("procedural", R, tmp_path / "data", default.sdf_band, default.min_part_voxels),
                         "chair")["build"]["sdf_band"] == default.sdf_band


def test_a_thicker_part_floor_is_its_own_dataset_with_thicker_parts(tmp_path):
    """``min_part_voxels``: another floor is another key, manifest and folder; the default
    floor keeps the key it had before the floor was a setting; thin parts grow, nothing else."""
    base = load_profile("smoke", data={"count": 3})
    thick = load_profile("smoke", data={"count": 3, "min_part_voxels": 4.0})
    d2 = ensure_dataset(base, ["chair"], root=tmp_path, workers=1, progress=False)
    d4 = ensure_dataset(thick, ["chair"], root=tmp_path, workers=1, progress=False)
    assert d2 == tmp_path / "procedural" / f"r{R}" and d4 == tmp_path / "procedural" / f"r{R}-parts4"
    key = lambda out: json.loads((out / "chair" / "shapes" / "00000.json").read_text())["key"]  # noqa: E731
    assert "min_part_voxels" not in key(d2) and key(d4)["min_part_voxels"] == 4.0
    m2, m4 = load_manifest(d2, "chair"), load_manifest(d4, "chair")
    assert "min_part_voxels" not in m2["build"] and m4["build"]["min_part_voxels"] == 4.0
    assert m2["manifest_hash"] != m4["manifest_hash"]
    # Thicker parts hold more inside volume: every chair's field is positive at more cells.
    f2, f4 = load_split(d2, "chair", "all"), load_split(d4, "chair", "all")
    assert ((f4 > 0).sum(axis=(1, 2, 3)) > (f2 > 0).sum(axis=(1, 2, 3))).all()
    with pytest.raises(ValueError, match="holds another dataset: min_part_voxels 4.0 \\(asked: None\\)"):
        build(d4, categories=["chair"], count=3)
    with pytest.raises(ValueError, match="part-voxels must be in"):
        build(tmp_path / "bad", categories=["chair"], count=3, part_voxels=0.0)


def test_an_interrupted_build_removes_the_temp_files_its_stopped_workers_left(tmp_path, monkeypatch):
    # A worker stopped mid-write (Ctrl-C, then SIGKILL after the grace) leaves its temp file;
    # the build removes it before it lets the interrupt through, still holding the lock.
    out = tmp_path / "ds"
    left = out / "chair" / "shapes" / ".00000.npy.abc123.tmp"

    def interrupted(*args, **kwargs):
        left.parent.mkdir(parents=True, exist_ok=True)
        left.write_bytes(b"half a field")
        raise KeyboardInterrupt

    monkeypatch.setattr(B, "_build_locked", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build(out, categories=["chair"], count=2)
    assert left.parent.is_dir() and not left.exists()
