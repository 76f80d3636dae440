"""The HFG alone: its high frequencies on the data's own low parts (teacher forcing).

The ablation (:func:`~paper_repro.evaluation.evaluate`) measures ``S = lowpass(L(z)) +
H(lowpass(L(z)))``, so a spectrum that misses the data's mixes two causes: the LFG's low parts
are not the data's, and the HFG's high parts are not right even for real low parts.
:func:`teacher_forced_spectrum` separates them: it feeds the HFG the low parts of real fields
(the pairs it is trained on, :func:`~paper_repro.training.kinds.frequency_pair_data`) and
compares ``low + H(low)`` with the fields themselves, band by band.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..config import Profile
from ..metrics import spectral_fidelity
from ..training.kinds import frequency_pair_data

__all__ = ["teacher_forced_spectrum"]


@torch.no_grad()
def teacher_forced_spectrum(hfg: nn.Module, fields: np.ndarray, profile: Profile, *, batch_size: int = 8) -> dict:
    """Spectral fidelity of ``low + H(low)`` against real fields, with ``low`` their own low part.

    Parameters
    ----------
    hfg : the HFG (e.g. ``load_generator(folder, "hfg")[0]``), run in eval mode on the CPU;
        maps (B, 1, R, R, R) low parts to (B, 1, R, R, R) high parts.
    fields : (N, R, R, R) raw SDF fields (unit-cube units, positive inside), e.g. a split of
        :func:`~paper_repro.data.load_split`; scaled by ``profile.data.truncation`` and split at
        ``profile.spectral.cutoff`` as in training.
    profile : the profile the HFG was trained with.
    batch_size : fields per forward pass.

    Returns
    -------
    dict: :func:`~paper_repro.metrics.spectral_fidelity` of the (N, R, R, R) fields ``low +
    H(low)`` against the scaled fields (``max_relative_error`` is the worst band from the
    cutoff to Nyquist), plus ``band_ratio`` (B,), the power per band of the first over the
    second (1: the data's power; below 1: smoother), and ``l1``, the mean ``|H(low) - high|``.
    """
    pairs = frequency_pair_data(np.asarray(fields), profile)  # real: (N, 1, R, R, R) high, cond: low
    was_training = hfg.training
    hfg.eval()
    try:
        high = torch.cat([hfg(pairs.cond[i:i + batch_size]).float() for i in range(0, len(pairs.cond), batch_size)])
    finally:
        hfg.train(was_training)
    data = (pairs.cond + pairs.real)[:, 0].numpy()
    result = spectral_fidelity((pairs.cond + high)[:, 0].numpy(), data, profile.spectral.cutoff, profile.spectral.mask)
    band = np.isin(result["k"], result["band_k"])
    with np.errstate(divide="ignore", invalid="ignore"):
        result["band_ratio"] = result["power_generated"][band] / result["power_data"][band]
    result["l1"] = float((high - pairs.real).abs().mean())
    return result
