"""One step of the adversarial training, the same for the LFG, the HFG and the voxel baseline.

:class:`Trainer` holds the networks, the optimisers, the data order, the latent RNG and the
discriminator-skip state, and runs :meth:`Trainer.train_step`; what differs between the models
comes from their :class:`~paper_repro.training.kinds.KindSpec`.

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

Stabilisers (:class:`~paper_repro.config.TrainConfig`, off by default; the voxel baseline may
use them, see ``voxel_train``): *instance noise* adds ``N(0, sigma_t^2)`` to every sample the
discriminator scores, real and generated, in its own step and in the generator's, with
``sigma_t = instance_noise * max(0, 1 - t / steps)`` (drawn from the run's own seeded
generator, checkpointed); *label smoothing* sets the real target of the discriminator's loss
to ``1 - label_smoothing``. The accuracy that drives skipping is measured on the noisy inputs.

Weight averaging (:attr:`~paper_repro.config.TrainConfig.ema_decay`, off by default; the paper
does not average): an exponential moving average of the generator's weights (Karras et al.
2018, Yazici et al. 2019), updated after every generator step as
``ema <- d_t ema + (1 - d_t) G`` with ``d_t = min(ema_decay, (1 + t) / (10 + t))`` (the
warm-up keeps early averages from clinging to the initialisation). BatchNorm's running
statistics are averaged the same way. The average never feeds back into training: the same
seed gives the same ``G`` with it or without it. It is checkpointed, and what is sampled and
exported when it is on (:class:`EMA`).

Multi-process training (launched by ``torchrun``, see :mod:`paper_repro.training.devices`):
each process holds a replica wrapped in ``DistributedDataParallel`` and takes a disjoint shard
``batch[rank::world_size]`` of each global batch of ``train.batch_size`` samples, so gradients
average over the global batch. BatchNorm is *not* synchronised (no ``SyncBatchNorm``, which is
CUDA-only): each process normalises over its own shard, and DDP broadcasts rank 0's running
statistics. Batch statistics therefore come from ``batch_size / world_size`` samples; keep
that at 8 or more. The accuracy that drives skipping is reduced over all ranks so every rank
takes the same decision, and :meth:`Trainer.fingerprints` lets every checkpoint check that the
ranks' parameters agree.
"""

from __future__ import annotations

import contextlib
import copy
import math
import os
import time
from dataclasses import dataclass
from typing import Any, Iterator, Mapping

import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch import nn
from torch.nn.parallel import DistributedDataParallel

from ..config import ConfigError, Profile
from ..models.lfg import sample_z
from .checkpoint import CheckpointError, capture_rng, load_module_state, restore_rng, state_fingerprint
from .devices import DistContext
from .kinds import KindSpec, TrainData

