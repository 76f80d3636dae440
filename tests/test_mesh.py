"""Marching cubes on analytic fields: volume, outward faces, world coordinates; voxel cubes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from conftest import box_sdf, sphere_sdf
from paper_repro.mesh import (
    MESH_FORMATS,
    EmptySurfaceError,
    decimate_mesh,
    export_mesh,
    field_to_mesh,
    largest_component,
    voxels_to_mesh,
)

R = 40
CENTRE = np.array([0.05, -0.1, 0.02])  # off-centre on every axis: catches axis-order mix-ups


def outward_fraction(mesh, centre):
    return float(np.mean(np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles_center - centre) > 0))


@pytest.mark.parametrize("smooth", ["none", "taubin"])
def test_sphere_round_trip(smooth):
    mesh = field_to_mesh(sphere_sdf(R, 0.3, CENTRE), smooth=smooth)
    assert mesh.is_watertight
    assert mesh.volume > 0  # signed: outward winding
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * 0.3**3, rel=0.02)
    assert outward_fraction(mesh, CENTRE) > 0.99
    radii = np.linalg.norm(mesh.vertices - CENTRE, axis=1)  # world coordinates, not indices
    assert radii.mean() == pytest.approx(0.3, abs=0.003)
    assert radii.std() < 0.005
    np.testing.assert_allclose(mesh.vertices.mean(axis=0), CENTRE, atol=0.005)


def test_box_round_trip():
    half = np.array([0.3, 0.2, 0.25])
    mesh = field_to_mesh(box_sdf(R, half, CENTRE))
    assert mesh.volume == pytest.approx(np.prod(2 * half), rel=0.02)
    assert outward_fraction(mesh, CENTRE) > 0.99
    np.testing.assert_allclose(mesh.bounds, [CENTRE - half, CENTRE + half], atol=0.5 / R)


def test_scaled_field_gives_the_same_surface():
    """The generators' tanh-scaled SDF clip(sdf / t, -1, 1) has the same zero level set."""
    sdf = sphere_sdf(R, 0.3, CENTRE)
    a = field_to_mesh(sdf, smooth="none")
    b = field_to_mesh(np.clip(sdf / 0.1, -1, 1).astype(np.float32), smooth="none")
    assert b.volume == pytest.approx(a.volume, rel=1e-3)


def test_taubin_keeps_volume_laplacian_shrinks():
    base = field_to_mesh(sphere_sdf(R, 0.3, CENTRE), smooth="none").volume
    taubin = field_to_mesh(sphere_sdf(R, 0.3, CENTRE), smooth="taubin", smooth_steps=10).volume
    laplace = field_to_mesh(sphere_sdf(R, 0.3, CENTRE), smooth="laplacian", smooth_steps=10).volume
    assert abs(taubin / base - 1) < 0.01
    assert laplace < taubin


def test_solid_touching_the_grid_is_closed():
    field = np.broadcast_to(np.linspace(-1, 1, 16)[:, None, None], (16, 16, 16))  # x > 0 solid
    mesh = field_to_mesh(field, smooth="none")
    assert mesh.is_watertight and mesh.volume > 0
    assert mesh.bounds[1].max() <= 0.5 + 1 / 16  # capped within half a cell of the cube
    open_mesh = field_to_mesh(field, smooth="none", close_boundary=False)
    assert not open_mesh.is_watertight


@pytest.mark.parametrize("value", [-1.0, 1.0, np.nan])
def test_field_without_surface_is_a_clear_error(value):
    field = np.full((8, 8, 8), value, dtype=np.float32)
    with pytest.raises(EmptySurfaceError, match="no surface"):
        field_to_mesh(field)
    empty = field_to_mesh(field, allow_empty=True)
    assert empty.metadata["empty"] and len(empty.faces) == 0


def test_accepts_tensors_with_batch_and_channel_axes():
    torch = pytest.importorskip("torch")
    field = torch.from_numpy(sphere_sdf(R, 0.3, CENTRE).astype(np.float32))[None, None]
    assert field_to_mesh(field).volume > 0
    with pytest.raises(ValueError, match="cubic"):
        field_to_mesh(np.zeros((4, 4, 5)))


def test_largest_component():
    two = np.maximum(sphere_sdf(R, 0.2, (-0.2, 0, 0)), sphere_sdf(R, 0.1, (0.3, 0, 0)))
    kept = field_to_mesh(two, components="largest")
    both = field_to_mesh(two)
    assert kept.volume == pytest.approx(4 / 3 * np.pi * 0.2**3, rel=0.03)
    assert both.volume == pytest.approx(4 / 3 * np.pi * (0.2**3 + 0.1**3), rel=0.03)
    assert largest_component(kept).faces.shape == kept.faces.shape


def test_voxel_cubes_volume_and_orientation():
    rng = np.random.default_rng(0)
    occupancy = rng.random((16, 16, 16)) * (rng.random((16, 16, 16)) > 0.6)  # sigmoid-like values
    mesh = voxels_to_mesh(occupancy)
    filled = int((occupancy > 0.5).sum())
    assert mesh.volume == pytest.approx(filled / 16**3, rel=1e-9)
    assert mesh.metadata["flat_shading"]


def test_voxel_block_is_closed_and_in_world_coordinates():
    occupancy = np.zeros((8, 8, 8), dtype=bool)
    occupancy[0, 2:4, 5] = True  # cells x in [-0.5, -0.375], y in [-0.25, 0], z in [0.125, 0.25]
    mesh = voxels_to_mesh(occupancy)
    assert mesh.is_watertight and mesh.volume == pytest.approx(2 / 8**3)
    np.testing.assert_allclose(mesh.bounds, [[-0.5, -0.25, 0.125], [-0.375, 0.0, 0.25]])
    assert outward_fraction(mesh, mesh.bounds.mean(axis=0)) == 1.0
    with pytest.raises(EmptySurfaceError):
        voxels_to_mesh(np.zeros((8, 8, 8)))


@pytest.mark.parametrize("fmt", MESH_FORMATS)
def test_export_round_trip(tmp_path, fmt):
    mesh = field_to_mesh(sphere_sdf(16, 0.3, CENTRE))
    path = export_mesh(mesh, tmp_path / f"sphere.{fmt}")
    back = trimesh.load(path, force="mesh")
    assert back.volume == pytest.approx(mesh.volume, rel=1e-3)
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically, nothing left behind
    with pytest.raises(ValueError, match="unknown mesh format"):
        export_mesh(mesh, tmp_path / "sphere.xyz")


def test_decimation():
    pytest.importorskip("fast_simplification", reason="decimation needs the fast-simplification package")
    mesh = field_to_mesh(sphere_sdf(R, 0.3, CENTRE))
    small = decimate_mesh(mesh.copy(), 0.25)
    assert len(small.faces) < 0.35 * len(mesh.faces)
    assert small.volume == pytest.approx(mesh.volume, rel=0.03)


def test_decimation_without_its_package_says_what_to_install():
    try:
        import fast_simplification  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install fast-simplification"):
            field_to_mesh(sphere_sdf(16, 0.3, CENTRE), decimate=0.5)
    else:
        pytest.skip("fast-simplification is installed; the missing-package message cannot be shown")
