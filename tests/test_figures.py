"""Figures: every figure function on small synthetic inputs, the figure-data helpers, saving.

Figure functions are checked by what they lay out (how many image panels, lines, labels),
never pixel by pixel; renders by coverage and colour, skipped with the reason without GL.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from matplotlib.figure import Figure
from PIL import Image

from conftest import needs_gl, sphere_sdf
from paper_repro import figures
from paper_repro.geometry import gradient_norm, ray_parity_inside
from paper_repro.figures import (
    EXPECTED_FIGURES,
    SCENE_COLORS,
    SignComparison,
    arithmetic_figure,
    collage_figure,
    compose_scene,
    eikonal_figure,
    field_slices,
    frequency_split_figure,
    interpolation_figure,
    render_scene,
    render_size,
    render_stages,
    rendered_scene_figure,
    save_figure,
    sdf_slices_figure,
    sign_comparison,
    stage_meshes,
    surface_comparison_figure,
    training_curves,
    winding_sign_figure,
)
from paper_repro.grid import grid_points
from paper_repro.paths import MESHES_DIR
from paper_repro.sampling import Stages
from paper_repro.spectral import split
from paper_repro.training import LOG_COLUMNS

R = 16


def image(h: int = 40, w: int = 48, seed: int = 0) -> np.ndarray:
    """A white render with a grey block somewhere: (h, w, 3) uint8."""
    rng = np.random.default_rng(seed)
    out = np.full((h, w, 3), 255, np.uint8)
    r, c = rng.integers(5, h // 2), rng.integers(5, w // 2)
    out[r : r + h // 3, c : c + w // 3] = 120
    return out


def image_axes(fig: Figure) -> list:
    return [ax for ax in fig.axes if ax.images]


@pytest.fixture(autouse=True)
def _close_all():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


def sphere_stages(n: int = 3) -> Stages:
    """SDF stages of spheres of growing radius (the last one has no surface)."""
    raw = np.stack([sphere_sdf(R, r) for r in np.linspace(0.2, 0.35, n - 1)] + [np.full((R,) * 3, -1, np.float32)])
    low, detail = split(raw, 2)
    return Stages(z=np.zeros((n, 4), np.float32), raw=raw, low=low, detail=detail, final=low + detail)


# --------------------------------------------------------------------------- registry, saving
def test_expected_figures_names_say_which_paper_figure():
    names = [n for group in EXPECTED_FIGURES.values() for n in group]
    assert len(names) == len(set(names)), "a figure name is used twice"
    for name in names:
        assert name.split("_")[0] in {"fig3", "fig4", "fig5", "fig6", "fig7", "sec3", "sec4", "sec5"}, name
    assert list(EXPECTED_FIGURES) == sorted(EXPECTED_FIGURES), "notebooks are listed in run order"


def test_save_figure_writes_png_and_sidecar(tmp_path, monkeypatch):
    monkeypatch.setenv("PAPER_REPRO_FIGURES", str(tmp_path))
    fig = field_slices([sphere_sdf(R)], ["sphere"])
    path = save_figure(fig, "sec3_test", meta={"profile": "smoke", "seed": 3})
    assert path == tmp_path / "sec3_test.png"
    pixels = np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)
    assert pixels.std() > 10 and (pixels < 250).any(axis=2).mean() > 0.02, "PNG is blank"
    meta = json.loads((tmp_path / "sec3_test.json").read_text())
    assert meta["figure"] == "sec3_test" and meta["profile"] == "smoke" and meta["seed"] == 3
    assert "git_revision" in meta


# --------------------------------------------------------------------------- figure data
def test_render_size_depends_on_profile():
    assert render_size("smoke")[0] < render_size("cpu")[0] < render_size("paper")[0]
    assert render_size("cpu", scale=3) == (3 * render_size("cpu")[0],) * 2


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


# --------------------------------------------------------------------------- figures
def test_field_slices_panels():
    fig = field_slices([sphere_sdf(R), -sphere_sdf(R), sphere_sdf(R, 0.1)], ["a", "b", "c"], axis=0)
    assert isinstance(fig, Figure) and len(image_axes(fig)) == 3


def test_sdf_slices_figure_panels():
    fig = sdf_slices_figure(sphere_sdf(R), {"mesh": image(), "marching cubes": image(seed=1)})
    axes = image_axes(fig)
    assert len(axes) == 5
    assert [ax.get_xlabel() for ax in axes[2:]] == ["z", "x", "x"]  # side, top, front
    assert [ax.get_ylabel() for ax in axes[2:]] == ["y", "z", "y"]  # y is up where it can be


def test_eikonal_figure_panels():
    fig = eikonal_figure(sphere_sdf(R))
    hist, slice_ax = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"][:2]
    assert len(hist.patches) > 0 and len(slice_ax.images) == 1


def test_winding_sign_figure_panels():
    sdf = sphere_sdf(R)
    wrong = sdf > 0
    wrong[3:5] = ~wrong[3:5]
    comps = [SignComparison("a", sdf, {"m1": sdf > 0, "m2": wrong}),
             SignComparison("b", -sdf, {"m1": sdf < 0, "m2": sdf > 0})]
    fig = winding_sign_figure(comps)
    assert len(image_axes(fig)) == 6
    titles = " ".join(ax.get_title() for ax in fig.axes)
    assert f"{int((wrong != (sdf > 0)).sum())} wrong voxels" in titles


def write_log(path, n: int, l1: bool) -> None:
    rows = [",".join(LOG_COLUMNS)]
    for step in range(1, n + 1):
        rows.append(f"{step},1.3,0.7,{0.05 if l1 else 0},0.6,{step % 2},{0.5 * step / n},{step * 0.1}")
    path.write_text("\n".join(rows) + "\n")


def test_training_curves_panels(tmp_path):
    (tmp_path / "run").mkdir()
    write_log(tmp_path / "run" / "log.csv", 4, l1=False)  # a folder: its log.csv
    write_log(tmp_path / "other.csv", 60, l1=False)
    fig = training_curves({"chair": tmp_path / "run", "table": tmp_path / "other.csv"}, title="LFG")
    assert len(fig.axes) == 4
    assert all(len(ax.lines) >= 2 for ax in fig.axes)
    assert len(fig.axes[0].lines[0].get_xdata()) == 4, "a short log keeps its points"
    write_log(tmp_path / "hfg.csv", 10, l1=True)
    assert len(training_curves({"chair": tmp_path / "hfg.csv"}).axes) == 5  # + the L1 panel


def test_collage_figure_panels_and_labels():
    ours = {"chair": [image(seed=i) for i in range(3)], "table": [image(seed=i + 3) for i in range(3)]}
    base = {"chair": [image(seed=i + 6) for i in range(3)], "table": [image(seed=i + 9) for i in range(3)]}
    fig = collage_figure(ours, base)
    assert len(image_axes(fig)) == 12
    labels = [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()]
    assert labels == ["ours\nchair", "ours\ntable", "3D-GAN (voxels)\nchair", "3D-GAN (voxels)\ntable"]


def test_frequency_split_figure_panels():
    field = sphere_sdf(R) / 0.25
    low, high = split(field, 2)
    fig = frequency_split_figure(low, high, 0.5 * high, cutoff=2, reference_high=high[None])
    assert len(image_axes(fig)) == 3
    spectrum = next(ax for ax in fig.axes if ax.get_yscale() == "log")
    assert len(spectrum.get_legend().get_texts()) == 4


def test_image_strip_figures_panels():
    assert len(image_axes(surface_comparison_figure([image(seed=i) for i in range(3)]))) == 3
    fig = interpolation_figure([image(seed=i) for i in range(9)])
    assert len(image_axes(fig)) == 9 and fig.axes[-1].get_xlabel() == "t = 1.00"
    assert len(image_axes(arithmetic_figure([image(seed=i) for i in range(4)]))) == 4
    with pytest.raises(ValueError):
        arithmetic_figure([image()] * 3)
    assert len(image_axes(rendered_scene_figure(image(60, 120), title="scene"))) == 1


def test_strip_figures_crop_renders_to_a_common_box():
    renders = [image(64, 64, seed=i) for i in range(3)] + [figures._placeholder((64, 64))]
    fig = interpolation_figure(renders)
    shapes = {ax.images[0].get_array().shape for ax in image_axes(fig)}
    assert len(shapes) == 1 and next(iter(shapes))[0] < 64, "one common, smaller box"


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
