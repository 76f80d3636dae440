"""The numbered notebooks: how they are stored, and that they run and save their figures.

The execution test runs every notebook in order under the ``smoke`` profile with
``train=True``, with the dataset, the runs and the figures in scratch folders
(``$PAPER_REPRO_DATA``, ``$PAPER_REPRO_BUILD``, ``$PAPER_REPRO_FIGURES``), and checks that each
figure of :data:`paper_repro.figures.EXPECTED_FIGURES` was written and is not blank. It also
covers :mod:`paper_repro.pretrained`, which the notebooks load their models through.
"""

from __future__ import annotations

import ast
import json
import re

import nbformat
import numpy as np
import pytest
from PIL import Image

from paper_repro import pretrained
from paper_repro.config import DEFAULT_PROFILE, load_profile
from paper_repro.paths import WEIGHTS_NAME
from paper_repro.figures import EXPECTED_FIGURES
from paper_repro.notebooks import list_notebooks, run_notebooks
from paper_repro.paths import INDEX_NOTEBOOK, NOTEBOOKS_DIR
from paper_repro.render import gl_unavailable_reason

BOOKS = list_notebooks()
STORED = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))  # the books and the index
PARAMETERS = {"profile", "category", "seed", "train"}


def code_cells(path):
    nb = nbformat.read(path, as_version=4)
    return nb, [c for c in nb.cells if c.cell_type == "code"]


# --------------------------------------------------------------------------- how they are stored
def test_every_notebook_has_its_figures_listed():
    assert [p.stem for p in BOOKS] == list(EXPECTED_FIGURES)


@pytest.mark.parametrize("path", STORED, ids=lambda p: p.stem)
def test_stored_without_outputs(path):
    nb, cells = code_cells(path)
    nbformat.validate(nb)
    assert nb.metadata["kernelspec"]["name"] == "python3"
    for cell in cells:
        assert cell.outputs == [], f"{path.name}: a code cell has outputs"
        assert cell.execution_count is None, f"{path.name}: a code cell has an execution count"


@pytest.mark.parametrize("path", BOOKS, ids=lambda p: p.stem)
def test_parameters_cell_first(path):
    nb, cells = code_cells(path)
    tagged = [c for c in cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1 and tagged[0] is cells[0], f"{path.name}: the first code cell must be tagged parameters"
    assigned = {t.id for node in ast.parse(tagged[0].source).body for t in node.targets}
    assert "profile" in assigned and assigned <= PARAMETERS, f"{path.name}: {assigned}"
    values = {t.id: node.value for node in ast.parse(tagged[0].source).body for t in node.targets}
    assert ast.literal_eval(values["profile"]) == DEFAULT_PROFILE, \
        f"{path.name}: a notebook opened by hand runs the default profile ({DEFAULT_PROFILE})"
    later = "\n".join(c.source for c in cells[1:])
    unused = sorted(n for n in assigned if not re.search(rf"\b{n}\b", later))
    assert not unused, f"{path.name}: parameters that change nothing: {unused}"
    assert nb.cells[0].cell_type == "markdown", "a notebook opens with its story"


@pytest.mark.parametrize("path", BOOKS, ids=lambda p: p.stem)
def test_cells_only_call_the_library(path):
    _, cells = code_cells(path)
    for cell in cells:
        tree = ast.parse(cell.source)
        for node in ast.walk(tree):
            assert not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)), \
                f"{path.name}: no def, class or lambda in notebooks"
            assert not isinstance(node, (ast.For, ast.While, ast.If, ast.Try, ast.With)), \
                f"{path.name}: no control flow in notebooks; put it in the library"
        assert len(cell.source.splitlines()) <= 12, f"{path.name}: keep cells short"


@pytest.mark.parametrize("path", BOOKS, ids=lambda p: p.stem)
def test_saves_exactly_its_expected_figures(path):
    _, cells = code_cells(path)
    source = "\n".join(c.source for c in cells)
    saved = tuple(re.findall(r'save_figure\(\s*\w+\s*,\s*"([^"]+)"', source))
    assert saved == EXPECTED_FIGURES[path.stem]
    assert source.count("save_figure(") == len(saved)


