"""Trained models for the notebooks: the shipped checkpoint, or a run trained here on demand.

The notebooks never train by hand. They ask :func:`ensure_trained` for a model folder:

1. with ``train=False`` and a shipped checkpoint in ``checkpoints/<profile>/<class>/<kind>/``
   (:func:`paper_repro.paths.checkpoint_dir`; committed for the ``cpu`` profile), that folder;
2. otherwise a run folder ``<build>/runs/<profile>/<class>/<kind>/``, trained by
   :func:`paper_repro.training.train` after the profile's dataset is built (cached). A run
   that is already there is resumed from its checkpoint, and reused as is once it reached the
   profile's steps; a run folder without a checkpoint (killed before its first one) starts
   again.

``<build>`` is ``$PAPER_REPRO_BUILD`` when set, else :data:`paper_repro.paths.BUILD_DIR`; the
test suite points it (and ``$PAPER_REPRO_DATA``) at scratch folders so that smoke runs never
touch the working tree. The ``smoke`` profile is never shipped, so it always trains (seconds).

Example
-------
>>> from paper_repro.config import load_profile
>>> from paper_repro.pretrained import sampler_for
>>> sampler = sampler_for(load_profile("cpu64"), "chair")   # shipped LFG + HFG  # doctest: +SKIP
>>> stages = sampler.sample(4, seed=0)                                       # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from .config import CATEGORIES, Profile, check_category
from .kinds import check_kind
from .paths import CHECKPOINT_NAME, WEIGHTS_NAME, checkpoint_dir, run_dir
from .training import CheckpointError, load_checkpoint
from .training import train as train_model

__all__ = [
    "shipped_dir",
    "ensure_trained",
    "ensure_all_trained",
    "sampler_for",
    "voxel_sampler_for",
]

def shipped_dir(profile_name: str, category: str, kind: str) -> Path | None:
    """The shipped checkpoint folder of a model, or None when it holds no loadable file.

    ``profile_name`` is :attr:`Profile.name <paper_repro.config.Profile>`: the shipped folders
    are named after the profile.
    """
    folder = checkpoint_dir(profile_name, category, kind)
    if any((folder / name).is_file() for name in (WEIGHTS_NAME, CHECKPOINT_NAME)):
        return folder
    return None


def _finished(folder: Path, steps: int) -> bool:
    """The run in ``folder`` reached ``steps`` and exported its weights."""
    if not (folder / WEIGHTS_NAME).is_file() or not (folder / CHECKPOINT_NAME).is_file():
        return False
    try:
        return int(load_checkpoint(folder / CHECKPOINT_NAME)["step"]) >= steps
    except CheckpointError:
        return False


def ensure_trained(kind: str, profile: Profile, category: str, *, train: bool = False, progress: bool = True,
                   device: str | None = None) -> Path:
    """The folder of a trained ``kind`` model of ``category`` under ``profile``.

    Parameters
    ----------
    kind : ``"lfg"``, ``"hfg"`` or ``"voxel"`` (:data:`paper_repro.kinds.KINDS`).
    profile : the resolved profile (:func:`paper_repro.config.load_profile`); its name
        (``"smoke"``, ``"cpu"``, ``"cpu64"`` or ``"paper"``) names the shipped and the run folders, and a
        model trained here trains with it.
    category : one of :data:`~paper_repro.config.CATEGORIES`.
    train : ignore a shipped checkpoint and use (train, resume or reuse) the run folder.
    progress : show the dataset and training progress bars.
    device : training device; None picks CUDA when present, else the CPU.

    Returns
    -------
    Path
        A folder holding ``generator.pt`` (and, for runs trained here, ``checkpoint.pt``,
        ``config.yaml`` and ``log.csv``), loadable by
        :func:`paper_repro.training.load_generator`.
    """
    check_kind(kind)
    check_category(category)
    profile_name = profile.name
    if not train:
        shipped = shipped_dir(profile_name, category, kind)
        if shipped is not None:
            return shipped
    out = run_dir(profile_name, category, kind)
    if _finished(out, profile.train.steps):
        return out
    if not train and profile_name != "smoke":
        print(f"no shipped {kind} checkpoint for {category} at {checkpoint_dir(profile_name, category, kind)}; "
              f"training {profile.train.steps} steps into {out}")
    # Resume what a checkpoint holds. A folder without one holds at most the log of a run killed
    # before its first checkpoint, so it starts afresh; a generator.pt put there by hand is kept.
    resumable = (out / CHECKPOINT_NAME).is_file()
    fresh_over_log = not resumable and not (out / WEIGHTS_NAME).exists()
    train_model(kind, profile, category, out, resume=resumable, overwrite=fresh_over_log, progress=progress,
                device=device)
    return out


def ensure_all_trained(kind: str, profile: Profile, categories: Sequence[str] = CATEGORIES, *,
                       train: bool = False, progress: bool = True, device: str | None = None) -> dict[str, Path]:
    """:func:`ensure_trained` for several classes, in order: ``{category: folder}``."""
    return {c: ensure_trained(kind, profile, c, train=train, progress=progress, device=device)
            for c in categories}


def sampler_for(profile: Profile, category: str, *, train: bool = False, device: str = "cpu",
                symmetry: str | None = None, batch_size: int = 8, use_hfg: bool = True):
    """A :class:`~paper_repro.sampling.Sampler` (LFG + HFG) of one class, trained if needed.

    ``symmetry`` is the test-time mirror symmetry (paper: enforced; see
    :func:`paper_repro.sampling.symmetrize`; None: :data:`~paper_repro.sampling.DEFAULT_SYMMETRY`);
    ``use_hfg=False`` gives LFG-only samples.
    """
    from .sampling import DEFAULT_SYMMETRY, Sampler

    symmetry = DEFAULT_SYMMETRY if symmetry is None else symmetry
    lfg = ensure_trained("lfg", profile, category, train=train)
    hfg = ensure_trained("hfg", profile, category, train=train) if use_hfg else None
    return Sampler.from_checkpoints(lfg, hfg, device=device, symmetry=symmetry, batch_size=batch_size)


def voxel_sampler_for(profile: Profile, category: str, *, train: bool = False, device: str = "cpu",
                      symmetry: str = "none", batch_size: int = 8):
    """A :class:`~paper_repro.sampling.VoxelSampler` of the voxel 3D-GAN baseline of one class.

    Its symmetry defaults to ``"none"``, the baseline as Wu et al. published it.
    """
    from .sampling import VoxelSampler

    folder = ensure_trained("voxel", profile, category, train=train)
    return VoxelSampler.from_checkpoint(folder, device=device, symmetry=symmetry, batch_size=batch_size)
