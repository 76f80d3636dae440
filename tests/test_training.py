"""Training: losses, the skip rule, one step of each model, determinism, exact resume,
divergence handling, configs, and a two-process (torchrun, gloo) run.

Fields are analytic sphere SDFs built here, passed through ``train_on_arrays``; only the CLI
test goes through a smoke dataset built by the dataset builder.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from torch import nn

from conftest import random_spheres
from paper_repro import training
from paper_repro.training import load_checkpoint, state_fingerprint
from paper_repro.paths import CHECKPOINT_NAME
from paper_repro.config import ConfigError, load_profile, profile_to_dict
from paper_repro.models import build_models
from paper_repro.paths import REPO_ROOT
from paper_repro.training import (
    KIND_SPECS,
    SkipRule,
    TrainData,
    Trainer,
    TrainingDiverged,
    discriminator_accuracy,
    gan_loss,
    train_on_arrays,
)

SMOKE = load_profile("smoke")


@pytest.fixture(scope="module")
def fields() -> np.ndarray:
    return random_spheres(10, SMOKE.data.resolution)


def run(kind, out, fields, **kw):
    kw.setdefault("progress", False)
    return train_on_arrays(kind, kw.pop("profile", SMOKE), fields, out, category="chair", manifest_hash="test",
                           **kw)


def all_tensors(state):
    """Flatten a (nested) state dict to {path: tensor-or-number} for exact comparison."""
    out = {}
    if isinstance(state, dict):
        items = state.items()
    elif isinstance(state, (list, tuple)):
        items = enumerate(state)
    else:
        return {"": state}
    for k, v in items:
        for kk, vv in all_tensors(v).items():
            out[f"{k}/{kk}"] = vv
    return out


def assert_same_state(a, b, keys=("generator", "discriminator", "optimizer_g", "optimizer_d", "rng", "sampler",
                                  "skip", "step")):
    for key in keys:
        fa, fb = all_tensors(a[key]), all_tensors(b[key])
        assert fa.keys() == fb.keys(), key
        for k in fa:
            if isinstance(fa[k], torch.Tensor):
                assert torch.equal(fa[k], fb[k]), f"{key}/{k} differs"
            else:
                assert fa[k] == fb[k], f"{key}/{k} differs"


def read_log(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# --------------------------------------------------------------------------- losses
def test_gan_loss_matches_hand_computed_bce():
    logits = torch.tensor([0.0, math.log(3.0), -math.log(3.0)])
    # BCE(l, 1) = log(1 + e^-l): log 2, log(4/3), log 4;  BCE(l, 0) = log(1 + e^l): log 2, log 4, log(4/3)
    assert gan_loss(logits, True).item() == pytest.approx((math.log(2) + math.log(4 / 3) + math.log(4)) / 3)
    assert gan_loss(logits, False).item() == pytest.approx((math.log(2) + math.log(4) + math.log(4 / 3)) / 3)
    # Patch logits average over every patch of every sample.
    patches = torch.zeros(2, 1, 2, 2, 2)
    assert gan_loss(patches, True).item() == pytest.approx(math.log(2))


def test_label_smoothing_lowers_only_the_real_target():
    logits = torch.tensor([0.0, math.log(3.0)])
    # BCE(l, 0.9) = -(0.9 log s(l) + 0.1 log(1 - s(l))), s(0) = 1/2, s(log 3) = 3/4
    want = -(0.9 * math.log(0.5) + 0.1 * math.log(0.5) + 0.9 * math.log(0.75) + 0.1 * math.log(0.25)) / 2
    assert gan_loss(logits, True, smoothing=0.1).item() == pytest.approx(want)
    assert gan_loss(logits, False, smoothing=0.1).item() == pytest.approx(gan_loss(logits, False).item())


def test_voxel_baseline_trains_with_wu_et_al_settings():
    """The voxel baseline's optimisers take ``voxel_train`` (Wu et al.: G 2.5e-3, D 1e-5, beta1
    0.5); the LFG and HFG keep ``train``'s; a YAML ``voxel_train`` key overrides one setting."""
    for kind, (lr_g, lr_d) in {"voxel": (2.5e-3, 1e-5), "lfg": (SMOKE.train.lr_g, SMOKE.train.lr_d)}.items():
        g, d = build_models(kind, SMOKE)
        data = KIND_SPECS[kind].make_data(random_spheres(4, SMOKE.data.resolution), SMOKE)
        trainer = Trainer(KIND_SPECS[kind], g, d, data, SMOKE, seed=0)
        assert trainer.opt_g.param_groups[0]["lr"] == lr_g and trainer.opt_d.param_groups[0]["lr"] == lr_d
        assert trainer.opt_d.param_groups[0]["betas"][0] == 0.5
    tuned = load_profile("smoke", voxel_train={"batch_size": 6, "instance_noise": 0.1})
    assert tuned.train_for("voxel").batch_size == 6 and tuned.train_for("voxel").instance_noise == 0.1
    assert tuned.train_for("voxel").lr_d == 1e-5 and tuned.train_for("lfg") == tuned.train
    with pytest.raises(ConfigError, match="voxel_train.label_smoothing"):
        load_profile("smoke", voxel_train={"label_smoothing": 0.7})


