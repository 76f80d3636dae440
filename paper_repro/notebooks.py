"""Execute the numbered notebooks in order: the engine behind ``make figures`` and
``make notebooks-html``.

Each notebook (but ``00_index``, the reading order, which holds no code and is not run)
takes papermill parameters (``profile``, ``category``, ``seed``, ``train``) in a cell tagged
``parameters``; the executed copies go to ``build/notebooks/<profile>/`` (not
in git) and the figures to :func:`paper_repro.paths.figures_dir`. With ``html=True``
(``--html``) each executed notebook is also written as one static, self-contained HTML page
under ``build/html/<profile>/`` (:func:`export_html`), with an ``index.html``: the figures are
embedded images and the interactive views (:func:`paper_repro.render.show`) keep working
offline.

Usage::

    python -m paper_repro.notebooks --profile cpu            # all, in order
    python -m paper_repro.notebooks --profile smoke --only 04 --figures-dir /tmp/figs
    python -m paper_repro.notebooks --profile cpu --html     # and build/html/cpu/*.html
"""

from __future__ import annotations

import argparse
import html as html_text
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .config import DEFAULT_PROFILE, PROFILES
from .io import atomic_write_text
from .paths import FIGURES_ENV, INDEX_NOTEBOOK, NOTEBOOKS_DIR, build_dir
from .provenance import DirtyTreeError, check_clean_for_figures

__all__ = ["HTML_DIRNAME", "NotebookRun", "list_notebooks", "run_notebooks", "export_html", "main"]

#: Folder under :func:`~paper_repro.paths.build_dir` of the HTML export: ``<build>/html/<profile>/``.
HTML_DIRNAME = "html"

# nbconvert's JupyterLab page without what would reach the network for nothing: require.js
# (only ipywidgets need it; the views here are plain scripts) and, unless a markdown cell has
# TeX, MathJax. The page then loads nothing from a CDN.
_OFFLINE_TEMPLATE = """{%- extends 'lab/index.html.j2' -%}
{%- block html_head_js_requirejs -%}{%- endblock html_head_js_requirejs -%}
{%- block html_head_js_mathjax -%}{%- if resources.needs_math -%}{{ super() }}{%- endif -%}{%- endblock html_head_js_mathjax -%}
"""


@dataclass(frozen=True)
class NotebookRun:
    """One executed notebook: its source, the executed copy, the wall time in seconds, and its
    HTML page (None unless exported)."""

    source: Path
    output: Path
    seconds: float
    html: Path | None = None


def list_notebooks(only: list[str] | None = None) -> list[Path]:
    """The numbered notebooks (``NN_name.ipynb``) that run, in order, optionally those whose
    name starts with one of ``only`` (e.g. ``["04", "05_surface"]``). The index
    (:data:`~paper_repro.paths.INDEX_NOTEBOOK`) is not one of them: it has no code to run."""
    books = sorted(p for p in NOTEBOOKS_DIR.glob("[0-9][0-9]_*.ipynb") if p.name != INDEX_NOTEBOOK.name)
    if only:
        books = [p for p in books if any(p.name.startswith(o) for o in only)]
        if not books:
            raise FileNotFoundError(f"no notebook in {NOTEBOOKS_DIR} starts with any of {only}")
    return books


def run_notebooks(
    profile: str = DEFAULT_PROFILE,
    *,
    only: list[str] | None = None,
    parameters: dict | None = None,
    out_dir: Path | None = None,
    figures_dir: Path | None = None,
    html: bool = False,
    html_dir: Path | None = None,
    timeout: int = 3600,
    allow_dirty: bool = False,
    log=print,
) -> list[NotebookRun]:
    """Execute the notebooks in order with papermill; stop at the first that fails.

    Each notebook gets the parameters its ``parameters`` cell declares, of ``profile`` and
    ``parameters`` (papermill warns about any other). Kernels talk to this process over Unix
    sockets (IPC), not over TCP on localhost (where any local user could connect, and
    ipykernel warns that nothing is encrypted).

    Parameters
    ----------
    profile : profile name handed to every notebook.
    only : name prefixes selecting a subset (still run in numeric order).
    parameters : extra papermill parameters (``category``, ``seed``, ``train``).
    out_dir : where executed copies go (default ``build/notebooks/<profile>``).
    figures_dir : overrides ``$PAPER_REPRO_FIGURES`` for the kernels.
    html : also write each executed notebook as a static HTML page (:func:`export_html`),
        and an ``index.html`` of the pages.
    html_dir : where the pages go (default ``build/html/<profile>``).
    allow_dirty : write into the committed ``figures/`` even from a working tree with
        uncommitted changes (each figure then records ``<commit>+dirty`` and warns).

    Raises
    ------
    DirtyTreeError
        before running anything, when the figures would go into the committed ``figures/``
        from a working tree with uncommitted changes and not ``allow_dirty``.
    """
    import papermill

    if not allow_dirty:
        check_clean_for_figures(figures_dir)

    out_dir = Path(out_dir) if out_dir is not None else build_dir() / "notebooks" / profile
    out_dir.mkdir(parents=True, exist_ok=True)
    html_dir = Path(html_dir) if html_dir is not None else build_dir() / HTML_DIRNAME / profile
    params = {"profile": profile, **(parameters or {})}
    saved_env = os.environ.get(FIGURES_ENV)
    if figures_dir is not None:
        os.environ[FIGURES_ENV] = str(Path(figures_dir).resolve())
    runs = []
    try:
        for book in list_notebooks(only):
            target = out_dir / book.name
            declared = papermill.inspect_notebook(str(book))
            start = time.perf_counter()
            papermill.execute_notebook(
                str(book), str(target), parameters={k: v for k, v in params.items() if k in declared},
                cwd=str(NOTEBOOKS_DIR), kernel_name="python3", progress_bar=False, execution_timeout=timeout,
                kernel_manager_class=_ipc_kernel_manager(),
            )
            seconds = time.perf_counter() - start
            page = export_html(target, html_dir / f"{book.stem}.html") if html else None
            runs.append(NotebookRun(book, target, seconds, page))
            size = f"  {page.stat().st_size / 1e6:6.2f} MB html" if page else ""
            log(f"{book.name:<32s} {seconds:7.1f} s{size}")
    finally:
        if figures_dir is not None:
            if saved_env is None:
                os.environ.pop(FIGURES_ENV, None)
            else:
                os.environ[FIGURES_ENV] = saved_env
    log(f"{'total':<32s} {sum(r.seconds for r in runs):7.1f} s")
    if html and runs:
        index = _write_index(html_dir, profile, runs)
        total = sum(r.html.stat().st_size for r in runs) + index.stat().st_size
        log(f"html pages in {html_dir}: {total / 1e6:.2f} MB")
    return runs


