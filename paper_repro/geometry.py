"""Mesh -> normalized unit cube -> signed distance grid (paper Sec. 3).

Pipeline, in the order of this module:

1. :func:`load_mesh` / :func:`validate_mesh`: a triangle mesh as ``(V, 3) float64`` vertices and
   ``(F, 3) int64`` faces, or a :class:`MeshError` naming the file and the problem.
2. :func:`normalize_mesh`: centre the bounding box at the origin and scale its longest side to
   ``1 - 2 * padding`` (default: 0.9 of the unit cube); the :class:`Normalization` is recorded.
3. :func:`winding_number`: the generalized winding number ``w`` of the soup (Jacobson et al.
   2013); the solid is ``{x : w(x) > 1/2}``.
4. :func:`clip_to_boundary`: the parts of the soup that bound that solid. Faces inside it (the
   hidden parts of overlapping pieces) are not boundary.
5. :func:`mesh_to_sdf`: the paper's Eq. 1 on the grid of :mod:`paper_repro.grid`, positive
   inside, negative outside, of magnitude the exact distance to the solid's boundary.
6. :func:`scale_sdf` / :func:`unscale_sdf`: the truncated ``[-1, 1]`` field of the tanh
   generators. Stored datasets keep raw distances.

All coordinates are in the frame the mesh is given in: :func:`mesh_to_sdf` samples the mesh
where it stands, so call :func:`normalize_mesh` first to fill the unit cube.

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
boundary iff ``w(p)`` is 0 or 1 and the pseudonormal agrees. Only uncertified points (inside
overlaps, at faces that coincide with a coplanar face, or all points of an open or
non-manifold soup) are measured again, against the soup clipped (:func:`clip_to_boundary`) in
small boxes around them, or as a whole when they are many. A watertight mesh without hidden
faces pays only the certificate (topology and coplanar checks: ~5 % on spot.obj); an open one
pays a clipping of all its faces.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import igl
import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .grid import cell_centres, grid_points, voxel_size

__all__ = [
    "MeshError",
    "validate_mesh",
    "load_mesh",
    "Normalization",
    "normalize_mesh",
    "FAST_WINDING_TOLERANCE",
    "winding_number",
    "clip_to_boundary",
    "mesh_to_sdf",
    "gradient_norm",
    "ray_parity_inside",
    "scale_sdf",
    "unscale_sdf",
]


# --------------------------------------------------------------------------------------------
# 1. Loading and validation
# --------------------------------------------------------------------------------------------


class MeshError(ValueError):
    """A mesh that cannot become a signed distance field; the message names file and reason."""


def validate_mesh(vertices: Any, faces: Any, name: str = "<array>") -> tuple[np.ndarray, np.ndarray]:
    """Check a triangle mesh given as arrays and drop its zero-area faces.

    Parameters
    ----------
    vertices : (V, 3) array_like of float
    faces : (F, 3) array_like of int, indices into ``vertices``
    name : str
        Named in error messages (the file a mesh came from).

    Returns
    -------
    vertices : (V, 3) float64, C-contiguous
    faces : (F', 3) int64, the faces of non-zero area (``F' <= F``)

    Raises
    ------
    MeshError
        no faces; faces that are not triangles; vertices that are NaN or infinite; face indices
        out of range; only degenerate (zero-area) faces.
    """
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"{name}: vertices must be a (V, 3) array, got shape {v.shape}")
    if f.size == 0:
        raise MeshError(f"{name}: the mesh has no faces")
    if f.ndim != 2 or f.shape[1] != 3:
        raise MeshError(f"{name}: not a triangle mesh: faces have shape {f.shape}, expected (F, 3)")
    if not np.issubdtype(f.dtype, np.integer):
        raise MeshError(f"{name}: face indices must be integers, got dtype {f.dtype}")
    if not np.issubdtype(v.dtype, np.number):
        raise MeshError(f"{name}: vertices must be numbers, got dtype {v.dtype}")
    v = np.ascontiguousarray(v, dtype=np.float64)
    f = np.ascontiguousarray(f, dtype=np.int64)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        raise MeshError(f"{name}: {int(bad.sum())} vertices are NaN or infinite (first: vertex {int(np.argmax(bad))})")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(
            f"{name}: face indices out of range [0, {len(v)}): min {int(f.min())}, max {int(f.max())}"
        )
    area2 = np.linalg.norm(_face_cross(v, f), axis=1)
    diag = float(np.linalg.norm(np.ptp(v[f.ravel()], axis=0)))
    keep = area2 > (1e-12 * diag) ** 2
    if not keep.any():
        raise MeshError(f"{name}: all {len(f)} faces are degenerate (zero area)")
    return v, f[keep] if not keep.all() else f


def load_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh file (anything trimesh reads: OBJ, STL, PLY, OFF, GLB...).

    Scenes are flattened into one mesh (node transforms applied); vertices are not merged and
    faces are not reordered, but zero-area faces are dropped (:func:`validate_mesh`).

    Returns
    -------
    vertices : (V, 3) float64, in the file's own frame and units
    faces : (F, 3) int64

    Raises
    ------
    MeshError
        the file is missing or unreadable, holds no triangle mesh (points, lines), or fails
        :func:`validate_mesh`; the message starts with the path.
    """
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: no such file")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshError(f"{path}: cannot read mesh: {type(exc).__name__}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshError(f"{path}: not a triangle mesh (read as {type(mesh).__name__})")
    if len(mesh.faces) == 0:  # say why: a file of lines or points is not an empty mesh
        try:
            raw = trimesh.load(path, process=False)
        except Exception:  # noqa: BLE001 - the first load succeeded; keep its diagnosis
            raw = None
        if raw is not None and not isinstance(raw, (trimesh.Trimesh, trimesh.Scene)):
            raise MeshError(f"{path}: not a triangle mesh: it holds a {type(raw).__name__}, no faces")
    return validate_mesh(mesh.vertices, mesh.faces, name=str(path))


