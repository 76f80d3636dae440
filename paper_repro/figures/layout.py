"""Matplotlib layout shared by the figures: image grids, slices of fields, colour ranges.

Nothing here knows a paper figure. :func:`collage` and :func:`strip` lay renders out in a
grid or a row; :func:`field_slices` lays out slices of several fields on one colour range;
the drawing helpers put one slice or one image on an axis the same way in every figure.
Every figure is a :class:`matplotlib.figure.Figure` made directly (no pyplot state), so
nothing needs closing unless it is saved (:func:`paper_repro.figures.save.save_figure`).

Slices follow the project grid (:mod:`paper_repro.grid`): fields are ``(R, R, R)`` indexed
``[x, y, z]`` over cell centres of ``[-0.5, 0.5]^3``, signed fields positive inside.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

from ..grid import cell_centres

__all__ = [
    "SIGNED_CMAP",
    "DETAIL_CMAP",
    "AXIS_NAMES",
    "EXTENT",
    "plane",
    "signed_range",
    "draw_signed",
    "signed_colorbar",
    "label_plane",
    "bare_axis",
    "image_axis",
    "mark_cutoff",
    "field_slices",
    "collage",
    "strip",
]

#: Diverging map for signed fields: red inside (positive), blue outside, white at the surface.
SIGNED_CMAP = "RdBu_r"
#: Diverging map for high-frequency parts (residuals centred at 0), distinct from SIGNED_CMAP.
DETAIL_CMAP = "PuOr_r"

#: Names of the grid's array axes 0, 1, 2.
AXIS_NAMES = "xyz"
#: imshow extent of a slice: the unit cube's side on both axes, world units.
EXTENT = (-0.5, 0.5, -0.5, 0.5)


# --------------------------------------------------------------------------- slices of fields
def plane(field: np.ndarray, axis: int, index: int | None) -> tuple[np.ndarray, str, str, int]:
    """A slice of an (R, R, R) field as an image ``(rows = vertical, cols = horizontal)``.

    World ``y`` (up) is vertical whenever it lies in the plane (x-y: front view, z-y: side
    view); the top view (x-z) shows ``z`` vertically. Returns the (R, R) image, the
    horizontal and vertical axis names and the index used (default: the central one).
    """
    index = field.shape[axis] // 2 if index is None else int(index)
    s = np.take(field, index, axis=axis)  # axes: the two remaining, in order
    rest = [a for a in range(3) if a != axis]
    if axis == 0:  # (y, z): y vertical, z horizontal
        return s, AXIS_NAMES[2], AXIS_NAMES[1], index
    return s.T, AXIS_NAMES[rest[0]], AXIS_NAMES[rest[1]], index


def signed_range(values: np.ndarray, symmetric: bool = True) -> tuple[float, float]:
    """Colour range around 0: ``[-m, m]`` with ``m = max |values|``, or (``symmetric=False``)
    each side to its own extreme, so that a field mostly outside (a distance field: inside
    values are at most half a part's thickness) still shows its inside in full colour."""
    values = np.asarray(values, dtype=np.float64)
    m = float(np.abs(values).max()) or 1.0
    if symmetric:
        return -m, m
    lo, hi = float(values.min()), float(values.max())
    return (lo if lo < 0 else -m * 1e-3), (hi if hi > 0 else m * 1e-3)


def draw_signed(ax, image: np.ndarray, vrange: tuple[float, float], cmap: str = SIGNED_CMAP,
                contour: np.ndarray | None = None, contour_color: str = "k"):
    """imshow on a diverging map with 0 at its centre colour over ``vrange = (vmin < 0, vmax > 0)``
    (see :func:`signed_range`), with the zero contour of ``contour`` (default ``image``
    itself). Returns the image artist."""
    im = ax.imshow(image, origin="lower", cmap=cmap, norm=TwoSlopeNorm(0.0, *vrange), extent=EXTENT,
                   interpolation="nearest")
    level = image if contour is None else contour
    if level.min() < 0 < level.max():
        n0, n1 = level.shape
        ax.contour(cell_centres(n1), cell_centres(n0), level, levels=[0.0], colors=contour_color, linewidths=0.8)
    return im


def signed_colorbar(fig: Figure, im, ax, vrange: tuple[float, float], **kwargs):
    """A colour bar for :func:`draw_signed` with ticks at both ends, their halves and 0, so
    an asymmetric range (:class:`TwoSlopeNorm` squeezes one side) stays readable."""
    lo, hi = vrange
    bar = fig.colorbar(im, ax=ax, **kwargs)
    bar.set_ticks([lo, lo / 2, 0.0, hi / 2, hi])
    bar.set_ticklabels([f"{t:.2g}" for t in (lo, lo / 2, 0.0, hi / 2, hi)])
    return bar


def label_plane(ax, h: str, v: str, title: str | None = None) -> None:
    """Name a slice's horizontal and vertical axes (as :func:`plane` returns them)."""
    ax.set_xlabel(h)
    ax.set_ylabel(v)
    if title:
        ax.set_title(title, fontsize=10)


def field_slices(
    fields: Sequence[np.ndarray],
    titles: Sequence[str],
    *,
    axis: int = 2,
    index: int | None = None,
    symmetric: bool = True,
    suptitle: str | None = None,
    cbar_label: str = "signed distance (inside > 0)",
) -> Figure:
    """Central slices of several ``(R, R, R)`` fields side by side, one shared colour range.

    Parameters
    ----------
    fields : ``(R, R, R)`` arrays on the project grid (axes x, y, z).
    axis : the array axis held fixed (2: a z-slice, x to the right and y up; 0: a side view).
    symmetric : centre a diverging colour map at 0 with one shared range (and draw the zero
        contour); otherwise viridis over each field's own range.
    """
    n = len(fields)
    fig = Figure(figsize=(3.2 * n, 3.3), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)
    planes = [plane(np.asarray(f, dtype=np.float64), axis, index) for f in fields]
    vrange = signed_range(np.concatenate([p[0].ravel() for p in planes]))
    for ax, (s, h, v, _), title in zip(axes[0], planes, titles):
        if symmetric:
            im = draw_signed(ax, s, vrange)
        else:
            im = ax.imshow(s, origin="lower", cmap="viridis", extent=EXTENT)
        label_plane(ax, h, v, title)
    if symmetric:
        signed_colorbar(fig, im, list(axes[0]), vrange, shrink=0.8, label=cbar_label)
    else:
        fig.colorbar(im, ax=list(axes[0]), shrink=0.8, label=cbar_label)
    if suptitle:
        fig.suptitle(suptitle)
    return fig


# --------------------------------------------------------------------------- spectra
def mark_cutoff(ax, cutoff: float, *, corner_label: bool = True) -> None:
    """Dotted lines at the low-pass cutoff ``c`` and the box corner ``sqrt(3) c`` of a
    spectrum plotted against ``|k|``, the cutoff labelled (and the corner, ``corner_label``)."""
    ax.axvline(cutoff, color="k", lw=0.8, ls=":")
    ax.axvline(np.sqrt(3) * cutoff, color="k", lw=0.6, ls=":")
    ax.text(cutoff, 0.02, f" c = {cutoff:g}", transform=ax.get_xaxis_transform(), va="bottom", fontsize=8)
    if corner_label:
        ax.text(np.sqrt(3) * cutoff, 0.02, " \u221a3 c", transform=ax.get_xaxis_transform(), va="bottom", fontsize=8)


# --------------------------------------------------------------------------- image grids
def bare_axis(ax) -> None:
    """No ticks and no frame: an axis that only shows its image."""
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_visible(False)


def image_axis(ax, image: np.ndarray, title: str | None = None) -> None:
    """Show an (H, W, 3) uint8 image on a :func:`bare_axis`, with an optional title."""
    ax.imshow(image)
    bare_axis(ax)
    if title:
        ax.set_title(title, fontsize=10)


def collage(
    images,
    ncols: int | None = None,
    *,
    row_labels: Sequence[str] | None = None,
    col_labels: Sequence[str] | None = None,
    cell_size: float = 2.0,
    title: str | None = None,
) -> Figure:
    """Lay images out in a grid, as the paper's sample collages.

    Parameters
    ----------
    images : rows of images ``[[(H, W, 3) uint8, ...], ...]``, or a flat sequence cut into
        rows of ``ncols`` (default: one row per row label, else a square-ish grid).
    row_labels, col_labels : written left of each row and above each column.
    cell_size : inches per image.

    Returns
    -------
    matplotlib.figure.Figure with ``rows * cols`` axes (empty cells stay blank); not saved.
    """
    rows = _as_rows(images, ncols, None if row_labels is None else len(row_labels))
    nrows, ncols = len(rows), max(len(r) for r in rows)
    if row_labels is not None and len(row_labels) != nrows:
        raise ValueError(f"{len(row_labels)} row labels for {nrows} rows")
    if col_labels is not None and len(col_labels) != ncols:
        raise ValueError(f"{len(col_labels)} column labels for {ncols} columns")
    aspect = rows[0][0].shape[0] / rows[0][0].shape[1]
    height = cell_size * aspect * nrows + (0.4 if title else 0.0)
    fig = Figure(figsize=(cell_size * ncols, height), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for i, ax_row in enumerate(axes):
        for j, ax in enumerate(ax_row):
            bare_axis(ax)
            if j < len(rows[i]):
                ax.imshow(rows[i][j])
            if row_labels is not None and j == 0:
                ax.set_ylabel(row_labels[i])
            if col_labels is not None and i == 0:
                ax.set_title(col_labels[j])
    if title:
        fig.suptitle(title)
    return fig


def strip(images: Sequence[np.ndarray], labels: Sequence[str] | None = None, *, cell_size: float = 1.6,
          title: str | None = None) -> Figure:
    """One row of (H, W, 3) uint8 images (an interpolation or arithmetic sequence), labels under each.

    Returns a matplotlib Figure with ``len(images)`` axes; not saved.
    """
    images = list(images)
    if labels is not None and len(labels) != len(images):
        raise ValueError(f"{len(labels)} labels for {len(images)} images")
    fig = collage([images], cell_size=cell_size, title=title)
    if labels is not None:
        for ax, label in zip(fig.axes, labels):
            ax.set_xlabel(label)
    return fig


def _as_rows(images, ncols: int | None, nrows: int | None) -> list[list[np.ndarray]]:
    """Rows of images from rows, a (rows, cols, H, W, 3) array or a flat sequence cut into rows."""
    items = list(images)
    if not items:
        raise ValueError("no images to lay out")
    if all(isinstance(r, (list, tuple)) for r in items):
        return [list(r) for r in items]
    if isinstance(images, np.ndarray) and images.ndim == 5:  # (rows, cols, H, W, 3)
        return [list(r) for r in images]
    n = len(items)
    if ncols is None:
        ncols = math.ceil(n / nrows) if nrows else math.ceil(math.sqrt(n))
    return [items[k : k + ncols] for k in range(0, n, ncols)]
