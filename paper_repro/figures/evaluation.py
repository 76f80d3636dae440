"""Figures of paper Sec. 5 (evaluation): the ablation's spectra and metrics, per class and row.

Both read what :func:`paper_repro.evaluation.evaluate` returns, an
:class:`~paper_repro.evaluation.records.EvaluationResult` (or its ``evaluation.json``, read
back with ``EvaluationResult.from_json``): ``settings`` (profile, categories, bootstrap
replicates), ``rows`` (the ablation's rows, in order), ``metrics`` (key, label, scale, which
way is better) and ``classes`` (per class and row: metric intervals and mean spectra).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from ..evaluation.records import EvaluationResult
from ..evaluation.report import SPECTRAL_KEYS
from .layout import collage, mark_cutoff

__all__ = ["EVALUATION_COLORS", "evaluation_spectra_figure", "evaluation_metrics_figure", "novelty_figure"]

#: Colour of each row of the ablation (:data:`paper_repro.evaluation.ROWS`) in its figures.
EVALUATION_COLORS = {
    "train split": "0.45",
    "voxel 3D-GAN": "tab:red",
    "LFG raw": "tab:orange",
    "LFG low-pass": "tab:cyan",
    "LFG + HFG": "tab:blue",
    "LFG + HFG + symmetry": "tab:green",
}


def _record(results: EvaluationResult | Mapping[str, Any]) -> EvaluationResult:
    """The evaluation as a record, also when given the data of ``evaluation.json``."""
    return results if isinstance(results, EvaluationResult) else EvaluationResult.from_json(results)


def evaluation_spectra_figure(results: EvaluationResult | Mapping[str, Any], *, title: str | None = None) -> Figure:
    """Sec. 5 (ablation): radially averaged power spectrum of every SDF row against the data's.

    Parameters
    ----------
    results : what :func:`paper_repro.evaluation.evaluate` returns (or its ``evaluation.json``).

    One panel per class: the test split's spectrum (black, dashed) and each SDF row's mean
    spectrum (tanh units, :func:`paper_repro.spectral.radial_power_spectrum`), log power
    against ``|k|``, with the low-pass cutoff and the box corner ``sqrt(3) c`` dotted. Shells
    with less than ``1e-12`` of the curve's peak power (the low-pass part has none beyond the
    box corner) are not drawn. The voxel baseline is left out: its occupancy is not a distance
    field (the table compares it with the data's occupancy instead).
    """
    results = _record(results)
    # Orders come from the lists: the JSON file stores its mappings with sorted keys.
    classes = {c: results.classes[c] for c in results.settings.categories}
    cutoff = float(results.profile["spectral"]["cutoff"])
    fig = Figure(figsize=(4.2 * len(classes) + 1.6, 3.8), layout="constrained")
    axes = fig.subplots(1, len(classes), squeeze=False, sharey=True)
    for ax, (category, entry) in zip(axes[0], classes.items()):
        data_drawn = False
        for name in results.rows:
            row = entry.rows[name]
            if row.representation != "sdf":
                continue
            spec = row.spectrum
            if not data_drawn:
                k, p = np.asarray(spec.k), np.asarray(spec.power_data)
                keep = p > 1e-12 * p.max()
                ax.semilogy(k[keep], p[keep], color="k", ls="--", lw=1.6, label="data (test split)")
                data_drawn = True
            k, p = np.asarray(spec.k), np.asarray(spec.power)
            keep = p > 1e-12 * p.max(initial=0.0)
            ax.semilogy(k[keep], p[keep], color=EVALUATION_COLORS.get(name), lw=1.1, label=name)
        mark_cutoff(ax, cutoff, corner_label=False)
        ax.set_title(f"{category} (test shapes: {entry.reference.n_shapes}, samples per row: {entry.n})",
                     fontsize=9)
        ax.set_xlabel("|k| (cycles per grid side)")
    axes[0][0].set_ylabel("mean power per mode (tanh units)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=8)
    fig.suptitle(title or f"Power spectra of the ablation's rows vs the data ({results.settings.profile} "
                          "profile; dotted: cutoff c and box corner \u221a3 c)")
    return fig


def evaluation_metrics_figure(results: EvaluationResult | Mapping[str, Any], metrics: Sequence[str] | None = None, *,
                              title: str | None = None) -> Figure:
    """Sec. 5 (ablation): every metric per class and row, bars with 95 % bootstrap whiskers.

    Parameters
    ----------
    results : what :func:`paper_repro.evaluation.evaluate` returns (or its ``evaluation.json``).
    metrics : metric keys to draw (default: all, in the table's order).

    One panel per metric; classes along x, one bar per row (colours :data:`EVALUATION_COLORS`).
    A panel whose positive values span more than two decades is drawn on a log axis. n/a values
    are left empty; the voxel baseline's spectral bars are hatched (they compare occupancy with
    occupancy, not fields with fields). Grey lines mark targets (50 % for 1-NNA, 1 for the
    energy ratio, per class the test shapes' own mean for components).
    """
    results = _record(results)
    info = {m["key"]: m for m in results.metrics}
    keys = list(metrics or info)
    classes = list(results.settings.categories)  # lists keep the order; the JSON sorts keys
    rows = list(results.rows)
    ncols = min(3, len(keys))
    nrows = -(-len(keys) // ncols)
    fig = Figure(figsize=(4.4 * ncols, 3.0 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    width = 0.8 / len(rows)
    for ax, key in zip(axes.flat, keys):
        m = info[key]
        values = []
        for j, name in enumerate(rows):
            for i, category in enumerate(classes):
                ci = results.classes[category].rows[name].metrics.get(key)
                if ci is None:
                    continue
                x = i + (j - (len(rows) - 1) / 2) * width
                est, lo, hi = (v * m["scale"] for v in (ci.estimate, ci.low, ci.high))
                voxel_spectrum = name == "voxel 3D-GAN" and key in SPECTRAL_KEYS
                ax.bar(x, est, width, color=EVALUATION_COLORS.get(name), hatch="//" if voxel_spectrum else None,
                       edgecolor="white" if voxel_spectrum else None)
                ax.errorbar(x, est, yerr=[[est - lo], [hi - est]], color="k", lw=0.8, capsize=2)
                values += [est, lo, hi]
        positive = [v for v in values if v > 0]
        if positive and max(positive) / min(positive) > 100:
            ax.set_yscale("log")
        if not isinstance(m["better"], str):
            ax.axhline(float(m["better"]), color="0.5", lw=0.8, ls="--")
        if m["better"] == "reference":  # each class's test shapes' own value
            for i, category in enumerate(classes):
                target = results.classes[category].reference.metrics.get(key)
                if target is not None:
                    ax.hlines(target * m["scale"], i - 0.45, i + 0.45, color="0.3", lw=1.0, ls="--")
        better = ({"lower": "lower is better", "higher": "higher is better",
                   "reference": "test shapes' value (dashed) is best"}[m["better"]]
                  if isinstance(m["better"], str) else f"{m['better']:g} is best")
        scale = f" (\u00d7{m['scale']:g})" if m["scale"] != 1 else ""
        ax.set_title(f"{m['label']}{scale}: {better}", fontsize=9)
        ax.set_xticks(range(len(classes)), classes)
        ax.set_xlim(-0.5, len(classes) - 0.5)  # keep every class's slot, with or without bars
    for ax in axes.flat[len(keys):]:
        ax.axis("off")
    handles = [Rectangle((0, 0), 1, 1, color=EVALUATION_COLORS.get(name)) for name in rows]
    fig.legend(handles, rows, loc="outside lower center", ncols=min(len(rows), 6), fontsize=8)
    st = results.settings
    fig.suptitle(title or f"Ablation at the {st.profile} profile: estimates with 95 % bootstrap intervals "
                          f"({st.n_boot} replicates)")
    return fig


def novelty_figure(samples: Sequence[np.ndarray], nearest: Sequence[np.ndarray], distances: Sequence[float], *,
                   test_distance: float | None = None, title: str | None = None) -> Figure:
    """Sec. 5 (conclusion): generated samples above their nearest training shapes.

    The paper concludes that its shapes are "different from examples given in the training
    set"; the evaluation's novelty column (``nearest_train_cd``) measures it, and this figure
    shows it.

    Parameters
    ----------
    samples : rendered samples, (H, W, 3) uint8 images (:func:`paper_repro.render.render_meshes`).
    nearest : the rendered nearest training shape of each sample, same sizes.
    distances : Chamfer distance of each sample to its nearest training shape (squared
        unit-cube units, as ``per_sample["nearest_train_cd"]``); shown ×1000 above each column.
    test_distance : the test shapes' own median nearest-train distance (the reference's
        ``nearest_train_cd``), quoted under the title as the scale of "different"; None leaves it out.
    title : replaces the default first line of the title.

    Returns
    -------
    matplotlib.figure.Figure with two rows of ``len(samples)`` image axes (samples on top);
    not saved.
    """
    samples, nearest, distances = list(samples), list(nearest), [float(d) for d in distances]
    if not len(samples) == len(nearest) == len(distances):
        raise ValueError(f"{len(samples)} samples, {len(nearest)} nearest shapes and {len(distances)} distances")
    labels = [f"CD\u00d71000 = {1000 * d:.2f}" for d in distances]
    title = title or "Samples (top) and their nearest training shapes (bottom)"
    if test_distance is not None:
        title += ("\ntest shapes to their nearest training shape: "
                  f"median CD\u00d71000 = {1000 * float(test_distance):.2f}")
    if not samples:  # e.g. the smoke profile's models draw no surface
        fig = Figure(figsize=(6, 1.5))
        fig.text(0.5, 0.5, f"{title}\n(no sample with a surface to show)", ha="center", va="center")
        return fig
    return collage([samples, nearest], row_labels=["sample", "nearest training shape"], col_labels=labels,
                   cell_size=1.8, title=title)
