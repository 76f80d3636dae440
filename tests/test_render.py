"""Offscreen GL (:mod:`paper_repro.render.gl`): renders checked by coverage, position and
depth, never pixel by pixel.

Rendering tests are skipped, with the reason, where no offscreen GL context can be made.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
import trimesh

from conftest import GL_REASON, needs_gl
from paper_repro import render
from paper_repro.render import VIEWS, Renderer, gl, render_mesh, select_platform


H, W = 128, 160  # not square: catches width/height mix-ups


def foreground(image):
    return (image < 245).any(axis=2)


@pytest.fixture(scope="module")
def renderer():
    if GL_REASON is not None:
        pytest.skip(f"no offscreen GL: {GL_REASON}")
    with Renderer(size=(H, W)) as r:
        yield r


@pytest.mark.render
@needs_gl
@pytest.mark.parametrize("view", list(VIEWS))
def test_sphere_position_coverage_depth(renderer, view):
    radius = 0.4
    image, depth = renderer.render(trimesh.creation.icosphere(subdivisions=4, radius=radius), view, depth=True)
    assert image.shape == (H, W, 3) and image.dtype == np.uint8
    mask = foreground(image)
    rows, cols = np.nonzero(mask)
    assert abs(rows.mean() - (H - 1) / 2) < 2 and abs(cols.mean() - (W - 1) / 2) < 2
    # Projected disc of a sphere at distance d: tan(asin(r / d)) / tan(yfov / 2) half-heights.
    d = renderer.camera_distance(view)
    disc = math.tan(math.asin(radius / d)) / math.tan(math.radians(renderer.yfov) / 2) * H / 2
    assert mask.mean() == pytest.approx(math.pi * disc**2 / (H * W), rel=0.08)
    assert np.all(depth[~mask] == 0)
    seen = depth[mask & (depth > 0)]
    assert seen.min() == pytest.approx(d - radius, rel=0.01)
    assert seen.max() <= d + 1e-3  # only the near hemisphere is visible
    assert image[mask].mean() < 230 and image[~mask].min() >= 250  # lit grey on white


@pytest.mark.render
@needs_gl
@pytest.mark.parametrize("view", list(VIEWS))
def test_unit_cube_is_framed_not_clipped(renderer, view):
    image = renderer.render(trimesh.creation.box(extents=(1.0, 1.0, 1.0)), view)
    mask = foreground(image)
    border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
    assert not border.any()
    assert mask.mean() > 0.3  # fills the frame, not a speck


@pytest.mark.render
@needs_gl
def test_reuse_colour_empty_and_resize(renderer):
    red = renderer.render(trimesh.creation.icosphere(radius=0.3), "front", color=(0.8, 0.1, 0.1))
    mask = foreground(red)
    assert (red[mask][:, 0].astype(int) - red[mask][:, 2]).mean() > 40
    blank, depth = renderer.render(trimesh.Trimesh(), "front", depth=True)
    assert blank.min() >= 250 and not depth.any()
    assert render_mesh(trimesh.creation.box(), size=(64, 48)).shape == (64, 48, 3)
    assert render_mesh(trimesh.creation.box(), size=(32, 32)).shape == (32, 32, 3)
    with pytest.raises(ValueError, match="unknown view"):
        renderer.render(trimesh.creation.box(), "sideways")


@pytest.mark.render
@needs_gl
def test_flat_shaded_voxels_render(renderer):
    from paper_repro.mesh import voxels_to_mesh

    occupancy = np.zeros((8, 8, 8), bool)
    occupancy[2:6, 1:7, 3:5] = True
    image = renderer.render(voxels_to_mesh(occupancy))
    assert 0.05 < foreground(image).mean() < 0.6


def test_platform_is_fixed_once():
    with pytest.raises(ValueError, match="unknown GL backend"):
        select_platform("vulkan")
    if "OpenGL" not in sys.modules:
        pytest.skip("PyOpenGL not imported in this process, so its platform is not fixed yet")
    current = select_platform()
    other = "egl" if current == "osmesa" else "osmesa"
    with pytest.raises(render.RenderUnavailableError, match="already imported"):
        select_platform(other)


def test_missing_gl_library_says_what_to_install(monkeypatch):
    name = select_platform()
    monkeypatch.setattr(gl.ctypes.util, "find_library", lambda lib: None)
    with pytest.raises(render.RenderUnavailableError, match="apt-get install") as err:
        Renderer(size=(8, 8))
    assert name in str(err.value).lower()


@pytest.mark.render
@needs_gl
def test_supersampling_is_a_box_filter_of_the_larger_render(renderer):
    """The default 2x supersampled image equals a plain render at twice the size, box-filtered;
    its silhouette has partial-coverage pixels where a plain render has only hard edges."""
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.35)
    assert renderer.supersample == 2
    image, depth = renderer.render(mesh, "three_quarter", depth=True)
    with Renderer(size=(2 * H, 2 * W), supersample=1) as big, Renderer(size=(H, W), supersample=1) as plain:
        large, large_depth = big.render(mesh, "three_quarter", depth=True)
        hard = plain.render(mesh, "three_quarter")
    filtered = np.rint(large.reshape(H, 2, W, 2, 3).mean(axis=(1, 3)))
    assert np.abs(filtered - image).max() <= 1
    np.testing.assert_array_equal(depth, large_depth[1::2, 1::2])
    assert foreground(hard).mean() == pytest.approx(foreground(image).mean(), rel=0.05)
    grey = image.min(axis=2)
    assert ((grey > 235) & (grey < 250)).sum() > ((hard.min(axis=2) > 235) & (hard.min(axis=2) < 250)).sum()
    with pytest.raises(ValueError, match="supersample"):
        Renderer(size=(H, W), supersample=0)


@pytest.mark.render
@needs_gl
def test_surfaces_at_equal_depth_are_drawn_in_the_order_given(renderer):
    """pyrender keeps nodes in sets; hashed by address, their order (which of two surfaces at
    one depth wins, how the lights sum) changed between renders. The first mesh given wins,
    every time."""
    box = trimesh.creation.box(extents=(0.6, 0.6, 0.6))
    red, blue = renderer.material((0.9, 0.05, 0.05)), renderer.material((0.05, 0.05, 0.9))
    for first, second, channel in ((red, blue, 0), (blue, red, 2)):
        for _ in range(8):  # fresh nodes at fresh addresses each time
            image = renderer.draw([(box.copy(), first, True), (box.copy(), second, True)], "front")
            inside = image[foreground(image)].astype(int)
            assert (inside[:, channel] > inside[:, 2 - channel]).all()


@pytest.mark.render
@needs_gl
@pytest.mark.parametrize("view", ["three_quarter", "front", "top"])
def test_a_camera_fitted_to_a_shapes_box_fills_the_image_without_clipping_it(renderer, view):
    car = trimesh.creation.box(extents=(0.9, 0.3, 0.4))  # a car's proportions, off-centre
    car.apply_translation([0.02, -0.3, 0.05])
    framed, depth = renderer.render(car, view, depth=True, bounds=car.bounds)
    mask = foreground(framed)
    border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
    assert not border.any(), "the whole shape is in the image"
    assert mask.mean() > 2 * foreground(renderer.render(car, view)).mean(), "much larger than in the unit cube's frame"
    rows, cols = np.nonzero(mask)
    assert abs(rows.mean() - (H - 1) / 2) < 0.08 * H and abs(cols.mean() - (W - 1) / 2) < 0.08 * W, "centred"
    # Depth along the view axis: the nearest corner of the box is sum_i |dir_i| half_i nearer than its centre.
    d = renderer.camera_distance(view, car.bounds)
    near = d - float(np.abs(VIEWS[view].direction) @ (car.extents / 2))
    seen = depth[mask & (depth > 0)]
    assert seen.min() == pytest.approx(near, abs=0.01 * d)
    assert seen.max() <= d + float(np.abs(VIEWS[view].direction) @ (car.extents / 2)) + 1e-3