# --------------------------------------------------------------------------- how they read
def markdown(path) -> str:
    return "\n".join(c.source for c in nbformat.read(path, as_version=4).cells if c.cell_type == "markdown")


def test_index_is_markdown_and_lists_every_notebook_in_order():
    assert INDEX_NOTEBOOK.is_file() and INDEX_NOTEBOOK not in BOOKS, "the index is stored, not run"
    nb = nbformat.read(INDEX_NOTEBOOK, as_version=4)
    assert all(c.cell_type == "markdown" for c in nb.cells), "the index holds no code"
    linked = re.findall(r"\]\((\d\d_\w+)\.ipynb\)", nb.cells[0].source)
    assert list(dict.fromkeys(linked)) == [p.stem for p in BOOKS], "the index's table lists every notebook, in order"
    with pytest.raises(FileNotFoundError):
        list_notebooks(["00"])


@pytest.mark.parametrize("path", BOOKS, ids=lambda p: p.stem)
def test_links_to_its_neighbours_top_and_bottom(path):
    order = [INDEX_NOTEBOOK, *BOOKS]
    i = order.index(path)
    nb = nbformat.read(path, as_version=4)
    top, bottom = nb.cells[0].source, nb.cells[-1].source
    assert nb.cells[0].source.startswith("# "), "the first line is the title (the HTML index reads it)"
    wanted = {"00_index.ipynb", *(p.name for p in order[max(i - 1, 1):i + 2] if p is not path)}
    for cell in (top, bottom):
        assert wanted <= set(re.findall(r"\]\((\w+\.ipynb)\)", cell)), f"{path.name}: links to {sorted(wanted)}"


@pytest.mark.parametrize("path", BOOKS, ids=lambda p: p.stem)
def test_shows_its_committed_figures_without_running(path):
    text = markdown(path)
    for name in EXPECTED_FIGURES[path.stem]:
        assert f"](../figures/{name}.png)" in text, f"{path.name}: no markdown image of {name}"
    assert "$" in text, f"{path.name}: the paper's equations, in LaTeX"


def test_shared_text_is_said_once_in_the_index():
    index = markdown(INDEX_NOTEBOOK)
    for heading in ("## How the notebooks are run", "## What differs from the paper throughout",
                    "## The committed figures", "## Interactive views"):
        assert heading in index
    # Once the boilerplate of every notebook: now the index's, each notebook links to it.
    for phrase in ("Companion to Jiang", "The parameters cell below is what", "Drag to rotate",
                   "The view carries the meshes themselves"):
        holders = [p.stem for p in BOOKS if phrase in markdown(p)]
        assert not holders, f"{phrase!r} is the index's to say, not {holders}'s"


# --------------------------------------------------------------------------- pretrained models
def test_ensure_trained_prefers_the_shipped_checkpoint(tmp_path, monkeypatch):
    shipped = tmp_path / "checkpoints" / "cpu" / "chair" / "lfg"
    shipped.mkdir(parents=True)
    (shipped / WEIGHTS_NAME).write_bytes(b"")
    monkeypatch.setattr(pretrained, "checkpoint_dir", lambda p, c, k: tmp_path / "checkpoints" / p / c / k)
    monkeypatch.setenv("PAPER_REPRO_BUILD", str(tmp_path / "build"))
    assert pretrained.ensure_trained("lfg", load_profile("cpu"), "chair") == shipped
    assert pretrained.shipped_dir("cpu", "table", "lfg") is None
    expected = tmp_path / "build" / "runs" / "cpu" / "chair" / "lfg"
    assert pretrained.run_dir("cpu", "chair", "lfg") == expected.resolve()
    with pytest.raises(ValueError):
        pretrained.ensure_trained("gan", load_profile("cpu"), "chair")
    with pytest.raises(ValueError):
        pretrained.ensure_trained("lfg", load_profile("cpu"), "sofa")


