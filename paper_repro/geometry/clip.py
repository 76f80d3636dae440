"""Step 3: the parts of a soup that bound its solid (:func:`clip_to_boundary`), exactly.

Faces inside the solid ``{w > 1/2}`` (the hidden parts of overlapping pieces) are not
boundary: faces that cross are split along their intersection segments, and each piece is
kept iff the winding number on its two sides straddles 1/2. See :func:`clip_to_boundary`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .budget import Budget
from .mesh_io import validate_mesh
from .soup import _Local, _patches, _Soup
from .triangles import (_incentre, _inradius, _overlapping, _plane_section, _split_by_segments,
                        _unit_normals)
from .winding import _FAST_MIN_DISTANCE, FAST_WINDING_TOLERANCE, _winding_exact, _winding_fast

__all__ = ["clip_to_boundary"]

#: (piece, segment) pairs :func:`_propagated_jumps` handles at once (~50 MB per temporary).
_PAIR_CHUNK = 1 << 21


def _intersection_segments(v: np.ndarray, f: np.ndarray, pairs: np.ndarray, eps: float):
    """Curves along which the faces of each pair cross, touch or overlap.

    For each resulting segment: ``owner`` (S,) the face it lies on, ``other`` (S,) the face that
    makes it, ``seg`` (S, 2, 3) its ends, and ``front`` / ``back`` (S,) bool, whether ``other``
    reaches into the owner's front / back half-space there. Crossing or touching pairs give
    their exact common segment to both faces; coplanar pairs (within ``eps``) that overlap give
    each face the other's edges, the outline of their overlap, with ``front = back = False``.
    Coplanar pairs that a line of their plane separates by more than ``2 eps``
    (:func:`_apart_in_plane`; the flat sides of CAD parts, triangulated in slivers, make many)
    give nothing: no edge of one passes through the other, so none would cut.
    """
    empty = np.zeros(0, dtype=np.int64)
    if len(pairs) == 0:
        return empty, empty, np.zeros((0, 2, 3)), empty.astype(bool), empty.astype(bool)
    ia, ib = pairs[:, 0], pairs[:, 1]
    ta, tb = v[f[ia]], v[f[ib]]
    na = _unit_normals(v, f[ia])
    nb = _unit_normals(v, f[ib])
    sb = np.einsum("kij,kj->ki", tb - ta[:, :1], na)  # B's vertices above A's plane
    sa = np.einsum("kij,kj->ki", ta - tb[:, :1], nb)
    sb[np.abs(sb) <= eps] = 0.0
    sa[np.abs(sa) <= eps] = 0.0
    coplanar = np.all(sb == 0, axis=1)
    apart = (np.all(sb > 0, axis=1) | np.all(sb < 0, axis=1) | np.all(sa > 0, axis=1) | np.all(sa < 0, axis=1))
    cross = ~coplanar & ~apart
    flat = np.flatnonzero(coplanar)
    coplanar[flat[_apart_in_plane(ta[flat], tb[flat], na[flat], 2 * eps)]] = False
    owners, others, segs, fronts, backs = [], [], [], [], []
    if cross.any():
        b0, b1, okb = _plane_section(tb[cross], sb[cross])
        a0, a1, oka = _plane_section(ta[cross], sa[cross])
        line = np.cross(na[cross], nb[cross])
        ln = np.linalg.norm(line, axis=1, keepdims=True)
        alt = b1 - b0
        line = np.where(ln > 1e-12, line / np.maximum(ln, 1e-300),
                        alt / np.maximum(np.linalg.norm(alt, axis=1, keepdims=True), 1e-300))
        t = lambda p: np.einsum("kj,kj->k", p - b0, line)  # noqa: E731
        tb0, tb1, ta0, ta1 = t(b0), t(b1), t(a0), t(a1)
        lo = np.maximum(np.minimum(tb0, tb1), np.minimum(ta0, ta1))
        hi = np.minimum(np.maximum(tb0, tb1), np.maximum(ta0, ta1))
        hit = okb & oka & (lo <= hi + eps)
        seg = np.stack([b0 + lo[:, None] * line, b0 + hi[:, None] * line], axis=1)[hit]
        for own, oth, dist in ((ia, ib, sb), (ib, ia, sa)):
            owners.append(own[cross][hit])
            others.append(oth[cross][hit])
            segs.append(seg)
            fronts.append((dist[cross][hit] > 0).any(axis=1))
            backs.append((dist[cross][hit] < 0).any(axis=1))
    if coplanar.any():
        for own, oth in ((ia, ib), (ib, ia)):
            tri = v[f[oth[coplanar]]]
            for i, j in ((0, 1), (1, 2), (2, 0)):
                owners.append(own[coplanar])
                others.append(oth[coplanar])
                segs.append(np.stack([tri[:, i], tri[:, j]], axis=1))
                fronts.append(np.zeros(int(coplanar.sum()), dtype=bool))
                backs.append(np.zeros(int(coplanar.sum()), dtype=bool))
    if not owners:
        return empty, empty, np.zeros((0, 2, 3)), empty.astype(bool), empty.astype(bool)
    return (np.concatenate(owners), np.concatenate(others), np.concatenate(segs),
            np.concatenate(fronts), np.concatenate(backs))


def _apart_in_plane(ta: np.ndarray, tb: np.ndarray, normal: np.ndarray, gap: float) -> np.ndarray:
    """(K,) bool: coplanar triangles ``ta, tb`` (K, 3, 3) of unit ``normal`` (K, 3) that one of
    the six in-plane normals of their edges separates by more than ``gap`` (the separating
    axis test of two triangles in a plane: a superset of the overlapping pairs stays)."""
    apart = np.zeros(len(ta), dtype=bool)
    for t in (ta, tb):
        for i in range(3):
            m = np.cross(normal, t[:, (i + 1) % 3] - t[:, i])
            m /= np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-300)
            pa = np.einsum("kvj,kj->kv", ta, m)
            pb = np.einsum("kvj,kj->kv", tb, m)
            apart |= (pb.min(axis=1) > pa.max(axis=1) + gap) | (pa.min(axis=1) > pb.max(axis=1) + gap)
    return apart


def _side_windings(soup: _Soup, local: _Local, pts: np.ndarray, normal: np.ndarray, inradius: np.ndarray):
    """Winding number just in front of and just behind surface points ``pts`` (K, 3).

    For each side: the fast winding number at ``far`` = ``pts`` + 1e-5 (of the mesh size) along
    the side's normal (1e-4 where a face is closer to it than the fast one's 1e-6), minus the
    faces crossed on the straight way there from ``near``, just off the surface (min(1e-10 of
    the mesh size, inradius / 1000)). Crossings are counted only where some face is nearer to
    ``far`` than the offset. Where the fast value is in doubt or a crossing grazes an edge: the
    exact winding number at ``near``, in one exact call for all such points.

    Returns ``front, back`` (K,) float64 (integers on a closed soup).
    """
    k = len(pts)
    nrm = np.concatenate([normal, -normal])
    base = np.concatenate([pts, pts])
    tiny = np.minimum(1e-3 * np.concatenate([inradius, inradius]), 1e-10 * soup.size)
    near = base + tiny[:, None] * nrm
    eps = np.full(2 * k, 1e-5 * soup.size)
    far = base + eps[:, None] * nrm
    d = np.sqrt(local.squared_distance(far)[0])
    close = d < 2 * _FAST_MIN_DISTANCE * soup.size
    if close.any():
        eps[close] = 1e-4 * soup.size
        far[close] = base[close] + eps[close, None] * nrm[close]
        d[close] = np.sqrt(local.squared_distance(far[close])[0])
    w, doubt = _winding_fast(soup, far, d, resolve=False)
    crossed = np.flatnonzero(d < eps * (1 - 1e-6))  # else no face lies between near and far
    if len(crossed):
        jump, unsure = local.crossings(near[crossed], far[crossed])
        w[crossed] -= jump
        doubt[crossed[unsure]] = True
    if doubt.any():
        w[doubt] = _winding_exact(soup, near[doubt])
    if soup.closed:
        w = np.round(w)
    return w[:k], w[k:]


def _closed_by_cones(soup: _Soup) -> tuple[_Soup, _Soup]:
    """A closed soup ``T = S + C`` whose first F faces are the open soup ``S``'s, and the cones ``C``.

    The boundary of ``S`` as a chain (each undirected edge with the excess of its uses in one
    direction over the other) is a closed curve; ``C`` joins each connected part of it to the
    mean of its vertices by triangles oriented against it, so ``T`` has no boundary and ``w_T``
    is an integer off ``T``. The winding number is additive over faces, so ``w_S = w_T - w_C``
    everywhere: ``T``'s exact piecewise-constant machinery (:func:`_closed_sides`) and a sum
    over the few faces of ``C`` (``|C|`` = the number of boundary edges) give ``w_S``. Made
    once per soup (kept as ``soup.closure``).
    """
    if soup.closure is not None:
        return soup.closure
    _, forward, start, _ = soup.edges
    balance = np.add.reduceat(np.where(forward, 1, -1), start).astype(np.int64)
    open_edges = np.flatnonzero(balance)
    f = soup.f
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])  # as _edge_table orders them
    lo, hi = directed.min(axis=1), directed.max(axis=1)
    order = np.argsort(lo * (int(f.max()) + 1) + hi, kind="stable")
    first = order[start[open_edges]]
    lo_hi = np.column_stack([lo[first], hi[first]])
    times = np.abs(balance[open_edges])
    # balance > 0: more uses low -> high than back; cancel with (high, low, apex).
    a = np.where(balance[open_edges] > 0, lo_hi[:, 1], lo_hi[:, 0]).repeat(times)
    b = np.where(balance[open_edges] > 0, lo_hi[:, 0], lo_hi[:, 1]).repeat(times)
    n = len(soup.v)
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    part = connected_components(graph, directed=False)[1]
    used = np.unique(np.r_[a, b])
    parts, which = np.unique(part[used], return_inverse=True)
    apex = np.zeros((len(parts), 3))
    np.add.at(apex, which, soup.v[used])
    apex /= np.bincount(which, minlength=len(parts))[:, None]
    apex_of = np.full(n, -1, dtype=np.int64)
    apex_of[used] = n + which
    cone_f = np.column_stack([a, b, apex_of[a]])
    v = np.concatenate([soup.v, apex])
    closed = _Soup(v, np.concatenate([soup.f, cone_f]))
    closed.closed = True  # a chain without boundary by construction, whatever rounding merged
    cones = _Soup(v, cone_f)
    cones.winding_proxy = _fan_strips(v[cone_f])
    soup.closure = closed, cones
    return soup.closure


#: :func:`_fan_strips` cuts a cone triangle into strips about this many times as long as its
#: boundary edge, at most :data:`_FAN_STRIPS_MAX` of them, and longer strips where the cones
#: would otherwise make more than :data:`_FAN_STRIPS_TOTAL` triangles (memory: 72 bytes each).
_FAN_STRIP_ASPECT = 4.0
_FAN_STRIPS_MAX = 256
_FAN_STRIPS_TOTAL = 2_000_000


def _fan_strips(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cone triangles ``tri`` (C, 3, 3), apex last, each cut into ``n`` strips across its
    height (a triangle at the apex, then quads of two triangles): ``(V', F')``, a soup with the
    same winding number at every point off the cones (the strips tile each triangle, oriented
    alike), for libigl's fast winding number to approximate.

    A cone joins a whole boundary loop to one apex, so its triangles are slivers as long as the
    loop is wide: on a range scan (4117 boundary edges, median length 0.0025 against 0.18 from
    the apex) every box of the fast tree overlaps every other, and each query descended to
    nearly every leaf (100-150 microseconds a point). Strips ``_FAN_STRIP_ASPECT`` times as long as
    the boundary edge keep the boxes local: the same queries 50x faster (range scan, 20k
    points near the surface: 3.0 s -> 0.06 s), within 4e-3 of the exact sum as before.
    ``n = clip(ceil(L / (aspect * e)), 1, _FAN_STRIPS_MAX)``, ``L`` the longer side from the
    apex, ``e`` the boundary edge; all ``n`` scaled down together where the ``2 n - 1``
    triangles would exceed :data:`_FAN_STRIPS_TOTAL` in all.
    """
    a, b, apex = tri[:, 0], tri[:, 1], tri[:, 2]
    length = np.maximum(np.linalg.norm(a - apex, axis=1), np.linalg.norm(b - apex, axis=1))
    edge = np.maximum(np.linalg.norm(b - a, axis=1), 1e-300)
    n = np.clip(np.ceil(length / (_FAN_STRIP_ASPECT * edge)), 1, _FAN_STRIPS_MAX)
    total = float((2 * n - 1).sum())
    if total > _FAN_STRIPS_TOTAL:
        n = np.maximum(np.floor(n * (_FAN_STRIPS_TOTAL / total)), 1)
    n = n.astype(np.int64)
    out = []
    for k in np.unique(n):
        idx = np.flatnonzero(n == k)
        t = np.linspace(0.0, 1.0, k + 1)[None, :, None]  # 0 at the apex, 1 at the boundary edge
        pa = apex[idx, None] + t * (a[idx] - apex[idx])[:, None]  # (m, k + 1, 3) along apex -> a
        pb = apex[idx, None] + t * (b[idx] - apex[idx])[:, None]  # along apex -> b
        # (a, b, apex) order: the strip between t_j and t_j+1 is (pa_j+1, pb_j+1, pb_j) and
        # (pa_j+1, pb_j, pa_j); at j = 0, pa_0 = pb_0 = apex, one triangle.
        out.append(np.stack([pa[:, 1], pb[:, 1], pb[:, 0]], axis=1))
        for j in range(1, k):
            out.append(np.stack([pa[:, j + 1], pb[:, j + 1], pb[:, j]], axis=1))
            out.append(np.stack([pa[:, j + 1], pb[:, j], pa[:, j]], axis=1))
    strips = np.concatenate(out)
    return np.ascontiguousarray(strips.reshape(-1, 3)), np.arange(3 * len(strips), dtype=np.int64).reshape(-1, 3)


