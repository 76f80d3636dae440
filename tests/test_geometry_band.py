"""Tests of the banded field of paper_repro.geometry.sdf (``mesh_to_sdf(..., band=...)``) and of
its guard against meshes that miss the grid.

A banded field must equal the exact one wherever ``|sdf| < band``, be clamped to ``+-band``
beyond with the same signs, on analytic shapes (a box and a sphere, whose exact SDFs are
known) and on a soup with hidden faces (chair_6boxes.obj, Eq. 1 clipping); ``band=None`` keeps
the values of the code before the banded path existed (pinned below).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from conftest import box_sdf, sphere_sdf

from paper_repro import geometry as geo
from paper_repro.grid import voxel_size
from paper_repro.paths import MESHES_DIR

R = 32


def spot_and_chair():
    for name in ("spot.obj", "chair_6boxes.obj"):
        v, f = geo.load_mesh(MESHES_DIR / name)
        yield name, geo.normalize_mesh(v)[0], f


def assert_banded(exact: np.ndarray, banded: np.ndarray, band: float) -> None:
    """``banded`` is ``exact`` within the band, ``+-band`` beyond, with the signs of ``exact``."""
    inside = np.abs(exact) < band
    assert inside.any() and (~inside).any()  # the test sees both parts
    assert np.abs(banded[inside] - exact[inside]).max() <= 1e-6
    assert np.all(np.abs(banded[~inside]) == np.float32(band))
    assert np.all((banded > 0) == (exact > 0))


@pytest.mark.parametrize("band", [0.25, 3 / 32, 0.5 / R])
def test_banded_box_is_exact_in_the_band_and_clamped_beyond(band):
    half = np.array([0.3, 0.2, 0.25])
    mesh = trimesh.creation.box(extents=2 * half)
    exact = geo.mesh_to_sdf(mesh.vertices, mesh.faces, R)
    assert np.abs(exact - box_sdf(R, half=tuple(half))).max() < 1e-6  # the reference is exact
    assert_banded(exact, geo.mesh_to_sdf(mesh.vertices, mesh.faces, R, band=band), band)


def test_banded_sphere_agrees_with_the_analytic_field():
    radius, band = 0.35, 0.1
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    banded = geo.mesh_to_sdf(mesh.vertices, mesh.faces, R, band=band)
    assert_banded(geo.mesh_to_sdf(mesh.vertices, mesh.faces, R), banded, band)
    analytic = sphere_sdf(R, radius)
    tess = 2e-3  # the icosphere's faces lie at most this far inside the sphere
    near = np.abs(analytic) < band - tess
    assert np.abs(banded[near] - analytic[near]).max() < tess
    assert np.all(np.abs(banded[np.abs(analytic) > band + tess]) == np.float32(band))


@pytest.mark.parametrize("band", [0.25, 3 / 32])
def test_banded_soup_keeps_eq1(band):
    """chair_6boxes.obj is a soup of six overlapping boxes: inside the band the clipped (Eq. 1)
    distances are kept, hidden faces and all, including where clipping moved a value."""
    v, f = geo.load_mesh(MESHES_DIR / "chair_6boxes.obj")
    v = geo.normalize_mesh(v)[0]
    exact = geo.mesh_to_sdf(v, f, R)
    every_face = geo.mesh_to_sdf(v, f, R, clip_hidden=False)
    moved = (np.abs(exact - every_face) > 1e-6) & (np.abs(exact) < band)
    assert moved.any()  # the band covers points where the hidden faces matter
    assert_banded(exact, geo.mesh_to_sdf(v, f, R, band=band), band)


@pytest.mark.parametrize("band", [0.5 / R, 2 / R])
def test_banded_car_clips_only_within_the_band(band):
    """A procedural car: overlapping parts whose hidden faces are nearest up to ~1 voxel deep
    (boundary up to ~3 voxels away). Banded, clipping looks only within the band (uncertified
    cells at or beyond it are clamped unclipped), and the values are the exact field's within it."""
    from paper_repro.data import make_shape

    shape = make_shape("car", 1000, resolution=R)
    v = geo.normalize_mesh(shape.vertices)[0]
    exact = geo.mesh_to_sdf(v, shape.faces, R)
    moved = np.abs(exact - geo.mesh_to_sdf(v, shape.faces, R, clip_hidden=False)) > 1e-6
    assert (moved & (np.abs(exact) < band)).any() and (moved & (np.abs(exact) > band)).any()
    assert_banded(exact, geo.mesh_to_sdf(v, shape.faces, R, band=band), band)


