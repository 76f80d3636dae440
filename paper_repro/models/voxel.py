"""The voxel 3D-GAN baseline (Wu et al. 2016), for the paper's collage comparison (Fig. 3).

The same up-convolution generator as the LFG, ending in a sigmoid occupancy in ``[0, 1]``
instead of a tanh SDF, trained on the occupancy of the same shapes. Its discriminator is
:class:`~paper_repro.models.lfg.LFDiscriminator` unchanged. Wu et al. used kernel 4, the
profiles' default for ``voxel``.
"""

from __future__ import annotations

import torch.nn as nn

from ..config import GeneratorConfig
from .lfg import LFGenerator

__all__ = ["VoxelGenerator"]


class VoxelGenerator(LFGenerator):
    """``z (B, z_dim) -> occupancy (B, 1, R, R, R)`` in ``[0, 1]``: an LFG with a sigmoid output."""

    def __init__(self, cfg: GeneratorConfig) -> None:
        super().__init__(cfg, out_activation=nn.Sigmoid)
