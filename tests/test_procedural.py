"""The procedural generator: deterministic, exactly mirror-symmetric, varied, sized, thin-parted."""

import subprocess
import sys
import hashlib

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from paper_repro.data import procedural
from paper_repro.config import CATEGORIES
from paper_repro.data.procedural import GENERATORS, VARIANTS, make_shape

N_VARIETY = 30


@pytest.fixture(scope="module")
def shapes():
    return {c: [make_shape(c, i) for i in range(N_VARIETY)] for c in CATEGORIES}


def _digest(shape) -> str:
    return hashlib.sha256(shape.vertices.tobytes() + shape.faces.tobytes()).hexdigest()


def test_registry_matches_categories():
    assert tuple(GENERATORS) == CATEGORIES == tuple(VARIANTS)
    with pytest.raises(ValueError, match="unknown procedural category"):
        make_shape("sofa", 0)
    with pytest.raises(ValueError, match="index"):
        make_shape("chair", -1)


@pytest.mark.parametrize("category", CATEGORIES)
def test_same_triple_gives_identical_arrays(category):
    a, b = make_shape(category, 7, seed=3), make_shape(category, 7, seed=3)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert (a.variant, a.params) == (b.variant, b.params)
    assert a.vertices.dtype == np.float64 and a.faces.dtype == np.int64
    assert a.vertices.shape[1] == 3 and a.faces.shape[1] == 3
    assert _digest(make_shape(category, 8, seed=3)) != _digest(a)
    assert _digest(make_shape(category, 7, seed=4)) != _digest(a)