def test_instance_noise_reaches_the_discriminator_and_decays(fields):
    """With instance noise the discriminator scores noisy inputs: the first step differs from
    a noiseless one; at the last step (sigma = 0) real inputs are scored as they are."""
    seen = []

    class Recorder(nn.Module):
        def __init__(self):
            super().__init__()
            self.w = nn.Parameter(torch.zeros(1))

        def forward(self, x):
            seen.append(x.detach().clone())
            return x.flatten(1).mean(1) * self.w + self.w

    profile = dataclasses.replace(NOISY, train=dataclasses.replace(NOISY.train, steps=2, batch_size=2))
    data = KIND_SPECS["voxel"].make_data(fields, profile)
    trainer = Trainer(KIND_SPECS["voxel"], TinyG(profile.voxel.z_dim, profile.data.resolution), Recorder(), data,
                      profile, seed=0)
    trainer.train_step()
    reals = [x for x in seen if set(x.unique().tolist()) <= {0.0, 1.0}]
    assert not reals, "at step 0 every discriminator input carries noise"
    assert trainer.instance_noise == 0.2
    seen.clear()
    trainer.step = profile.train.steps  # sigma_t = 0 from here on
    trainer.train_step()
    assert any(set(x.unique().tolist()) <= {0.0, 1.0} for x in seen), "noise decays to 0 at the last step"


def test_discriminator_accuracy_counts_right_decisions():
    real = torch.tensor([2.0, -1.0, 0.5])  # 2 right (> 0)
    fake = torch.tensor([-3.0, 1.0, 0.0])  # 1 right (< 0); 0 is undecided, counted wrong
    assert discriminator_accuracy(real, fake) == pytest.approx(3 / 6)
    real_p = torch.ones(2, 1, 2, 2, 2)
    fake_p = -torch.ones(2, 1, 2, 2, 2)
    fake_p[0, 0, 0, 0, :] = 1.0  # 2 of 16 fake patches wrong
    assert discriminator_accuracy(real_p, fake_p) == pytest.approx(30 / 32)


# --------------------------------------------------------------------------- skip rule
def test_skip_rule_uses_previous_accuracy_strictly_above_threshold():
    rule = SkipRule(0.8)
    decisions = []
    for acc in [0.9, 0.8, 0.81, 1.0, 0.2, 0.5]:
        decisions.append(rule.skip_now())
        rule.record(acc, decisions[-1])
    assert decisions == [False, True, False, True, True, False]
    assert rule.skipped == 3 and rule.rate == 0.5
    restored = SkipRule(0.8)
    restored.load_state_dict(rule.state_dict())
    assert restored == rule


class ScheduledD(nn.Module):
    """A discriminator whose decisions follow a script: at step i, ``right[i] = (r, f)`` of the
    5 real and 5 fake samples are scored correctly. Real samples are the all-ones fields."""

    def __init__(self, right):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(()))
        self.right, self.i = right, 0

    def forward(self, x):
        r, f = self.right[self.i]
        is_real = bool(x.mean() > 0.5)
        good = torch.arange(len(x)) < (r if is_real else f)
        sign = (1.0 if is_real else -1.0) * (2.0 * good.float() - 1.0)
        return 3.0 * sign + self.w * x.flatten(1).mean(1)


