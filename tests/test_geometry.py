"""Tests of paper_repro.geometry (mesh_io, winding, clip, sdf, scaling): meshes -> normalized cube
-> signed distance fields (Eq. 1).

Analytic shapes (sphere, box, torus) check distances and signs; soups of overlapping boxes
check that hidden faces are clipped, against the exact SDF of the union of the boxes; the real
meshes of assets/meshes check soups, holes and several shells; a marching-cubes
round trip checks the grid convention; small bad files check every load error.
"""

from __future__ import annotations

import itertools

import igl
import numpy as np
import pytest
import trimesh
from skimage.measure import marching_cubes

from paper_repro import geometry as geo
from paper_repro.data import make_shape
from paper_repro.geometry.soup import _Soup
from paper_repro.geometry.triangles import _near_points
from paper_repro.grid import cell_centres, grid_origin, grid_points, voxel_size
from paper_repro.paths import MESHES_DIR

R = 32  # grids here are small: these tests share two CPU cores


# --------------------------------------------------------------------------------------------
# References
# --------------------------------------------------------------------------------------------


def union_of_boxes_sdf(boxes: list[tuple[np.ndarray, np.ndarray]], points: np.ndarray) -> np.ndarray:
    """Exact SDF (positive inside) of a union of axis-aligned boxes ``[(lo, hi), ...]``.

    The max of the boxes' SDFs is exact only outside; inside the union the distance to its
    boundary is the distance to its complement, which is not a simple function of the boxes'
    SDFs (a point deep in the overlap of two boxes is far from either box's faces there). So:
    the planes of all box faces cut space into cells, each entirely inside or outside the union
    (plus an outer shell of cells, one unit thick, standing for infinity). Outside, the distance
    is the distance to the nearest inside cell; inside, to the nearest outside cell. Both are
    exact distances to unions of closed boxes.
    """
    lo = np.array([b[0] for b in boxes], dtype=float)
    hi = np.array([b[1] for b in boxes], dtype=float)
    planes = [np.unique(np.r_[lo[:, k], hi[:, k], lo[:, k].min() - 1, hi[:, k].max() + 1]) for k in range(3)]
    cell_lo, cell_hi, cell_in = [], [], []
    for i, j, k in itertools.product(*(range(len(p) - 1) for p in planes)):
        a = np.array([planes[0][i], planes[1][j], planes[2][k]])
        b = np.array([planes[0][i + 1], planes[1][j + 1], planes[2][k + 1]])
        mid = (a + b) / 2
        cell_lo.append(a)
        cell_hi.append(b)
        cell_in.append(bool(np.any(np.all((mid > lo) & (mid < hi), axis=1))))
    cell_lo, cell_hi, cell_in = np.array(cell_lo), np.array(cell_hi), np.array(cell_in)

    def distance_to_cells(p, a, b):
        gap = np.maximum(np.maximum(a[None] - p[:, None], p[:, None] - b[None]), 0.0)
        return np.sqrt((gap ** 2).sum(axis=2)).min(axis=1)

    p = np.asarray(points, dtype=float)
    inside = np.any(np.all((p[:, None] > lo[None]) & (p[:, None] < hi[None]), axis=2), axis=1)
    out = np.empty(len(p))
    out[inside] = distance_to_cells(p[inside], cell_lo[~cell_in], cell_hi[~cell_in])
    out[~inside] = -distance_to_cells(p[~inside], lo, hi)  # outside: the nearest box is the union's
    return out


def boxes_soup(boxes) -> tuple[np.ndarray, np.ndarray]:
    """The boxes as one triangle soup, concatenated without a boolean union."""
    meshes = [trimesh.creation.box(bounds=np.array([a, b])) for a, b in boxes]
    v = np.concatenate([m.vertices for m in meshes])
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    f = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])
    return v, f


