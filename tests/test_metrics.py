"""Tests of paper_repro.metrics on cases whose answers are known by hand."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial import cKDTree

from conftest import sphere_sdf
from paper_repro import metrics as M
from paper_repro.grid import grid_points
from paper_repro.mesh import field_to_mesh
from paper_repro.metrics import chamfer, sets, stats


def _lattice(n_side: int = 3, spacing: float = 1.0) -> np.ndarray:
    """(n_side**3, 3) float64 points on a lattice, far apart compared with the tests' shifts."""
    c = np.arange(n_side) * spacing
    return np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)


def _clouds(rng: np.random.Generator, n: int, p: int = 32, shift=0.0) -> np.ndarray:
    """(n, p, 3) float64 clouds: uniform points in a random box, i.i.d. across clouds."""
    half = rng.uniform(0.1, 0.5, size=(n, 1, 3))
    return rng.uniform(-1.0, 1.0, size=(n, p, 3)) * half + shift


# ---- surface points -------------------------------------------------------------------


def test_sample_surface_points_deterministic_and_on_sphere():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    a = M.sample_surface_points(sphere, n=2048, seed=3)
    b = M.sample_surface_points((sphere.vertices, sphere.faces), n=2048, seed=3)
    c = M.sample_surface_points(sphere, n=2048, seed=4)
    assert a.shape == (2048, 3) and a.dtype == np.float32
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    radius = np.linalg.norm(a, axis=1)
    assert radius.max() <= 1.0 + 1e-6 and radius.min() > 0.98
    assert np.abs(a.mean(axis=0)).max() < 0.05  # no side favoured


