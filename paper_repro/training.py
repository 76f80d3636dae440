"""Adversarial training of the LFG, the HFG and the voxel 3D-GAN baseline (paper Sec. 4.3).

One loop serves the three models. What differs between them is stated once, in
:data:`KINDS`: how the dataset becomes training tensors, whether the generator is fed a
latent ``z`` or the low-frequency field, and the weight of the HFG's L1 term.

========  ====================================  ================  ========================
kind      real sample ``x`` (B, 1, R, R, R)     generator input   discriminator scores
========  ====================================  ================  ========================
``lfg``   ``clip(sdf / truncation, -1, 1)``     ``z ~ U[-1, 1]``  ``D(x)``, one logit each
``hfg``   high band ``s - lowpass(s)`` of the   ``lowpass(s)``    ``D(lowpass(s), x)``, a
          scaled SDF ``s``                                        logit per patch
``voxel`` occupancy ``sdf > 0`` (inside)        ``z ~ U[-1, 1]``  ``D(x)``, one logit each
========  ====================================  ================  ========================

The HFG learns in the scaled-SDF space of the LFG's tanh output, because at test time it is
fed ``lowpass(LFG(z))`` (paper Sec. 4.4).

Losses (the paper's ``L_GAN``, BCE on logits; see :func:`gan_loss`)::

    L_D = BCE(D(real), 1) + BCE(D(fake), 0)
    L_G = BCE(D(fake), 1) + lambda * mean |G(low) - high|        (L1 term: HFG only)

``L_G`` is the non-saturating generator loss ``-log D(G(.))``. Two departures from the
original code, both deliberate:

- *The HFG's adversarial term scores the generated pair* ``D(low, G(low))``. The original
  code scored the discriminator on the real pair ``D(low, high)``, which does not depend on
  the generator, so its generator received no adversarial gradient and was trained by the
  L1 term alone.
- *lambda* is :attr:`~paper_repro.config.TrainConfig.l1_lambda`, 100 by default as in the
  original code (the paper's equation writes the L1 term with weight 1). L1 is the mean
  over voxels, as in pix2pix.

Discriminator skipping (paper Sec. 4.3): the discriminator's *accuracy* on a batch is the
fraction of its decisions that are right, a real sample (or patch) scored ``> 0`` and a
generated one ``< 0``, over all ``2 B`` samples (``2 B r^3`` patches for the PatchGAN) of the
batch, measured before that step's update. The discriminator step of batch ``t`` is skipped
exactly when the accuracy on batch ``t - 1`` exceeded
:attr:`~paper_repro.config.TrainConfig.d_skip_accuracy` (0.8); on the first step it trains.
The generator is updated every step. The previous accuracy lives in the checkpoint.

Multi-process training: launched by ``torchrun`` (``RANK``/``WORLD_SIZE`` in the
environment), each process holds a replica wrapped in ``DistributedDataParallel`` (gloo on
CPU, nccl on CUDA) and takes a disjoint shard ``batch[rank::world_size]`` of each global
batch of ``train.batch_size`` samples, so gradients average over the global batch. BatchNorm
is *not* synchronised (no ``SyncBatchNorm``, which is CUDA-only): each process normalises
over its own shard, and DDP broadcasts rank 0's running statistics. Batch statistics
therefore come from ``batch_size / world_size`` samples; keep that at 8 or more. Only rank 0
writes checkpoints and logs; the accuracy that drives skipping is reduced over all ranks so
every rank takes the same decision, and every checkpoint checks that the ranks' parameters
agree.

Files of a run folder: ``checkpoint.pt`` (see :mod:`paper_repro.checkpoint`), ``generator.pt``
(exported inference weights), ``config.yaml`` (the resolved profile, loadable with
:func:`~paper_repro.config.load_profile`), ``log.csv`` and, with TensorBoard installed,
``tensorboard/``.

Example
-------
>>> from paper_repro.training import train
>>> result = train("lfg", "cpu", "chair", "runs/lfg-chair")          # doctest: +SKIP
>>> result.checkpoint                                                  # doctest: +SKIP
PosixPath('runs/lfg-chair/checkpoint.pt')
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import hashlib
import math
import os
import random
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
import yaml
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from tqdm.auto import tqdm

from .checkpoint import (
    CHECKPOINT_FORMAT,
    FORMAT_VERSION,
    CheckpointError,
    capture_rng,
    check_resumable,
    export_weights,
    load_checkpoint,
    load_module_state,
    restore_rng,
    save_checkpoint,
    state_fingerprint,
)
from .config import CATEGORIES, ConfigError, Profile, load_profile, profile_to_dict
from .data.build import ensure_dataset, load_manifest, load_split
from .geometry import scale_sdf
from .io import atomic_write_text
from .models import build_models
from .models.lfg import sample_z
from .paths import CHECKPOINT_NAME, CONFIG_NAME, LOG_NAME, WEIGHTS_NAME, run_dir
from .provenance import git_revision
from .spectral import split

__all__ = [
    "KINDS",
    "KindSpec",
    "TrainData",
    "StepStats",
    "TrainResult",
    "TrainingDiverged",
    "SkipRule",
    "EpochSampler",
    "Trainer",
    "gan_loss",
    "discriminator_accuracy",
    "run_seed",
    "train",
    "train_on_arrays",
    "add_arguments",
    "run_cli",
]

TENSORBOARD_DIR = "tensorboard"
LOG_COLUMNS = ("step", "loss_d", "loss_g", "loss_l1", "d_acc", "d_skipped", "skip_rate", "seconds")
_SPLIT_CHUNK = 32  # fields per FFT batch when precomputing the HFG's pairs


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite; the run stopped and kept its last good checkpoint."""

    def __init__(self, message: str, stats: "StepStats | None" = None) -> None:
        super().__init__(message)
        self.stats = stats


