"""UV unwrapping, procedural textures, textured renders and export
(:mod:`paper_repro.render.materials`, :mod:`~paper_repro.render.texture`,
:mod:`~paper_repro.render.export`, and the textured path of :func:`paper_repro.render.render_scene`).

Unwrapping is checked on analytic shapes (a sphere and a box from ``trimesh.creation``): UVs
inside the unit square, no face collapsed, the same texel density on every chart. Baking is
checked against the material it bakes, read back through the UVs as a GL sampler would
(bilinear, on chart borders too). Renders are checked by coverage and colour statistics,
never pixel by pixel, and skipped with the reason where there is no offscreen GL.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import needs_gl

from paper_repro.render import SCENE_COLORS, Scene, compose_scene, render_scene
from paper_repro.render import (
    MATERIALS,
    bake,
    chart_labels,
    chart_texel_density,
    export_textured,
    is_textured,
    seamless_normals,
    texture_mesh,
    texture_meshes,
    unwrap,
)

DENSITY = 256  # texels per world unit in these tests
DENSITY_TOLERANCE = 0.02  # every chart's texel density within 2 % of the asked one


def sphere():
    return trimesh.creation.icosphere(subdivisions=3, radius=0.3)


def box():
    return trimesh.creation.box(extents=(0.6, 0.3, 0.4))


def srgb_to_linear(image: np.ndarray) -> np.ndarray:
    c = np.asarray(image, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def sample_bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """What a GL sampler with linear filtering and no mipmaps returns: ``image`` (H, W, C)
    (row 0 at the top), ``uv`` (N, 2) in OpenGL convention; returns (N, C)."""
    h, w = image.shape[:2]
    x = np.clip(uv[:, 0] * w - 0.5, 0, w - 1)
    y = np.clip((1.0 - uv[:, 1]) * h - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


class Smooth:
    """A smooth solid colour, linear RGB in [0.1, 0.9]: easy to compare with what was baked."""

    name, roughness = "smooth", 0.5

    def __call__(self, points, normals, seed, bounds=None):
        return 0.5 + 0.4 * np.sin(4.0 * points + np.array([0.0, 1.0, 2.0]))


class TopRed:
    """Red above ``y = 0``, blue below (linear RGB)."""

    name, roughness = "top-red", 0.5

    def __call__(self, points, normals, seed, bounds=None):
        return np.where((points[:, 1] > 0)[:, None], [0.8, 0.05, 0.05], [0.05, 0.05, 0.8])


class Wave:
    """A grey plane wave along (1, 1, 1), ``periods_per_unit`` periods per world unit (linear RGB)."""

    name, roughness = "wave", 0.5

    def __init__(self, periods_per_unit):
        self.periods_per_unit = periods_per_unit

    def __call__(self, points, normals, seed, bounds=None):
        v = 0.5 + 0.5 * np.sin(2 * np.pi * self.periods_per_unit * points.sum(axis=1) / np.sqrt(3))
        return np.repeat(v[:, None], 3, axis=1)


# --------------------------------------------------------------------------- unwrap
@pytest.mark.parametrize("make", [sphere, box], ids=["sphere", "box"])
def test_unwrap_maps_every_face_into_the_unit_square_at_one_texel_density(make):
    mesh = make()
    textured = texture_mesh(mesh, "wood", seed=0, texels_per_unit=DENSITY)
    uv = textured.visual.uv
    assert uv.shape == (len(textured.vertices), 2)
    assert uv.min() >= 0.0 and uv.max() <= 1.0
    w, h = textured.visual.material.baseColorTexture.size
    tri = uv[textured.faces] * [w, h]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    assert (0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) > 1e-3).all(), "a face collapsed in UV"
    # The input's faces, in order: split seam vertices sit where their originals did.
    np.testing.assert_allclose(textured.triangles, mesh.triangles, atol=1e-6)
    density = chart_texel_density(textured)
    assert len(density) > 1, "a closed surface needs seams"
    np.testing.assert_allclose(density, DENSITY, rtol=DENSITY_TOLERANCE)
    assert textured.metadata["texels_per_unit"] == DENSITY and textured.metadata["material"] == "wood"


def test_unwrap_lowers_the_density_to_fit_the_largest_atlas():
    mesh = sphere()
    atlas = unwrap(mesh.vertices, mesh.faces, texels_per_unit=4096, max_side=256)
    assert max(atlas.size) <= 256 and atlas.texels_per_unit < 4096


def test_chart_labels_follow_shared_vertices():
    faces = np.array([[0, 1, 2], [2, 1, 3], [4, 5, 6]])
    assert chart_labels(faces).tolist() == [0, 0, 1]


# --------------------------------------------------------------------------- materials
@pytest.mark.parametrize("name", sorted(MATERIALS))
def test_materials_are_deterministic_per_seed_and_differ_between_seeds(name):
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.5, 0.5, (4000, 3))
    normals = rng.normal(size=(4000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    material = MATERIALS[name]
    a, again, other = material(points, normals, 1), material(points, normals, 1), material(points, normals, 2)
    assert a.shape == (4000, 3) and a.min() >= 0.0 and a.max() <= 1.0
    np.testing.assert_array_equal(a, again)
    assert np.abs(a - other).mean() > 0.005, "another seed, another texture"
    assert a.std(axis=0).mean() > 0.01, "a texture, not a flat colour"


def test_materials_differ_from_each_other():
    rng = np.random.default_rng(1)
    points, normals = rng.uniform(-0.5, 0.5, (2000, 3)), np.tile([0.0, 1.0, 0.0], (2000, 1))
    means = {name: m(points, normals, 0).mean(axis=0) for name, m in MATERIALS.items()}
    names = sorted(means)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert np.abs(means[a] - means[b]).max() > 0.05, (a, b)


def test_texture_mesh_is_deterministic_and_texture_meshes_seeds_each_mesh():
    one = texture_mesh(sphere(), "fabric", seed=3, texels_per_unit=64)
    two = texture_mesh(sphere(), "fabric", seed=3, texels_per_unit=64)
    np.testing.assert_array_equal(np.asarray(one.visual.material.baseColorTexture),
                                  np.asarray(two.visual.material.baseColorTexture))
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    a, b, c = texture_meshes([sphere(), sphere(), empty], "wood", seed=0, texels_per_unit=64)
    assert a.metadata["seed"] != b.metadata["seed"]
    assert not np.array_equal(np.asarray(a.visual.material.baseColorTexture),
                              np.asarray(b.visual.material.baseColorTexture))
    assert c is empty and not is_textured(c)
    with pytest.raises(ValueError, match="unknown material"):
        texture_mesh(sphere(), "marble", seed=0, texels_per_unit=64)


# --------------------------------------------------------------------------- bake
def test_bake_puts_each_points_colour_where_its_uv_reads():
    mesh = sphere()
    textured = texture_mesh(mesh, TopRed(), seed=0, texels_per_unit=128)
    image = np.asarray(textured.visual.material.baseColorTexture)
    centres = textured.triangles_center
    read = srgb_to_linear(sample_bilinear(image, textured.visual.uv[textured.faces].mean(axis=1)))
    away = np.abs(centres[:, 1]) > 0.03  # not on the equator, where the colour flips
    red = read[:, 0] > read[:, 2]
    np.testing.assert_array_equal(red[away], centres[away, 1] > 0)


def test_bilinear_reads_on_chart_borders_stay_in_the_chart():
    """Padding and dilation: reading the atlas bilinearly at the UVs of every seam edge (where
    a filter reaches outside the chart) gives the baked material, not the background."""
    mesh = sphere()
    atlas = unwrap(mesh.vertices, mesh.faces, texels_per_unit=128)
    material = Smooth()
    image = srgb_to_linear(bake(mesh.vertices, mesh.vertex_normals, atlas, material, seed=0))
    assert image.min() > 0.05, "every texel is filled (the material is never darker than 0.1)"
    split = trimesh.Trimesh(mesh.vertices[atlas.vmap], atlas.faces, process=False)
    edges = split.edges_sorted
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    border = unique[counts == 1]  # an edge of one face only: a chart's border (the sphere is closed)
    assert len(border) > 0
    t = np.linspace(0.0, 1.0, 7)[:, None, None]
    uv = (atlas.uv[border[:, 0]] * (1 - t) + atlas.uv[border[:, 1]] * t).reshape(-1, 2)
    xyz = (split.vertices[border[:, 0]] * (1 - t) + split.vertices[border[:, 1]] * t).reshape(-1, 3)
    error = np.abs(sample_bilinear(image, uv) - material(xyz, None, 0))
    assert error.max() < 0.06, error.max()


def test_seamless_normals_ignore_the_seams():
    textured = texture_mesh(sphere(), "wood", seed=0, texels_per_unit=64)
    radial = textured.vertices / np.linalg.norm(textured.vertices, axis=1, keepdims=True)
    per_copy = np.einsum("ij,ij->i", textured.vertex_normals, radial)
    seamless = np.einsum("ij,ij->i", seamless_normals(textured), radial)
    assert seamless.min() > 0.995
    assert per_copy.min() < seamless.min(), "normals per split copy lean away from the seam"


# --------------------------------------------------------------------------- scene and render
def test_compose_scene_keeps_textured_meshes_apart():
    tables = texture_meshes([box(), box()], "wood", seed=0, texels_per_unit=32)
    scene = compose_scene([tables, [box()]], colors=[SCENE_COLORS["table"], SCENE_COLORS["chair"]])
    textured = [m for m, _ in scene.layers if is_textured(m)]
    assert len(textured) == 2 and len(scene.layers) == 4  # two tables, one chair row, the floor
    assert all(np.abs(m.bounds).max() <= 0.5 + 1e-9 for m in textured)


def _object_stats(image):
    """Coverage of the non-white pixels and the mean colour step between neighbours inside."""
    mask = (image < 250).any(axis=2)
    inner = mask[1:-1, 1:-1] & mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
    step = np.abs(np.diff(image.astype(float), axis=1))[1:-1, :-1][inner[:, :]].mean()
    return mask.mean(), step


@pytest.mark.render
@needs_gl
def test_a_textured_render_shows_the_texture():
    mesh = texture_mesh(box(), "wood", seed=0, texels_per_unit=256)
    scene = Scene(((mesh, SCENE_COLORS["table"]),), 1.0)
    textured = render_scene(scene, size=(128, 128), crop=False)
    flat = render_scene(scene, size=(128, 128), crop=False, texture=False)
    (cover_t, step_t), (cover_f, step_f) = _object_stats(textured), _object_stats(flat)
    assert cover_t > 0.1 and cover_t == pytest.approx(cover_f, abs=0.01), (cover_t, cover_f)
    assert step_t > 2 * step_f, (step_t, step_f)
    wood = textured[(textured < 250).any(axis=2)].mean(axis=0)
    assert wood[0] > wood[1] > wood[2], wood  # brown


@pytest.mark.render
@needs_gl
def test_a_textured_render_puts_the_texture_the_right_way_up():
    mesh = texture_mesh(sphere(), TopRed(), seed=0, texels_per_unit=128)
    image = render_scene(Scene(((mesh, (0.5, 0.5, 0.5)),), 1.0), size=(96, 96), view="front", crop=False)
    rgb = image.astype(int)
    red, blue = (rgb[..., 0] - rgb[..., 2] > 60), (rgb[..., 2] - rgb[..., 0] > 60)
    rows = np.arange(96)[:, None] * np.ones((1, 96))
    assert red.sum() > 100 and blue.sum() > 100
    assert rows[red].mean() < 48 < rows[blue].mean(), "red on top, blue below"


def _fig4_path(size):
    """Fig. 4's textured path (notebook 08) on analytic shapes: texture a row of wood tables and
    one of fabric chairs, stand them on a floor, render the scene in one textured pass."""
    tables = texture_meshes([box(), box().apply_scale([1.2, 0.6, 1.0])], "wood", seed=0, texels_per_unit=96)
    chairs = texture_meshes([sphere(), sphere().apply_scale([0.8, 1.3, 0.8])], "fabric", seed=0, texels_per_unit=96)
    scene = compose_scene([tables, chairs], colors=[SCENE_COLORS["table"], SCENE_COLORS["chair"]], scales=[1.0, 0.8])
    return render_scene(scene, size=size)


@pytest.mark.render
@needs_gl
def test_fig4_textured_path_gives_the_same_bytes_twice():
    first, second = _fig4_path((160, 160)), _fig4_path((160, 160))
    assert (first < 250).any(axis=2).mean() > 0.2, "the scene is drawn"
    assert first.shape == second.shape and first.tobytes() == second.tobytes()


def test_wood_is_placed_by_the_surface_box_not_by_the_points_it_is_asked_for():
    """The bake asks for the texels' points, which depend on how the atlas was packed; the log
    the rings turn round is placed by the surface's box, so a point's colour does not."""
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.4, 0.4, (3000, 3))
    normals = np.tile([0.0, 1.0, 0.0], (3000, 1))
    bounds = np.array([[-0.4] * 3, [0.4] * 3])
    wood = MATERIALS["wood"]
    whole = wood(points, normals, 0, bounds=bounds)
    np.testing.assert_array_equal(wood(points[:500], normals[:500], 0, bounds=bounds), whole[:500])
    assert np.abs(wood(points[:500], normals[:500], 0) - whole[:500]).max() > 0.05, "without bounds it moves"


def test_bake_filters_each_texel_over_its_square():
    """With samples=k a texel is the mean of k x k evaluations over its square: a wave of two
    periods per texel keeps its full amplitude when each texel is sampled at its centre
    (mean |v - 1/2| = 1/pi), and is averaged down to half of it by 4 x 4 samples."""
    mesh = sphere()
    atlas = unwrap(mesh.vertices, mesh.faces, texels_per_unit=32)
    wave = Wave(periods_per_unit=2 * 32)
    amplitude = {k: np.abs(srgb_to_linear(bake(mesh.vertices, mesh.vertex_normals, atlas, wave, seed=0, samples=k))
                           - 0.5).mean() for k in (1, 4)}
    assert amplitude[1] > 0.28 and amplitude[4] < 0.55 * amplitude[1], amplitude
    with pytest.raises(ValueError, match="samples"):
        bake(mesh.vertices, mesh.vertex_normals, atlas, wave, seed=0, samples=0)


# --------------------------------------------------------------------------- export
def test_export_round_trips_through_obj_and_glb(tmp_path):
    mesh = texture_mesh(sphere(), "leather", seed=0, texels_per_unit=64)
    paths = export_textured(mesh, tmp_path / "out" / "chair_0")
    assert sorted(paths) == ["glb", "mtl", "obj", "png"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "chair_0.glb", "chair_0.mtl", "chair_0.obj", "chair_0.png"], "no temporary file left"
    assert "map_Kd chair_0.png" in paths["mtl"].read_text()
    size = mesh.visual.material.baseColorTexture.size
    for kind in ("glb", "obj"):
        back = trimesh.load(paths[kind], force="mesh", process=False)
        assert len(back.vertices) == len(mesh.vertices), kind
        np.testing.assert_allclose(back.visual.uv, mesh.visual.uv, atol=1e-6, err_msg=kind)
        image = getattr(back.visual.material, "baseColorTexture", None) or back.visual.material.image
        assert image.size == size, kind
    with pytest.raises(ValueError, match="texture"):
        export_textured(sphere(), tmp_path / "plain")
