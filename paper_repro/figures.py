"""The paper's figures, one function each, and :func:`save_figure`, which writes them.

Every figure function takes arrays and images already computed and returns a matplotlib
``Figure``; the notebooks compute, call these, and save through :func:`save_figure`, which
writes the PNG atomically under :func:`paper_repro.paths.figures_dir` with a JSON sidecar
(profile, seed, git revision) and closes the figure.

Figure names say which part of ``paper.tex`` they rebuild. The paper numbers its figures in
source order: 1 and 2 are the LFG and HFG schematics (not rebuilt), 3 the sample collage,
4 the rendered furniture scene, 5 the frequency split, 6 the surface comparison and 7 the
interpolation strip. Section figures (``sec3_*``, ``sec4_*``, ``sec5_*``) show what the
text states without a figure. :data:`EXPECTED_FIGURES` lists what each notebook saves.

The module is laid out in three parts:

1. *Saving* (:func:`save_figure`) and the figure registry.
2. *Figure data*: the few computations the figures need that belong to no pipeline stage
   (renders of samples with a placeholder for shapes without surface, a furniture scene, the
   naive signs the winding number is compared with, ``|grad f|``).
3. *Figures*, in the paper's order.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # figures are files; never open a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap, TwoSlopeNorm  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .geometry import gradient_norm, ray_parity_inside  # noqa: E402
from .grid import cell_centres, grid_points, voxel_size  # noqa: E402
from .io import atomic_write_bytes, atomic_write_json  # noqa: E402
from .paths import figures_dir  # noqa: E402
from .provenance import git_revision  # noqa: E402
from .render import View  # noqa: E402  (a dataclass; pyrender itself is imported only to render)

__all__ = [
    "EXPECTED_FIGURES",
    "SIGNED_CMAP",
    "DETAIL_CMAP",
    "save_figure",
    # figure data
    "RENDER_SIZES",
    "render_size",
    "stage_meshes",
    "render_meshes",
    "render_stages",
    "SCENE_COLORS",
    "SCENE_VIEW",
    "Scene",
    "compose_scene",
    "render_scene",
    "SignComparison",
    "sign_comparison",
    # figures
    "field_slices",
    "sdf_slices_figure",
    "eikonal_figure",
    "winding_sign_figure",
    "training_curves",
    "collage_figure",
    "rendered_scene_figure",
    "frequency_split_figure",
    "surface_comparison_figure",
    "interpolation_figure",
    "arithmetic_figure",
    "EVALUATION_COLORS",
    "evaluation_spectra_figure",
    "evaluation_metrics_figure",
]

#: The figures each notebook must save (``figures/<name>.png`` + ``.json``), by notebook stem.
EXPECTED_FIGURES: dict[str, tuple[str, ...]] = {
    "01_geometry_pipeline": ("sec3_sdf_slices", "sec3_eikonal", "sec3_winding_sign"),
    "02_train_lfg": ("sec4_training_lfg",),
    "03_train_hfg": ("sec4_training_hfg", "sec4_training_voxel"),
    "04_frequency_split": ("fig5_frequency_split",),
    "05_surface_comparison": ("fig6_surface_comparison",),
    "06_collage": ("fig3_collage",),
    "07_interpolation": ("fig7_interpolation", "sec5_latent_arithmetic"),
    "08_rendered_scene": ("fig4_rendered_scene",),
    "09_evaluation": ("sec5_evaluation_spectra", "sec5_evaluation_metrics"),
}

#: Diverging map for signed fields: red inside (positive), blue outside, white at the surface.
SIGNED_CMAP = "RdBu_r"
#: Diverging map for high-frequency parts (residuals centred at 0), distinct from SIGNED_CMAP.
DETAIL_CMAP = "PuOr_r"

_INSIDE_CMAP = ListedColormap([(0.80, 0.87, 0.95), (0.96, 0.78, 0.74)])  # outside blue, inside red
_WRONG_COLOR = (0.05, 0.05, 0.05)


# =========================================================================== 1. saving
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


# =========================================================================== 2. figure data
#: Side in pixels of one render, by profile: small for smoke runs, sharper at paper size.
RENDER_SIZES = {"smoke": 96, "cpu": 512, "paper": 640}


def render_size(profile_name: str, scale: int = 1) -> tuple[int, int]:
    """``(H, W)`` of one render for ``profile_name`` (256 px for unknown profiles), times ``scale``."""
    side = RENDER_SIZES.get(profile_name, 256) * int(scale)
    return side, side


def stage_meshes(stages, stage: str = "final", indices: Sequence[int] | None = None, **mesh_kwargs) -> list:
    """Surfaces of some samples of a :class:`~paper_repro.sampling.Stages` batch.

    SDF samples go through :func:`~paper_repro.mesh.field_to_mesh` (``mesh_kwargs``: smoothing,
    components...), voxel samples through :func:`~paper_repro.mesh.voxels_to_mesh` (no
    options: cubes, unsmoothed). A sample without surface gives an empty mesh whose
    ``metadata["empty"]`` is True, never an error, so a collage keeps its cell.

    Returns
    -------
    list of trimesh.Trimesh in the unit-cube world frame, one per index (default: all).
    """
    indices = range(len(stages)) if indices is None else indices
    kwargs = {} if stages.kind == "voxel" else dict(mesh_kwargs)
    return [stages.mesh(int(i), stage, allow_empty=True, **kwargs) for i in indices]


_PLACEHOLDER_LEVELS = (236, 150)  # background and cross of the "no surface" image


def _placeholder(size: tuple[int, int]) -> np.ndarray:
    """A light grey image crossed by two grey diagonals: "this sample has no surface"."""
    h, w = size
    image = np.full((h, w, 3), _PLACEHOLDER_LEVELS[0], np.uint8)
    t = np.linspace(0.0, 1.0, 4 * max(h, w))
    for ys in (t * (h - 1), (1 - t) * (h - 1)):
        image[np.rint(ys).astype(int), np.rint(t * (w - 1)).astype(int)] = _PLACEHOLDER_LEVELS[1]
    return image


def render_meshes(meshes, *, size: tuple[int, int] = (256, 256), view: str = "three_quarter",
                  color: Sequence[float] | None = None) -> list[np.ndarray]:
    """Render each mesh with :func:`paper_repro.render.render_mesh` (one shared GL context).

    Every camera frames the unit cube, so shapes keep their relative size. An empty mesh
    (``metadata["empty"]``) or None gives :func:`_placeholder`'s crossed grey image.

    Returns
    -------
    list of (H, W, 3) uint8 images.
    """
    from .render import render_mesh

    images = []
    for mesh in meshes:
        if mesh is None or len(mesh.faces) == 0:
            images.append(_placeholder(size))
        else:
            images.append(render_mesh(mesh, view, size, color=color))
    return images


def render_stages(stages, stage: str = "final", *, indices: Sequence[int] | None = None,
                  size: tuple[int, int] = (256, 256), view: str = "three_quarter",
                  color: Sequence[float] | None = None, **mesh_kwargs) -> list[np.ndarray]:
    """:func:`stage_meshes` then :func:`render_meshes`: one (H, W, 3) uint8 image per sample."""
    return render_meshes(stage_meshes(stages, stage, indices, **mesh_kwargs), size=size, view=view, color=color)


#: Colours of the furniture scene (RGB floats): walnut tables, blue-grey upholstered chairs.
SCENE_COLORS = {"table": (0.62, 0.45, 0.30), "chair": (0.36, 0.46, 0.62), "car": (0.70, 0.25, 0.22)}
_FLOOR_COLOR = (0.88, 0.87, 0.84)


#: The furniture scene's camera: more frontal than ``three_quarter``, so a row reads left to right.
SCENE_VIEW = View("scene", azimuth=22.0, elevation=24.0)


@dataclass(frozen=True)
class Scene:
    """Meshes placed on a floor, scaled as a whole into the unit cube.

    Attributes
    ----------
    layers : one ``(mesh, rgb)`` per colour (a row of objects, or the floor), world frame
        inside ``[-0.5, 0.5]^3`` with ``+y`` up; each is rendered separately and the renders
        are composited by depth (see :func:`render_scene`).
    scale : world units of the scene per unit of the input meshes.
    """

    layers: tuple = ()
    scale: float = 1.0


def compose_scene(rows: Sequence[Sequence], *, colors: Sequence[Sequence[float]], scales: Sequence[float] | None = None,
                  gap: float = 0.12, row_gap: float = 0.45, stagger: bool = True, floor_margin: float = 0.15,
                  floor_thickness: float = 0.03) -> Scene:
    """Stand meshes side by side on a floor: row 0 at the back, later rows in front.

    Parameters
    ----------
    rows : rows of trimesh meshes (unit-cube frame, ``+y`` up, front ``+z``); empty meshes are
        left out. Each mesh is scaled by its row's ``scales`` entry, moved so that its lowest
        point touches the floor ``y = 0``, and centred in its slot; slots of a row are one
        (largest) footprint plus ``gap`` apart and the rows are centred on each other;
        with ``stagger`` every other row is shifted by half a slot, so that a front row
        stands in the gaps of the row behind it instead of hiding it; rows are ``row_gap``
        apart front to back.
    colors : one RGB float triple per row.
    scales : one factor per row (e.g. chairs smaller than tables, as real furniture is).
    floor_margin, floor_thickness : the floor box around the footprint (input units).

    Returns
    -------
    Scene
        The rows (one mesh each, concatenated) and the floor, uniformly scaled so the whole
        scene's longest side is 0.96 and centred in the unit cube, which the cameras of
        :mod:`paper_repro.render` frame.
    """
    import trimesh

    scales = [1.0] * len(rows) if scales is None else list(scales)
    if not (len(colors) == len(scales) == len(rows)):
        raise ValueError(f"{len(rows)} rows need as many colours and scales (got {len(colors)}, {len(scales)})")
    placed_rows: list[tuple[list, tuple]] = []
    z_front = 0.0
    for row, color, s in zip(rows, colors, scales):
        meshes = [m.copy().apply_scale(s) for m in row if m is not None and len(m.faces) > 0]
        if not meshes:
            continue
        width = max(float(np.ptp(m.vertices[:, 0])) for m in meshes) + gap
        depth = max(float(np.ptp(m.vertices[:, 2])) for m in meshes)
        z_centre = z_front + depth / 2
        x0 = -width * (len(meshes) - 1) / 2 + (width / 2 if stagger and len(placed_rows) % 2 else 0.0)
        for k, m in enumerate(meshes):
            lo, hi = m.bounds
            m.apply_translation([x0 + k * width - (lo[0] + hi[0]) / 2, -lo[1], z_centre - (lo[2] + hi[2]) / 2])
        placed_rows.append((meshes, tuple(float(c) for c in color)))
        z_front += depth + row_gap
    if not placed_rows:
        raise ValueError("no mesh with a surface to put in the scene")
    layers = [(trimesh.util.concatenate(meshes), color) for meshes, color in placed_rows]
    lo = np.min([m.bounds[0] for m, _ in layers], axis=0)
    hi = np.max([m.bounds[1] for m, _ in layers], axis=0)
    extent = hi - lo + 2 * floor_margin
    floor = trimesh.creation.box(extents=(extent[0], floor_thickness, extent[2]))
    floor.apply_translation([(lo[0] + hi[0]) / 2, -floor_thickness / 2, (lo[2] + hi[2]) / 2])
    layers.append((floor, _FLOOR_COLOR))
    lo = np.minimum(lo, floor.bounds[0])
    hi = np.maximum(hi, floor.bounds[1])
    scale = 0.96 / float((hi - lo).max())
    centre = (lo + hi) / 2
    for mesh, _ in layers:
        mesh.apply_translation(-centre)
        mesh.apply_scale(scale)
    return Scene(tuple(layers), scale)


def _content_box(mask: np.ndarray, pad: float) -> tuple[slice, slice] | None:
    """Row and column slices of the bounding box of ``mask`` (H, W), grown by ``pad`` of its size."""
    if not mask.any():
        return None
    rows, cols = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    pr, pc = int(pad * (r1 - r0)), int(pad * (c1 - c0))
    h, w = mask.shape
    return slice(max(0, r0 - pr), min(h, r1 + pr)), slice(max(0, c0 - pc), min(w, c1 + pc))


def _crop_to_content(image: np.ndarray, pad: float = 0.04) -> np.ndarray:
    """``image`` cut to the bounding box of its non-white pixels, plus ``pad`` of a margin."""
    box = _content_box((image < 255).any(axis=2), pad)
    return image if box is None else image[box]


def _is_placeholder(image: np.ndarray) -> bool:
    return bool(np.isin(image, _PLACEHOLDER_LEVELS).all())


def _crop_common(images: Sequence[np.ndarray], pad: float = 0.06) -> list[np.ndarray]:
    """Cut same-size renders to the union of their objects' bounding boxes.

    Every camera frames the whole unit cube, which leaves wide white margins around most
    shapes; one common box keeps the shapes' relative sizes and positions. Placeholders
    (:func:`_placeholder`) do not widen the box; they are drawn anew at its size.
    """
    images = list(images)
    if len({im.shape for im in images}) != 1:
        return images
    masks = [(im < 255).any(axis=2) for im in images if not _is_placeholder(im)]
    box = _content_box(np.logical_or.reduce(masks), pad) if masks else None
    if box is None:
        return images
    size = (box[0].stop - box[0].start, box[1].stop - box[1].start)
    return [_placeholder(size) if _is_placeholder(im) else im[box] for im in images]


def render_scene(scene: Scene, *, size: tuple[int, int] = (1024, 1024), view=None, crop: bool = True) -> np.ndarray:
    """Render a :class:`Scene` from one camera: each layer in its colour, composited by depth.

    :class:`paper_repro.render.Renderer` draws one material per render, so each layer is
    rendered alone with its depth (same camera: every view frames the unit cube) and each
    pixel takes the nearest layer. Lighting is the renderer's rig; there are no cast shadows.

    ``view`` is a :class:`paper_repro.render.View` or preset name; default :data:`SCENE_VIEW`.

    Returns
    -------
    (H', W', 3) uint8, cropped to the scene's extent (plus a small margin) when ``crop``.
    """
    from .render import render_mesh

    view = SCENE_VIEW if view is None else view
    image = np.full((*size, 3), 255, np.uint8)
    nearest = np.full(size, np.inf, np.float32)
    for mesh, color in scene.layers:
        rgb, depth = render_mesh(mesh, view, size, color=color, depth=True)
        take = (depth > 0) & (depth < nearest)
        image[take] = rgb[take]
        nearest[take] = depth[take]
    return _crop_to_content(image) if crop else image


@dataclass(frozen=True)
class SignComparison:
    """The winding-number SDF of a mesh beside naive inside tests of the same grid.

    Attributes
    ----------
    name : label of the mesh.
    sdf : (R, R, R) float32, :func:`paper_repro.geometry.mesh_to_sdf` (positive inside).
    naive : method name -> (R, R, R) bool, that method's inside test.
    """

    name: str
    sdf: np.ndarray
    naive: dict

    def wrong(self, method: str) -> np.ndarray:
        """(R, R, R) bool: where ``method`` disagrees with the winding-number sign."""
        return self.naive[method] != (self.sdf > 0)


def sign_comparison(mesh_path: str | os.PathLike, resolution: int, *, padding: float = 0.05) -> SignComparison:
    """Load and normalize a mesh, then compare signs on its ``resolution^3`` grid.

    Methods: the winding number (:func:`~paper_repro.geometry.mesh_to_sdf`, the reference),
    libigl's pseudonormal sign (``igl.signed_distance`` with ``SIGNED_DISTANCE_TYPE_PSEUDONORMAL``,
    negated to our positive-inside convention) and :func:`ray_parity_inside` along ``+x``.
    """
    import igl

    from .geometry import load_mesh, mesh_to_sdf, normalize_mesh

    vertices, faces = load_mesh(mesh_path)
    vertices, _ = normalize_mesh(vertices, padding)
    sdf = mesh_to_sdf(vertices, faces, resolution)
    s, *_ = igl.signed_distance(grid_points(resolution), vertices, faces, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
    naive = {
        "pseudonormal": (np.asarray(s) < 0).reshape((resolution,) * 3),
        "ray parity (+x)": ray_parity_inside(vertices, faces, resolution, axis=0),
    }
    return SignComparison(Path(mesh_path).stem, sdf, naive)


# =========================================================================== 3. figures
_AXIS_NAMES = "xyz"


def _plane(field: np.ndarray, axis: int, index: int | None) -> tuple[np.ndarray, str, str, int]:
    """A slice of an (R, R, R) field as an image ``(rows = vertical, cols = horizontal)``.

    World ``y`` (up) is vertical whenever it lies in the plane (x-y: front view, z-y: side
    view); the top view (x-z) shows ``z`` vertically. Returns the image, the horizontal and
    vertical axis names and the index used.
    """
    index = field.shape[axis] // 2 if index is None else int(index)
    s = np.take(field, index, axis=axis)  # axes: the two remaining, in order
    rest = [a for a in range(3) if a != axis]
    if axis == 0:  # (y, z): y vertical, z horizontal
        return s, _AXIS_NAMES[2], _AXIS_NAMES[1], index
    return s.T, _AXIS_NAMES[rest[0]], _AXIS_NAMES[rest[1]], index


_EXTENT = (-0.5, 0.5, -0.5, 0.5)


def _signed_range(values: np.ndarray, symmetric: bool = True) -> tuple[float, float]:
    """Colour range around 0: ``[-m, m]`` with ``m = max |values|``, or (``symmetric=False``)
    each side to its own extreme, so that a field mostly outside (a distance field: inside
    values are at most half a part's thickness) still shows its inside in full colour."""
    values = np.asarray(values, dtype=np.float64)
    m = float(np.abs(values).max()) or 1.0
    if symmetric:
        return -m, m
    lo, hi = float(values.min()), float(values.max())
    return (lo if lo < 0 else -m * 1e-3), (hi if hi > 0 else m * 1e-3)


def _draw_signed(ax, image: np.ndarray, vrange: tuple[float, float], cmap: str = SIGNED_CMAP,
                 contour: np.ndarray | None = None, contour_color: str = "k"):
    """imshow on a diverging map with 0 at its centre colour over ``vrange = (vmin < 0, vmax > 0)``
    (see :func:`_signed_range`), with the zero contour of ``contour`` (default ``image``
    itself). Returns the image artist."""
    im = ax.imshow(image, origin="lower", cmap=cmap, norm=TwoSlopeNorm(0.0, *vrange), extent=_EXTENT,
                   interpolation="nearest")
    level = image if contour is None else contour
    if level.min() < 0 < level.max():
        n0, n1 = level.shape
        ax.contour(cell_centres(n1), cell_centres(n0), level, levels=[0.0], colors=contour_color, linewidths=0.8)
    return im


def _signed_colorbar(fig: Figure, im, ax, vrange: tuple[float, float], **kwargs):
    """A colour bar for :func:`_draw_signed` with ticks at both ends, their halves and 0, so
    an asymmetric range (:class:`TwoSlopeNorm` squeezes one side) stays readable."""
    lo, hi = vrange
    bar = fig.colorbar(im, ax=ax, **kwargs)
    bar.set_ticks([lo, lo / 2, 0.0, hi / 2, hi])
    bar.set_ticklabels([f"{t:.2g}" for t in (lo, lo / 2, 0.0, hi / 2, hi)])
    return bar


def _label_plane(ax, h: str, v: str, title: str | None = None) -> None:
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
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.3), squeeze=False, layout="constrained")
    planes = [_plane(np.asarray(f, dtype=np.float64), axis, index) for f in fields]
    vrange = _signed_range(np.concatenate([p[0].ravel() for p in planes]))
    for ax, (s, h, v, _), title in zip(axes[0], planes, titles):
        if symmetric:
            im = _draw_signed(ax, s, vrange)
        else:
            im = ax.imshow(s, origin="lower", cmap="viridis", extent=_EXTENT)
        _label_plane(ax, h, v, title)
    if symmetric:
        _signed_colorbar(fig, im, list(axes[0]), vrange, shrink=0.8, label=cbar_label)
    else:
        fig.colorbar(im, ax=list(axes[0]), shrink=0.8, label=cbar_label)
    if suptitle:
        fig.suptitle(suptitle)
    return fig