# --------------------------------------------------------------------------- per-kind data
@dataclass(frozen=True)
class TrainData:
    """The training tensors of one model, on the training device.

    Attributes
    ----------
    real : (N, 1, R, R, R) float32, what the discriminator sees as real (and the HFG's L1
        target).
    cond : (N, 1, R, R, R) float32 low band the HFG is conditioned on; None for the
        generators fed a latent ``z``.
    """

    real: torch.Tensor
    cond: torch.Tensor | None = None

    def to(self, device: torch.device) -> "TrainData":
        return TrainData(self.real.to(device), None if self.cond is None else self.cond.to(device))


def _as_batch(fields: np.ndarray) -> torch.Tensor:
    """(N, R, R, R) array -> (N, 1, R, R, R) float32 tensor."""
    return torch.from_numpy(np.ascontiguousarray(fields, dtype=np.float32)).unsqueeze(1)


def scaled_sdf_data(fields: np.ndarray, profile: Profile) -> TrainData:
    """LFG: the SDF scaled to the tanh range, ``clip(sdf / truncation, -1, 1)``."""
    return TrainData(_as_batch(scale_sdf(fields, profile.data.truncation)))


def frequency_pair_data(fields: np.ndarray, profile: Profile) -> TrainData:
    """HFG: pairs ``(lowpass(s), s - lowpass(s))`` of the scaled SDF ``s``, computed once."""
    s = np.asarray(scale_sdf(fields, profile.data.truncation), dtype=np.float32)  # (N, R, R, R)
    low, high = np.empty_like(s), np.empty_like(s)
    for i in range(0, len(s), _SPLIT_CHUNK):
        chunk = slice(i, i + _SPLIT_CHUNK)
        low[chunk], high[chunk] = split(s[chunk], profile.spectral.cutoff, mask=profile.spectral.mask)
    return TrainData(real=_as_batch(high), cond=_as_batch(low))


def occupancy_data(fields: np.ndarray, profile: Profile) -> TrainData:
    """Voxel baseline: occupancy, 1 inside (``sdf > 0``, the grid's sign convention), else 0."""
    return TrainData(_as_batch((np.asarray(fields) > 0).astype(np.float32)))


def _no_l1(profile: Profile) -> float:
    return 0.0


@dataclass(frozen=True)
class KindSpec:
    """What distinguishes one model's training from another's; the loop is shared.

    Attributes
    ----------
    make_data : raw SDF fields (N, R, R, R) float32 -> :class:`TrainData`.
    z_dim : latent size of a generator fed ``z``; None for the conditional HFG, which is fed
        :attr:`TrainData.cond` and whose discriminator scores ``(cond, x)`` pairs.
    l1_lambda : weight of ``mean |G(cond) - real|`` in the generator loss.
    """

    make_data: Callable[[np.ndarray, Profile], TrainData]
    z_dim: Callable[[Profile], int] | None
    l1_lambda: Callable[[Profile], float] = _no_l1