#: Centroid and three points near the corners: where an open soup's pieces are tested.
_OPEN_SAMPLES = np.array([[1 / 3, 1 / 3, 1 / 3], [0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.8]])


def _cone_sides(closed: _Soup, cones: _Soup, pts: np.ndarray, normal: np.ndarray, inradius: np.ndarray,
                lazy: bool = False):
    """``w_C`` just in front of and behind surface points ``pts`` (K, 3) of faces of unit
    ``normal`` (K, 3), at the offset ``min(1e-10 of the mesh size, inradius / 1000)`` of
    :func:`_side_windings`. Off the cones ``w_C`` is smooth, so both sides take the fast winding
    number at the point itself; exactly where it could flip a decision (within
    :data:`FAST_WINDING_TOLERANCE` of a half-integer), and side by side near a cone face.
    Returns ``front, back`` (K,) float64. With ``lazy``: ``front, back, unsure, settle``, the
    fast values, (K,) bool where they are not final, and ``settle(idx)`` that makes the values
    at the indices ``idx`` final (exact where unsure), in place: the caller settles only the
    values its decision needs."""
    tiny = np.minimum(1e-3 * inradius, 1e-10 * closed.size)[:, None] * normal
    if len(cones.f) * len(pts) <= 2_000_000:
        front, back = _winding_exact(cones, pts + tiny), _winding_exact(cones, pts - tiny)
        return (front, back, np.zeros(len(pts), dtype=bool), lambda idx: None) if lazy else (front, back)
    w = cones.fast_winding_tree().winding_number(np.ascontiguousarray(pts))
    near = np.sqrt(cones.squared_distance(pts)[0]) < 2 * _FAST_MIN_DISTANCE * closed.size
    doubt = (np.abs(w - np.floor(w) - 0.5) < FAST_WINDING_TOLERANCE) & ~near
    front, back = w.copy(), w.copy()
    unsure = doubt | near

    def settle(idx: np.ndarray) -> None:
        d = idx[doubt[idx]]
        if len(d):
            front[d] = back[d] = _winding_exact(cones, pts[d])
        n = idx[near[idx]]
        if len(n):
            front[n] = _winding_exact(cones, pts[n] + tiny[n])
            back[n] = _winding_exact(cones, pts[n] - tiny[n])
        unsure[idx] = False

    if lazy:
        return front, back, unsure, settle
    settle(np.flatnonzero(unsure))
    return front, back