def _image_axis(ax, image: np.ndarray, title: str | None = None) -> None:
    ax.imshow(image)
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_visible(False)
    if title:
        ax.set_title(title, fontsize=10)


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
    fig, axes = plt.subplots(1, n, figsize=(3.0 * n, 3.3), squeeze=False, layout="constrained")
    axes = axes[0]
    for ax, (label, image) in zip(axes, renders.items()):
        _image_axis(ax, image, label)
    sdf = np.asarray(sdf, dtype=np.float64)
    vrange = _signed_range(sdf, symmetric=False)
    res = sdf.shape[0]
    im = None
    for ax, axis, view in zip(axes[len(renders):], (0, 1, 2), ("side", "top", "front")):
        s, h, v, index = _plane(sdf, axis, None)
        im = _draw_signed(ax, s, vrange)
        _label_plane(ax, h, v, f"{view} slice {_AXIS_NAMES[axis]} = {cell_centres(res)[index]:+.3f}")
    _signed_colorbar(fig, im, list(axes[len(renders):]), vrange, shrink=0.8, label="signed distance (inside > 0)")
    fig.suptitle(title or f"SDF on the {res}^3 grid (black: zero level set)")
    return fig


def eikonal_figure(sdf: np.ndarray, *, axis: int = 0, title: str | None = None) -> Figure:
    """Paper Eq. 3, ``|grad f| = 1``: how closely the computed grid satisfies it.

    Left: histogram of ``|grad f|`` (central differences, :func:`gradient_norm`) over all
    voxels and over the band within two voxels of the surface. Right: the central slice of
    ``| |grad f| - 1 |`` with the zero level set; it departs from 0 on the medial axis (where
    ``f`` has a kink) and at the grid border, as the paper's "almost everywhere" allows.
    """
    sdf = np.asarray(sdf, dtype=np.float64)
    g = gradient_norm(sdf)
    res = sdf.shape[0]
    band = np.abs(sdf) < 2 * voxel_size(res)
    fig, (ax_h, ax_s) = plt.subplots(1, 2, figsize=(8.6, 3.5), layout="constrained",
                                     gridspec_kw={"width_ratios": [1.25, 1]})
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
    s, h, v, index = _plane(np.abs(g - 1), axis, None)
    im = ax_s.imshow(s, origin="lower", cmap="magma", vmin=0.0, vmax=1.0, extent=_EXTENT, interpolation="nearest")
    f_slice = _plane(sdf, axis, index)[0]
    if f_slice.min() < 0 < f_slice.max():
        ax_s.contour(cell_centres(res), cell_centres(res), f_slice, levels=[0.0], colors="c", linewidths=0.8)
    _label_plane(ax_s, h, v, f"| |grad f| - 1 |, slice {_AXIS_NAMES[axis]} = {cell_centres(res)[index]:+.3f}")
    fig.colorbar(im, ax=ax_s, shrink=0.85, extend="max", label="| |grad f| - 1 |")
    fig.suptitle(title or f"Eikonal check of the {res}^3 SDF (cyan: zero level set)")
    return fig


