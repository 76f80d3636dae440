"""Dataset build throughput (procedural shapes per minute) and how whole the data is.

    .venv/bin/python bench/dataset.py [--count 8] [--resolutions 32,64] [--workers 1,2]
                                      [--bands exact,0.125] [--pieces] [--json PATH] [--quick]

Builds ``count`` shapes of each class (chair, table, car) from scratch into a temporary folder
with :func:`paper_repro.data.build.build_dataset`, the same code path as ``paper-repro data``:
generation, normalisation, ``mesh_to_sdf``, atomic writes and the merge, once per resolution,
band (``exact``: the field exact everywhere, as the cpu profile builds; a number: the builder's
``band``, as the paper profile's ``data.sdf_band``) and worker count (for the scaling in
workers). Process start-up is included, so small counts understate the steady rate. Also
prints the mean in-process time of one shape per class (generation + SDF only) to show where
the time goes.

``--pieces`` also meshes every stored field (marching cubes at 0, no smoothing, every piece
kept) and reports, per class, the median share of the surface area in the largest connected
piece and the fraction of shapes with a share of at least 0.9
(:func:`paper_repro.metrics.largest_piece_share`): whether the grid holds whole shapes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from paper_repro import geometry
from paper_repro.config import CATEGORIES
from paper_repro.data import build_dataset, load_split, make_shape
from paper_repro.mesh import field_to_mesh
from paper_repro.metrics import largest_piece_share

from _common import parse_with_quick  # bench/_common.py


def per_shape_seconds(category: str, resolution: int, band: float | None = None, n: int = 3) -> float:
    """Mean seconds of generate + normalise + SDF for one shape, in this process."""
    start = time.perf_counter()
    for i in range(n):
        shape = make_shape(category, 1000 + i, resolution=resolution)
        vertices, _ = geometry.normalize_mesh(shape.vertices)
        geometry.mesh_to_sdf(vertices, shape.faces, resolution, band=band)
    return (time.perf_counter() - start) / n


def piece_shares(dataset, category: str) -> dict:
    """Median largest-piece share and fraction of shapes >= 0.9 over every stored field."""
    shares = np.array([largest_piece_share(field_to_mesh(np.asarray(f), smooth="none", allow_empty=True))
                       for f in load_split(dataset, category, "all")])
    return {"n": int(len(shares)), "median": float(np.median(shares)), "whole": float(np.mean(shares >= 0.9)),
            "min": float(shares.min())}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=8, help="shapes per class (default 8, i.e. 24 shapes)")
    parser.add_argument("--resolutions", default="32,64")
    parser.add_argument("--workers", default=None, help="comma-separated worker counts (default: all cores)")
    parser.add_argument("--bands", default="exact", help="comma-separated: exact, or a band in unit-cube units")
    parser.add_argument("--pieces", action="store_true", help="also measure the largest-piece share of the data")
    parser.add_argument("--json", type=Path, default=None)
    args = parse_with_quick(parser, argv, {"count": 1, "resolutions": "16", "workers": "1", "pieces": True})
    counts = [int(w) for w in args.workers.split(",")] if args.workers else [len(os.sched_getaffinity(0))]
    bands = [None if b == "exact" else float(b) for b in args.bands.split(",")]
    rows = []
    for r in (int(x) for x in args.resolutions.split(",")):
        for band in bands:
            one = {c: per_shape_seconds(c, r, band) for c in CATEGORIES}
            for workers in counts:
                with tempfile.TemporaryDirectory(prefix=f"bench_dataset_r{r}_") as tmp:
                    start = time.perf_counter()
                    report = build_dataset("procedural", CATEGORIES, r, args.count, tmp, workers=workers,
                                           band=band, progress=False)
                    seconds = time.perf_counter() - start
                    pieces = {c: piece_shares(tmp, c) for c in CATEGORIES} if args.pieces else None
                n = sum(c.total for c in report.classes.values())
                rows.append({"resolution": r, "band": band, "shapes": n, "ok": report.ok, "workers": workers,
                             "seconds": seconds, "shapes_per_minute": 60 * n / seconds,
                             "seconds_per_shape_1proc": one, "pieces": pieces})
    print(f"\nprocedural dataset build, {platform.processor() or platform.machine()}, {os.cpu_count()} cores\n")
    print("| R | band | shapes | workers | wall s | shapes / min | 1-process s/shape: chair, table, car |")
    print("|---|---|---|---|---|---|---|")
    for row in rows:
        one = ", ".join(f"{row['seconds_per_shape_1proc'][c]:.2f}" for c in CATEGORIES)
        band = "exact" if row["band"] is None else f"{row['band']:g}"
        print(f"| {row['resolution']} | {band} | {row['shapes']} | {row['workers']} | {row['seconds']:.1f} | "
              f"{row['shapes_per_minute']:.0f} | {one} |")
    if args.pieces:
        print("\nshare of surface area in the largest piece (marching cubes of the stored SDF, unsmoothed)\n")
        print("| R | class | shapes | median | shapes >= 0.9 | min |")
        print("|---|---|---|---|---|---|")
        for row in rows:
            for c, p in row["pieces"].items():
                print(f"| {row['resolution']} | {c} | {p['n']} | {p['median']:.3f} | {p['whole']:.3f} | {p['min']:.3f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
