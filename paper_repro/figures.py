"""One function per figure, each returning a matplotlib ``Figure``; :func:`save_figure` writes it.

Names follow the paper's figures (``fig3_collage``, ``fig4_frequency_split``, ...). Figure
functions take arrays and images already computed by the library and only draw; the
notebooks compute, call these, and save through :func:`save_figure`, which writes the PNG
atomically under :func:`paper_repro.paths.figures_dir` with a JSON sidecar recording the
profile, seed and git revision, and closes the figure.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # figures are files; never open a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .io import atomic_write_bytes, atomic_write_json  # noqa: E402
from .paths import figures_dir, git_revision  # noqa: E402

__all__ = [
    "save_figure",
    "field_slices",
    "training_curves",
]

#: Diverging map for signed fields: red inside (positive), blue outside, white at the surface.
SIGNED_CMAP = "RdBu_r"


def save_figure(fig: Figure, name: str, *, meta: Mapping[str, Any] | None = None, dpi: int = 150) -> Path:
    """Write ``fig`` to ``<figures_dir>/<name>.png`` (atomically) and close it.

    A sidecar ``<name>.json`` records ``meta`` (profile, seed, category...) and the git
    revision. Returns the PNG path.
    """
    out = figures_dir() / f"{name}.png"
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight", facecolor="white")
    plt.close(fig)
    atomic_write_bytes(out, buf.getvalue())
    atomic_write_json(out.with_suffix(".json"), {"figure": name, "git_revision": git_revision(), **dict(meta or {})})
    return out


def _slice(field: np.ndarray, axis: int, index: int | None) -> np.ndarray:
    index = field.shape[axis] // 2 if index is None else index
    return np.take(field, index, axis=axis)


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
    """Central slices of several ``(R, R, R)`` fields side by side.

    Parameters
    ----------
    fields : ``(R, R, R)`` arrays on the project grid (axes x, y, z).
    axis : the array axis held fixed (2: a z-slice showing x to the right and y up).
    symmetric : centre a diverging colour map at 0 with one shared range.
    """
    n = len(fields)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.3), squeeze=False, layout="constrained")
    slices = [_slice(np.asarray(f, dtype=np.float64), axis, index) for f in fields]
    vmax = max(float(np.abs(s).max()) for s in slices) or 1.0
    plane = [a for a in range(3) if a != axis]
    for ax, s, title in zip(axes[0], slices, titles):
        if symmetric:
            im = ax.imshow(s.T, origin="lower", cmap=SIGNED_CMAP, norm=TwoSlopeNorm(0.0, -vmax, vmax),
                           extent=(-0.5, 0.5, -0.5, 0.5))
            ax.contour(np.linspace(-0.5, 0.5, s.shape[0]), np.linspace(-0.5, 0.5, s.shape[1]), s.T,
                       levels=[0.0], colors="k", linewidths=0.8)
        else:
            im = ax.imshow(s.T, origin="lower", cmap="viridis", extent=(-0.5, 0.5, -0.5, 0.5))
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("xyz"[plane[0]])
        ax.set_ylabel("xyz"[plane[1]])
    fig.colorbar(im, ax=list(axes[0]), shrink=0.8, label=cbar_label)
    if suptitle:
        fig.suptitle(suptitle)
    return fig


def _read_log(path: str | Path) -> dict[str, np.ndarray]:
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


def training_curves(logs: Mapping[str, str | Path], *, window: int = 20) -> Figure:
    """Loss, discriminator accuracy and skip rate of one or more runs from their ``log.csv``.

    ``logs`` maps a run label (e.g. ``"LFG chair"``) to its CSV. Curves are smoothed by a
    running mean over ``window`` logged rows.
    """
    panels = [("loss_d", "discriminator loss"), ("loss_g", "generator loss"),
              ("d_acc", "discriminator accuracy"), ("skip_rate", "D-step skip rate")]
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.2), layout="constrained")
    for label, path in logs.items():
        cols = _read_log(path)
        for ax, (key, title) in zip(axes, panels):
            if key not in cols:
                continue
            y = cols[key]
            w = max(1, min(window, len(y)))
            smooth = np.convolve(np.nan_to_num(y), np.ones(w) / w, mode="valid")
            ax.plot(cols["step"][w - 1:], smooth, label=label)
            ax.set_title(title, fontsize=10)
            ax.set_xlabel("generator step")
    axes[2].axhline(0.8, color="grey", ls="--", lw=0.8, label="skip threshold")
    axes[0].legend(fontsize=8)
    return fig
