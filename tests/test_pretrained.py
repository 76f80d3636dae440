"""Trained models for the notebooks: the shipped checkpoints (default profile) as they are committed, and
:func:`ensure_trained` training, resuming and reusing smoke runs for real."""

from __future__ import annotations

import csv
import re
import shutil

import numpy as np
import pytest
import torch

from paper_repro import pretrained
from paper_repro.config import CATEGORIES, DEFAULT_PROFILE, load_profile, profile_from_dict, profile_to_dict
from paper_repro.models import sample_z
from paper_repro.paths import (
    BUILD_ENV,
    CHECKPOINT_NAME,
    CONFIG_NAME,
    DATA_ENV,
    LOG_NAME,
    WEIGHTS_NAME,
    checkpoint_dir,
    run_dir,
)
from paper_repro.kinds import KINDS
from paper_repro.training import (
    FORMAT_VERSION,
    WEIGHTS_FORMAT,
    RunExistsError,
    load_checkpoint,
    load_generator,
    train,
)

SHIPPED = [(category, kind) for category in CATEGORIES for kind in KINDS]
#: Every shipped model, by profile: all nine of ``cpu64``, the default (README, "Profiles"); the
#: 32^3 ``cpu`` profile ships none (git holds 60 MB of checkpoints at most).
SHIPPED_BY_PROFILE = [(name, c, k) for name in (DEFAULT_PROFILE,) for c, k in SHIPPED]


def config_header(path) -> dict[str, str]:
    """The ``# key: value`` provenance lines at the top of a run's config.yaml."""
    lines = path.read_text().splitlines()
    return dict(line[2:].split(": ", 1) for line in lines if line.startswith("# "))


def log_steps(path) -> list[int]:
    with open(path, newline="") as fh:
        return [int(row["step"]) for row in csv.DictReader(fh)]


# --------------------------------------------------------------------------- shipped checkpoints
@pytest.mark.parametrize("name, category, kind", SHIPPED_BY_PROFILE)
def test_shipped_generator_loads_weights_only_with_its_provenance(name, category, kind):
    folder = pretrained.shipped_dir(name, category, kind)
    assert folder == checkpoint_dir(name, category, kind)
    assert not (folder / CHECKPOINT_NAME).exists(), "only inference weights are shipped"
    raw = torch.load(folder / WEIGHTS_NAME, weights_only=True)
    assert raw["format"] == WEIGHTS_FORMAT and raw["format_version"] == FORMAT_VERSION
    assert raw["kind"] == kind and raw["category"] == category and raw["profile"]["name"] == name
    assert {v.dtype for v in raw["generator"].values() if v.is_floating_point()} == {torch.float16}
    # The files shipped beside it describe the same run: profile, dataset, length.
    profile = load_profile(folder / CONFIG_NAME)
    # (settings added since the run was trained read as their defaults, as the loader reads them)
    assert profile_to_dict(profile_from_dict(raw["profile"])) == profile_to_dict(profile)
    header = config_header(folder / CONFIG_NAME)
    assert header["kind"] == kind and header["category"] == category
    assert header["manifest_hash"] == raw["manifest_hash"] and header["git_rev"] == raw["git_rev"]
    steps = log_steps(folder / LOG_NAME)
    assert raw["step"] == profile.train.steps == steps[-1] and steps == sorted(set(steps))
    # The length is the one command.txt states (``--steps N``, else the profile's).
    command = (folder / "command.txt").read_text().splitlines()[0]
    stated = re.search(r"--steps (\d+)", command)
    assert raw["step"] == (int(stated.group(1)) if stated else load_profile(name).train.steps)


