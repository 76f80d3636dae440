"""Fields -> triangle meshes: marching cubes, smoothing, components, export (paper Sec. 5.1).

Every mesh lives in the world frame of :mod:`paper_repro.grid`: vertices are in the unit cube
``[-0.5, 0.5]^3``, ``+y`` up, and faces are wound counter-clockwise seen from outside, so
normals point **out** of the solid and the signed volume is positive.

Two kinds of surface come out of the generators:

- an SDF-like field (LFG / HFG, positive inside): :func:`field_to_mesh` extracts its zero
  level set with marching cubes and post-processes it as the paper's rendering figure lists
  (Laplacian-type smoothing, optional decimation, components);
- an occupancy grid (the voxel 3D-GAN baseline): :func:`voxels_to_mesh` draws each occupied
  cell as a cube, unsmoothed, which is how that baseline really looks.

Example
-------
>>> import numpy as np
>>> from paper_repro.grid import grid_points
>>> sdf = (0.3 - np.linalg.norm(grid_points(32), axis=1)).reshape(32, 32, 32)
>>> mesh = field_to_mesh(sdf)
>>> bool(abs(mesh.volume / (4 / 3 * np.pi * 0.3**3) - 1) < 0.02), bool(mesh.is_watertight)
(True, True)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh
from skimage.measure import marching_cubes
from trimesh import smoothing

from .grid import EXTENT, grid_origin, voxel_size
from .io import atomic_path

__all__ = [
    "EmptySurfaceError",
    "SMOOTHING_METHODS",
    "MESH_FORMATS",
    "field_to_mesh",
    "voxels_to_mesh",
    "smooth_mesh",
    "decimate_mesh",
    "largest_component",
    "export_mesh",
]

#: ``"taubin"`` (default): Laplacian steps alternating with inflating ones, so thin parts such
#: as chair legs keep their thickness; ``"laplacian"``: plain umbrella-operator steps (shrinks
#: by about a per cent per five steps on a 64^3 sphere, more on thin parts); ``"none"``.
SMOOTHING_METHODS = ("taubin", "laplacian", "none")

#: File types :func:`export_mesh` writes (through trimesh).
MESH_FORMATS = ("obj", "ply", "stl", "glb")


class EmptySurfaceError(ValueError):
    """The field has no crossing of the iso level: all inside or all outside (or not finite)."""


def _as_grid(field, name: str = "field") -> np.ndarray:
    """A numpy ``(R, R, R)`` array from a numpy array or torch tensor with leading size-1 axes."""
    if hasattr(field, "detach"):  # torch tensor, without importing torch here
        field = field.detach().cpu().numpy()
    grid = np.asarray(field)
    while grid.ndim > 3 and grid.shape[0] == 1:
        grid = grid[0]
    if grid.ndim != 3 or len(set(grid.shape)) != 1:
        raise ValueError(f"{name} must be a cubic (R, R, R) grid (leading size-1 axes allowed), got shape {np.shape(field)}")
    return grid


def field_to_mesh(
    field,
    level: float = 0.0,
    *,
    smooth: str = "taubin",
    smooth_steps: int = 5,
    decimate: float | None = None,
    components: str = "all",
    close_boundary: bool = True,
    allow_empty: bool = False,
) -> trimesh.Trimesh:
    """Extract the ``level`` set of a positive-inside field as an outward-facing world mesh.

    Parameters
    ----------
    field : (R, R, R) float array or tensor (leading size-1 axes are dropped)
        Values at the cell centres of :mod:`paper_repro.grid`, positive inside. Raw or
        truncation-scaled SDFs give the same surface at ``level=0``.
    level : iso value of the surface.
    smooth : one of :data:`SMOOTHING_METHODS`.
    smooth_steps : smoothing iterations (0 disables smoothing).
    decimate : keep about this fraction of the faces (quadric decimation), or None.
    components : ``"all"`` keeps every connected piece (the honest default: floating debris
        from the generator stays visible); ``"largest"`` keeps the piece with most faces.
    close_boundary : pad the grid with one layer of outside values first, so a solid touching
        the grid's faces is capped there and the mesh is closed (its volume is meaningful).
    allow_empty : return an empty mesh (``mesh.metadata["empty"] = True``) instead of raising
        when there is no surface.

    Returns
    -------
    trimesh.Trimesh
        Vertices ``(V, 3)`` float64 in world coordinates; faces ``(F, 3)`` int64 wound so that
        normals point away from the solid (positive signed volume for closed meshes).

    Raises
    ------
    EmptySurfaceError
        when the field is nowhere above or nowhere below ``level``, or holds NaN/inf.
    """
    grid = _as_grid(field).astype(np.float32, copy=False)
    res = grid.shape[0]
    if smooth not in SMOOTHING_METHODS:
        raise ValueError(f"smooth must be one of {SMOOTHING_METHODS}, got {smooth!r}")
    if components not in ("all", "largest"):
        raise ValueError(f"components must be 'all' or 'largest', got {components!r}")
    lo, hi = float(grid.min()), float(grid.max())
    if not (np.isfinite(lo) and np.isfinite(hi)) or not lo < level < hi:
        reason = (
            "contains NaN or inf" if not (np.isfinite(lo) and np.isfinite(hi))
            else f"has no crossing of level {level} (values in [{lo:.4g}, {hi:.4g}]: "
            f"{'all outside' if hi <= level else 'all inside'})"
        )
        if allow_empty:
            return _empty_mesh(reason)
        raise EmptySurfaceError(f"no surface to extract: the {res}^3 field {reason}")

    origin = grid_origin(res)
    if close_boundary:
        # Any value below the level caps the solid; half a cell beyond the last centre.
        grid = np.pad(grid, 1, mode="constant", constant_values=min(lo, level) - 1.0)
        origin = origin - voxel_size(res)
    # Positive inside means the field *ascends* into the solid; with that flag skimage winds
    # the triangles so that normals point out (checked by the sphere test's signed volume).
    verts, faces, _, _ = marching_cubes(
        grid, level=level, spacing=(voxel_size(res),) * 3, gradient_direction="ascent", allow_degenerate=False
    )
    mesh = trimesh.Trimesh(verts.astype(np.float64) + origin, faces.astype(np.int64), process=False)
    mesh.merge_vertices()  # skimage already shares vertices; this also drops exact duplicates

    if components == "largest":
        mesh = largest_component(mesh)
    mesh = smooth_mesh(mesh, method=smooth, steps=smooth_steps)
    if decimate is not None:
        mesh = decimate_mesh(mesh, decimate)
    mesh.metadata.update({"empty": False, "level": float(level), "resolution": res, "kind": "sdf"})
    return mesh


def _empty_mesh(reason: str) -> trimesh.Trimesh:
    mesh = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
    mesh.metadata.update({"empty": True, "reason": reason})
    return mesh


def smooth_mesh(mesh: trimesh.Trimesh, method: str = "taubin", steps: int = 10) -> trimesh.Trimesh:
    """Smooth ``mesh`` in place with ``steps`` iterations of ``method`` and return it.

    ``"taubin"`` uses ``lambda = 0.5, mu = -0.53`` (trimesh's ``nu``), the classic
    non-shrinking pair; ``"laplacian"`` is explicit umbrella smoothing with ``lambda = 0.5``
    and no volume rescaling (a global rescale would fatten thin parts to save the volume).
    """
    if method not in SMOOTHING_METHODS:
        raise ValueError(f"smooth must be one of {SMOOTHING_METHODS}, got {method!r}")
    if method == "none" or steps <= 0 or len(mesh.faces) == 0:
        return mesh
    if method == "taubin":
        smoothing.filter_taubin(mesh, lamb=0.5, nu=0.53, iterations=int(steps))
    else:
        smoothing.filter_laplacian(mesh, lamb=0.5, iterations=int(steps), volume_constraint=False)
    return mesh


def decimate_mesh(mesh: trimesh.Trimesh, fraction: float) -> trimesh.Trimesh:
    """Quadric decimation to about ``fraction`` of the faces (trimesh, which needs the
    ``fast-simplification`` package: ``pip install fast-simplification``)."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"decimate must be a fraction in (0, 1], got {fraction}")
    if fraction == 1.0 or len(mesh.faces) == 0:
        return mesh
    try:
        import fast_simplification  # noqa: F401  (trimesh imports it lazily; fail here, clearly)
    except ImportError as exc:
        raise ImportError(
            "mesh decimation needs the fast-simplification package: pip install fast-simplification"
        ) from exc
    out = mesh.simplify_quadric_decimation(face_count=max(4, int(round(len(mesh.faces) * fraction))))
    out.metadata.update(mesh.metadata)
    return out


def largest_component(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The connected piece with the most faces (pieces share edges), as a new mesh."""
    if len(mesh.faces) == 0:
        return mesh
    pieces = trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(mesh.faces)), min_len=1)
    if len(pieces) <= 1:
        return mesh
    keep = max(pieces, key=len)
    out = trimesh.Trimesh(mesh.vertices, mesh.faces[np.sort(keep)], process=False)
    out.remove_unreferenced_vertices()
    out.metadata.update(mesh.metadata)
    return out


# Corner offsets of a unit quad spanned by the two axes after ``axis`` (cyclic, so that
# e_u x e_w = e_axis): listed in this order the quad faces +axis.
_QUAD = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])


def voxels_to_mesh(occupancy, threshold: float = 0.5, *, allow_empty: bool = False) -> trimesh.Trimesh:
    """Draw every occupied cell as a cube; only faces between filled and empty cells are kept.

    Parameters
    ----------
    occupancy : (R, R, R) float or bool array or tensor (leading size-1 axes are dropped)
        The voxel baseline's sigmoid output on the grid; a cell is filled when ``> threshold``.

    Returns
    -------
    trimesh.Trimesh
        Closed, outward-facing, flat-shaded cube surface: cell ``(i, j, k)`` spans
        ``[-0.5 + i / R, -0.5 + (i + 1) / R]`` on x (likewise y, z), so the volume is
        exactly ``#filled / R^3``. ``metadata["flat_shading"]`` tells the renderer not to
        smooth its normals.
    """
    grid = _as_grid(occupancy, "occupancy")
    res = grid.shape[0]
    filled = grid > threshold if grid.dtype != bool else grid
    if not filled.any():
        reason = f"no cell above the occupancy threshold {threshold}"
        if allow_empty:
            return _empty_mesh(reason)
        raise EmptySurfaceError(f"no surface to extract: the {res}^3 grid has {reason}")
    padded = np.pad(filled, 1)
    inner = (slice(1, -1),) * 3
    quads = []
    for axis in range(3):
        u, w = (axis + 1) % 3, (axis + 2) % 3
        for step in (1, -1):
            neighbour = np.roll(padded, -step, axis=axis)[inner]
            cells = np.argwhere(filled & ~neighbour)  # (N, 3) cells with an exposed face
            corners = np.repeat(cells[:, None, :], 4, axis=1)  # (N, 4, 3) lattice points
            corners[:, :, axis] += 1 if step == 1 else 0
            corners[:, :, u] += _QUAD[:, 0]
            corners[:, :, w] += _QUAD[:, 1]
            quads.append(corners if step == 1 else corners[:, ::-1])
    quads = np.concatenate(quads)  # (Q, 4, 3) integer lattice, counter-clockwise from outside
    lattice, inverse = np.unique(quads.reshape(-1, 3), axis=0, return_inverse=True)
    q = inverse.reshape(-1, 4)
    faces = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    vertices = EXTENT[0] + lattice.astype(np.float64) * voxel_size(res)
    mesh = trimesh.Trimesh(vertices, faces.astype(np.int64), process=False)
    mesh.metadata.update(
        {"empty": False, "resolution": res, "kind": "voxel", "flat_shading": True, "filled": int(filled.sum())}
    )
    return mesh


def export_mesh(mesh: trimesh.Trimesh, path: str | os.PathLike, file_type: str | None = None) -> Path:
    """Write ``mesh`` atomically as OBJ, PLY, STL or GLB (from the suffix unless ``file_type``)."""
    path = Path(path)
    kind = (file_type or path.suffix.lstrip(".")).lower()
    if kind not in MESH_FORMATS:
        raise ValueError(f"unknown mesh format {kind!r} for {path} (known: {', '.join(MESH_FORMATS)})")
    if len(mesh.faces) == 0:
        raise EmptySurfaceError(f"refusing to write an empty mesh to {path}")
    with atomic_path(path) as tmp:
        mesh.export(tmp, file_type=kind)
    return path
