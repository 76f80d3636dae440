"""Rebuilt figures against reference ones (:mod:`paper_repro.figures.compare`), on small PNGs
whose differences are known."""

from __future__ import annotations

import numpy as np
from PIL import Image

from paper_repro.figures.compare import compare_figures, main


def _png(path, array):
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(array, dtype=np.uint8)).save(path)


def _folders(tmp_path):
    base = np.random.default_rng(0).integers(2, 250, (20, 30, 3))
    ref, new = tmp_path / "ref", tmp_path / "new"
    for name in ("same", "one_off", "two_off", "size", "missing"):
        _png(ref / f"{name}.png", base)
    _png(new / "same.png", base)
    one = base.copy(); one[3, 4, 1] += 1; one[5, 6, 0] -= 1  # noqa: E702
    _png(new / "one_off.png", one)
    two = base.copy(); two[0, :3, 2] += 2  # noqa: E702
    _png(new / "two_off.png", two)
    _png(new / "size.png", base[:-1])
    return ref, new


def test_each_figure_is_matched_within_the_tolerance(tmp_path):
    ref, new = _folders(tmp_path)
    found = {m.name: m for m in compare_figures(new, ref)}
    assert sorted(found) == ["missing.png", "one_off.png", "same.png", "size.png", "two_off.png"]
    assert found["same.png"].ok and found["same.png"].max_diff == 0
    assert found["one_off.png"].ok and found["one_off.png"].max_diff == 1
    two = found["two_off.png"]
    assert two.status == "differs" and two.max_diff == 2 and two.share_over == 3 / 600
    assert found["size.png"].status == "size" and found["missing.png"].status == "missing"
    assert compare_figures(new, ref, tolerance=2)[-1].ok  # two_off, last by name


def test_the_command_line_exit_status(tmp_path, capsys):
    ref, new = _folders(tmp_path)
    assert main([str(new), "--reference", str(ref)]) == 1
    out = capsys.readouterr().out
    assert "differs  two_off.png" in out and "2 of 5 figures match" in out
    for name in ("two_off", "size", "missing"):
        (ref / f"{name}.png").unlink()
    assert main([str(new), "--reference", str(ref)]) == 0
    assert main([str(tmp_path / "nowhere"), "--reference", str(ref)]) == 2
    assert main([str(new), "--reference", str(ref), "--tolerance", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "nowhere: no such folder" in err[0]
