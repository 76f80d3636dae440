"""Figures of paper Sec. 4 (training): the curves of one or more runs, read from their logs.

A run's log is the ``log.csv`` that :mod:`paper_repro.training` writes in its run folder
(columns :data:`paper_repro.training.LOG_COLUMNS`, one row per logged generator step); its
``quality.csv`` (:class:`paper_repro.evaluation.QualityMonitor`, one row per checkpoint) says
how whole the samples of fixed latents are.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

from ..evaluation.monitor import read_quality
from ..paths import LOG_NAME, QUALITY_NAME

__all__ = ["training_curves", "quality_curves"]


def _read_log(path: str | Path) -> dict[str, np.ndarray]:
    """Numeric columns of a training log: name -> (rows,) float64, NaN where a cell is empty."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path}: training log has no rows")
    cols = {}
    for key in rows[0]:
        try:
            cols[key] = np.array([float(r[key]) if r[key] not in ("", None) else np.nan for r in rows])
        except ValueError:
            continue
    return cols


def _log_path(path: str | Path) -> Path:
    """A run folder's ``log.csv`` (see :mod:`paper_repro.training`), or the CSV itself."""
    path = Path(path)
    return path / LOG_NAME if path.is_dir() else path


def training_curves(logs: Mapping[str, str | Path], *, window: int = 20, title: str | None = None) -> Figure:
    """Loss, discriminator accuracy and skip rate of one or more runs (paper Sec. 4.3).

    Parameters
    ----------
    logs : run label (e.g. ``"chair"``) -> its run folder or its ``log.csv``.
    window : running mean over up to ``window`` logged rows (fewer for short logs, so a
        smoke run of a few steps still shows a curve).
    title : figure title, e.g. ``"LFG training (cpu profile)"``.

    Panels: discriminator loss, generator loss (including ``lambda * L1`` for the HFG), the
    HFG's L1 term when a run has one, discriminator accuracy on a batch with the 80 %
    threshold above which the next discriminator step is skipped, and the running skip rate.
    """
    data = {label: _read_log(_log_path(p)) for label, p in logs.items()}
    panels = [("loss_d", "discriminator loss"), ("loss_g", "generator loss")]
    if any("loss_l1" in c and np.nanmax(np.abs(c["loss_l1"])) > 0 for c in data.values()):
        panels.append(("loss_l1", "L1 term |G(low) - high|"))
    panels += [("d_acc", "discriminator accuracy"), ("skip_rate", "D-step skip rate (cumulative)")]
    fig = Figure(figsize=(3.6 * len(panels), 3.2), layout="constrained")
    axes = fig.subplots(1, len(panels))
    for label, cols in data.items():
        for ax, (key, _) in zip(axes, panels):
            if key not in cols:
                continue
            y = cols[key]
            w = max(1, min(window, len(y) // 5))
            smooth = np.convolve(np.nan_to_num(y), np.ones(w) / w, mode="valid")
            ax.plot(cols["step"][w - 1:], smooth, label=label, marker="." if len(smooth) < 20 else None)
    for ax, (key, name) in zip(axes, panels):
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("generator step")
        if key in ("d_acc", "skip_rate"):
            ax.set_ylim(-0.02, 1.02)
    acc = [k for k, _ in panels].index("d_acc")
    axes[acc].axhline(0.8, color="grey", ls="--", lw=0.8, label="skip threshold")
    axes[acc].legend(fontsize=8)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def quality_curves(runs: Mapping[str, str | Path], *, title: str | None = None) -> Figure:
    """How whole a run's samples are as it trains: one line per run and measure.

    Parameters
    ----------
    runs : run label -> its run folder (holding ``quality.csv``) or the CSV itself.
    title : figure title.

    Panels: the median share of surface area in the largest connected piece, and the fraction
    of samples that are whole (share >= 0.9), against the generator step.
    """
    fig = Figure(figsize=(7.6, 3.2), layout="constrained")
    axes = fig.subplots(1, 2)
    for label, p in runs.items():
        path = Path(p) / QUALITY_NAME if Path(p).is_dir() else Path(p)
        rows = read_quality(path)
        steps = [r["step"] for r in rows]
        for ax, key in zip(axes, ("largest_piece_median", "whole")):
            ax.plot(steps, [r[key] for r in rows], marker=".", label=label)
    for ax, name in zip(axes, ("largest piece: median share of area", "whole: samples with share >= 0.9")):
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("generator step")
        ax.set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