#: The three trainable models.
KINDS: dict[str, KindSpec] = {
    "lfg": KindSpec(scaled_sdf_data, z_dim=lambda p: p.lfg.z_dim),
    "hfg": KindSpec(frequency_pair_data, z_dim=None, l1_lambda=lambda p: p.train.l1_lambda),
    "voxel": KindSpec(occupancy_data, z_dim=lambda p: p.voxel.z_dim),
}


# --------------------------------------------------------------------------- losses, skip rule
def gan_loss(logits: torch.Tensor, real: bool) -> torch.Tensor:
    """Binary cross-entropy on logits against an all-real (1) or all-fake (0) target.

    ``BCE(l, 1) = log(1 + exp(-l))`` and ``BCE(l, 0) = log(1 + exp(l))``, averaged over every
    element (samples, or samples x patches).
    """
    target = torch.ones_like(logits) if real else torch.zeros_like(logits)
    return F.binary_cross_entropy_with_logits(logits, target)


def _correct(real_logits: torch.Tensor, fake_logits: torch.Tensor) -> tuple[torch.Tensor, int]:
    """Right decisions (real > 0, fake < 0) and the number of decisions."""
    correct = (real_logits > 0).sum() + (fake_logits < 0).sum()
    return correct, real_logits.numel() + fake_logits.numel()


def discriminator_accuracy(real_logits: torch.Tensor, fake_logits: torch.Tensor) -> float:
    """Fraction of right decisions: real scored ``> 0`` and fake scored ``< 0``.

    Parameters
    ----------
    real_logits, fake_logits : (B,) logits, or (B, 1, r, r, r) patch logits (each patch one
        decision, so the accuracy is patch-averaged).
    """
    correct, total = _correct(real_logits, fake_logits)
    return float(correct) / total


@dataclass
class SkipRule:
    """Skip the discriminator step while its accuracy on the previous batch exceeds ``threshold``.

    ``prev_accuracy`` starts at 0, so the first step trains the discriminator.
    """

    threshold: float
    prev_accuracy: float = 0.0
    skipped: int = 0
    steps: int = 0

    def skip_now(self) -> bool:
        return self.prev_accuracy > self.threshold

    def record(self, accuracy: float, skipped: bool) -> None:
        self.prev_accuracy = float(accuracy)
        self.skipped += int(skipped)
        self.steps += 1

    @property
    def rate(self) -> float:
        """Fraction of steps so far whose discriminator update was skipped."""
        return self.skipped / self.steps if self.steps else 0.0

    def state_dict(self) -> dict[str, Any]:
        return {"prev_accuracy": self.prev_accuracy, "skipped": self.skipped, "steps": self.steps}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.prev_accuracy = float(state["prev_accuracy"])
        self.skipped = int(state["skipped"])
        self.steps = int(state["steps"])


class EpochSampler:
    """Indices of global batches: consecutive slices of a fresh random permutation per epoch.

    A batch may straddle two epochs; every sample is seen once per epoch. The state (the
    generator, the current permutation and the position in it) is checkpointed.
    """

    def __init__(self, n: int, generator: torch.Generator) -> None:
        if n < 1:
            raise ValueError("no training samples")
        self.n, self.generator = n, generator
        self.perm = torch.randperm(n, generator=generator)
        self.cursor, self.epoch = 0, 0

    def take(self, k: int) -> torch.Tensor:
        """The next ``k`` indices, (k,) int64."""
        parts = []
        while k > 0:
            if self.cursor == self.n:
                self.perm = torch.randperm(self.n, generator=self.generator)
                self.cursor, self.epoch = 0, self.epoch + 1
            m = min(k, self.n - self.cursor)
            parts.append(self.perm[self.cursor : self.cursor + m])
            self.cursor, k = self.cursor + m, k - m
        return torch.cat(parts)

    def state_dict(self) -> dict[str, Any]:
        return {"generator": self.generator.get_state(), "perm": self.perm.clone(), "cursor": self.cursor,
                "epoch": self.epoch}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        if len(state["perm"]) != self.n:
            raise CheckpointError(f"data order was saved for {len(state['perm'])} samples, this dataset has {self.n}")
        self.generator.set_state(state["generator"])
        self.perm, self.cursor, self.epoch = state["perm"].clone(), int(state["cursor"]), int(state["epoch"])