def winding_sign_figure(comparisons: Sequence[SignComparison], *, axis: int = 2) -> Figure:
    """Paper Sec. 3.2: the winding-number sign against naive signs, on soups and open meshes.

    One row per :class:`SignComparison`. First column: the winding-number SDF on the slice
    (normal to ``axis``) where the naive methods err most. Then one column per naive method:
    its inside (red) / outside (blue) on that slice, voxels whose sign disagrees with the
    winding number in black, and the count of such voxels over the whole grid.
    """
    methods = list(comparisons[0].naive)
    ncols = 1 + len(methods)
    fig, axes = plt.subplots(len(comparisons), ncols, figsize=(3.1 * ncols, 3.2 * len(comparisons)),
                             squeeze=False, layout="constrained")
    other = tuple(a for a in range(3) if a != axis)
    for row, comp in zip(axes, comparisons):
        wrong_any = np.sum([comp.wrong(m) for m in methods], axis=0)
        index = int(np.argmax(wrong_any.sum(axis=other))) if wrong_any.any() else None
        s, h, v, index = _plane(comp.sdf.astype(np.float64), axis, index)
        res = comp.sdf.shape[0]
        vrange = _signed_range(comp.sdf, symmetric=False)
        im = _draw_signed(row[0], s, vrange)
        where = f"{_AXIS_NAMES[axis]} = {cell_centres(res)[index]:+.3f}"
        _label_plane(row[0], h, v, f"{comp.name}: winding number\n{where}")
        _signed_colorbar(fig, im, row[0], vrange, shrink=0.8, label="signed distance")
        for ax, method in zip(row[1:], methods):
            inside = _plane(comp.naive[method].astype(float), axis, index)[0]
            wrong = _plane(comp.wrong(method).astype(float), axis, index)[0]
            ax.imshow(inside, origin="lower", cmap=_INSIDE_CMAP, vmin=0, vmax=1, extent=_EXTENT,
                      interpolation="nearest")
            ax.imshow(np.ma.masked_where(wrong == 0, wrong), origin="lower", cmap=ListedColormap([_WRONG_COLOR]),
                      extent=_EXTENT, interpolation="nearest")
            n_wrong = int(comp.wrong(method).sum())
            _label_plane(ax, h, v, f"{method} sign\n{n_wrong} wrong voxels ({n_wrong / comp.sdf.size:.2%})")
    fig.suptitle("Sign of the SDF: generalized winding number vs naive tests (black: wrong sign)")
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


