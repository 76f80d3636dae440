"""The one timer (:mod:`paper_repro.timing`) and the registry of model kinds (:mod:`paper_repro.kinds`)."""

from __future__ import annotations

import time

import pytest

from paper_repro.config import load_profile
from paper_repro.errors import ReproError
from paper_repro.kinds import KINDS, LATENT_KINDS, UnknownKindError, check_kind
from paper_repro.timing import Timings


def test_timings_accumulate_per_step_also_when_a_block_raises():
    t = Timings("a", "b")
    for _ in range(2):
        with t("a"):
            time.sleep(0.01)
    with pytest.raises(RuntimeError), t("c"):
        raise RuntimeError("boom")
    assert list(t.seconds) == ["a", "b", "c"], "named steps first, in order, then steps timed later"
    assert t.seconds["a"] >= 0.02 and t.seconds["b"] == 0.0 and t.seconds["c"] >= 0.0


def test_kinds_say_what_each_generator_is_fed():
    smoke = load_profile("smoke")
    assert LATENT_KINDS == ("lfg", "voxel")
    assert KINDS["lfg"].z_dim(smoke) == smoke.lfg.z_dim and KINDS["hfg"].z_dim(smoke) is None
    assert KINDS["hfg"].l1_lambda(smoke) == smoke.train.l1_lambda and KINDS["lfg"].l1_lambda(smoke) == 0.0
    assert {k.representation for k in KINDS.values()} == {"sdf", "voxel"}
    assert KINDS["voxel"].network(smoke) is smoke.voxel


def test_an_unknown_kind_is_one_clear_error():
    with pytest.raises(UnknownKindError) as info:
        check_kind("gan")
    assert isinstance(info.value, (KeyError, ValueError, ReproError))
    assert str(info.value) == "unknown model kind 'gan' (known: lfg, hfg, voxel)"