# --------------------------------------------------------------------------- one training step
@dataclass(frozen=True)
class StepStats:
    """What one step reports (averaged over ranks). ``loss_g`` includes ``lambda * loss_l1``;
    ``seconds`` is the cumulative training time of the run, resumed segments included."""

    step: int
    loss_d: float
    loss_g: float
    loss_l1: float
    d_acc: float
    d_skipped: bool
    skip_rate: float
    seconds: float

    @property
    def finite(self) -> bool:
        return all(math.isfinite(v) for v in (self.loss_d, self.loss_g, self.loss_l1))

    def row(self) -> list[str]:
        return [str(self.step), *(f"{v:.6g}" for v in (self.loss_d, self.loss_g, self.loss_l1, self.d_acc)),
                str(int(self.d_skipped)), f"{self.skip_rate:.6g}", f"{self.seconds:.3f}"]


@dataclass(frozen=True)
class DistContext:
    """This process's place in a (possibly single-process) run."""

    device: torch.device
    rank: int = 0
    world_size: int = 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


@contextlib.contextmanager
def _frozen(module: nn.Module) -> Iterator[None]:
    """Parameters built into the graph here need no gradient: backward through ``module``
    then computes only the gradient with respect to its input."""
    flags = [p.requires_grad for p in module.parameters()]
    module.requires_grad_(False)
    try:
        yield
    finally:
        for p, flag in zip(module.parameters(), flags):
            p.requires_grad_(flag)


