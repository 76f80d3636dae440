"""paths: every place anchored at the repository root, overridable by environment, and the only
spelling of the project's file names."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from paper_repro import paths


def test_folders_are_anchored_at_the_repository_root(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # the working folder never matters
    for var in (paths.DATA_ENV, paths.FIGURES_ENV, paths.BUILD_ENV, paths.RESULTS_ENV, paths.SHAPENET_ENV):
        monkeypatch.delenv(var, raising=False)
    assert (paths.REPO_ROOT / "pyproject.toml").is_file() and (paths.MESHES_DIR / "spot.obj").is_file()
    assert paths.data_dir() == paths.REPO_ROOT / "data"
    assert paths.figures_dir() == paths.FIGURES_DIR and paths.build_dir() == paths.BUILD_DIR
    assert paths.results_root("cpu") == paths.RESULTS_DIR
    assert paths.results_root("smoke") == paths.BUILD_DIR / "results"  # smoke runs stay scratch
    assert paths.shapenet_root() is None
    assert paths.dataset_dir("procedural", 32) == paths.REPO_ROOT / "data" / "procedural" / "r32"
    assert paths.run_dir("cpu", "chair", "lfg") == paths.BUILD_DIR / "runs" / "cpu" / "chair" / "lfg"
    assert paths.samples_dir("cpu", "car", "sdf") == paths.BUILD_DIR / "samples" / "cpu" / "car" / "sdf"
    assert paths.checkpoint_dir("cpu", "table", "hfg") == paths.CHECKPOINTS_DIR / "cpu" / "table" / "hfg"
    assert paths.results_path("cpu") == paths.RESULTS_DIR / "cpu" / paths.EVALUATION_JSON


def test_environment_overrides(monkeypatch, tmp_path):
    monkeypatch.setenv(paths.DATA_ENV, str(tmp_path / "d"))
    monkeypatch.setenv(paths.FIGURES_ENV, str(tmp_path / "f"))
    monkeypatch.setenv(paths.BUILD_ENV, str(tmp_path / "b"))
    monkeypatch.setenv(paths.RESULTS_ENV, str(tmp_path / "r"))
    monkeypatch.setenv(paths.SHAPENET_ENV, str(tmp_path / "sn"))
    assert paths.data_dir() == tmp_path / "d" and paths.figures_dir() == tmp_path / "f"
    assert paths.run_dir("smoke", "chair", "lfg") == tmp_path / "b" / "runs" / "smoke" / "chair" / "lfg"
    assert paths.results_root("smoke") == tmp_path / "r" and paths.shapenet_root() == tmp_path / "sn"
    monkeypatch.setenv(paths.DATA_ENV, "")  # empty means unset
    assert paths.data_dir() == paths.REPO_ROOT / "data"


def test_repo_relative_round_trip(tmp_path):
    inside = paths.CHECKPOINTS_DIR / "cpu" / "chair" / "lfg"
    assert paths.repo_relative(inside) == "checkpoints/cpu/chair/lfg"
    assert paths.from_repo_relative("checkpoints/cpu/chair/lfg") == inside
    assert paths.repo_relative(tmp_path) == str(tmp_path.resolve())  # outside: absolute
    assert paths.from_repo_relative(str(tmp_path)) == tmp_path


#: Literals that only paths.py may spell: file names (with a dot) and environment variables.
#: (Plain folder names such as "shapes" double as JSON keys, so they are not searched.)
OWNED = [v for k, v in vars(paths).items() if k.isupper() and isinstance(v, str) and ("." in v or v.startswith("PAPER_REPRO_"))]


@pytest.mark.parametrize("name", OWNED)
def test_paths_is_the_only_spelling(name):
    pattern = re.compile(r"""["']""" + re.escape(name) + r"""["']""")
    offenders = [str(p.relative_to(paths.REPO_ROOT)) for p in (paths.REPO_ROOT / "paper_repro").rglob("*.py")
                 if p.name != "paths.py" and pattern.search(p.read_text(encoding="utf-8"))]
    assert offenders == [], f"{name!r} is spelled outside paths.py in {offenders}"


def test_nothing_reads_outside_the_repository():
    # A clone stands alone: no module, test, notebook or benchmark reaches for a sibling folder.
    roots = ["paper_repro", "tests", "notebooks", "bench"]
    needle = re.compile(r"\.\./shared|parent\s*/\s*['\"]shared['\"]")
    offenders = [str(p) for r in roots for p in (paths.REPO_ROOT / r).rglob("*")
                 if p.suffix in (".py", ".ipynb") and p.name != Path(__file__).name and needle.search(p.read_text())]
    assert offenders == []