#: A chair-like soup: seat, two legs through it, a back overlapping the seat, a thin slab
#: overlapping a leg by less than a voxel, a leg flush with the seat (coplanar faces), and a
#: box nested in the seat (all its faces hidden).
SOUP_BOXES = [
    (np.array([-0.30, 0.00, -0.30]), np.array([0.30, 0.08, 0.30])),  # seat
    (np.array([-0.28, -0.40, -0.28]), np.array([-0.20, 0.05, -0.20])),  # leg into the seat
    (np.array([0.20, -0.40, -0.28]), np.array([0.28, 0.08, -0.20])),  # leg flush with the top
    (np.array([-0.30, 0.04, 0.22]), np.array([0.30, 0.45, 0.30])),  # back overlapping the seat
    (np.array([0.19, -0.30, -0.30]), np.array([0.205, -0.10, -0.18])),  # sliver overlapping a leg
    (np.array([-0.10, 0.02, -0.10]), np.array([0.10, 0.06, 0.10])),  # hidden inside the seat
]


def rotation(seed: int = 3) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.fixture(scope="module")
def testdata():
    def load(name):
        v, f = geo.load_mesh(MESHES_DIR / name)
        return geo.normalize_mesh(v)[0], f

    return load


# --------------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("empty.obj", "", "no faces"),
        ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
        ("lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n", "not a triangle mesh"),
        ("index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "cannot read|out of range"),
        ("nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n", "NaN or infinite"),
        ("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n", "NaN or infinite"),
        ("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n", "degenerate"),
        ("garbage.stl", "\x00\x01 not a mesh \xff" * 20, "cannot read|no faces|not a triangle"),
    ],
)
def test_load_mesh_reports_bad_files(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(geo.MeshError, match=message) as info:
        geo.load_mesh(path)
    assert str(path) in str(info.value)


def test_load_mesh_missing_file(tmp_path):
    with pytest.raises(geo.MeshError, match="no such file"):
        geo.load_mesh(tmp_path / "absent.obj")


def test_load_mesh_reads_a_scene_and_drops_degenerate_faces(tmp_path):
    path = tmp_path / "two.obj"
    path.write_text("o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 1 2\no b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 4 5 6\n")
    v, f = geo.load_mesh(path)
    assert v.dtype == np.float64 and f.dtype == np.int64 and v.shape[1] == 3
    assert len(f) == 2  # the zero-area face is gone, both objects are kept


def test_validate_mesh_checks_arrays():
    v = np.eye(3)
    with pytest.raises(geo.MeshError, match="out of range"):
        geo.validate_mesh(v, [[0, 1, 3]], name="x")
    with pytest.raises(geo.MeshError, match="not a triangle mesh"):
        geo.validate_mesh(np.eye(4, 3), [[0, 1, 2, 3]])
    with pytest.raises(geo.MeshError, match="no faces"):
        geo.validate_mesh(v, np.zeros((0, 3), dtype=int))
    with pytest.raises(geo.MeshError, match="integers"):
        geo.validate_mesh(v, [[0.0, 1.0, 2.0]])
    with pytest.raises(geo.MeshError, match="<mesh 7>: .*NaN"):
        geo.validate_mesh([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]], [[0, 1, 2]], name="<mesh 7>")


# --------------------------------------------------------------------------------------------
# Normalization and scaling
# --------------------------------------------------------------------------------------------


def test_normalize_mesh_fills_the_cube():
    v = np.random.default_rng(0).normal(size=(100, 3)) * [3, 1, 0.5] + [10, -2, 5]
    out, norm = geo.normalize_mesh(v)
    lo, hi = out.min(axis=0), out.max(axis=0)
    assert np.allclose((lo + hi) / 2, 0, atol=1e-12)
    assert np.isclose((hi - lo).max(), 0.9)
    assert np.allclose(norm.invert(norm.apply(v)), v)
    assert geo.Normalization.from_dict(norm.to_dict()) == norm
    assert np.isclose(np.ptp(geo.normalize_mesh(v, padding=0.0)[0], axis=0).max(), 1.0)
    with pytest.raises(ValueError):
        geo.normalize_mesh(v, padding=0.5)


