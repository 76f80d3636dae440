"""Figures of paper Sec. 5 (results): Figs. 3 to 7 and the latent arithmetic.

Renders come from :mod:`paper_repro.render` (``(H, W, 3) uint8`` on white, one camera per
row fitted to the row's shapes); the strips and collages cut them to one common box
(:func:`paper_repro.render.crop_common`) so shapes keep their relative sizes. Fields are
``(R, R, R)`` on the project grid (:mod:`paper_repro.grid`), tanh-scaled SDFs positive inside.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..grid import cell_centres
from ..render.scene import crop_common
from .layout import (AXIS_NAMES, DETAIL_CMAP, collage, draw_signed, image_axis, label_plane, mark_cutoff, plane,
                     signed_colorbar, signed_range, strip)

__all__ = [
    "collage_figure",
    "rendered_scene_figure",
    "frequency_split_figure",
    "surface_comparison_figure",
    "interpolation_figure",
    "arithmetic_figure",
]


def collage_figure(ours: Mapping[str, Sequence[np.ndarray]], baseline: Mapping[str, Sequence[np.ndarray]], *,
                   ours_label: str = "ours", baseline_label: str = "3D-GAN (voxels)", cell_size: float = 1.6,
                   title: str | None = None) -> Figure:
    """Paper Fig. 3: a row of samples per class from our model on top, the voxel baseline below.

    Parameters
    ----------
    ours, baseline : class -> renders ``(H, W, 3) uint8`` (same classes, same count per row).

    Built on :func:`paper_repro.figures.layout.collage`; rows are labelled
    ``"<model>\\n<class>"``, ours in blue and the baseline in red.
    """
    rows = [list(v) for v in ours.values()] + [list(v) for v in baseline.values()]
    flat = crop_common([im for row in rows for im in row])
    rows = [[flat.pop(0) for _ in row] for row in rows]
    labels = [f"{ours_label}\n{c}" for c in ours] + [f"{baseline_label}\n{c}" for c in baseline]
    fig = collage(rows, row_labels=labels, cell_size=cell_size, title=title)
    ncols = max(len(r) for r in rows)
    for k, ax in enumerate(fig.axes[::ncols]):
        ax.yaxis.label.set_color("tab:blue" if k < len(ours) else "tab:red")
    return fig


def rendered_scene_figure(image: np.ndarray, *, title: str | None = None, width: float | None = None) -> Figure:
    """Paper Fig. 4: one rendered scene of generated furniture (from
    :func:`paper_repro.render.render_scene`), ``(H, W, 3) uint8``.

    ``width`` in inches; default: the image's own pixels at
    :func:`~paper_repro.figures.save.save_figure`'s 150 dpi (at least 5 inches, so a small
    smoke render does not shrink under its title).
    """
    h, w = image.shape[:2]
    width = max(w / 150, 5.0) if width is None else width
    fig = Figure(figsize=(width, width * h / w + (0.35 if title else 0.0)), layout="constrained")
    ax = fig.subplots()
    image_axis(ax, image)
    if title:
        fig.suptitle(title)
    return fig


def frequency_split_figure(low: np.ndarray, high: np.ndarray, detail: np.ndarray, *, cutoff: float,
                           reference_high: np.ndarray | None = None, axis: int = 0, index: int | None = None,
                           titles: Sequence[str] | None = None) -> Figure:
    """Paper Fig. 5: low part of an LFG sample, its high part, and the HFG's high part.

    Parameters
    ----------
    low : (R, R, R), ``lowpass(L(z))``, modes ``|k_i| <= cutoff``.
    high : (R, R, R), ``L(z) - low``, the LFG's own high frequencies.
    detail : (R, R, R), ``H(low)``, the HFG's high frequencies for that low part.
    cutoff : the low-pass cutoff (marked on the spectrum, with the box corner ``sqrt(3) c``).
    reference_high : optional (R, R, R) or (B, R, R, R) high part of training data, whose
        spectrum is drawn dashed for comparison.
    axis, index : the slice (default: the central side view, normal to x).

    Three slices (the low part on :data:`~paper_repro.figures.layout.SIGNED_CMAP` with its
    zero level set; the two high parts on :data:`~paper_repro.figures.layout.DETAIL_CMAP`
    with one shared symmetric range, the low part's zero level in grey for orientation) and
    the radially averaged power spectrum of the three
    (:func:`paper_repro.spectral.radial_power_spectrum`).
    """
    from ..spectral import radial_power_spectrum  # imports torch: only when this figure is drawn

    res = low.shape[0]
    names = list(titles or (f"low part, modes [-{cutoff:g}, {cutoff:g}]", "LFG high part", "HFG high part H(low)"))
    fig = Figure(figsize=(14.5, 3.5), layout="constrained")
    axes = fig.subplots(1, 4, gridspec_kw={"width_ratios": [1, 1, 1, 1.25]})
    s_low, h, v, index = plane(np.asarray(low, dtype=np.float64), axis, index)
    s_high = plane(np.asarray(high, dtype=np.float64), axis, index)[0]
    s_detail = plane(np.asarray(detail, dtype=np.float64), axis, index)[0]
    low_range = signed_range(s_low, symmetric=False)
    im_low = draw_signed(axes[0], s_low, low_range)
    signed_colorbar(fig, im_low, axes[0], low_range, shrink=0.8, location="bottom", label="scaled SDF (inside > 0)")
    shared = signed_range(np.concatenate([s_high.ravel(), s_detail.ravel()]))
    for ax, s in zip(axes[1:3], (s_high, s_detail)):
        im = draw_signed(ax, s, shared, cmap=DETAIL_CMAP, contour=s_low, contour_color="0.45")
    signed_colorbar(fig, im, list(axes[1:3]), shared, shrink=0.8, location="bottom",
                    label="high-frequency part (shared range)")
    where = f"{AXIS_NAMES[axis]} = {cell_centres(res)[index]:+.3f}"
    for ax, name in zip(axes[:3], names):
        label_plane(ax, h, v, f"{name}\n{where}")
    ax = axes[3]
    series = [(names[0], low, "tab:blue", "-"), (names[1], high, "tab:orange", "-"),
              (names[2], detail, "tab:green", "-")]
    if reference_high is not None:
        series.append(("data high part", reference_high, "0.3", "--"))
    for label, f, color, ls in series:
        k, p = radial_power_spectrum(np.asarray(f))
        keep = p > 1e-14
        ax.semilogy(k[keep], p[keep], color=color, ls=ls, label=label)
    mark_cutoff(ax, cutoff)
    ax.set_xlabel("|k| (cycles per grid side)")
    ax.set_ylabel("mean power per mode")
    ax.set_title("radial power spectrum (dotted: cutoff c, box corner \u221a3 c)", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"Frequency split of an LFG sample at {res}^3 (cutoff {cutoff:g})")
    return fig


def surface_comparison_figure(images: Sequence[np.ndarray], titles: Sequence[str] | None = None, *,
                              cell_size: float = 3.0, title: str | None = None) -> Figure:
    """Paper Fig. 6: surfaces of the low part, of the raw LFG output and of low + HFG.

    ``images`` are three renders ``(H, W, 3) uint8`` from one camera
    (:func:`paper_repro.render.render_stages` of stages ``low``, ``raw`` and ``final`` of one
    sample).
    """
    titles = list(titles or ("low part: lowpass(L(z))", "raw LFG output L(z)", "final: low + H(low)"))
    return collage([crop_common(images)], col_labels=titles, cell_size=cell_size, title=title)


def interpolation_figure(images: Sequence[np.ndarray], ts: Sequence[float] | None = None, *,
                         cell_size: float = 1.5, title: str | None = None) -> Figure:
    """Paper Fig. 7: shapes along a linear path between two latent vectors (nine in the paper).

    ``images`` are renders ``(H, W, 3) uint8``; ``ts`` their path parameters (default evenly
    spaced in [0, 1]), written under each.
    """
    images = crop_common(images)
    ts = np.linspace(0.0, 1.0, len(images)) if ts is None else ts
    return strip(images, [f"t = {t:.2f}" for t in ts], cell_size=cell_size, title=title)


def arithmetic_figure(images: Sequence[np.ndarray], labels: Sequence[str] = ("a", "b", "c", "a - b + c"), *,
                      cell_size: float = 2.0, title: str | None = None) -> Figure:
    """Paper Sec. 5.3: latent arithmetic, shown as ``a - b + c = result`` (four renders
    ``(H, W, 3) uint8``)."""
    images = crop_common(images)
    if len(images) != 4 or len(labels) != 4:
        raise ValueError(f"latent arithmetic shows 4 shapes (a, b, c, a - b + c), got {len(images)}")
    aspect = images[0].shape[0] / images[0].shape[1]
    fig = Figure(figsize=(cell_size * 4 + 0.45 * 3, cell_size * aspect + 0.6), layout="constrained")
    grid = fig.add_gridspec(1, 7, width_ratios=[1, 0.22, 1, 0.22, 1, 0.22, 1])
    for k, (image, label) in enumerate(zip(images, labels)):
        ax = fig.add_subplot(grid[0, 2 * k])
        image_axis(ax, image)
        ax.set_xlabel(label)
    for k, op in enumerate(("-", "+", "=")):
        ax = fig.add_subplot(grid[0, 2 * k + 1])
        ax.axis("off")
        ax.text(0.5, 0.5, op, ha="center", va="center", fontsize=22)
    if title:
        fig.suptitle(title)
    return fig
