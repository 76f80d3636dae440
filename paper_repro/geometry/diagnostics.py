"""Diagnostics of signed distance fields and of inside tests: what the figures of Sec. 3 show.

:func:`gradient_norm` checks the Eikonal property ``|grad f| = 1`` of a field on the grid;
:func:`ray_parity_inside` is the textbook inside test (ray parity) that the winding number
replaces; :func:`sign_comparison` puts both naive inside tests (ray parity, libigl's
pseudonormal) beside the winding-number sign of :func:`~paper_repro.geometry.mesh_to_sdf`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import igl
import numpy as np

from ..grid import cell_centres, grid_points, voxel_size
from .mesh_io import load_mesh, normalize_mesh
from .sdf import mesh_to_sdf

__all__ = ["gradient_norm", "ray_parity_inside", "SignComparison", "sign_comparison"]


def gradient_norm(field: Any) -> np.ndarray:
    """``|grad f|`` of a field on the unit-cube grid, in field units per world unit (1 for an
    exact distance: the Eikonal equation, paper Eq. 3).

    Central differences with spacing ``1 / R`` in the interior, one-sided on the outermost
    layer of cells.

    Parameters
    ----------
    field : (R, R, R) or (N, R, R, R) array on the grid of :mod:`paper_repro.grid`.

    Returns
    -------
    float64 array of the same shape.
    """
    f = np.asarray(field, dtype=np.float64)
    grads = np.gradient(f, voxel_size(f.shape[-1]), axis=(-3, -2, -1))
    return np.sqrt(sum(g**2 for g in grads))


def _cross2(o: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """z component of ``(e1 - o) x (e2 - o)`` for rows of 2D points (N, 2): twice the signed area."""
    return (e1[:, 0] - o[:, 0]) * (e2[:, 1] - o[:, 1]) - (e1[:, 1] - o[:, 1]) * (e2[:, 0] - o[:, 0])


def ray_parity_inside(vertices: np.ndarray, faces: np.ndarray, resolution: int, axis: int = 0) -> np.ndarray:
    """The textbook inside test: a grid point is inside when a ray from it along ``+axis``
    crosses the mesh an odd number of times.

    Exact for a closed, non-overlapping surface, wrong behind a hole (the ray leaves through
    it) and inside overlapping parts (each part adds two crossings). One ray per grid line:
    every triangle is tested against the lines its projection covers.

    Returns
    -------
    (R, R, R) bool on the grid of :mod:`paper_repro.grid`.
    """
    c = cell_centres(resolution)
    u, w = [a for a in range(3) if a != axis]
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]  # (F, 3, 3)
    p = tri[:, :, [u, w]]  # (F, 3, 2) projection onto the plane normal to the rays
    lo, hi = p.min(axis=1), p.max(axis=1)
    i0, i1 = np.searchsorted(c, lo[:, 0]), np.searchsorted(c, hi[:, 0], side="right")
    j0, j1 = np.searchsorted(c, lo[:, 1]), np.searchsorted(c, hi[:, 1], side="right")
    ni, nj = np.maximum(i1 - i0, 0), np.maximum(j1 - j0, 0)
    n = ni * nj
    crossings = np.zeros((resolution, resolution, resolution + 1), np.int32)  # [line u, line w, start]
    for chunk in np.array_split(np.arange(len(tri)), max(1, int(n.sum()) // 2_000_000 + 1)):
        counts = n[chunk]
        t = np.repeat(chunk, counts)  # triangle of each (triangle, line) candidate
        local = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
        ii, jj = i0[t] + local // nj[t], j0[t] + local % nj[t]
        q = np.stack([c[ii], c[jj]], axis=1)
        a, b, d = p[t, 0], p[t, 1], p[t, 2]
        area = _cross2(a, b, d)
        wa, wb, wd = _cross2(q, b, d), _cross2(a, q, d), _cross2(a, b, q)
        side = np.sign(area)
        hit = (area != 0) & (np.sign(wa) == side) & (np.sign(wb) == side) & (np.sign(wd) == side)
        t, ii, jj = t[hit], ii[hit], jj[hit]
        bary = np.stack([wa[hit], wb[hit], wd[hit]], axis=1) / area[hit, None]
        depth = (bary * tri[t][:, :, axis]).sum(axis=1)  # where the line crosses the triangle
        ahead = np.searchsorted(c, depth)  # points with index < ahead lie before the crossing
        np.add.at(crossings, (ii, jj, 0), 1)
        np.add.at(crossings, (ii, jj, ahead), -1)
    parity = (np.cumsum(crossings, axis=2)[:, :, :resolution] % 2).astype(bool)  # [u, w, axis]
    return np.moveaxis(parity, 2, axis)


@dataclass(frozen=True)
class SignComparison:
    """The winding-number SDF of a mesh beside naive inside tests of the same grid.

    Attributes
    ----------
    name : label of the mesh.
    sdf : (R, R, R) float32, :func:`~paper_repro.geometry.mesh_to_sdf` (positive inside).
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
    vertices, faces = load_mesh(mesh_path)
    vertices, _ = normalize_mesh(vertices, padding)
    sdf = mesh_to_sdf(vertices, faces, resolution)
    s, *_ = igl.signed_distance(grid_points(resolution), vertices, faces, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
    naive = {
        "pseudonormal": (np.asarray(s) < 0).reshape((resolution,) * 3),
        "ray parity (+x)": ray_parity_inside(vertices, faces, resolution, axis=0),
    }
    return SignComparison(Path(mesh_path).stem, sdf, naive)