def test_scale_sdf_round_trip():
    sdf = np.linspace(-0.5, 0.5, 101)
    field = geo.scale_sdf(sdf, 0.1)
    assert field.dtype == np.float32 and field.min() == -1 and field.max() == 1
    near = np.abs(sdf) < 0.1
    assert np.allclose(geo.unscale_sdf(field, 0.1)[near], sdf[near], atol=1e-7)
    assert np.all(np.sign(field) == np.sign(sdf))


# --------------------------------------------------------------------------------------------
# Analytic shapes
# --------------------------------------------------------------------------------------------


def test_sphere_matches_analytic_sdf():
    radius = 0.4
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    sdf = geo.mesh_to_sdf(mesh.vertices, mesh.faces, R)
    assert sdf.shape == (R, R, R) and sdf.dtype == np.float32
    exact = radius - np.linalg.norm(grid_points(R), axis=1).reshape(R, R, R)
    # The vertices lie on the sphere and a face's plane at most this much inside it: the
    # tessellation error, which bounds the difference of the two fields everywhere.
    tess = radius - np.abs(np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles[:, 0])).min()
    assert 0 < tess < 2e-3
    assert np.abs(sdf - exact).max() <= tess + 1e-6
    far = np.abs(exact) > tess
    assert np.all((sdf[far] > 0) == (exact[far] > 0))


def test_box_is_exact():
    lo, hi = np.array([-0.3, -0.2, -0.35]), np.array([0.25, 0.3, 0.1])
    v, f = boxes_soup([(lo, hi)])
    sdf = geo.mesh_to_sdf(v, f, R).ravel()
    assert np.abs(sdf - union_of_boxes_sdf([(lo, hi)], grid_points(R))).max() < 1e-6


def test_torus_matches_analytic_sdf():
    major, minor = 0.3, 0.1
    mesh = trimesh.creation.torus(major, minor, major_sections=64, minor_sections=32)
    sdf = geo.mesh_to_sdf(mesh.vertices, mesh.faces, R).ravel()

    def exact(p):
        return minor - np.hypot(np.hypot(p[:, 0], p[:, 1]) - major, p[:, 2])

    samples, _ = trimesh.sample.sample_surface_even(mesh, 20000, seed=0)
    tess = np.abs(exact(samples)).max() * 1.5  # how far the faces stray from the torus
    assert tess < 3e-3
    e = exact(grid_points(R))
    assert np.abs(sdf - e).max() <= tess
    far = np.abs(e) > tess
    assert np.all((sdf[far] > 0) == (e[far] > 0))


# --------------------------------------------------------------------------------------------
# Soups with hidden faces
# --------------------------------------------------------------------------------------------


def test_overlapping_boxes_match_the_exact_union():
    """Eq. 1 on a soup: within 1/(4R) of the union's SDF is the acceptance; it is exact."""
    v, f = boxes_soup(SOUP_BOXES)
    p = grid_points(R)
    exact = union_of_boxes_sdf(SOUP_BOXES, p)
    ours = geo.mesh_to_sdf(v, f, R).ravel()
    assert np.abs(ours - exact).max() < 1e-5 < voxel_size(R) / 4
    every_face = geo.mesh_to_sdf(v, f, R, clip_hidden=False).ravel()
    assert np.abs(every_face - exact).max() > voxel_size(R)  # hidden faces do matter here


def test_rotated_soup_matches_the_exact_union():
    """The same soup turned to a generic orientation: no face is aligned with the grid."""
    rot = rotation()
    v, f = boxes_soup(SOUP_BOXES)
    p = grid_points(24)
    exact = union_of_boxes_sdf(SOUP_BOXES, p @ rot)  # p = rot^T-turned box frame
    ours = geo.mesh_to_sdf(v @ rot.T, f, 24).ravel()
    assert np.abs(ours - exact).max() < 1e-5


