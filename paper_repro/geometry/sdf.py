"""Step 4: the signed distance field of a mesh or soup on the grid (paper Eq. 1).

:func:`mesh_to_sdf` samples the field at the cell centres of :mod:`paper_repro.grid`, positive
inside, negative outside, of magnitude the exact distance to the boundary of the solid
``{w > 1/2}``. The mesh is sampled where it stands: call
:func:`~paper_repro.geometry.normalize_mesh` first to fill the unit cube.

How :func:`mesh_to_sdf` computes the field
------------------------------------------
*Distance.* libigl's AABB tree gives the exact distance from each point to the nearest face,
that face and the closest point ``c`` on it.

*Sign.* ``w > 1/2`` inside. When the soup is closed as a chain (every edge is used equally
often in each direction) ``w`` is an integer off the surface and constant on every region of
space that no face crosses. Neighbouring grid points whose distances add up to more than their
spacing see no face between them, so a flood fill carries ``w`` from one exact evaluation per
region to all of them; only the points within half a voxel of the surface (~2 % at 64^3) are
evaluated one by one, by the fast winding number and exactly where that could be wrong.

*Hidden faces.* The distance to all faces is the distance to the boundary at ``p`` iff ``c`` is
on the boundary. On a closed, oriented, manifold soup this is certified almost for free: the
pseudonormal at ``c`` (which libigl returns with the distance) says on which side of the
surface ``p`` is, crossing the surface at ``c`` changes ``w`` by exactly one, so ``c`` is
boundary iff ``w(p)`` is 0 or 1 and the pseudonormal agrees; where it does not (a zero-area
face next to ``c`` spoils libigl's pseudonormal there) and ``w(p)`` is 0 or 1, the faces at
``c`` are clipped first, and ``p`` is certified if ``c`` is on a kept piece
(:func:`~paper_repro.geometry.certificate._on_clipped_boundary`). Only uncertified points (inside
overlaps, at faces that coincide with a coplanar face, or all points of an open or
non-manifold soup) are measured again, against the faces that their upper bounds reach (or
all faces where no bound is known) clipped to the boundary (:func:`clip_to_boundary`). A
watertight mesh without hidden faces pays only the certificate (topology and coplanar checks:
~5 % on spot.obj); an open one pays a clipping of all its faces.

*Band.* With ``band = b`` only the cells that may lie within ``b`` of a face are queried one by
one: blocks of ``8^3`` cells get one exact query at their centre ``c``, and a block whose lower
bound ``d(c) - rho`` (``rho``: the distance from ``c`` to its farthest cell centre) exceeds
``b`` is settled; the others split into eight, down to single cells (:func:`_band_blocks`).
A settled cell keeps its lower bound, which the flood fill may use as a distance (a smaller
empty ball still holds no face), but never as an upper bound of a neighbour's distance. Signs
and, within the band, values are those of the exact field; beyond it ``+-b``. Hidden faces
only matter within the band too: an uncertified cell at ``d >= b`` is clamped without
clipping, and the others clip only the faces within ``b`` of them.
"""

from __future__ import annotations

import warnings
from typing import Any

import igl
import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from ..grid import EXTENT, grid_points, voxel_size
from .budget import Budget
from .certificate import _on_clipped_boundary, _uncertified
from .clip import _clip_faces, _closed_by_cones
from .mesh_io import MeshError, validate_mesh
from .soup import _Soup
from .triangles import _distance_to, _near_points, _overlapping
from .winding import _FAST_MIN_DISTANCE, FAST_WINDING_TOLERANCE, _grid_winding, _winding, _winding_exact

__all__ = ["SDF_ALGORITHM_VERSION", "SDF_MODES", "mesh_to_sdf"]

#: The named modes of the field's magnitude -> ``clip_hidden`` of :func:`mesh_to_sdf`.
#: ``"boundary"``: Eq. 1, the distance to the boundary of the solid ``{w > 1/2}`` (hidden faces
#: clipped; exact). ``"faces"``: the plain distance to every face with the winding-number sign
#: (no clipping: bounded time, what igl measures; too small inside overlaps).
SDF_MODES = {"boundary": True, "faces": False}

