"""Every path the project uses, anchored at the repository root (never the working folder).

Environment overrides let a user keep large data elsewhere:

- ``PAPER_REPRO_DATA``: where built SDF datasets live (default ``<repo>/data``).
- ``PAPER_REPRO_SHAPENET``: a local ShapeNetCore v1 or v2 tree (no default).
- ``PAPER_REPRO_FIGURES``: where figures are saved (default ``<repo>/figures``); the test
  suite points it at a scratch folder so smoke runs never overwrite the reference figures.
- ``PAPER_REPRO_BUILD``: scratch output outside git (default ``<repo>/build``): executed
  notebooks, samples, and runs trained on demand (``<build>/runs/<profile>/<class>/<kind>``).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "REPO_ROOT",
    "CONFIGS_DIR",
    "FIGURES_DIR",
    "RESULTS_DIR",
    "NOTEBOOKS_DIR",
    "CHECKPOINTS_DIR",
    "BUILD_DIR",
    "MESHES_DIR",
    "data_dir",
    "figures_dir",
    "build_dir",
    "run_dir",
    "dataset_dir",
    "shapenet_root",
    "checkpoint_dir",
    "repo_relative",
    "from_repo_relative",
    "git_revision",
]

REPO_ROOT = Path(__file__).resolve().parent.parent
CONFIGS_DIR = REPO_ROOT / "configs"
FIGURES_DIR = REPO_ROOT / "figures"
RESULTS_DIR = REPO_ROOT / "results"  # committed evaluation tables (paper_repro.evaluate)
NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
CHECKPOINTS_DIR = REPO_ROOT / "checkpoints"  # shipped, committed CPU checkpoints
BUILD_DIR = REPO_ROOT / "build"  # executed notebooks, scratch output; not in git
#: Five real, freely licensed meshes (soup, holes, several shells; licences in its README.md),
#: used by the tests, notebook 01 and the SDF benchmark. Inside the repository: a clone stands alone.
MESHES_DIR = REPO_ROOT / "assets" / "meshes"


def data_dir() -> Path:
    """Root of the built datasets (``$PAPER_REPRO_DATA`` or ``<repo>/data``)."""
    return Path(os.environ.get("PAPER_REPRO_DATA", REPO_ROOT / "data")).resolve()


def figures_dir() -> Path:
    """Where figures are written (``$PAPER_REPRO_FIGURES`` or ``<repo>/figures``)."""
    return Path(os.environ.get("PAPER_REPRO_FIGURES", FIGURES_DIR)).resolve()


def build_dir() -> Path:
    """Scratch output outside git (``$PAPER_REPRO_BUILD`` or ``<repo>/build``)."""
    return Path(os.environ.get("PAPER_REPRO_BUILD", BUILD_DIR)).resolve()


def run_dir(profile: str, category: str, kind: str) -> Path:
    """Full training run folder (checkpoint, log, config): ``<build>/runs/<profile>/<class>/<kind>``."""
    return build_dir() / "runs" / profile / category / kind


def dataset_dir(source: str, resolution: int, root: Path | None = None) -> Path:
    """Folder of one built dataset, e.g. ``data/procedural/r64``; one sub-folder per class."""
    return (Path(root) if root is not None else data_dir()) / source / f"r{int(resolution)}"


def shapenet_root() -> Path | None:
    """The local ShapeNetCore tree named by ``$PAPER_REPRO_SHAPENET``, or None."""
    value = os.environ.get("PAPER_REPRO_SHAPENET")
    return Path(value).resolve() if value else None


def checkpoint_dir(profile: str, category: str, model: str, root: Path | None = None) -> Path:
    """Folder of one trained model: ``checkpoints/<profile>/<category>/<model>``."""
    return (Path(root) if root is not None else CHECKPOINTS_DIR) / profile / category / model


def repo_relative(path: str | os.PathLike) -> str:
    """``path`` relative to :data:`REPO_ROOT` (POSIX form) when inside it, else absolute: what
    a committed record should name, so that it stays valid in another clone.
    :func:`from_repo_relative` reverses it."""
    path = Path(path).resolve()
    try:
        return path.relative_to(REPO_ROOT).as_posix()
    except ValueError:
        return str(path)


def from_repo_relative(value: str) -> Path:
    """The path a :func:`repo_relative` string names, on this machine."""
    path = Path(value)
    return path if path.is_absolute() else REPO_ROOT / path


def git_revision() -> str:
    """The repository's current commit (with ``+dirty`` when tracked files have changes), or
    ``"unknown"`` outside a git checkout. Saved beside checkpoints, datasets and figures.

    Changes under ``figures/`` and ``results/`` do not count: they are this code's outputs,
    and ``make figures`` rewrites them as it goes, so counting them would mark every figure
    after the first as made by a dirty tree.
    """
    import subprocess

    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
             *(f":(exclude){d.relative_to(REPO_ROOT)}" for d in (FIGURES_DIR, RESULTS_DIR))], cwd=REPO_ROOT,
            capture_output=True, text=True, timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + ("+dirty" if dirty else "")
