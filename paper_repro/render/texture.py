"""UV unwrapping and texture mapping of generated meshes: the last two post-processing steps
of paper Fig. 4 ("marching cubes, Laplace smoothing, uv-unwrap and texture mapping").

A mesh is cut into charts and packed into one atlas by ``xatlas`` (:func:`unwrap`), every
chart scaled by its area in the world, so that one texel covers the same surface everywhere
(``texels_per_unit`` texels per world unit of length). The texture is then *baked*
(:func:`bake`): each texel is mapped back to the 3-D point it shows, and a procedural solid
material (:data:`paper_repro.render.materials.MATERIALS`: wood, fabric, leather) is
evaluated there. Because the colour is a function of the 3-D point, both sides of a chart
seam get the same colour; the texels just outside each chart are baked by extrapolating its
triangles, and the rest of the atlas is filled from the nearest chart, so bilinear filtering
and mipmaps never read a background colour at a seam. Export to files is
:mod:`paper_repro.render.export`'s.

Frames: meshes are in the unit-cube world frame of :mod:`paper_repro.grid` (``+y`` up).
UVs follow OpenGL and glTF: ``(0, 0)`` is the bottom-left corner of the image, ``u`` to the
right, ``v`` up; atlas images are ``(H, W, 3) uint8`` with row 0 at the top, sRGB-encoded
(material colours are given linear, as :data:`paper_repro.render.SCENE_COLORS` are).

Example
-------
>>> import trimesh
>>> from paper_repro.render.texture import texture_mesh
>>> sphere = trimesh.creation.icosphere(radius=0.3)
>>> textured = texture_mesh(sphere, "wood", seed=0, texels_per_unit=128)
>>> textured.visual.uv.shape == (len(textured.vertices), 2)
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..config import RenderConfig
from .materials import as_material

__all__ = [
    "TEXTURE_PADDING",
    "MAX_ATLAS_SIDE",
    "texels_per_unit",
    "UVAtlas",
    "unwrap",
    "chart_labels",
    "chart_texel_density",
    "BAKE_SAMPLES",
    "bake",
    "texture_mesh",
    "texture_meshes",
    "is_textured",
    "seamless_normals",
]

#: Texels between two charts of an atlas: enough for bilinear filtering and two mip levels.
TEXTURE_PADDING = 4
#: Largest side of an atlas in texels; a mesh too large for it gets a lower texel density.
MAX_ATLAS_SIDE = 4096


def texels_per_unit(render: RenderConfig) -> int:
    """Texel density of a profile's renders, in texels per world unit of length: one texel per
    pixel of a single-object render of ``render.size`` pixels that spans the unit cube
    (about 1.5 per pixel in the furniture scene of Fig. 4)."""
    return int(render.size)


# --------------------------------------------------------------------------- unwrap
@dataclass(frozen=True)
class UVAtlas:
    """A mesh cut into charts and packed into one texture atlas.

    Attributes
    ----------
    vmap : (V',) int64, the input vertex of each atlas vertex (vertices on chart seams are
        split, one copy per chart).
    faces : (F', 3) int64 into the atlas vertices, the input's faces in the input's order.
    uv : (V', 2) float64 in [0, 1], OpenGL convention (``v`` up from the image's bottom row).
    size : (H, W) of the atlas image in texels.
    texels_per_unit : texels per world unit of length that the charts were scaled to.
    """

    vmap: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    size: tuple
    texels_per_unit: float


def unwrap(vertices: np.ndarray, faces: np.ndarray, *, texels_per_unit: float, padding: int = TEXTURE_PADDING,
           max_side: int = MAX_ATLAS_SIDE) -> UVAtlas:
    """Cut a mesh into charts and pack them into one atlas with ``xatlas``.

    Every chart is scaled by its world area, so the texel density is ``texels_per_unit``
    everywhere; where the atlas would then exceed ``max_side`` texels a side, the density is
    lowered for the whole mesh (``UVAtlas.texels_per_unit`` says by how much).

    Parameters
    ----------
    vertices : (V, 3) float, world frame.
    faces : (F, 3) int, with positive area.
    texels_per_unit : texels per world unit of length.
    padding : texels left between charts.

    Returns
    -------
    UVAtlas
    """
    import xatlas

    vertices = np.asarray(vertices, dtype=np.float32)
    faces = np.asarray(faces, dtype=np.uint32)
    tri = vertices[faces].astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    # Packing fills about half the atlas with charts (padding included); keep a margin of 2x.
    density = min(float(texels_per_unit), max_side / math.sqrt(max(4.0 * area, 1e-12)))
    for _ in range(8):
        atlas = xatlas.Atlas()
        atlas.add_mesh(vertices, faces)
        pack = xatlas.PackOptions()
        pack.padding, pack.texels_per_unit, pack.bilinear = int(padding), density, True
        atlas.generate(xatlas.ChartOptions(), pack)
        if atlas.atlas_count == 1 and max(atlas.width, atlas.height) <= max_side:
            break
        density *= 0.8 * max_side / max(atlas.width, atlas.height, max_side)
    else:
        raise RuntimeError(f"xatlas could not pack {len(faces)} faces into one {max_side}^2 atlas")
    vmap, new_faces, uv = atlas[0]
    return UVAtlas(vmap.astype(np.int64), new_faces.astype(np.int64), uv.astype(np.float64),
                   (int(atlas.height), int(atlas.width)), float(atlas.texels_per_unit))


def chart_labels(faces: np.ndarray) -> np.ndarray:
    """The chart of each face of an unwrapped mesh: faces that share a vertex (seams split
    vertices) are in one chart. ``faces`` (F, 3) int; returns (F,) int64 labels 0..C-1."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(faces, dtype=np.int64)
    n_faces, n_verts = len(faces), int(faces.max()) + 1 if len(faces) else 0
    rows = np.repeat(np.arange(n_faces), 3)
    incidence = coo_matrix((np.ones(3 * n_faces), (rows, faces.ravel())), shape=(n_faces, n_verts)).tocsr()
    _, labels = connected_components(incidence @ incidence.T, directed=False)
    return labels.astype(np.int64)


def chart_texel_density(mesh) -> np.ndarray:
    """Texels per world unit of length of each chart of a textured mesh:
    ``sqrt(texel area / world area)`` summed over the chart's faces.

    Returns
    -------
    (C,) float64, one per chart of :func:`chart_labels`, for the mesh's atlas image size.
    """
    w, h = mesh.visual.material.baseColorTexture.size
    uv = mesh.visual.uv[mesh.faces] * np.array([w, h])
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    labels = chart_labels(mesh.faces)
    texels = np.bincount(labels, weights=uv_area)
    world = np.bincount(labels, weights=mesh.area_faces)
    return np.sqrt(texels / np.maximum(world, 1e-30))


# --------------------------------------------------------------------------- bake
def _rasterize(uv_px: np.ndarray, faces: np.ndarray, size: tuple, reach: float):
    """For every texel (H, W) of an atlas (row 0 at ``v`` = 0), the face it shows and its
    barycentric coordinates there.

    ``uv_px`` (V, 2) are in texels (texel ``(i, j)`` has its centre at ``(i + .5, j + .5)``).
    Texels up to ``reach`` texels outside a face also take it (extrapolated barycentrics), so
    the colours just outside a chart continue its colours; where faces compete, the one whose
    edges the texel centre lies deepest inside wins.

    Returns
    -------
    face : (H, W) int64, -1 where no face reaches.
    bary : (H, W, 3) float64, barycentric coordinates of the texel centre in ``face``.
    """
    h, w = size
    tri = uv_px[faces]  # (F, 3, 2)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    cross = lambda p, q: p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]
    area2 = cross(b - a, c - a)
    ok = np.abs(area2) > 1e-12
    lo = np.clip(np.floor(tri.min(axis=1) - reach - 0.5), 0, [w - 1, h - 1]).astype(np.int64)
    hi = np.clip(np.ceil(tri.max(axis=1) + reach - 0.5), 0, [w - 1, h - 1]).astype(np.int64)
    nx, ny = (hi - lo + 1).T
    counts = np.where(ok, nx * ny, 0)
    fid = np.repeat(np.arange(len(faces)), counts)
    local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    ix, iy = lo[fid, 0] + local % nx[fid], lo[fid, 1] + local // nx[fid]
    p = np.stack([ix + 0.5, iy + 0.5], axis=1)
    a, b, c, area2 = a[fid], b[fid], c[fid], area2[fid]
    wa, wb = cross(c - b, p - b) / area2, cross(a - c, p - c) / area2
    bary = np.stack([wa, wb, 1.0 - wa - wb], axis=1)
    # Signed distance (texels) from the centre to each edge, positive inside.
    heights = np.abs(area2)[:, None] / np.maximum(
        np.stack([np.linalg.norm(c - b, axis=1), np.linalg.norm(a - c, axis=1), np.linalg.norm(b - a, axis=1)], 1),
        1e-12)
    score = (bary * heights).min(axis=1)
    keep = score > -reach
    fid, pix, bary, score = fid[keep], (iy * w + ix)[keep], bary[keep], score[keep]
    order = np.lexsort((score, pix))  # per texel, the best face last
    last = np.r_[pix[order][1:] != pix[order][:-1], True]
    chosen = order[last]
    face = np.full(h * w, -1, np.int64)
    out = np.zeros((h * w, 3))
    face[pix[chosen]], out[pix[chosen]] = fid[chosen], bary[chosen]
    return face.reshape(h, w), out.reshape(h, w, 3)


def _linear_to_srgb(rgb: np.ndarray) -> np.ndarray:
    rgb = np.clip(rgb, 0.0, 1.0)
    return np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * rgb ** (1 / 2.4) - 0.055)


