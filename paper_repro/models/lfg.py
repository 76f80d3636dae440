"""The Low-Frequency Generator and its discriminator (paper Sec. 4.1, Fig. 1).

DCGAN / 3D-GAN style: a latent ``z ~ U[-1, 1]^200`` is projected to ``512 x 4^3`` and
up-sampled by four stride-2 up-convolutions (kernel 5) to a ``64^3`` field in ``[-1, 1]``
(tanh), the scaled SDF of :class:`paper_repro.config.DataConfig`. The discriminator mirrors
it with stride-2 convolutions and LeakyReLU(0.2) and returns one logit per sample (no
sigmoid: training uses BCE-with-logits).
"""

from __future__ import annotations

from typing import Callable

import torch
import torch.nn as nn

from ..config import GeneratorConfig
from .blocks import down_block, init_weights, up_block, up_conv

__all__ = ["LFGenerator", "LFDiscriminator", "sample_z"]

#: Spatial size of the first (projected) feature map.
BASE_SIZE = 4


def sample_z(
    n: int,
    z_dim: int,
    *,
    seed: int | None = None,
    generator: torch.Generator | None = None,
    device: torch.device | str = "cpu",
) -> torch.Tensor:
    """Latent vectors ``z ~ U[-1, 1]`` (paper Sec. 4.1).

    Parameters
    ----------
    n, z_dim : how many vectors, and their length (paper: 200).
    seed : seed of a fresh CPU generator, so the same seed gives the same ``z`` on any device.
    generator : a ``torch.Generator`` to draw from instead (CPU); not with ``seed``.
        With neither, torch's global RNG is used.
    device : where the result is put.

    Returns
    -------
    (n, z_dim) float32 tensor on ``device``.
    """
    if seed is not None and generator is not None:
        raise ValueError("give seed or generator, not both")
    if seed is not None:
        generator = torch.Generator().manual_seed(int(seed))
    z = torch.rand(n, z_dim, generator=generator, dtype=torch.float32) * 2.0 - 1.0
    return z.to(device)


class LFGenerator(nn.Module):
    """``z (B, z_dim) -> field (B, 1, R, R, R)``, ``R = 4 * 2 ** len(cfg.channels)``.

    Linear ``z_dim -> channels[0] * 4^3`` (no bias: BatchNorm follows; likewise every
    convolution before a BatchNorm) + BatchNorm + ReLU, then one stride-2 up-convolution
    per entry of ``cfg.channels``: to the next width with BatchNorm + ReLU, the last one to a
    single channel followed by ``out_activation`` (tanh for the SDF; sigmoid in
    :class:`~paper_repro.models.voxel.VoxelGenerator`).

    Parameters
    ----------
    cfg : widths, latent size and kernel (paper: 200, (512, 256, 128, 64), 5).
    out_activation : factory of the output non-linearity, e.g. ``nn.Tanh`` (default).
    """

    def __init__(
        self,
        cfg: GeneratorConfig,
        out_activation: Callable[[], nn.Module] = nn.Tanh,
    ) -> None:
        super().__init__()
        self.cfg = cfg
        c, k = cfg.channels, cfg.kernel_size
        self.project = nn.Linear(cfg.z_dim, c[0] * BASE_SIZE**3, bias=False)
        self.project_norm = nn.Sequential(nn.BatchNorm3d(c[0]), nn.ReLU(inplace=True))
        self.ups = nn.Sequential(*(up_block(c[i], c[i + 1], k) for i in range(len(c) - 1)))
        self.out = nn.Sequential(up_conv(c[-1], 1, k), out_activation())
        self.apply(init_weights)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """``z`` (B, z_dim) -> (B, 1, R, R, R)."""
        b = z.shape[0]
        x = self.project(z).view(b, self.cfg.channels[0], BASE_SIZE, BASE_SIZE, BASE_SIZE)
        x = self.project_norm(x)  # (B, c0, 4, 4, 4)
        x = self.ups(x)  # (B, c[-1], R/2, R/2, R/2)
        return self.out(x)  # (B, 1, R, R, R)


class LFDiscriminator(nn.Module):
    """``field (B, 1, R, R, R) -> logits (B,)``: the mirror of :class:`LFGenerator`.

    Stride-2 convolutions ``1 -> channels[-1] -> ... -> channels[0]`` with LeakyReLU(0.2),
    BatchNorm on all but the first (DCGAN), reaching ``channels[0] x 4^3``; then a Linear to
    one logit. Raw logits, no sigmoid.
    """

    def __init__(self, cfg: GeneratorConfig) -> None:
        super().__init__()
        self.cfg = cfg
        widths = (1,) + tuple(reversed(cfg.channels))  # 1, 64, 128, 256, 512
        self.downs = nn.Sequential(
            *(down_block(widths[i], widths[i + 1], cfg.kernel_size, norm=i > 0) for i in range(len(widths) - 1))
        )
        self.logit = nn.Linear(cfg.channels[0] * BASE_SIZE**3, 1)
        self.apply(init_weights)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` (B, 1, R, R, R) -> (B,) logits."""
        r = self.cfg.resolution
        if x.dim() != 5 or tuple(x.shape[1:]) != (1, r, r, r):
            raise ValueError(f"expected fields (B, 1, {r}, {r}, {r}), got {tuple(x.shape)}")
        h = self.downs(x)  # (B, c0, 4, 4, 4)
        return self.logit(h.flatten(1)).squeeze(1)  # (B,)