@pytest.mark.parametrize("kind", KINDS)
def test_shipped_generator_runs(kind):
    g, profile, meta = load_generator(pretrained.shipped_dir(DEFAULT_PROFILE, "chair", kind), kind)
    assert meta["format"] == WEIGHTS_FORMAT and meta["kind"] == kind and profile.name == DEFAULT_PROFILE
    assert not g.training and all(p.dtype == torch.float32 for p in g.parameters())
    r = profile.data.resolution
    if kind == "hfg":
        x = torch.from_numpy(np.random.default_rng(0).uniform(-1, 1, (2, 1, r, r, r)).astype(np.float32))
    else:
        x = sample_z(2, profile.lfg.z_dim if kind == "lfg" else profile.voxel.z_dim, seed=0)
    with torch.no_grad():
        out = g(x)
    assert out.shape == (2, 1, r, r, r) and torch.isfinite(out).all()
    low, high = (-1.0, 1.0) if kind == "lfg" else (0.0, 1.0) if kind == "voxel" else (-np.inf, np.inf)
    assert low <= out.min() and out.max() <= high  # tanh field, sigmoid occupancy, free residual
    assert out.std() > 1e-3, "trained weights give a field, not a constant"


def test_nothing_is_shipped_for_smoke_or_the_32_cubed_cpu_profile():
    assert all(pretrained.shipped_dir(name, c, k) is None for name in ("smoke", "cpu") for c, k in SHIPPED)


# --------------------------------------------------------------------------- trained on demand
@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """The data and build folders (``DATA_ENV``, ``BUILD_ENV``) in scratch; the smoke chair
    dataset is built once there."""
    root = tmp_path_factory.mktemp("pretrained")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(DATA_ENV, str(root / "data"))
        mp.setenv(BUILD_ENV, str(root / "build"))
        from paper_repro.data import ensure_dataset

        ensure_dataset(load_profile("smoke"), ["chair"], workers=1, progress=False)
        yield root


@pytest.fixture
def voxel_run(scratch):
    """The smoke chair voxel run folder, emptied before and after the test."""
    folder = run_dir("smoke", "chair", "voxel")
    shutil.rmtree(folder, ignore_errors=True)
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def test_ensure_trained_resumes_an_unfinished_run(voxel_run):
    train("voxel", load_profile("smoke"), "chair", voxel_run, steps=2, progress=False)  # stopped halfway
    first_rows = (voxel_run / LOG_NAME).read_text().splitlines()
    assert pretrained.ensure_trained("voxel", load_profile("smoke"), "chair", progress=False) == voxel_run
    assert load_checkpoint(voxel_run / CHECKPOINT_NAME)["step"] == load_profile("smoke").train.steps == 4
    rows = (voxel_run / LOG_NAME).read_text().splitlines()
    assert rows[: len(first_rows)] == first_rows and log_steps(voxel_run / LOG_NAME) == [1, 2, 3, 4]
    assert load_generator(voxel_run, "voxel")[2]["step"] == 4


def test_ensure_trained_restarts_a_run_killed_before_its_first_checkpoint(voxel_run):
    voxel_run.mkdir(parents=True)
    (voxel_run / LOG_NAME).write_text("step,loss_d\n1,9\n")
    pretrained.ensure_trained("voxel", load_profile("smoke"), "chair", progress=False)
    assert log_steps(voxel_run / LOG_NAME) == [1, 2, 3, 4]
    assert load_checkpoint(voxel_run / CHECKPOINT_NAME)["step"] == 4


def test_ensure_trained_never_replaces_weights_put_there_by_hand(voxel_run):
    voxel_run.mkdir(parents=True)
    shutil.copy(checkpoint_dir(DEFAULT_PROFILE, "chair", "voxel") / WEIGHTS_NAME, voxel_run / WEIGHTS_NAME)
    before = (voxel_run / WEIGHTS_NAME).read_bytes()
    with pytest.raises(RunExistsError, match="holds a run"):
        pretrained.ensure_trained("voxel", load_profile("smoke"), "chair", progress=False)
    assert (voxel_run / WEIGHTS_NAME).read_bytes() == before


def test_sampler_for_trains_the_smoke_lfg_and_hfg(scratch):
    sampler = pretrained.sampler_for(load_profile("smoke"), "chair")
    assert sampler.meta["lfg"]["step"] == sampler.meta["hfg"]["step"] == 4
    assert sampler.meta["lfg"]["path"].startswith(str(scratch / "build"))
    stages = sampler.sample(2, seed=0)
    assert stages.final.shape == (2, 16, 16, 16) and np.isfinite(stages.final).all()
    np.testing.assert_allclose(stages.final, stages.low + stages.detail, atol=1e-6)
