"""A training run: steps of :class:`~paper_repro.training.gan.Trainer` until ``train.steps``,
with checkpoints, the log, exact resume and the exported generator (paper Sec. 4.3).

:func:`train` trains one model of one class on the built dataset (building it if missing);
:func:`train_on_arrays` does the same on SDF fields held in memory. Both check their run
folder before any work (:mod:`paper_repro.training.runs`): ``resume`` needs a checkpoint,
a new run needs an empty folder or ``overwrite``, one writer at a time. Only rank 0 writes
checkpoints and logs; every checkpoint checks that the ranks' parameters agree.

A resumed run is bit-identical to an uninterrupted one on the same machine: the checkpoint
holds the networks, the optimisers, every RNG, the data order and the skip state
(:mod:`paper_repro.training.checkpoint`). An example is in :mod:`paper_repro.training`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import random
from typing import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..config import ConfigError, Profile, profile_to_dict, require_profile
from ..data import ensure_dataset, load_manifest, load_split
from ..errors import ReproError
from ..locks import check_writable
from ..models import build_models
from ..paths import CHECKPOINT_NAME, CONFIG_NAME, WEIGHTS_NAME, run_dir
from ..provenance import git_revision
from .checkpoint import (
    CHECKPOINT_FORMAT,
    FORMAT_VERSION,
    CheckpointError,
    check_resumable,
    export_weights,
    load_checkpoint,
    save_checkpoint,
)
from .devices import DistContext, barrier, distributed
from .gan import StepStats, Trainer, TrainingDiverged
from ..kinds import check_kind
from .kinds import KIND_SPECS, KindSpec
from ..provenance import write_config
from .runs import RunLog, check_run_start, run_folder_lock

__all__ = ["TrainResult", "TrainingDataError", "run_seed", "train", "train_on_arrays"]


class TrainingDataError(ReproError):
    """The dataset to train on is missing, could not be built, or does not load."""


@dataclass(frozen=True)
class TrainResult:
    """Outcome of :func:`train`.

    ``last`` is the final step's :class:`~paper_repro.training.gan.StepStats` (None when
    nothing was left to train).
    """

    kind: str
    category: str
    out_dir: Path
    checkpoint: Path
    weights: Path
    step: int
    resumed_from: int
    last: StepStats | None
    skip_rate: float
    seconds: float


def run_seed(seed: int, category: str, kind: str) -> int:
    """The run's base seed, from ``train.seed``, the class and the model kind.

    Network initialisation uses it; the data order ``+1`` and the latent draws ``+2``.
    """
    digest = hashlib.sha256(f"{int(seed)}/{category}/{kind}".encode()).digest()
    return int.from_bytes(digest[:6], "little")


def _resolve_profile(profile: Profile, steps: int | None) -> Profile:
    profile = require_profile(profile)
    if steps is not None:
        if steps < 0:
            raise ConfigError(f"steps must be >= 0, got {steps}")
        profile = dataclasses.replace(profile, train=dataclasses.replace(profile.train, steps=int(steps)))
    return profile


def _check_out_dir(out_dir: Path, resume: bool, overwrite: bool) -> None:
    """Up front, before any data is built or loaded: the folder is usable and the run may start."""
    check_writable(out_dir, "run folder")
    check_run_start(out_dir, resume=resume, overwrite=overwrite)


def train_on_arrays(kind: str, profile: Profile, fields: np.ndarray, out_dir: str | os.PathLike, *,
                    category: str = "", manifest_hash: str = "", device: str | torch.device | None = None,
                    resume: bool = False, steps: int | None = None, progress: bool = True,
                    overwrite: bool = False, deterministic: bool = False,
                    on_checkpoint: Callable[[int, nn.Module], None] | None = None) -> TrainResult:
    """Train one model on SDF fields held in memory (what :func:`train` calls after loading).

    Parameters
    ----------
    kind : a key of :data:`paper_repro.kinds.KINDS`.
    profile : the resolved :class:`~paper_repro.config.Profile`.
    fields : (N, R, R, R) float32 raw signed distances (positive inside), ``R =
        profile.data.resolution``, in the frame of :mod:`paper_repro.grid`.
    out_dir : the run folder (checkpoint, exported weights, config, log).
    on_checkpoint : called as ``on_checkpoint(step, generator)`` (with ``averaged=`` the weight
        average too when ``train.ema_decay`` is on) on the main process after
        every checkpoint is written (and after the last), e.g. an
        :class:`paper_repro.evaluation.QualityMonitor`; it must not change the generator or
        draw from the global RNG (the run stays reproducible).
    category, manifest_hash : recorded in the checkpoint; the class also seeds the run.
    device : None for CUDA when present, else the CPU; under ``torchrun`` on CUDA each rank
        takes ``cuda:LOCAL_RANK`` (see :func:`~paper_repro.training.devices.resolve_device`).
    resume : continue from ``out_dir/checkpoint.pt`` (bit-identical to an uninterrupted run on
        the same machine); the checkpoint must exist.
    steps : overrides ``profile.train.steps`` (the number of generator updates to reach).
    progress : show a tqdm bar.
    overwrite : start afresh even though ``out_dir`` holds a run.
    deterministic : ``torch.use_deterministic_algorithms(True, warn_only=True)`` and no cuDNN
        autotuning; CPU runs are reproducible without it.

    Raises
    ------
    CheckpointError
        resuming from a checkpoint that is damaged, foreign, of another kind, profile,
        class or dataset.
    TrainingDiverged
        a loss became NaN or infinite; ``out_dir/checkpoint.pt`` still holds the last good
        state.
    paper_repro.training.runs.NothingToResumeError
        ``resume`` but ``out_dir`` holds no checkpoint (a ``FileNotFoundError``).
    paper_repro.training.runs.RunExistsError
        ``out_dir`` holds a run and neither ``resume`` nor ``overwrite`` is given (a
        ``FileExistsError``).
    paper_repro.locks.FolderLockedError, paper_repro.locks.OutputFolderError
        another process writes into ``out_dir``, or it cannot be written.
    paper_repro.training.devices.DeviceError
        an unknown device, or CUDA where there is none.
    OSError
        writing a checkpoint failed (disk full); the previous checkpoint is intact.
    """
    spec = KIND_SPECS[check_kind(kind).name]
    profile = _resolve_profile(profile, steps)
    fields = np.asarray(fields, dtype=np.float32)
    r = profile.data.resolution
    if fields.ndim != 4 or fields.shape[1:] != (r, r, r) or len(fields) == 0:
        raise ValueError(f"expected fields (N > 0, {r}, {r}, {r}) for profile {profile.name!r}, got {fields.shape}")
    out_dir = Path(out_dir)
    _check_out_dir(out_dir, resume, overwrite)
    with distributed(device) as ctx:
        return _train(spec, kind, profile, fields, out_dir, ctx, category=category,
                      manifest_hash=manifest_hash, resume=resume, progress=progress, overwrite=overwrite,
                      deterministic=deterministic, on_checkpoint=on_checkpoint)


def _train(spec: KindSpec, kind: str, profile: Profile, fields: np.ndarray, out_dir: Path, ctx: DistContext, *,
           category: str, manifest_hash: str, resume: bool, progress: bool, overwrite: bool,
           deterministic: bool, on_checkpoint: Callable[[int, nn.Module], None] | None) -> TrainResult:
    tc = profile.train
    if tc.num_threads > 0:
        torch.set_num_threads(tc.num_threads)
    if deterministic:
        torch.use_deterministic_algorithms(True, warn_only=True)
    if ctx.device.type == "cuda":
        torch.backends.cudnn.benchmark = not deterministic
    barrier(ctx)  # every rank has checked the folder before rank 0 writes into it
    with run_folder_lock(out_dir, resume=resume, overwrite=overwrite, hold=ctx.is_main):
        return _run(spec, kind, profile, fields, out_dir, ctx, category=category, manifest_hash=manifest_hash,
                    resume=resume, progress=progress, on_checkpoint=on_checkpoint)


def _run(spec: KindSpec, kind: str, profile: Profile, fields: np.ndarray, out_dir: Path, ctx: DistContext, *,
         category: str, manifest_hash: str, resume: bool, progress: bool,
         on_checkpoint: Callable[[int, nn.Module], None] | None) -> TrainResult:
    """The run itself, in a folder this process owns (rank 0) or reads (other ranks)."""
    tc = profile.train_for(kind)
    ckpt_path = out_dir / CHECKPOINT_NAME
    state = None
    if resume:
        state = load_checkpoint(ckpt_path, kind=kind)
        check_resumable(state, profile_to_dict(profile), ckpt_path, kind=kind)
        for key, now in (("category", category), ("manifest_hash", manifest_hash)):
            if state[key] != now:
                raise CheckpointError(f"{ckpt_path}: trained with {key} {state[key]!r}, not {now!r}")

    seed = run_seed(tc.seed, category, kind)
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)
    generator, discriminator = build_models(kind, profile)  # initialised from the seeded global RNG
    trainer = Trainer(spec, generator, discriminator, spec.make_data(fields, profile), profile, seed=seed, ctx=ctx)
    if state is not None:
        trainer.load_state_dict(state, ckpt_path)
    start = trainer.step
    git_rev = git_revision()
    meta = {"kind": kind, "category": category, "manifest_hash": manifest_hash, "git_rev": git_rev,
            "seed": tc.seed}
    if ctx.is_main:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_config(out_dir / CONFIG_NAME, profile, meta)

    saved = {"step": start if state is not None else None}

    def save() -> None:
        prints = trainer.fingerprints()
        if len(set(prints)) != 1:
            raise RuntimeError(f"ranks disagree on the parameters at step {trainer.step}: {prints}")
        if ctx.is_main:
            save_checkpoint(ckpt_path, {
                "format": CHECKPOINT_FORMAT, "format_version": FORMAT_VERSION, **meta,
                "profile": profile_to_dict(profile), **trainer.state_dict(),
                "world_size": ctx.world_size, "fingerprints": prints,
            })
            if on_checkpoint is not None:
                if trainer.ema is None:
                    on_checkpoint(trainer.step, trainer.G)
                else:
                    on_checkpoint(trainer.step, trainer.G, averaged=trainer.ema.module)
        saved["step"] = trainer.step

    log = RunLog(out_dir, start, tc.steps, f"{kind} {category}".strip(), enabled=ctx.is_main, progress=progress)
    last = None
    try:
        while trainer.step < tc.steps:
            try:
                last = trainer.train_step()
            except TrainingDiverged as exc:
                if exc.stats is not None:
                    log.write(exc.stats)
                if saved["step"] is None:
                    note = "; no checkpoint had been written yet"
                else:
                    note = f"; the last good checkpoint, {ckpt_path} at step {saved['step']}, is kept"
                raise TrainingDiverged(f"{exc}{note}", exc.stats) from None
            if last.step % tc.log_every == 0 or last.step == tc.steps:
                log.write(last)
            log.advance()
            if last.step % tc.checkpoint_every == 0 and last.step != tc.steps:
                save()
    finally:
        log.close()
    save()
    weights = out_dir / WEIGHTS_NAME
    if ctx.is_main:
        export_weights(ckpt_path, weights)
    barrier(ctx)
    return TrainResult(kind, category, out_dir, ckpt_path, weights, trainer.step, start, last,
                       trainer.skip.rate, trainer.seconds)


def _load_dataset(dataset_dir: Path, category: str, resolution: int, truncation: float) -> tuple[np.ndarray, str]:
    """The training split and the manifest hash of ``category``, checked to be built at the
    profile's ``resolution`` and exact up to its ``truncation``, or a :class:`TrainingDataError`."""
    if not dataset_dir.is_dir():
        what = "is a file, not a dataset folder" if dataset_dir.exists() else "does not exist"
        raise TrainingDataError(f"dataset folder {dataset_dir} {what}")
    try:
        fields = load_split(dataset_dir, category, "train", resolution=resolution, truncation=truncation)
        manifest_hash = load_manifest(dataset_dir, category)["manifest_hash"]
    except (FileNotFoundError, ValueError, KeyError) as exc:
        err = TrainingDataError(f"dataset {dataset_dir}, class {category!r}: {exc}")
        err.exit_status = getattr(exc, "exit_status", err.exit_status)  # a damaged dataset stays bad data
        raise err from None
    return fields, manifest_hash