class Trainer:
    """The shared GAN loop state: networks, optimisers, data order, latent RNG, skip rule.

    Parameters
    ----------
    spec : the model's :class:`KindSpec`.
    generator, discriminator : the networks (moved to ``ctx.device`` here).
    data : the training tensors (moved to ``ctx.device`` here).
    profile : supplies :class:`~paper_repro.config.TrainConfig` and the latent size.
    seed : seeds the data order and the latent draws (see :func:`run_seed`).
    ctx : device, rank and world size; DDP wraps the networks when ``world_size > 1``.
    """

    def __init__(self, spec: KindSpec, generator: nn.Module, discriminator: nn.Module, data: TrainData,
                 profile: Profile, *, seed: int, ctx: DistContext | None = None) -> None:
        self.ctx = ctx or DistContext(torch.device("cpu"))
        tc = profile.train
        if tc.batch_size % self.ctx.world_size:
            raise ConfigError(f"train.batch_size {tc.batch_size} is not divisible by {self.ctx.world_size} processes")
        if (spec.z_dim is None) != (data.cond is not None):
            raise ValueError("a conditional generator needs TrainData.cond, a latent one must not have it")
        device = self.ctx.device
        self.G, self.D = generator.to(device), discriminator.to(device)
        self.data = data.to(device)
        self.batch_size = tc.batch_size
        self.z_dim = None if spec.z_dim is None else spec.z_dim(profile)
        self.l1_lambda = float(spec.l1_lambda(profile))
        fused = device.type == "cuda"
        self.opt_g = torch.optim.Adam(self.G.parameters(), lr=tc.lr_g, betas=(tc.beta1, tc.beta2), fused=fused)
        self.opt_d = torch.optim.Adam(self.D.parameters(), lr=tc.lr_d, betas=(tc.beta1, tc.beta2), fused=fused)
        self.sampler = EpochSampler(len(self.data.real), torch.Generator().manual_seed(seed + 1))
        self.z_generator = torch.Generator().manual_seed(seed + 2)
        self.skip = SkipRule(tc.d_skip_accuracy)
        self.step = 0
        self.seconds = 0.0
        if self.ctx.world_size > 1:
            ids = [device] if device.type == "cuda" else None
            self._g_train: nn.Module = DistributedDataParallel(self.G, device_ids=ids)
            self._d_train: nn.Module = DistributedDataParallel(self.D, device_ids=ids)
        else:
            self._g_train, self._d_train = self.G, self.D

    def _score(self, d: nn.Module, cond: torch.Tensor | None, x: torch.Tensor) -> torch.Tensor:
        """Discriminator logits of samples ``x``, or of pairs ``(cond, x)`` for the HFG."""
        return d(x) if cond is None else d(cond, x)

    def _next_batch(self) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """This rank's shard of the next global batch: (real, cond, z), each (b, ...)."""
        shard = slice(self.ctx.rank, None, self.ctx.world_size)
        idx = self.sampler.take(self.batch_size)[shard].to(self.ctx.device)
        real = self.data.real.index_select(0, idx)  # (b, 1, R, R, R)
        if self.data.cond is not None:
            return real, self.data.cond.index_select(0, idx), None
        z = sample_z(self.batch_size, self.z_dim, generator=self.z_generator)[shard]  # (b, z_dim)
        return real, None, z.to(self.ctx.device)

    def train_step(self) -> StepStats:
        """One discriminator update (unless skipped) and one generator update.

        Raises
        ------
        TrainingDiverged
            when a loss is not finite. The networks then hold the diverged state; nothing
            has been written.
        """
        t0 = time.perf_counter()
        real, cond, z = self._next_batch()
        fake = self._g_train(z if cond is None else cond)  # (b, 1, R, R, R)
        skip = self.skip.skip_now()
        if skip:
            # D is not trained: score real without a graph, and score fake once, with D frozen,
            # for both the accuracy and the generator's loss.
            with torch.no_grad():
                real_logits = self._score(self.D, cond, real)
            with _frozen(self.D):
                gen_logits = self._score(self.D, cond, fake)
            fake_logits = gen_logits.detach()
            loss_d = gan_loss(real_logits, True) + gan_loss(fake_logits, False)
        else:
            real_logits = self._score(self._d_train, cond, real)
            fake_logits = self._score(self._d_train, cond, fake.detach())
            loss_d = gan_loss(real_logits, True) + gan_loss(fake_logits, False)
            self.opt_d.zero_grad(set_to_none=True)
            loss_d.backward()
            self.opt_d.step()
            with _frozen(self.D):  # the generator's score comes from the updated D
                gen_logits = self._score(self.D, cond, fake)
        # Non-saturating generator loss on the generated sample or pair (see module docstring).
        loss_adv = gan_loss(gen_logits, True)
        loss_l1 = F.l1_loss(fake, real) if cond is not None else torch.zeros((), device=fake.device)
        loss_g = loss_adv + self.l1_lambda * loss_l1
        self.opt_g.zero_grad(set_to_none=True)
        loss_g.backward()
        self.opt_g.step()

        correct, total = _correct(real_logits.detach(), fake_logits)
        values = torch.stack([loss_d.detach(), loss_g.detach(), loss_l1.detach(), correct.to(loss_d.dtype)])
        values = values.double()
        if self.ctx.world_size > 1:
            dist.all_reduce(values)
            values[:3] /= self.ctx.world_size
            total *= self.ctx.world_size
        loss_d_v, loss_g_v, loss_l1_v, correct_v = values.tolist()
        accuracy = correct_v / total
        self.skip.record(accuracy, skip)
        self.step += 1
        self.seconds += time.perf_counter() - t0
        stats = StepStats(self.step, loss_d_v, loss_g_v, loss_l1_v, accuracy, skip, self.skip.rate, self.seconds)
        if not stats.finite:
            raise TrainingDiverged(
                f"training diverged at step {self.step}: loss_d={loss_d_v}, loss_g={loss_g_v}, "
                f"loss_l1={loss_l1_v}", stats
            )
        return stats

    # ----------------------------------------------------------------------- state
    def fingerprints(self) -> list[str]:
        """Parameter hash of G and D on every rank (a collective call under DDP)."""
        mine = state_fingerprint(self.G) + ":" + state_fingerprint(self.D)
        if self.ctx.world_size == 1:
            return [mine]
        out: list[Any] = [None] * self.ctx.world_size
        dist.all_gather_object(out, mine)
        return out

    def state_dict(self) -> dict[str, Any]:
        """Everything that determines the rest of the run (see :mod:`paper_repro.checkpoint`)."""
        return {
            "step": self.step,
            "generator": self.G.state_dict(),
            "discriminator": self.D.state_dict(),
            "optimizer_g": self.opt_g.state_dict(),
            "optimizer_d": self.opt_d.state_dict(),
            "rng": capture_rng({"z": self.z_generator}),
            "sampler": self.sampler.state_dict(),
            "skip": self.skip.state_dict(),
            "seconds": self.seconds,
        }

    def load_state_dict(self, state: Mapping[str, Any], path: str | os.PathLike = "<state>") -> None:
        """Restore :meth:`state_dict` output (wrong shapes raise :class:`CheckpointError`)."""
        load_module_state(self.G, state["generator"], path, "generator")
        load_module_state(self.D, state["discriminator"], path, "discriminator")
        try:
            self.opt_g.load_state_dict(state["optimizer_g"])
            self.opt_d.load_state_dict(state["optimizer_d"])
        except (ValueError, KeyError, RuntimeError) as exc:
            raise CheckpointError(f"{path}: optimizer state does not fit the networks: {exc}") from None
        restore_rng(state["rng"], {"z": self.z_generator})
        self.sampler.load_state_dict(state["sampler"])
        self.skip.load_state_dict(state["skip"])
        self.step = int(state["step"])
        self.seconds = float(state.get("seconds", 0.0))