def _face_cross(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(F, 3) cross products ``(b - a) x (c - a)``: twice the area times the unit normal."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return np.cross(b - a, c - a)


# --------------------------------------------------------------------------------------------
# 2. Normalization
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Normalization:
    """The similarity ``x -> (x - centre) * scale`` that :func:`normalize_mesh` applied.

    Attributes
    ----------
    centre : (3,) tuple of float, bounding-box centre in the mesh's own frame
    scale : float, the uniform scale factor
    """

    centre: tuple[float, float, float]
    scale: float

    def apply(self, points: Any) -> np.ndarray:
        """Mesh frame ``(..., 3)`` -> normalized (unit cube) frame ``(..., 3)`` float64."""
        return (np.asarray(points, dtype=np.float64) - np.asarray(self.centre)) * self.scale

    def invert(self, points: Any) -> np.ndarray:
        """Normalized frame ``(..., 3)`` -> mesh frame ``(..., 3)`` float64."""
        return np.asarray(points, dtype=np.float64) / self.scale + np.asarray(self.centre)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-friendly form, as recorded in dataset manifests."""
        return {"centre": [float(c) for c in self.centre], "scale": float(self.scale)}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "Normalization":
        """Inverse of :meth:`to_dict`."""
        centre = tuple(float(c) for c in values["centre"])
        if len(centre) != 3:
            raise ValueError(f"Normalization centre must have 3 values, got {values['centre']!r}")
        return cls(centre=centre, scale=float(values["scale"]))  # type: ignore[arg-type]


def normalize_mesh(vertices: Any, padding: float = 0.05) -> tuple[np.ndarray, Normalization]:
    """Centre the bounding box at the origin and scale its longest side to ``1 - 2 * padding``.

    With the default ``padding = 0.05`` the shape fills 0.9 of the unit cube ``[-0.5, 0.5]^3``,
    leaving half a voxel more than two voxels of empty margin at 64^3 on its longest axis, so
    the zero level set never touches the grid's border.

    Parameters
    ----------
    vertices : (V, 3) array_like, any frame
    padding : float in [0, 0.5), margin on each side as a fraction of the cube

    Returns
    -------
    vertices : (V, 3) float64 in the unit-cube frame
    normalization : :class:`Normalization` that maps the input onto the output
    """
    if not 0.0 <= padding < 0.5:
        raise ValueError(f"padding must be in [0, 0.5), got {padding}")
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    extent = float((hi - lo).max())
    if not extent > 0:
        raise MeshError("cannot normalize a mesh whose vertices all coincide")
    norm = Normalization(centre=tuple(float(c) for c in (lo + hi) / 2), scale=(1.0 - 2.0 * padding) / extent)
    return norm.apply(v), norm


# --------------------------------------------------------------------------------------------
# 3. Winding number (and the soup's search trees)
# --------------------------------------------------------------------------------------------

#: A fast winding number is trusted only this far from the decision it feeds: from 1/2 for the
#: inside test of an open soup, from the nearest integer for a closed one (whose exact winding
#: number is an integer off the surface); closer values are evaluated exactly. Away from the
#: surface the fast value is within 4e-3 of the exact one on the test meshes, 12x inside.
FAST_WINDING_TOLERANCE = 0.05

#: libigl's fast winding number works in single precision: closer than ~1e-8 (of the mesh size)
#: to a face it returns the wrong side, off by exactly 1, with no sign of doubt. Points closer
#: than this fraction of the mesh size are always evaluated exactly.
_FAST_MIN_DISTANCE = 1e-6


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

    def winding_exact(self, q: np.ndarray) -> np.ndarray:
        """Exact winding number at ``q`` (Q, 3). libigl's hierarchical sum costs a set-up per
        call (0.6 s at 80k faces), so a few points are summed directly over every face."""
        q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, 3)
        if len(q) > 200 or len(q) * len(self.f) > 20_000_000:
            return igl.winding_number(self.v, self.f, q)
        out = np.zeros(len(q))
        tri = self.tri
        chunk = max(1, 2_000_000 // len(self.f))
        for i in range(0, len(q), chunk):
            a, b, c = (tri[None, :, j] - q[i:i + chunk, None] for j in range(3))
            la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
            det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
            den = (la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc
                   + np.einsum("pfi,pfi->pf", b, c) * la + np.einsum("pfi,pfi->pf", c, a) * lb)
            out[i:i + chunk] = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)  # solid angle / 4 pi
        return out

    def winding_fast(self, q: np.ndarray, dist: np.ndarray, resolve: bool = True):
        """Fast winding number at ``q`` (Q, 3), whose distances to the soup are ``dist`` (Q,);
        rounded to integers on a closed soup. Where it could be wrong it is evaluated exactly,
        or, with ``resolve=False``, left and flagged: then returns ``(w, doubt)``."""
        q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, 3)
        if len(q) == 0:
            return np.zeros(0) if resolve else (np.zeros(0), np.zeros(0, dtype=bool))
        if self._bvh is None:
            self._bvh = igl.FastWindingNumberBVH()
            self._bvh.init(self.v, self.f)
        w = self._bvh.winding_number(q)
        if self.closed:
            rounded = np.round(w)
            doubt = np.abs(w - rounded) > FAST_WINDING_TOLERANCE
            w = rounded
        else:
            doubt = np.abs(w - 0.5) < FAST_WINDING_TOLERANCE
        doubt |= dist < _FAST_MIN_DISTANCE * self.size
        if not resolve:
            return w, doubt
        if doubt.any():
            w[doubt] = self.winding_exact(q[doubt])
        return w

    def everything(self) -> "_Local":
        """All faces as a :class:`_Local` (sharing this soup's AABB tree)."""
        if self._everything is None:
            self._everything = _Local(self, np.arange(len(self.f)), aabb=self)
        return self._everything

    def winding(self, q: np.ndarray, method: str, dist: np.ndarray | None = None) -> np.ndarray:
        if method == "exact":
            return self.winding_exact(q)
        if dist is None:
            dist = np.sqrt(self.squared_distance(q)[0]) if len(q) else np.zeros(0)
        return self.winding_fast(q, dist)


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
    return soup.winding(np.asarray(points, dtype=np.float64).reshape(-1, 3), method)


# --------------------------------------------------------------------------------------------
# Topology and coincidences
# --------------------------------------------------------------------------------------------


def _edge_table(f: np.ndarray):
    """Directed edges of all faces grouped by undirected edge.

    Returns ``face`` (3F,) and ``forward`` (3F,) bool (low -> high vertex index), sorted so that
    equal undirected edges are adjacent, with the ``start`` (E,), ``count`` (E,) and end
    vertices ``ends`` (E, 2) of each group.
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
    ends = np.column_stack([lo[order][start], hi[order][start]])
    return face, forward, start, count, ends


def _topology(f: np.ndarray, edges=None) -> tuple[bool, bool]:
    """(closed, manifold) of a soup with merged vertices.

    closed: every undirected edge is used as often in each direction; the soup then has no
    boundary as a 2-chain and its winding number is an integer off the surface.
    manifold: closed, every edge has exactly two faces and every vertex a single fan (its
    link, the edges opposite it, is one cycle): the pseudonormal at any surface point then
    tells the two sides apart.
    """
    _, forward, start, count, _ = _edge_table(f) if edges is None else edges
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


def _unit_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    n = _face_cross(v, f)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def _patches(soup: "_Soup", nodes: np.ndarray, box=None) -> np.ndarray:
    """(len(nodes),) labels of the faces ``nodes``, joined across edges that have exactly two
    faces of the whole soup, used once in each direction, both among ``nodes``; with
    ``box = (lo, hi)``, only across edges that pass through that box."""
    face, forward, start, count, ends = soup.edges
    two = np.flatnonzero(count == 2)
    two = two[forward[start[two]] != forward[start[two] + 1]]
    a, b = face[start[two]], face[start[two] + 1]
    member = np.zeros(len(soup.f), dtype=bool)
    member[nodes] = True
    use = member[a] & member[b]
    if box is not None:
        at = np.flatnonzero(use)
        use[at] = _segment_meets_box(soup.v[ends[two[at], 0]], soup.v[ends[two[at], 1]], box[0], box[1])
    graph = coo_matrix((np.ones(int(use.sum())), (a[use], b[use])), shape=(len(soup.f), len(soup.f)))
    return connected_components(graph, directed=False)[1][nodes]


def _segment_meets_box(p0: np.ndarray, p1: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(K,) bool: does the segment ``p0 -> p1`` (K, 3) meet the box ``[lo, hi]`` (slab test)."""
    d = p1 - p0
    flat = np.abs(d) < 1e-300
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - p0) / d, (hi - p0) / d
    t_in = np.where(flat, -np.inf, np.minimum(t1, t2)).max(axis=1)
    t_out = np.where(flat, np.inf, np.maximum(t1, t2)).min(axis=1)
    inside_flat = np.all(~flat | ((p0 >= lo) & (p0 <= hi)), axis=1)
    return inside_flat & (np.maximum(t_in, 0.0) <= np.minimum(t_out, 1.0))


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
        pairs = multi[_box_pairs(lo[multi], hi[multi], 1e-9 * size)]
        i, j = pairs[:, 0], pairs[:, 1]
        found.append(pairs[(group[i] == group[j]) & (cls[i] != cls[j])])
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


# --------------------------------------------------------------------------------------------
# 4. Clipping a soup to the boundary of its solid
# --------------------------------------------------------------------------------------------


class _BoxGrid:
    """Axis-aligned boxes (F, 3) ``[lo, hi]`` (grown by ``eps``) hashed into a uniform grid.

    The cell starts at twice the median box size and grows until the boxes occupy at most
    ``16 F`` cells. A pair of overlapping boxes is reported only by the cell that holds the
    low corner of their overlap, so no pair comes twice.
    """

    _BITS = 21  # per axis in a cell key; cells are offset by 2**20 so queries may lie outside

    def __init__(self, lo: np.ndarray, hi: np.ndarray, eps: float):
        self.lo, self.hi = lo - eps / 2, hi + eps / 2
        self.origin = self.lo.min(axis=0)
        span = float((self.hi.max(axis=0) - self.origin).max())
        self.cell = max(2.0 * float(np.median((self.hi - self.lo).max(axis=1))), span / 1024, 1e-300)
        while self._cell_counts(self.lo, self.hi).sum() > 16 * len(lo) + 100_000:
            self.cell *= 1.5
        owner, key = self._cells(self.lo, self.hi)
        order = np.argsort(key, kind="stable")
        self.owner, self.key = owner[order], key[order]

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
        key, owner = self.key, self.owner
        if rows is not None:
            keep = np.isin(key, key[rows[owner]])
            key, owner = key[keep], owner[keep]
        start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]]) if len(key) else np.zeros(0, int)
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


