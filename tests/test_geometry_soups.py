"""Open soups like real CAD parts and scans (issue 24): the clipping through the closure by cones.

An open soup ``S`` is clipped as the closed soup ``T = S + C`` (cones ``C`` over its boundary
edges) with ``w_S = w_T - w_C``. These tests check the identity, pin the clipped pieces and the
field against the per-piece winding numbers of the slow path (:func:`clip._side_windings` at
every leaf, the evaluation the clipping used before version 3), and bound the pieces made.
"""

from __future__ import annotations

import igl
import numpy as np
import pytest
import trimesh

from paper_repro import geometry as geo
from paper_repro.geometry import clip
from paper_repro.geometry.budget import Budget
from paper_repro.geometry.soup import _Soup, _topology
from paper_repro.geometry.triangles import _distance_to, _inradius, _unit_normals
from paper_repro.grid import grid_points, voxel_size

R = 20


def _boxes(bounds) -> tuple[np.ndarray, np.ndarray]:
    meshes = [trimesh.creation.box(bounds=np.array(b)) for b in bounds]
    v = np.concatenate([m.vertices for m in meshes])
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return v, np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])


def cad_parts() -> tuple[np.ndarray, np.ndarray]:
    """Overlapping parts as CAD exports them: two boxes through each other (one missing a
    triangle: an open part), and a pin through both, most of its faces hidden inside them."""
    v, f = _boxes([[[-0.35, -0.2, -0.2], [0.1, 0.2, 0.2]], [[-0.05, -0.3, -0.1], [0.35, 0.1, 0.3]],
                   [[-0.3, -0.05, -0.05], [0.4, 0.05, 0.05]]])
    return v, np.delete(f, 13, axis=0)  # one triangle of the second box: a hole


def scan_patch(n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """An open height-field sheet, like one range scan."""
    x, y = np.meshgrid(np.linspace(-0.4, 0.4, n), np.linspace(-0.4, 0.4, n), indexing="ij")
    v = np.column_stack([x.ravel(), y.ravel(), (0.15 * np.sin(3 * x) * np.cos(2 * y)).ravel()])
    i = np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]
    i = i.ravel()
    f = np.concatenate([np.column_stack([i, i + n, i + n + 1]), np.column_stack([i, i + n + 1, i + 1])])
    return v, f


SOUPS = {"cad parts": cad_parts, "scan patch": scan_patch}

#: Pieces the clipping of each soup at R^3 may make: about 2x what version 3 makes (cad parts
#: 178, scan patch 722), far below what a split without bound would.
MAX_PIECES = {"cad parts": 400, "scan patch": 1500}


@pytest.mark.parametrize("name", SOUPS)
def test_closure_by_cones_is_closed_and_gives_the_winding_number(name):
    v, f = SOUPS[name]()
    soup = _Soup(*geo.validate_mesh(v, f))
    assert not soup.closed
    closed, cones = clip._closed_by_cones(soup)
    assert _topology(closed.f)[0]
    assert np.array_equal(closed.tri[: len(soup.f)], soup.tri)  # the same faces first, in order
    q = np.random.default_rng(0).uniform(-0.5, 0.5, (500, 3))
    w_s = igl.winding_number(soup.v, soup.f, q)
    w_t = igl.winding_number(closed.v, closed.f, q)
    assert np.abs(w_t - np.round(w_t)).max() < 1e-9  # integer: T is closed
    assert np.abs(w_s - (w_t - igl.winding_number(cones.v, cones.f, q))).max() < 1e-9


@pytest.mark.parametrize("name", SOUPS)
def test_open_clip_agrees_with_per_piece_windings(name):
    """Every leaf's class equals the slow path's (the sides' winding numbers of the whole soup
    evaluated at its centroid) wherever that is not within 1e-4 of the 1/2 threshold (on the
    scan nearly every side is within 0.005 of it: an open sheet's ``w`` is +-1/2 plus its
    curvature's share), and the field equals the distance to the leaves the slow path keeps."""
    v, f = SOUPS[name]()
    soup = _Soup(*geo.validate_mesh(v, f))
    tol = voxel_size(R) / 16
    closed, cones = clip._closed_by_cones(soup)
    budget = Budget()
    mask = np.r_[np.ones(len(soup.f), dtype=bool), np.zeros(len(cones.f), dtype=bool)]
    pieces, owner, uncut, local, segs = clip._split_faces(closed, mask, budget, len(soup.f))
    t_front, t_back = clip._closed_sides(closed, local, pieces, owner, uncut, *segs)
    leaves, flag = clip._refine_open(closed, cones, pieces, t_front, t_back, closed.normals[owner], tol, budget)
    normal = _unit_normals(leaves.reshape(-1, 3), np.arange(3 * len(leaves)).reshape(-1, 3))
    front, back = clip._side_windings(soup, soup.everything(), leaves.mean(axis=1), normal, _inradius(leaves))
    slow = (front > 0.5) != (back > 0.5)
    clear = (np.abs(front - 0.5) > 1e-4) & (np.abs(back - 0.5) > 1e-4)
    assert clear.mean() > 0.9
    assert np.array_equal(flag[clear], slow[clear])
    assert budget.counts["pieces"] <= MAX_PIECES[name]

    ours = geo.mesh_to_sdf(v, f, R).ravel()
    keep = slow | (flag & ~clear)  # ambiguous leaves: as ours (they lie on the 1/2 transition)
    reference = _distance_to(grid_points(R), leaves[keep])
    assert np.abs(np.abs(ours) - reference).max() < 1e-6
    w = igl.winding_number(soup.v, soup.f, grid_points(R))
    assert np.array_equal(ours > 0, w > 0.5)


def test_hidden_faces_are_clipped_and_values_never_move_in():
    """The pin's faces inside the boxes enclose nothing: the field ignores them (values farther
    from zero than the distance to all faces), and is never nearer than that distance."""
    v, f = cad_parts()
    ours = np.abs(geo.mesh_to_sdf(v, f, R).ravel())
    d = np.sqrt(igl.point_mesh_squared_distance(grid_points(R), *geo.validate_mesh(v, f))[0])
    assert np.all(ours >= d - 1e-6)
    assert (ours > d + 0.02).sum() > 10  # cells nearest the pin see the boxes' faces instead
