"""A user's own meshes, end to end at the smoke profile: a folder -> a dataset of a class
named freely -> LFG and HFG trained -> shapes sampled."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from paper_repro import paths
from paper_repro.cli import main
from paper_repro.data import load_manifest

R = 16  # the smoke profile's resolution


def widget_folder(folder):
    """Eight varied closed meshes in three formats, the last an STL named ``.obj``."""
    folder.mkdir(parents=True)
    rng = np.random.default_rng(0)
    for i in range(8):
        mesh = trimesh.creation.box(rng.uniform(0.3, 1.0, 3)) if i % 2 else trimesh.creation.capsule(
            rng.uniform(0.3, 1.0), rng.uniform(0.1, 0.3))
        ext = ("stl", "ply", "obj")[i % 3]
        data = mesh.export(file_type=ext)
        name = "w7.obj" if i == 7 else f"w{i}.{ext}"
        if i == 7:
            data = mesh.export(file_type="stl")
        (folder / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    return folder


@pytest.mark.filterwarnings("ignore:quality monitor:UserWarning")  # smoke data: too few val shapes, as warned
def test_a_freely_named_class_trains_and_samples(tmp_path, capsys):
    data_root = tmp_path / "data"
    folder = widget_folder(tmp_path / "widgets")
    assert main(["data", "--source", "meshes", "--meshes", str(folder), "--class", "widgets", "--profile", "smoke",
                 "--workers", "1", "--no-progress", "--out", str(paths.dataset_dir("meshes", R, data_root))]) == 0
    assert load_manifest(paths.dataset_dir("meshes", R, data_root), "widgets")["n_ok"] == 8
    runs = tmp_path / "runs"
    for kind in ("lfg", "hfg"):
        assert main(["train", kind, "--profile", "smoke", "--class", "widgets", "--data-root", str(data_root),
                     "--out", str(runs / kind), "--no-progress"]) == 0
    out = tmp_path / "samples"
    assert main(["sample", "--class", "widgets", "--profile", "smoke", "--lfg", str(runs / "lfg"), "--hfg",
                 str(runs / "hfg"), "--n", "2", "--formats", "obj", "--save-fields", "--out", str(out), "--quiet"]) == 0
    manifest = json.loads((out / paths.SAMPLES_MANIFEST_NAME).read_text())
    assert "widgets" in json.dumps(manifest)  # the record names the class it sampled
    # 4 smoke steps learn nothing, so the samples may have no surface (then no OBJ is written,
    # and the manifest says so); their fields are written either way.
    fields = sorted(out.rglob("*.npy"))
    assert fields and all(np.load(f).shape[-3:] == (R, R, R) for f in fields if f.name != paths.LATENTS_NAME)


def test_a_class_without_a_dataset_says_how_to_build_it(tmp_path, capsys):
    assert main(["train", "lfg", "--profile", "smoke", "--class", "widgets", "--data-root", str(tmp_path),
                 "--out", str(tmp_path / "run"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "paper-repro data --source meshes" in err and "widgets" in err and len(err.strip().splitlines()) == 1