__all__ = [
    "TrainingDiverged",
    "gan_loss",
    "discriminator_accuracy",
    "SkipRule",
    "EpochSampler",
    "StepStats",
    "EMA",
    "Trainer",
]


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite; the run stopped and kept its last good checkpoint."""

    def __init__(self, message: str, stats: "StepStats | None" = None) -> None:
        super().__init__(message)
        self.stats = stats


# --------------------------------------------------------------------------- losses, skip rule
def gan_loss(logits: torch.Tensor, real: bool, smoothing: float = 0.0) -> torch.Tensor:
    """Binary cross-entropy on logits against an all-real (1) or all-fake (0) target.

    ``BCE(l, 1) = log(1 + exp(-l))`` and ``BCE(l, 0) = log(1 + exp(l))``, averaged over every
    element (samples, or samples x patches). ``smoothing`` lowers the real target to
    ``1 - smoothing`` (one-sided label smoothing; the discriminator's loss only).
    """
    target = torch.full_like(logits, 1.0 - smoothing) if real else torch.zeros_like(logits)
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


class EMA:
    """An exponential moving average of a module's floating state (parameters and buffers).

    Parameters
    ----------
    module : the network whose weights are averaged (a deep copy is kept, in eval mode).
    decay : the largest per-step decay ``d`` in ``(0, 1)``; step ``t`` uses
        ``min(d, (1 + t) / (10 + t))``.
    """

    def __init__(self, module: nn.Module, decay: float) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"ema decay must be in (0, 1), got {decay}")
        self.decay = float(decay)
        self.module = copy.deepcopy(module).eval().requires_grad_(False)
        self.updates = 0

    @torch.no_grad()
    def update(self, module: nn.Module) -> None:
        """Move the average towards ``module``'s current state; integer buffers are copied."""
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))
        mine = self.module.state_dict()
        for name, value in module.state_dict().items():
            if value.is_floating_point():
                mine[name].lerp_(value.detach(), 1.0 - d)
            else:
                mine[name].copy_(value)
        self.updates += 1

    def state_dict(self) -> dict[str, Any]:
        return {"weights": self.module.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: Mapping[str, Any], path: str | os.PathLike) -> None:
        load_module_state(self.module, state["weights"], path, "averaged generator")
        self.updates = int(state["updates"])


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
    spec : the model's :class:`~paper_repro.training.kinds.KindSpec`.
    generator, discriminator : the networks (moved to ``ctx.device`` here).
    data : the training tensors (moved to ``ctx.device`` here).
    profile : supplies :class:`~paper_repro.config.TrainConfig` and the latent size.
    seed : seeds the data order and the latent draws (see :func:`~paper_repro.training.loop.run_seed`).
    ctx : device, rank and world size; DDP wraps the networks when ``world_size > 1``.
    """

    def __init__(self, spec: KindSpec, generator: nn.Module, discriminator: nn.Module, data: TrainData,
                 profile: Profile, *, seed: int, ctx: DistContext | None = None) -> None:
        self.ctx = ctx or DistContext(torch.device("cpu"))
        tc = profile.train_for(spec.name)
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
        self.noise_generator = torch.Generator().manual_seed(seed + 3)
        self.instance_noise, self.label_smoothing, self.total_steps = tc.instance_noise, tc.label_smoothing, tc.steps
        self.skip = SkipRule(tc.d_skip_accuracy)
        self.ema = EMA(self.G, tc.ema_decay) if tc.ema_decay > 0 else None
        self.autocast_dtype = torch.bfloat16 if tc.precision == "bfloat16" else None
        self.step = 0
        self.seconds = 0.0
        if self.ctx.world_size > 1:
            ids = [device] if device.type == "cuda" else None
            self._g_train: nn.Module = DistributedDataParallel(self.G, device_ids=ids)
            self._d_train: nn.Module = DistributedDataParallel(self.D, device_ids=ids)
        else:
            self._g_train, self._d_train = self.G, self.D

    def _forward(self) -> contextlib.AbstractContextManager:
        """The context of every forward pass: bfloat16 autocast under ``train.precision:
        bfloat16``, else nothing."""
        if self.autocast_dtype is None:
            return contextlib.nullcontext()
        return torch.autocast(self.ctx.device.type, dtype=self.autocast_dtype)

    def _score(self, d: nn.Module, cond: torch.Tensor | None, x: torch.Tensor) -> torch.Tensor:
        """Discriminator logits (float32) of samples ``x``, or of pairs ``(cond, x)`` for the HFG."""
        with self._forward():
            logits = d(x) if cond is None else d(cond, x)
        return logits.float()

    def _noisy(self, x: torch.Tensor, sigma: float) -> torch.Tensor:
        """``x`` plus instance noise of standard deviation ``sigma`` (``x`` itself when 0)."""
        if sigma <= 0:
            return x
        noise = torch.randn(x.shape, generator=self.noise_generator, dtype=x.dtype)
        return x + sigma * noise.to(x.device)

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
        with self._forward():
            fake = self._g_train(z if cond is None else cond)  # (b, 1, R, R, R)
        fake = fake.float()
        sigma = self.instance_noise * max(0.0, 1.0 - self.step / self.total_steps)
        real_in, fake_in = self._noisy(real, sigma), self._noisy(fake, sigma)
        skip = self.skip.skip_now()
        if skip:
            # D is not trained: score real without a graph, and score fake once, with D frozen,
            # for both the accuracy and the generator's loss.
            with torch.no_grad():
                real_logits = self._score(self.D, cond, real_in)
            with _frozen(self.D):
                gen_logits = self._score(self.D, cond, fake_in)
            fake_logits = gen_logits.detach()
            loss_d = gan_loss(real_logits, True, self.label_smoothing) + gan_loss(fake_logits, False)
        else:
            real_logits = self._score(self._d_train, cond, real_in)
            fake_logits = self._score(self._d_train, cond, fake_in.detach())
            loss_d = gan_loss(real_logits, True, self.label_smoothing) + gan_loss(fake_logits, False)
            self.opt_d.zero_grad(set_to_none=True)
            loss_d.backward()
            self.opt_d.step()
            with _frozen(self.D):  # the generator's score comes from the updated D
                gen_logits = self._score(self.D, cond, fake_in)
        # Non-saturating generator loss on the generated sample or pair (see module docstring).
        loss_adv = gan_loss(gen_logits, True)
        loss_l1 = F.l1_loss(fake, real) if cond is not None else torch.zeros((), device=fake.device)
        loss_g = loss_adv + self.l1_lambda * loss_l1
        self.opt_g.zero_grad(set_to_none=True)
        loss_g.backward()
        self.opt_g.step()
        if self.ema is not None:
            self.ema.update(self.G)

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
    def _generators(self) -> dict[str, torch.Generator]:
        """The run's own random generators (latents; instance noise, drawn only when it is on,
        so runs without it keep the checkpoints they had)."""
        gens = {"z": self.z_generator}
        if self.instance_noise > 0:
            gens["noise"] = self.noise_generator
        return gens

    @property
    def sampling_generator(self) -> nn.Module:
        """The generator that is sampled and exported: the weight average when it is on, else ``G``."""
        return self.ema.module if self.ema is not None else self.G

    def fingerprints(self) -> list[str]:
        """Parameter hash of G and D on every rank (a collective call under DDP)."""
        mine = state_fingerprint(self.G) + ":" + state_fingerprint(self.D)
        if self.ctx.world_size == 1:
            return [mine]
        out: list[Any] = [None] * self.ctx.world_size
        dist.all_gather_object(out, mine)
        return out

    def state_dict(self) -> dict[str, Any]:
        """Everything that determines the rest of the run (see :mod:`paper_repro.training.checkpoint`)."""
        return {
            "step": self.step,
            "generator": self.G.state_dict(),
            "discriminator": self.D.state_dict(),
            "optimizer_g": self.opt_g.state_dict(),
            "optimizer_d": self.opt_d.state_dict(),
            "rng": capture_rng(self._generators()),
            "sampler": self.sampler.state_dict(),
            "skip": self.skip.state_dict(),
            "seconds": self.seconds,
            **({"generator_ema": self.ema.state_dict()} if self.ema is not None else {}),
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
        restore_rng(state["rng"], self._generators())
        self.sampler.load_state_dict(state["sampler"])
        self.skip.load_state_dict(state["skip"])
        if self.ema is not None:
            if "generator_ema" not in state:
                raise CheckpointError(f"{path}: has no weight average, but the profile asks for one (train.ema_decay)")
            self.ema.load_state_dict(state["generator_ema"], path)
        self.step = int(state["step"])
        self.seconds = float(state.get("seconds", 0.0))
