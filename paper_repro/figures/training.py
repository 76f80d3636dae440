"""Figures of paper Sec. 4 (training): the curves of one or more runs, read from their logs.

A run's log is the ``log.csv`` that :mod:`paper_repro.training` writes in its run folder
(columns :data:`paper_repro.training.LOG_COLUMNS`, one row per logged generator step); its
``quality.csv`` (:class:`paper_repro.evaluation.QualityMonitor`, one row per checkpoint) says
how whole the samples of fixed latents are and, when the run was monitored against a
reference split, how well they cover it (COV-CD) and how apart from it they are (1-NNA-CD).
Only runs trained with the monitor (``paper-repro train``, whose ``--monitor`` is on by default)
have one; :func:`with_quality` picks those out. A run with a weight average (``train.ema_decay``)
also has ``quality_ema.csv``, measured on the same latents: the curves draw it solid, as it is
the generator that samples (and is shipped), and the raw generator's dashed.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..evaluation.monitor import read_quality
from ..paths import LOG_NAME, QUALITY_EMA_NAME, QUALITY_NAME

__all__ = ["training_curves", "quality_curves", "with_quality"]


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


def _quality_path(path: str | Path) -> Path:
    """A run folder's ``quality.csv`` (see :mod:`paper_repro.evaluation.monitor`), or the CSV itself."""
    path = Path(path)
    return path / QUALITY_NAME if path.is_dir() else path


def with_quality(runs: Mapping[str, str | Path | None], *, note: bool = True) -> dict[str, Path]:
    """The runs that recorded their sample quality: label -> their ``quality.csv``.

    Parameters
    ----------
    runs : run label -> run folder, its ``quality.csv``, or None (e.g. no shipped model).
    note : print one line naming the runs left out, and where their file was looked for.
    """
    found, missing = {}, []
    for label, p in runs.items():
        path = None if p is None else _quality_path(p)
        if path is not None and path.is_file():
            found[label] = path
        else:
            missing.append(f"{label} ({path if path is not None else 'no run folder'})")
    if note and missing:
        print(f"no {QUALITY_NAME} for {', '.join(missing)}; `paper-repro train` records one "
              "(its --monitor, on by default for lfg and voxel)")
    return found