# --------------------------------------------------------------------------- run bookkeeping
class RunLog:
    """``log.csv`` (line-buffered; rows after ``start_step`` from a killed run are dropped
    on resume), optional TensorBoard, and a tqdm bar. Inert on ranks other than 0."""

    def __init__(self, out_dir: Path, start_step: int, total: int, desc: str, *, enabled: bool,
                 progress: bool) -> None:
        self._fh = None
        self._writer = None
        self._tb = None
        self._bar = tqdm(total=total, initial=start_step, desc=desc, disable=not (enabled and progress),
                         dynamic_ncols=True)
        if not enabled:
            return
        path = out_dir / LOG_NAME
        kept = self._rows_through(path, start_step)
        atomic_write_text(path, "".join(",".join(r) + "\n" for r in [list(LOG_COLUMNS), *kept]))
        self._fh = open(path, "a", buffering=1, newline="")
        self._writer = csv.writer(self._fh, lineterminator="\n")
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            return
        self._tb = SummaryWriter(str(out_dir / TENSORBOARD_DIR), purge_step=start_step + 1)

    @staticmethod
    def _rows_through(path: Path, step: int) -> list[list[str]]:
        if not path.is_file():
            return []
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        return [r for r in rows[1:] if r and r[0].isdigit() and int(r[0]) <= step]

    def write(self, stats: StepStats) -> None:
        self._bar.set_postfix(d=f"{stats.loss_d:.3f}", g=f"{stats.loss_g:.3f}", acc=f"{stats.d_acc:.2f}",
                              skip=f"{stats.skip_rate:.2f}", refresh=False)
        if self._writer is not None:
            self._writer.writerow(stats.row())
        if self._tb is not None:
            for name in LOG_COLUMNS[1:-1]:
                self._tb.add_scalar(f"train/{name}", float(getattr(stats, name)), stats.step)

    def advance(self) -> None:
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()
        if self._fh is not None:
            self._fh.close()
        if self._tb is not None:
            self._tb.close()