def _box_pairs(lo: np.ndarray, hi: np.ndarray, eps: float, rows: np.ndarray | None = None) -> np.ndarray:
    """(K, 2) int64 pairs ``i < j`` of boxes ``[lo, hi]`` (F, 3) that overlap within ``eps``;
    with ``rows`` (F,) bool only pairs with at least one row box (see :class:`_BoxGrid`)."""
    if len(lo) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    return _BoxGrid(lo, hi, eps).pairs(rows)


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


def _intersection_segments(v: np.ndarray, f: np.ndarray, pairs: np.ndarray, eps: float):
    """Curves along which the faces of each pair cross, touch or overlap.

    For each resulting segment: ``owner`` (S,) the face it lies on, ``other`` (S,) the face that
    makes it, ``seg`` (S, 2, 3) its ends, and ``front`` / ``back`` (S,) bool, whether ``other``
    reaches into the owner's front / back half-space there. Crossing or touching pairs give
    their exact common segment to both faces; coplanar pairs (within ``eps``) give each face the
    other's edges, the outline of their overlap, with ``front = back = False``.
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
    w, doubt = soup.winding_fast(far, d, resolve=False)
    crossed = np.flatnonzero(d < eps * (1 - 1e-6))  # else no face lies between near and far
    if len(crossed):
        jump, unsure = local.crossings(near[crossed], far[crossed])
        w[crossed] -= jump
        doubt[crossed[unsure]] = True
    if doubt.any():
        w[doubt] = soup.winding_exact(near[doubt])
    if soup.closed:
        w = np.round(w)
    return w[:k], w[k:]


def _boundary_at(soup: _Soup, local: _Local, tri: np.ndarray, normal: np.ndarray, weights=None) -> np.ndarray:
    """Is each piece (K, 3, 3) boundary at its centroid: (K,) bool; or, with sample barycentric
    ``weights`` (S, 3), at each sample: (K, S) bool. ``normal`` (K, 3) unit."""
    w = np.full((1, 3), 1 / 3) if weights is None else weights
    pts = np.einsum("sj,kjd->ksd", w, tri).reshape(-1, 3)
    front, back = _side_windings(soup, local, pts, np.repeat(normal, len(w), axis=0), np.repeat(_inradius(tri), len(w)))
    b = ((front > 0.5) != (back > 0.5)).reshape(len(tri), len(w))
    return b[:, 0] if weights is None else b


#: Centroid and three points near the corners: where an open soup's pieces are tested.
_OPEN_SAMPLES = np.array([[1 / 3, 1 / 3, 1 / 3], [0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.8]])


def _refine_open(soup: _Soup, local: _Local, tri: np.ndarray, normal: np.ndarray, tol: float):
    """Open soup: split pieces 4-way where their samples disagree, down to circumradius ``tol``.

    Returns the leaves (M, 3, 3) and whether each is boundary at its centroid (M,).
    """
    leaves, flags = [], []
    while len(tri):
        b = _boundary_at(soup, local, tri, normal, _OPEN_SAMPLES)
        cen = tri.mean(axis=1)
        big = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1) > tol
        split = b.any(axis=1) & ~b.all(axis=1) & big
        leaves.append(tri[~split])
        flags.append(b[~split, 0])
        x, y, z = tri[split, 0], tri[split, 1], tri[split, 2]
        xy, yz, zx = (x + y) / 2, (y + z) / 2, (z + x) / 2
        kids = [(x, xy, zx), (xy, y, yz), (zx, yz, z), (xy, yz, zx)]  # same orientation as parent
        tri = np.stack([np.stack(t, axis=1) for t in kids], axis=1).reshape(-1, 3, 3)
        normal = np.repeat(normal[split], 4, axis=0)
    return np.concatenate(leaves), np.concatenate(flags)


def _incentre(tri: np.ndarray) -> np.ndarray:
    """(K, 3) incentres of triangles (K, 3, 3): the interior points farthest from their edges."""
    la = np.linalg.norm(tri[:, 2] - tri[:, 1], axis=1)  # opposite vertex 0
    lb = np.linalg.norm(tri[:, 0] - tri[:, 2], axis=1)
    lc = np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1)
    w = np.column_stack([la, lb, lc])
    return np.einsum("kj,kjd->kd", w, tri) / np.maximum(w.sum(axis=1), 1e-300)[:, None]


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
    r = p[ref_of[owner]]
    order = np.argsort(seg_owner, kind="stable")  # all (piece, segment of its face) pairs
    so = seg_owner[order]
    first = np.searchsorted(so, owner, side="left")
    count = np.searchsorted(so, owner, side="right") - first
    k = np.repeat(np.arange(n_piece), count)
    sid = order[np.repeat(first, count) + (np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count))]
    a = seg[sid, 0]
    u = seg[sid, 1] - a
    length = np.linalg.norm(u, axis=1)
    u = u / np.maximum(length, 1e-300)[:, None]
    m = np.cross(normals[owner[k]], u)  # in the face's plane, across the segment
    sr = np.einsum("kj,kj->k", r[k] - a, m)
    sp = np.einsum("kj,kj->k", p[k] - a, m)
    tiny, margin = 1e-12 * soup.size, 1e-9 * soup.size
    crosses_line = (sr * sp < 0) & (length > tiny)
    x = r[k] + (sr / np.where(crosses_line, sr - sp, 1.0))[:, None] * (p[k] - r[k])
    tau = np.einsum("kj,kj->k", x - a, u)
    hit = crosses_line & (tau > margin) & (tau < length - margin)
    graze = crosses_line & ~hit & (tau > -margin) & (tau < length + margin)
    graze |= (length > tiny) & ((np.abs(sr) <= tiny) | (np.abs(sp) <= tiny))
    step = -np.sign(np.einsum("kj,kj->k", m, normals[seg_other[sid]])) * np.where(sp > 0, 1.0, -1.0)
    jump_front = np.bincount(k, weights=step * (hit & front[sid]), minlength=n_piece)
    jump_back = np.bincount(k, weights=step * (hit & back[sid]), minlength=n_piece)
    return jump_front, jump_back, np.bincount(k, weights=graze, minlength=n_piece) > 0


def _overlapping(lo: np.ndarray, hi: np.ndarray, box_lo, box_hi) -> np.ndarray:
    """(F,) bool: boxes ``[lo, hi]`` (F, 3) that meet the box ``[box_lo, box_hi]``."""
    return np.all((lo <= box_hi) & (hi >= box_lo), axis=1)


def _clip(soup: _Soup, tol: float, mask: np.ndarray | None = None, box=None) -> np.ndarray:
    """:func:`clip_to_boundary` of the faces ``mask`` (F,) bool (all if None); (K, 3, 3) pieces.

    With ``box = (lo, hi)`` (3,) each: only the parts of faces inside that box, cut off along
    its planes and each tested on its own (the crossings outside the box are never looked for).
    """
    v, f = soup.v, soup.f
    eps = 1e-9 * soup.size
    tri_all, normals, lo, hi = soup.tri, soup.normals, soup.lo, soup.hi
    reach = 2e-4 * soup.size  # the side tests look this far off the surface
    if box is not None:
        near = np.flatnonzero(_overlapping(lo, hi, box[0] - reach, box[1] + reach))
        local = _Local(soup, near)
        chosen = np.zeros(len(f), dtype=bool)
        chosen[near[_overlapping(lo[near], hi[near], box[0], box[1])]] = True
        # Only crossings inside the box matter: cut the faces to it first and pair the pieces,
        # whose boxes are small even where the faces are long slivers.
        box_owner = np.flatnonzero(chosen)
        box_pieces = tri_all[box_owner]
        for axis in range(3):
            for sign, bound in ((1.0, box[0][axis]), (-1.0, box[1][axis])):
                box_pieces, parent = _split(box_pieces, sign * (box_pieces[:, :, axis] - bound), eps)
                box_owner = box_owner[parent]
                inside = (sign * (box_pieces[:, :, axis] - bound) >= -eps).all(axis=1)
                box_pieces, box_owner = box_pieces[inside], box_owner[inside]
        piece_pairs = _box_pairs(box_pieces.min(axis=1), box_pieces.max(axis=1), eps)
        a, b = box_owner[piece_pairs[:, 0]], box_owner[piece_pairs[:, 1]]
        code = np.unique(np.minimum(a, b) * len(f) + np.maximum(a, b))
        pairs = np.column_stack([code // len(f), code % len(f)])
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    elif mask is None:
        chosen = np.ones(len(f), dtype=bool)
        local = soup.everything()
        pairs = local.grid.pairs()
    else:  # the faces that reach the clipped faces' box can cross them
        chosen = mask
        near = np.flatnonzero(_overlapping(lo, hi, lo[mask].min(axis=0) - reach, hi[mask].max(axis=0) + reach))
        local = _Local(soup, near)
        pairs = near[local.grid.pairs(mask[near])]
    if len(pairs):
        shared = np.any(f[pairs[:, 0]][:, :, None] == f[pairs[:, 1]][:, None, :], axis=(1, 2))
        pairs = pairs[~shared]
    seg_owner, seg_other, seg, front, back = _intersection_segments(v, f, pairs, eps)
    keep = chosen[seg_owner]
    order = np.argsort(seg_owner[keep], kind="stable")
    seg_owner, seg_other, seg = seg_owner[keep][order], seg_other[keep][order], seg[keep][order]
    front, back = front[keep][order], back[keep][order]

    # Faces crossed by others: split exactly along every crossing segment, one round per rank.
    first = np.flatnonzero(np.r_[True, seg_owner[1:] != seg_owner[:-1]]) if len(seg_owner) else np.zeros(0, int)
    rank = np.arange(len(seg_owner)) - np.repeat(first, np.diff(np.r_[first, len(seg_owner)]))
    cut_faces = seg_owner[first]
    if box is None:
        pieces, owner = tri_all[cut_faces], cut_faces.copy()
    else:  # every chosen face, cut to the box
        order = np.argsort(box_owner, kind="stable")  # grouped by face, as the splitting expects
        pieces, owner = box_pieces[order], box_owner[order]
    n_seg = np.diff(np.r_[first, len(seg_owner)])  # segments of each face in cut_faces (sorted)
    for j in range(int(rank.max()) + 1 if len(rank) else 0):
        pos = np.minimum(np.searchsorted(cut_faces, owner), max(len(cut_faces) - 1, 0))
        sel = (cut_faces[pos] == owner) & (n_seg[pos] > j) if len(cut_faces) else np.zeros(len(owner), bool)
        s_idx = first[pos] + j
        kids, parent = _split_by_segments(pieces[sel], seg[s_idx[sel]], normals[owner[sel]], eps)
        pieces = np.concatenate([pieces[~sel], kids])
        owner = np.concatenate([owner[~sel], owner[sel][parent]])
    solid = _inradius(pieces) > 1e-9 * soup.size  # dropping slivers moves distances by < 2e-9
    pieces, owner = pieces[solid], owner[solid]

    uncut = chosen.copy()
    uncut[cut_faces] = False
    if box is None:  # whole uncrossed faces join the pieces
        uncut_idx = np.flatnonzero(uncut)
        pieces = np.concatenate([pieces, tri_all[uncut_idx]])
        owner = np.concatenate([owner, uncut_idx])
    if not soup.closed:
        leaves, flag = _refine_open(soup, local, pieces, normals[owner], tol)
        return leaves[flag]
    return pieces[_closed_boundary(soup, local, pieces, owner, uncut, box, seg_owner, seg_other, seg, front, back)]


def _closed_boundary(soup, local, pieces, owner, uncut, box, seg_owner, seg_other, seg, front, back) -> np.ndarray:
    """(K,) bool: which pieces (K, 3, 3) of the faces ``owner`` (K,) of a closed soup are boundary.

    Pieces of a crossed face: one evaluation at the face's fattest piece, the others by
    propagation (:func:`_propagated_jumps`). Faces nothing crosses (``uncut`` (F,) bool) are
    boundary all over or nowhere, like their neighbours across two-face edges (inside ``box``,
    when the faces were cut to it): one evaluation per such patch, at its fattest piece. All
    evaluations in one batch.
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
        label = _patches(soup, np.unique(owner[simple]), box)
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
    return (w_front > 0.5) != (w_back > 0.5)


