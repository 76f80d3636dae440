"""The rows of the ablation and their samples: :data:`ROWS`, :class:`RowSamples` and
:func:`sample_rows`, which draws every row for one class (models trained if needed) and
records where its checkpoints came from; :func:`sample_row` draws chosen samples of one
generator row again, the same ones, without the rest.

Sample ``i`` of a generator row is a function of latent ``i`` of ``sample_z(n, seed)`` only:
the networks run in eval mode (BatchNorm on its running statistics, dropout off), where a
sample does not depend on the others of its batch."""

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
from ..sampling import DEFAULT_SYMMETRY, Sampler, Stages, VoxelSampler, symmetrize

__all__ = ["ROWS", "GENERATOR_ROWS", "RowSamples", "sample_rows", "sample_row", "file_sha256"]

#: The rows of the table, in order.
ROWS = ("train split", "voxel 3D-GAN", "LFG raw", "LFG low-pass", "LFG + HFG", "LFG + HFG + symmetry")
#: The rows drawn from latents (all but the training shapes).
GENERATOR_ROWS = ROWS[1:]
#: The row of the voxel baseline (the others are stages of the LFG + HFG sampler).
_VOXEL_ROW = "voxel 3D-GAN"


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


def _generator_row(name: str, stages: Stages) -> RowSamples:
    """Row ``name`` of :data:`GENERATOR_ROWS` from the samples it is made of: the voxel
    baseline's ``stages`` for ``"voxel 3D-GAN"``, else the LFG + HFG sampler's (drawn without
    symmetry; the symmetry row applies :data:`~paper_repro.sampling.DEFAULT_SYMMETRY`)."""
    if name == _VOXEL_ROW:
        return RowSamples(name, stages.final, representation="voxel")
    if name == "LFG + HFG + symmetry":
        return RowSamples(name, symmetrize(stages.final, mode=DEFAULT_SYMMETRY))
    return RowSamples(name, {"LFG raw": stages.raw, "LFG low-pass": stages.low, "LFG + HFG": stages.final}[name])


def _samplers(profile: Profile, category: str, kinds, *, train: bool, progress: bool, device
              ) -> tuple[dict[str, Path], Sampler | None, VoxelSampler | None]:
    """The checkpoint folders of ``kinds`` and the samplers the rows draw with (None where a
    kind is not asked for): LFG + HFG without symmetry, the voxel baseline without."""
    folders = {k: ensure_trained(k, profile, category, train=train, progress=progress, device=device) for k in kinds}
    sampler = (Sampler.from_checkpoints(folders["lfg"], folders["hfg"], device=device, symmetry="none")
               if "lfg" in folders else None)
    voxel = VoxelSampler.from_checkpoint(folders["voxel"], device=device, symmetry="none") if "voxel" in folders else None
    return folders, sampler, voxel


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
    folders, sampler, voxel = _samplers(profile, category, KINDS, train=train, progress=progress, device=device)
    stages = sampler.sample(n, seed)
    voxels = voxel.sample(n, seed)
    rows = [RowSamples("train split", scale_sdf(np.asarray(train_fields[idx]), truncation))]
    rows += [_generator_row(name, voxels if name == _VOXEL_ROW else stages) for name in GENERATOR_ROWS]
    assert tuple(r.name for r in rows) == ROWS
    metas = {**sampler.meta, **voxel.meta}
    provenance = {
        "checkpoints": {k: _checkpoint_record(metas[k], folders[k], manifest_hash) for k in folders},
        "train_indices": idx.tolist(),
        "train_with_replacement": bool(n > len(train_fields)),
        "spectral": {"cutoff": sampler.cutoff, "mask": sampler.mask},
    }
    return rows, provenance


def sample_row(profile: Profile, category: str, row: str, n: int, picked, *, seed: int = 0, device="cpu",
               train: bool = False, progress: bool = True) -> RowSamples:
    """Samples ``picked`` of one generator row of :func:`sample_rows`' draw of ``n``, and only those.

    The ``n`` latents of ``seed`` are drawn as :func:`sample_rows` draws them and the networks
    run on the picked ones alone (a sample does not depend on its batch: module docstring), so
    ``sample_row(..., row, n, picked).fields`` is ``sample_rows(..., n)``'s row ``row`` at
    ``picked`` to float rounding (a batch of another size may sum in another order), at the
    cost of ``len(picked)`` samples of that row's networks, and no dataset (unless ``train``
    or a missing checkpoint has models trained).

    Parameters
    ----------
    profile, category, seed, device, train, progress : as :func:`sample_rows`.
    row : one of :data:`GENERATOR_ROWS`.
    n : the samples per row of the draw (an evaluation's per-class ``n``).
    picked : sample numbers in ``0 .. n - 1``, at least one, any order.

    Returns
    -------
    :class:`RowSamples` of ``row`` with ``len(picked)`` fields, in the order of ``picked``.
    """
    if row not in GENERATOR_ROWS:
        raise ValueError(f"row must be a generator row, one of {GENERATOR_ROWS}, got {row!r}")
    picked = [int(i) for i in picked]
    outside = [i for i in picked if not 0 <= i < n]
    if outside:
        raise IndexError(f"sample {outside[0]} is outside the draw of {n}")
    kinds = ("voxel",) if row == _VOXEL_ROW else ("lfg", "hfg")
    _, sampler, voxel = _samplers(profile, category, kinds, train=train, progress=progress, device=device)
    chosen = voxel if row == _VOXEL_ROW else sampler
    z = chosen.sample_z(n, seed)[picked]
    return _generator_row(row, chosen.run(z))
