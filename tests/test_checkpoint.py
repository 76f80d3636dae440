"""Checkpoints: contents, weights_only loading, RNG round trip, atomic writes, rejection of
truncated / foreign / wrong-shape files, exported inference weights."""

from __future__ import annotations

import dataclasses
import random
import shutil

import numpy as np
import pytest
import torch

from paper_repro.paths import CHECKPOINT_NAME, WEIGHTS_NAME
from paper_repro.training import (
    CheckpointError,
    capture_rng,
    check_resumable,
    export_weights,
    load_checkpoint,
    load_generator,
    restore_rng,
    save_checkpoint,
    train_on_arrays,
)
from paper_repro.config import load_profile, profile_to_dict
from paper_repro.models import sample_z

from conftest import random_spheres

SMOKE = load_profile("smoke")
KEYS = {
    "format", "format_version", "kind", "step", "generator", "discriminator", "optimizer_g", "optimizer_d", "rng",
    "sampler", "skip", "profile", "category", "manifest_hash", "git_rev", "seed", "world_size", "fingerprints",
    "seconds",
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    train_on_arrays("lfg", SMOKE, random_spheres(8, SMOKE.data.resolution), out, category="chair",
                    manifest_hash="abc123", steps=2, progress=False)
    return out


@pytest.fixture()
def ckpt_copy(run_dir, tmp_path):
    path = tmp_path / CHECKPOINT_NAME
    shutil.copy(run_dir / CHECKPOINT_NAME, path)
    return path


def test_checkpoint_holds_everything_and_loads_weights_only(run_dir):
    raw = torch.load(run_dir / CHECKPOINT_NAME, weights_only=True)
    assert set(raw) == KEYS
    assert raw["kind"] == "lfg" and raw["step"] == 2 and raw["category"] == "chair"
    assert raw["manifest_hash"] == "abc123" and raw["git_rev"]
    two_steps = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, steps=2))
    assert raw["profile"] == profile_to_dict(two_steps)
    assert set(raw["rng"]) == {"torch", "cuda", "numpy", "python", "z"}
    assert set(raw["skip"]) == {"prev_accuracy", "skipped", "steps"} and raw["skip"]["steps"] == 2
    assert set(raw["sampler"]) == {"generator", "perm", "cursor", "epoch"}
    assert raw["optimizer_g"]["param_groups"][0]["lr"] == SMOKE.train.lr_g
    assert raw["optimizer_d"]["param_groups"][0]["betas"] == (SMOKE.train.beta1, SMOKE.train.beta2)
    assert load_checkpoint(run_dir / CHECKPOINT_NAME, kind="lfg")["step"] == 2


def test_rng_capture_restore_round_trip():
    gen = torch.Generator().manual_seed(5)
    state = capture_rng({"z": gen})

    def draw():
        return (torch.rand(3).tolist(), np.random.rand(3).tolist(), [random.random() for _ in range(3)],
                torch.rand(3, generator=gen).tolist())

    first = draw()
    restore_rng(state, {"z": gen})
    assert draw() == first


def test_save_is_atomic_and_keeps_previous_file(tmp_path):
    path = tmp_path / "c.pt"
    save_checkpoint(path, {"a": torch.ones(2)})
    with pytest.raises(Exception):
        save_checkpoint(path, {"a": lambda: 0})  # unpicklable: the write fails midway
    assert torch.equal(torch.load(path, weights_only=True)["a"], torch.ones(2))
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]  # no temporary left behind


def test_truncated_checkpoint_is_rejected(ckpt_copy):
    data = ckpt_copy.read_bytes()
    ckpt_copy.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=rf"{ckpt_copy.name}.*truncated"):
        load_checkpoint(ckpt_copy)
    ckpt_copy.write_bytes(b"")
    with pytest.raises(CheckpointError, match="truncated.*empty"):
        load_checkpoint(ckpt_copy)


def test_foreign_files_are_rejected(tmp_path, ckpt_copy):
    text = tmp_path / "notes.pt"
    text.write_text("hello")
    with pytest.raises(CheckpointError, match="notes.pt: foreign file, not a torch.save archive"):
        load_checkpoint(text)
    other = tmp_path / "other.pt"
    torch.save({"state_dict": {"w": torch.ones(1)}}, other)
    with pytest.raises(CheckpointError, match="foreign checkpoint, it has no 'format' key"):
        load_checkpoint(other)
    torch.save({"w": np.zeros(3)}, other)  # a pickled object weights_only refuses
    with pytest.raises(CheckpointError, match="objects other than tensors"):
        load_checkpoint(other)
    state = torch.load(ckpt_copy, weights_only=True)
    del state["sampler"], state["skip"]
    torch.save(state, ckpt_copy)
    with pytest.raises(CheckpointError, match="missing keys sampler, skip"):
        load_checkpoint(ckpt_copy)


