"""How each model kind trains: :data:`KIND_SPECS` (paper Sec. 4.3).

One loop (:mod:`paper_repro.training.loop`) trains the LFG, the HFG and the voxel 3D-GAN
baseline. The kinds are :data:`paper_repro.kinds.KINDS` (which of them is fed a latent ``z``
or the low-frequency field, the weight of the HFG's L1 term); what training adds is stated
once, here, as a :class:`KindSpec`: how the dataset becomes training tensors.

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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from ..config import Profile
from ..geometry import scale_sdf
from ..kinds import KINDS, Kind
from ..spectral import split

__all__ = [
    "TrainData",
    "KindSpec",
    "KIND_SPECS",
    "scaled_sdf_data",
    "frequency_pair_data",
    "occupancy_data",
]

_SPLIT_CHUNK = 32  # fields per FFT batch when precomputing the HFG's pairs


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


@dataclass(frozen=True)
class KindSpec:
    """What distinguishes one model's training from another's; the loop is shared.

    Attributes
    ----------
    kind : the model kind (:data:`paper_repro.kinds.KINDS`).
    make_data : raw SDF fields (N, R, R, R) float32 -> :class:`TrainData`.
    """

    kind: Kind
    make_data: Callable[[np.ndarray, Profile], TrainData]

    @property
    def name(self) -> str:
        """The kind's name; :meth:`~paper_repro.config.Profile.train_for` gives the optimisation
        settings of that name (the voxel baseline's differ)."""
        return self.kind.name

    @property
    def z_dim(self) -> Callable[[Profile], int | None] | None:
        """Latent size of a generator fed ``z``; None for the conditional HFG, which is fed
        :attr:`TrainData.cond` and whose discriminator scores ``(cond, x)`` pairs."""
        return self.kind.z_dim if self.kind.latent else None

    def l1_lambda(self, profile: Profile) -> float:
        """Weight of ``mean |G(cond) - real|`` in the generator loss."""
        return self.kind.l1_lambda(profile)


_MAKE_DATA = {"lfg": scaled_sdf_data, "hfg": frequency_pair_data, "voxel": occupancy_data}

#: kind name -> how that kind trains, for every kind of :data:`paper_repro.kinds.KINDS`.
KIND_SPECS: dict[str, KindSpec] = {name: KindSpec(kind, _MAKE_DATA[name]) for name, kind in KINDS.items()}

