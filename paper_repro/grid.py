"""The one grid convention of the project.

A grid of resolution ``R`` samples the unit cube ``[-0.5, 0.5]^3`` at its ``R^3`` cell
centres. Array axes ``(0, 1, 2)`` are world ``(x, y, z)`` (``indexing='ij'``), so
``field[i, j, k]`` is the value at ``(cell_centres(R)[i], cell_centres(R)[j],
cell_centres(R)[k])``. The voxel size is ``1 / R`` and the first centre is
``-0.5 + 0.5 / R``.

World frame of every shape: ``+y`` is up, ``x`` is left-right and ``z`` front-back. Shapes are
mirror-symmetric about the plane ``x = 0``, i.e. about array axis :data:`SYMMETRY_AXIS`.

Sign convention (the paper's Eq. 1): a signed distance field is **positive inside** the solid
and **negative outside**; the surface is its zero level set.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "EXTENT",
    "SYMMETRY_AXIS",
    "voxel_size",
    "cell_centres",
    "grid_points",
    "grid_origin",
    "world_to_index",
    "index_to_world",
]

EXTENT = (-0.5, 0.5)
SYMMETRY_AXIS = 0  # mirror x -> -x


def voxel_size(resolution: int) -> float:
    """Edge length of one cell, ``1 / R``."""
    return 1.0 / int(resolution)


def cell_centres(resolution: int) -> np.ndarray:
    """Coordinates of the cell centres along one axis.

    Returns
    -------
    (R,) float64 array ``-0.5 + (i + 0.5) / R``.
    """
    r = int(resolution)
    if r < 1:
        raise ValueError(f"grid resolution must be positive, got {resolution}")
    return -0.5 + (np.arange(r, dtype=np.float64) + 0.5) / r


def grid_points(resolution: int) -> np.ndarray:
    """All cell centres as points.

    Returns
    -------
    (R**3, 3) float64 array in world coordinates, in C order of an ``(R, R, R)`` array
    with axes (x, y, z), so ``values.reshape(R, R, R)`` is a field on this grid.
    """
    c = cell_centres(resolution)
    x, y, z = np.meshgrid(c, c, c, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


def grid_origin(resolution: int) -> np.ndarray:
    """World position of array index (0, 0, 0): the first cell centre on every axis. (3,) float64."""
    return np.full(3, -0.5 + 0.5 / int(resolution))


def index_to_world(index: np.ndarray, resolution: int) -> np.ndarray:
    """Map (fractional) array indices ``(..., 3)`` to world coordinates ``(..., 3)``.

    This is the map marching cubes needs: a vertex at index ``v`` lies at
    ``origin + v / R`` in the world frame.
    """
    return grid_origin(resolution) + np.asarray(index, dtype=np.float64) / int(resolution)


def world_to_index(points: np.ndarray, resolution: int) -> np.ndarray:
    """Inverse of :func:`index_to_world`: world points ``(..., 3)`` to fractional indices."""
    return (np.asarray(points, dtype=np.float64) - grid_origin(resolution)) * int(resolution)
