"""Surface points: what every point-cloud metric is computed on.

:func:`sample_surface_points` draws points uniformly by area from an extracted mesh (seeded);
:func:`sample_surface_points_batch` does it for a list of meshes. Point coordinates are world
coordinates of the grid convention (:mod:`paper_repro.grid`).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import trimesh

__all__ = ["sample_surface_points", "sample_surface_points_batch"]


def _vertices_faces(mesh) -> tuple[np.ndarray, np.ndarray]:
    """``(V, 3) float64`` vertices and ``(F, 3) int64`` faces of a Trimesh or a pair."""
    if isinstance(mesh, trimesh.Trimesh):
        vertices, faces = mesh.vertices, mesh.faces
    else:
        vertices, faces = mesh
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return vertices, faces


def sample_surface_points(mesh, n: int = 2048, seed: int | Sequence[int] = 0) -> np.ndarray:
    """Points drawn uniformly by area from the surface of a triangle mesh.

    A face is chosen with probability proportional to its area, then a point uniform in that
    triangle ``(a, b, c)`` is ``(1 - s) a + s (1 - v) b + s v c`` with ``s = sqrt(u)`` and
    ``u, v ~ U[0, 1)``.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (vertices, faces)
        ``vertices (V, 3)`` float, ``faces (F, 3)`` int, world frame.
    n : int
        Number of points.
    seed : int or sequence of int
        Seed of the ``numpy.random.Generator`` used; equal seeds give equal points.

    Returns
    -------
    (n, 3) float32 array in the mesh's frame.

    Raises
    ------
    ValueError
        If the mesh has no face of positive area.
    """
    vertices, faces = _vertices_faces(mesh)
    tri = vertices[faces]  # (F, 3 corners, 3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = area.sum()
    if not np.isfinite(total) or total <= 0.0:
        raise ValueError("cannot sample a mesh without surface area")
    rng = np.random.default_rng(seed)
    face = rng.choice(len(faces), size=n, p=area / total)
    u, v = rng.random((2, n))
    s = np.sqrt(u)[:, None]
    a, b, c = tri[face, 0], tri[face, 1], tri[face, 2]
    points = (1.0 - s) * a + s * (1.0 - v[:, None]) * b + s * v[:, None] * c
    return points.astype(np.float32)


def sample_surface_points_batch(meshes: Sequence, n: int = 2048, seed: int = 0) -> np.ndarray:
    """:func:`sample_surface_points` for each mesh of a list.

    Mesh ``i`` is sampled with the seed sequence ``[seed, i]``, so its points do not depend on
    the other meshes of the list (and differ from ``sample_surface_points(mesh, seed=seed)``).

    Returns
    -------
    (len(meshes), n, 3) float32 array.
    """
    out = np.empty((len(meshes), n, 3), dtype=np.float32)
    for i, mesh in enumerate(meshes):
        out[i] = sample_surface_points(mesh, n=n, seed=[seed, i])
    return out

