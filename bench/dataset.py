"""Dataset build throughput (procedural shapes per minute) and how whole the data is.

    .venv/bin/python bench/dataset.py [--count 8] [--resolutions 32,64] [--workers 1,2]
                                      [--bands exact,0.125] [--pieces] [--json PATH] [--quick]
                                      [--chosen K [--chosen-profiles smoke,cpu64] [--chosen-full-count N]]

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

``--chosen K`` times, for each of ``--chosen-profiles``, what a figure that shows ``K``
training chairs costs from a data folder where nothing is built:
:func:`paper_repro.data.ensure_shapes` of the first ``K`` (built alone), the same call again
(read from the cached ``shapes/`` files), then a full build of the class into another fresh
folder (:func:`~paper_repro.data.ensure_dataset`; ``--chosen-full-count N`` builds a class of
``N`` shapes instead of the profile's ``data.count``, whose time is then scaled up to it) and
the same ``K`` read from its merged array. Everything runs in this process with one worker, so
the CPU seconds compare like with like; the wall seconds add whatever else the machine runs.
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
from paper_repro.config import CATEGORIES, load_profile
from paper_repro.data import build_dataset, ensure_dataset, ensure_shapes, load_split, make_shape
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


def timed(fn, *args, **kwargs) -> tuple[float, float]:
    """``(wall, cpu)`` seconds of ``fn(*args, **kwargs)`` in this process."""
    wall, cpu = time.perf_counter(), time.process_time()
    fn(*args, **kwargs)
    return time.perf_counter() - wall, time.process_time() - cpu


def chosen_vs_full(profile_name: str, k: int, full_count: int | None, category: str = "chair") -> dict:
    """Seconds of ``ensure_shapes`` of ``k`` training shapes from nothing, cached and merged,
    against a full build of the class (module docstring, ``--chosen``)."""
    profile = load_profile(profile_name)
    count = profile.data.count
    small = load_profile(profile_name, data={"count": full_count}) if full_count else profile
    out = {"profile": profile_name, "resolution": profile.data.resolution, "class_shapes": count, "chosen": k,
           "full_built": small.data.count}
    with tempfile.TemporaryDirectory(prefix="bench_chosen_") as tmp:
        out["chosen_s"] = timed(ensure_shapes, profile, category, range(k), split="train", root=Path(tmp) / "a")
        out["cached_s"] = timed(ensure_shapes, profile, category, range(k), split="train", root=Path(tmp) / "a")
        wall, cpu = timed(ensure_dataset, small, [category], root=Path(tmp) / "b", workers=1, progress=False)
        scale = count / small.data.count
        out["full_s"] = (wall * scale, cpu * scale)
        folder = ensure_dataset(small, [category], root=Path(tmp) / "b", progress=False)
        out["merged_s"] = timed(ensure_shapes, small, category, range(k), split="train", dataset=folder)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=8, help="shapes per class (default 8, i.e. 24 shapes)")
    parser.add_argument("--resolutions", default="32,64")
    parser.add_argument("--workers", default=None, help="comma-separated worker counts (default: all cores)")
    parser.add_argument("--bands", default="exact", help="comma-separated: exact, or a band in unit-cube units")
    parser.add_argument("--pieces", action="store_true", help="also measure the largest-piece share of the data")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--chosen", type=int, default=0,
                        help="also time ensure_shapes of this many training chairs against a full class build")
    parser.add_argument("--chosen-profiles", default="smoke,cpu64", help="comma-separated profiles for --chosen")
    parser.add_argument("--chosen-full-count", type=int, default=None,
                        help="build a class of this many shapes for the full-build time, scaled up to the profile's "
                             "count (default: the profile's count)")
    args = parse_with_quick(parser, argv, {"count": 1, "resolutions": "16", "workers": "1", "pieces": True,
                                           "chosen": 2, "chosen_profiles": "smoke", "chosen_full_count": 4})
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
    chosen = [chosen_vs_full(name, args.chosen, args.chosen_full_count) for name in args.chosen_profiles.split(",")
              ] if args.chosen else []
    if chosen:
        print(f"\n{args.chosen} training chairs for a figure, one worker in this process: wall / CPU seconds "
              "(full class: built at the count shown, scaled to the class)\n")
        print("| profile | R | class shapes | chosen, nothing built | again, cached | full class build (built) "
              "| chosen, from the merged class |")
        print("|---|---|---|---|---|---|---|")
        for c in chosen:
            cells = [f"{c[k][0]:.2f} / {c[k][1]:.2f}" for k in ("chosen_s", "cached_s", "full_s", "merged_s")]
            cells[2] += f" ({c['full_built']})"
            print(f"| {c['profile']} | {c['resolution']} | {c['class_shapes']} | " + " | ".join(cells) + " |")
    if args.json:
        args.json.write_text(json.dumps({"builds": rows, "chosen": chosen} if chosen else rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