def _refine_open(closed: _Soup, cones: _Soup, tri, t_front, t_back, normal, tol: float, budget: Budget,
                 whole: bool = False):
    """Open soup: which parts of the pieces (K, 3, 3) are boundary, the pieces split 4-way where
    their samples disagree, down to circumradius ``tol``.

    ``t_front, t_back`` (K,): the closed soup's winding numbers on the pieces' sides (constant
    on each piece); ``w_S = w_T - w_C`` at each sample, so only the cones' winding number is
    evaluated. Returns the leaves (M, 3, 3) and whether each is boundary at its centroid (M,);
    with ``whole=True`` also (K,) bool: the input pieces that are leaves themselves, boundary.
    """
    leaves, flags = [], []
    samples = _OPEN_SAMPLES
    kept_whole = None
    while len(tri):
        budget.check()
        cen = tri.mean(axis=1)
        big = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1) > tol
        # Only what the decisions need: a leaf (not big) its centroid (sample 0) alone, a big
        # piece all samples; exactly only a leaf's centroid, and a big piece's samples only when
        # its sure samples do not already disagree (else it splits whatever they are).
        ns = len(samples)
        asked = (big[:, None] | (np.arange(ns) == 0)).ravel()  # (K * ns,) samples evaluated
        idx = np.flatnonzero(asked)
        k_of = idx // ns
        pts = np.einsum("kj,kjd->kd", samples[idx % ns], tri[k_of])
        c_front, c_back, unsure, settle = _cone_sides(closed, cones, pts, normal[k_of], _inradius(tri)[k_of], lazy=True)

        def sides() -> np.ndarray:  # (K, ns) boundary at each sample; False where not evaluated
            out = np.zeros(len(tri) * ns, dtype=bool)
            out[idx] = ((t_front[k_of] - c_front) > 0.5) != ((t_back[k_of] - c_back) > 0.5)
            return out.reshape(len(tri), ns)

        if unsure.any():
            u = np.zeros(len(tri) * ns, dtype=bool)
            u[idx] = unsure
            u = u.reshape(len(tri), ns)
            b, ok = sides(), asked.reshape(len(tri), ns) & ~u
            split_anyway = (b & ok).any(axis=1) & (~b & ok).any(axis=1)
            need = np.where(big[:, None], ~split_anyway[:, None], np.arange(ns) == 0) & u
            where = np.full(len(tri) * ns, -1, dtype=np.int64)
            where[idx] = np.arange(len(idx))
            settle(where[np.flatnonzero(need.ravel())])
        b = sides()
        split = b.any(axis=1) & ~b.all(axis=1) & big
        if kept_whole is None:
            kept_whole = ~split & b[:, 0]
        leaves.append(tri[~split])
        flags.append(b[~split, 0])
        x, y, z = tri[split, 0], tri[split, 1], tri[split, 2]
        xy, yz, zx = (x + y) / 2, (y + z) / 2, (z + x) / 2
        kids = [(x, xy, zx), (xy, y, yz), (zx, yz, z), (xy, yz, zx)]  # same orientation as parent
        tri = np.stack([np.stack(t, axis=1) for t in kids], axis=1).reshape(-1, 3, 3)
        normal, t_front, t_back = (np.repeat(x[split], 4, axis=0) for x in (normal, t_front, t_back))
        budget.count("pieces", budget.counts.get("pieces", 0) + len(tri))
    if whole:
        first = np.zeros(0, dtype=bool) if kept_whole is None else kept_whole
        return np.concatenate(leaves), np.concatenate(flags), first
    return np.concatenate(leaves), np.concatenate(flags)