#: Version of the values :func:`mesh_to_sdf` computes: raise it when a change moves any value
#: (a refactor that keeps them keeps it), so datasets can be keyed on it, not on source text.
#: 2: hidden faces near few uncertified points are no longer clipped in boxes around clusters
#: of points, which could keep a hidden sliver (values too near the surface, e.g. 4 cells of
#: procedural table 2 at 32^3 by up to 0.016), but as faces whole, as for many points.
#: 3: open soups are classified through their closure by cones over the boundary edges
#: (``w_S = w_T - w_C``, :func:`~paper_repro.geometry.clip._closed_by_cones`) instead of a
#: fast winding number per piece sample: closed soups (every procedural shape) are computed
#: by the same code, bit for bit; on open meshes values moved only at cells next to a w = 1/2
#: transition, within the clipping tolerance (one cell of 32^3 by 3.5e-6 on pybullet's panda hand).
#: 4: the clipping skips coplanar face pairs that a line of their plane separates (they cut
#: nothing; the flat sides of CAD parts made 567k such segments on pybullet's laikago
#: chassis, 5.1k remain), so the crossed faces are split in another order and an open soup's
#: refinement along its w = 1/2 transitions starts from other pieces: on laikago chassis at
#: 64^3 150 of 262144 cells moved, by at most 7e-7; closed soups only by rounding. Where
#: libigl's pseudonormal does not certify a point of a closed manifold mesh, the faces at its
#: closest point are clipped first (:func:`~paper_repro.geometry.certificate._on_clipped_boundary`,
#: the same values), a point whose nearest face is kept whole keeps its distance, and the
#: open refinement evaluates exactly only the samples its decisions need (the same values).
SDF_ALGORITHM_VERSION = 4

#: The faces at the closest points of uncertified points are clipped first only where these
#: are at most this fraction of the points: a few points whose pseudonormal is spoilt (diff
#: ring: 36 of 32^3). Many are points nearest to hidden faces (overlapping parts: procedural
#: cars, 270-720 of 32^3), which this would not certify.
_LOCAL_CLIP_POINTS = 0.005

#: Edge, in cells, of the coarsest blocks of a banded field (:func:`_band_blocks`).
_BAND_BLOCK = 8


def _upper_bounds(q: np.ndarray, d: np.ndarray, todo: np.ndarray, resolution: int | None,
                  known: np.ndarray | None = None) -> np.ndarray:
    """(T,) upper bounds of the boundary distance at the ``todo`` points.

    ``d_b(p) <= |p - c| + d(c)`` for any certified ``c``. On the grid ``c`` is a certified
    neighbour, or the nearest certified point (distance transform) where there is none; for
    given points a k-d tree finds it, unless most points are uncertified (then inf: no bound).
    ``known`` (Q,) bool marks the certified points (default: all but ``todo``; a banded field
    leaves out the cells whose ``d`` is only a lower bound).
    """
    done = ~todo if known is None else known
    if not done.any() or (resolution is None and todo.mean() > 0.2):
        return np.full(int(todo.sum()), np.inf)
    if resolution is None:
        dist, idx = cKDTree(q[done]).query(q[todo])
        return dist + d[done][idx]
    r = int(resolution)
    h = voxel_size(r)
    todo3, done3, d3 = todo.reshape(r, r, r), done.reshape(r, r, r), d.reshape(r, r, r)
    bound = np.full((r, r, r), np.inf)
    for axis in range(3):
        for step in (1, -1):
            nb_done = np.roll(done3, -step, axis=axis)
            edge = [slice(None)] * 3
            edge[axis] = slice(-1, None) if step == 1 else slice(0, 1)
            nb_done[tuple(edge)] = False
            bound = np.where(todo3 & nb_done, np.minimum(bound, np.roll(d3, -step, axis=axis) + h), bound)
    missing = todo3 & ~np.isfinite(bound)
    if missing.any():
        dist, idx = ndimage.distance_transform_edt(~done3, sampling=h, return_indices=True)
        bound = np.where(missing, dist + d3[tuple(idx)], bound)
    return bound.ravel()[todo]


