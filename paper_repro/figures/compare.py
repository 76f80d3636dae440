"""Rebuilt figures against the committed ones, pixel by pixel: the check behind the claim that
``make figures`` gives back the committed PNGs to within 1/255 (``make figures-match``).

Usage::

    python -m paper_repro.notebooks --profile cpu --figures-dir build/figures-match
    python -m paper_repro.figures.compare build/figures-match          # against figures/

Every PNG of the reference folder (default the committed ``figures/``) must be in the rebuilt
folder, of the same size, with no channel of any pixel more than ``tolerance`` levels (of
255) away. Exit status 0 when all match, 1 when one does not, 2 for a bad argument.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..paths import FIGURES_DIR

__all__ = ["FigureMatch", "compare_figures", "main"]


@dataclass(frozen=True)
class FigureMatch:
    """One reference figure against its rebuild.

    Attributes
    ----------
    name : the PNG's file name.
    status : ``"match"``, ``"differs"`` (some channel more than the tolerance away),
        ``"size"`` (the images differ in size) or ``"missing"`` (not rebuilt).
    max_diff : the largest difference of a channel in levels of 255 (None unless compared).
    share_over : fraction of the pixels with a channel more than the tolerance away.
    """

    name: str
    status: str
    max_diff: int | None = None
    share_over: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "match"


def _rgb(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=np.int16)


def compare_figures(rebuilt: str | Path, reference: str | Path = FIGURES_DIR, tolerance: int = 1) -> list[FigureMatch]:
    """Compare every ``*.png`` of ``reference`` with the PNG of the same name in ``rebuilt``.

    Parameters
    ----------
    rebuilt, reference : folders of PNGs.
    tolerance : the largest difference of a channel, in levels of 255, that still matches.

    Returns
    -------
    list of FigureMatch, one per reference PNG, in name order.
    """
    rebuilt, reference = Path(rebuilt), Path(reference)
    matches = []
    for ref in sorted(reference.glob("*.png")):
        new = rebuilt / ref.name
        if not new.is_file():
            matches.append(FigureMatch(ref.name, "missing"))
            continue
        a, b = _rgb(ref), _rgb(new)
        if a.shape != b.shape:
            matches.append(FigureMatch(ref.name, "size"))
            continue
        diff = np.abs(a - b).max(axis=2)
        over = float((diff > tolerance).mean())
        matches.append(FigureMatch(ref.name, "match" if over == 0 else "differs", int(diff.max()), over))
    return matches


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_repro.figures.compare",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("rebuilt", type=Path, help="folder of rebuilt PNGs")
    parser.add_argument("--reference", type=Path, default=FIGURES_DIR, help="folder of reference PNGs (figures/)")
    parser.add_argument("--tolerance", type=int, default=1, help="levels of 255 a channel may differ by (default 1)")
    args = parser.parse_args(argv)
    for flag, folder in (("rebuilt", args.rebuilt), ("--reference", args.reference)):
        if not folder.is_dir():
            print(f"{parser.prog}: {flag} {folder}: no such folder", file=sys.stderr)
            return 2
    if args.tolerance < 0:
        print(f"{parser.prog}: --tolerance must be >= 0, got {args.tolerance}", file=sys.stderr)
        return 2
    matches = compare_figures(args.rebuilt, args.reference, args.tolerance)
    if not matches:
        print(f"{parser.prog}: --reference {args.reference}: no PNG to compare", file=sys.stderr)
        return 2
    for m in matches:
        detail = "" if m.max_diff is None else f"  max {m.max_diff:3d}/255, {100 * m.share_over:6.3f} % over {args.tolerance}"
        print(f"{m.status:<8s} {m.name}{detail}")
    bad = [m for m in matches if not m.ok]
    print(f"{len(matches) - len(bad)} of {len(matches)} figures match {args.reference} within {args.tolerance}/255")
    return 1 if bad else 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
