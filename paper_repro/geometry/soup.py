"""A triangle soup with its topology and search trees: what the winding number, the clipping
and the SDF all work on.

:class:`_Soup` merges exactly coincident vertices, classifies the soup (closed as a chain,
manifold) and builds libigl's AABB tree and fast-winding-number tree on first use;
:class:`_Local` is a subset of its faces with their own trees; :class:`_BoxGrid` hashes face
boxes to find the pairs that may cross.
"""

from __future__ import annotations

import igl
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .triangles import _unit_normals

__all__: list[str] = []  # private helpers of the geometry package


class _Soup:
    """A validated triangle soup with exactly coincident vertices merged (same geometry) and its
    search trees, each built on first use.

    Attributes: ``v`` (V, 3) float64, ``f`` (F, 3) int64, ``closed`` / ``manifold`` (see
    :func:`_topology`), ``size`` (bounding-box diagonal or largest coordinate, for tolerances).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        sv, _, _, sf = igl.remove_duplicate_vertices(vertices, faces, 0.0)
        self.v = np.ascontiguousarray(sv, dtype=np.float64)
        self.f = np.ascontiguousarray(sf, dtype=np.int64)
        self.edges = _edge_table(self.f)
        self.closed, self.manifold = _topology(self.f, self.edges)
        used = self.v[self.f.ravel()]
        self.size = float(max(np.linalg.norm(np.ptp(used, axis=0)), np.abs(used).max(), 1e-300))
        self.tri = self.v[self.f]  # (F, 3, 3) corners
        self.lo, self.hi = self.tri.min(axis=1), self.tri.max(axis=1)  # (F, 3) face boxes
        self._normals = None
        self._aabb = None
        self._bvh = None
        self._everything = None
        self.closure = None  # an open soup's closure by cones (clip._closed_by_cones), once made
        #: (V', F') with the same winding number off the faces, on which libigl's fast tree is
        #: built instead (the cones' long fans split into strips: clip._fan_strips), or None.
        self.winding_proxy: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def normals(self) -> np.ndarray:
        """(F, 3) unit face normals."""
        if self._normals is None:
            self._normals = _unit_normals(self.v, self.f)
        return self._normals

    def squared_distance(self, q: np.ndarray):
        """(Q,) squared distance, (Q,) nearest face, (Q, 3) closest point: exact, libigl AABB."""
        if self._aabb is None:
            self._aabb = igl.AABB()
            self._aabb.init(self.v, self.f)
        return self._aabb.squared_distance(self.v, self.f, np.ascontiguousarray(q, dtype=np.float64))

    def fast_winding_tree(self) -> "igl.FastWindingNumberBVH":
        """libigl's fast-winding-number tree of the soup (of its :attr:`winding_proxy` if set),
        built on first use."""
        if self._bvh is None:
            self._bvh = igl.FastWindingNumberBVH()
            self._bvh.init(*(self.winding_proxy or (self.v, self.f)))
        return self._bvh

    def everything(self) -> "_Local":
        """All faces as a :class:`_Local` (sharing this soup's AABB tree)."""
        if self._everything is None:
            self._everything = _Local(self, np.arange(len(self.f)), aabb=self)
        return self._everything


class _Local:
    """Some faces of a soup (``faces`` (L,) indices), with their own box grid and AABB tree.

    :func:`_clip` works near the faces it clips; distances and crossings there only involve
    faces within reach, so trees over those faces alone answer exactly (face indices global).
    """

    def __init__(self, soup: _Soup, faces: np.ndarray, aabb: _Soup | None = None):
        self.soup, self.faces = soup, faces
        self.grid = _BoxGrid(soup.lo[faces], soup.hi[faces], 1e-9 * soup.size)
        self._shared = aabb
        self._aabb = None

    def squared_distance(self, q: np.ndarray):
        """Like :meth:`_Soup.squared_distance`, over these faces."""
        if self._shared is not None:
            return self._shared.squared_distance(q)
        if self._aabb is None:
            self._f = np.ascontiguousarray(self.soup.f[self.faces])
            self._aabb = igl.AABB()
            self._aabb.init(self.soup.v, self._f)
        d2, i, c = self._aabb.squared_distance(self.soup.v, self._f, np.ascontiguousarray(q, dtype=np.float64))
        return d2, self.faces[i], c

    def crossings(self, p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Winding-number change from ``p0`` to ``p1`` (K, 3) along straight segments.

        Each face the segment crosses from its front to its back adds 1, from back to front -1
        (exact arithmetic on the candidate faces of a box grid). Returns ``jump`` (K,) and
        ``unsure`` (K,) bool where a crossing grazes an edge or an end point touches a face.
        """
        soup = self.soup
        k, face = self.grid.query(np.minimum(p0, p1), np.maximum(p0, p1))
        tri = soup.v[soup.f[self.faces[face]]]
        a = tri[:, 0]
        n = np.cross(tri[:, 1] - a, tri[:, 2] - a)
        nn = np.linalg.norm(n, axis=1)
        s0 = np.einsum("kj,kj->k", p0[k] - a, n)
        s1 = np.einsum("kj,kj->k", p1[k] - a, n)
        tol = 1e-13 * soup.size * nn
        touch = (np.abs(s0) <= tol) | (np.abs(s1) <= tol)
        cross = (s0 * s1 < 0) & ~touch
        x = np.where(cross[:, None], p0[k] + (s0 / np.where(cross, s0 - s1, 1.0))[:, None] * (p1[k] - p0[k]),
                     np.where((np.abs(s0) <= tol)[:, None], p0[k], p1[k]))
        # signed distances of the crossing point from the three edge lines, inside the face
        edge = np.stack([np.einsum("kj,kj->k", n, np.cross(tri[:, (i + 1) % 3] - tri[:, i], x - tri[:, i]))
                         / np.maximum(nn * np.linalg.norm(tri[:, (i + 1) % 3] - tri[:, i], axis=1), 1e-300)
                         for i in range(3)], axis=1)
        inside = cross & np.all(edge > 1e-12 * soup.size, axis=1)
        graze = cross & ~inside & np.all(edge > -1e-12 * soup.size, axis=1)
        jump = np.bincount(k, weights=np.where(s0 > 0, 1.0, -1.0) * inside, minlength=len(p0))
        unsure = np.bincount(k, weights=graze | touch & np.all(edge > -1e-12 * soup.size, axis=1),
                             minlength=len(p0)) > 0
        return jump, unsure


def _edge_table(f: np.ndarray):
    """Directed edges of all faces grouped by undirected edge.

    Returns ``face`` (3F,) and ``forward`` (3F,) bool (low -> high vertex index), sorted so that
    equal undirected edges are adjacent, with the ``start`` (E,) and ``count`` (E,) of each
    group.
    """
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    lo, hi = directed.min(axis=1), directed.max(axis=1)
    key = lo * (int(f.max()) + 1) + hi
    order = np.argsort(key, kind="stable")
    key = key[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    count = np.diff(np.r_[start, len(key)])
    face = np.tile(np.arange(len(f)), 3)[order]
    forward = (directed[:, 0] < directed[:, 1])[order]
    return face, forward, start, count


def _topology(f: np.ndarray, edges=None) -> tuple[bool, bool]:
    """(closed, manifold) of a soup with merged vertices.

    closed: every undirected edge is used as often in each direction; the soup then has no
    boundary as a 2-chain and its winding number is an integer off the surface.
    manifold: closed, every edge has exactly two faces and every vertex a single fan (its
    link, the edges opposite it, is one cycle): the pseudonormal at any surface point then
    tells the two sides apart.
    """
    _, forward, start, count = _edge_table(f) if edges is None else edges
    balance = np.add.reduceat(np.where(forward, 1, -1), start)
    closed = bool(np.all(balance == 0))
    manifold = closed and bool(np.all(count == 2))
    if manifold:
        # Link of vertex c: nodes (c, u) for its neighbours u, joined through each corner (c, a, b).
        centre = f.ravel()
        a, b = np.roll(f, -1, axis=1).ravel(), np.roll(f, -2, axis=1).ravel()
        n = int(f.max()) + 1
        node, idx = np.unique(np.concatenate([centre * n + a, centre * n + b]), return_inverse=True)
        m = len(centre)
        graph = coo_matrix((np.ones(m), (idx[:m], idx[m:])), shape=(len(node), len(node)))
        label = connected_components(graph, directed=False)[1]
        fans = np.bincount(np.unique(node // n * len(node) + label) // len(node), minlength=n)
        manifold = bool(np.all(fans[np.unique(centre)] == 1))
    return closed, manifold


def _patches(soup: "_Soup", nodes: np.ndarray) -> np.ndarray:
    """(len(nodes),) labels of the faces ``nodes``, joined across edges that have exactly two
    faces of the whole soup, used once in each direction, both among ``nodes``."""
    face, forward, start, count = soup.edges
    two = np.flatnonzero(count == 2)
    two = two[forward[start[two]] != forward[start[two] + 1]]
    a, b = face[start[two]], face[start[two] + 1]
    member = np.zeros(len(soup.f), dtype=bool)
    member[nodes] = True
    use = member[a] & member[b]
    graph = coo_matrix((np.ones(int(use.sum())), (a[use], b[use])), shape=(len(soup.f), len(soup.f)))
    return connected_components(graph, directed=False)[1][nodes]


class _BoxGrid:
    """Axis-aligned boxes (F, 3) ``[lo, hi]`` (grown by ``eps``) hashed into a uniform grid.

    The cell starts at twice the median box size and grows until the boxes occupy at most
    ``16 F`` cells. A pair of overlapping boxes is reported only by the cell that holds the
    low corner of their overlap, so no pair comes twice. With ``bucket`` (F,) int, :meth:`pairs`
    pairs only boxes of the same bucket (e.g. faces of one plane): a cell's members are
    grouped by bucket, so the boxes of other buckets in the cell cost nothing.
    """

    _BITS = 21  # per axis in a cell key; cells are offset by 2**20 so queries may lie outside

    def __init__(self, lo: np.ndarray, hi: np.ndarray, eps: float, bucket: np.ndarray | None = None):
        self.lo, self.hi = lo - eps / 2, hi + eps / 2
        self.origin = self.lo.min(axis=0)
        span = float((self.hi.max(axis=0) - self.origin).max())
        self.cell = max(2.0 * float(np.median((self.hi - self.lo).max(axis=1))), span / 1024, 1e-300)
        while self._cell_counts(self.lo, self.hi).sum() > 16 * len(lo) + 100_000:
            self.cell *= 1.5
        owner, key = self._cells(self.lo, self.hi)
        order = np.argsort(key, kind="stable") if bucket is None else np.lexsort((bucket[owner], key))
        self.owner, self.key = owner[order], key[order]
        self.bucket = None if bucket is None else np.asarray(bucket)[self.owner]  # per entry

    def _index(self, x: np.ndarray) -> np.ndarray:
        return np.floor((x - self.origin) / self.cell).astype(np.int64) + (1 << (self._BITS - 1))

    def _cell_counts(self, lo, hi) -> np.ndarray:
        return (self._index(hi) - self._index(lo) + 1).prod(axis=1)

    def _key(self, i: np.ndarray) -> np.ndarray:
        return (i[..., 0] << (2 * self._BITS)) | (i[..., 1] << self._BITS) | i[..., 2]

    def _cells(self, lo, hi) -> tuple[np.ndarray, np.ndarray]:
        """Every (box, cell key) a set of boxes occupies."""
        i0, i1 = self._index(lo), self._index(hi)
        n3 = i1 - i0 + 1
        count = n3.prod(axis=1)
        owner = np.repeat(np.arange(len(lo)), count)
        local = np.arange(len(owner)) - np.repeat(np.cumsum(count) - count, count)
        ny, nz = n3[owner, 1], n3[owner, 2]
        idx = i0[owner] + np.column_stack([local // (ny * nz), (local // nz) % ny, local % nz])
        return owner, self._key(idx)

    def _keep(self, a_lo, a_hi, b_lo, b_hi, key) -> np.ndarray:
        """Overlapping pairs, each only in the cell of its overlap's low corner."""
        corner = np.maximum(a_lo, b_lo)
        ok = np.all(corner <= np.minimum(a_hi, b_hi), axis=1)
        ok[ok] = self._key(self._index(corner[ok])) == key[ok]
        return ok

    def pairs(self, rows: np.ndarray | None = None) -> np.ndarray:
        """(K, 2) pairs ``i < j`` of overlapping boxes; with ``rows`` (F,) bool, only those with
        at least one row box."""
        key, owner, bucket = self.key, self.owner, self.bucket
        if rows is not None:
            keep = np.isin(key, key[rows[owner]])
            key, owner = key[keep], owner[keep]
            bucket = None if bucket is None else bucket[keep]
        change = key[1:] != key[:-1]
        if bucket is not None:
            change |= bucket[1:] != bucket[:-1]
        start = np.flatnonzero(np.r_[True, change]) if len(key) else np.zeros(0, int)
        size = np.diff(np.r_[start, len(key)])
        g_start = np.repeat(start, size)
        pos = np.arange(len(key))
        # partners: the earlier members of the cell, or every member for a row box
        n_partner = pos - g_start if rows is None else np.where(rows[owner], np.repeat(size, size), 0)
        total = int(n_partner.sum())
        p = np.repeat(pos, n_partner)
        offset = np.arange(total) - np.repeat(np.cumsum(n_partner) - n_partner, n_partner)
        partner = np.repeat(g_start, n_partner) + offset
        a, b = owner[p], owner[partner]
        ok = a != b
        if rows is not None:
            ok &= ~rows[b] | (partner > p)  # a pair of two row boxes once
        a, b, c = a[ok], b[ok], key[p[ok]]
        ok = self._keep(self.lo[a], self.hi[a], self.lo[b], self.hi[b], c)
        return np.column_stack([np.minimum(a[ok], b[ok]), np.maximum(a[ok], b[ok])])

    def query(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pairs (query index, box index) of query boxes (Q, 3) that overlap grid boxes."""
        q_owner, q_key = self._cells(lo, hi)
        first = np.searchsorted(self.key, q_key, side="left")
        count = np.searchsorted(self.key, q_key, side="right") - first
        total = int(count.sum())
        reg = np.repeat(first, count) + (np.arange(total) - np.repeat(np.cumsum(count) - count, count))
        qi, bi, c = np.repeat(q_owner, count), self.owner[reg], np.repeat(q_key, count)
        ok = self._keep(lo[qi], hi[qi], self.lo[bi], self.hi[bi], c)
        return qi[ok], bi[ok]


def _box_pairs(lo: np.ndarray, hi: np.ndarray, eps: float, rows: np.ndarray | None = None,
               bucket: np.ndarray | None = None) -> np.ndarray:
    """(K, 2) int64 pairs ``i < j`` of boxes ``[lo, hi]`` (F, 3) that overlap within ``eps``;
    with ``rows`` (F,) bool only pairs with at least one row box, with ``bucket`` (F,) int only
    pairs within one bucket (see :class:`_BoxGrid`)."""
    if len(lo) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    return _BoxGrid(lo, hi, eps, bucket).pairs(rows)
