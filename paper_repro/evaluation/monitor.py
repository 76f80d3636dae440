"""Sample quality while a model trains: whole shapes from a fixed latent batch, per checkpoint.

:class:`QualityMonitor` is the ``on_checkpoint`` hook of :func:`paper_repro.training.train`:
after every checkpoint it draws the same ``samples`` latent vectors (seeded apart from the
training's own draws), runs the generator in eval mode without gradients, meshes each output
by marching cubes (no smoothing, every piece kept) and appends one row to the run's
:data:`~paper_repro.paths.QUALITY_NAME`:

``step, samples, largest_piece_median, whole, no_surface, mmd_cd, cov_cd, one_nna_cd, seconds``

with :func:`paper_repro.metrics.largest_piece_share` per sample (``whole`` is the fraction
of samples with a share of at least 0.9; ``no_surface`` those without a surface, share 0).
Given ``reference`` fields (the CLI passes the class's validation split), the set metrics of
:func:`paper_repro.metrics.point_set_metrics` compare the samples that have a surface with
the reference's meshes, ``points`` surface points each (fewer than the evaluation's 2048: a
trend, not the table's number); without a reference, or with fewer than two sampled
surfaces, they are NaN. COV-CD is what shows a collapse: one shape for every latent covers
one reference shape.
It reads the generator and draws from its own ``torch.Generator`` only, so monitoring changes
nothing in the run: the same seed gives the same weights with or without it. The raw output
is measured (the LFG before its low-pass, the voxel baseline's occupancy at 0.5): what the
generator itself has learnt, at the cost of a few seconds per checkpoint. A run that keeps a
weight average (``train.ema_decay``) has it measured too, on the same latents, into
:data:`~paper_repro.paths.QUALITY_EMA_NAME`: one run compares the two.
"""

from __future__ import annotations

import csv
import io
import math
import time
import warnings
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from ..config import Profile
from ..io import atomic_write_text
from ..kinds import KINDS, LATENT_KINDS
from ..mesh import field_to_mesh
from ..metrics import largest_piece_share, point_set_metrics, sample_surface_points_batch
from ..models.lfg import sample_z
from ..paths import QUALITY_EMA_NAME, QUALITY_NAME

__all__ = ["QUALITY_COLUMNS", "SET_COLUMNS", "SURFACE_LEVELS", "QualityMonitor", "read_quality", "wholeness"]

QUALITY_COLUMNS = ("step", "samples", "largest_piece_median", "whole", "no_surface", "mmd_cd", "cov_cd",
                   "one_nna_cd", "seconds")
SET_COLUMNS = ("mmd_cd", "cov_cd", "one_nna_cd")

#: Iso level of each latent generator's output: the tanh SDF's zero, the occupancy's half.
SURFACE_LEVELS = {name: KINDS[name].surface_level for name in LATENT_KINDS}

#: Share of area in the largest piece above which a sample counts as whole.
WHOLE = 0.9


