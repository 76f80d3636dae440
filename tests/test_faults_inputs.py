"""Bad input and hostile files for profiles, checkpoints and ``sample``/``sdf`` (issue 22):
profile names that are paths, YAML alias bombs, undecodable profiles, checkpoints whose
stored profile is huge, numbers out of range, LFG/HFG of different classes, stale outputs,
NaN inputs to the public functions. One line naming the argument or file, nothing written.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from paper_repro.cli import main
from paper_repro.config import MAX_YAML_NODES, ConfigError, load_profile, profile_to_dict
from paper_repro.models import build_models
from paper_repro.paths import WEIGHTS_NAME
from paper_repro.training import FORMAT_VERSION, WEIGHTS_FORMAT, CheckpointError, load_generator, save_checkpoint

SMOKE = load_profile("smoke")
BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n" for p, c in zip("abcdefgh", "bcdefghi"))


def error_line(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"paper-repro {command}: ") and "\n" not in err and "Traceback" not in err, err
    return err


def write_weights(path: Path, kind: str, category: str = "chair", profile: dict | None = None) -> Path:
    generator, _ = build_models(kind, SMOKE)
    return save_checkpoint(path / kind / WEIGHTS_NAME, {
        "format": WEIGHTS_FORMAT, "format_version": FORMAT_VERSION, "kind": kind, "step": 0,
        "generator": generator.state_dict(), "profile": profile or profile_to_dict(SMOKE), "category": category,
        "manifest_hash": "test", "git_rev": "test",
    })


# ------------------------------------------------------------------------------ rows 4-6: profiles


@pytest.mark.parametrize("name", ["../../../trav", "a/b", "..", "/etc/passwd", "x" * 300])
def test_profile_names_are_never_paths(name):
    with pytest.raises(ConfigError, match="bad profile name"):
        load_profile(name)


def test_sample_profile_with_a_path_is_refused_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["sample", "--profile", "../../../trav", "--quiet"]) == 2
    assert "bad profile name '../../../trav'" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_profile_name_inside_the_yaml_is_checked_too(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("name: ../../escape\n")
    with pytest.raises(ConfigError, match="bad profile name '../../escape'"):
        load_profile(path)


def test_a_yaml_bomb_is_refused_at_once(tmp_path, capsys):
    path = tmp_path / "bomb.yaml"
    path.write_text(BOMB)
    assert len(BOMB) < 500
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=f"expands to more than {MAX_YAML_NODES} values") as info:
        load_profile(path)
    assert time.perf_counter() - start < 30  # generous: the point is "not 90 s and 3 GB"
    assert len(str(info.value)) < 300
    # and as a --set value: an argument error, one line
    assert main(["train", "lfg", "--profile", "smoke", "--set", "train.steps=" + BOMB.replace("\n", ", ")
                 .join("{}"), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and len(err) < 600 and not (tmp_path / "run").exists()


def test_a_big_value_gives_a_short_message(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("train:\n  steps: [" + ", ".join(["123456789"] * 2000) + "]\n")
    with pytest.raises(ConfigError, match="train.steps: expected int") as info:
        load_profile(path)
    assert len(str(info.value)) < 450


@pytest.mark.parametrize("content", ["utf16", "binary", "nul"])
def test_undecodable_profiles_are_one_line(tmp_path, capsys, content):
    path = tmp_path / "p.yaml"
    data = {"utf16": "train:\n  steps: 3\n".encode("utf-16"), "binary": bytes(range(256)),
            "nul": b"train: {steps: 3}\x00\n"}[content]
    path.write_bytes(data)
    with pytest.raises(ConfigError, match=str(path)):
        load_profile(path)
    assert main(["data", "--profile", str(path), "--out", str(tmp_path / "ds")]) == 2
    err = error_line(capsys, "data")
    assert ("not UTF-8" in err or "not valid YAML" in err) and len(err) < 400
    assert not (tmp_path / "ds").exists()


def test_a_utf8_bom_is_fine(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_bytes("\ufeffname: smoke\n".encode("utf-8") + (Path(load_profile.__code__.co_filename).parent.parent
                                                              / "configs" / "smoke.yaml").read_bytes())
    assert load_profile(path).data.resolution == SMOKE.data.resolution


# ------------------------------------------------------------------------------ row 11: checkpoints


def test_a_checkpoint_whose_profile_asks_for_a_huge_model_is_refused_before_allocating(tmp_path):
    profile = profile_to_dict(SMOKE)
    profile["lfg"]["channels"] = [200000, 100000, 1000]
    profile["data"]["resolution"] = 32  # what three widths give: a consistent profile, only huge
    profile["voxel"]["channels"] = [16, 8, 4]
    write_weights(tmp_path, "lfg", profile=profile)
    # 200000 x 100000 x 5^3 float32 is 10 TB: building it for real fails with a RuntimeError
    # from the allocator, so getting our message proves nothing was allocated first.
    with pytest.raises(CheckpointError, match=r"describes a lfg generator of \d+\.\d GiB, more than"):
        load_generator(tmp_path / "lfg", "lfg")


def test_a_checkpoint_with_a_malformed_profile_is_one_line(tmp_path, capsys):
    write_weights(tmp_path, "voxel", profile={"train": "x" * 100000})
    assert main(["sample", "--model", "voxel", "--lfg", str(tmp_path / "voxel"), "--n", "1", "--quiet",
                 "--out", str(tmp_path / "out"), "--formats", "obj"]) == 1  # bad data
    err = error_line(capsys, "sample")
    assert "its profile does not load" in err and len(err) < 600 and not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ rows 12-14: sample


@pytest.fixture
def category_dir(tmp_path) -> Path:
    root = tmp_path / "ck" / "chair"
    for kind in ("lfg", "hfg", "voxel"):
        write_weights(root, kind)
    return root


def sample(category_dir, out, *extra):
    return main(["sample", "--checkpoint", str(category_dir), "--n", "2", "--out", str(out), "--formats", "obj",
                 "--quiet", "--device", "cpu", *extra])


@pytest.mark.parametrize("extra, message", [
    (("--seed", str(10**23)), "--seed must be at most 9223372036854775807"),
    (("--seed", "-1"), "--seed must be >= 0"),
    (("--n", str(10**8), "--batch-size", str(10**8)), "--n must be at most 100000"),
    (("--size", "60000"), "--size must be at most 8192"),
])
def test_out_of_range_sample_numbers_are_one_line(tmp_path, category_dir, capsys, extra, message):
    assert sample(category_dir, tmp_path / "out", *extra) == 2
    assert message in error_line(capsys, "sample")
    assert not (tmp_path / "out").exists()


def test_a_batch_that_does_not_fit_in_memory_is_refused(tmp_path, category_dir, capsys, monkeypatch):
    from paper_repro import parallel

    monkeypatch.setattr(parallel, "available_memory", lambda: 10**6)
    assert sample(category_dir, tmp_path / "out", "--batch-size", "64") == 2
    assert "use a smaller --batch-size" in error_line(capsys, "sample")
    assert not (tmp_path / "out").exists()


def test_lfg_and_hfg_of_different_classes_are_refused(tmp_path, category_dir, capsys):
    table = write_weights(tmp_path / "table", "hfg", category="table").parent
    assert main(["sample", "--class", "chair", "--lfg", str(category_dir / "lfg"), "--hfg", str(table), "--n", "1",
                 "--quiet", "--out", str(tmp_path / "out")]) == 2
    err = error_line(capsys, "sample")
    assert "trained on different classes" in err and "chair" in err and "table" in err
    assert main(["sample", "--class", "table", "--checkpoint", str(category_dir), "--n", "1", "--quiet",
                 "--out", str(tmp_path / "out")]) == 2
    assert "--category table, but the checkpoints were trained on 'chair'" in error_line(capsys, "sample")
    assert not (tmp_path / "out").exists()


def test_lfg_and_hfg_of_different_resolutions_are_refused(tmp_path, category_dir, capsys):
    profile = load_profile("cpu")
    generator, _ = build_models("hfg", profile)
    save_checkpoint(tmp_path / "hfg" / WEIGHTS_NAME, {
        "format": WEIGHTS_FORMAT, "format_version": FORMAT_VERSION, "kind": "hfg", "step": 0,
        "generator": generator.state_dict(), "profile": profile_to_dict(profile), "category": "chair",
        "manifest_hash": "t", "git_rev": "t"})
    assert main(["sample", "--lfg", str(category_dir / "lfg"), "--hfg", str(tmp_path / "hfg"), "--n", "1",
                 "--quiet", "--out", str(tmp_path / "out")]) == 2
    assert "disagree on data.resolution" in error_line(capsys, "sample")


def test_an_out_holding_another_run_needs_overwrite_which_clears_it(tmp_path, category_dir, capsys):
    out = tmp_path / "out"
    assert main(["sample", "--checkpoint", str(category_dir), "--n", "3", "--out", str(out), "--save-fields",
                 "--formats", "obj", "--quiet"]) == 0
    (out / "notes.txt").write_text("mine")
    before = sorted(p.name for p in out.iterdir())
    assert sample(category_dir, out, "--n", "1") == 2
    assert "holds the samples of another run" in error_line(capsys, "sample")
    assert sorted(p.name for p in out.iterdir()) == before  # nothing touched
    assert sample(category_dir, out, "--n", "1", "--overwrite") == 0
    left = sorted(p.name for p in out.iterdir())
    assert "002_final.npy" not in left and "001_final.npy" not in left and "notes.txt" in left
    assert json.loads((out / "samples.json").read_text())["n"] == 1


def test_the_default_folder_is_named_after_the_profile_of_the_checkpoints(tmp_path, category_dir, monkeypatch):
    from paper_repro import paths

    monkeypatch.setattr(paths, "build_dir", lambda: tmp_path / "build")
    assert main(["sample", "--checkpoint", str(category_dir), "--n", "1", "--formats", "obj", "--quiet"]) == 0
    assert (tmp_path / "build" / "samples" / "smoke" / "chair" / "sdf" / "samples.json").is_file()
    assert not (tmp_path / "build" / "samples" / "cpu").exists()
    # and a rerun replaces it (the default folder is the command's own)
    assert main(["sample", "--checkpoint", str(category_dir), "--n", "1", "--formats", "obj", "--quiet"]) == 0


# ------------------------------------------------------------------------------ row 15: NaN inputs


def test_nan_latents_are_refused():
    from paper_repro.sampling import Sampler, SamplingError

    lfg, _ = build_models("lfg", SMOKE)
    z = torch.zeros(2, SMOKE.lfg.z_dim)
    z[1, 3] = math.nan
    with pytest.raises(SamplingError, match="NaN or infinite values \\(first at row 1\\)"):
        Sampler(lfg, None, profile=SMOKE).run(z)


def test_nan_query_points_and_fields_are_refused():
    import trimesh

    from paper_repro.geometry import mesh_to_sdf
    from paper_repro.spectral import lowpass

    box = trimesh.creation.box((0.5, 0.5, 0.5))
    points = np.zeros((4, 3))
    points[2, 0] = np.inf
    with pytest.raises(ValueError, match="1 query points are NaN or infinite \\(first: point 2\\)"):
        mesh_to_sdf(box.vertices, box.faces, points=points)
    field = np.zeros((8, 8, 8), np.float32)
    field[1, 2, 3] = np.nan
    for f in (field, torch.from_numpy(field)):
        with pytest.raises(ValueError, match="NaN or infinite"):
            lowpass(f, 2)


# ------------------------------------------------------------------------------ row 16: sdf arguments


def _tiny_cube_obj(path: Path, scale: float) -> Path:
    import trimesh

    m = trimesh.creation.box((1, 1, 1))
    path.write_text("".join("v %r %r %r\n" % tuple(float(x) * scale for x in p) for p in m.vertices)
                    + "".join("f %d %d %d\n" % tuple(int(i) + 1 for i in t) for t in m.faces))
    return path


def test_a_cube_at_1e_minus_170_is_a_cube(tmp_path):
    tiny = _tiny_cube_obj(tmp_path / "tiny.obj", 1e-170)
    unit = _tiny_cube_obj(tmp_path / "unit.obj", 1.0)
    assert main(["sdf", str(tiny), str(unit), "-r", "8", "-o", str(tmp_path / "out"), "-q"]) == 0
    np.testing.assert_allclose(np.load(tmp_path / "out" / "tiny.npy"), np.load(tmp_path / "out" / "unit.npy"),
                               atol=1e-6)


@pytest.mark.parametrize("extra, message", [
    (("--band", "inf"), "--band must be a positive, finite distance"),
    (("--band", "nan"), "--band must be a positive, finite distance"),
    (("-r", "3000"), "--resolution must be in 1..512, got 3000"),
    (("-r", "0"), "--resolution must be in 1..512, got 0"),
])
def test_bad_sdf_numbers_are_one_line_exit_2(tmp_path, capsys, extra, message):
    mesh = _tiny_cube_obj(tmp_path / "c.obj", 1.0)
    assert main(["sdf", str(mesh), "-o", str(tmp_path / "out"), "-q", *extra]) == 2
    assert message in error_line(capsys, "sdf")
    assert not (tmp_path / "out").exists()


def test_sdf_out_that_is_a_file_is_one_line_exit_2(tmp_path, capsys):
    mesh = _tiny_cube_obj(tmp_path / "c.obj", 1.0)
    (tmp_path / "afile").write_text("x")
    assert main(["sdf", str(mesh), "-r", "8", "-o", str(tmp_path / "afile"), "-q"]) == 2
    assert "it is a file, not a folder" in error_line(capsys, "sdf")


def test_sdf_that_does_not_fit_in_memory_is_refused(tmp_path, capsys, monkeypatch):
    from paper_repro.data import plan

    monkeypatch.setattr(plan, "available_memory", lambda: 10**6)
    mesh = _tiny_cube_obj(tmp_path / "c.obj", 1.0)
    assert main(["sdf", str(mesh), "-r", "64", "-o", str(tmp_path / "out"), "-q"]) == 2
    assert "use fewer --workers or a lower --resolution" in error_line(capsys, "sdf")