@dataclass(frozen=True)
class TrainResult:
    """Outcome of :func:`train`.

    ``last`` is the final step's :class:`StepStats` (None when nothing was left to train).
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


def resolve_device(device: str | torch.device | None) -> torch.device:
    """``device``, or CUDA when present and the CPU otherwise."""
    if device is None:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


@contextlib.contextmanager
def _distributed(device: str | torch.device | None) -> Iterator[DistContext]:
    """Join the process group when launched by ``torchrun`` (``WORLD_SIZE`` > 1)."""
    dev = resolve_device(device)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        yield DistContext(dev)
        return
    if dev.type == "cuda":
        dev = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
        torch.cuda.set_device(dev)
    created = not dist.is_initialized()
    if created:
        dist.init_process_group("nccl" if dev.type == "cuda" else "gloo")
    try:
        yield DistContext(dev, dist.get_rank(), dist.get_world_size())
    finally:
        if created:
            dist.destroy_process_group()


def _barrier(ctx: DistContext) -> None:
    if ctx.world_size > 1:
        dist.barrier()


def _resolve_profile(profile: Profile | str | os.PathLike, steps: int | None) -> Profile:
    if not isinstance(profile, Profile):
        profile = load_profile(profile)
    if steps is not None:
        if steps < 0:
            raise ConfigError(f"steps must be >= 0, got {steps}")
        profile = dataclasses.replace(profile, train=dataclasses.replace(profile.train, steps=int(steps)))
    return profile


def _write_config(path: Path, profile: Profile, header: Mapping[str, Any]) -> None:
    comments = "".join(f"# {k}: {v}\n" for k, v in header.items())
    atomic_write_text(path, comments + yaml.safe_dump(profile_to_dict(profile), sort_keys=False))


def train_on_arrays(kind: str, profile: Profile | str, fields: np.ndarray, out_dir: str | os.PathLike, *,
                    category: str = "", manifest_hash: str = "", device: str | torch.device | None = None,
                    resume: bool = False, steps: int | None = None, progress: bool = True,
                    overwrite: bool = False, deterministic: bool = False) -> TrainResult:
    """Train one model on SDF fields held in memory (what :func:`train` calls after loading).

    Parameters
    ----------
    kind : a key of :data:`KINDS`.
    profile : a :class:`~paper_repro.config.Profile` or a profile name / YAML path.
    fields : (N, R, R, R) float32 raw signed distances (positive inside), ``R =
        profile.data.resolution``, in the frame of :mod:`paper_repro.grid`.
    out_dir : the run folder (checkpoint, exported weights, config, log).
    category, manifest_hash : recorded in the checkpoint; the class also seeds the run.
    device : None for CUDA when present, else the CPU; under ``torchrun`` on CUDA each rank
        takes ``cuda:LOCAL_RANK``.
    resume : continue from ``out_dir/checkpoint.pt`` (bit-identical to an uninterrupted run on
        the same machine); without a checkpoint the run starts at step 0.
    steps : overrides ``profile.train.steps`` (the number of generator updates to reach).
    progress : show a tqdm bar.
    overwrite : start afresh even though ``out_dir`` holds a checkpoint.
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
    FileExistsError
        ``out_dir`` holds a checkpoint and neither ``resume`` nor ``overwrite`` is given.
    """
    spec = KINDS.get(kind)
    if spec is None:
        raise ValueError(f"unknown model kind {kind!r} (known: {', '.join(KINDS)})")
    profile = _resolve_profile(profile, steps)
    fields = np.asarray(fields, dtype=np.float32)
    r = profile.data.resolution
    if fields.ndim != 4 or fields.shape[1:] != (r, r, r) or len(fields) == 0:
        raise ValueError(f"expected fields (N > 0, {r}, {r}, {r}) for profile {profile.name!r}, got {fields.shape}")
    with _distributed(device) as ctx:
        return _train(spec, kind, profile, fields, Path(out_dir), ctx, category=category,
                      manifest_hash=manifest_hash, resume=resume, progress=progress, overwrite=overwrite,
                      deterministic=deterministic)


def _train(spec: KindSpec, kind: str, profile: Profile, fields: np.ndarray, out_dir: Path, ctx: DistContext, *,
           category: str, manifest_hash: str, resume: bool, progress: bool, overwrite: bool,
           deterministic: bool) -> TrainResult:
    tc = profile.train
    if tc.num_threads > 0:
        torch.set_num_threads(tc.num_threads)
    if deterministic:
        torch.use_deterministic_algorithms(True, warn_only=True)
    if ctx.device.type == "cuda":
        torch.backends.cudnn.benchmark = not deterministic
    ckpt_path = out_dir / CHECKPOINT_NAME
    state = None
    if ckpt_path.exists() and resume:
        state = load_checkpoint(ckpt_path, kind=kind)
        check_resumable(state, profile_to_dict(profile), ckpt_path)
        for key, now in (("category", category), ("manifest_hash", manifest_hash)):
            if state[key] != now:
                raise CheckpointError(f"{ckpt_path}: trained with {key} {state[key]!r}, not {now!r}")
    elif ckpt_path.exists() and not overwrite:
        raise FileExistsError(f"{ckpt_path} exists: pass resume=True (--resume) to continue it, "
                              f"or overwrite=True (--overwrite) to start afresh")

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
        _write_config(out_dir / CONFIG_NAME, profile, meta)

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
    _barrier(ctx)
    return TrainResult(kind, category, out_dir, ckpt_path, weights, trainer.step, start, last,
                       trainer.skip.rate, trainer.seconds)


def train(kind: str, profile: Profile | str, category: str, out_dir: str | os.PathLike | None = None, *,
          device: str | torch.device | None = None, resume: bool = False,
          dataset_dir: str | os.PathLike | None = None, data_root: str | os.PathLike | None = None,
          steps: int | None = None, progress: bool = True, overwrite: bool = False,
          deterministic: bool = False) -> TrainResult:
    """Train the LFG, the HFG or the voxel baseline on one class of the built dataset.

    Parameters
    ----------
    kind : ``"lfg"``, ``"hfg"`` or ``"voxel"``.
    profile : a :class:`~paper_repro.config.Profile` or a profile name (``smoke``, ``cpu``,
        ``paper``) or YAML path.
    category : shape class, one of :data:`~paper_repro.config.CATEGORIES`.
    out_dir : the run folder; default :func:`paper_repro.paths.run_dir`
        (``<build>/runs/<profile>/<class>/<kind>``, outside git).
    dataset_dir : a built dataset folder; default: built if missing by
        :func:`paper_repro.data.build.ensure_dataset` under ``data_root`` (rank 0 builds,
        the other ranks wait).
    device, resume, steps, progress, overwrite, deterministic : as :func:`train_on_arrays`.

    Returns
    -------
    TrainResult
    """
    profile = _resolve_profile(profile, steps)
    if out_dir is None:
        out_dir = run_dir(profile.name, category, kind)
    with _distributed(device) as ctx:
        if dataset_dir is None:
            if not ctx.is_main:
                _barrier(ctx)  # rank 0 builds first; the others then find it built
            dataset_dir = ensure_dataset(profile, [category], root=data_root, progress=progress and ctx.is_main)
            if ctx.is_main:
                _barrier(ctx)
        dataset_dir = Path(dataset_dir)
        fields = load_split(dataset_dir, category, "train")
        manifest_hash = load_manifest(dataset_dir, category)["manifest_hash"]
        return train_on_arrays(kind, profile, fields, out_dir, category=category, manifest_hash=manifest_hash,
                               device=ctx.device, resume=resume, progress=progress, overwrite=overwrite,
                               deterministic=deterministic)


# --------------------------------------------------------------------------- command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``paper-repro train lfg|hfg|voxel --profile cpu --class chair --out DIR ...``."""
    parser.add_argument("kind", choices=list(KINDS), help="which model to train")
    parser.add_argument("--profile", default="cpu", help="profile name (smoke, cpu, paper) or YAML path")
    parser.add_argument("--class", dest="category", default="chair", choices=CATEGORIES, help="shape class")
    parser.add_argument("--out", type=Path, default=None,
                        help="run folder (default: build/runs/<profile>/<class>/<kind>)")
    parser.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")
    parser.add_argument("--overwrite", action="store_true", help="start afresh over an existing checkpoint")
    parser.add_argument("--steps", type=int, default=None, help="generator updates to reach (default: profile)")
    parser.add_argument("--device", default=None, help="torch device (default: cuda when present, else cpu)")
    parser.add_argument("--data-root", type=Path, default=None, help="root of built datasets (default: data/)")
    parser.add_argument("--dataset-dir", type=Path, default=None, help="a built dataset folder to use as is")
    parser.add_argument("--deterministic", action="store_true", help="torch.use_deterministic_algorithms")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_cli(args: argparse.Namespace) -> int:
    """Run :func:`train` from parsed arguments; errors become a message and exit status 1."""
    try:
        result = train(args.kind, args.profile, args.category, args.out, device=args.device, resume=args.resume,
                       dataset_dir=args.dataset_dir, data_root=args.data_root, steps=args.steps,
                       progress=not args.no_progress, overwrite=args.overwrite, deterministic=args.deterministic)
    except (CheckpointError, TrainingDiverged, ConfigError, FileExistsError) as exc:
        print(f"paper-repro train: error: {exc}", file=sys.stderr)
        return 1
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"{result.kind} {result.category}: step {result.step}, skip rate {result.skip_rate:.2f}, "
              f"{result.seconds:.1f} s -> {result.checkpoint}")
    return 0
