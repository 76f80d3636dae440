"""Geometry diagnostics: the Eikonal check's gradient, the naive ray-parity sign, and the
sign comparison of Sec. 3's figure, on analytic shapes and a real open mesh."""

from __future__ import annotations

import numpy as np
import trimesh

from conftest import sphere_sdf
from paper_repro.geometry import gradient_norm, ray_parity_inside, sign_comparison
from paper_repro.grid import grid_points
from paper_repro.paths import MESHES_DIR

R = 16


def test_gradient_norm_of_exact_distance_is_one_off_the_centre():
    g = gradient_norm(sphere_sdf(32, 0.3))
    r = np.linalg.norm(grid_points(32), axis=1).reshape((32,) * 3)
    interior = (r > 0.15) & (r < 0.4)  # away from the kink at the centre and from the border
    assert np.allclose(g[interior], 1.0, atol=0.02)


def test_ray_parity_is_exact_on_a_closed_mesh_and_wrong_behind_a_hole():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.35)
    truth = sphere_sdf(R, 0.35) > 0
    for axis in range(3):
        inside = ray_parity_inside(sphere.vertices, sphere.faces, R, axis=axis)
        assert inside.shape == (R, R, R) and inside.dtype == bool
        # facets cut the sphere's caps: allow the few centres between a facet and the sphere
        assert (inside != truth).sum() <= 4
    open_faces = sphere.faces[sphere.triangles_center[:, 0] < 0.25]  # cut the cap facing +x
    inside = ray_parity_inside(sphere.vertices, open_faces, R, axis=0)
    assert (inside != truth).sum() > 20  # rays along +x leave through the hole


def test_sign_comparison_on_open_mesh():
    comp = sign_comparison(MESHES_DIR / "spot_holes.obj", R)
    assert comp.name == "spot_holes" and comp.sdf.shape == (R, R, R)
    assert set(comp.naive) == {"pseudonormal", "ray parity (+x)"}
    assert (comp.sdf > 0).any()
    assert comp.wrong("ray parity (+x)").sum() > comp.wrong("pseudonormal").sum()


# --------------------------------------------------------------------------- figures