def test_determinism_does_not_depend_on_python_hash_seed():
    code = (
        "import hashlib; from paper_repro.data.procedural import make_shape; "
        "s = make_shape('car', 5, seed=1); "
        "print(hashlib.sha256(s.vertices.tobytes() + s.faces.tobytes()).hexdigest())"
    )
    env = {"PYTHONHASHSEED": "12345", "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == _digest(make_shape("car", 5, seed=1))


@pytest.mark.parametrize("category", CATEGORIES)
def test_meshes_are_exactly_mirror_symmetric_about_x(shapes, category):
    for s in shapes[category]:
        mirrored = s.vertices * np.array([-1.0, 1.0, 1.0])
        dist, _ = cKDTree(s.vertices).query(mirrored)
        assert dist.max() <= 1e-9, (s.index, s.variant, dist.max())
        order = np.lexsort(s.vertices.T[::-1])
        order_m = np.lexsort(mirrored.T[::-1])
        np.testing.assert_allclose(s.vertices[order], mirrored[order_m], rtol=0, atol=1e-9)


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_part_is_closed_and_outward(shapes, category):
    for s in shapes[category][:10]:
        v, f = s.vertices, s.faces
        assert f.min() >= 0 and f.max() < len(v)
        tri = v[f]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        assert area.min() > 1e-10
        # Closed and consistently oriented: every directed edge has its reverse.
        edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        fwd = {tuple(e) for e in edges.tolist()}
        assert all((b, a) in fwd for a, b in fwd)
        volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
        assert volume > 0


@pytest.mark.parametrize("category", CATEGORIES)
def test_variants_cover_every_listed_kind(shapes, category):
    for aspect, kinds in VARIANTS[category].items():
        seen = set()
        for s in shapes[category]:
            value = s.params[aspect]
            seen.add(("arms" if value else "no_arms") if aspect == "arms" else value)
        assert seen == set(kinds), (aspect, seen)
    assert len({s.variant for s in shapes[category]}) >= 8


BOUNDS = {  # (min, max) in metres of the bounding box extent along x, y, z
    "chair": ((0.4, 0.75), (0.75, 1.15), (0.4, 0.75)),
    "table": ((0.55, 1.85), (0.4, 0.8), (0.35, 1.25)),
    "car": ((1.9, 2.5), (1.05, 2.0), (4.1, 5.9)),
}


@pytest.mark.parametrize("category", CATEGORIES)
def test_shapes_have_sensible_size_stand_on_the_floor_and_vary(shapes, category):
    extents = []
    for s in shapes[category]:
        lo, hi = s.vertices.min(0), s.vertices.max(0)
        ext = hi - lo
        for axis, (a, b) in enumerate(BOUNDS[category]):
            assert a <= ext[axis] <= b, (s.index, s.variant, axis, ext)
        assert lo[1] == 0.0  # on the floor y = 0
        extents.append(ext / ext.max())
    spread = np.std(extents, axis=0)
    assert spread.max() > 0.03  # proportions vary, not just scale


def _component_thickness(v, f):
    n = len(v)
    rows = np.concatenate([f[:, 0], f[:, 1]])
    cols = np.concatenate([f[:, 1], f[:, 2]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    k, labels = connected_components(graph, directed=False)
    out = []
    for c in range(k):
        p = v[labels == c]
        p = p - p.mean(0)
        axes = np.linalg.svd(p, full_matrices=False)[2]
        proj = p @ axes.T
        out.append(float((proj.max(0) - proj.min(0)).min()))
    return np.array(out)


@pytest.mark.parametrize("category", CATEGORIES)
def test_shapes_carry_thin_parts_of_one_to_three_voxels_at_64(shapes, category):
    voxel = 1.0 / 64 / 0.9  # one voxel at 64^3 as a fraction of the longest side (padding 0.05)
    for s in shapes[category][:10]:
        size = (s.vertices.max(0) - s.vertices.min(0)).max()
        assert 1.0 * voxel <= s.params["thin"] / size <= 3 * voxel, (s.index, s.params["thin"] / size / voxel)
        thick = _component_thickness(s.vertices, s.faces) / size
        thin_parts = np.sum((thick >= 0.8 * voxel) & (thick <= 3 * voxel))
        assert thin_parts >= 3, (s.index, s.variant, np.sort(thick)[:8] / voxel)


def test_shape_rng_is_stable():
    # The SHA-256 of the triple, not Python's salted hash(): the first draws are pinned, so a
    # change of the seeding (which would change every procedural dataset) is deliberate.
    assert procedural.shape_rng("chair", 0, 0).integers(1 << 30) == 521282536
    assert procedural.shape_rng("table", 3, 1).integers(1 << 30) == 870672207
    assert procedural.shape_rng("car", 5, 7).random() == 0.5955015489041041


@pytest.mark.parametrize("category", CATEGORIES)
@pytest.mark.parametrize("resolution", [32, 64])
def test_shapes_made_for_a_resolution_have_parts_the_grid_holds(category, resolution):
    # Same draws and layout as the nominal shape; only thicknesses grow, to >= MIN_PART_VOXELS.
    voxel = 1.0 / resolution / 0.9  # one voxel as a fraction of the longest side (padding 0.05)
    for i in range(10):
        nominal, made = make_shape(category, i), make_shape(category, i, resolution=resolution)
        assert made.variant == nominal.variant and made.params["parts"] == nominal.params["parts"]
        assert made.params["made_for_resolution"] == resolution and nominal.params["made_for_resolution"] is None
        size = made.params["size"]
        # params are stored rounded to 5 significant digits
        assert made.params["thin"] >= procedural.MIN_PART_VOXELS * voxel * size * (1 - 1e-4)
        assert made.params["thin"] == pytest.approx(max(nominal.params["thin"], procedural.min_thickness(resolution) * size), rel=1e-4)
        # Every part that could float free is at least ~MIN_PART_VOXELS thick (0.85 of it:
        # round parts are polygons inscribed in their circle). Parts inside others are exempt.
        asm, _, _ = BUILDERS[category](procedural.shape_rng(category, i, 0), procedural.min_thickness(resolution))
        for (v, f), name in zip(asm.parts, asm.names):
            if name.rsplit("_", 1)[0] not in EMBEDDED and name not in EMBEDDED:
                t = _component_thickness(v, f).min() / size / voxel
                assert t >= 0.85 * procedural.MIN_PART_VOXELS, (category, i, name, t)


#: Parts that lie inside or against a larger part (a grid cannot lose them as a separate piece).
EMBEDDED = {"caster_stem", "disc", "hub", "spoke", "bed_floor", "upper_body", "front_body", "tyre", "spare_cover", "mirror", "axle", "floor",
            "bed_wall", "tailgate", "wing_strut"}  # the last four: attached along their length, or short
BUILDERS = procedural.BUILDERS


def test_min_thickness():
    assert procedural.min_thickness(None) == 0.0
    assert procedural.min_thickness(32) == pytest.approx(2 * procedural.min_thickness(64))