class TinyG(nn.Module):
    def __init__(self, z_dim, resolution):
        super().__init__()
        self.r = resolution
        self.lin = nn.Linear(z_dim, resolution**3)

    def forward(self, z):
        return 0.1 * torch.tanh(self.lin(z)).view(-1, 1, self.r, self.r, self.r)


def test_discriminator_step_skipped_exactly_after_accurate_batches():
    right = [(5, 5), (4, 4), (5, 3), (5, 4), (1, 1), (5, 5), (2, 3)]  # accuracies 1, .8, .8, .9, .2, 1, .5
    acc = [(r + f) / 10 for r, f in right]
    expected_skip = [False] + [a > 0.8 for a in acc[:-1]]
    profile = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, batch_size=5))
    r = profile.data.resolution
    d = ScheduledD(right)
    data = TrainData(real=torch.ones(8, 1, r, r, r))
    trainer = Trainer(KIND_SPECS["lfg"], TinyG(profile.lfg.z_dim, r), d, data, profile, seed=0)
    for i, skip in enumerate(expected_skip):
        d.i = i
        before = d.w.detach().clone()
        stats = trainer.train_step()
        assert stats.d_skipped == skip
        assert stats.d_acc == pytest.approx(acc[i])
        assert torch.equal(d.w.detach(), before) == skip, f"step {i}: D updated={not skip} expected"
    assert trainer.skip.skipped == sum(expected_skip)


# --------------------------------------------------------------------------- one step per model
@pytest.mark.parametrize("kind", list(KIND_SPECS))
def test_one_step_of_each_model_is_finite_and_moves_weights(kind, fields):
    torch.manual_seed(0)
    g, d = build_models(kind, SMOKE)
    g0 = [p.detach().clone() for p in g.parameters()]
    d0 = [p.detach().clone() for p in d.parameters()]
    spec = KIND_SPECS[kind]
    trainer = Trainer(spec, g, d, spec.make_data(fields, SMOKE), SMOKE, seed=0)
    stats = trainer.train_step()
    assert stats.finite and stats.step == 1 and not stats.d_skipped
    assert 0.0 <= stats.d_acc <= 1.0
    assert (stats.loss_l1 > 0) == (kind == "hfg")
    assert all(not torch.equal(a, b) for a, b in zip(g0, g.parameters())), "every G parameter moves"
    assert all(not torch.equal(a, b) for a, b in zip(d0, d.parameters())), "every D parameter moves"


def test_training_data_per_kind(fields):
    r = SMOKE.data.resolution
    lfg = KIND_SPECS["lfg"].make_data(fields, SMOKE)
    assert lfg.cond is None and lfg.real.shape == (10, 1, r, r, r)
    assert lfg.real.min() >= -1 and lfg.real.max() <= 1
    vox = KIND_SPECS["voxel"].make_data(fields, SMOKE)
    assert set(vox.real.unique().tolist()) == {0.0, 1.0}
    assert torch.equal(vox.real, (torch.from_numpy(fields) > 0).float().unsqueeze(1))
    hfg = KIND_SPECS["hfg"].make_data(fields, SMOKE)
    torch.testing.assert_close(hfg.cond + hfg.real, lfg.real, atol=1e-5, rtol=0)  # low + high = scaled SDF


def test_hfg_generator_gets_adversarial_gradient(fields):
    """The HFG's adversarial term scores (low, G(low)): with lambda = 0 the generator still
    learns (the original code scored the real pair, leaving G no adversarial gradient)."""
    profile = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, l1_lambda=0.0))
    torch.manual_seed(0)
    g, d = build_models("hfg", profile)
    g0 = [p.detach().clone() for p in g.parameters()]
    trainer = Trainer(KIND_SPECS["hfg"], g, d, KIND_SPECS["hfg"].make_data(fields, profile), profile, seed=0)
    stats = trainer.train_step()
    assert stats.loss_l1 > 0 and stats.loss_g < 5  # logged, but weighted 0
    assert any(not torch.equal(a, b) for a, b in zip(g0, g.parameters()))


