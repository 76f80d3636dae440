"""Where the distance to all faces is provably the distance to the solid's boundary.

On a closed, oriented, manifold soup the pseudonormal at the closest point ``c`` (which libigl
returns with the distance) says on which side of the surface a point ``p`` is; crossing the
surface at ``c`` changes ``w`` by exactly one, so ``c`` is boundary iff ``w(p)`` is 0 or 1 and
the pseudonormal agrees (:func:`_uncertified`), except where a face coincides with a coplanar
face of another piece (:func:`_coincident_regions`). Where the pseudonormal test fails (a
self-intersection, a coincident face, or a degenerate face next to ``c`` that spoils libigl's
pseudonormal: the slivers of a CAD mesh), :func:`_on_clipped_boundary` clips only the faces
through the points' ``c`` and keeps the points whose ``c`` is on a kept piece.
"""

from __future__ import annotations

import igl
import numpy as np

from .budget import Budget
from .clip import _clip
from .soup import _box_pairs, _Soup
from .triangles import _barycentric, _distance_to, _incentre, _split_by_segments

__all__: list[str] = []  # private helpers of the geometry package


def _coincident_regions(soup: "_Soup") -> tuple[np.ndarray, np.ndarray]:
    """Where a face coincides with a coplanar face of another piece, or of the opposite side.

    There (a leg flush with a seat) the pseudonormal certificate of :func:`mesh_to_sdf` does not
    hold. Faces of one piece sharing a plane and a side (a triangulated flat side) are harmless.
    Planes are bucketed at 1e-9 of the mesh size, twice with shifted buckets so that near-equal
    planes cannot straddle every bucket boundary; within a bucket, faces of different
    (piece, side) with overlapping boxes are split along each other's edges, and the pieces
    inside the other face are the coincident region.

    Returns ``flagged`` (F,) bool, the faces involved, and the region (K, 3, 3) triangles.
    """
    f, size, normal, tri, lo, hi = soup.f, soup.size, soup.normals, soup.tri, soup.lo, soup.hi
    axis = np.argmax(np.abs(normal), axis=1)
    side = np.sign(normal[np.arange(len(f)), axis])
    canon = normal * side[:, None]
    offset = np.einsum("ij,ij->i", canon, tri[:, 0])
    cls = igl.facet_components(f)[1] * 2 + (side > 0)
    scaled = np.column_stack([canon / 1e-9, offset / (1e-9 * size)])
    found = [np.zeros((0, 2), dtype=np.int64)]
    for shift in (0.0, 0.5):
        keys = np.floor(scaled + shift).astype(np.int64)
        # One int64 per plane; a collision only merges two buckets (more candidates, never fewer).
        mixed = keys @ np.array([0x9E3779B97F4A7C15 - (1 << 64), 0xC2B2AE3D27D4EB4F - (1 << 64),
                                 0x165667B19E3779F9, 0x27D4EB2F165667C5], dtype=np.int64)
        group = np.unique(mixed, return_inverse=True)[1].ravel()
        n_cls = int(cls.max()) + 1
        classes = np.unique(group * n_cls + cls) // n_cls  # the group of each (group, class)
        multi = np.flatnonzero(np.bincount(classes, minlength=group.max() + 1)[group] > 1)
        if len(multi) < 2:
            continue
        # Pairs within a plane's bucket with at least one face outside the bucket's largest
        # class: every pair of two classes, without the many of the largest class alone.
        code, count = np.unique(group[multi] * n_cls + cls[multi], return_counts=True)
        code = code[np.lexsort((count, code // n_cls))]  # by group, the largest class last
        last = np.r_[code[1:] // n_cls != code[:-1] // n_cls, True]
        largest = np.full(int(group.max()) + 1, -1, dtype=np.int64)
        largest[code[last] // n_cls] = code[last] % n_cls
        rows = cls[multi] != largest[group[multi]]
        pairs = multi[_box_pairs(lo[multi], hi[multi], 1e-9 * size, rows, bucket=group[multi])]
        found.append(pairs[cls[pairs[:, 0]] != cls[pairs[:, 1]]])
    code = np.unique(np.concatenate(found) @ np.array([len(f), 1]))
    pairs = np.column_stack([code // len(f), code % len(f)])
    flagged = np.zeros(len(f), dtype=bool)
    flagged[pairs.ravel()] = True
    if len(pairs) == 0:
        return flagged, np.zeros((0, 3, 3))
    own = np.concatenate([pairs[:, 0], pairs[:, 1]])
    other = np.concatenate([pairs[:, 1], pairs[:, 0]])
    # Split each face along its partners' edges (one round per partner edge), keep the pieces
    # whose incentre lies inside some partner.
    pieces, owner, partner = tri[own], own, other
    for e in range(3):
        seg = np.stack([tri[partner, e], tri[partner, (e + 1) % 3]], axis=1)
        pieces, parent = _split_by_segments(pieces, seg, normal[owner], 1e-9 * size)
        owner, partner = owner[parent], partner[parent]
    b = _barycentric(_incentre(pieces), tri[partner])
    return flagged, pieces[b.min(axis=1) > 1e-12]


def _uncertified(w, pn_inside, nearest, closest, soup: _Soup) -> np.ndarray:
    """(P,) bool: points whose distance to all faces is not proven to be the boundary distance.

    Certified: ``w(p)`` is 0 or 1 and the pseudonormal at the closest point ``c`` puts ``p`` on
    the matching side (closed, oriented, manifold soup). Going on through ``c`` then changes
    ``w`` by one, to the other side of 1/2, so ``c`` is on the boundary and the distance exact.
    A coplanar face coinciding with the nearest one at ``c`` adds its own jump there, so points
    whose ``c`` lies in such a coincident region stay uncertified.
    """
    v, f = soup.v, soup.f
    wr = np.round(w)
    ok = (np.abs(w - wr) < 0.25) & ((wr == 0) | (wr == 1)) & (pn_inside == (wr == 1))
    flagged, region = _coincident_regions(soup)
    if len(region):
        touching = np.zeros(len(v), dtype=bool)
        touching[f[flagged].ravel()] = True
        near = np.flatnonzero(ok & touching[f[nearest]].any(axis=1))
        rv = np.ascontiguousarray(region.reshape(-1, 3))
        rf = np.arange(len(rv), dtype=np.int64).reshape(-1, 3)
        gap = igl.point_mesh_squared_distance(np.ascontiguousarray(closest[near]), rv, rf)[0]
        ok[near[gap <= (1e-9 * soup.size) ** 2]] = False
    return ~ok


#: :func:`_on_clipped_boundary` clips at most this fraction of the faces.
_LOCAL_CLIP_FRACTION = 0.25


def _on_clipped_boundary(soup: _Soup, closest: np.ndarray, nearest: np.ndarray, tol: float,
                         budget: Budget | None = None) -> np.ndarray | None:
    """(T,) bool: closest points ``closest`` (T, 3), on faces ``nearest`` (T,), of uncertified
    points ``p`` that lie on the clipped boundary: within 2e-9 of the mesh size of a piece
    that :func:`~paper_repro.geometry.clip._clip` keeps when it clips only the faces at them
    (the nearest faces and every face sharing a vertex with one).

    The clip of some faces is exact for those faces (its pairs and side tests see every face
    near them), so a kept piece at ``c`` is the full clipping's answer there; such a ``p``'s
    boundary distance is its distance ``d`` to all faces, within that 2e-9 (never less than
    ``d``; the clipping itself drops pieces of inradius below 1e-9 of the mesh size). Leaving
    out a face through ``c`` (one that crosses or coincides with the nearest face there, not
    sharing a vertex with it) can only leave a point uncertified, for the full clipping.

    None when those faces are more than :data:`_LOCAL_CLIP_FRACTION` of the soup: then the
    clipping of the uncertified points' neighbourhoods costs little more.
    """
    at = np.zeros(len(soup.v), dtype=bool)
    at[soup.f[np.unique(nearest)].ravel()] = True
    mask = at[soup.f].any(axis=1)
    if mask.sum() > _LOCAL_CLIP_FRACTION * len(soup.f):
        return None
    pieces = _clip(soup, tol, mask, budget)
    return _distance_to(closest, pieces) <= 2e-9 * soup.size