@pytest.mark.slow
def test_ensure_trained_trains_smoke_once_then_reuses(tmp_path, monkeypatch):
    monkeypatch.setenv("PAPER_REPRO_DATA", str(tmp_path / "data"))
    monkeypatch.setenv("PAPER_REPRO_BUILD", str(tmp_path / "build"))
    folder = pretrained.ensure_trained("voxel", load_profile("smoke"), "car", progress=False)
    assert folder == pretrained.run_dir("smoke", "car", "voxel") and (folder / WEIGHTS_NAME).is_file()
    assert (folder / "log.csv").is_file()
    stamp = (folder / WEIGHTS_NAME).stat().st_mtime_ns
    assert pretrained.ensure_trained("voxel", load_profile("smoke"), "car", train=True, progress=False) == folder
    assert (folder / WEIGHTS_NAME).stat().st_mtime_ns == stamp, "a finished run is reused, not retrained"
    sampler = pretrained.voxel_sampler_for(load_profile("smoke"), "car")
    assert sampler.sample(2, seed=0).final.shape == (2, 16, 16, 16)


# --------------------------------------------------------------------------- execution
def not_blank(path) -> bool:
    pixels = np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)
    drawn = (pixels < 245).any(axis=2).mean()
    return pixels.std() > 8 and drawn > 0.02


@pytest.mark.slow
@pytest.mark.render
def test_all_notebooks_run_with_the_smoke_profile(tmp_path, monkeypatch):
    reason = gl_unavailable_reason()
    if reason is not None:
        pytest.skip(f"the notebooks render offscreen: {reason}")
    monkeypatch.setenv("PAPER_REPRO_DATA", str(tmp_path / "data"))
    monkeypatch.setenv("PAPER_REPRO_BUILD", str(tmp_path / "build"))
    figs = tmp_path / "figures"
    runs = run_notebooks("smoke", parameters={"train": True}, out_dir=tmp_path / "executed", figures_dir=figs)
    assert [r.source.stem for r in runs] == list(EXPECTED_FIGURES)
    for stem, names in EXPECTED_FIGURES.items():
        for name in names:
            png = figs / f"{name}.png"
            assert png.is_file(), f"{stem} did not save {name}"
            assert not_blank(png), f"{name}.png is blank"
            meta = json.loads(png.with_suffix(".json").read_text())
            # The evaluation judges samples no figure draws (seed 1); the figures draw seed 0.
            assert meta["profile"] == "smoke" and meta["seed"] == (1 if stem == "09_evaluation" else 0)
    assert not list(NOTEBOOKS_DIR.glob("*.png")), "notebooks write figures only through save_figure"
    assert (tmp_path / "build" / "runs" / "smoke").is_dir(), "smoke runs land in the scratch build folder"


# --------------------------------------------------------------------------- the kernels
def _signals_at_shutdown(manager_class) -> list[int]:
    """Start a real kernel with ``manager_class``, run one cell, shut it down; the signals the
    manager sent the kernel on the way."""
    import asyncio

    sent: list[int] = []

    class Recording(manager_class):
        async def _async_signal_kernel(self, signum: int) -> None:
            sent.append(signum)
            await super()._async_signal_kernel(signum)

    async def run():
        km = Recording()
        await km.start_kernel()
        kc = km.client()
        kc.start_channels()
        try:
            await kc.wait_for_ready(timeout=60)
            await kc.execute_interactive("x = 1", timeout=60)
        finally:
            kc.stop_channels()
            await km.shutdown_kernel()

    asyncio.run(run())
    return sent


def test_kernels_are_shut_down_without_an_interrupt():
    """jupyter_client sends SIGINT before asking a kernel to shut down; when it lands as the
    last cell's handler is still installed, the kernel logs "[IPKernelApp] ERROR |
    KeyboardInterrupt". The notebooks' kernel manager shuts an idle kernel down by request
    alone."""
    import signal

    from jupyter_client import AsyncKernelManager

    from paper_repro.notebooks import _ipc_kernel_manager

    assert signal.SIGINT in _signals_at_shutdown(AsyncKernelManager)
    assert _signals_at_shutdown(_ipc_kernel_manager()) == []