def clip_to_boundary(vertices: Any, faces: Any, tolerance: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """The parts of a triangle soup that bound its solid ``{w > 1/2}``.

    At a point ``x`` inside face ``f`` the winding number jumps by exactly one across ``f``;
    ``x`` is boundary iff the two sides straddle 1/2, i.e. ``w(x + e n) > 1/2`` differs from
    ``w(x - e n) > 1/2`` for a tiny offset ``e`` along the normal ``n`` (evaluated over the
    whole soup, so faces that coincide with ``f`` are crossed too). Along a face the sides
    change only where another face crosses or overlaps it (closed soup), or also continuously
    (open soup). So:

    1. find the pairs of faces that cross or overlap: box hashing, then the exact segment of
       each crossing pair, or the other face's edges for a coplanar pair (faces that share a
       vertex are assumed not to cross);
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


# --------------------------------------------------------------------------------------------
# 5. The signed distance field
# --------------------------------------------------------------------------------------------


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
    w_rep = soup.winding_fast(q[rep], d[rep])
    if np.abs(w_rep - np.round(w_rep)).max() > 1e-6:
        return None
    w = np.concatenate([[np.nan], np.round(w_rep)])[label]
    left = label == 0
    w[left] = soup.winding_fast(q[left], d[left])
    return w


def _barycentric(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(K, 3) barycentric coordinates of points ``p`` (K, 3) in triangles ``tri`` (K, 3, 3)."""
    e1, e2, r = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], p - tri[:, 0]
    d11, d12, d22 = (np.einsum("kj,kj->k", x, y) for x, y in ((e1, e1), (e1, e2), (e2, e2)))
    r1, r2 = np.einsum("kj,kj->k", r, e1), np.einsum("kj,kj->k", r, e2)
    den = np.maximum(d11 * d22 - d12 * d12, 1e-300)
    b1 = (d22 * r1 - d12 * r2) / den
    b2 = (d11 * r2 - d12 * r1) / den
    return np.column_stack([1 - b1 - b2, b1, b2])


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