# --------------------------------------------------------------------------- whole runs
def test_same_seed_same_weights_other_seed_other_weights(tmp_path, fields):
    a = load_checkpoint(run("lfg", tmp_path / "a", fields, steps=2).checkpoint)
    b = load_checkpoint(run("lfg", tmp_path / "b", fields, steps=2).checkpoint)
    assert_same_state(a, b)
    other = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, seed=1))
    c = load_checkpoint(run("lfg", tmp_path / "c", fields, steps=2, profile=other).checkpoint)
    assert not torch.equal(a["generator"]["project.weight"], c["generator"]["project.weight"])


#: The voxel baseline with both stabilisers on: their random draws must resume exactly too.
NOISY = dataclasses.replace(SMOKE, voxel_train=dataclasses.replace(SMOKE.voxel_train, instance_noise=0.2,
                                                                   label_smoothing=0.1))


@pytest.mark.parametrize("kind", ["lfg", "hfg", "voxel"])
def test_killed_and_resumed_run_ends_bit_identical(tmp_path, fields, monkeypatch, kind):
    profile = NOISY if kind == "voxel" else SMOKE

    def run(kind, out, fields, **kw):
        return globals()["run"](kind, out, fields, profile=profile, **kw)

    straight = run(kind, tmp_path / "straight", fields, steps=4)

    class Killed(Exception):
        pass

    original = Trainer.train_step

    def dies_after_step_3(self):
        stats = original(self)
        if stats.step == 3:
            raise Killed
        return stats

    out = tmp_path / "resumed"
    monkeypatch.setattr(Trainer, "train_step", dies_after_step_3)
    with pytest.raises(Killed):
        run(kind, out, fields, steps=4)  # checkpoint_every = 2: the file holds step 2
    monkeypatch.setattr(Trainer, "train_step", original)
    assert load_checkpoint(out / CHECKPOINT_NAME)["step"] == 2
    with open(out / "log.csv", "a") as fh:  # a row the killed run wrote after its checkpoint
        fh.write("3,9,9,9,0.5,0,0,1.0\n")
    with pytest.raises(FileExistsError):
        run(kind, out, fields, steps=4)
    resumed = run(kind, out, fields, steps=4, resume=True)
    assert resumed.resumed_from == 2 and resumed.step == 4
    assert_same_state(load_checkpoint(straight.checkpoint), load_checkpoint(resumed.checkpoint))
    rows_a, rows_b = read_log(straight.out_dir / "log.csv"), read_log(out / "log.csv")
    assert [r["step"] for r in rows_b] == ["1", "2", "3", "4"]
    for ra, rb in zip(rows_a, rows_b):
        assert {k: v for k, v in ra.items() if k != "seconds"} == {k: v for k, v in rb.items() if k != "seconds"}
    # Resuming a finished run trains nothing more; a longer run continues it.
    assert run(kind, out, fields, steps=4, resume=True).last is None
    assert run(kind, out, fields, steps=5, resume=True).step == 5


def test_divergence_stops_and_keeps_last_good_checkpoint(tmp_path, fields, monkeypatch):
    original = Trainer.train_step

    def poisoned(self):
        if self.step == 2:  # the third step runs with NaN generator weights
            with torch.no_grad():
                for p in self.G.parameters():
                    p.fill_(float("nan"))
        return original(self)

    monkeypatch.setattr(Trainer, "train_step", poisoned)
    with pytest.raises(TrainingDiverged, match=r"step 3.*last good checkpoint.*step 2"):
        run("lfg", tmp_path, fields, steps=4)
    ckpt = load_checkpoint(tmp_path / CHECKPOINT_NAME)
    assert ckpt["step"] == 2
    assert all(torch.isfinite(v).all() for v in ckpt["generator"].values() if v.is_floating_point())
    rows = read_log(tmp_path / "log.csv")
    assert rows[-1]["step"] == "3" and rows[-1]["loss_d"] == "nan"


