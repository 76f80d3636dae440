"""The three trainable model kinds, defined once: :data:`KINDS` (paper Sec. 4; Wu et al. 2016).

A *kind* is one trainable network pair: ``"lfg"`` (the Low-Frequency Generator, fed a latent
``z``), ``"hfg"`` (the High-Frequency Generator, fed the low band of a field) and ``"voxel"``
(the 3D-GAN baseline, fed ``z``). Everything that names kinds reads this table: the networks
(:data:`paper_repro.models.MODELS`), the training data of each
(:data:`paper_repro.training.kinds.KIND_SPECS`), the trained models
(:mod:`paper_repro.pretrained`), the evaluation and the command line. It imports no torch, so
``paper-repro --help`` stays fast.

A kind's output is a field of one *representation*: ``"sdf"`` (a truncation-scaled signed
distance, positive inside, meshed by marching cubes) or ``"voxel"`` (occupancy in [0, 1],
meshed as cubes).
"""

from __future__ import annotations

from dataclasses import dataclass

from .config import GeneratorConfig, HFGConfig, Profile
from .errors import ReproError

__all__ = ["REPRESENTATIONS", "Kind", "KINDS", "LATENT_KINDS", "UnknownKindError", "check_kind"]

#: What a field holds: a truncation-scaled SDF, or an occupancy.
REPRESENTATIONS = ("sdf", "voxel")


class UnknownKindError(ReproError, KeyError, ValueError):
    """A model kind that is not one of :data:`KINDS` (a ``KeyError`` for a look-up, a
    ``ValueError`` for an argument)."""

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class Kind:
    """One trainable model kind.

    Attributes
    ----------
    name : the key in :data:`KINDS`, also the name of the profile section of its networks.
    title : what it is, for help texts.
    latent : its generator is fed ``z ~ U[-1, 1]^z_dim``; False for the conditional HFG, fed
        the low band ``lowpass(s)`` and scored in ``(low, x)`` pairs.
    representation : what its generator's output holds (one of :data:`REPRESENTATIONS`).
    surface_level : iso level of the output's surface (the tanh SDF's 0, the occupancy's 0.5);
        None for the HFG, whose output is a residual, not a shape.
    """

    name: str
    title: str
    latent: bool
    representation: str
    surface_level: float | None

    def network(self, profile: Profile) -> GeneratorConfig | HFGConfig:
        """The profile section that configures this kind's networks."""
        return getattr(profile, self.name)

    def z_dim(self, profile: Profile) -> int | None:
        """Latent size of its generator; None for the conditional HFG."""
        return self.network(profile).z_dim if self.latent else None

    def l1_lambda(self, profile: Profile) -> float:
        """Weight of ``mean |G(cond) - real|`` in its generator loss (the HFG's only)."""
        return 0.0 if self.latent else float(profile.train.l1_lambda)


#: The trainable kinds, in pipeline order.
KINDS: dict[str, Kind] = {
    "lfg": Kind("lfg", "the Low-Frequency Generator (LFG)", latent=True, representation="sdf", surface_level=0.0),
    "hfg": Kind("hfg", "the High-Frequency Generator (HFG)", latent=False, representation="sdf", surface_level=None),
    "voxel": Kind("voxel", "the voxel 3D-GAN baseline", latent=True, representation="voxel", surface_level=0.5),
}

#: The kinds whose generator is fed a latent ``z`` (the quality monitor's).
LATENT_KINDS = tuple(name for name, kind in KINDS.items() if kind.latent)


def check_kind(name: str) -> Kind:
    """The :class:`Kind` called ``name``.

    Raises
    ------
    UnknownKindError
        listing the known kinds.
    """
    kind = KINDS.get(name) if isinstance(name, str) else None
    if kind is None:
        raise UnknownKindError(f"unknown model kind {name!r} (known: {', '.join(KINDS)})")
    return kind