def test_banded_open_soup():
    """spot_holes.obj is open: the sign is the fast winding number at every cell (no flood
    fill), the distance to the clipped soup only in the band."""
    v, f = geo.load_mesh(MESHES_DIR / "spot_holes.obj")
    v = geo.normalize_mesh(v)[0]
    r, band = 24, 3 / 32
    assert_banded(geo.mesh_to_sdf(v, f, r), geo.mesh_to_sdf(v, f, r, band=band), band)


#: ``mesh_to_sdf(normalize_mesh(v), f, 16)`` of the code before the banded path (git 54d1c39):
#: sum, sum of |.|, and the values at a few cells.
PINNED = {
    "spot.obj": (-709.5708975132147, 751.2371922785824,
                 [0.07567386, -0.17403366, -0.08582816, -0.0867841, -0.44849876]),
    "chair_6boxes.obj": (-771.7280798070133, 774.0342868603766,
                         [-0.02898869, -0.13613173, -0.12251884, -0.06914019, -0.36917579]),
}
PINNED_CELLS = [(8, 8, 8), (2, 3, 4), (5, 10, 7), (12, 6, 9), (0, 0, 0)]


def test_band_none_keeps_the_old_values():
    for name, v, f in spot_and_chair():
        field = geo.mesh_to_sdf(v, f, 16, band=None).astype(np.float64)
        total, total_abs, cells = PINNED[name]
        assert abs(field.sum() - total) < 1e-4 and abs(np.abs(field).sum() - total_abs) < 1e-4
        assert np.allclose([field[c] for c in PINNED_CELLS], cells, atol=1e-6, rtol=0)


def test_band_is_checked():
    mesh = trimesh.creation.box(extents=(0.5, 0.5, 0.5))
    for bad in (0.0, -0.1, np.inf):
        with pytest.raises(ValueError, match="band"):
            geo.mesh_to_sdf(mesh.vertices, mesh.faces, 8, band=bad)
    with pytest.raises(ValueError, match="points"):
        geo.mesh_to_sdf(mesh.vertices, mesh.faces, 8, band=0.1, points=np.zeros((3, 3)))


def test_mesh_off_the_grid_warns_or_raises():
    """A box in millimetres, not normalized: no face meets the unit cube."""
    mesh = trimesh.creation.box(extents=(200.0, 100.0, 50.0))
    mesh.apply_translation((150.0, 0.0, 0.0))
    with pytest.warns(UserWarning, match=r"extent \(50, -50, -25\) \.\. \(250, 50, 25\).*grid, extent \(-0.5"):
        field = geo.mesh_to_sdf(mesh.vertices, mesh.faces, 8)
    assert np.all(field < 0)  # what the warning is about: all outside
    with pytest.raises(geo.MeshError, match="does not meet the grid"):
        geo.mesh_to_sdf(mesh.vertices, mesh.faces, 8, strict=True)
    inside = trimesh.creation.box(extents=(0.5, 0.5, 0.5))
    with pytest.warns(UserWarning, match="does not meet"):  # explicit points far from it
        geo.mesh_to_sdf(inside.vertices, inside.faces, points=np.full((4, 3), 10.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert geo.mesh_to_sdf(inside.vertices, inside.faces, 8).max() > voxel_size(8)
