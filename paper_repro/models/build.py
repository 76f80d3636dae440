"""The networks of each model kind: :data:`MODELS` and :func:`build_models`.

The kinds themselves are :data:`paper_repro.kinds.KINDS`; here each gets its
``(generator, discriminator)`` classes, configured by the profile section of its name.
"""

from __future__ import annotations

import torch.nn as nn

from ..config import Profile
from ..kinds import check_kind
from .hfg import HFGenerator, PatchDiscriminator
from .lfg import LFDiscriminator, LFGenerator
from .voxel import VoxelGenerator

__all__ = ["MODELS", "build_models", "count_parameters"]

#: kind (:data:`paper_repro.kinds.KINDS`) -> (generator class, discriminator class).
MODELS: dict[str, tuple[type[nn.Module], type[nn.Module]]] = {
    "lfg": (LFGenerator, LFDiscriminator),
    "hfg": (HFGenerator, PatchDiscriminator),
    "voxel": (VoxelGenerator, LFDiscriminator),
}


def build_models(kind: str, profile: Profile) -> tuple[nn.Module, nn.Module]:
    """A freshly initialised ``(generator, discriminator)`` pair for ``kind``, on the CPU.

    Parameters
    ----------
    kind : ``"lfg"``, ``"hfg"`` or ``"voxel"`` (:data:`paper_repro.kinds.KINDS`).
    profile : its ``lfg``, ``hfg`` or ``voxel`` section configures the pair.

    Raises
    ------
    paper_repro.kinds.UnknownKindError
        (a ``KeyError``) for an unknown kind, listing the known ones.
    """
    cfg = check_kind(kind).network(profile)
    generator_cls, discriminator_cls = MODELS[kind]
    return generator_cls(cfg), discriminator_cls(cfg)


def count_parameters(module: nn.Module, trainable_only: bool = False) -> int:
    """Number of scalar parameters of ``module`` (only those with ``requires_grad`` if asked)."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad or not trainable_only)
