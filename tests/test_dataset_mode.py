"""``data.sdf_mode`` / ``paper-repro data --sdf-mode``: a dataset of the distance to every face
(``faces``) is its own dataset (folder, key, manifest), holds exactly
``mesh_to_sdf(..., clip_hidden=False)`` of each normalized mesh, and the default ``boundary``
leaves every existing dataset's key, build record and folder as they were."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from paper_repro import config, geometry, paths
from paper_repro.cli import main
from paper_repro.config import ConfigError, load_profile
from paper_repro.data import build_dataset, ensure_dataset, load_manifest
from paper_repro.data.dataset import DatasetError
from paper_repro.data.plan import dataset_folder, plan_class

R = 16


def open_tray(path):
    """A box without its top and a free brim sheet at the rim: an open mesh whose brim has no
    inside on either side (ignored by ``boundary``, measured by ``faces``)."""
    box = trimesh.creation.box((1.0, 0.8, 0.6))
    walls = box.faces[box.face_normals[:, 2] < 0.5]
    brim = np.array([[0.5, -0.4, 0.3], [0.9, -0.4, 0.3], [0.9, 0.4, 0.3], [0.5, 0.4, 0.3]])
    mesh = trimesh.Trimesh(np.vstack([box.vertices, brim]),
                           np.vstack([walls, np.array([[0, 1, 2], [0, 2, 3]]) + len(box.vertices)]), process=False)
    assert not mesh.is_watertight
    path.write_text(mesh.export(file_type="obj"))


def box_soup(path):
    """Two overlapping closed boxes as one soup: the faces inside the overlap are hidden."""
    a, b = trimesh.creation.box((1.0, 0.5, 0.5)), trimesh.creation.box((0.5, 1.0, 0.5))
    b.apply_translation((0.2, 0.1, 0.05))
    soup = trimesh.Trimesh(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + len(a.vertices)]),
                           process=False)
    path.write_text(soup.export(file_type="obj"))


@pytest.fixture
def soups(tmp_path):
    folder = tmp_path / "soups"
    folder.mkdir()
    open_tray(folder / "tray.obj")
    box_soup(folder / "boxes.obj")
    return folder


def fields_by_path(out, category):
    """``{recorded path: (field, shape record)}`` of a merged class."""
    manifest = load_manifest(out, category)
    array = np.load(out / category / paths.SDF_NAME)
    return {s["path"]: (array[s["row"]], s) for s in manifest["shapes"] if s["row"] is not None}


def test_config_modes_are_the_geometry_modes():
    assert config.SDF_MODES == tuple(geometry.SDF_MODES) and config.DataConfig.sdf_mode == config.SDF_MODES[0]


def test_faces_mode_is_its_own_dataset_of_the_distance_to_every_face(tmp_path, soups, monkeypatch):
    data_root = tmp_path / "data"
    monkeypatch.setenv("PAPER_REPRO_DATA", str(data_root))
    base = ["data", "--profile", "cpu", "--source", "meshes", "--meshes", str(soups), "--class", "soups",
            "--resolution", str(R), "--workers", "1", "--no-progress"]  # cpu: exact, no band
    assert main(base) == 0
    assert main(base + ["--sdf-mode", "faces"]) == 0
    exact, faces = data_root / "meshes" / f"r{R}", data_root / "meshes" / f"r{R}-faces"
    assert exact == paths.dataset_dir("meshes", R, data_root)
    assert (exact / "soups" / paths.MANIFEST_NAME).is_file() and (faces / "soups" / paths.MANIFEST_NAME).is_file()

    m_exact, m_faces = load_manifest(exact, "soups"), load_manifest(faces, "soups")
    assert "sdf_mode" not in m_exact["build"] and m_faces["build"]["sdf_mode"] == "faces"
    assert m_exact["manifest_hash"] != m_faces["manifest_hash"]

    def records(out):
        return [json.loads(p.read_text()) for p in sorted((out / "soups" / "shapes").glob("*.json"))]

    assert all("sdf_mode" not in r["key"] for r in records(exact))
    assert [r["key"]["sdf_mode"] for r in records(faces)] == ["faces", "faces"]

    padding = load_profile("cpu").data.padding  # the profile a bare `paper-repro data` takes its defaults from
    got_exact, got_faces = fields_by_path(exact, "soups"), fields_by_path(faces, "soups")
    assert sorted(got_faces) == ["boxes.obj", "tray.obj"]
    for name, (field, record) in got_faces.items():
        vertices, tri = geometry.validate_mesh(*geometry.load_mesh(soups / name), name)
        unit, _ = geometry.normalize_mesh(vertices, padding=padding)
        want = geometry.mesh_to_sdf(unit, tri, R, clip_hidden=geometry.SDF_MODES["faces"])
        np.testing.assert_array_equal(field, want.astype(np.float32))
        np.testing.assert_array_equal(got_exact[name][0], geometry.mesh_to_sdf(unit, tri, R).astype(np.float32))
        # Same signs (the winding number), other magnitudes: the brim / the overlap's hidden walls.
        assert ((field > 0) == (got_exact[name][0] > 0)).all()
        assert np.abs(field - got_exact[name][0]).max() > 0.05, name

    # The same folder holding the other mode is refused, naming the mode.
    with pytest.raises(DatasetError, match=r"holds another dataset: sdf_mode None \(asked: faces\)"):
        build_dataset("meshes", ["soups"], R, None, exact, root=soups, workers=1, progress=False, sdf_mode="faces")

    # Through the profile: --set data.sdf_mode=faces, after the band in the folder's name.
    assert main(base + ["--set", "data.sdf_mode=faces", "--band", "0.125"]) == 0
    banded = data_root / "meshes" / f"r{R}-band0.125-faces"
    assert load_manifest(banded, "soups")["build"]["sdf_mode"] == "faces"
    # A class of your own is looked up in the profile's mode's folder.
    own = load_profile("smoke", data={"source": "meshes", "sdf_mode": "faces"})
    assert ensure_dataset(own, ["soups"], root=data_root, workers=1, progress=False) == faces


def test_the_default_mode_keeps_every_key_and_folder(tmp_path):
    def plan(**kw):
        return plan_class("procedural", "chair", R, 2, tmp_path, 0, 0.05, (0.8, 0.1, 0.1), None, **kw)

    default, explicit, faces = plan(), plan(sdf_mode="boundary"), plan(sdf_mode="faces")
    assert [t.key for t in explicit.tasks] == [t.key for t in default.tasks]
    assert explicit.build == default.build and explicit.identity == default.identity
    # The key and build record of before the setting existed: no name was added to them.
    assert set(default.tasks[0].key) == {"source", "category", "resolution", "padding", "sdf_version", "seed",
                                         "generator_version", "id", "path"}
    assert "sdf_mode" not in default.build
    assert [t.key for t in faces.tasks] == [dict(t.key, sdf_mode="faces") for t in default.tasks]
    assert faces.build == dict(default.build, sdf_mode="faces")
    assert dataset_folder("procedural", R, tmp_path, sdf_mode="boundary") == tmp_path / "procedural" / f"r{R}"
    assert (dataset_folder("procedural", R, tmp_path, 0.125, 4.0, "faces")
            == tmp_path / "procedural" / f"r{R}-band0.125-parts4-faces")


def test_ensure_dataset_builds_the_profiles_mode(tmp_path):
    profile = load_profile("smoke", data={"count": 1, "sdf_mode": "faces"})
    out = ensure_dataset(profile, ["chair"], root=tmp_path, workers=1, progress=False)
    assert out == tmp_path / "procedural" / f"r{R}-faces"
    assert load_manifest(out, "chair")["build"]["sdf_mode"] == "faces"
    # A class of your own not built yet: the command it names builds it in that mode.
    own = load_profile("smoke", data={"source": "meshes", "sdf_mode": "faces"})
    with pytest.raises(DatasetError, match=r"--class widgets --resolution 16 --sdf-mode faces`$"):
        ensure_dataset(own, ["widgets"], root=tmp_path, workers=1, progress=False)


def test_a_bad_mode_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"unknown data.sdf_mode 'exact' \(known: boundary, faces\)"):
        load_profile("smoke", data={"sdf_mode": "exact"})
    assert main(["data", "--set", "data.sdf_mode=exact", "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "data.sdf_mode" in err and len(err.splitlines()) == 1
    assert main(["data", "--sdf-mode", "exact", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--sdf-mode" in err and "'faces'" in err and len(err.splitlines()) == 1
    with pytest.raises(DatasetError, match="--sdf-mode must be one of boundary, faces, got 'exact'"):
        build_dataset("procedural", ["chair"], R, 1, tmp_path / "y", workers=1, progress=False, sdf_mode="exact")
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