def _log_path(path: str | Path) -> Path:
    """A run folder's ``log.csv`` (see :mod:`paper_repro.training`), or the CSV itself."""
    from .paths import LOG_NAME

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
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.2), layout="constrained")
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


def collage_figure(ours: Mapping[str, Sequence[np.ndarray]], baseline: Mapping[str, Sequence[np.ndarray]], *,
                   ours_label: str = "ours", baseline_label: str = "3D-GAN (voxels)", cell_size: float = 1.6,
                   title: str | None = None) -> Figure:
    """Paper Fig. 3: a row of samples per class from our model on top, the voxel baseline below.

    Parameters
    ----------
    ours, baseline : class -> renders ``(H, W, 3) uint8`` (same classes, same count per row).

    Built on :func:`paper_repro.render.collage`; rows are labelled ``"<model>\\n<class>"``,
    ours in blue and the baseline in red.
    """
    from .render import collage

    rows = [list(v) for v in ours.values()] + [list(v) for v in baseline.values()]
    flat = _crop_common([im for row in rows for im in row])
    rows = [[flat.pop(0) for _ in row] for row in rows]
    labels = [f"{ours_label}\n{c}" for c in ours] + [f"{baseline_label}\n{c}" for c in baseline]
    fig = collage(rows, row_labels=labels, cell_size=cell_size, title=title)
    ncols = max(len(r) for r in rows)
    for k, ax in enumerate(fig.axes[::ncols]):
        ax.yaxis.label.set_color("tab:blue" if k < len(ours) else "tab:red")
    return fig


