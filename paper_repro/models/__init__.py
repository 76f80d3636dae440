"""The networks: LFG (:mod:`.lfg`), HFG (:mod:`.hfg`) and the voxel baseline (:mod:`.voxel`).

:mod:`.blocks` holds the layers they share; :mod:`.build` gives each model kind
(:data:`paper_repro.kinds.KINDS`) its ``(generator, discriminator)`` classes (:data:`MODELS`,
:func:`build_models`); :mod:`.layers` records what a network does in one forward pass (its
layers, shapes, skip connections), which paper Figs. 1 and 2 draw.

Example
-------
>>> from paper_repro.config import load_profile
>>> g, d = build_models("lfg", load_profile("smoke"))
>>> g(sample_z(2, 16)).shape
torch.Size([2, 1, 16, 16, 16])
"""

from __future__ import annotations

from .blocks import GemmConvTranspose3d, down_block, init_weights, up_block
from .build import MODELS, build_models, count_parameters
from .hfg import HFGenerator, PatchDiscriminator
from .layers import (
    Layer,
    network_layers,
    receptive_field,
    record_layers,
    record_networks,
    shape_label,
    skip_connections,
)
from .lfg import LFDiscriminator, LFGenerator, sample_z
from .voxel import VoxelGenerator

from . import build, layers

__all__ = [
    *build.__all__,
    "LFGenerator",
    "LFDiscriminator",
    "HFGenerator",
    "PatchDiscriminator",
    "VoxelGenerator",
    "GemmConvTranspose3d",
    "sample_z",
    "init_weights",
    "up_block",
    "down_block",
    *layers.__all__,
]