def _upper_bounds(q: np.ndarray, d: np.ndarray, todo: np.ndarray, resolution: int | None) -> np.ndarray:
    """(T,) upper bounds of the boundary distance at the ``todo`` points.

    ``d_b(p) <= |p - c| + d(c)`` for any certified ``c``. On the grid ``c`` is a certified
    neighbour, or the nearest certified point (distance transform) where there is none; for
    given points a k-d tree finds it, unless most points are uncertified (then inf: no bound).
    """
    done = ~todo
    if not done.any() or (resolution is None and todo.mean() > 0.2):
        return np.full(int(todo.sum()), np.inf)
    if resolution is None:
        dist, idx = cKDTree(q[done]).query(q[todo])
        return dist + d[done][idx]
    r = int(resolution)
    h = voxel_size(r)
    todo3, d3 = todo.reshape(r, r, r), d.reshape(r, r, r)
    bound = np.full((r, r, r), np.inf)
    for axis in range(3):
        for step in (1, -1):
            nb_done = ~np.roll(todo3, -step, axis=axis)
            edge = [slice(None)] * 3
            edge[axis] = slice(-1, None) if step == 1 else slice(0, 1)
            nb_done[tuple(edge)] = False
            bound = np.where(todo3 & nb_done, np.minimum(bound, np.roll(d3, -step, axis=axis) + h), bound)
    missing = todo3 & ~np.isfinite(bound)
    if missing.any():
        dist, idx = ndimage.distance_transform_edt(todo3, sampling=h, return_indices=True)
        bound = np.where(missing, dist + d3[tuple(idx)], bound)
    return bound.ravel()[todo]


