"""The networks: LFG (:mod:`.lfg`), HFG (:mod:`.hfg`) and the voxel baseline (:mod:`.voxel`).

:mod:`.blocks` holds the layers they share; :mod:`.stages` records what a network does in
one forward pass (layers, shapes, skip connections), which paper Figs. 1 and 2 draw.

``MODELS`` maps a model kind to its ``(generator, discriminator)`` classes; the kind is also
the name of its config section in :class:`~paper_repro.config.Profile`.

Example
-------
>>> from paper_repro.config import load_profile
>>> g, d = build_models("lfg", load_profile("smoke"))
>>> g(sample_z(2, 16)).shape
torch.Size([2, 1, 16, 16, 16])
"""

from __future__ import annotations

import torch.nn as nn

from ..config import Profile
from .blocks import GemmConvTranspose3d, down_block, init_weights, up_block
from .hfg import HFGenerator, PatchDiscriminator
from .lfg import LFDiscriminator, LFGenerator, sample_z
from .stages import (
    Stage,
    network_stages,
    receptive_field,
    record_networks,
    record_stages,
    shape_label,
    skip_connections,
)
from .voxel import VoxelGenerator

from . import stages

__all__ = [
    "MODELS",
    "build_models",
    "count_parameters",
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
    *stages.__all__,
]

#: kind -> (generator class, discriminator class).
MODELS: dict[str, tuple[type[nn.Module], type[nn.Module]]] = {
    "lfg": (LFGenerator, LFDiscriminator),
    "hfg": (HFGenerator, PatchDiscriminator),
    "voxel": (VoxelGenerator, LFDiscriminator),
}


def build_models(kind: str, profile: Profile) -> tuple[nn.Module, nn.Module]:
    """A freshly initialised ``(generator, discriminator)`` pair for ``kind``, on the CPU.

    Parameters
    ----------
    kind : ``"lfg"``, ``"hfg"`` or ``"voxel"`` (keys of :data:`MODELS`).
    profile : its ``lfg``, ``hfg`` or ``voxel`` section configures the pair.

    Raises
    ------
    KeyError
        for an unknown kind, listing the known ones.
    """
    if kind not in MODELS:
        raise KeyError(f"unknown model kind {kind!r} (known: {', '.join(MODELS)})")
    cfg = {"lfg": profile.lfg, "hfg": profile.hfg, "voxel": profile.voxel}[kind]
    generator_cls, discriminator_cls = MODELS[kind]
    return generator_cls(cfg), discriminator_cls(cfg)


def count_parameters(module: nn.Module, trainable_only: bool = False) -> int:
    """Number of scalar parameters of ``module`` (only those with ``requires_grad`` if asked)."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad or not trainable_only)
