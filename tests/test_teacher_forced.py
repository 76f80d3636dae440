"""The HFG alone on real low parts (:func:`paper_repro.evaluation.teacher_forced_spectrum`):
an HFG that returns nothing has none of the data's high-frequency power, one that returns the
fields' own high parts has all of it, band by band; a real (untrained) HFG runs through it."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from conftest import sphere_sdf
from paper_repro.config import load_profile
from paper_repro.evaluation import teacher_forced_spectrum
from paper_repro.models import build_models
from paper_repro.training.kinds import frequency_pair_data


class Zero(nn.Module):
    def forward(self, low):
        return torch.zeros_like(low)


class Replay(nn.Module):
    """Returns the given high parts batch by batch, whatever it is fed: the perfect HFG."""

    def __init__(self, high: torch.Tensor):
        super().__init__()
        self.high, self.at = high, 0

    def forward(self, low):
        out = self.high[self.at:self.at + len(low)]
        self.at += len(low)
        return out


@pytest.fixture
def fields():
    profile = load_profile("smoke")
    r = profile.data.resolution
    rng = np.random.default_rng(0)
    # spheres with a rough surface: power in every band above the cutoff
    return np.stack([sphere_sdf(r, radius=0.25 + 0.05 * i) + 0.01 * rng.standard_normal((r,) * 3)
                     for i in range(5)]).astype(np.float32)


def test_no_high_part_has_none_of_the_power_and_the_true_one_all_of_it(fields):
    profile = load_profile("smoke")
    none = teacher_forced_spectrum(Zero(), fields, profile, batch_size=2)
    assert none["max_relative_error"] > 0.9 and none["high_energy_ratio"] < 0.05
    # the box low part keeps modes up to sqrt(3) * cutoff radially; beyond, nothing is left
    beyond = none["band_k"] > np.sqrt(3) * profile.spectral.cutoff
    assert beyond.any() and np.all(none["band_ratio"][beyond] < 1e-6)
    assert np.all(none["band_ratio"] < 1)
    high = frequency_pair_data(fields, profile).real
    perfect = teacher_forced_spectrum(Replay(high), fields, profile, batch_size=2)
    assert perfect["max_relative_error"] < 1e-5 and perfect["l1"] == 0.0
    np.testing.assert_allclose(perfect["band_ratio"], 1.0, rtol=1e-5)
    assert len(perfect["band_ratio"]) == len(perfect["band_k"]) and perfect["band_k"].min() > profile.spectral.cutoff


def test_a_real_hfg_runs_in_eval_mode_and_is_left_as_it_was(fields):
    profile = load_profile("smoke")
    hfg, _ = build_models("hfg", profile)
    hfg.train()
    result = teacher_forced_spectrum(hfg, fields, profile)
    assert hfg.training and np.isfinite(result["max_relative_error"]) and result["l1"] > 0
