"""The HTML export of executed notebooks (``python -m paper_repro.notebooks --html``).

A tiny synthetic notebook, with a ``parameters`` cell, a figure and an interactive view, is
run through :func:`paper_repro.notebooks.run_notebooks` in place of the numbered notebooks
(papermill, a real kernel), and its page is checked: the figure is an embedded image, the view
is there with its viewer, and nothing is loaded from the network.
"""

from __future__ import annotations

import base64
import io
import re

import matplotlib
import nbformat
import pytest
from PIL import Image

from paper_repro import notebooks

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

VIEW_CELL = "import trimesh\nfrom paper_repro.render import show\nshow(trimesh.creation.icosphere(radius=0.4))"


def tiny_notebook(folder, png) -> None:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    parameters = nbformat.v4.new_code_cell('profile = "cpu"')
    parameters.metadata["tags"] = ["parameters"]
    nb.cells = [
        nbformat.v4.new_markdown_cell("# 1. A tiny notebook\n\nA figure and a view."),
        parameters,
        nbformat.v4.new_code_cell(f"from IPython.display import Image\nprint(profile)\nImage(filename={str(png)!r})"),
        nbformat.v4.new_code_cell(VIEW_CELL),
    ]
    nbformat.write(nb, folder / "01_tiny.ipynb")


@pytest.fixture
def figure_png(tmp_path):
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [0, 1], color="tab:red")
    path = tmp_path / "figure.png"
    fig.savefig(path, dpi=50)
    plt.close(fig)
    return path


@pytest.mark.slow
def test_run_notebooks_writes_offline_html_pages(tmp_path, figure_png, monkeypatch):
    books = tmp_path / "notebooks"
    books.mkdir()
    tiny_notebook(books, figure_png)
    monkeypatch.setattr(notebooks, "NOTEBOOKS_DIR", books)
    lines = []
    runs = notebooks.run_notebooks("smoke", out_dir=tmp_path / "executed", html=True, html_dir=tmp_path / "html",
                                   timeout=300, log=lines.append)
    [run] = runs
    assert run.html == tmp_path / "html" / "01_tiny.html" and run.html.is_file()
    page = run.html.read_text(encoding="utf-8")
    assert "smoke" in page, "the papermill parameter reached the kernel"

    images = re.findall(r'<img[^>]+src="data:image/png;base64,([^"]+)"', page)
    assert len(images) == 1, "the figure is embedded"
    assert Image.open(io.BytesIO(base64.b64decode(images[0]))).size == Image.open(figure_png).size

    assert page.count("paperReproViewer.show(document.currentScript") == 1, "the view is in the page"
    assert "getContext(\"webgl\"" in page and '"faces":1280' in page, "with its viewer and its geometry"
    assert not re.search(r"<script[^>]*\bsrc=", page), "the page loads no script from anywhere"

    index = (tmp_path / "html" / "index.html").read_text(encoding="utf-8")
    assert 'href="01_tiny.html"' in index and "1. A tiny notebook" in index
    assert any("MB html" in line for line in lines) and "html pages in" in lines[-1]


def test_export_keeps_mathjax_only_for_tex(tmp_path):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# Plain")]
    nbformat.write(nb, tmp_path / "plain.ipynb")
    plain = notebooks.export_html(tmp_path / "plain.ipynb", tmp_path / "plain.html").read_text(encoding="utf-8")
    nb.cells = [nbformat.v4.new_markdown_cell("# TeX\n\n$|\\nabla f| = 1$")]
    nbformat.write(nb, tmp_path / "tex.ipynb")
    tex = notebooks.export_html(tmp_path / "tex.ipynb", tmp_path / "tex.html").read_text(encoding="utf-8")
    assert "mathjax" not in plain.lower() and "require.min.js" not in plain
    assert "mathjax" in tex.lower() and "require.min.js" not in tex