def train(kind: str, profile: Profile, category: str, out_dir: str | os.PathLike | None = None, *,
          device: str | torch.device | None = None, resume: bool = False,
          dataset_dir: str | os.PathLike | None = None, data_root: str | os.PathLike | None = None,
          steps: int | None = None, progress: bool = True, overwrite: bool = False,
          deterministic: bool = False, on_checkpoint: Callable[[int, nn.Module], None] | None = None) -> TrainResult:
    """Train the LFG, the HFG or the voxel baseline on one class of the built dataset.

    Parameters
    ----------
    kind : ``"lfg"``, ``"hfg"`` or ``"voxel"``.
    profile : the resolved :class:`~paper_repro.config.Profile`
        (:func:`~paper_repro.config.load_profile` of ``smoke``, ``cpu``, ``paper`` or a YAML path).
    category : shape class: a procedural class (:data:`~paper_repro.config.CATEGORIES`), or one
        built from your own meshes (``paper-repro data --source meshes``).
    out_dir : the run folder; default :func:`paper_repro.paths.run_dir`
        (``<build>/runs/<profile>/<class>/<kind>``, outside git).
    dataset_dir : a built dataset folder; default: built if missing by
        :func:`paper_repro.data.build.ensure_dataset` under ``data_root`` (rank 0 builds,
        the other ranks wait).
    device, resume, steps, progress, overwrite, deterministic, on_checkpoint : as
        :func:`train_on_arrays`.

    Returns
    -------
    TrainResult

    Raises
    ------
    TrainingDataError
        ``dataset_dir`` does not exist or does not hold ``category``, or the dataset build
        failed; plus everything :func:`train_on_arrays` raises. The run folder, the device
        and the kind are checked before the dataset is built or loaded.
    """
    check_kind(kind)
    profile = _resolve_profile(profile, steps)
    out_dir = Path(out_dir) if out_dir is not None else run_dir(profile.name, category, kind)
    _check_out_dir(out_dir, resume, overwrite)
    with distributed(device) as ctx:
        if dataset_dir is None:
            if not ctx.is_main:
                barrier(ctx)  # rank 0 builds first; the others then find it built
            dataset_dir = ensure_dataset(profile, [category], root=data_root, progress=progress and ctx.is_main)
            if ctx.is_main:
                barrier(ctx)
        fields, manifest_hash = _load_dataset(Path(dataset_dir), category, profile.data.resolution,
                                              profile.data.truncation)
        return train_on_arrays(kind, profile, fields, out_dir, category=category, manifest_hash=manifest_hash,
                               device=ctx.device, resume=resume, progress=progress, overwrite=overwrite,
                               deterministic=deterministic, on_checkpoint=on_checkpoint)