#: Samples per texel side of :func:`bake`: each texel is the mean of ``BAKE_SAMPLES**2``
#: evaluations of the material over its square.
BAKE_SAMPLES = 2


def bake(vertices: np.ndarray, normals: np.ndarray, atlas: UVAtlas, material, seed: int,
         samples: int = BAKE_SAMPLES) -> np.ndarray:
    """Paint ``material`` into ``atlas``: each texel shows the material over the 3-D patch it covers.

    Each texel is the mean (in linear RGB) of ``samples x samples`` evaluations spread over its
    square, a box filter: the weave and pores of the materials have detail of a few texels,
    and a texel sampled at its centre only would alias, so that the same surface packed into
    another atlas (xatlas packs differently for input vertices a rounding error apart) would
    show a visibly different pattern. Filtered, it shows nearly the same one.

    Parameters
    ----------
    vertices, normals : (V, 3) float, the input mesh's vertices and unit vertex normals
        (world frame), indexed by ``atlas.vmap``.
    atlas : from :func:`unwrap`.
    material : a name of :data:`MATERIALS` or such a callable; it is given the box of
        ``vertices`` as ``bounds``.
    seed : the material's seed.
    samples : evaluations per texel side (1: the texel centre only).

    Returns
    -------
    (H, W, 3) uint8 sRGB atlas image, row 0 at the top (``v`` = 1). Texels within 1.5 texels
    of a chart are baked from its extrapolated triangles; the others copy the nearest baked
    texel, so that filtering across a chart's border stays in the chart's colours.
    """
    from scipy.ndimage import distance_transform_edt

    material = as_material(material)
    k = int(samples)
    if k < 1:
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    h, w = atlas.size
    vertices = np.asarray(vertices, dtype=np.float64)
    bounds = np.stack([vertices.min(axis=0), vertices.max(axis=0)]) if len(vertices) else None
    pos = vertices[atlas.vmap]
    nrm = np.asarray(normals, dtype=np.float64)[atlas.vmap]
    # The atlas at k times its resolution: sample (i, j) of texel (r, c) is fine texel (k r + i, k c + j).
    face, bary = _rasterize(atlas.uv * np.array([k * w, k * h]), atlas.faces, (k * h, k * w), reach=1.5 * k)
    baked = face >= 0
    corners = atlas.faces[face[baked]]  # (K, 3)
    b = bary[baked][:, :, None]
    points = (b * pos[corners]).sum(axis=1)
    n = (b * nrm[corners]).sum(axis=1)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    image = np.zeros((k * h, k * w, 3))
    image[baked] = material(points, n, seed, bounds=bounds)
    if baked.any() and not baked.all():
        _, (ri, ci) = distance_transform_edt(~baked, return_indices=True)
        image = image[ri, ci]
    image = image.reshape(h, k, w, k, 3).mean(axis=(1, 3))
    return np.rint(_linear_to_srgb(image[::-1]) * 255).astype(np.uint8)


