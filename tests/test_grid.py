"""The one grid convention: cell centres over [-0.5, 0.5]^3, axes (x, y, z), ij indexing."""

import numpy as np
import pytest

from paper_repro import grid


@pytest.mark.parametrize("r", [1, 2, 16, 64])
def test_cell_centres_are_symmetric_and_spaced_by_voxel(r):
    c = grid.cell_centres(r)
    assert c.shape == (r,)
    np.testing.assert_allclose(c, -c[::-1], atol=1e-15)
    np.testing.assert_allclose(np.diff(c), grid.voxel_size(r))
    assert c[0] == pytest.approx(-0.5 + 0.5 / r)


def test_grid_points_are_ij_ordered():
    r = 4
    p = grid.grid_points(r).reshape(r, r, r, 3)
    c = grid.cell_centres(r)
    assert p[1, 2, 3].tolist() == [c[1], c[2], c[3]]
    assert np.all(np.diff(p[..., 0], axis=0) > 0)  # axis 0 is x


def test_index_world_round_trip():
    r = 32
    idx = np.array([[0, 0, 0], [31, 31, 31], [3.5, 10.25, 0.0]])
    w = grid.index_to_world(idx, r)
    np.testing.assert_allclose(w[0], grid.cell_centres(r)[[0, 0, 0]])
    np.testing.assert_allclose(grid.world_to_index(w, r), idx)


def test_bad_resolution():
    with pytest.raises(ValueError, match="positive"):
        grid.cell_centres(0)
