"""Renders of many shapes: samples with a placeholder for shapes without surface, furniture
scenes (textured in one pass, or flat colours composited by depth), and the common crop that
lets renders sit side by side.

Everything here draws through :class:`paper_repro.render.gl.Renderer` (its camera, lights
and materials; :func:`~paper_repro.render.gl.render_mesh` shares one GL context per
backend). The shapes of one call are framed by one camera, fitted to the box of them all
(:func:`framing_bounds`): a call per figure row makes a row's shapes fill their images while
keeping their relative size; :func:`crop_common` then cuts what margin is left, with one box
for all. Images are ``(H, W, 3) uint8`` on white.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..config import RenderConfig
from .gl import UNIT_CUBE, Renderer, View, render_mesh
from .texture import is_textured, seamless_normals

__all__ = [
    "render_size",
    "framing_bounds",
    "stage_meshes",
    "placeholder_image",
    "render_meshes",
    "render_stages",
    "SCENE_COLORS",
    "SCENE_VIEW",
    "Scene",
    "compose_scene",
    "render_scene",
    "crop_common",
]

def render_size(render: RenderConfig, scale: int = 1) -> tuple[int, int]:
    """``(H, W)`` of one render: the profile's ``render.size`` square, times ``scale`` (e.g.
    ``render.scene_scale`` for the furniture scene)."""
    side = int(render.size) * int(scale)
    return side, side


# --------------------------------------------------------------------------- samples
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


def placeholder_image(size: tuple[int, int]) -> np.ndarray:
    """A light grey ``(H, W, 3) uint8`` image crossed by two grey diagonals: "this sample has
    no surface". ``size`` is ``(H, W)``."""
    h, w = size
    image = np.full((h, w, 3), _PLACEHOLDER_LEVELS[0], np.uint8)
    t = np.linspace(0.0, 1.0, 4 * max(h, w))
    for ys in (t * (h - 1), (1 - t) * (h - 1)):
        image[np.rint(ys).astype(int), np.rint(t * (w - 1)).astype(int)] = _PLACEHOLDER_LEVELS[1]
    return image


def framing_bounds(meshes) -> np.ndarray:
    """The bounding box (2, 3) of every mesh with faces (world frame): what one camera for
    them all fits; :data:`~paper_repro.render.gl.UNIT_CUBE` when no mesh has a face."""
    boxes = [m.bounds for m in meshes if m is not None and len(m.faces) > 0]
    if not boxes:
        return UNIT_CUBE.copy()
    return np.stack([np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)])


def render_meshes(meshes, *, size: tuple[int, int] = (256, 256), view: str = "three_quarter",
                  color: Sequence[float] | None = None, bounds=None) -> list[np.ndarray]:
    """Render each mesh with :func:`~paper_repro.render.gl.render_mesh` (one shared GL context).

    One camera for all: fitted to ``bounds`` (2, 3), by default :func:`framing_bounds` of the
    meshes, so that they fill their images and keep their relative sizes (call once per
    figure row); :data:`~paper_repro.render.gl.UNIT_CUBE` frames the whole grid instead. An
    empty mesh (``metadata["empty"]``) or None gives :func:`placeholder_image`'s crossed grey
    image.

    Returns
    -------
    list of (H, W, 3) uint8 images.
    """
    meshes = list(meshes)
    bounds = framing_bounds(meshes) if bounds is None else bounds
    images = []
    for mesh in meshes:
        if mesh is None or len(mesh.faces) == 0:
            images.append(placeholder_image(size))
        else:
            images.append(render_mesh(mesh, view, size, color=color, bounds=bounds))
    return images


def render_stages(stages, stage: str = "final", *, indices: Sequence[int] | None = None,
                  size: tuple[int, int] = (256, 256), view: str = "three_quarter",
                  color: Sequence[float] | None = None, bounds=None, **mesh_kwargs) -> list[np.ndarray]:
    """:func:`stage_meshes` then :func:`render_meshes` (one camera for the batch): one
    (H, W, 3) uint8 image per sample."""
    return render_meshes(stage_meshes(stages, stage, indices, **mesh_kwargs), size=size, view=view, color=color,
                         bounds=bounds)


