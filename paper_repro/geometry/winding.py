"""Step 2: the generalized winding number ``w`` of a soup (Jacobson et al. 2013), whose solid is
``{x : w(x) > 1/2}``, and the flood fill that carries it over a grid.

:func:`winding_number` evaluates ``w`` at points, exactly (libigl's hierarchical sum, or a
direct sum for a few points) or fast (libigl's fast winding number, evaluated exactly where
it could flip a decision). On the grid of a closed soup, :func:`_grid_winding` evaluates ``w``
once per region of space that no face crosses and at the few points near the surface.
"""

from __future__ import annotations

from typing import Any

import igl
import numpy as np
from scipy import ndimage

from ..grid import voxel_size
from .mesh_io import validate_mesh
from .soup import _Soup

__all__ = ["FAST_WINDING_TOLERANCE", "winding_number"]


#: A fast winding number is trusted only this far from the decision it feeds: from 1/2 for the
#: inside test of an open soup, from the nearest integer for a closed one (whose exact winding
#: number is an integer off the surface); closer values are evaluated exactly. Away from the
#: surface the fast value is within 4e-3 of the exact one on the test meshes, 12x inside.
FAST_WINDING_TOLERANCE = 0.05

#: libigl's fast winding number works in single precision: closer than ~1e-8 (of the mesh size)
#: to a face it returns the wrong side, off by exactly 1, with no sign of doubt. Points closer
#: than this fraction of the mesh size are always evaluated exactly.
_FAST_MIN_DISTANCE = 1e-6


def _winding_exact(soup: _Soup, q: np.ndarray) -> np.ndarray:
    """Exact winding number at ``q`` (Q, 3). libigl's hierarchical sum costs a set-up per
    call (0.6 s at 80k faces), so a few points are summed directly over every face."""
    q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, 3)
    if len(q) > 200 or len(q) * len(soup.f) > 20_000_000:
        return igl.winding_number(soup.v, soup.f, q)
    out = np.zeros(len(q))
    tri = soup.tri
    chunk = max(1, 2_000_000 // len(soup.f))
    for i in range(0, len(q), chunk):
        a, b, c = (tri[None, :, j] - q[i:i + chunk, None] for j in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc
               + np.einsum("pfi,pfi->pf", b, c) * la + np.einsum("pfi,pfi->pf", c, a) * lb)
        out[i:i + chunk] = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)  # solid angle / 4 pi
    return out


def _winding_fast(soup: _Soup, q: np.ndarray, dist: np.ndarray, resolve: bool = True):
    """Fast winding number at ``q`` (Q, 3), whose distances to the soup are ``dist`` (Q,);
    rounded to integers on a closed soup. Where it could be wrong it is evaluated exactly,
    or, with ``resolve=False``, left and flagged: then returns ``(w, doubt)``."""
    q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, 3)
    if len(q) == 0:
        return np.zeros(0) if resolve else (np.zeros(0), np.zeros(0, dtype=bool))
    w = soup.fast_winding_tree().winding_number(q)
    if soup.closed:
        rounded = np.round(w)
        doubt = np.abs(w - rounded) > FAST_WINDING_TOLERANCE
        w = rounded
    else:
        doubt = np.abs(w - 0.5) < FAST_WINDING_TOLERANCE
    doubt |= dist < _FAST_MIN_DISTANCE * soup.size
    if not resolve:
        return w, doubt
    if doubt.any():
        w[doubt] = _winding_exact(soup, q[doubt])
    return w


def _winding(soup: _Soup, q: np.ndarray, method: str, dist: np.ndarray | None = None) -> np.ndarray:
    """``w`` at ``q`` (Q, 3) by ``method`` (``"exact"`` or ``"fast"``); ``dist`` (Q,) the distances to the
    soup if known (the fast method needs them)."""
    if method == "exact":
        return _winding_exact(soup, q)
    if dist is None:
        dist = np.sqrt(soup.squared_distance(q)[0]) if len(q) else np.zeros(0)
    return _winding_fast(soup, q, dist)


def winding_number(vertices: Any, faces: Any, points: Any, method: str = "fast") -> np.ndarray:
    """Generalized winding number of a triangle soup at points.

    Parameters
    ----------
    vertices : (V, 3) float; faces : (F, 3) int
    points : (P, 3) float, in the frame of the vertices
    method : ``"exact"`` (libigl's exact hierarchical sum) or ``"fast"`` (libigl's fast winding
        number, evaluated exactly where it could flip a decision: within
        :data:`FAST_WINDING_TOLERANCE` of 1/2, or of an integer for a closed soup, or within
        1e-6 of the surface). Fast values of a closed soup are rounded to integers.

    Returns
    -------
    (P,) float64: 1 inside a closed outward-oriented surface, 0 outside, fractional near holes.
    """
    if method not in ("exact", "fast"):
        raise ValueError(f"method must be 'exact' or 'fast', got {method!r}")
    soup = _Soup(*validate_mesh(vertices, faces))
    return _winding(soup, np.asarray(points, dtype=np.float64).reshape(-1, 3), method)


def _grid_winding(d: np.ndarray, resolution: int, q: np.ndarray, soup: _Soup) -> np.ndarray | None:
    """Winding number of a closed soup at every grid point, by flood fill; None if not integral.

    Grid points ``p, q`` with ``d(p) + d(q) > |p - q|`` are joined by a segment that their two
    empty balls cover, so no face separates them and ``w(p) = w(q)``. Points farther than half
    a voxel from the surface are labelled by 6-connected regions; nearer points join a labelled
    point among their 26 neighbours wherever the two balls cover the segment (three sweeps);
    one evaluation per region (at its point farthest from the surface, where the fast winding
    number rounds exactly) labels them all, and the few points left are evaluated one by one.
    """
    r = int(resolution)
    h = voxel_size(r) * (1.0 + 1e-9)
    d3 = d.reshape(r, r, r)
    label, n = ndimage.label(d3 > h / 2)
    if n == 0:
        return None
    label = label.ravel()
    loose = np.flatnonzero(label == 0)
    ijk = np.column_stack(np.unravel_index(loose, (r, r, r)))
    offsets = np.array([o for o in np.ndindex(3, 3, 3) if o != (1, 1, 1)]) - 1
    for _ in range(3):
        for o in offsets:
            nb = ijk + o
            inside = np.all((nb >= 0) & (nb < r), axis=1)
            nb_flat = np.where(inside, np.ravel_multi_index(tuple(np.clip(nb, 0, r - 1).T), (r, r, r)), 0)
            join = inside & (label[loose] == 0) & (label[nb_flat] > 0) & (d[loose] + d[nb_flat] > h * np.sqrt(o @ o))
            label[loose[join]] = label[nb_flat[join]]
        still = label[loose] == 0
        if still.all() or not still.any():
            break
        loose, ijk = loose[still], ijk[still]
    reps = np.array(ndimage.maximum_position(d3, label.reshape(r, r, r), np.arange(1, n + 1))).reshape(-1, 3)
    rep = np.ravel_multi_index(tuple(reps.T), (r, r, r))
    w_rep = _winding_fast(soup, q[rep], d[rep])
    if np.abs(w_rep - np.round(w_rep)).max() > 1e-6:
        return None
    w = np.concatenate([[np.nan], np.round(w_rep)])[label]
    left = label == 0
    w[left] = _winding_fast(soup, q[left], d[left])
    return w