def _propagated_jumps(soup, pieces, owner, ref_of, seg_owner, seg_other, seg, front, back, normals):
    """How the side windings of every piece of the crossed faces differ from its face's reference.

    On a closed soup the value just in front of a face changes, along the face, only where that
    front path passes through another face ``g``: by +1 going against ``g``'s normal, -1 along
    it. The straight path from the face's reference piece to another piece (incentre to
    incentre) stays in the convex face and crosses each segment at most once, so the piece's
    sides are the reference's plus the signed jumps of the segments it crosses: on the front
    path those whose ``g`` reaches the front, on the back path those reaching the back. A path
    that grazes a segment's end is not trusted: its piece is flagged for direct evaluation.

    ``ref_of`` (F,) is the index into ``pieces`` of each crossed face's reference piece.
    Returns ``jump_front, jump_back`` (K,) float64 and ``graze`` (K,) bool.
    """
    n_piece = len(pieces)
    p = _incentre(pieces)
    # Per segment (of face g = seg_other crossing its owner): the line's frame in the owner's
    # plane (start a, unit direction u, normal m across it) and the owner's reference point r
    # in that frame. Per pair only the piece's coordinates across and along the line remain.
    a = seg[:, 0]
    u = seg[:, 1] - a
    length = np.linalg.norm(u, axis=1)
    u = u / np.maximum(length, 1e-300)[:, None]
    m = np.cross(normals[seg_owner], u)
    ref = p[np.maximum(ref_of[seg_owner], 0)]
    am, au = np.einsum("kj,kj->k", a, m), np.einsum("kj,kj->k", a, u)
    sr = np.einsum("kj,kj->k", ref, m) - am
    ur = np.einsum("kj,kj->k", ref, u) - au
    turn = -np.sign(np.einsum("kj,kj->k", m, normals[seg_other]))
    order = np.argsort(seg_owner, kind="stable")  # all (piece, segment of its face) pairs
    so = seg_owner[order]
    first = np.searchsorted(so, owner, side="left")
    count = np.searchsorted(so, owner, side="right") - first
    ends = np.cumsum(count)
    tiny, margin = 1e-12 * soup.size, 1e-9 * soup.size
    jump_front, jump_back, grazed = np.zeros(n_piece), np.zeros(n_piece), np.zeros(n_piece)
    lo = 0
    while lo < n_piece:  # pieces in chunks of about _PAIR_CHUNK pairs: bounded memory
        hi = max(lo + 1, int(np.searchsorted(ends, (ends[lo - 1] if lo else 0) + _PAIR_CHUNK, side="right")))
        n = count[lo:hi]
        k = np.repeat(np.arange(hi - lo), n)  # piece, from lo
        sid = order[np.repeat(first[lo:hi], n) + (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n))]
        pk = p[lo:hi][k]
        sp = np.einsum("kj,kj->k", pk, m[sid]) - am[sid]
        up = np.einsum("kj,kj->k", pk, u[sid]) - au[sid]
        srk, lk = sr[sid], length[sid]
        crosses_line = (srk * sp < 0) & (lk > tiny)
        tau = ur[sid] + (srk / np.where(crosses_line, srk - sp, 1.0)) * (up - ur[sid])  # where r-p meets the line
        hit = crosses_line & (tau > margin) & (tau < lk - margin)
        graze = crosses_line & ~hit & (tau > -margin) & (tau < lk + margin)
        graze |= (lk > tiny) & ((np.abs(srk) <= tiny) | (np.abs(sp) <= tiny))
        step = turn[sid] * np.where(sp > 0, 1.0, -1.0)
        jump_front[lo:hi] = np.bincount(k, weights=step * (hit & front[sid]), minlength=hi - lo)
        jump_back[lo:hi] = np.bincount(k, weights=step * (hit & back[sid]), minlength=hi - lo)
        grazed[lo:hi] = np.bincount(k, weights=graze, minlength=hi - lo)
        lo = hi
    return jump_front, jump_back, grazed > 0


