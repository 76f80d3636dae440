"""Renders of many shapes (:mod:`paper_repro.render.scene`): sample batches, scenes, cropping.

Scene composition is checked on boxes by where the meshes stand; renders by coverage and
colour, never pixel by pixel, and skipped with the reason where there is no offscreen GL.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from conftest import needs_gl, sphere_sdf
from paper_repro.config import ConfigError, RenderConfig, load_profile
from paper_repro.render import texture as texture_module
from paper_repro.render import (
    SCENE_COLORS,
    UNIT_CUBE,
    framing_bounds,
    render_meshes,
    compose_scene,
    crop_common,
    placeholder_image,
    render_scene,
    render_size,
    render_stages,
    stage_meshes,
    texels_per_unit,
)
from paper_repro.sampling import Stages
from paper_repro.spectral import split

R = 16


def sphere_stages(n: int = 3) -> Stages:
    """SDF stages of spheres of growing radius (the last one has no surface)."""
    raw = np.stack([sphere_sdf(R, r) for r in np.linspace(0.2, 0.35, n - 1)] + [np.full((R,) * 3, -1, np.float32)])
    low, detail = split(raw, 2)
    return Stages(z=np.zeros((n, 4), np.float32), raw=raw, low=low, detail=detail, final=low + detail)


# --------------------------------------------------------------------------- without GL
def test_render_size_comes_from_the_profile():
    smoke, cpu, paper = (load_profile(n).render for n in ("smoke", "cpu", "paper"))
    assert render_size(smoke)[0] < render_size(cpu)[0] < render_size(paper)[0] == RenderConfig().size
    assert render_size(cpu, scale=3) == (3 * cpu.size,) * 2
    assert texels_per_unit(cpu) == cpu.size
    assert render_size(load_profile("cpu", render={"size": 200}).render) == (200, 200)
    with pytest.raises(ConfigError, match=r"render.size must be an integer in \[1, 8192\], got 0"):
        load_profile("cpu", render={"size": 0})


def test_texture_does_not_import_the_scene_module():
    """The circle render.scene <-> render.texture (through render_size) is gone."""
    import ast

    tree = ast.parse(Path(texture_module.__file__).read_text())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert "scene" not in imported and not any(m and m.endswith(".scene") for m in imported)


def test_stage_meshes_keeps_a_cell_for_fields_without_surface():
    meshes = stage_meshes(sphere_stages(3), smooth="none")
    assert [len(m.faces) > 0 for m in meshes] == [True, True, False]
    assert meshes[2].metadata["empty"]


def test_compose_scene_stands_rows_on_one_floor_inside_the_unit_cube():
    box = trimesh.creation.box(extents=(0.5, 0.8, 0.4))
    box.apply_translation([0.1, 0.2, 0.0])  # off-centre and above the ground: must be moved
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    scene = compose_scene([[box, box.copy()], [box.copy(), empty]], colors=[(1, 0, 0), (0, 0, 1)],
                          scales=[1.0, 0.5])
    (back, _), (front, _), (floor, floor_color) = scene.layers
    assert len(back.split(only_watertight=False)) == 2 and len(front.split(only_watertight=False)) == 1
    for mesh in (back, front, floor):
        assert np.all(np.abs(mesh.bounds) <= 0.5 + 1e-9)
    top = floor.bounds[1, 1]
    assert back.bounds[0, 1] == pytest.approx(top) and front.bounds[0, 1] == pytest.approx(top)
    assert front.bounds[0, 2] > back.bounds[1, 2], "later rows stand in front (+z)"
    height = lambda m: np.ptp(m.vertices[:, 1])  # noqa: E731
    assert height(front) == pytest.approx(0.5 * height(back))
    with pytest.raises(ValueError):
        compose_scene([[box]], colors=[(1, 0, 0), (0, 1, 0)])


def test_crop_common_cuts_to_one_box_and_redraws_placeholders():
    renders = [np.full((64, 64, 3), 255, np.uint8) for _ in range(2)] + [placeholder_image((64, 64))]
    renders[0][10:20, 30:40] = 100
    renders[1][40:50, 12:22] = 100
    cropped = crop_common(renders, pad=0.0)
    assert [im.shape for im in cropped] == [(40, 28, 3)] * 3  # rows 10..49, columns 12..39
    assert (cropped[0][:10, 18:] == 100).all() and (cropped[1][30:, :10] == 100).all()
    np.testing.assert_array_equal(cropped[2], placeholder_image((40, 28)))
    uneven = [renders[0], renders[0][:32]]
    assert crop_common(uneven)[1] is uneven[1], "different sizes are left as they are"


# --------------------------------------------------------------------------- renders
@pytest.mark.render
@needs_gl
def test_render_stages_renders_and_marks_empty_samples():
    images = render_stages(sphere_stages(3), size=(48, 56), smooth="none")
    assert len(images) == 3 and all(im.shape == (48, 56, 3) and im.dtype == np.uint8 for im in images)
    assert (images[0] < 245).any(axis=2).mean() > 0.02  # the sphere is drawn
    assert not (images[2] == 255).any(), "no surface: the placeholder, not a blank cell"


@pytest.mark.render
@needs_gl
def test_render_scene_composites_layers_by_depth():
    box = trimesh.creation.box(extents=(0.6, 0.6, 0.6))
    scene = compose_scene([[box, box.copy()]], colors=[SCENE_COLORS["chair"]])
    full = render_scene(scene, size=(96, 96), crop=False)
    cropped = render_scene(scene, size=(96, 96))
    assert full.shape == (96, 96, 3) and cropped.shape[0] < 96
    blue = (full[..., 2].astype(int) - full[..., 0] > 30).mean()  # chair colour: blue-grey
    floor = (np.abs(full.astype(int) - [224, 222, 214]).max(axis=2) < 40).mean()
    assert blue > 0.02 and floor > 0.02, (blue, floor)


def test_a_scene_without_surfaces_renders_as_a_placeholder():
    scene = compose_scene([[trimesh.Trimesh()], []], colors=[(1, 0, 0), (0, 1, 0)])
    assert scene.layers == ()
    image = render_scene(scene, size=(24, 32))
    np.testing.assert_array_equal(image, placeholder_image((24, 32)))


@pytest.mark.render
@needs_gl
def test_one_camera_per_row_fills_the_images_and_keeps_relative_sizes():
    big = trimesh.creation.box(extents=(0.8, 0.3, 0.4))
    small = trimesh.creation.box(extents=(0.4, 0.15, 0.2))
    small.apply_translation([0.1, -0.05, 0.0])
    empty = trimesh.Trimesh()
    np.testing.assert_allclose(framing_bounds([big, small, empty]), big.bounds)
    images = render_meshes([big, small, empty], size=(96, 96))
    cover = [(im < 245).any(axis=2).mean() for im in images[:2]]
    assert cover[0] > 0.25, "the largest shape of the row fills its image"
    assert cover[0] / cover[1] == pytest.approx(4.0, rel=0.2), "half the size, a quarter of the area"
    assert np.isin(images[2], (236, 150)).all(), "the empty one is a placeholder"
    in_cube = render_meshes([big, small], size=(96, 96), bounds=UNIT_CUBE)
    assert (in_cube[0] < 245).any(axis=2).mean() < 0.6 * cover[0]