def libigl_reference(v, f, r=R):
    """Grid points ``(r^3, 3)``, libigl's unsigned distance and exact winding number there."""
    p = grid_points(r)
    return p, np.sqrt(igl.point_mesh_squared_distance(p, v, f)[0]), igl.winding_number(v, f, p)


def test_igl_winding_number_distance_is_not_eq1():
    """libigl 2.6.3's WINDING_NUMBER signed distance is (1 - 2w) d: wrong wherever w is not
    0 or 1, as inside the overlaps of a soup; ours is exact there."""
    v, f = boxes_soup(SOUP_BOXES)
    p, d, w = libigl_reference(v, f)
    s, _, _, _ = igl.signed_distance(p, v, f, igl.SIGNED_DISTANCE_TYPE_WINDING_NUMBER)
    assert np.allclose(s, (1 - 2 * w) * d, atol=1e-9)
    exact = union_of_boxes_sdf(SOUP_BOXES, p)
    assert np.abs(-s - exact).max() > 0.05  # more than 1.5 voxels off
    assert np.abs(geo.mesh_to_sdf(v, f, R).ravel() - exact).max() < 1e-5


#: Overlapping boxes with no two faces in one plane (coincident faces that both bound the
#: solid, like a leg flush with a seat, are both kept, which would count their area twice).
GENERIC_BOXES = [
    (np.array([-0.30, 0.00, -0.30]), np.array([0.30, 0.08, 0.30])),
    (np.array([-0.28, -0.40, -0.28]), np.array([-0.20, 0.05, -0.20])),
    (np.array([0.20, -0.40, -0.27]), np.array([0.27, 0.11, -0.21])),
    (np.array([-0.32, 0.04, 0.22]), np.array([0.31, 0.45, 0.29])),
    (np.array([0.19, -0.30, -0.31]), np.array([0.205, -0.10, -0.18])),
    (np.array([-0.10, 0.02, -0.10]), np.array([0.10, 0.06, 0.10])),
]


def test_clip_to_boundary_keeps_exactly_the_union_surface():
    rot = rotation(5)
    v, f = boxes_soup(GENERIC_BOXES)
    cv, cf = geo.clip_to_boundary(v @ rot.T, f)
    kept_area = trimesh.Trimesh(cv, cf, process=False).area
    # Area of the union's boundary: the cell faces between an inside and an outside cell.
    lo = np.array([b[0] for b in GENERIC_BOXES])
    hi = np.array([b[1] for b in GENERIC_BOXES])
    planes = [np.unique(np.r_[lo[:, k], hi[:, k]]) for k in range(3)]
    mids = [np.r_[p[0] - 1, (p[1:] + p[:-1]) / 2, p[-1] + 1] for p in planes]
    grid = np.stack(np.meshgrid(*mids, indexing="ij"), axis=-1)
    inside = np.any(np.all((grid[..., None, :] > lo) & (grid[..., None, :] < hi), axis=-1), axis=-1)
    widths = [np.r_[0, np.diff(p), 0] for p in planes]
    area = 0.0
    for k in range(3):
        jump = np.diff(inside.astype(int), axis=k) != 0
        others = [widths[j] for j in range(3) if j != k]
        face_area = np.multiply.outer(*others)
        area += (jump * np.expand_dims(face_area, k)).sum()
    assert np.isclose(kept_area, area, rtol=1e-9)


def test_open_soup_with_hidden_faces():
    """An open soup (the box hidden in the seat lacks a face): the sides of the faces are then
    sampled, not propagated; the hidden faces are still all dropped."""
    v, f = boxes_soup(SOUP_BOXES)
    open_f = np.delete(f, len(f) - 2, axis=0)
    assert not _Soup(v, open_f).closed
    ours = geo.mesh_to_sdf(v, open_f, 24).ravel()
    assert np.abs(ours - union_of_boxes_sdf(SOUP_BOXES, grid_points(24))).max() < 1e-5


