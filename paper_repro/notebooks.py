"""Execute the numbered notebooks in order: the engine behind ``make figures``.

Each notebook takes papermill parameters (``profile``, ``category``, ``seed``, ``train``) in
a cell tagged ``parameters``; the executed copies go to ``build/notebooks/<profile>/`` (not
in git) and the figures to :func:`paper_repro.paths.figures_dir`.

Usage::

    python -m paper_repro.notebooks --profile cpu            # all, in order
    python -m paper_repro.notebooks --profile smoke --only 04 --figures-dir /tmp/figs
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .paths import FIGURES_ENV, NOTEBOOKS_DIR, build_dir

__all__ = ["NotebookRun", "list_notebooks", "run_notebooks", "main"]


@dataclass(frozen=True)
class NotebookRun:
    """One executed notebook: its source, the executed copy, and the wall time in seconds."""

    source: Path
    output: Path
    seconds: float


def list_notebooks(only: list[str] | None = None) -> list[Path]:
    """The numbered notebooks (``NN_name.ipynb``) in order, optionally those whose name
    starts with one of ``only`` (e.g. ``["04", "05_surface"]``)."""
    books = sorted(p for p in NOTEBOOKS_DIR.glob("[0-9][0-9]_*.ipynb"))
    if only:
        books = [p for p in books if any(p.name.startswith(o) for o in only)]
        if not books:
            raise FileNotFoundError(f"no notebook in {NOTEBOOKS_DIR} starts with any of {only}")
    return books


def run_notebooks(
    profile: str = "cpu",
    *,
    only: list[str] | None = None,
    parameters: dict | None = None,
    out_dir: Path | None = None,
    figures_dir: Path | None = None,
    timeout: int = 3600,
    log=print,
) -> list[NotebookRun]:
    """Execute the notebooks in order with papermill; stop at the first that fails.

    Parameters
    ----------
    profile : profile name handed to every notebook.
    only : name prefixes selecting a subset (still run in numeric order).
    parameters : extra papermill parameters (``category``, ``seed``, ``train``).
    out_dir : where executed copies go (default ``build/notebooks/<profile>``).
    figures_dir : overrides ``$PAPER_REPRO_FIGURES`` for the kernels.
    """
    import papermill

    out_dir = Path(out_dir) if out_dir is not None else build_dir() / "notebooks" / profile
    out_dir.mkdir(parents=True, exist_ok=True)
    params = {"profile": profile, **(parameters or {})}
    saved_env = os.environ.get(FIGURES_ENV)
    if figures_dir is not None:
        os.environ[FIGURES_ENV] = str(Path(figures_dir).resolve())
    runs = []
    try:
        for book in list_notebooks(only):
            target = out_dir / book.name
            start = time.perf_counter()
            papermill.execute_notebook(
                str(book), str(target), parameters=params, cwd=str(NOTEBOOKS_DIR),
                kernel_name="python3", progress_bar=False, execution_timeout=timeout,
            )
            runs.append(NotebookRun(book, target, time.perf_counter() - start))
            log(f"{book.name:<32s} {runs[-1].seconds:7.1f} s")
    finally:
        if figures_dir is not None:
            if saved_env is None:
                os.environ.pop(FIGURES_ENV, None)
            else:
                os.environ[FIGURES_ENV] = saved_env
    log(f"{'total':<32s} {sum(r.seconds for r in runs):7.1f} s")
    return runs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_repro.notebooks", description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="cpu", help="smoke, cpu or paper (default cpu)")
    parser.add_argument("--only", nargs="*", help="notebook name prefixes to run, e.g. 04 05")
    parser.add_argument("--train", action="store_true", help="train instead of loading shipped checkpoints")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--figures-dir", type=Path, default=None)
    args = parser.parse_args(argv)
    params = {"train": bool(args.train)}
    if args.seed is not None:
        params["seed"] = args.seed
    try:
        run_notebooks(args.profile, only=args.only, parameters=params, figures_dir=args.figures_dir)
    except Exception as exc:  # papermill raises PapermillExecutionError naming the cell
        print(f"notebook run failed: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