def rendered_scene_figure(image: np.ndarray, *, title: str | None = None, width: float | None = None) -> Figure:
    """Paper Fig. 4: one rendered scene of generated furniture (from :func:`render_scene`).

    ``width`` in inches; default: the image's own pixels at :func:`save_figure`'s 150 dpi
    (at least 5 inches, so a small smoke render does not shrink under its title).
    """
    h, w = image.shape[:2]
    width = max(w / 150, 5.0) if width is None else width
    fig = Figure(figsize=(width, width * h / w + (0.35 if title else 0.0)), layout="constrained")
    ax = fig.subplots()
    _image_axis(ax, image)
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

    Three slices (the low part on :data:`SIGNED_CMAP` with its zero level set; the two high
    parts on :data:`DETAIL_CMAP` with one shared symmetric range, the low part's zero level
    in grey for orientation) and the radially averaged power spectrum of the three
    (:func:`paper_repro.spectral.radial_power_spectrum`).
    """
    from .spectral import radial_power_spectrum

    res = low.shape[0]
    names = list(titles or (f"low part, modes [-{cutoff:g}, {cutoff:g}]", "LFG high part", "HFG high part H(low)"))
    fig, axes = plt.subplots(1, 4, figsize=(14.5, 3.5), layout="constrained",
                             gridspec_kw={"width_ratios": [1, 1, 1, 1.25]})
    s_low, h, v, index = _plane(np.asarray(low, dtype=np.float64), axis, index)
    s_high = _plane(np.asarray(high, dtype=np.float64), axis, index)[0]
    s_detail = _plane(np.asarray(detail, dtype=np.float64), axis, index)[0]
    low_range = _signed_range(s_low, symmetric=False)
    im_low = _draw_signed(axes[0], s_low, low_range)
    _signed_colorbar(fig, im_low, axes[0], low_range, shrink=0.8, location="bottom", label="scaled SDF (inside > 0)")
    shared = _signed_range(np.concatenate([s_high.ravel(), s_detail.ravel()]))
    for ax, s in zip(axes[1:3], (s_high, s_detail)):
        im = _draw_signed(ax, s, shared, cmap=DETAIL_CMAP, contour=s_low, contour_color="0.45")
    _signed_colorbar(fig, im, list(axes[1:3]), shared, shrink=0.8, location="bottom",
                     label="high-frequency part (shared range)")
    where = f"{_AXIS_NAMES[axis]} = {cell_centres(res)[index]:+.3f}"
    for ax, name in zip(axes[:3], names):
        _label_plane(ax, h, v, f"{name}\n{where}")
    ax = axes[3]
    series = [(names[0], low, "tab:blue", "-"), (names[1], high, "tab:orange", "-"),
              (names[2], detail, "tab:green", "-")]
    if reference_high is not None:
        series.append(("data high part", reference_high, "0.3", "--"))
    for label, f, color, ls in series:
        k, p = radial_power_spectrum(np.asarray(f))
        keep = p > 1e-14
        ax.semilogy(k[keep], p[keep], color=color, ls=ls, label=label)
    ax.axvline(cutoff, color="k", lw=0.8, ls=":")
    ax.axvline(np.sqrt(3) * cutoff, color="k", lw=0.6, ls=":")
    ax.text(cutoff, 0.02, f" c = {cutoff:g}", transform=ax.get_xaxis_transform(), va="bottom", fontsize=8)
    ax.text(np.sqrt(3) * cutoff, 0.02, " \u221a3 c", transform=ax.get_xaxis_transform(), va="bottom", fontsize=8)
    ax.set_xlabel("|k| (cycles per grid side)")
    ax.set_ylabel("mean power per mode")
    ax.set_title("radial power spectrum (dotted: cutoff c, box corner \u221a3 c)", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"Frequency split of an LFG sample at {res}^3 (cutoff {cutoff:g})")
    return fig


def surface_comparison_figure(images: Sequence[np.ndarray], titles: Sequence[str] | None = None, *,
                              cell_size: float = 3.0, title: str | None = None) -> Figure:
    """Paper Fig. 6: surfaces of the low part, of the raw LFG output and of low + HFG.

    ``images`` are three renders from one camera (:func:`render_stages` of stages ``low``,
    ``raw`` and ``final`` of one sample).
    """
    from .render import collage

    titles = list(titles or ("low part: lowpass(L(z))", "raw LFG output L(z)", "final: low + H(low)"))
    return collage([_crop_common(images)], col_labels=titles, cell_size=cell_size, title=title)


def interpolation_figure(images: Sequence[np.ndarray], ts: Sequence[float] | None = None, *,
                         cell_size: float = 1.5, title: str | None = None) -> Figure:
    """Paper Fig. 7: shapes along a linear path between two latent vectors (nine in the paper)."""
    from .render import strip

    images = _crop_common(images)
    ts = np.linspace(0.0, 1.0, len(images)) if ts is None else ts
    return strip(images, [f"t = {t:.2f}" for t in ts], cell_size=cell_size, title=title)


def arithmetic_figure(images: Sequence[np.ndarray], labels: Sequence[str] = ("a", "b", "c", "a - b + c"), *,
                      cell_size: float = 2.0, title: str | None = None) -> Figure:
    """Paper Sec. 5.3: latent arithmetic, shown as ``a - b + c = result`` (four renders)."""
    images = _crop_common(images)
    if len(images) != 4 or len(labels) != 4:
        raise ValueError(f"latent arithmetic shows 4 shapes (a, b, c, a - b + c), got {len(images)}")
    aspect = images[0].shape[0] / images[0].shape[1]
    fig = Figure(figsize=(cell_size * 4 + 0.45 * 3, cell_size * aspect + 0.6), layout="constrained")
    grid = fig.add_gridspec(1, 7, width_ratios=[1, 0.22, 1, 0.22, 1, 0.22, 1])
    for k, (image, label) in enumerate(zip(images, labels)):
        ax = fig.add_subplot(grid[0, 2 * k])
        _image_axis(ax, image)
        ax.set_xlabel(label)
    for k, op in enumerate(("-", "+", "=")):
        ax = fig.add_subplot(grid[0, 2 * k + 1])
        ax.axis("off")
        ax.text(0.5, 0.5, op, ha="center", va="center", fontsize=22)
    if title:
        fig.suptitle(title)
    return fig


#: Colour of each row of the ablation (:data:`paper_repro.evaluate.ROWS`) in its figures.
EVALUATION_COLORS = {
    "train split": "0.45",
    "voxel 3D-GAN": "tab:red",
    "LFG raw": "tab:orange",
    "LFG low-pass": "tab:cyan",
    "LFG + HFG": "tab:blue",
    "LFG + HFG + symmetry": "tab:green",
}


def evaluation_spectra_figure(results: Mapping[str, Any], *, title: str | None = None) -> Figure:
    """Sec. 5 (ablation): radially averaged power spectrum of every SDF row against the data's.

    Parameters
    ----------
    results : what :func:`paper_repro.evaluate.evaluate` returns (or its ``evaluation.json``).

    One panel per class: the test split's spectrum (black, dashed) and each SDF row's mean
    spectrum (tanh units, :func:`paper_repro.spectral.radial_power_spectrum`), log power
    against ``|k|``, with the low-pass cutoff and the box corner ``sqrt(3) c`` dotted. Shells
    with less than ``1e-12`` of the curve's peak power (the low-pass part has none beyond the
    box corner) are not drawn. The voxel baseline is left out: its occupancy is not a distance
    field (the table compares it with the data's occupancy instead).
    """
    # Orders come from the lists: the JSON file stores its mappings with sorted keys.
    classes = {c: results["classes"][c] for c in results["settings"]["categories"]}
    cutoff = float(results["profile"]["spectral"]["cutoff"])
    fig, axes = plt.subplots(1, len(classes), figsize=(4.2 * len(classes) + 1.6, 3.8), layout="constrained",
                             squeeze=False, sharey=True)
    for ax, (category, entry) in zip(axes[0], classes.items()):
        data_drawn = False
        for name in results["rows"]:
            row = entry["rows"][name]
            if row["kind"] != "sdf":
                continue
            spec = row["spectrum"]
            if not data_drawn:
                k, p = np.asarray(spec["k"]), np.asarray(spec["power_data"])
                keep = p > 1e-12 * p.max()
                ax.semilogy(k[keep], p[keep], color="k", ls="--", lw=1.6, label="data (test split)")
                data_drawn = True
            k, p = np.asarray(spec["k"]), np.asarray(spec["power"])
            keep = p > 1e-12 * p.max(initial=0.0)
            ax.semilogy(k[keep], p[keep], color=EVALUATION_COLORS.get(name), lw=1.1, label=name)
        ax.axvline(cutoff, color="k", lw=0.8, ls=":")
        ax.axvline(np.sqrt(3) * cutoff, color="k", lw=0.6, ls=":")
        ax.text(cutoff, 0.02, f" c = {cutoff:g}", transform=ax.get_xaxis_transform(), va="bottom", fontsize=8)
        ax.set_title(f"{category} (test shapes: {entry['reference']['n_shapes']}, samples per row: {entry['n']})",
                     fontsize=9)
        ax.set_xlabel("|k| (cycles per grid side)")
    axes[0][0].set_ylabel("mean power per mode (tanh units)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=8)
    fig.suptitle(title or f"Power spectra of the ablation's rows vs the data ({results['settings']['profile']} "
                          "profile; dotted: cutoff c and box corner \u221a3 c)")
    return fig


def evaluation_metrics_figure(results: Mapping[str, Any], metrics: Sequence[str] | None = None, *,
                              title: str | None = None) -> Figure:
    """Sec. 5 (ablation): every metric per class and row, bars with 95 % bootstrap whiskers.

    Parameters
    ----------
    results : what :func:`paper_repro.evaluate.evaluate` returns (or its ``evaluation.json``).
    metrics : metric keys to draw (default: all, in the table's order).

    One panel per metric; classes along x, one bar per row (colours :data:`EVALUATION_COLORS`).
    A panel whose positive values span more than two decades is drawn on a log axis. n/a values
    are left empty; the voxel baseline's spectral bars are hatched (they compare occupancy with
    occupancy, not fields with fields). Grey lines mark targets (50 % for 1-NNA, 1 for the
    energy ratio, per class the test shapes' own mean for components).
    """
    info = {m["key"]: m for m in results["metrics"]}
    keys = list(metrics or info)
    classes = list(results["settings"]["categories"])  # lists keep the order; the JSON sorts keys
    rows = list(results["rows"])
    ncols = min(3, len(keys))
    nrows = -(-len(keys) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.4 * ncols, 3.0 * nrows), layout="constrained", squeeze=False)
    width = 0.8 / len(rows)
    for ax, key in zip(axes.flat, keys):
        m = info[key]
        values = []
        for j, name in enumerate(rows):
            for i, category in enumerate(classes):
                ci = results["classes"][category]["rows"][name]["metrics"].get(key)
                if ci is None:
                    continue
                x = i + (j - (len(rows) - 1) / 2) * width
                est, lo, hi = (ci[v] * m["scale"] for v in ("estimate", "low", "high"))
                voxel_spectrum = name == "voxel 3D-GAN" and key in ("spectral_error", "hf_energy_ratio")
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
                target = results["classes"][category]["reference"]["metrics"].get(key)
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
    handles = [plt.Rectangle((0, 0), 1, 1, color=EVALUATION_COLORS.get(name)) for name in rows]
    fig.legend(handles, rows, loc="outside lower center", ncols=min(len(rows), 6), fontsize=8)
    st = results["settings"]
    fig.suptitle(title or f"Ablation at the {st['profile']} profile: estimates with 95 % bootstrap intervals "
                          f"({st['n_boot']} replicates)")
    return fig