def test_inside_out_mesh_bounds_no_solid():
    mesh = trimesh.creation.box(extents=(0.5, 0.5, 0.5))
    with pytest.raises(geo.MeshError, match="no solid"):
        geo.mesh_to_sdf(mesh.vertices, mesh.faces[:, ::-1], 16)


# --------------------------------------------------------------------------------------------
# The real test meshes (assets/meshes/README.md)
# --------------------------------------------------------------------------------------------


def test_chair_soup_matches_its_union(testdata):
    v, f = testdata("chair_6boxes.obj")
    boxes = [tuple(c.bounds) for c in trimesh.Trimesh(v, f, process=False).split(only_watertight=False)]
    assert len(boxes) == 6
    ours = geo.mesh_to_sdf(v, f, R).ravel()
    assert np.abs(ours - union_of_boxes_sdf(boxes, grid_points(R))).max() < 1e-5


def test_watertight_spot_equals_plain_distance_and_winding_sign(testdata):
    v, f = testdata("spot.obj")
    p, d, w = libigl_reference(v, f)
    ours = geo.mesh_to_sdf(v, f, R).ravel()
    assert np.all((ours > 0) == (w > 0.5))
    assert np.abs(np.abs(ours) - d).max() < 1e-6  # no hidden faces: nothing clipped


def test_open_spot_with_holes(testdata):
    v, f = testdata("spot_holes.obj")
    p, d, w = libigl_reference(v, f)
    ours = geo.mesh_to_sdf(v, f, R).ravel()
    assert np.all((ours > 0) == (w > 0.5))
    assert (w > 0.9).sum() > 1000 and np.all(ours[w > 0.9] > 0) and np.all(ours[w < 0.1] < 0)
    # Clipping can only remove surface; near the holes it does, elsewhere nothing changes.
    assert np.all(np.abs(ours) >= d - 1e-6)
    assert np.mean(np.abs(np.abs(ours) - d) < 1e-6) > 0.99


def _table_2():
    """Procedural table 2 (generator seed 0), normalized as the dataset builder does."""
    shape = make_shape("table", 2, 0, resolution=32)
    v, _ = geo.normalize_mesh(shape.vertices, padding=0.05)
    return v, shape.faces


@pytest.mark.parametrize("case", ["counter.stl", "table 2"])
def test_hidden_face_distances_equal_the_whole_clip(testdata, case):
    """Where a hidden face is nearest, the value is the distance to the boundary: the same as
    to every face of the whole soup clipped (``clip_to_boundary``, no bounds, no face
    selection). counter.stl: six closed shells that overlap a little (w = 2 in thin slabs).
    Procedural table 2 at 32^3: an earlier clipping in boxes around clusters of points kept a
    hidden sliver there and measured 4 values up to 0.016 too near."""
    v, f, r = (*testdata(case), 48) if case.endswith(".stl") else (*_table_2(), 32)
    p = grid_points(r)
    ours = geo.mesh_to_sdf(v, f, r).ravel()
    d = np.sqrt(igl.point_mesh_squared_distance(p, v, f)[0])
    changed = np.flatnonzero(np.abs(np.abs(ours) - d) > 1e-6)
    assert np.all(np.abs(ours) >= d - 1e-6) and 0 < len(changed) < 2000
    some = np.r_[changed, np.random.default_rng(0).choice(len(p), 3000, replace=False)]
    assert np.all((ours[some] > 0) == (igl.winding_number(v, f, p[some]) > 0.5))
    bv, bf = geo.clip_to_boundary(v, f, voxel_size(r) / 16)
    whole = np.sqrt(igl.point_mesh_squared_distance(p[changed], bv, bf)[0])
    assert np.abs(np.abs(ours[changed]) - whole).max() < 1e-6


