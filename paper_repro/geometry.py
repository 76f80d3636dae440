"""Mesh -> normalized unit cube -> signed distance grid (paper Sec. 3).

PROVISIONAL first version (exact distance to all triangles, winding-number sign); the
geometry work replaces it with the boundary-clipped field of the paper's Eq. 1.
"""

from __future__ import annotations

import igl
import numpy as np

from .grid import grid_points

__all__ = ["normalize_mesh", "mesh_to_sdf"]


def normalize_mesh(vertices, padding: float = 0.05):
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(0), v.max(0)
    scale = (1.0 - 2.0 * padding) / float((hi - lo).max())
    return (v - (lo + hi) / 2) * scale


def mesh_to_sdf(vertices, faces, resolution: int = 64):
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    p = grid_points(resolution)
    d2, _, _ = igl.point_mesh_squared_distance(p, v, f)
    w = igl.winding_number(v, f, p)
    sdf = np.sqrt(d2) * np.where(w > 0.5, 1.0, -1.0)
    return sdf.reshape((resolution,) * 3).astype(np.float32)
