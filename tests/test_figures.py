"""Figures: every figure function and the layout helpers on small synthetic inputs, saving.

Figure functions are checked by what they lay out (how many image panels, lines, labels),
never pixel by pixel. Every figure is a plain ``Figure`` (no pyplot state), so nothing here
closes figures; :func:`test_no_figure_is_left_open_in_pyplot` checks that none was opened.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from conftest import sphere_sdf
from paper_repro.figures import (
    EXPECTED_FIGURES,
    arithmetic_figure,
    collage,
    collage_figure,
    eikonal_figure,
    evaluation_metrics_figure,
    evaluation_spectra_figure,
    field_slices,
    frequency_split_figure,
    interpolation_figure,
    rendered_scene_figure,
    save_figure,
    sdf_slices_figure,
    strip,
    surface_comparison_figure,
    training_curves,
    winding_sign_figure,
)
from paper_repro.geometry import SignComparison
from paper_repro.paths import RESULTS_DIR, results_path
from paper_repro.config import DEFAULT_PROFILE
from paper_repro.render import placeholder_image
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


# --------------------------------------------------------------------------- registry, saving
def test_expected_figures_names_say_which_paper_figure():
    names = [n for group in EXPECTED_FIGURES.values() for n in group]
    assert len(names) == len(set(names)), "a figure name is used twice"
    for name in names:
        assert name.split("_")[0] in {"fig1", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "sec3", "sec4", "sec5"}, name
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


# --------------------------------------------------------------------------- geometry diagnostics
# (what the Sec. 3 figures show; they test paper_repro.geometry)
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
    renders = [image(64, 64, seed=i) for i in range(3)] + [placeholder_image((64, 64))]
    fig = interpolation_figure(renders)
    shapes = {ax.images[0].get_array().shape for ax in image_axes(fig)}
    assert len(shapes) == 1 and next(iter(shapes))[0] < 64, "one common, smaller box"




# --------------------------------------------------------------------------- layout
def test_collage_and_strip_layout():
    images = [np.full((20, 30, 3), 40 * i, np.uint8) for i in range(5)]
    fig = collage(images, ncols=3, row_labels=["ours", "3D-GAN"], col_labels=["a", "b", "c"])
    assert len(fig.axes) == 6
    assert fig.axes[0].get_ylabel() == "ours" and fig.axes[2].get_title() == "c"
    assert len(collage([images[:2], images[2:4]]).axes) == 4
    fig = strip(images, labels=[f"t={t:.2f}" for t in np.linspace(0, 1, 5)])
    assert len(fig.axes) == 5 and fig.axes[-1].get_xlabel() == "t=1.00"
    with pytest.raises(ValueError, match="labels"):
        strip(images, labels=["x"])


# --------------------------------------------------------------------------- no pyplot state
def every_figure(tmp_path) -> list[Figure]:
    """One of each figure function's figures, on the small inputs above."""
    write_log(tmp_path / "log.csv", 30, l1=True)
    sdf = sphere_sdf(R)
    low, high = split(sphere_sdf(R) / 0.25, 2)
    renders = [image(64, 64, seed=i) for i in range(4)]
    stored = json.loads(results_path(DEFAULT_PROFILE, RESULTS_DIR).read_text())  # the committed evaluation
    return [
        field_slices([sdf, -sdf], ["a", "b"]),
        field_slices([sdf], ["a"], symmetric=False),
        sdf_slices_figure(sdf, {"mesh": renders[0]}),
        eikonal_figure(sdf),
        winding_sign_figure([SignComparison("a", sdf, {"m": sdf > 0.05})]),
        training_curves({"chair": tmp_path / "log.csv"}),
        collage_figure({"chair": renders[:2]}, {"chair": renders[2:]}),
        rendered_scene_figure(renders[0], title="scene"),
        frequency_split_figure(low, high, 0.5 * high, cutoff=2),
        surface_comparison_figure(renders[:3]),
        interpolation_figure(renders),
        arithmetic_figure(renders),
        evaluation_spectra_figure(stored),
        evaluation_metrics_figure(stored),
        collage(renders, ncols=2),
        strip(renders, ["1", "2", "3", "4"]),
    ]


def test_no_figure_is_left_open_in_pyplot(tmp_path):
    """Every figure is a plain Figure that pyplot does not hold, so none needs closing."""
    import matplotlib.pyplot as plt

    figs = every_figure(tmp_path)
    assert all(isinstance(fig, Figure) and fig.canvas.manager is None for fig in figs)
    assert plt.get_fignums() == []


def test_save_figure_closes_a_pyplot_figure(tmp_path, monkeypatch):
    """A figure a caller made through pyplot is released by save_figure, as its docstring says."""
    import matplotlib.pyplot as plt

    monkeypatch.setenv("PAPER_REPRO_FIGURES", str(tmp_path))
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    assert plt.get_fignums() != []
    save_figure(fig, "sec3_pyplot")
    assert plt.get_fignums() == [] and (tmp_path / "sec3_pyplot.png").is_file()


def test_novelty_figure_shows_samples_over_their_nearest_training_shapes():
    """Two rows of n image axes, each column titled with its Chamfer distance x1000."""
    from paper_repro.figures import novelty_figure

    n = 3
    samples = [placeholder_image((16, 16)) for _ in range(n)]
    nearest = [np.full((16, 16, 3), 200, np.uint8) for _ in range(n)]
    fig = novelty_figure(samples, nearest, [0.0012, 0.00205, 0.0009], test_distance=0.0011)
    assert isinstance(fig, Figure) and len(fig.axes) == 2 * n
    assert all(len(ax.images) == 1 for ax in fig.axes)
    text = " ".join([ax.get_title() for ax in fig.axes] + [fig.get_suptitle()])
    for label in ("1.20", "2.05", "0.90", "1.10"):
        assert label in text
    with pytest.raises(ValueError):
        novelty_figure(samples, nearest[:2], [0.001] * n)
