"""The sample-quality curves of :mod:`paper_repro.figures.training`: the set-metric panels
(COV-CD, 1-NNA-CD) appear exactly when a run recorded them, and runs without a
``quality.csv`` are left out with a note. The CSVs are written here, row by row, in the
monitor's columns (:data:`paper_repro.evaluation.QUALITY_COLUMNS`)."""

from __future__ import annotations

import csv
import math

import numpy as np

from paper_repro.evaluation import QUALITY_COLUMNS
from paper_repro.figures import quality_curves, training_curves, with_quality
from paper_repro.paths import LOG_NAME, QUALITY_NAME
from paper_repro.training import LOG_COLUMNS


def write_quality(folder, rows):
    """``rows``: (step, cov_cd, one_nna_cd) -> a quality.csv in ``folder``, other columns filled."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / QUALITY_NAME, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=QUALITY_COLUMNS)
        w.writeheader()
        for step, cov, nna in rows:
            w.writerow({"step": step, "samples": 4, "largest_piece_median": 0.5, "whole": 0.25, "no_surface": 0.0,
                        "mmd_cd": 0.01 if math.isfinite(cov) else math.nan, "cov_cd": cov, "one_nna_cd": nna,
                        "seconds": 1.0})
    return folder


def write_log(folder, steps=20):
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / LOG_NAME, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=LOG_COLUMNS)
        w.writeheader()
        for step in range(1, steps + 1):
            w.writerow({k: (step if k == "step" else 0.5) for k in LOG_COLUMNS})
    return folder


def titles(fig):
    return [ax.get_title() for ax in fig.axes]


def test_set_metric_panels_when_recorded(tmp_path):
    run = write_quality(tmp_path / "a", [(10, 0.25, 0.9), (20, 0.5, 0.75)])
    fig = quality_curves({"chair": run})
    assert len(fig.axes) == 4
    cov = next(ax for ax in fig.axes if ax.get_title().startswith("COV-CD"))
    nna = next(ax for ax in fig.axes if ax.get_title().startswith("1-NNA-CD"))
    assert list(cov.get_lines()[0].get_ydata()) == [0.25, 0.5]
    assert list(nna.get_lines()[0].get_xdata()) == [10, 20]
    assert any(np.allclose(line.get_ydata(), 0.5) for line in nna.get_lines()[1:]), "0.5, the ideal, is marked"


def test_set_metric_panels_only_where_finite(tmp_path):
    nan = math.nan
    without = write_quality(tmp_path / "b", [(10, nan, nan), (20, nan, nan)])
    assert len(quality_curves({"table": without}).axes) == 2
    partly = write_quality(tmp_path / "c", [(10, nan, nan), (20, 0.4, 0.8)])
    fig = quality_curves({"table": without, "car": partly})
    cov = next(ax for ax in fig.axes if ax.get_title().startswith("COV-CD"))
    assert [len(line.get_xdata()) for line in cov.get_lines()] == [0, 1], "NaN rows are not drawn"


def test_with_quality_keeps_recorded_runs_and_notes_the_others(tmp_path, capsys):
    run = write_quality(tmp_path / "a", [(10, 0.25, 0.9)])
    (tmp_path / "empty").mkdir()
    found = with_quality({"chair": run, "table": tmp_path / "empty", "car": None})
    assert found == {"chair": run / QUALITY_NAME}
    note = capsys.readouterr().out
    assert "table" in note and "car" in note and "chair" not in note
    assert with_quality({"chair": run / QUALITY_NAME}, note=False) == {"chair": run / QUALITY_NAME}
    assert capsys.readouterr().out == ""


def test_training_curves_add_a_quality_row_when_recorded(tmp_path, capsys):
    plain = write_log(tmp_path / "plain")
    monitored = write_quality(write_log(tmp_path / "monitored"), [(10, 0.25, 0.9), (20, 0.5, 0.75)])
    base = len(training_curves({"chair": plain}).axes)
    assert len(training_curves({"chair": plain}, quality=True).axes) == base
    assert "plain" in capsys.readouterr().out, "the run without quality.csv is named"
    fig = training_curves({"chair": monitored, "table": plain}, quality=True)
    assert len(fig.axes) == base + 4
    assert "COV-CD: reference shapes covered" in titles(fig)
    cov = next(ax for ax in fig.axes if ax.get_title().startswith("COV-CD"))
    assert len(cov.get_lines()) == 1, "only the monitored run has quality curves"


def test_the_weight_average_is_drawn_solid_and_the_raw_generator_dashed(tmp_path):
    from paper_repro.paths import QUALITY_EMA_NAME

    run = write_quality(tmp_path / "a", [(10, 0.25, 0.9), (20, 0.5, 0.75)])
    averaged = write_quality(tmp_path / "avg", [(10, 0.3, 0.8), (20, 0.6, 0.7)])
    (averaged / QUALITY_NAME).rename(run / QUALITY_EMA_NAME)
    fig = quality_curves({"chair": run})
    cov = next(ax for ax in fig.axes if ax.get_title().startswith("COV-CD"))
    solid, dashed = cov.get_lines()[:2]
    assert list(solid.get_ydata()) == [0.3, 0.6] and solid.get_linestyle() == "-", "the average samples"
    assert list(dashed.get_ydata()) == [0.25, 0.5] and dashed.get_linestyle() == "--"
    assert solid.get_color() == dashed.get_color()
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == ["chair", "raw G (solid: weight average)"]
    # without an average, one solid line per run and no legend entry for it
    plain = quality_curves({"chair": write_quality(tmp_path / "b", [(10, 0.25, 0.9)])})
    assert [t.get_text() for t in plain.axes[0].get_legend().get_texts()] == ["chair"]
