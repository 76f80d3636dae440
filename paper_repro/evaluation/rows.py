"""The rows of the ablation and their samples: :data:`ROWS`, :class:`RowSamples` and
:func:`sample_rows`, which draws every row for one class (models trained if needed) and
records where its checkpoints came from."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import paths
from ..config import Profile
from ..data import ensure_dataset, load_manifest, load_split
from ..geometry import scale_sdf
from ..kinds import KINDS
from ..pretrained import ensure_trained
from ..sampling import DEFAULT_SYMMETRY, Sampler, VoxelSampler, symmetrize

__all__ = ["ROWS", "RowSamples", "sample_rows", "file_sha256"]

#: The rows of the table, in order.
ROWS = ("train split", "voxel 3D-GAN", "LFG raw", "LFG low-pass", "LFG + HFG", "LFG + HFG + symmetry")


@dataclass(frozen=True)
class RowSamples:
    """The samples of one row.

    Attributes
    ----------
    name : row label, e.g. ``"LFG + HFG"``.
    fields : (N, R, R, R) float32. ``representation="sdf"``: truncation-scaled SDF in [-1, 1],
        positive inside (generator units); ``representation="voxel"``: occupancy in [0, 1].
    representation : ``"sdf"`` or ``"voxel"`` (:data:`paper_repro.kinds.REPRESENTATIONS`).
    """

    name: str
    fields: np.ndarray
    representation: str = "sdf"


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _checkpoint_record(meta: dict, folder: Path, manifest_hash: str) -> dict:
    path = Path(meta["path"])
    return {"folder": paths.repo_relative(folder), "file": paths.repo_relative(path), "sha256": file_sha256(path),
            "step": meta["step"],
            "git_rev": meta["git_rev"], "manifest_hash": meta["manifest_hash"],
            "trained_on_this_dataset": meta["manifest_hash"] == manifest_hash}


def sample_rows(profile: Profile, category: str, n: int, *, seed: int = 0, device="cpu", train: bool = False,
                progress: bool = True, dataset: Path | None = None) -> tuple[list[RowSamples], dict]:
    """The samples of every row of :data:`ROWS` for one class (models trained if needed).

    Parameters
    ----------
    profile : profile of the data and the models (:func:`~paper_repro.pretrained.ensure_trained`).
    category : the class.
    n : samples per row.
    seed : latent seed of every generator row; the ``"train split"`` draw uses ``[seed, 1]``.
    train : retrain instead of using shipped checkpoints (as ``ensure_trained``).
    dataset : the built dataset folder (default: :func:`~paper_repro.data.build.ensure_dataset`).

    Returns
    -------
    rows : list of :class:`RowSamples`, in the order of :data:`ROWS`.
    provenance : ``checkpoints`` (kind -> folder, file, sha256, step, git_rev, manifest
        hashes) and ``train_indices`` (rows of the train split drawn).
    """
    truncation = profile.data.truncation
    if dataset is None:
        dataset = ensure_dataset(profile, [category], progress=progress)
    manifest_hash = load_manifest(dataset, category)["manifest_hash"]
    train_fields = load_split(dataset, category, "train")
    rng = np.random.default_rng([seed, 1])
    idx = np.sort(rng.choice(len(train_fields), size=n, replace=n > len(train_fields)))
    folders = {k: ensure_trained(k, profile, category, train=train, progress=progress, device=device)
               for k in KINDS}
    sampler = Sampler.from_checkpoints(folders["lfg"], folders["hfg"], device=device, symmetry="none")
    voxel = VoxelSampler.from_checkpoint(folders["voxel"], device=device, symmetry="none")
    stages = sampler.sample(n, seed)
    voxels = voxel.sample(n, seed)
    rows = [
        RowSamples("train split", scale_sdf(np.asarray(train_fields[idx]), truncation)),
        RowSamples("voxel 3D-GAN", voxels.final, representation="voxel"),
        RowSamples("LFG raw", stages.raw),
        RowSamples("LFG low-pass", stages.low),
        RowSamples("LFG + HFG", stages.final),
        RowSamples("LFG + HFG + symmetry", symmetrize(stages.final, mode=DEFAULT_SYMMETRY)),
    ]
    assert tuple(r.name for r in rows) == ROWS
    metas = {**sampler.meta, **voxel.meta}
    provenance = {
        "checkpoints": {k: _checkpoint_record(metas[k], folders[k], manifest_hash) for k in folders},
        "train_indices": idx.tolist(),
        "train_with_replacement": bool(n > len(train_fields)),
        "spectral": {"cutoff": sampler.cutoff, "mask": sampler.mask},
    }
    return rows, provenance