def _ipc_kernel_manager():
    """jupyter_client's kernel manager (the one nbclient uses), on the IPC transport."""
    from jupyter_client import AsyncKernelManager
    from traitlets import Unicode

    class IPCKernelManager(AsyncKernelManager):
        transport = Unicode("ipc")

        async def _async_interrupt_kernel(self) -> None:
            # jupyter_client sends SIGINT before every shutdown request (to stop a busy cell);
            # our kernels are idle by then (nbclient interrupts a timed-out cell itself), and
            # an idle ipykernel sometimes logs that SIGINT as "[IPKernelApp] ERROR |
            # KeyboardInterrupt". Shutdown still escalates to SIGTERM and SIGKILL.
            if not self.shutting_down:
                await super()._async_interrupt_kernel()

    return IPCKernelManager


def export_html(notebook: Path, target: Path) -> Path:
    """Write an executed notebook as one static HTML page (nbconvert's JupyterLab look).

    The page is self-contained: figures are the outputs' PNGs, inline as base64 (as are images
    in markdown), and interactive views (:func:`paper_repro.render.show`) are inline scripts.
    It loads nothing from the network (nbconvert's require.js is left out; MathJax is kept
    only for notebooks with TeX in their markdown).

    Returns
    -------
    Path
        ``target``, written atomically.
    """
    import jinja2
    import nbformat
    from nbconvert import HTMLExporter

    nb = nbformat.read(notebook, as_version=4)
    exporter = HTMLExporter(template_name="lab", template_file="offline.html.j2", embed_images=True,
                            extra_loaders=[jinja2.DictLoader({"offline.html.j2": _OFFLINE_TEMPLATE})])
    needs_math = any("$" in cell.source for cell in nb.cells if cell.cell_type == "markdown")
    body, _ = exporter.from_notebook_node(nb, resources={"needs_math": needs_math})
    return atomic_write_text(target, body)


def _write_index(html_dir: Path, profile: str, runs: list[NotebookRun]) -> Path:
    """``index.html``: a link to every page, titled by the notebook's first heading."""
    import nbformat

    items = []
    for run in runs:
        first = nbformat.read(run.output, as_version=4).cells[0].source.splitlines()
        title = first[0].lstrip("# ").strip() if first else run.source.stem
        items.append(f'<li><a href="{run.html.name}">{html_text.escape(title)}</a> '
                     f"({run.html.stat().st_size / 1e6:.2f} MB)</li>")
    page = (f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>paper_repro notebooks ({profile})</title>'
            f"</head>\n<body><h1>paper_repro notebooks, profile <code>{profile}</code></h1>\n<ul>\n"
            + "\n".join(items) + "\n</ul></body></html>\n")
    return atomic_write_text(html_dir / "index.html", page)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_repro.notebooks", description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default=DEFAULT_PROFILE,
                        help=f"{', '.join(PROFILES)} (default {DEFAULT_PROFILE})")
    parser.add_argument("--only", nargs="*", help="notebook name prefixes to run, e.g. 04 05")
    parser.add_argument("--train", action="store_true", help="train instead of loading shipped checkpoints")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--figures-dir", type=Path, default=None)
    parser.add_argument("--html", action="store_true",
                        help=f"also write each executed notebook as HTML under build/{HTML_DIRNAME}/<profile>/")
    parser.add_argument("--allow-dirty", action="store_true",
                        help="write into the committed figures/ from a working tree with uncommitted changes")
    args = parser.parse_args(argv)
    params = {"train": bool(args.train)}
    if args.seed is not None:
        params["seed"] = args.seed
    try:
        run_notebooks(args.profile, only=args.only, parameters=params, figures_dir=args.figures_dir, html=args.html,
                      allow_dirty=args.allow_dirty)
    except DirtyTreeError as exc:
        print(f"{parser.prog}: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # papermill raises PapermillExecutionError naming the cell
        print(f"notebook run failed: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