def _clip_distances(q, d, todo, soup: _Soup, tol: float, resolution: int | None, known=None,
                    cap: float | None = None, budget: Budget | None = None,
                    nearest: np.ndarray | None = None) -> np.ndarray:
    """``d`` with ``d[todo]`` replaced by the distance to the soup clipped to its boundary.

    A ``todo`` point's nearest boundary point lies within its bound (:func:`_upper_bounds`,
    from the ``known`` points). With ``cap`` (a band) the bound is at most ``cap``: beyond it
    the value is clamped anyway, so ``d[todo]`` becomes ``min(boundary distance, cap)``. Only
    the faces that some point's bound reaches are clipped (:func:`_near_points`), or all faces
    when the bounds are unknown. ``nearest`` (Q,) the nearest face of each point (-1: not
    known): a point whose nearest face the clipping keeps whole keeps ``d`` (its distance to
    the pieces), without a query.
    """
    pts = q[todo]
    bound = _upper_bounds(q, d, todo, resolution, known)
    if cap is not None:
        bound = np.minimum(bound, cap)
    d = d.copy()
    mask = _near_points(soup.tri, pts, bound) if np.isfinite(bound).all() else None
    pieces, whole = _clip_faces(soup, tol, mask, budget)
    if len(pieces) == 0 and mask is None:
        raise MeshError("the soup bounds no solid: its winding number never exceeds 1/2 (inside out?)")
    if mask is None and pieces.shape == soup.tri.shape and np.array_equal(pieces, soup.tri):
        return d  # every face kept whole (an open mesh without hidden parts): nothing moves
    if budget is not None:
        budget.stage("distance to pieces")
    # At a face kept whole the distance to the pieces is d (d <= bound), so only the others ask.
    nf = np.full(len(pts), -1, dtype=np.int64) if nearest is None else nearest[todo]
    ask = ~((nf >= 0) & whole[np.maximum(nf, 0)])
    sub = d[todo]
    sub[ask] = np.minimum(_distance_to(pts[ask], pieces), bound[ask])
    d[todo] = sub
    return d


def _open_grid_winding(d: np.ndarray, resolution: int, q: np.ndarray, soup: _Soup) -> np.ndarray | None:
    """Winding number of an open soup ``S`` at every grid point: ``w_S = w_T - w_C`` with ``T =
    S + C`` closed by cones (:func:`~paper_repro.geometry.clip._closed_by_cones`). ``w_T`` by
    the flood fill of a closed soup (balls empty of ``S`` and of ``C``), ``w_C`` over the few
    cone faces; exactly where the sum could flip the decision (within
    :data:`~paper_repro.geometry.winding.FAST_WINDING_TOLERANCE` of 1/2) or near a cone face.
    ``d`` (R^3,): distances (or lower bounds) to ``S``. None if the flood fill finds no region."""
    closed, cones = _closed_by_cones(soup)
    d_c = np.sqrt(cones.squared_distance(q)[0])
    w_t = _grid_winding(np.minimum(d, d_c), resolution, q, closed)
    if w_t is None:
        return None
    exact_cones = len(cones.f) <= 64  # a direct sum is then cheaper than the tree, and exact
    w = w_t - (_winding_exact(cones, q) if exact_cones else cones.fast_winding_tree().winding_number(q))
    doubt = np.abs(w - 0.5) < FAST_WINDING_TOLERANCE
    if not exact_cones:
        doubt |= d_c < 2 * _FAST_MIN_DISTANCE * soup.size
    if doubt.any():
        w[doubt] = _winding_exact(soup, q[doubt])
    return w