def _split_faces(soup: _Soup, mask: np.ndarray | None, budget: Budget, cones_from: int | None = None):
    """Step 1 and 2 of :func:`clip_to_boundary` for the faces ``mask`` (F,) bool (all if None).

    Returns ``pieces`` (K, 3, 3), their faces ``owner`` (K,), ``uncut`` (F,) bool (chosen faces
    nothing crosses, among the pieces whole), the :class:`_Local` of the faces near them and
    the segments ``(seg_owner, seg_other, seg, front, back)`` of the chosen faces. Faces that
    share a vertex are taken not to cross, except a cone face (index ``>= cones_from``, see
    :func:`_closed_by_cones`) and a face sharing one vertex with it: the cone leaves its
    boundary vertex in any direction, through the faces around it.
    """
    v, f = soup.v, soup.f
    eps = 1e-9 * soup.size
    tri_all, normals, lo, hi = soup.tri, soup.normals, soup.lo, soup.hi
    reach = 2e-4 * soup.size  # the side tests look this far off the surface
    budget.stage("pairs")
    if mask is None:
        chosen = np.ones(len(f), dtype=bool)
        local = soup.everything()
        pairs = local.grid.pairs()
    else:  # the faces that reach the clipped faces' box can cross them
        chosen = mask
        chosen_idx = np.flatnonzero(mask)
        near = np.flatnonzero(_overlapping(lo, hi, lo[mask].min(axis=0) - reach, hi[mask].max(axis=0) + reach))
        if len(near) > 20_000 and 4 * len(chosen_idx) < len(near):  # few faces of many, maybe far apart
            near = np.unique(soup.everything().grid.query(lo[chosen_idx] - reach, hi[chosen_idx] + reach)[1])
        local = _Local(soup, near)
        pairs = near[local.grid.pairs(mask[near])]
    if len(pairs):
        shared = (f[pairs[:, 0]][:, :, None] == f[pairs[:, 1]][:, None, :]).any(axis=2).sum(axis=1)
        cone_pair = np.zeros(len(pairs), dtype=bool) if cones_from is None else pairs.max(axis=1) >= cones_from
        pairs = pairs[(shared == 0) | (cone_pair & (shared == 1))]
    seg_owner, seg_other, seg, front, back = _intersection_segments(v, f, pairs, eps)
    keep = chosen[seg_owner]
    order = np.argsort(seg_owner[keep], kind="stable")
    seg_owner, seg_other, seg = seg_owner[keep][order], seg_other[keep][order], seg[keep][order]
    front, back = front[keep][order], back[keep][order]
    # Faces crossed by others: split exactly along every crossing segment, one round per rank.
    first = np.flatnonzero(np.r_[True, seg_owner[1:] != seg_owner[:-1]]) if len(seg_owner) else np.zeros(0, int)
    rank = np.arange(len(seg_owner)) - np.repeat(first, np.diff(np.r_[first, len(seg_owner)]))
    cut_faces = seg_owner[first]
    pieces, owner = tri_all[cut_faces], cut_faces.copy()
    n_seg = np.diff(np.r_[first, len(seg_owner)])  # segments of each face in cut_faces (sorted)
    finished = [], []  # pieces whose face has no segment left, and their faces
    seg_lo, seg_hi = seg.min(axis=1) - 2 * eps, seg.max(axis=1) + 2 * eps
    pos = np.searchsorted(cut_faces, owner)  # each piece's face, as an index into cut_faces
    box = np.concatenate([pieces.min(axis=1), pieces.max(axis=1)], axis=1)  # (K, 6) piece boxes
    budget.stage("split")
    for j in range(int(rank.max()) + 1 if len(rank) else 0):
        budget.check()
        live = n_seg[pos] > j
        finished[0].append(pieces[~live])
        finished[1].append(owner[~live])
        pieces, owner, pos, box = pieces[live], owner[live], pos[live], box[live]
        s_idx = first[pos] + j
        # Only pieces whose box meets the segment's can be cut by it (the rest stay whole).
        sel = np.all((box[:, :3] <= seg_hi[s_idx]) & (box[:, 3:] >= seg_lo[s_idx]), axis=1)
        kids, parent = _split_by_segments(pieces[sel], seg[s_idx[sel]], normals[owner[sel]], eps)
        pieces = np.concatenate([pieces[~sel], kids])
        owner = np.concatenate([owner[~sel], owner[sel][parent]])
        pos = np.concatenate([pos[~sel], pos[sel][parent]])
        box = np.concatenate([box[~sel], np.concatenate([kids.min(axis=1), kids.max(axis=1)], axis=1)])
    pieces = np.concatenate([*finished[0], pieces])
    owner = np.concatenate([*finished[1], owner])
    solid = _inradius(pieces) > 1e-9 * soup.size  # dropping slivers moves distances by < 2e-9
    pieces, owner = pieces[solid], owner[solid]

    uncut = chosen.copy()
    uncut[cut_faces] = False
    uncut_idx = np.flatnonzero(uncut)  # whole uncrossed faces join the pieces
    pieces = np.concatenate([pieces, tri_all[uncut_idx]])
    owner = np.concatenate([owner, uncut_idx])
    budget.count("pieces", len(pieces))
    return pieces, owner, uncut, local, (seg_owner, seg_other, seg, front, back)