def _distance_to(pts: np.ndarray, pieces: np.ndarray) -> np.ndarray:
    """(P,) distance from points to a soup of triangles (K, 3, 3) (inf when there are none)."""
    if len(pieces) == 0:
        return np.full(len(pts), np.inf)
    pv = np.ascontiguousarray(pieces.reshape(-1, 3))
    pf = np.arange(len(pv), dtype=np.int64).reshape(-1, 3)
    return np.sqrt(igl.point_mesh_squared_distance(np.ascontiguousarray(pts), pv, pf)[0])


def _clip_clusters(soup: _Soup, tol: float, pts: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(P,) distance from each point to the soup's boundary, if it is at most ``radius`` (P,)
    (otherwise some larger value): the faces in the box of radius ``radius`` around each point
    are clipped (:func:`_clip` with a box), a cluster of nearby points at a time."""
    box_lo, box_hi = pts - radius[:, None], pts + radius[:, None]
    # Clusters (for speed only: each point's box lies inside its cluster's): points in
    # touching cells of a grid about as coarse as the largest radius.
    span = float(np.ptp(pts, axis=0).max())
    cell = np.floor((pts - pts.min(axis=0)) / max(float(radius.max()), span / 64, 1e-300)).astype(np.int64)
    occupied = np.zeros(tuple(cell.max(axis=0) + 1), dtype=bool)
    occupied[tuple(cell.T)] = True
    labels, n_cluster = ndimage.label(occupied, structure=np.ones((3, 3, 3)))
    cluster = labels[tuple(cell.T)] - 1
    out = np.empty(len(pts))
    for c in range(n_cluster):
        sel = cluster == c
        pieces = _clip(soup, tol, box=(box_lo[sel].min(axis=0), box_hi[sel].max(axis=0)))
        out[sel] = _distance_to(pts[sel], pieces)
    return out


def _clip_distances(q, d, todo, soup: _Soup, tol: float, resolution: int | None) -> np.ndarray:
    """``d`` with ``d[todo]`` replaced by the distance to the soup clipped to its boundary.

    A ``todo`` point's nearest boundary point lies within its bound (:func:`_upper_bounds`).
    Few points: those whose bound boxes overlap form a cluster, and only the faces inside the
    cluster's box are clipped (cut to it). Many points: the faces that some point's bound
    reaches are clipped whole, or all faces when the bounds are unknown.
    """
    pts = q[todo]
    bound = _upper_bounds(q, d, todo, resolution)
    d = d.copy()
    if np.isfinite(bound).all() and len(pts) <= 2000:
        # First within a radius just above the distance to all faces (hidden faces usually sit
        # right behind the boundary), then, for points whose answer exceeds it, the full bound.
        first = np.minimum(bound, d[todo] * 1.01 + tol)
        out = _clip_clusters(soup, tol, pts, first)
        again = out > first
        if again.any():
            out[again] = _clip_clusters(soup, tol, pts[again], bound[again])
        d[todo] = np.minimum(out, bound)
        return d
    mask = None
    if np.isfinite(bound).all():  # faces whose centre is within the largest bound plus their size
        cen = soup.tri.mean(axis=1)
        rad = np.linalg.norm(soup.tri - cen[:, None], axis=2).max(axis=1)
        reach = float(bound.max())
        gap = cKDTree(pts).query(cen, distance_upper_bound=(reach + float(rad.max())) * (1 + 1e-6) + 1e-12)[0]
        mask = gap <= reach + rad
    pieces = _clip(soup, tol, mask)
    if len(pieces) == 0 and mask is None:
        raise MeshError("the soup bounds no solid: its winding number never exceeds 1/2 (inside out?)")
    if mask is None and pieces.shape == soup.tri.shape and np.array_equal(pieces, soup.tri):
        return d  # every face kept whole (an open mesh without hidden parts): nothing moves
    d[todo] = np.minimum(_distance_to(pts, pieces), bound)
    return d


def mesh_to_sdf(
    vertices: Any,
    faces: Any,
    resolution: int = 64,
    *,
    clip_hidden: bool = True,
    sign: str = "auto",
    points: Any = None,
    clip_tolerance: float | None = None,
) -> np.ndarray:
    """Signed distance field of a triangle mesh or soup (paper Eq. 1), positive inside.

    The mesh is sampled where it stands (see :func:`normalize_mesh` to fill the unit cube).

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

    Returns
    -------
    (R, R, R) float32 indexed ``[x, y, z]``, or (P,) float32 with ``points``.

    Raises
    ------
    MeshError
        an invalid mesh (:func:`validate_mesh`), or a soup that bounds no solid (``w`` never
        exceeds 1/2, e.g. an inside-out mesh).
    """
    if sign not in ("auto", "fast", "exact"):
        raise ValueError(f"sign must be 'auto', 'fast' or 'exact', got {sign!r}")
    soup = _Soup(*validate_mesh(vertices, faces))
    on_grid = points is None
    q = grid_points(resolution) if on_grid else np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    tol = voxel_size(resolution) / 16 if clip_tolerance is None else float(clip_tolerance)
    certify = clip_hidden and soup.manifold

    if certify:  # the pseudonormal side comes with the distance query at no extra cost
        s, nearest, closest, _ = igl.signed_distance(q, soup.v, soup.f, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
        d = np.abs(s)
    else:
        d2, nearest, closest = soup.squared_distance(q)
        d = np.sqrt(d2)

    w = _grid_winding(d, resolution, q, soup) if sign == "auto" and on_grid and soup.closed else None
    if w is None:
        w = soup.winding(q, "exact" if sign == "exact" else "fast", d)

    if clip_hidden:
        todo = _uncertified(w, s < 0, nearest, closest, soup) if certify else np.ones(len(q), dtype=bool)
        if todo.any():
            d = _clip_distances(q, d, todo, soup, tol, resolution if on_grid else None)
    out = np.where(w > 0.5, d, -d).astype(np.float32)
    return out.reshape((resolution,) * 3) if on_grid else out


# --------------------------------------------------------------------------------------------
# 6. Scaling for the tanh generators
# --------------------------------------------------------------------------------------------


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


def scale_sdf(sdf: Any, truncation: float) -> np.ndarray:
    """Truncate and scale a raw field into ``[-1, 1]``: ``clip(sdf / truncation, -1, 1)``.

    The generators end in tanh, so they are trained on this form; stored datasets keep raw
    distances and record ``truncation`` (world units, :attr:`DataConfig.truncation`).

    Parameters
    ----------
    sdf : array_like of float, any shape, world units
    truncation : float > 0, the distance mapped to +-1

    Returns
    -------
    float32 array of the same shape in ``[-1, 1]``.
    """
    if not truncation > 0:
        raise ValueError(f"truncation must be positive, got {truncation}")
    return np.clip(np.asarray(sdf, dtype=np.float32) / np.float32(truncation), -1.0, 1.0)


def unscale_sdf(field: Any, truncation: float) -> np.ndarray:
    """Back to world units: ``field * truncation`` (exact where ``|sdf| < truncation``).

    Returns a float32 array of the shape of ``field``.
    """
    if not truncation > 0:
        raise ValueError(f"truncation must be positive, got {truncation}")
    return np.asarray(field, dtype=np.float32) * np.float32(truncation)