def _band_blocks(soup: _Soup, resolution: int, band: float) -> tuple[np.ndarray, np.ndarray]:
    """Which grid points may lie within ``band`` of the soup, coarse to fine.

    Blocks of ``8^3`` cells (cut off at the grid's border) get one exact distance query at
    their centre ``c``; every cell centre ``p`` of a block of radius ``rho`` (the farthest cell
    centre from ``c``) has ``d(p) >= d(c) - rho``, so a block with ``d(c) - rho > band`` is
    settled: no fine query. The other blocks split into eight, down to single cells.

    Returns
    -------
    near : (R^3,) bool, the cells still undecided (to be queried one by one);
    lower : (R^3,) float64, a lower bound ``> band`` of the distance to all faces at the other
        cells (``-inf`` at ``near`` cells).
    """
    r = int(resolution)
    h = voxel_size(r)
    lower = np.full((r, r, r), -np.inf)
    s = _BAND_BLOCK
    while s > 1 and s >= r:
        s //= 2
    live = np.ones((-(-r // s),) * 3, dtype=bool)
    while s > 1:
        idx = np.argwhere(live)  # (L, 3) block indices at this level
        lo = idx * s
        hi = np.minimum(lo + s, r) - 1  # first and last cell of each block, per axis
        centre = EXTENT[0] + ((lo + hi) / 2 + 0.5) * h
        rho = h * np.linalg.norm((hi - lo) / 2, axis=1)
        gap = np.sqrt(soup.squared_distance(centre)[0]) - rho
        far = gap > band
        block = np.full(live.shape, -np.inf)
        block[tuple(idx[far].T)] = gap[far]
        lower = np.maximum(lower, block.repeat(s, 0).repeat(s, 1).repeat(s, 2)[:r, :r, :r])
        live[tuple(idx[far].T)] = False
        s //= 2
        live = live.repeat(2, 0).repeat(2, 1).repeat(2, 2)[tuple(slice(-(-r // s)) for _ in range(3))]
    near = ~np.isfinite(lower)
    return near.ravel(), lower.ravel()


def _check_overlap(soup: _Soup, lo: np.ndarray, hi: np.ndarray, strict: bool) -> None:
    """Warn (or raise, ``strict``) when no face's box meets the sampled box ``[lo, hi]``: every
    value would then lie on one side of the surface (a mesh in millimetres, not normalized)."""
    if _overlapping(soup.lo, soup.hi, lo, hi).any():
        return
    used = soup.v[np.unique(soup.f)]
    fmt = lambda x: "(" + ", ".join(f"{c:.4g}" for c in x) + ")"  # noqa: E731
    message = (f"the mesh, extent {fmt(used.min(axis=0))} .. {fmt(used.max(axis=0))}, does not meet the "
               f"grid, extent {fmt(lo)} .. {fmt(hi)}: every value would be on one side of the surface "
               "(normalize the mesh into the unit cube first: normalize_mesh)")
    if strict:
        raise MeshError(message)
    warnings.warn(message, UserWarning, stacklevel=3)


def mesh_to_sdf(
    vertices: Any,
    faces: Any,
    resolution: int = 64,
    *,
    clip_hidden: bool = True,
    sign: str = "auto",
    points: Any = None,
    clip_tolerance: float | None = None,
    band: float | None = None,
    strict: bool = False,
    budget: Budget | None = None,
) -> np.ndarray:
    """Signed distance field of a triangle mesh or soup (paper Eq. 1), positive inside.

    The mesh is sampled where it stands (see :func:`normalize_mesh` to fill the unit cube).

    What the field means on open meshes and soups: the sign is that of ``w - 1/2`` (``w`` the
    generalized winding number), and the magnitude is the distance to the faces, or parts of
    faces, across which ``w`` crosses 1/2: the boundary of the winding-number solid as far as
    faces bound it. Faces that enclose nothing (inside an overlap, a wall inside a solid, the
    part of an open sheet where neither side is inside) are ignored, so ``|sdf|`` can exceed
    the plain distance to the faces (on an open CAD part by up to 0.13 of the cube); where a
    hole leaves the solid without a face (the ``w = 1/2`` surface spanning it) there is no face
    to measure, and the distance is to the faces around it. On a watertight mesh without hidden
    faces it is the exact distance to the surface. ``igl.signed_distance`` with the winding
    number measures the distance to every face instead (libigl issue 1060: not a distance to
    any solid's boundary on soups); ``clip_hidden=False`` (``SDF_MODES["faces"]``) gives that,
    with our sign, in bounded time.

    Parameters
    ----------
    vertices : (V, 3) float; faces : (F, 3) int
        Any triangle soup: open, self-intersecting, of overlapping pieces.
    resolution : int
        ``R``: the field is sampled at the ``R^3`` cell centres of :mod:`paper_repro.grid`.
    clip_hidden : bool
        True (Eq. 1): the magnitude is the distance to the boundary of the solid ``{w > 1/2}``;
        faces inside it do not count (:func:`clip_to_boundary`). False: the distance to every
        face, as ``igl.signed_distance`` measures it (too small inside overlapping pieces).
    sign : ``"auto"``, ``"fast"`` or ``"exact"``
        How the winding number ``w`` is evaluated. ``"exact"``: libigl's exact sum at every
        point (the reference: slowest). ``"fast"``: libigl's fast winding number, evaluated
        exactly where it could be wrong (:func:`winding_number`). ``"auto"``: on the grid of a
        closed soup the flood fill of the module notes, which evaluates only ~2 % of the
        points (exactly at one point per region); otherwise ``"fast"``. All three give the
        same signs on every test mesh (``bench/sdf.py``); ``"auto"`` is the fastest.
    points : (P, 3) float, optional
        Sample these points (in the frame of the vertices) instead of the grid.
    clip_tolerance : float, optional
        See :func:`clip_to_boundary` (matters for open soups only). Default: voxel / 16.
    band : float > 0, optional
        World units. None: exact everywhere. Otherwise the field is exact (the same values as
        with None) wherever ``|sdf| < band`` and clamped to ``+-band`` beyond, with the same
        signs: blocks of cells proven farther than ``band`` from every face get no per-cell
        distance query (:func:`_band_blocks`). Grid only (not with ``points``). The tanh
        generators see ``clip(sdf / truncation, -1, 1)``, exact for any ``band >= truncation``.
    strict : bool
        What to do when no face meets the sampled box (the grid's cube, or the box of
        ``points``): False warns (:class:`UserWarning` naming both extents), True raises
        :class:`MeshError`.
    budget : :class:`~paper_repro.geometry.budget.Budget`, optional
        A time limit (:class:`~paper_repro.geometry.budget.SdfTooSlow`, naming the stage, when
        past it) and a record of the seconds per stage and the pieces clipped.

    Returns
    -------
    (R, R, R) float32 indexed ``[x, y, z]``, or (P,) float32 with ``points``.

    Raises
    ------
    MeshError
        an invalid mesh (:func:`validate_mesh`), a soup that bounds no solid (``w`` never
        exceeds 1/2, e.g. an inside-out mesh), or with ``strict`` a mesh off the grid.
    """
    if sign not in ("auto", "fast", "exact"):
        raise ValueError(f"sign must be 'auto', 'fast' or 'exact', got {sign!r}")
    on_grid = points is None
    if band is not None and not (on_grid and np.isfinite(band) and band > 0):
        raise ValueError(f"band must be a positive number of world units, on the grid only; got {band!r}"
                         + ("" if on_grid else " with points"))
    budget = Budget() if budget is None else budget
    soup = _Soup(*validate_mesh(vertices, faces))
    q = grid_points(resolution) if on_grid else np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if not on_grid and not np.isfinite(q).all():
        raise ValueError(f"points: {int((~np.isfinite(q)).any(axis=1).sum())} query points are NaN or infinite "
                         f"(first: point {int(np.argmax(~np.isfinite(q).all(axis=1)))})")
    if on_grid:
        _check_overlap(soup, np.full(3, EXTENT[0]), np.full(3, EXTENT[1]), strict)
    elif len(q):
        _check_overlap(soup, q.min(axis=0), q.max(axis=0), strict)
    tol = voxel_size(resolution) / 16 if clip_tolerance is None else float(clip_tolerance)
    certify = clip_hidden and soup.manifold
    # near: the points that get a distance query; the others keep a lower bound > band in d.
    near, d = (None, None) if band is None else _band_blocks(soup, resolution, float(band))
    qn = q if near is None else q[near]

    budget.stage("distance")
    if certify:  # the pseudonormal side comes with the distance query at no extra cost
        s, nearest, closest, _ = igl.signed_distance(qn, soup.v, soup.f, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
        dn = np.abs(s)
    else:
        d2, nearest, closest = soup.squared_distance(qn)
        dn = np.sqrt(d2)
    if near is None:
        d = dn
    else:
        d[near] = dn

    budget.stage("winding")
    w = None
    if sign == "auto" and on_grid:
        w = (_grid_winding if soup.closed else _open_grid_winding)(d, resolution, q, soup)
    if w is None:
        w = _winding(soup, q, "exact" if sign == "exact" else "fast", d)

    if clip_hidden:
        budget.stage("certificate")
        wn = w if near is None else w[near]
        todo_n = _uncertified(wn, s < 0, nearest, closest, soup) if certify else np.ones(len(qn), dtype=bool)
        # A closed manifold mesh: first clip only the faces at the closest points ``c`` of the
        # uncertified points where w is 0 or 1 (elsewhere one face's jump cannot cross 1/2).
        ask = np.zeros(0, dtype=np.int64)
        if certify:
            ask = np.flatnonzero(todo_n & np.isin(np.round(wn), (0.0, 1.0)) & (True if band is None else dn < band))
        if 0 < len(ask) <= _LOCAL_CLIP_POINTS * len(qn):
            on = _on_clipped_boundary(soup, closest[ask], nearest[ask], tol, budget)
            if on is not None:
                todo_n[ask[on]] = False
        if near is None:
            todo, known = todo_n, None
        else:  # the lower bounds of the settled cells bound nothing from above
            todo = np.zeros(len(q), dtype=bool)
            todo[near] = todo_n
            known = near & ~todo
            # At d >= band the boundary distance (>= d) is clamped to the band whatever it is.
            todo &= d < band
        if todo.any():
            nearest_q = nearest
            if near is not None:
                nearest_q = np.full(len(q), -1, dtype=np.int64)
                nearest_q[near] = nearest
            d = _clip_distances(q, d, todo, soup, tol, resolution if on_grid else None, known, band, budget,
                                nearest_q)
    if band is not None:
        d = np.minimum(d, band)
    out = np.where(w > 0.5, d, -d).astype(np.float32)
    budget.finish()
    return out.reshape((resolution,) * 3) if on_grid else out
