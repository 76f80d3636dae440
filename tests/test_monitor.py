"""The quality monitor: what it measures on known fields, that it changes nothing in a run,
and that it keeps one row per checkpoint across a resume."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from conftest import random_spheres, sphere_sdf
from paper_repro.config import load_profile
from paper_repro.evaluation import QualityMonitor, read_quality
from paper_repro.paths import QUALITY_NAME
from paper_repro.training import load_checkpoint, train_on_arrays

SMOKE = load_profile("smoke")
R = SMOKE.data.resolution


class Constant(nn.Module):
    """A 'generator' that returns the same field for every latent: (B, z) -> (B, 1, R, R, R)."""

    def __init__(self, field: np.ndarray) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.zeros(1))
        self.field = torch.from_numpy(np.asarray(field, np.float32))

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.field.expand(len(z), 1, *self.field.shape) + 0 * self.w


def test_known_fields(tmp_path):
    monitor = QualityMonitor("lfg", SMOKE, tmp_path, samples=4)
    whole = monitor.measure(Constant(sphere_sdf(R, 0.3)))
    assert whole["samples"] == 4 and whole["largest_piece_median"] == 1.0 and whole["whole"] == 1.0
    assert whole["no_surface"] == 0.0
    two = np.maximum(sphere_sdf(R, 0.2, (-0.22, 0, 0)), sphere_sdf(R, 0.12, (0.25, 0, 0)))  # two pieces
    split = monitor.measure(Constant(two))
    assert 0.6 < split["largest_piece_median"] < 0.85 and split["whole"] == 0.0
    empty = monitor.measure(Constant(np.full((R, R, R), -1.0)))
    assert empty["largest_piece_median"] == 0.0 and empty["no_surface"] == 1.0
    voxel = QualityMonitor("voxel", SMOKE, tmp_path, samples=2).measure(Constant(sphere_sdf(R, 0.3) > 0))
    assert voxel["whole"] == 1.0  # occupancy meshed at 0.5


def test_monitoring_changes_nothing_and_logs_each_checkpoint(tmp_path):
    fields = random_spheres(10, R)
    plain = train_on_arrays("lfg", SMOKE, fields, tmp_path / "plain", category="chair", manifest_hash="t",
                            progress=False)
    monitor = QualityMonitor("lfg", SMOKE, tmp_path / "watched", samples=3)
    watched = train_on_arrays("lfg", SMOKE, fields, tmp_path / "watched", category="chair", manifest_hash="t",
                              progress=False, on_checkpoint=monitor)
    a = load_checkpoint(plain.checkpoint)["generator"]
    b = load_checkpoint(watched.checkpoint)["generator"]
    assert all(torch.equal(a[k], b[k]) for k in a)  # the same weights, with or without the monitor
    rows = read_quality(tmp_path / "watched" / QUALITY_NAME)
    every = SMOKE.train.checkpoint_every
    assert [r["step"] for r in rows] == list(range(every, SMOKE.train.steps + 1, every))
    assert all(r["samples"] == 3 and 0.0 <= r["largest_piece_median"] <= 1.0 for r in rows)


def test_a_resumed_run_replaces_the_rows_of_the_steps_it_redoes(tmp_path):
    out = tmp_path / "run"
    monitor = QualityMonitor("lfg", SMOKE, out, samples=2)
    gen = Constant(sphere_sdf(R, 0.3))
    for step in (2, 4, 6):
        monitor(step, gen)
    monitor(4, Constant(np.full((R, R, R), -1.0)))  # resumed from step 2: step 4 is measured again
    rows = read_quality(out / QUALITY_NAME)
    assert [r["step"] for r in rows] == [2, 4] and rows[1]["no_surface"] == 1.0


def test_quality_curves_figure(tmp_path):
    from paper_repro.figures import quality_curves

    monitor = QualityMonitor("lfg", SMOKE, tmp_path / "run", samples=2)
    for step in (2, 4):
        monitor(step, Constant(sphere_sdf(R, 0.3)))
    fig = quality_curves({"chair": tmp_path / "run"}, title="t")
    lines = [ax.get_lines() for ax in fig.axes]
    assert len(fig.axes) == 2 and all(len(ls) == 1 for ls in lines)
    assert list(lines[1][0].get_xdata()) == [2, 4] and list(lines[1][0].get_ydata()) == [1.0, 1.0]


def test_set_metrics_against_a_reference_show_a_collapse(tmp_path):
    """One shape for every latent covers one reference shape of four: COV-CD = 1/4; MMD-CD is
    the mean over references of their Chamfer distance to that sphere, about 2 (r - 0.3)^2
    plus the point-sampling floor; without a reference the columns are NaN."""
    radii = (0.18, 0.24, 0.3, 0.36)
    reference = np.stack([sphere_sdf(R, r) for r in radii])
    monitor = QualityMonitor("lfg", SMOKE, tmp_path, samples=4, reference=lambda: reference, points=256)
    collapsed = monitor.measure(Constant(sphere_sdf(R, 0.3)))
    assert collapsed["cov_cd"] == 0.25
    analytic = np.mean([2 * (r - 0.3) ** 2 for r in radii])  # 0.0108, concentric spheres
    assert analytic < collapsed["mmd_cd"] < analytic + 0.006
    assert collapsed["one_nna_cd"] >= 0.5
    bare = QualityMonitor("lfg", SMOKE, tmp_path, samples=2).measure(Constant(sphere_sdf(R, 0.3)))
    assert all(np.isnan(bare[k]) for k in ("mmd_cd", "cov_cd", "one_nna_cd"))


def test_a_run_with_a_weight_average_measures_both_on_the_same_latents(tmp_path):
    import dataclasses

    from paper_repro.paths import QUALITY_EMA_NAME
    from paper_repro.training import load_generator

    ema = dataclasses.replace(SMOKE, train=dataclasses.replace(SMOKE.train, ema_decay=0.9))
    monitor = QualityMonitor("lfg", ema, tmp_path / "run", samples=3)
    train_on_arrays("lfg", ema, random_spheres(10, R), tmp_path / "run", category="chair", manifest_hash="t",
                    progress=False, on_checkpoint=monitor)
    raw, avg = read_quality(tmp_path / "run" / QUALITY_NAME), read_quality(tmp_path / "run" / QUALITY_EMA_NAME)
    assert [r["step"] for r in raw] == [r["step"] for r in avg] == list(range(2, ema.train.steps + 1, 2))
    # The last averaged row is the final average's measure, on the monitor's fixed latents.
    G, _, _ = load_generator(tmp_path / "run", "lfg")
    again = monitor.measure(G)
    assert again["largest_piece_median"] == pytest.approx(avg[-1]["largest_piece_median"], rel=1e-5)  # csv: 6 digits
    assert again["whole"] == avg[-1]["whole"]
