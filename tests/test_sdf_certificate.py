"""The certificate of closed manifold meshes (issue 24): where libigl's pseudonormal does not
decide, only the faces at the points' closest points are clipped (``_on_clipped_boundary``).

These tests pin the field of the new path against the slow path (every uncertified point's
neighbourhood clipped, as in version 3) on small meshes like the real ones: a ring of slivers
with a degenerate face that spoils the pseudonormal (pybullet's diff ring), two boxes through
each other (hidden faces on a closed manifold soup) and two boxes flush on a common plane
(coincident faces); they bound the pieces the new path makes, and check the pair search of
the coplanar-face check (buckets, rows) against brute force.
"""

from __future__ import annotations

import igl
import numpy as np
import pytest
import trimesh

from paper_repro.geometry import certificate, clip, mesh_to_sdf, sdf
from paper_repro.geometry.budget import Budget
from paper_repro.geometry.soup import _BoxGrid, _Soup
from paper_repro.geometry.triangles import _distance_to
from paper_repro.geometry.winding import FAST_WINDING_TOLERANCE

R = 24


def _boxes(bounds, subdivide: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Closed boxes, each face split 4-way ``subdivide`` times (so the faces at a few points
    are a small part of the soup, as on a real mesh)."""
    meshes = [trimesh.creation.box(bounds=np.array(b)) for b in bounds]
    v = np.concatenate([m.vertices for m in meshes])
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    f = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])
    return igl.upsample(v, f, subdivide) if subdivide else (v, f)


def sliver_ring(n: int = 32, spoil: float = np.pi / 2) -> tuple[np.ndarray, np.ndarray]:
    """A closed ring (annulus x height, ``n`` segments) of long triangles, as CAD exports round
    parts, with one edge of the outer top rim split by a zero-area face, as in pybullet's diff
    ring: the split vertex sits 1e-12 off the edge (in the direction at angle ``spoil`` around
    it), so that face's normal is arbitrary and libigl's pseudonormals at the edge are wrong."""
    t = 2 * np.pi * np.arange(n) / n
    v = np.concatenate([np.column_stack([r * np.cos(t), r * np.sin(t), np.full(n, z)])
                        for r, z in ((0.15, -0.1), (0.4, -0.1), (0.4, 0.1), (0.15, 0.1))])
    i, j = np.arange(n), (np.arange(n) + 1) % n
    f = np.concatenate([np.column_stack(c) for a, b in ((0, 1), (1, 2), (2, 3), (3, 0))
                        for c in ((a * n + i, a * n + j, b * n + j), (a * n + i, b * n + j, b * n + i))])
    a, c = 2 * n, 2 * n + 1  # the rim edge a -> c, used in this direction by face k (a, c, x)
    k = next(q for q in range(len(f)) if any(f[q][m] == a and f[q][(m + 1) % 3] == c for m in range(3)))
    x = next(int(y) for y in f[k] if y not in (a, c))
    e = (v[c] - v[a]) / np.linalg.norm(v[c] - v[a])
    u1 = np.cross(e, [0.0, 0.0, 1.0])
    u1 /= np.linalg.norm(u1)
    off = np.cos(spoil) * u1 + np.sin(spoil) * np.cross(e, u1)
    b = len(v)
    v = np.vstack([v, (v[a] + v[c]) / 2 + 1e-12 * off])
    f = np.vstack([np.delete(f, k, axis=0), [[a, b, x], [b, c, x], [a, c, b]]])
    return v, f


def crossing_boxes() -> tuple[np.ndarray, np.ndarray]:
    """Two closed boxes through each other: closed and manifold, with hidden faces."""
    return _boxes([[[-0.35, -0.2, -0.2], [0.1, 0.2, 0.2]], [[-0.05, -0.3, -0.1], [0.35, 0.1, 0.3]]])


def flush_boxes() -> tuple[np.ndarray, np.ndarray]:
    """A leg flush with a seat: two boxes that share part of a plane (coincident faces)."""
    return _boxes([[[-0.3, -0.3, 0.0], [0.3, 0.3, 0.1]], [[-0.3, -0.3, -0.4], [-0.2, -0.2, 0.1]]])


MESHES = {"sliver ring": sliver_ring, "crossing boxes": crossing_boxes, "flush boxes": flush_boxes}


def scan_sheet(n: int) -> tuple[np.ndarray, np.ndarray]:
    """An open wavy height-field sheet of ``2 (n - 1)^2`` faces: one boundary loop of
    ``4 (n - 1)`` edges, whose cone is a fan of long slivers (like a range scan's)."""
    x, y = np.meshgrid(np.linspace(-0.4, 0.4, n), np.linspace(-0.4, 0.4, n), indexing="ij")
    v = np.column_stack([x.ravel(), y.ravel(), (0.15 * np.sin(3 * x) * np.cos(2 * y)).ravel()])
    i = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    f = np.concatenate([np.column_stack([i, i + n, i + n + 1]), np.column_stack([i, i + n + 1, i + 1])])
    return v, f


def _slow(monkeypatch, v, f):
    """The field of version 3: no local clipping, every uncertified point's neighbourhood clipped."""
    with monkeypatch.context() as m:
        m.setattr(sdf, "_on_clipped_boundary", lambda *a, **k: None)
        return mesh_to_sdf(v, f, R)


@pytest.mark.parametrize("name", MESHES)
def test_local_clipping_gives_the_slow_path_field(name, monkeypatch):
    v, f = MESHES[name]()
    soup = _Soup(v, f)
    assert soup.closed and soup.manifold
    asked = []
    real = certificate._on_clipped_boundary

    def spy(soup, closest, nearest, tol, budget=None):
        out = real(soup, closest, nearest, tol, budget)
        asked.append((len(closest), None if out is None else int(out.sum())))
        return out

    monkeypatch.setattr(sdf, "_on_clipped_boundary", spy)
    monkeypatch.setattr(certificate, "_LOCAL_CLIP_FRACTION", 1.0)  # small meshes: always local first
    monkeypatch.setattr(sdf, "_LOCAL_CLIP_POINTS", 1.0)
    fast = mesh_to_sdf(v, f, R)
    assert asked and asked[0][0] > 0 and asked[0][1] is not None, "the local path is not exercised"
    slow = _slow(monkeypatch, v, f)
    assert np.array_equal(np.sign(fast), np.sign(slow))
    np.testing.assert_allclose(fast, slow, rtol=0, atol=2e-7)
    if name == "sliver ring":  # the spoilt pseudonormal is all there is: every point is certified
        assert asked[0][1] == asked[0][0]
    if name == "crossing boxes":  # hidden faces: some points stay for the full clipping
        assert asked[0][1] < asked[0][0]


def test_local_clipping_bounds_the_work_on_slivers():
    """On the ring only the faces at the spoilt edge are clipped, not the ring."""
    v, f = sliver_ring()
    budget = Budget()
    mesh_to_sdf(v, f, R, budget=budget)
    assert 0 < budget.counts["pieces"] <= 20  # the faces at the spoilt edge (the ring: 258)
    assert "distance to pieces" not in budget.stages  # no full clipping


def _brute_pairs(lo, hi, eps, rows=None, bucket=None):
    i, j = np.triu_indices(len(lo), 1)
    ok = np.all((lo[i] - eps / 2 <= hi[j] + eps / 2) & (lo[j] - eps / 2 <= hi[i] + eps / 2), axis=1)
    if rows is not None:
        ok &= rows[i] | rows[j]
    if bucket is not None:
        ok &= bucket[i] == bucket[j]
    return {(int(a), int(b)) for a, b in zip(i[ok], j[ok])}


@pytest.mark.parametrize("with_rows", [False, True])
@pytest.mark.parametrize("with_bucket", [False, True])
def test_box_grid_pairs_with_buckets_and_rows_match_brute_force(with_rows, with_bucket):
    rng = np.random.default_rng(3)
    lo = rng.random((300, 3))
    hi = lo + rng.random((300, 3)) ** 4 * 0.3  # a few large boxes among small ones, like slivers
    rows = rng.random(300) < 0.2 if with_rows else None
    bucket = rng.integers(0, 3, 300) if with_bucket else None
    got = _BoxGrid(lo, hi, 1e-9, bucket).pairs(rows)
    assert len(got) == len({tuple(p) for p in got.tolist()})  # each pair once
    assert {tuple(p) for p in got.tolist()} == _brute_pairs(lo, hi, 1e-9, rows, bucket)


def test_coincident_regions_match_a_search_over_every_box_pair(monkeypatch):
    """The coplanar check's pair search (one plane at a time, pairs with a face outside the
    plane's largest piece) finds what a search over every pair of boxes finds."""
    v, f = flush_boxes()
    v2, f2 = sliver_ring(48)
    v, f = np.vstack([v, v2]), np.vstack([f, f2 + len(v)])  # the ring's top (z = 0.1) on the seat's top
    soup = _Soup(v, f)
    flagged, region = certificate._coincident_regions(soup)
    monkeypatch.setattr(certificate, "_box_pairs", lambda lo, hi, eps, rows=None, bucket=None: np.array(
        sorted(_brute_pairs(lo, hi, eps, None, bucket)), dtype=np.int64).reshape(-1, 2))
    flagged_all, region_all = certificate._coincident_regions(soup)
    assert flagged.any() and np.array_equal(flagged, flagged_all)
    key = lambda r: np.sort(np.round(r.reshape(len(r), -1), 12), axis=0)  # noqa: E731
    assert len(region) == len(region_all) and np.array_equal(key(region), key(region_all))


def test_coplanar_pairs_apart_in_their_plane_cut_nothing(monkeypatch):
    """The clipping leaves out coplanar pairs that a line of their plane separates: the same
    boundary (area, distances) as with every coplanar pair split along, from far fewer segments."""
    v, f = flush_boxes()
    v2, f2 = sliver_ring(48)
    v, f = np.vstack([v, v2]), np.vstack([f, f2 + len(v)])  # the ring's top (z = 0.1) on the seat's top
    soup = _Soup(v, f)
    pts = np.random.default_rng(0).uniform(-0.5, 0.5, (400, 3))
    n_seg = []
    real = clip._intersection_segments

    def count(*a):
        out = real(*a)
        n_seg.append(len(out[0]))
        return out

    monkeypatch.setattr(clip, "_intersection_segments", count)
    fast = clip._clip(soup, 1e-3)
    monkeypatch.setattr(clip, "_apart_in_plane", lambda ta, tb, normal, gap: np.zeros(len(ta), dtype=bool))
    slow = clip._clip(_Soup(v, f), 1e-3)
    area = lambda t: 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()  # noqa: E731
    assert area(fast) == pytest.approx(area(slow), rel=1e-12)
    np.testing.assert_allclose(_distance_to(pts, fast), _distance_to(pts, slow), rtol=0, atol=1e-12)
    assert n_seg[0] < n_seg[1] / 2


def test_open_refinement_settles_only_the_values_it_needs(monkeypatch):
    """An open sheet with many cone faces (the fast cone winding number path): the refinement
    along w = 1/2, which evaluates exactly only the samples its decisions need, keeps the same
    pieces as with every doubtful sample evaluated exactly, with fewer evaluations."""
    v, f = scan_sheet(50)
    cones = clip._closed_by_cones(_Soup(v, f))[1]
    assert len(cones.f) * 4 * len(f) > 2_000_000  # else every value is exact anyway
    counted = []
    real_exact = clip._winding_exact
    monkeypatch.setattr(clip, "_winding_exact", lambda s, q: counted.append(len(q)) or real_exact(s, q))
    lazy, lazy_whole = clip._clip_faces(_Soup(v, f), 0.005)
    n_lazy, counted[:] = sum(counted), []
    real = clip._cone_sides

    def eager(*a, lazy=False):
        front, back = real(*a)
        return (front, back, np.zeros(len(front), dtype=bool), lambda idx: None) if lazy else (front, back)

    monkeypatch.setattr(clip, "_cone_sides", eager)
    full, full_whole = clip._clip_faces(_Soup(v, f), 0.005)
    assert np.array_equal(lazy, full) and np.array_equal(lazy_whole, full_whole)
    assert 0 < len(lazy) and lazy_whole.sum() < len(f)  # some faces clipped along w = 1/2
    assert n_lazy <= sum(counted)


def test_fan_strips_tile_the_cones_with_the_same_winding_number():
    """The strips that libigl's fast tree is built on have the cones' exact winding number
    everywhere off them, are far shorter than the cones' slivers, and stay within the fast
    number's tolerance of the exact sum."""
    v, f = scan_sheet(40)
    soup = _Soup(v, f)
    cones = clip._closed_by_cones(soup)[1]
    sv, sf = cones.winding_proxy
    assert len(sf) > 4 * len(cones.f)  # long fans were cut
    q = np.random.default_rng(3).uniform(-0.5, 0.5, (400, 3))
    w = igl.winding_number(cones.v, cones.f, q)
    assert np.abs(igl.winding_number(sv, sf, q) - w).max() < 1e-9
    strips = sv[sf]
    extent = np.linalg.norm(strips - strips.mean(axis=1, keepdims=True), axis=2).max(axis=1)
    cone = cones.tri
    cone_extent = np.linalg.norm(cone - cone.mean(axis=1, keepdims=True), axis=2).max(axis=1)
    assert np.median(extent) < np.median(cone_extent) / 4
    fast = cones.fast_winding_tree().winding_number(q)
    assert np.abs(fast - w).max() < FAST_WINDING_TOLERANCE / 4


def test_fan_strips_leave_the_field_unchanged(monkeypatch):
    """The fast tree on the strips gives an open sheet's field bit for bit as on the plain fans
    (only decisions far from doubt come from the fast value, and both are well within its
    tolerance of the exact one)."""
    v, f = scan_sheet(40)
    strips = mesh_to_sdf(v, f, 24)
    monkeypatch.setattr(clip, "_fan_strips", lambda tri: (np.ascontiguousarray(tri.reshape(-1, 3)),
                                                          np.arange(3 * len(tri)).reshape(-1, 3)))
    assert np.array_equal(mesh_to_sdf(v, f, 24), strips)


def test_fan_strips_are_bounded_in_number(monkeypatch):
    """Many long cone faces: the strips are fewer than the total bound, and still tile the
    cones (the same exact winding number)."""
    v, f = scan_sheet(60)
    cones = clip._closed_by_cones(_Soup(v, f))[1]
    free = clip._fan_strips(cones.tri)[1]
    monkeypatch.setattr(clip, "_FAN_STRIPS_TOTAL", len(free) // 4)
    sv, sf = clip._fan_strips(cones.tri)
    assert len(cones.f) <= len(sf) <= len(free) // 4
    q = np.random.default_rng(4).uniform(-0.5, 0.5, (300, 3))
    assert np.abs(igl.winding_number(sv, sf, q) - igl.winding_number(cones.v, cones.f, q)).max() < 1e-9