def test_run_folder_contents(tmp_path, fields):
    result = run("voxel", tmp_path, fields, steps=2)
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) >= sorted(
        ["checkpoint.pt", "config.yaml", "generator.pt", "log.csv"]
    )
    assert load_profile(tmp_path / "config.yaml").train.steps == 2  # the resolved profile loads back
    assert [r["step"] for r in read_log(tmp_path / "log.csv")] == ["1", "2"]
    assert result.checkpoint == tmp_path / CHECKPOINT_NAME and 0 <= result.skip_rate <= 1


def test_unknown_config_key_is_an_error(tmp_path, fields):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train:\n  lr: 0.1\n")
    with pytest.raises(ConfigError, match="train.lr"):
        run("lfg", tmp_path / "out", fields, profile=load_profile(bad))
    with pytest.raises(TypeError, match="load_profile"):  # a name is resolved at the edge, never here
        run("lfg", tmp_path / "out", fields, profile="smoke")


def test_wrong_field_shape_and_kind_are_errors(tmp_path, fields):
    with pytest.raises(ValueError, match="expected fields"):
        run("lfg", tmp_path, fields[:, :8])
    with pytest.raises(ValueError, match="unknown model kind"):
        run("gan", tmp_path, fields)


def test_cli_arguments_reach_train(monkeypatch, tmp_path):
    seen = {}

    def fake_train(kind, profile, category, out_dir, **kw):
        seen.update(kind=kind, profile=profile, category=category, out_dir=out_dir, **kw)
        raise TrainingDiverged("diverged at step 1")

    monkeypatch.setattr(training, "train", fake_train)
    from paper_repro.cli import main

    rc = main(["train", "hfg", "--profile", "smoke", "--class", "table", "--out", str(tmp_path), "--resume",
               "--steps", "3", "--device", "cpu", "--no-progress"])
    assert rc == 1
    assert seen["kind"] == "hfg" and seen["category"] == "table" and seen["steps"] == 3 and seen["resume"]
    assert seen["out_dir"] == tmp_path and seen["device"] == "cpu" and seen["progress"] is False
    assert seen["profile"] == load_profile("smoke")
    rc = main(["train", "lfg", "--profile", "smoke", "--out", str(tmp_path), "--set", "data.truncation=0.125",
               "--set", "lfg.channels=[8, 4]", "--no-progress"])
    assert rc == 1 and seen["profile"].data.truncation == 0.125 and seen["profile"].lfg.channels == (8, 4)
    for bad in ("truncation=0.1", "data.truncation", "data.nope=1", "data.truncation=-1"):
        assert main(["train", "lfg", "--profile", "smoke", "--set", bad]) == 2, bad


# --------------------------------------------------------------------------- two processes
@pytest.mark.filterwarnings("ignore:quality monitor:UserWarning")  # smoke data: too few val shapes, as warned
def test_cli_trains_on_a_built_dataset(tmp_path):
    """``paper-repro train`` end to end: builds the smoke dataset, trains, records its hash."""
    from paper_repro.cli import main
    from paper_repro.data import ensure_dataset, load_manifest

    data_root, out = tmp_path / "data", tmp_path / "run"
    dataset = ensure_dataset(SMOKE, ["chair"], root=data_root, workers=1, progress=False)
    argv = ["train", "voxel", "--profile", "smoke", "--class", "chair", "--out", str(out), "--data-root",
            str(data_root), "--device", "cpu", "--no-progress"]
    assert main(argv + ["--steps", "2"]) == 0
    ckpt = load_checkpoint(out / CHECKPOINT_NAME, kind="voxel")
    assert ckpt["step"] == 2 and ckpt["category"] == "chair"
    assert ckpt["manifest_hash"] == load_manifest(dataset, "chair")["manifest_hash"]
    assert main(argv + ["--steps", "4"]) == 1  # a checkpoint exists: neither --resume nor --overwrite
    assert main(argv + ["--steps", "4", "--resume"]) == 0
    assert load_checkpoint(out / CHECKPOINT_NAME)["step"] == 4