def _clip(soup: _Soup, tol: float, mask: np.ndarray | None = None, budget: Budget | None = None) -> np.ndarray:
    """:func:`clip_to_boundary` of the faces ``mask`` (F,) bool (all if None); (K, 3, 3) pieces."""
    return _clip_faces(soup, tol, mask, budget)[0]


def _clip_faces(soup: _Soup, tol: float, mask: np.ndarray | None = None, budget: Budget | None = None):
    """:func:`_clip`, and (F,) bool: the faces kept whole among the pieces (uncrossed, boundary
    all over; an open soup's: not split by the refinement either). A point whose nearest face
    is one of them has its distance to the pieces equal to its distance to all faces."""
    budget = Budget() if budget is None else budget
    whole = np.zeros(len(soup.f), dtype=bool)
    if soup.closed:
        pieces, owner, uncut, local, segs = _split_faces(soup, mask, budget)
        budget.stage("classify")
        w_front, w_back = _closed_sides(soup, local, pieces, owner, uncut, *segs)
        keep = (w_front > 0.5) != (w_back > 0.5)
        whole[owner[keep & uncut[owner]]] = True
        return pieces[keep], whole
    # An open soup S: w_S = w_T - w_C, T = S + C closed by cones C over its boundary edges.
    closed, cones = _closed_by_cones(soup)
    chosen = np.ones(len(soup.f), dtype=bool) if mask is None else mask
    pieces, owner, uncut, local, segs = _split_faces(closed, np.r_[chosen, np.zeros(len(cones.f), dtype=bool)],
                                                     budget, cones_from=len(soup.f))
    budget.stage("classify")
    t_front, t_back = _closed_sides(closed, local, pieces, owner, uncut, *segs)
    budget.stage("refine")
    leaves, flag, first = _refine_open(closed, cones, pieces, t_front, t_back, closed.normals[owner], tol, budget,
                                       whole=True)
    if len(first):
        whole[owner[first & uncut[owner]]] = True
    return leaves[flag], whole