# --------------------------------------------------------------------------- scenes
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
    layers : ``(mesh, rgb)`` pairs, world frame inside ``[-0.5, 0.5]^3`` with ``+y`` up: one
        per row (its untextured meshes, concatenated), one per textured mesh
        (:func:`~paper_repro.render.texture.texture_mesh`, in its row's colour), and the
        floor last (see :func:`render_scene`).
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
        The rows (see :class:`Scene`) and the floor, uniformly scaled so the whole
        scene's longest side is 0.96 and centred in the unit cube. No layers at all when no
        mesh has a surface.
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
    if not placed_rows:  # nothing to stand on the floor: an empty scene (rendered as a placeholder)
        return Scene((), 1.0)
    # A row's untextured meshes become one mesh; textured ones stay apart, each with its own
    # atlas (concatenating would repack, and so resample, their textures).
    layers = [layer for meshes, color in placed_rows for layer in _row_layers(meshes, color)]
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


def _row_layers(meshes: list, color: tuple) -> list:
    import trimesh

    plain = [m for m in meshes if not is_textured(m)]
    return [(m, color) for m in meshes if is_textured(m)] + ([(trimesh.util.concatenate(plain), color)] if plain else [])


def render_scene(scene: Scene, *, size: tuple[int, int] = (1024, 1024), view=None, crop: bool = True,
                 texture: bool = True) -> np.ndarray:
    """Render a :class:`Scene` from one camera on white, fitted to the scene's box.

    With ``texture`` (the default) and at least one textured layer
    (:func:`~paper_repro.render.texture.texture_mesh`), all layers are drawn in one pass, each
    textured layer with its own base-colour texture and the others in their colour. Otherwise
    (``texture=False``, or no layer has a texture) :class:`~paper_repro.render.gl.Renderer`'s
    one-material renders are made layer by layer and each pixel takes the nearest layer.
    Lighting is the renderer's rig either way; there are no cast shadows.

    ``view`` is a :class:`~paper_repro.render.gl.View` or preset name; default :data:`SCENE_VIEW`.

    Returns
    -------
    (H', W', 3) uint8, cropped to the scene's extent (plus a small margin) when ``crop``;
    :func:`placeholder_image` of ``size`` for a scene without layers.
    """
    if not scene.layers:
        return placeholder_image(size)
    view = SCENE_VIEW if view is None else view
    bounds = framing_bounds([mesh for mesh, _ in scene.layers])
    if texture and any(is_textured(mesh) for mesh, _ in scene.layers):
        with Renderer(size=size) as renderer:
            image = renderer.draw(_layer_meshes(renderer, scene.layers), view, bounds=bounds)
    else:
        image = np.full((*size, 3), 255, np.uint8)
        nearest = np.full(size, np.inf, np.float32)
        for mesh, color in scene.layers:
            rgb, depth = render_mesh(mesh, view, size, color=color, depth=True, bounds=bounds)
            take = (depth > 0) & (depth < nearest)
            image[take] = rgb[take]
            nearest[take] = depth[take]
    return _crop_to_content(image) if crop else image


def _layer_meshes(renderer: Renderer, layers) -> list:
    """``(mesh, material, smooth)`` of each ``(mesh, rgb)`` layer with faces, for
    :meth:`Renderer.draw`: a textured mesh with its texture and its normals made seamless
    (no shading crease along UV seams), any other in its layer colour."""
    meshes = []
    for mesh, color in layers:
        if len(mesh.faces) == 0:
            continue
        if is_textured(mesh):
            source = mesh.visual.material
            material = renderer.material(texture=source.baseColorTexture, roughness=source.roughnessFactor)
            mesh = mesh.copy()
            mesh.vertex_normals = seamless_normals(mesh)
        else:
            material = renderer.material(color)
        meshes.append((mesh, material, True))
    return meshes


# --------------------------------------------------------------------------- cropping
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


def crop_common(images: Sequence[np.ndarray], pad: float = 0.06) -> list[np.ndarray]:
    """Cut same-size renders to the union of their objects' bounding boxes.

    A camera fitted to a row's box (:func:`render_meshes`) still leaves a margin around the
    smaller shapes of the row; one common box keeps the shapes' relative sizes and positions. Placeholders
    (:func:`placeholder_image`) do not widen the box; they are drawn anew at its size.

    Parameters
    ----------
    images : (H, W, 3) uint8 renders on white; of different sizes, they are returned as they are.
    pad : margin around the box, as a fraction of its height and width.

    Returns
    -------
    list of (H', W', 3) uint8 images cut to one box; the input unchanged when the sizes
    differ or no image has an object.
    """
    images = list(images)
    if len({im.shape for im in images}) != 1:
        return images
    masks = [(im < 255).any(axis=2) for im in images if not _is_placeholder(im)]
    box = _content_box(np.logical_or.reduce(masks), pad) if masks else None
    if box is None:
        return images
    size = (box[0].stop - box[0].start, box[1].stop - box[1].start)
    return [placeholder_image(size) if _is_placeholder(im) else im[box] for im in images]