def test_near_points_keeps_every_triangle_within_a_bound():
    """The faces clipped for the uncertified points: every triangle that comes within a point's
    bound (exact point-triangle distance) is kept, over bounds that span 3 groups and more."""
    rng = np.random.default_rng(4)
    centre = rng.uniform(-0.5, 0.5, (400, 1, 3))
    tri = centre + rng.normal(0, 0.03, (400, 3, 3)) * rng.uniform(0.1, 3, (400, 1, 1))
    pts = rng.uniform(-0.5, 0.5, (40, 3))
    bound = 0.2 * 2.0 ** -rng.uniform(0, 9, 40)
    keep = _near_points(tri, pts, bound)
    face = np.array([[0, 1, 2]])
    dist = np.array([np.sqrt(igl.point_mesh_squared_distance(pts, t, face)[0]) for t in tri])  # (400, 40)
    within = (dist <= bound).any(axis=1)
    assert within.sum() > 10 and np.all(keep[within])
    assert keep.mean() < 0.9  # a selection, not everything


# --------------------------------------------------------------------------------------------
# Winding-number modes, explicit points, the grid convention
# --------------------------------------------------------------------------------------------


def test_sign_modes_and_points_agree(testdata):
    v, f = testdata("chair_6boxes.obj")
    r = 20
    auto = geo.mesh_to_sdf(v, f, r)
    for sign in ("fast", "exact"):
        assert np.array_equal(geo.mesh_to_sdf(v, f, r, sign=sign), auto)
    at_points = geo.mesh_to_sdf(v, f, r, points=grid_points(r))
    assert at_points.shape == (r ** 3,) and np.abs(at_points - auto.ravel()).max() < 1e-7
    q = np.random.default_rng(1).uniform(-0.5, 0.5, (500, 3))
    assert np.abs(geo.winding_number(v, f, q) - geo.winding_number(v, f, q, method="exact")).max() < 1e-6


def test_grid_axes_are_x_y_z():
    # A box long in x, short in z: the field's axis 0 must see the long side.
    v, f = boxes_soup([(np.array([-0.4, -0.1, -0.05]), np.array([0.4, 0.1, 0.05]))])
    sdf = geo.mesh_to_sdf(v, f, R)
    inside = np.argwhere(sdf > 0)
    extent = inside.max(axis=0) - inside.min(axis=0)
    assert extent[0] > extent[1] > extent[2]
    x = cell_centres(R)[inside[:, 0]]
    assert np.abs(x).max() < 0.4


@pytest.mark.parametrize("shape, tolerance", [("sphere", 0.05), ("box", 0.3)])
def test_marching_cubes_round_trip(shape, tolerance):
    """mesh -> SDF -> marching cubes gives the mesh back, facing outward, of the same volume.

    skimage orders each triangle so that its normal points toward increasing field values,
    i.e. inward for our positive-inside field: reversing the faces makes them face outward.
    """
    if shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.35)
    else:
        mesh = trimesh.creation.box(extents=(0.6, 0.45, 0.5))
        mesh.apply_transform(trimesh.transformations.rotation_matrix(0.4, [1, 2, 3]))
    r = 40
    sdf = geo.mesh_to_sdf(mesh.vertices, mesh.faces, r)
    verts, faces, _, _ = marching_cubes(sdf, level=0.0, spacing=(voxel_size(r),) * 3)
    verts = verts + grid_origin(r)
    out = trimesh.Trimesh(verts, faces[:, ::-1], process=False)
    assert out.volume > 0 and trimesh.Trimesh(verts, faces, process=False).volume < 0
    assert abs(out.volume - mesh.volume) / mesh.volume < 0.02
    # every reconstructed vertex lies on the original surface, to a fraction of a voxel
    # (largest where marching cubes cuts the box's sharp edges)
    back = geo.mesh_to_sdf(mesh.vertices, mesh.faces, r, points=verts)
    assert np.abs(back).max() < tolerance * voxel_size(r)