def _closed_sides(soup, local, pieces, owner, uncut, seg_owner, seg_other, seg, front, back):
    """Winding numbers ``w_front, w_back`` (K,) (integers) just in front of and behind the pieces
    (K, 3, 3) of the faces ``owner`` (K,) of a closed soup; a piece is boundary where they
    straddle 1/2.

    Pieces of a crossed face: one evaluation at the face's fattest piece, the others by
    propagation (:func:`_propagated_jumps`). Faces nothing crosses (``uncut`` (F,) bool) are
    boundary all over or nowhere, like their neighbours across two-face edges: one evaluation
    per such patch, at its fattest piece. All evaluations in one batch.
    """
    normals = soup.normals
    fat = _inradius(pieces)
    plain = uncut[owner]
    crossed = np.flatnonzero(~plain)
    by_face = crossed[np.lexsort((-fat[crossed], owner[crossed]))]
    head = by_face[np.r_[True, owner[by_face][1:] != owner[by_face][:-1]]] if len(by_face) else by_face
    ref_of = np.full(len(soup.f), -1, dtype=np.int64)
    ref_of[owner[head]] = head
    w_front, w_back = np.zeros(len(pieces)), np.zeros(len(pieces))
    direct = np.zeros(0, dtype=np.int64)
    if len(crossed):
        ref_sub = np.full(len(soup.f), -1, dtype=np.int64)  # ref_of, indexing pieces[crossed]
        ref_sub[owner[head]] = np.searchsorted(crossed, head)
        jf, jb, graze = _propagated_jumps(soup, pieces[crossed], owner[crossed], ref_sub,
                                          seg_owner, seg_other, seg, front, back, normals)
        w_front[crossed], w_back[crossed] = jf, jb
        direct = crossed[graze]
        direct = direct[ref_of[owner[direct]] != direct]
    simple = np.flatnonzero(plain)
    if len(simple):
        label = _patches(soup, np.unique(owner[simple]))
        face_label = np.full(len(soup.f), -1, dtype=np.int64)
        face_label[np.unique(owner[simple])] = label
        patch = face_label[owner[simple]]
        by_patch = simple[np.lexsort((-fat[simple], patch))]
        patch_sorted = face_label[owner[by_patch]]
        patch_head = by_patch[np.r_[True, patch_sorted[1:] != patch_sorted[:-1]]]
    else:
        patch, patch_head = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    test = np.concatenate([head, direct, patch_head])
    wf, wb = _side_windings(soup, local, _incentre(pieces[test]), normals[owner[test]], fat[test])
    n1, n2 = len(head), len(head) + len(direct)
    ref_front, ref_back = np.zeros(len(pieces)), np.zeros(len(pieces))
    ref_front[head], ref_back[head] = wf[:n1], wb[:n1]
    if len(crossed):
        w_front[crossed] += ref_front[ref_of[owner[crossed]]]
        w_back[crossed] += ref_back[ref_of[owner[crossed]]]
    w_front[direct], w_back[direct] = wf[n1:n2], wb[n1:n2]
    if len(simple):
        table_f = np.zeros(int(patch.max()) + 1)
        table_b = np.zeros(int(patch.max()) + 1)
        table_f[face_label[owner[patch_head]]] = wf[n2:]
        table_b[face_label[owner[patch_head]]] = wb[n2:]
        w_front[simple], w_back[simple] = table_f[patch], table_b[patch]
    return w_front, w_back


