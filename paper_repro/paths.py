"""Every file name, folder name and environment variable the project uses, in one place.

Folders are anchored at the repository root (never the working folder). Environment
overrides let a user keep large data and outputs elsewhere:

- ``PAPER_REPRO_DATA``: where built SDF datasets live (default ``<repo>/data``).
- ``PAPER_REPRO_SHAPENET``: a local ShapeNetCore v1 or v2 tree (no default).
- ``PAPER_REPRO_FIGURES``: where figures are saved (default ``<repo>/figures``); the test
  suite points it at a scratch folder so smoke runs never overwrite the reference figures.
- ``PAPER_REPRO_BUILD``: scratch output outside git (default ``<repo>/build``): executed
  notebooks, samples, and runs trained on demand (``<build>/runs/<profile>/<class>/<kind>``).
- ``PAPER_REPRO_RESULTS``: where evaluation tables go (default ``<repo>/results``; smoke
  evaluations default to ``<build>/results``).
- ``PAPER_REPRO_GL``: offscreen GL backend, ``osmesa`` (default) or ``egl``.
- ``PAPER_REPRO_RUNS``: only read by ``checkpoints/train_all.sh``: where it trains the shipped
  models (default ``<build>/runs/<profile>``).

Layout of the things this project writes (each name below is the only spelling in the code):

- dataset ``<data>/<source>/r<R>/<class>/``: :data:`SDF_NAME`, :data:`MANIFEST_NAME`,
  ``shapes/`` (:data:`SHAPES_DIRNAME`), the builder's lock :data:`LOCK_NAME`;
- training run or shipped model ``<run>/``: :data:`CHECKPOINT_NAME` (resumable state),
  :data:`WEIGHTS_NAME` (generator only, what is shipped), :data:`LOG_NAME`, :data:`QUALITY_NAME`,
  :data:`CONFIG_NAME`, :data:`COMMAND_NAME`, :data:`LOCK_NAME`;
- samples ``<out>/``: :data:`LATENTS_NAME`, :data:`SAMPLES_MANIFEST_NAME`;
- evaluation ``<results>/<profile>/``: :data:`EVALUATION_JSON`, :data:`EVALUATION_MD`.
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
    "INDEX_NOTEBOOK",
    "CHECKPOINTS_DIR",
    "BUILD_DIR",
    "MESHES_DIR",
    "DATA_ENV",
    "SHAPENET_ENV",
    "FIGURES_ENV",
    "BUILD_ENV",
    "RESULTS_ENV",
    "GL_ENV",
    "SDF_NAME",
    "MANIFEST_NAME",
    "SHAPES_DIRNAME",
    "LOCK_NAME",
    "CHECKPOINT_NAME",
    "WEIGHTS_NAME",
    "LOG_NAME",
    "QUALITY_NAME",
    "QUALITY_EMA_NAME",
    "CONFIG_NAME",
    "COMMAND_NAME",
    "TENSORBOARD_DIRNAME",
    "LATENTS_NAME",
    "SAMPLES_MANIFEST_NAME",
    "EVALUATION_JSON",
    "EVALUATION_MD",
    "FIGURE_META_SUFFIX",
    "data_dir",
    "figures_dir",
    "build_dir",
    "results_root",
    "results_path",
    "run_dir",
    "samples_dir",
    "dataset_dir",
    "shapenet_root",
    "checkpoint_dir",
    "repo_relative",
    "from_repo_relative",
]

# ----------------------------------------------------------------------------- folders
REPO_ROOT = Path(__file__).resolve().parent.parent
CONFIGS_DIR = REPO_ROOT / "configs"
FIGURES_DIR = REPO_ROOT / "figures"
RESULTS_DIR = REPO_ROOT / "results"  # committed evaluation tables (paper_repro.evaluation)
NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
#: The reading order of the notebooks and what they share; markdown only, never executed.
INDEX_NOTEBOOK = NOTEBOOKS_DIR / "00_index.ipynb"
CHECKPOINTS_DIR = REPO_ROOT / "checkpoints"  # shipped, committed CPU checkpoints
BUILD_DIR = REPO_ROOT / "build"  # executed notebooks, scratch output; not in git
#: Five real, freely licensed meshes (soup, holes, several shells; licences in its README.md),
#: used by the tests, notebook 01 and the SDF benchmark. Inside the repository: a clone stands alone.
MESHES_DIR = REPO_ROOT / "assets" / "meshes"

# ----------------------------------------------------------------------------- environment
DATA_ENV = "PAPER_REPRO_DATA"
SHAPENET_ENV = "PAPER_REPRO_SHAPENET"
FIGURES_ENV = "PAPER_REPRO_FIGURES"
BUILD_ENV = "PAPER_REPRO_BUILD"
RESULTS_ENV = "PAPER_REPRO_RESULTS"
GL_ENV = "PAPER_REPRO_GL"

# ----------------------------------------------------------------------------- file names
SDF_NAME = "sdf.npy"  # (N, R, R, R) float32 stack of one class
MANIFEST_NAME = "manifest.json"  # what a dataset class holds, with provenance and hashes
SHAPES_DIRNAME = "shapes"  # per-shape files (.npy + .json record) of a build
LOCK_NAME = ".lock"  # one writer per dataset class and per run folder
CHECKPOINT_NAME = "checkpoint.pt"  # full resumable state of a run
WEIGHTS_NAME = "generator.pt"  # generator weights + metadata only (what is shipped)
LOG_NAME = "log.csv"
QUALITY_NAME = "quality.csv"  # sample quality of a run at its checkpoints (evaluation.monitor)
QUALITY_EMA_NAME = "quality_ema.csv"  # the same, of the run's weight average (train.ema_decay)
CONFIG_NAME = "config.yaml"  # resolved profile of a run
COMMAND_NAME = "command.txt"  # the command line that trained a shipped model
TENSORBOARD_DIRNAME = "tensorboard"  # TensorBoard events of a run
LATENTS_NAME = "z.npy"
SAMPLES_MANIFEST_NAME = "samples.json"
EVALUATION_JSON = "evaluation.json"
EVALUATION_MD = "evaluation.md"
FIGURE_META_SUFFIX = ".json"  # provenance sidecar beside every saved figure


def _env_path(var: str, default: Path) -> Path:
    value = os.environ.get(var)
    return Path(value if value else default).resolve()


def data_dir() -> Path:
    """Root of the built datasets (``$PAPER_REPRO_DATA`` or ``<repo>/data``)."""
    return _env_path(DATA_ENV, REPO_ROOT / "data")


def figures_dir() -> Path:
    """Where figures are written (``$PAPER_REPRO_FIGURES`` or ``<repo>/figures``)."""
    return _env_path(FIGURES_ENV, FIGURES_DIR)


def build_dir() -> Path:
    """Scratch output outside git (``$PAPER_REPRO_BUILD`` or ``<repo>/build``)."""
    return _env_path(BUILD_ENV, BUILD_DIR)


def results_root(profile_name: str | None = None) -> Path:
    """Root of the evaluation outputs: ``$PAPER_REPRO_RESULTS``, else ``<repo>/results``.

    Smoke evaluations are scratch, like smoke runs: without the variable they go under
    ``<build>/results``, never into the working tree.
    """
    if os.environ.get(RESULTS_ENV):
        return Path(os.environ[RESULTS_ENV]).resolve()
    if profile_name == "smoke":
        return build_dir() / "results"
    return RESULTS_DIR


def results_path(profile_name: str, out_dir: str | os.PathLike | None = None) -> Path:
    """``<out>/<profile>/evaluation.json`` (``out`` defaults to :func:`results_root`)."""
    root = Path(out_dir) if out_dir is not None else results_root(profile_name)
    return root / profile_name / EVALUATION_JSON


def run_dir(profile: str, category: str, kind: str) -> Path:
    """Full training run folder (checkpoint, log, config): ``<build>/runs/<profile>/<class>/<kind>``."""
    return build_dir() / "runs" / profile / category / kind


def samples_dir(profile: str, category: str, representation: str) -> Path:
    """Default output of ``paper-repro sample``: ``<build>/samples/<profile>/<class>/<representation>``
    (``sdf``: LFG + HFG; ``voxel``: the baseline)."""
    return build_dir() / "samples" / profile / category / representation


def dataset_dir(source: str, resolution: int, root: Path | None = None, band: float | None = None,
                part_voxels: float | None = None, sdf_mode: str | None = None) -> Path:
    """Folder of one built dataset, e.g. ``data/procedural/r64``, or ``r64-band0.125`` for a
    field stored exact within a band (:attr:`~paper_repro.config.DataConfig.sdf_band`),
    ``r64-parts4`` for procedural thin parts of 4 voxels (``part_voxels``; None: the
    default floor, :attr:`~paper_repro.config.DataConfig.min_part_voxels`), ``r64-faces``
    for the distance to every face (``sdf_mode``; None: the default mode,
    :attr:`~paper_repro.config.DataConfig.sdf_mode`); one sub-folder per class."""
    name = f"r{int(resolution)}" + ("" if band is None else f"-band{float(band):g}")
    name += "" if part_voxels is None else f"-parts{float(part_voxels):g}"
    name += "" if sdf_mode is None else f"-{sdf_mode}"
    return (Path(root) if root is not None else data_dir()) / source / name


def shapenet_root() -> Path | None:
    """The local ShapeNetCore tree named by ``$PAPER_REPRO_SHAPENET``, or None."""
    value = os.environ.get(SHAPENET_ENV)
    return Path(value).resolve() if value else None


def checkpoint_dir(profile: str, category: str, kind: str, root: Path | None = None) -> Path:
    """Folder of one trained model: ``checkpoints/<profile>/<category>/<kind>``."""
    return (Path(root) if root is not None else CHECKPOINTS_DIR) / profile / category / kind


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