def test_wrong_kind_is_rejected(run_dir):
    with pytest.raises(CheckpointError, match="holds a 'lfg' model but 'hfg' was asked for"):
        load_checkpoint(run_dir / CHECKPOINT_NAME, kind="hfg")
    with pytest.raises(CheckpointError, match="wrong kind"):
        load_generator(run_dir, "voxel")


def test_resume_under_another_profile_is_rejected(run_dir, tmp_path):
    ckpt = load_checkpoint(run_dir / CHECKPOINT_NAME)
    longer = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, steps=100, log_every=5))
    check_resumable(ckpt, profile_to_dict(longer), run_dir)  # run length and reporting may change
    wider = dataclasses.replace(SMOKE, lfg=dataclasses.replace(SMOKE.lfg, channels=(32, 8)))
    with pytest.raises(CheckpointError, match=r"different profile.*lfg\.channels: \[16, 8\] in the checkpoint"):
        check_resumable(ckpt, profile_to_dict(wider), run_dir)
    # What the LFG's training never reads does not stop it from resuming.
    retuned = dataclasses.replace(SMOKE, voxel_train=dataclasses.replace(SMOKE.voxel_train, batch_size=64),
                                  hfg=dataclasses.replace(SMOKE.hfg, depth=1),
                                  spectral=dataclasses.replace(SMOKE.spectral, cutoff=3))
    check_resumable(ckpt, profile_to_dict(retuned), run_dir, kind="lfg")
    with pytest.raises(CheckpointError, match="voxel_train.batch_size"):
        check_resumable(ckpt, profile_to_dict(retuned), run_dir, kind="voxel")
    with pytest.raises(CheckpointError, match="spectral.cutoff"):
        check_resumable(ckpt, profile_to_dict(retuned), run_dir, kind="hfg")
    rescaled = dataclasses.replace(SMOKE, data=dataclasses.replace(SMOKE.data, truncation=0.1))
    check_resumable(ckpt, profile_to_dict(rescaled), run_dir, kind="voxel")  # occupancy: no scaling
    with pytest.raises(CheckpointError, match="data.truncation"):
        check_resumable(ckpt, profile_to_dict(rescaled), run_dir, kind="lfg")
    with pytest.raises(CheckpointError, match="lfg.channels"):
        check_resumable(ckpt, profile_to_dict(wider), run_dir, kind="lfg")
    out = tmp_path / "run"
    shutil.copytree(run_dir, out)
    with pytest.raises(CheckpointError, match="different profile"):
        train_on_arrays("lfg", wider, random_spheres(8, 16), out, category="chair", manifest_hash="abc123",
                        resume=True, progress=False)
    with pytest.raises(CheckpointError, match="manifest_hash 'abc123', not 'other'"):
        train_on_arrays("lfg", SMOKE, random_spheres(8, 16), out, category="chair", manifest_hash="other",
                        resume=True, progress=False)


def test_wrong_shape_weights_are_rejected(ckpt_copy):
    state = torch.load(ckpt_copy, weights_only=True)
    state["generator"]["project.weight"] = torch.zeros(3, 3)
    torch.save(state, ckpt_copy)
    with pytest.raises(CheckpointError, match=r"generator weights do not fit.*project\.weight \(3, 3\) vs"):
        load_generator(ckpt_copy, "lfg")


def test_export_and_load_generator(run_dir, tmp_path):
    full_g, profile, meta = load_generator(run_dir / CHECKPOINT_NAME, "lfg")
    assert profile.lfg == SMOKE.lfg and not full_g.training
    assert meta["step"] == 2 and meta["manifest_hash"] == "abc123" and meta["format"] == "paper_repro.checkpoint"
    out = export_weights(run_dir / CHECKPOINT_NAME, tmp_path / WEIGHTS_NAME)
    raw = torch.load(out, weights_only=True)
    assert raw["generator"]["project.weight"].dtype == torch.float16
    assert out.stat().st_size < (run_dir / CHECKPOINT_NAME).stat().st_size / 3
    small_g, _, small_meta = load_generator(tmp_path, "lfg")  # a folder with only generator.pt
    assert small_meta["format"] == "paper_repro.weights" and small_meta["git_rev"] == meta["git_rev"]
    assert all(p.dtype == torch.float32 for p in small_g.parameters())
    z = sample_z(3, SMOKE.lfg.z_dim, seed=0)
    with torch.no_grad():
        torch.testing.assert_close(small_g(z), full_g(z), atol=2e-2, rtol=0)
    assert load_generator(run_dir, "lfg")[2]["format"] == "paper_repro.checkpoint"  # run folder: exact file


def test_checkpoint_with_unknown_profile_key_is_rejected(ckpt_copy):
    state = torch.load(ckpt_copy, weights_only=True)
    state["profile"]["train"]["lr"] = 0.1
    torch.save(state, ckpt_copy)
    with pytest.raises(CheckpointError, match=r"profile does not load.*unknown config key 'train\.lr'"):
        load_generator(ckpt_copy, "lfg")