def clip_to_boundary(vertices: Any, faces: Any, tolerance: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """The parts of a triangle soup that bound its solid ``{w > 1/2}``.

    At a point ``x`` inside face ``f`` the winding number jumps by exactly one across ``f``;
    ``x`` is boundary iff the two sides straddle 1/2, i.e. ``w(x + e n) > 1/2`` differs from
    ``w(x - e n) > 1/2`` for a tiny offset ``e`` along the normal ``n`` (evaluated over the
    whole soup, so faces that coincide with ``f`` are crossed too). Along a face the sides
    change only where another face crosses or overlaps it (closed soup), or also continuously
    (open soup). So:

    1. find the pairs of faces that cross or overlap: box hashing, then the exact segment of
       each crossing pair, or the other face's edges for a coplanar pair that no line of their
       plane separates (faces that share a vertex are assumed not to cross);
    2. split each crossed face exactly along its segments, so every piece is on one side of
       every intersection curve;
    3. test each piece at its centroid, and each patch of uncrossed faces (joined across
       manifold edges) once; keep the boundary ones. On an open soup, pieces are also split
       4-way where tests at the centroid and near the corners disagree, down to ``tolerance``.

    On a closed soup the result is the boundary exactly (up to rounding); ``tolerance`` only
    bounds the error along the ``w = 1/2`` transitions of an open soup.

    Parameters
    ----------
    vertices : (V, 3) float; faces : (F, 3) int
    tolerance : float, circumradius (world units) below which open-soup pieces are not split;
        :func:`mesh_to_sdf` uses 1/16 of a voxel.

    Returns
    -------
    vertices : (3 K, 3) float64; faces : (K, 3) int64 -- an unshared soup of the kept pieces,
    each oriented as its original face.
    """
    pieces = _clip(_Soup(*validate_mesh(vertices, faces)), float(tolerance))
    return np.ascontiguousarray(pieces.reshape(-1, 3)), np.arange(3 * len(pieces), dtype=np.int64).reshape(-1, 3)