def test_two_process_torchrun_run_agrees_across_ranks(tmp_path, fields):
    """Two gloo processes launched by ``torch.distributed.run``. A skip threshold near chance
    makes the run mix skipped and trained discriminator steps, so both paths run under DDP;
    every checkpoint checks that the ranks' parameters agree."""
    np.save(tmp_path / "fields.npy", fields)
    profile = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, d_skip_accuracy=0.55))
    (tmp_path / "profile.yaml").write_text(yaml.safe_dump(profile_to_dict(profile)))
    out = tmp_path / "run"
    (tmp_path / "run.py").write_text(
        "import numpy as np\n"
        "from paper_repro.config import load_profile\n"
        "from paper_repro.training import train_on_arrays\n"
        f"train_on_arrays('lfg', load_profile({str(tmp_path / 'profile.yaml')!r}), np.load({str(tmp_path / 'fields.npy')!r}), "
        f"{str(out)!r}, category='chair', manifest_hash='test', steps=6, progress=False, device='cpu')\n"
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO_ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--standalone",
         str(tmp_path / "run.py")],
        capture_output=True, text=True, timeout=180, env=env, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    ckpt = load_checkpoint(out / CHECKPOINT_NAME, kind="lfg")
    assert ckpt["step"] == 6 and ckpt["world_size"] == 2
    assert len(ckpt["fingerprints"]) == 2 and len(set(ckpt["fingerprints"])) == 1
    g, d = build_models("lfg", SMOKE)
    g.load_state_dict(ckpt["generator"])
    d.load_state_dict(ckpt["discriminator"])
    assert ckpt["fingerprints"][0] == state_fingerprint(g) + ":" + state_fingerprint(d)
    rows = read_log(out / "log.csv")
    assert [r["step"] for r in rows] == [str(i) for i in range(1, 7)]  # rank 0 alone logs
    assert {r["d_skipped"] for r in rows} == {"0", "1"}


# --------------------------------------------------------------------------- devices, command line
def test_resolve_device():
    from paper_repro.training import DeviceError, resolve_device

    auto = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    assert resolve_device(None) == resolve_device("auto") == auto
    assert resolve_device("cpu") == resolve_device(torch.device("cpu")) == torch.device("cpu")
    with pytest.raises(DeviceError, match="unknown device 'gpu'"):
        resolve_device("gpu")
    if not torch.cuda.is_available():
        with pytest.raises(DeviceError, match="CUDA is not available"):
            resolve_device("cuda:0")
    else:
        with pytest.raises(DeviceError, match="CUDA device"):
            resolve_device(f"cuda:{torch.cuda.device_count()}")