# --------------------------------------------------------------------------- textured meshes
def is_textured(mesh) -> bool:
    """Whether ``mesh`` carries UVs and a base-colour texture (what :func:`texture_mesh` makes)."""
    visual = getattr(mesh, "visual", None)
    return (getattr(visual, "kind", None) == "texture" and getattr(visual, "uv", None) is not None
            and getattr(getattr(visual, "material", None), "baseColorTexture", None) is not None)


def texture_mesh(mesh, material, *, seed: int, texels_per_unit: float):
    """UV-unwrap ``mesh`` (:func:`unwrap`) and texture it with ``material`` (:func:`bake`).

    Parameters
    ----------
    mesh : trimesh.Trimesh, world frame; degenerate faces are dropped first.
    material : a name of :data:`MATERIALS` (``"wood"``, ``"fabric"``, ``"leather"``) or such
        a callable with ``name`` and ``roughness``.
    seed : the material's seed.
    texels_per_unit : texel density, see :func:`texels_per_unit`.

    Returns
    -------
    trimesh.Trimesh
        Vertices split along chart seams, ``visual`` a ``TextureVisuals`` with a
        ``PBRMaterial`` whose ``baseColorTexture`` is the atlas (PIL RGB image). ``metadata``
        keeps the input's and adds ``material``, ``seed``, ``texels_per_unit`` and
        ``atlas_size`` ``(H, W)``. A mesh without faces is returned unchanged.
    """
    import trimesh
    from PIL import Image

    if len(mesh.faces) == 0:
        return mesh
    material = as_material(material)
    mesh = mesh.copy()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    atlas = unwrap(mesh.vertices, mesh.faces, texels_per_unit=texels_per_unit)
    image = bake(mesh.vertices, mesh.vertex_normals, atlas, material, seed)
    pbr = trimesh.visual.material.PBRMaterial(
        name=material.name, baseColorTexture=Image.fromarray(image), baseColorFactor=[255, 255, 255, 255],
        metallicFactor=0.0, roughnessFactor=float(material.roughness), doubleSided=True)
    out = trimesh.Trimesh(mesh.vertices[atlas.vmap], atlas.faces, process=False,
                          visual=trimesh.visual.TextureVisuals(uv=atlas.uv, material=pbr))
    out.metadata.update(mesh.metadata)
    out.metadata.update(material=material.name, seed=int(seed), texels_per_unit=atlas.texels_per_unit,
                        atlas_size=atlas.size)
    return out


