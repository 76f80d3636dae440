"""Figures of paper Sec. 3 (geometry): the SDF grid, the eikonal check, the winding-number sign.

Inputs are ``(R, R, R)`` fields on the project grid (:mod:`paper_repro.grid`; positive
inside, world units) and renders ``(H, W, 3) uint8``; each function returns a
:class:`matplotlib.figure.Figure`. What they show is computed by :mod:`paper_repro.geometry`
(:func:`~paper_repro.geometry.gradient_norm`, :func:`~paper_repro.geometry.sign_comparison`).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from ..geometry import SignComparison, gradient_norm
from ..grid import cell_centres, voxel_size
from .layout import AXIS_NAMES, EXTENT, draw_signed, image_axis, label_plane, plane, signed_colorbar, signed_range

__all__ = ["sdf_slices_figure", "eikonal_figure", "winding_sign_figure"]

_INSIDE_CMAP = ListedColormap([(0.80, 0.87, 0.95), (0.96, 0.78, 0.74)])  # outside blue, inside red
_WRONG_COLOR = (0.05, 0.05, 0.05)


def sdf_slices_figure(sdf: np.ndarray, renders: Mapping[str, np.ndarray] | None = None, *,
                      title: str | None = None) -> Figure:
    """Paper Sec. 3: a mesh, its signed distance grid, and the surface marching cubes gives back.

    Parameters
    ----------
    sdf : (R, R, R) raw signed distances (positive inside), world units.
    renders : optional images shown first, e.g. ``{"input mesh": ..., "marching cubes": ...}``.

    One panel per render, then the central slices normal to x (side view), y (top view) and
    z (front view) on one diverging colour range with the zero level set in black.
    """
    renders = dict(renders or {})
    n = len(renders) + 3
    fig = Figure(figsize=(3.0 * n, 3.3), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, (label, image) in zip(axes, renders.items()):
        image_axis(ax, image, label)
    sdf = np.asarray(sdf, dtype=np.float64)
    vrange = signed_range(sdf, symmetric=False)
    res = sdf.shape[0]
    im = None
    for ax, axis, view in zip(axes[len(renders):], (0, 1, 2), ("side", "top", "front")):
        s, h, v, index = plane(sdf, axis, None)
        im = draw_signed(ax, s, vrange)
        label_plane(ax, h, v, f"{view} slice {AXIS_NAMES[axis]} = {cell_centres(res)[index]:+.3f}")
    signed_colorbar(fig, im, list(axes[len(renders):]), vrange, shrink=0.8, label="signed distance (inside > 0)")
    fig.suptitle(title or f"SDF on the {res}^3 grid (black: zero level set)")
    return fig


def eikonal_figure(sdf: np.ndarray, *, axis: int = 0, title: str | None = None) -> Figure:
    """Paper Eq. 3, ``|grad f| = 1``: how closely the computed grid satisfies it.

    Left: histogram of ``|grad f|`` (central differences, :func:`~paper_repro.geometry.gradient_norm`) over all
    voxels and over the band within two voxels of the surface. Right: the central slice of
    ``| |grad f| - 1 |`` with the zero level set; it departs from 0 on the medial axis (where
    ``f`` has a kink) and at the grid border, as the paper's "almost everywhere" allows.
    """
    sdf = np.asarray(sdf, dtype=np.float64)
    g = gradient_norm(sdf)
    res = sdf.shape[0]
    band = np.abs(sdf) < 2 * voxel_size(res)
    fig = Figure(figsize=(8.6, 3.5), layout="constrained")
    ax_h, ax_s = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.25, 1]})
    bins = np.linspace(0.0, max(1.6, float(np.percentile(g, 99.5))), 61)
    ax_h.hist(g.ravel(), bins=bins, color="0.6", label="all voxels")
    ax_h.hist(g[band], bins=bins, color="tab:red", alpha=0.7, label="|f| < 2 voxels")
    ax_h.axvline(1.0, color="k", ls="--", lw=0.8)
    ax_h.set_yscale("log")
    ax_h.set_xlabel("|grad f|")
    ax_h.set_ylabel("voxels")
    close = float(np.mean(np.abs(g - 1) < 0.1))
    close_band = float(np.mean(np.abs(g[band] - 1) < 0.1)) if band.any() else float("nan")
    ax_h.set_title(f"||grad f| - 1| < 0.1: {close:.0%} of all, {close_band:.0%} near the surface", fontsize=9)
    ax_h.legend(fontsize=8)
    s, h, v, index = plane(np.abs(g - 1), axis, None)
    im = ax_s.imshow(s, origin="lower", cmap="magma", vmin=0.0, vmax=1.0, extent=EXTENT, interpolation="nearest")
    f_slice = plane(sdf, axis, index)[0]
    if f_slice.min() < 0 < f_slice.max():
        ax_s.contour(cell_centres(res), cell_centres(res), f_slice, levels=[0.0], colors="c", linewidths=0.8)
    label_plane(ax_s, h, v, f"| |grad f| - 1 |, slice {AXIS_NAMES[axis]} = {cell_centres(res)[index]:+.3f}")
    fig.colorbar(im, ax=ax_s, shrink=0.85, extend="max", label="| |grad f| - 1 |")
    fig.suptitle(title or f"Eikonal check of the {res}^3 SDF (cyan: zero level set)")
    return fig


def winding_sign_figure(comparisons: Sequence[SignComparison], *, axis: int = 2) -> Figure:
    """Paper Sec. 3.2: the winding-number sign against naive signs, on soups and open meshes.

    One row per :class:`~paper_repro.geometry.SignComparison` (from
    :func:`~paper_repro.geometry.sign_comparison`). First column: the winding-number SDF on
    the slice (normal to ``axis``) where the naive methods err most. Then one column per naive method:
    its inside (red) / outside (blue) on that slice, voxels whose sign disagrees with the
    winding number in black, and the count of such voxels over the whole grid.
    """
    methods = list(comparisons[0].naive)
    ncols = 1 + len(methods)
    fig = Figure(figsize=(3.1 * ncols, 3.2 * len(comparisons)), layout="constrained")
    axes = fig.subplots(len(comparisons), ncols, squeeze=False)
    other = tuple(a for a in range(3) if a != axis)
    for row, comp in zip(axes, comparisons):
        wrong_any = np.sum([comp.wrong(m) for m in methods], axis=0)
        index = int(np.argmax(wrong_any.sum(axis=other))) if wrong_any.any() else None
        s, h, v, index = plane(comp.sdf.astype(np.float64), axis, index)
        res = comp.sdf.shape[0]
        vrange = signed_range(comp.sdf, symmetric=False)
        im = draw_signed(row[0], s, vrange)
        where = f"{AXIS_NAMES[axis]} = {cell_centres(res)[index]:+.3f}"
        label_plane(row[0], h, v, f"{comp.name}: winding number\n{where}")
        signed_colorbar(fig, im, row[0], vrange, shrink=0.8, label="signed distance")
        for ax, method in zip(row[1:], methods):
            inside = plane(comp.naive[method].astype(float), axis, index)[0]
            wrong = plane(comp.wrong(method).astype(float), axis, index)[0]
            ax.imshow(inside, origin="lower", cmap=_INSIDE_CMAP, vmin=0, vmax=1, extent=EXTENT,
                      interpolation="nearest")
            ax.imshow(np.ma.masked_where(wrong == 0, wrong), origin="lower", cmap=ListedColormap([_WRONG_COLOR]),
                      extent=EXTENT, interpolation="nearest")
            n_wrong = int(comp.wrong(method).sum())
            label_plane(ax, h, v, f"{method} sign\n{n_wrong} wrong voxels ({n_wrong / comp.sdf.size:.2%})")
    fig.suptitle("Sign of the SDF: generalized winding number vs naive tests (black: wrong sign)")
    return fig