def test_sample_surface_points_proportional_to_area():
    # Two disjoint triangles, areas 4.5 and 1.5: three quarters of the points on the first.
    vertices = np.array([[0, 0, 0], [3, 0, 0], [0, 3, 0],
                         [10, 0, 0], [11, 0, 0], [10, 3, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    pts = M.sample_surface_points((vertices, faces), n=40000, seed=0)
    big = pts[:, 0] < 5
    assert abs(big.mean() - 0.75) < 0.01  # binomial std 0.002
    # Uniform inside a triangle: the mean is the centroid.
    np.testing.assert_allclose(pts[big].mean(0), [1, 1, 0], atol=0.03)
    np.testing.assert_allclose(pts[~big].mean(0), [31 / 3, 1, 0], atol=0.03)
    assert (pts[big, 0] + pts[big, 1] <= 3 + 1e-5).all() and (pts[:, 2] == 0).all()


def test_sample_surface_points_batch_and_empty():
    box = trimesh.creation.box()
    out = M.sample_surface_points_batch([box, box], n=64, seed=1)
    assert out.shape == (2, 64, 3) and not np.array_equal(out[0], out[1])
    np.testing.assert_array_equal(out, M.sample_surface_points_batch([box, box], n=64, seed=1))
    with pytest.raises(ValueError):
        M.sample_surface_points((np.zeros((0, 3)), np.zeros((0, 3), int)), n=4)


# ---- Chamfer distance -------------------------------------------------------------------


def test_chamfer_by_hand():
    a = np.array([[0.0, 0.0, 0.0]])
    b = np.array([[1.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    # a -> b: 1; b -> a: mean(1, 9) = 5.
    assert M.chamfer_distance(a, b) == pytest.approx(6.0)
    assert M.chamfer_distance(b, a) == pytest.approx(6.0)


def test_chamfer_identical_shifted_symmetric():
    x = _lattice()
    assert M.chamfer_distance(x, x) == pytest.approx(0.0, abs=1e-12)
    t = np.array([0.01, -0.02, 0.005])  # far below the lattice spacing of 1
    assert M.chamfer_distance(x, x + t) == pytest.approx(2 * (t @ t), rel=1e-6)
    rng = np.random.default_rng(0)
    a, b = rng.random((50, 3)), rng.random((70, 3))
    assert M.chamfer_distance(a, b) == pytest.approx(M.chamfer_distance(b, a), rel=1e-9)
    # float32 tensors give a tensor and agree with float64 arrays.
    ta = M.chamfer_distance(torch.tensor(a, dtype=torch.float32), torch.tensor(b))
    assert isinstance(ta, torch.Tensor)
    assert float(ta) == pytest.approx(M.chamfer_distance(a, b), rel=1e-4)


def test_chamfer_batched_matches_single(monkeypatch):
    rng = np.random.default_rng(1)
    x, y = rng.random((5, 40, 3)), rng.random((5, 30, 3))
    batched = M.chamfer_distance(x, y)
    assert batched.shape == (5,)
    np.testing.assert_allclose(batched, [M.chamfer_distance(a, b) for a, b in zip(x, y)],
                               rtol=1e-10)
    monkeypatch.setattr(chamfer, "_BLOCK_ENTRIES", 2 * 40 * 30)  # blocks of two pairs
    np.testing.assert_allclose(M.chamfer_distance(x, y), batched, rtol=1e-12)


@pytest.mark.parametrize("backend", ["torch", "kdtree"])
def test_pairwise_matches_chamfer_and_chunking(backend):
    rng = np.random.default_rng(2)
    x, y = rng.random((7, 50, 3)), rng.random((5, 50, 3))
    d = M.pairwise_chamfer(x, y, chunk=2, backend=backend)
    assert d.shape == (7, 5) and d.dtype == np.float64
    expected = np.array([[M.chamfer_distance(a, b) for b in y] for a in x])
    np.testing.assert_allclose(d, expected, rtol=1e-9)
    np.testing.assert_allclose(M.pairwise_chamfer(x, y, chunk=100, backend=backend), d,
                               rtol=1e-9)
    # x against itself: symmetric, zero diagonal, same as the explicit two-argument call.
    s = M.pairwise_chamfer(x, chunk=3, backend=backend)
    np.testing.assert_array_equal(s, s.T)
    np.testing.assert_array_equal(np.diag(s), 0.0)
    off = ~np.eye(7, dtype=bool)
    np.testing.assert_allclose(s[off], M.pairwise_chamfer(x, x, backend=backend)[off],
                               rtol=1e-9)


def test_pairwise_float32_tensor_agrees_with_float64():
    rng = np.random.default_rng(3)
    x, y = rng.random((4, 64, 3)) - 0.5, rng.random((3, 64, 3)) - 0.5
    d32 = M.pairwise_chamfer(torch.tensor(x, dtype=torch.float32),
                             torch.tensor(y, dtype=torch.float32), chunk=1)
    assert isinstance(d32, torch.Tensor) and d32.shape == (4, 3)
    np.testing.assert_allclose(d32.numpy(), M.pairwise_chamfer(x, y), rtol=1e-4)
    np.testing.assert_allclose(M.pairwise_chamfer(x, y, backend="kdtree"),
                               M.pairwise_chamfer(x, y), rtol=1e-9)


# ---- set metrics ------------------------------------------------------------------------


def test_mmd_cov_by_hand():
    # Rows: generated, columns: references.
    d = np.array([[1.0, 5.0, 9.0],
                  [2.0, 0.5, 9.0]])
    mmd, cov = M.mmd_cov_from_distances(d)
    assert mmd == pytest.approx((1.0 + 0.5 + 9.0) / 3)  # min over generated, per reference
    assert cov == pytest.approx(2 / 3)  # references 0 and 1 are someone's nearest
    # Every generated sample nearest to the same reference: coverage 1 / 3.
    assert M.mmd_cov_from_distances(np.array([[1.0, 2, 3], [1.0, 2, 3]]))[1] == 1 / 3


def test_one_nna_by_hand():
    # Two references near each other, two generated samples near each other: 100 %.
    rr = np.array([[0, 1.0], [1.0, 0]])
    gg = np.array([[0, 1.0], [1.0, 0]])
    gr = np.full((2, 2), 10.0)
    assert M.one_nna_from_distances(gr, gg, rr) == 1.0
    # Each generated sample next to one reference: every set's neighbour has the other label.
    gr = np.array([[0.1, 10.0], [10.0, 0.1]])
    assert M.one_nna_from_distances(gr, gg, rr) == 0.0
    # A tie goes to the first set of the union, a reference (PointFlow's order).
    gr = np.array([[1.0, 10.0], [10.0, 1.0]])
    out = M.point_set_metrics(None, distances=M.PointSetDistances(gr, gg, rr))
    assert out["one_nna_cd_ref"] == 1.0 and out["one_nna_cd_gen"] == 0.0
    assert out["one_nna_cd"] == 0.5


def test_set_metrics_match_naive_loops():
    # Integer distances make ties frequent; the loops spell out PointFlow's definitions.
    rng = np.random.default_rng(10)
    n, m = 6, 5
    gr = rng.integers(1, 6, size=(n, m)).astype(float)
    gg = rng.integers(1, 6, size=(n, n)).astype(float)
    rr = rng.integers(1, 6, size=(m, m)).astype(float)
    gg, rr = np.minimum(gg, gg.T), np.minimum(rr, rr.T)
    mmd = np.mean([min(gr[i, j] for i in range(n)) for j in range(m)])
    nearest = {min(range(m), key=lambda j: gr[i, j]) for i in range(n)}
    assert M.mmd_cov_from_distances(gr) == pytest.approx((mmd, len(nearest) / m))
    # Union: references (label 1) then generated (label 0); d(a, b) between any two sets.
    sets = [("r", j) for j in range(m)] + [("g", i) for i in range(n)]

    def dist(a, b):
        (sa, ia), (sb, ib) = a, b
        if sa == sb:
            return (rr if sa == "r" else gg)[ia, ib]
        return gr[ib, ia] if sa == "r" else gr[ia, ib]

    correct = 0
    for a in sets:
        others = [b for b in sets if b != a]
        correct += min(others, key=lambda b: dist(a, b))[0] == a[0]  # first on ties
    assert M.one_nna_from_distances(gr, gg, rr) == pytest.approx(correct / (n + m))


def test_set_metrics_against_itself():
    rng = np.random.default_rng(4)
    x = _clouds(rng, 12)
    mmd, cov = M.mmd_cov(x, x.copy())
    assert mmd == pytest.approx(0.0, abs=1e-12) and cov == 1.0
    # Exact copies of distinct references: each set's nearest other set is its copy.
    assert M.one_nna(x, x.copy()) == 0.0


def test_one_nna_separated_and_iid():
    rng = np.random.default_rng(5)
    assert M.one_nna(_clouds(rng, 10), _clouds(rng, 10, shift=5.0)) == 1.0
    # Same distribution: a set's n - 1 same-label and n other-label candidates are
    # exchangeable, so the expected accuracy is (n - 1) / (2 n - 1), just under 1 / 2.
    n, accs = 16, []
    for seed in range(12):
        r = np.random.default_rng(100 + seed)
        accs.append(M.one_nna(_clouds(r, n), _clouds(r, n)))
    assert abs(np.mean(accs) - (n - 1) / (2 * n - 1)) < 0.06


def test_point_set_metrics_consistent():
    rng = np.random.default_rng(6)
    gen, ref = _clouds(rng, 9), _clouds(rng, 7)
    out = M.point_set_metrics(gen, ref, chunk=2)
    assert (out["mmd_cd"], out["cov_cd"]) == pytest.approx(M.mmd_cov(gen, ref))
    assert out["one_nna_cd"] == pytest.approx(M.one_nna(gen, ref))
    assert out["distances"].gen_ref.shape == (9, 7)
    assert out["distances"].gen_gen.shape == (9, 9)
    assert out["distances"].ref_ref.shape == (7, 7)


# ---- novelty ----------------------------------------------------------------------------


def test_novelty_of_training_shapes_is_zero_and_grows_with_a_shift():
    # Training shapes: lattices 10 apart, so a copy's nearest training shape is its original.
    training = np.stack([_lattice() + [10.0 * k, 0.0, 0.0] for k in range(4)])
    distance, index = M.nearest_training_chamfer(training, training)
    np.testing.assert_array_equal(distance, 0.0)
    np.testing.assert_array_equal(index, np.arange(4))
    shifts = [0.01, 0.03, 0.1]
    moved = [M.nearest_training_chamfer(training[[2]] + [0.0, s, 0.0], training) for s in shifts]
    d = np.array([dist[0] for dist, _ in moved])
    assert all(idx[0] == 2 for _, idx in moved)
    np.testing.assert_allclose(d, 2 * np.square(shifts), rtol=1e-6)  # as a shifted lattice by hand
    assert np.all(np.diff(d) > 0)


def test_novelty_on_surface_points_and_as_the_chamfer_matrix():
    spheres = [trimesh.creation.icosphere(subdivisions=3, radius=r) for r in (0.2, 0.3, 0.4)]
    training = M.sample_surface_points_batch(spheres, n=512, seed=0)
    # Another sampling of the same surfaces: near, not at, zero; nearest is the same sphere.
    resampled = M.sample_surface_points_batch(spheres, n=512, seed=1)
    floor, index = M.nearest_training_chamfer(resampled, training)
    np.testing.assert_array_equal(index, [0, 1, 2])
    grown = [M.nearest_training_chamfer(resampled[[1]] + [s, 0.0, 0.0], training)[0][0] for s in (0.02, 0.05)]
    assert floor[1] < grown[0] < grown[1]
    # It is the row minimum of the pairwise matrix, whatever the backend.
    np.testing.assert_allclose(floor, M.pairwise_chamfer(resampled, training).min(axis=1), rtol=1e-12)
    torch_d, _ = M.nearest_training_chamfer(resampled, training, backend="torch")
    np.testing.assert_allclose(torch_d, floor, rtol=1e-4)
    with pytest.raises(ValueError):
        M.nearest_training_chamfer(resampled, training[:0])


def _brute_nearest(samples, training) -> tuple[np.ndarray, np.ndarray]:
    """The nearest training set by the full KD-tree matrix: row minimum, first on ties."""
    d = M.pairwise_chamfer(samples, training, backend="kdtree")
    index = d.argmin(axis=1) if len(d) else np.zeros(0, dtype=np.int64)
    return d[np.arange(len(d)), index], index


def _surfaces(rng: np.random.Generator, n: int, p: int) -> np.ndarray:
    """(n, p, 3) float64 points on the surfaces of random ellipsoids (one shape per set),
    much alike: centres within 0.1, semi-axes in [0.3, 0.5]."""
    direction = rng.normal(size=(n, p, 3))
    direction /= np.linalg.norm(direction, axis=2, keepdims=True)
    return direction * rng.uniform(0.3, 0.5, size=(n, 1, 3)) + rng.uniform(-0.1, 0.1, size=(n, 1, 3))


def _novelty_cases():
    rng = np.random.default_rng(11)
    # Random clouds, different point counts, and sets smaller than the search's clusters.
    yield "random", _clouds(rng, 5, p=300), _clouds(rng, 40, p=200)
    yield "few points", _clouds(rng, 4, p=9), _clouds(rng, 12, p=50)
    yield "one and one", _clouds(rng, 1, p=64), _clouds(rng, 1, p=80)
    # Alike shapes; among the training sets exact copies of a sample (three of them and one
    # in shuffled point order: all at distance 0, the first must win), near-copies a hair
    # apart (near-ties that no bound separates) and two equal arrays (an exact tie).
    samples = _surfaces(rng, 6, 300)
    training = _surfaces(rng, 60, 300)
    training[[7, 19, 33]] = samples[0]
    training[41] = samples[0][rng.permutation(300)]
    training[5] = samples[1] + rng.normal(scale=2e-4, size=(300, 3))
    training[50] = samples[1] + rng.normal(scale=1e-4, size=(300, 3))
    training[[8, 9]] = samples[2] + 1e-12
    training[12] = samples[3] + 1e-9
    training[13] = samples[3] + 1e-9 * (1 + 1e-7)
    yield "copies and near-copies", samples, training
    # The same with more points in the samples: the copies are parts of them.
    more = _surfaces(rng, 3, 500)
    parts = _surfaces(rng, 30, 300)
    parts[[4, 6]] = more[0][:300]
    parts[10] = more[0][200:]
    parts[11] = more[1][rng.permutation(500)[:300]] + 1e-7
    yield "parts of samples", more, parts
    yield "float32 tensors", torch.tensor(samples[:3], dtype=torch.float32), torch.tensor(training, dtype=torch.float32)
    yield "no samples", samples[:0], training


@pytest.mark.parametrize("name, samples, training", list(_novelty_cases()),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_nearest_training_chamfer_is_the_brute_force_bit_for_bit(name, samples, training):
    distance, index = M.nearest_training_chamfer(samples, training)
    expected_distance, expected_index = _brute_nearest(samples, training)
    assert distance.dtype == np.float64 and index.dtype == np.int64
    assert distance.shape == index.shape == (len(samples),)
    np.testing.assert_array_equal(index, expected_index)
    assert distance.tobytes() == np.asarray(expected_distance, dtype=np.float64).tobytes()
    if name == "copies and near-copies":
        np.testing.assert_array_equal(index[:3], [7, 50, 8])
        assert distance[0] == 0.0


@pytest.mark.parametrize("first, second", [(4, 9), (9, 4)])
def test_nearest_training_chamfer_ties_go_to_the_first_index(first, second):
    # CD(X, X + t) and CD(X, X - t) are the same two means, swapped. With coordinates on a
    # 1/128 grid every distance and sum is exact, so the two tie bit for bit in any point
    # order; shuffled, the two sets get other centres in the search, and so other
    # estimates: with the pair placed both ways round, one placement has the search meet
    # the later index first. The smaller index must win either way.
    rng = np.random.default_rng(13)
    sample = rng.integers(0, 64, size=(1, 200, 3)) / 64.0
    training = rng.integers(0, 64, size=(12, 200, 3)) / 64.0 + [4.0, 0.0, 0.0]  # far off
    t = np.array([7.0, 2.0, 0.0]) / 128.0
    training[first] = (sample[0] + t)[rng.permutation(200)]
    training[second] = (sample[0] - t)[rng.permutation(200)]
    d = M.pairwise_chamfer(sample, training, backend="kdtree")[0]
    assert d[4] == d[9] and d.argmin() == 4  # the construction: an exact tie, the best
    distance, index = M.nearest_training_chamfer(sample, training)
    assert index[0] == 4 and distance[0] == d[4]


def test_triangle_bound_stays_below_the_distance():
    # The search's per-point bound max(0, d(c) - |p - c|)^2 of d(p)^2: below it everywhere,
    # and within rounding of it where p lies between c and its nearest point (tight case).
    rng = np.random.default_rng(14)
    y = rng.normal(size=(500, 3))
    tree = cKDTree(y)
    c = rng.normal(size=(2000, 3)) * 2.0
    p = c + rng.normal(scale=0.3, size=c.shape)
    d_c, nearest = tree.query(c)
    s = rng.uniform(0.0, 1.0, size=(len(c), 1))
    p_line = c + s * (y[nearest] - c)  # on the segment from c to its nearest point
    for q in (p, p_line):
        bound = chamfer._gaps(d_c, np.linalg.norm(q - c, axis=1))
        actual = tree.query(q)[0] ** 2
        assert np.all(bound <= actual)
    assert np.allclose(bound, actual, rtol=1e-9, atol=1e-12)


def test_nearest_training_search_prunes_on_surface_points():
    # On sets of many points the search computes few candidates in full and queries a
    # fraction of the brute force's points; the answer stays the brute force's.
    rng = np.random.default_rng(12)
    samples, training = _surfaces(rng, 3, 1024), _surfaces(rng, 50, 1024)
    counts: dict = {}
    distance, index = chamfer._nearest_chamfer_kdtree(samples, training, counts)
    expected_distance, expected_index = _brute_nearest(samples, training)
    np.testing.assert_array_equal(index, expected_index)
    np.testing.assert_array_equal(distance, expected_distance)
    assert counts["brute_point_queries"] == 3 * 50 * 2048
    assert counts["point_queries"] < 0.5 * counts["brute_point_queries"]
    assert 3 <= counts["full"] < 3 * 50 / 2


# ---- bootstrap --------------------------------------------------------------------------


def test_bootstrap_ci_of_a_mean():
    rng = np.random.default_rng(7)
    values = rng.normal(1.0, 1.0, size=400)
    small = M.bootstrap_ci(values[:25], n_boot=500)
    large = M.bootstrap_ci(values, n_boot=500)
    for ci in (small, large):
        assert ci.low <= ci.estimate <= ci.high
    assert large.estimate == pytest.approx(values.mean())
    assert large.high - large.low < 0.6 * (small.high - small.low)  # width ~ 1 / sqrt(n)
    assert large == M.bootstrap_ci(values, n_boot=500)  # seeded
    with pytest.raises(ValueError):
        M.bootstrap_ci(lambda i: 0.0)


def test_intervals_hold_the_estimate_and_respect_bounds():
    rng = np.random.default_rng(10)
    values = rng.exponential(1.0, size=60)
    ci = M.per_sample_interval(values, n_boot=300, seed=0)
    assert ci["estimate"] == pytest.approx(values.mean()) and ci["n"] == 60 and "n_reference" not in ci
    assert ci["low"] < ci["estimate"] < ci["high"]
    assert ci["high"] - ci["estimate"] > ci["estimate"] - ci["low"], "the mean of a right-skewed sample"
    median = M.per_sample_interval(np.append(values, np.nan), n_boot=300, seed=0, reduce=np.median)
    assert median["estimate"] == pytest.approx(np.median(values)) and median["n"] == 60  # NaN left out
    # Ends are clipped to the bounds and never cross the estimate.
    out = M.centred_interval(0.95, 0.97, 1.2, 0.02, sizes=(10, 12), bounds=(0.0, 1.0))
    assert out == {"estimate": 0.95, "low": 0.95, "high": 1.0, "std": 0.02, "n": 10, "n_reference": 12}
    assert M.per_sample_interval(np.ones(8), n_boot=50, seed=0) == {"estimate": 1.0, "low": 1.0, "high": 1.0,
                                                                     "std": 0.0, "n": 8}
    assert M.per_sample_interval([2.0], n_boot=50, seed=0)["high"] == 2.0  # one value: no spread
    assert M.per_sample_interval([np.nan], n_boot=50, seed=0) is None
    assert M.centred_bootstrap_interval(lambda i: np.nan, (5,), n_boot=50, seed=0) is None


def _coverage(method, draw, reduce, truth, n=30, datasets=300):
    """Share of 95 % intervals of ``reduce`` over ``n`` values of ``draw`` that hold ``truth``."""
    rng = np.random.default_rng(1)
    hits = 0
    for k in range(datasets):
        v = draw(rng, n)
        ci = M.bootstrap_ci(lambda i: reduce(v[i], axis=-1), (n,), n_boot=500, seed=k, method=method,
                            vectorized=True)
        hits += ci.low <= truth <= ci.high
    return hits / datasets


@pytest.mark.slow
def test_the_interval_method_covers_known_truths():
    """The coverage study that chose :data:`paper_repro.metrics.stats.METHOD` (its table is in
    the module docstring): its 95 % intervals hold the mean of a normal and of an exponential,
    and the median of an exponential, in 0.95 +- 0.05 of 300 data sets; the basic interval,
    on the skewed median, does not."""
    normal, exponential = (lambda r, n: r.normal(0.0, 1.0, n)), (lambda r, n: r.exponential(1.0, n))
    truths = {"normal mean": (normal, np.mean, 0.0), "exponential mean": (exponential, np.mean, 1.0),
              "exponential median": (exponential, np.median, np.log(2.0))}
    for name, case in truths.items():
        coverage = _coverage(stats.METHOD, *case)
        assert abs(coverage - 0.95) <= 0.05, (name, coverage)
    assert _coverage("basic", *truths["exponential median"]) < 0.90


def test_bootstrap_point_set_metrics():
    rng = np.random.default_rng(8)

    def intervals(n):
        d = M.point_set_distances(_clouds(rng, n), _clouds(rng, n))
        return d, M.bootstrap_point_set_metrics(d, n_boot=200)

    d, small = intervals(10)
    _, large = intervals(40)
    est = M.point_set_metrics(None, distances=d)
    for name in ("mmd_cd", "cov_cd", "one_nna_cd"):
        assert small[name].estimate == pytest.approx(est[name])
        assert small[name].low <= small[name].estimate <= small[name].high
        assert small[name].low < small[name].high
    assert large["one_nna_cd"].std < small["one_nna_cd"].std
    assert large["cov_cd"].std < small["cov_cd"].std


def test_bootstrap_one_nna_ignores_duplicates():
    # Generated == reference copies, resampled with the same indices, each shape drawn twice:
    # a set's other draw must not count as its neighbour, so accuracy stays 0 (counting it
    # would make every set vote for its own label: accuracy 1).
    rng = np.random.default_rng(9)
    x = _clouds(rng, 8)
    d = M.point_set_distances(x, x.copy())
    idx = np.repeat(np.arange(8), 2)
    nna = sets._one_nna(d.gen_ref, d.gen_gen, d.ref_ref, idx, idx)
    assert nna["accuracy"] == 0.0
    # I.i.d. sets: replicates stay near 1 / 2 instead of drifting up to 1 with the duplicates
    # (which would leave every replicate above the estimate, and the interval above 0.75).
    d = M.point_set_distances(_clouds(rng, 20), _clouds(rng, 20))
    ci = M.bootstrap_point_set_metrics(d, n_boot=200)["one_nna_cd"]
    assert ci.low < ci.estimate < ci.high < 0.75


# ---- spectral fidelity ------------------------------------------------------------------


def _wave(r: int, k: int, amplitude: float = 1.0) -> np.ndarray:
    x = grid_points(r)[:, 0].reshape(r, r, r)
    return amplitude * np.cos(2 * np.pi * k * (x + 0.5))


def test_spectral_fidelity_known_modes():
    r = 16
    low, high = _wave(r, 2), _wave(r, 6, 0.5)
    out = M.spectral_fidelity(low + high, low + high, cutoff=4)
    assert out["mean_relative_error"] == 0.0 and out["high_energy_ratio"] == 1.0
    # A cosine of amplitude a carries energy a^2 / 2: 0.125 above the cutoff.
    assert out["high_energy_data"] == pytest.approx(0.125)
    assert list(out["band_k"]) == list(range(5, r // 2 + 1))  # up to the Nyquist mode
    every = M.spectral_fidelity(low + high, low + high, cutoff=4, max_k=np.inf)
    assert list(every["band_k"]) == list(range(5, len(out["k"])))
    assert np.isnan(out["relative_error"][0])  # shell 5: no energy in the data
    # Twice the high-frequency amplitude: four times the energy in shell 6 and above.
    gen = torch.tensor(np.stack([low + 2 * high, low + 2 * high]))
    out = M.spectral_fidelity(gen, low + high, cutoff=4)
    assert out["relative_error"][list(out["band_k"]).index(6)] == pytest.approx(3.0)
    assert out["mean_relative_error"] == pytest.approx(3.0) and out["max_relative_error"] == pytest.approx(3.0)
    # Power beyond the Nyquist mode (a corner mode, |k| = sqrt(3) * 8 ~ 13.9 at 16^3) is left out.
    x, y, z = (grid_points(r)[:, i].reshape(r, r, r) + 0.5 for i in range(3))
    corner = np.sin(2 * np.pi * 8 * x) * np.sin(2 * np.pi * 8 * y) * np.sin(2 * np.pi * 8 * z)  # +-1 at the cells
    data, louder = low + high + 0.01 * corner, low + high + 0.02 * corner
    assert M.spectral_fidelity(louder, data, cutoff=4)["max_relative_error"] == pytest.approx(0.0, abs=1e-9)
    assert M.spectral_fidelity(louder, data, cutoff=4, max_k=np.inf)["max_relative_error"] == pytest.approx(3.0)
    assert out["high_energy_ratio"] == pytest.approx(4.0)
    assert out["power_generated"].shape == out["k"].shape == out["power_data"].shape


# ---- Eikonal error ----------------------------------------------------------------------


def test_eikonal_error_sphere():
    r = 32
    sdf = (0.3 - np.linalg.norm(grid_points(r), axis=1)).reshape(r, r, r)  # positive inside
    assert M.eikonal_error(sdf) < 0.01
    assert M.eikonal_error(2 * sdf, band=4 / r) == pytest.approx(1.0, abs=0.02)
    batch = M.eikonal_error(torch.tensor(np.stack([sdf, 2 * sdf])), band=4 / r)
    assert batch.shape == (2,) and batch[0] < 0.01
    assert np.isnan(M.eikonal_error(np.ones((r, r, r))))  # no surface in the band


# ---- mesh quality -----------------------------------------------------------------------


def test_largest_piece_share_is_the_area_ratio():
    big = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    small = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    small.apply_translation([5.0, 0.0, 0.0])
    two = trimesh.util.concatenate([big, small])
    share = M.largest_piece_share(two)
    assert share == pytest.approx(big.area / (big.area + small.area), rel=1e-12)
    assert share == pytest.approx(0.8, rel=1e-12)  # same tessellation: area ratio 1 : 1/4
    assert M.largest_piece_share((two.vertices, two.faces)) == pytest.approx(share)
    assert M.largest_piece_share(big) == 1.0
    assert M.largest_piece_share((np.zeros((0, 3)), np.zeros((0, 3), dtype=int))) == 0.0  # rule: empty -> 0


def test_largest_piece_share_of_extracted_spheres():
    # Two spheres of radii 0.2 and 0.1 far apart, through marching cubes: share ~ 0.2^2 / (0.2^2 + 0.1^2).
    r = 48
    sdf = np.maximum(sphere_sdf(r, 0.2, (-0.25, 0.0, 0.0)), sphere_sdf(r, 0.1, (0.3, 0.0, 0.0)))
    mesh = field_to_mesh(sdf, components="all")
    assert M.largest_piece_share(mesh) == pytest.approx(0.8, abs=0.02)
    assert M.largest_piece_share(field_to_mesh(sphere_sdf(r, 0.2))) == 1.0


def test_mesh_quality():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    a = trimesh.creation.box()
    b = trimesh.creation.box()
    b.apply_translation([3.0, 0.0, 0.0])
    two = trimesh.util.concatenate([a, b])
    open_box = trimesh.creation.box()
    open_box.update_faces(np.arange(len(open_box.faces)) != 0)
    empty = (np.zeros((0, 3)), np.zeros((0, 3), dtype=int))
    q = M.mesh_quality([sphere, (two.vertices, two.faces), open_box, empty])
    assert list(q["watertight"]) == [True, True, False, False]
    assert list(q["components"]) == [1, 2, 1, 0]
    assert q["watertight_fraction"] == 0.5
    assert q["mean_components"] == pytest.approx(1.0)
    assert q["single_component_fraction"] == 0.5 and q["empty_fraction"] == 0.25
    np.testing.assert_allclose(q["largest_piece_share"], [1.0, 0.5, 1.0, 0.0])
