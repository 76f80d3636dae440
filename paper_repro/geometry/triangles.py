"""Vectorized geometry of triangles (K, 3, 3) and boxes: normals, splits along lines, incentres,
point-to-soup distances. The primitives that clipping and the SDF share; no mesh topology here.
"""

from __future__ import annotations

import igl
import numpy as np
from scipy.spatial import cKDTree

__all__: list[str] = []  # private helpers of the geometry package


def _face_cross(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(F, 3) cross products ``(b - a) x (c - a)``: twice the area times the unit normal."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return np.cross(b - a, c - a)


def _unit_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(F, 3) unit normals of the faces ``f`` (F, 3) of vertices ``v`` (V, 3)."""
    n = _face_cross(v, f)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def _overlapping(lo: np.ndarray, hi: np.ndarray, box_lo, box_hi) -> np.ndarray:
    """(F,) bool: boxes ``[lo, hi]`` (F, 3) that meet the box ``[box_lo, box_hi]``."""
    return np.all((lo <= box_hi) & (hi >= box_lo), axis=1)


def _near_points(tri: np.ndarray, pts: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """(K,) bool: the triangles (K, 3, 3) that may come within ``bound`` (P,) of some point
    ``pts`` (P, 3): a superset.

    A triangle whose vertices lie within ``rad`` of its centroid ``c`` is kept when
    ``|c - p| <= bound + rad`` for some point ``p`` of a group of points of similar bounds
    (within a factor 2 of each other; those below 1/64 of the largest together), the group's
    largest bound standing for all of its points: one k-d tree query per group.
    """
    cen = tri.mean(axis=1)
    rad = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1)
    floor = max(float(bound.max(initial=0.0)) * 2.0**-6, 1e-300)
    level = np.floor(np.log2(max(float(bound.max(initial=0.0)), floor) / np.maximum(bound, floor)))  # 0 .. 6
    keep = np.zeros(len(cen), dtype=bool)
    for lv in np.unique(level):
        group = level == lv
        reach = float(bound[group].max())
        limit = (reach + float(rad.max(initial=0.0))) * (1 + 1e-6) + 1e-12
        keep |= cKDTree(pts[group]).query(cen, distance_upper_bound=limit)[0] <= reach + rad
    return keep


def _plane_section(tri: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where triangles ``tri`` (K, 3, 3) meet a plane, given signed vertex distances ``s`` (K, 3).

    Returns the two farthest-apart crossing points ``p0, p1`` (K, 3) and a (K,) bool that is
    False where the triangle does not reach the plane.
    """
    cands, valid = [], []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        crosses = s[:, i] * s[:, j] < 0
        t = np.where(crosses, s[:, i] / np.where(crosses, s[:, i] - s[:, j], 1.0), 0.0)
        cands.append(tri[:, i] + t[:, None] * (tri[:, j] - tri[:, i]))
        valid.append(crosses)
    for i in range(3):
        cands.append(tri[:, i])
        valid.append(s[:, i] == 0)
    c = np.stack(cands, axis=1)  # (K, 6, 3)
    ok = np.stack(valid, axis=1)  # (K, 6)
    d2 = np.sum((c[:, :, None] - c[:, None, :]) ** 2, axis=-1)
    d2 = np.where(ok[:, :, None] & ok[:, None, :], d2, -1.0)
    flat = np.argmax(d2.reshape(len(c), -1), axis=1)
    k = np.arange(len(c))
    return c[k, flat // 6], c[k, flat % 6], ok.any(axis=1)


def _split(tri: np.ndarray, s: np.ndarray, eps: float, seg=None):
    """Split triangles (K, 3, 3) where the signed values ``s`` (K, 3) of their vertices change sign.

    The zero line of ``s`` (linear on each triangle) cuts a triangle into three when one vertex
    lies alone on one side, into two when the line runs through a vertex; ``|s| <= eps`` counts
    as on the line. With ``seg = (a, u, length)`` (the line's segment, per row), a triangle is
    cut only where that segment, not just its line, passes through it. Children keep the
    parent's orientation.

    Returns the children (M, 3, 3) and, for each, the index of its parent (M,).
    """
    k = np.arange(len(tri))
    s = np.where(np.abs(s) <= eps, 0.0, s)
    pos, neg = s > 0, s < 0
    n_zero = 3 - pos.sum(axis=1) - neg.sum(axis=1)
    crosses = pos.any(axis=1) & neg.any(axis=1)
    # Case A (no vertex on the line): the vertex alone on its side. Case B: the vertex on it.
    lone = np.where(n_zero == 0, np.argmax(np.where(pos.sum(axis=1, keepdims=True) == 1, pos, neg), axis=1),
                    np.argmax(s == 0, axis=1))
    i0, i1, i2 = lone, (lone + 1) % 3, (lone + 2) % 3
    x0, x1, x2 = tri[k, i0], tri[k, i1], tri[k, i2]
    s0, s1, s2 = s[k, i0], s[k, i1], s[k, i2]

    def cut(xa, xb, sa, sb):
        den = np.where(sa != sb, sa - sb, 1.0)
        return xa + (sa / den)[:, None] * (xb - xa)

    case_a = crosses & (n_zero == 0)
    p1 = np.where(case_a[:, None], cut(x0, x1, s0, s1), x0)  # chord start
    p2 = np.where(case_a[:, None], cut(x0, x2, s0, s2), cut(x1, x2, s1, s2))  # chord end
    if seg is not None:
        a, u, length = seg
        t1 = np.einsum("kj,kj->k", p1 - a, u)
        t2 = np.einsum("kj,kj->k", p2 - a, u)
        crosses &= (np.minimum(np.maximum(t1, t2), length) - np.maximum(np.minimum(t1, t2), 0.0)) > eps
    case_a &= crosses
    case_b = crosses & (n_zero == 1)
    whole = ~(case_a | case_b)
    kids = [tri[whole],
            np.stack([x0, p1, p2], 1)[case_a], np.stack([p1, x1, x2], 1)[case_a], np.stack([p1, x2, p2], 1)[case_a],
            np.stack([x0, x1, p2], 1)[case_b], np.stack([x0, p2, x2], 1)[case_b]]
    parent = [k[whole], k[case_a], k[case_a], k[case_a], k[case_b], k[case_b]]
    return np.concatenate(kids), np.concatenate(parent)


def _split_by_segments(tri: np.ndarray, seg: np.ndarray, normal: np.ndarray, eps: float):
    """:func:`_split` of triangles (K, 3, 3) along their segments (K, 2, 3), in the plane of
    their unit ``normal`` (K, 3), where the segment itself passes through them."""
    a = seg[:, 0]
    u = seg[:, 1] - a
    length = np.linalg.norm(u, axis=1)
    u = u / np.maximum(length, 1e-300)[:, None]
    s = np.einsum("kij,kj->ki", tri - a[:, None], np.cross(normal, u))  # across the line
    s[length <= eps] = 0.0
    return _split(tri, s, eps, (a, u, length))


def _inradius(tri: np.ndarray) -> np.ndarray:
    """(K,) inradius of triangles (K, 3, 3)."""
    a = np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1)
    b = np.linalg.norm(tri[:, 2] - tri[:, 1], axis=1)
    c = np.linalg.norm(tri[:, 0] - tri[:, 2], axis=1)
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return area2 / np.maximum(a + b + c, 1e-300)


def _incentre(tri: np.ndarray) -> np.ndarray:
    """(K, 3) incentres of triangles (K, 3, 3): the interior points farthest from their edges."""
    la = np.linalg.norm(tri[:, 2] - tri[:, 1], axis=1)  # opposite vertex 0
    lb = np.linalg.norm(tri[:, 0] - tri[:, 2], axis=1)
    lc = np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1)
    w = np.column_stack([la, lb, lc])
    return np.einsum("kj,kjd->kd", w, tri) / np.maximum(w.sum(axis=1), 1e-300)[:, None]


def _barycentric(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(K, 3) barycentric coordinates of points ``p`` (K, 3) in triangles ``tri`` (K, 3, 3)."""
    e1, e2, r = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], p - tri[:, 0]
    d11, d12, d22 = (np.einsum("kj,kj->k", x, y) for x, y in ((e1, e1), (e1, e2), (e2, e2)))
    r1, r2 = np.einsum("kj,kj->k", r, e1), np.einsum("kj,kj->k", r, e2)
    den = np.maximum(d11 * d22 - d12 * d12, 1e-300)
    b1 = (d22 * r1 - d12 * r2) / den
    b2 = (d11 * r2 - d12 * r1) / den
    return np.column_stack([1 - b1 - b2, b1, b2])


def _distance_to(pts: np.ndarray, pieces: np.ndarray) -> np.ndarray:
    """(P,) distance from points to a soup of triangles (K, 3, 3) (inf when there are none)."""
    if len(pieces) == 0:
        return np.full(len(pts), np.inf)
    pv = np.ascontiguousarray(pieces.reshape(-1, 3))
    pf = np.arange(len(pv), dtype=np.int64).reshape(-1, 3)
    return np.sqrt(igl.point_mesh_squared_distance(np.ascontiguousarray(pts), pv, pf)[0])