def test_weight_average_follows_g_never_feeds_back_and_resumes(tmp_path, fields, monkeypatch):
    """``train.ema_decay``: the same G with or without the average; the average is the
    warm-up EMA of G's states, is exported and loaded for sampling, and resumes exactly."""
    from paper_repro.training import EMA, load_generator

    ema = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, ema_decay=0.9))
    plain = load_checkpoint(run("lfg", tmp_path / "plain", fields, steps=3).checkpoint)
    averaged = run("lfg", tmp_path / "ema", fields, steps=3, profile=ema)
    with_avg = load_checkpoint(averaged.checkpoint)
    assert_same_state(plain, with_avg)  # training is untouched
    assert "generator_ema" not in plain and with_avg["generator_ema"]["updates"] == 3

    # The average by hand: d_t = min(0.9, (1 + t) / (10 + t)) over G's states after each step.
    states = []
    original = Trainer.train_step

    def record(self):
        stats = original(self)
        states.append({k: v.detach().clone() for k, v in self.G.state_dict().items()})
        return stats

    monkeypatch.setattr(Trainer, "train_step", record)
    run("lfg", tmp_path / "again", fields, steps=3, profile=ema)
    monkeypatch.setattr(Trainer, "train_step", original)
    torch.manual_seed(training.run_seed(ema.train.seed, "chair", "lfg"))
    G0, _ = build_models("lfg", ema)  # the averaged copy starts from G's initial state
    expect = {k: v.clone() for k, v in G0.state_dict().items()}
    for t, s in enumerate(states):
        d = min(0.9, (1 + t) / (10 + t))
        expect = {k: (d * expect[k] + (1 - d) * s[k]) if s[k].is_floating_point() else s[k] for k in s}
    for k, v in with_avg["generator_ema"]["weights"].items():
        torch.testing.assert_close(v, expect[k], rtol=1e-5, atol=1e-6, msg=k)
    assert not torch.equal(with_avg["generator_ema"]["weights"]["project.weight"],
                           with_avg["generator"]["project.weight"])

    # Sampling and the exported weights use the average; the raw generator stays reachable.
    G, _, meta = load_generator(averaged.out_dir, "lfg")
    assert meta["averaged"] and torch.equal(G.state_dict()["project.weight"],
                                            with_avg["generator_ema"]["weights"]["project.weight"])
    raw, _, meta = load_generator(averaged.checkpoint, "lfg", averaged=False)
    assert not meta["averaged"] and torch.equal(raw.state_dict()["project.weight"],
                                                with_avg["generator"]["project.weight"])
    _, _, meta = load_generator(averaged.weights, "lfg")
    assert meta["averaged"]
    with pytest.raises(training.CheckpointError, match="holds only the averaged"):
        load_generator(averaged.weights, "lfg", averaged=False)
    with pytest.raises(training.CheckpointError, match="no weight average"):
        load_generator(tmp_path / "plain", "lfg", averaged=True)
    with pytest.raises(ValueError, match="ema decay must be in"):
        EMA(G, 1.0)

    # Resumed halfway, the average ends bit-identical; a profile that changes it is refused.
    out = tmp_path / "resumed"
    run("lfg", out, fields, steps=2, profile=ema)
    resumed = load_checkpoint(run("lfg", out, fields, steps=3, profile=ema, resume=True).checkpoint)
    assert_same_state(with_avg, resumed, keys=("generator", "generator_ema", "step"))
    other = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, ema_decay=0.5))
    with pytest.raises(training.CheckpointError, match="train.ema_decay"):
        run("lfg", out, fields, steps=4, profile=other, resume=True)


@pytest.mark.parametrize("kind", ["lfg", "hfg"])
def test_bfloat16_precision_runs_convolutions_in_bfloat16_and_keeps_float32_state(tmp_path, fields, kind,
                                                                                  monkeypatch):
    """``train.precision: bfloat16``: the networks' convolutions see bfloat16 inputs during a
    step (autocast), while weights, optimiser state and losses stay float32, and the trained
    weights stay close to the float32 run's from the same seed (mixed precision, not another
    model)."""
    bf16 = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, precision="bfloat16"))
    seen = set()

    def spy(module, inputs, output):
        seen.add(output.dtype)

    handles = []
    original_init = Trainer.__init__

    def init(self, *a, **kw):
        original_init(self, *a, **kw)
        for m in list(self.G.modules()) + list(self.D.modules()):
            if isinstance(m, (nn.Conv3d, nn.ConvTranspose3d)):
                handles.append(m.register_forward_hook(spy))

    monkeypatch.setattr(Trainer, "__init__", init)
    mixed = load_checkpoint(run(kind, tmp_path / "bf16", fields, steps=2, profile=bf16).checkpoint)
    monkeypatch.setattr(Trainer, "__init__", original_init)
    assert seen == {torch.bfloat16}
    plain = load_checkpoint(run(kind, tmp_path / "fp32", fields, steps=2).checkpoint)
    for part in ("generator", "discriminator"):
        for name, value in mixed[part].items():
            if value.is_floating_point():
                assert value.dtype == torch.float32, (part, name)
                torch.testing.assert_close(value, plain[part][name], rtol=0.05, atol=2e-3, msg=f"{part}.{name}")
    exp_avg = [s["exp_avg"] for s in mixed["optimizer_g"]["state"].values()]
    assert exp_avg and all(t.dtype == torch.float32 for t in exp_avg)
    differs = [name for name, value in mixed["generator"].items()
               if value.is_floating_point() and not torch.equal(value, plain["generator"][name])]
    assert differs  # the arithmetic really changed


def test_an_unknown_precision_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match="train.precision"):
        dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, precision="float16"))
