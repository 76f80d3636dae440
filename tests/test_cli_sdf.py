"""Tests of ``paper-repro sdf`` (paper_repro.cli.sdf over paper_repro.geometry.sdf_files): the
written fields equal ``mesh_to_sdf`` of the normalized meshes, the records describe them, a
broken mesh among good ones is reported and skipped, and ``--no-normalize`` keeps mesh units.
"""

from __future__ import annotations

import json
import shutil

import numpy as np

from paper_repro import geometry as geo
from paper_repro.cli import main
from paper_repro.paths import MESHES_DIR

R = 12  # small: these tests share two CPU cores
MESHES = ("spot.obj", "counter.stl")


def reference(name: str, resolution: int = R) -> tuple[np.ndarray, geo.Normalization]:
    v, f = geo.load_mesh(MESHES_DIR / name)
    unit, norm = geo.normalize_mesh(v)
    return geo.mesh_to_sdf(unit, f, resolution), norm


def test_sdf_command_writes_the_normalized_fields(tmp_path):
    out = tmp_path / "out"
    paths = [str(MESHES_DIR / m) for m in MESHES]
    assert main(["sdf", *paths, "--resolution", str(R), "--out", str(out), "--quiet"]) == 0
    for name in MESHES:
        stem = name.rsplit(".", 1)[0]
        field = np.load(out / f"{stem}.npy")
        ref, norm = reference(name)
        assert field.dtype == np.float32 and field.shape == (R, R, R)
        np.testing.assert_array_equal(field, ref)
        info = json.loads((out / f"{stem}.json").read_text())
        assert info["resolution"] == R and info["normalized"] and info["sign"] == "auto" and info["band"] is None
        assert info["extent"] == {"lo": [-0.5] * 3, "hi": [0.5] * 3}
        assert np.isclose(info["normalization"]["scale"], norm.scale)
        # x_unit = scale * x_mesh + translation maps the mesh's bounding-box centre to 0
        centre = np.array(info["normalization"]["centre"])
        assert np.allclose(info["normalization"]["scale"] * centre + info["normalization"]["translation"], 0)
        assert info["faces"] == len(geo.load_mesh(MESHES_DIR / name)[1]) and info["seconds"] > 0
    assert not list(out.glob(".*"))  # no temporary files left


def test_sdf_j1_runs_in_one_worker_and_writes_the_bytes_of_the_in_process_library(tmp_path, pool_sizes):
    mesh = str(MESHES_DIR / "spot.obj")
    geo.write_sdf_files([mesh], tmp_path / "lib", R, progress=False)  # from Python: in this process
    assert pool_sizes == []
    assert main(["sdf", mesh, "-r", str(R), "-j", "1", "-o", str(tmp_path / "cli"), "--quiet"]) == 0
    assert pool_sizes == [1]
    assert (tmp_path / "cli" / "spot.npy").read_bytes() == (tmp_path / "lib" / "spot.npy").read_bytes()


def test_broken_mesh_is_reported_and_the_others_written(tmp_path, capsys):
    bad = tmp_path / "broken.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    unknown = tmp_path / "cow.mesh"  # no mesh extension: read by content (OBJ)
    shutil.copy(MESHES_DIR / "spot.obj", unknown)
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\x00\x01\x02 nothing a mesh reader knows" * 10)
    out = tmp_path / "out"
    status = main(["sdf", str(MESHES_DIR / "spot.obj"), str(bad), str(unknown), str(junk), "-r", str(R),
                   "-o", str(out), "--workers", "2", "--quiet"])
    assert status != 0
    err = capsys.readouterr().err
    assert str(bad) in err and str(junk) in err and "unknown mesh format" in err
    assert sorted(p.name for p in out.iterdir()) == ["cow.json", "cow.npy", "spot.json", "spot.npy"]
    np.testing.assert_array_equal(np.load(out / "cow.npy"), reference("spot.obj")[0])


def test_no_normalize_keeps_mesh_units(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sdf", str(MESHES_DIR / "counter.stl"), "-r", str(R), "-o", str(out), "--no-normalize"]) == 0
    ref, norm = reference("counter.stl")
    field = np.load(out / "counter.npy")
    assert np.allclose(field, ref / norm.scale, rtol=1e-6, atol=0)  # mesh units: ~340x the unit-cube values
    info = json.loads((out / "counter.json").read_text())
    lo, hi = np.array(info["extent"]["lo"]), np.array(info["extent"]["hi"])
    assert not info["normalized"] and np.allclose(hi - lo, 1 / norm.scale)
    assert np.allclose(norm.apply(lo), -0.5) and np.allclose(norm.apply(hi), 0.5)
    assert "mesh units, extent" in capsys.readouterr().out