def texture_meshes(meshes: Sequence, material, *, seed: int, texels_per_unit: float) -> list:
    """:func:`texture_mesh` for each mesh, each with its own seed drawn from ``seed`` (so the
    tables of one scene show different wood). Empty meshes are passed through."""
    seeds = np.random.SeedSequence(int(seed)).generate_state(max(len(meshes), 1))
    return [texture_mesh(m, material, seed=int(s), texels_per_unit=texels_per_unit) for m, s in zip(meshes, seeds)]


def seamless_normals(mesh) -> np.ndarray:
    """Vertex normals that ignore chart seams: (V, 3) float64 unit normals, the area-weighted
    mean of the normals of every face round the vertex's *position*.

    An unwrapped mesh has its seam vertices split, and normals computed per copy would differ
    on both sides of a seam (a visible crease under smooth shading).
    """
    vertices = np.asarray(mesh.vertices)
    _, inverse = np.unique(vertices, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    tri = vertices[mesh.faces]
    weighted = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # length: twice the face area
    sums = np.zeros((inverse.max() + 1, 3))
    for k in range(3):
        np.add.at(sums, inverse[mesh.faces[:, k]], weighted)
    normals = sums[inverse]
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.where(length > 1e-20, normals / np.maximum(length, 1e-20), [0.0, 1.0, 0.0])