def training_curves(logs: Mapping[str, str | Path], *, window: int = 20, title: str | None = None,
                    quality: bool = False) -> Figure:
    """Loss, discriminator accuracy and skip rate of one or more runs (paper Sec. 4.3).

    Parameters
    ----------
    logs : run label (e.g. ``"chair"``) -> its run folder or its ``log.csv``.
    window : running mean over up to ``window`` logged rows (fewer for short logs, so a
        smoke run of a few steps still shows a curve).
    title : figure title, e.g. ``"LFG training, cpu profile"``.
    quality : add a second row with the :func:`quality_curves` panels of the runs whose
        folder (the log's folder) holds a ``quality.csv`` (:func:`with_quality`, which notes
        the others); with none, the figure has the first row only.

    Panels: discriminator loss, generator loss (including ``lambda * L1`` for the HFG), the
    HFG's L1 term when a run has one, discriminator accuracy on a batch with the 80 %
    threshold above which the next discriminator step is skipped, and the running skip rate.
    """
    data = {label: _read_log(_log_path(p)) for label, p in logs.items()}
    panels = [("loss_d", "discriminator loss"), ("loss_g", "generator loss")]
    if any("loss_l1" in c and np.nanmax(np.abs(c["loss_l1"])) > 0 for c in data.values()):
        panels.append(("loss_l1", "L1 term |G(low) - high|"))
    panels += [("d_acc", "discriminator accuracy"), ("skip_rate", "D-step skip rate (cumulative)")]
    rows = _read_quality_runs(with_quality({k: _log_path(p).parent for k, p in logs.items()})) if quality else {}
    fig = Figure(figsize=(3.6 * len(panels), 3.2 * (2 if rows else 1)), layout="constrained")
    top = fig.subfigures(2, 1) if rows else (fig,)
    axes = top[0].subplots(1, len(panels))
    colors = {label: f"C{i}" for i, label in enumerate(data)}  # one colour per run in both rows
    for label, cols in data.items():
        for ax, (key, _) in zip(axes, panels):
            if key not in cols:
                continue
            y = cols[key]
            w = max(1, min(window, len(y) // 5))
            smooth = np.convolve(np.nan_to_num(y), np.ones(w) / w, mode="valid")
            ax.plot(cols["step"][w - 1:], smooth, label=label, color=colors[label],
                    marker="." if len(smooth) < 20 else None)
    for ax, (key, name) in zip(axes, panels):
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("generator step")
        if key in ("d_acc", "skip_rate"):
            ax.set_ylim(-0.02, 1.02)
    acc = [k for k, _ in panels].index("d_acc")
    axes[acc].axhline(0.8, color="grey", ls="--", lw=0.8, label="skip threshold")
    axes[acc].legend(fontsize=8)
    axes[0].legend(fontsize=8)
    if rows:
        _draw_quality(top[1], rows, colors)
        top[1].suptitle("sample quality of fixed latents, per checkpoint", fontsize=10)
    if title:
        fig.suptitle(title)
    return fig


#: The panels of :func:`quality_curves`: column of ``quality.csv``, title, reference line
#: (or None). The set metrics (COV-CD, 1-NNA-CD) are drawn only where a run recorded them.
_QUALITY_PANELS = (
    ("largest_piece_median", "largest piece: median share of area", None),
    ("whole", "whole: samples with share >= 0.9", None),
    ("cov_cd", "COV-CD: reference shapes covered", None),
    ("one_nna_cd", "1-NNA-CD (0.5: indistinguishable)", 0.5),
)
_SET_PANELS = ("cov_cd", "one_nna_cd")


def _read_quality_runs(runs: Mapping[str, str | Path]) -> dict[str, tuple[list[dict], list[dict] | None]]:
    """label -> (the rows of its ``quality.csv``, the rows of the ``quality_ema.csv`` beside it,
    the weight average's, or None) (:func:`~paper_repro.evaluation.monitor.read_quality`)."""
    out = {}
    for label, p in runs.items():
        path = _quality_path(p)
        averaged = path.with_name(QUALITY_EMA_NAME)
        out[label] = (read_quality(path), read_quality(averaged) if averaged.is_file() else None)
    return out


def _draw_quality(fig, rows: Mapping[str, tuple[list[dict], list[dict] | None]],
                  colors: Mapping[str, str] | None = None) -> None:
    """The quality panels of ``rows`` (label -> (raw rows, weight-average rows or None)) on
    ``fig`` (a Figure or SubFigure): one solid line per run (in ``colors[label]``, default the
    colour cycle) for the generator that samples (the weight average where the run kept one,
    its raw generator then dashed beside it), finite values only; the set-metric panels only
    where some run has one."""
    def values(run: list[dict], key: str) -> tuple[list[int], list[float]]:
        pts = [(r["step"], r[key]) for r in run if np.isfinite(r.get(key, np.nan))]
        return [p[0] for p in pts], [p[1] for p in pts]

    panels = [p for p in _QUALITY_PANELS
              if p[0] not in _SET_PANELS or any(values(run, p[0])[0] for pair in rows.values()
                                                for run in pair if run is not None)]
    axes = fig.subplots(1, len(panels))
    colors = colors or {label: f"C{i}" for i, label in enumerate(rows)}
    for label, (raw, averaged) in rows.items():
        for ax, (key, _, _) in zip(axes, panels):
            ax.plot(*values(raw if averaged is None else averaged, key), marker=".", label=label, color=colors[label])
            if averaged is not None:
                ax.plot(*values(raw, key), ls="--", lw=0.9, alpha=0.7, color=colors[label])
    for ax, (_, name, ref) in zip(axes, panels):
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("generator step")
        ax.set_ylim(-0.02, 1.02)
        if ref is not None:
            ax.axhline(ref, color="grey", ls="--", lw=0.8)
    handles, labels = axes[0].get_legend_handles_labels()
    if any(averaged is not None for _, averaged in rows.values()):
        handles.append(Line2D([], [], color="grey", ls="--", lw=0.9))
        labels.append("raw G (solid: weight average)")
    axes[0].legend(handles, labels, fontsize=8)


def quality_curves(runs: Mapping[str, str | Path], *, title: str | None = None) -> Figure:
    """How whole a run's samples are as it trains, and how well they cover the reference.

    Parameters
    ----------
    runs : run label -> its run folder (holding ``quality.csv``) or the CSV itself.
    title : figure title.

    Panels, one line per run against the generator step: the median share of surface area in
    the largest connected piece, the fraction of samples that are whole (share >= 0.9), and,
    when some run recorded them (finite ``cov_cd``, ``one_nna_cd``), COV-CD (the fraction of
    reference shapes that are some sample's nearest, by Chamfer distance; a collapsed
    generator covers few) and 1-NNA-CD (leave-one-out 1-NN accuracy of telling samples from
    reference shapes; 0.5 is ideal, 1 fully apart).
    """
    rows = _read_quality_runs(runs)
    fig = Figure(layout="constrained")
    _draw_quality(fig, rows)
    fig.set_size_inches(3.8 * len(fig.axes), 3.2)
    if title:
        fig.suptitle(title)
    return fig