class QualityMonitor:
    """Largest-piece share of ``samples`` fixed latents, logged at every checkpoint.

    Parameters
    ----------
    kind : ``"lfg"`` or ``"voxel"`` (the conditional HFG has no latent to fix).
    profile : gives the latent size.
    out_dir : the run folder; rows go to ``out_dir / QUALITY_NAME``.
    samples : latent vectors per measurement.
    seed : seed of the fixed latents (the same for every checkpoint and on resume).
    reference : (M, R, R, R) raw SDF fields (positive inside) the set metrics compare with, or
        a callable returning them, called at the first measurement (after the training has
        built its dataset); None leaves those columns NaN.
    points : surface points per shape for the set metrics.
    """

    def __init__(self, kind: str, profile: Profile, out_dir: str | Path, *, samples: int = 32, seed: int = 0,
                 reference: np.ndarray | Callable[[], np.ndarray] | None = None, points: int = 512) -> None:
        if kind not in SURFACE_LEVELS:
            raise ValueError(f"quality monitoring is for latent generators {tuple(SURFACE_LEVELS)}, not {kind!r}")
        if samples < 1:
            raise ValueError(f"samples must be >= 1, got {samples}")
        z_dim = KINDS[kind].z_dim(profile)
        self.level = SURFACE_LEVELS[kind]
        self.path = Path(out_dir) / QUALITY_NAME
        self.z = sample_z(samples, z_dim, generator=torch.Generator().manual_seed(1_000_003 + int(seed)))  # (n, z)
        self.points, self.seed = int(points), int(seed)
        self._reference = reference
        self._reference_points: np.ndarray | None = None  # (M, points, 3), world units

    def reference_points(self) -> np.ndarray | None:
        """Surface points of the reference shapes, (M, points, 3) world units, sampled once;
        None without a reference or with fewer than two reference surfaces (then warned once)."""
        if self._reference is not None:
            fields = self._reference() if callable(self._reference) else self._reference
            self._reference = None
            meshes = [field_to_mesh(f, 0.0, smooth="none", allow_empty=True) for f in np.asarray(fields)]
            meshes = [m for m in meshes if len(m.faces)]
            if len(meshes) >= 2:
                self._reference_points = sample_surface_points_batch(meshes, self.points, seed=self.seed + 17)
            else:
                warnings.warn(f"quality monitor: {len(meshes)} reference shapes with a surface, set metrics "
                              "need 2; their columns stay NaN", stacklevel=2)
        return self._reference_points

    def measure(self, generator: nn.Module) -> dict[str, float]:
        """The quality of ``generator``'s samples of the fixed latents (the module is left as found)."""
        start = time.perf_counter()
        was_training = generator.training
        generator.eval()
        try:
            with torch.no_grad():
                device = next(generator.parameters()).device
                fields = generator(self.z.to(device)).float().cpu().numpy()[:, 0]  # (n, R, R, R)
        finally:
            generator.train(was_training)
        meshes, row = wholeness(fields, self.level)
        row.update(dict.fromkeys(SET_COLUMNS, math.nan))
        reference = self.reference_points()
        surfaced = [m for m in meshes if len(m.faces)]
        if reference is not None and len(surfaced) >= 2:
            generated = sample_surface_points_batch(surfaced, self.points, seed=self.seed + 29)
            found = point_set_metrics(generated, reference)
            row.update({k: float(found[k]) for k in SET_COLUMNS})
        return {**row, "seconds": time.perf_counter() - start}

    def __call__(self, step: int, generator: nn.Module, averaged: nn.Module | None = None) -> None:
        """Measure and write the row of ``step``, replacing rows of this step or later (left by a
        killed run that is now resumed); the weight average ``averaged``, when given, is
        measured on the same latents into :data:`~paper_repro.paths.QUALITY_EMA_NAME`."""
        _write_row(self.path, {"step": int(step), **self.measure(generator)})
        if averaged is not None:
            _write_row(self.path.with_name(QUALITY_EMA_NAME), {"step": int(step), **self.measure(averaged)})


def wholeness(fields: np.ndarray, level: float = 0.0) -> tuple[list, dict[str, float]]:
    """How whole the shapes of ``fields`` are, meshed as the monitor meshes samples.

    Parameters
    ----------
    fields : (n, R, R, R) fields, positive inside (a generator's output or raw data).
    level : the iso level (0 for SDFs, 0.5 for occupancy).

    Returns
    -------
    meshes : the n raw marching-cubes meshes (no smoothing, every piece kept).
    row : ``samples``, ``largest_piece_median`` (of :func:`~paper_repro.metrics.largest_piece_share`),
        ``whole`` (fraction with a share >= :data:`WHOLE`), ``no_surface`` (fraction without a zero crossing).
    """
    meshes = [field_to_mesh(f, level, smooth="none", allow_empty=True) for f in fields]
    shares = np.array([largest_piece_share(m) for m in meshes])
    empty = np.array([not ((f > level).any() and (f < level).any()) for f in fields])
    return meshes, {"samples": len(shares), "largest_piece_median": float(np.median(shares)),
                    "whole": float(np.mean(shares >= WHOLE)), "no_surface": float(np.mean(empty))}


def _write_row(path: Path, row: dict) -> None:
    kept = [r for r in read_quality(path) if r["step"] < row["step"]] if path.is_file() else []
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=QUALITY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in [*kept, row]:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_text(path, buf.getvalue())


def read_quality(path: str | Path) -> list[dict]:
    """The rows of a :data:`~paper_repro.paths.QUALITY_NAME` file (numbers parsed), by step."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = [{k: (int(v) if k in ("step", "samples") else float(v)) for k, v in r.items() if v is not None}
                for r in csv.DictReader(fh)]
    return sorted(rows, key=lambda r: r["step"])
