"""Novelty search: the exact nearest-training-shape search against the brute force it replaces.

    .venv/bin/python bench/novelty.py [--profile cpu64] [--category chair] [--samples 8] [--train N]
                                      [--points 2048] [--brute-samples K] [--dataset DIR] [--threads T]
                                      [--json PATH] [--quick]

Point sets as the evaluation makes them (:mod:`paper_repro.evaluation.measure`): the class's
training split meshed and sampled as the novelty column's training shapes (``--train``: the
first N of them; default all), and the first ``--samples`` test shapes as the reference
shapes whose own nearest-training distance the evaluation reports. Meshing a thousand 64^3
fields takes minutes, so the points are cached in ``<build>/bench/novelty/`` (keyed by the
dataset's manifest hash, class, split, count, points and seed).

Then, in the same process and on the same points, it times
:func:`paper_repro.metrics.nearest_training_chamfer` (the exact branch and bound) and the brute
force it replaced (``pairwise_chamfer(samples, training, backend="kdtree")`` and the row
minimum), checks that distances and indices agree bit for bit, and reports wall and CPU
seconds of both, their ratio, and the search's work: the share of the brute force's
nearest-neighbour point queries it made, how many candidates passed its first bound and how
many it computed in full. ``--brute-samples K`` times the brute force on the first K samples
only and scales its time by N / K (its cost is linear in the samples; agreement is checked
on those K).

``--quick`` uses analytic shapes (spheres and boxes of random sizes, 24^3, meshed the same
way) instead of a dataset.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

from paper_repro.config import load_profile
from paper_repro.data import load_manifest, load_split
from paper_repro.data.plan import dataset_folder
from paper_repro.evaluation.measure import _mesh_points, _Training
from paper_repro.geometry import scale_sdf
from paper_repro.grid import grid_points
from paper_repro.metrics import chamfer, nearest_training_chamfer, pairwise_chamfer
from paper_repro.paths import build_dir

from _common import machine, parse_with_quick, write_json  # bench/_common.py


def analytic_fields(n: int, resolution: int, seed: int) -> np.ndarray:
    """``(n, R, R, R)`` float32 raw signed distances (world units, positive inside) of spheres
    and boxes of random sizes and centres."""
    rng = np.random.default_rng(seed)
    p = grid_points(resolution)
    fields = []
    for i in range(n):
        centre = rng.uniform(-0.08, 0.08, size=3)
        if i % 2:
            f = rng.uniform(0.15, 0.35) - np.linalg.norm(p - centre, axis=1)
        else:
            f = np.min(rng.uniform(0.1, 0.3, size=3) - np.abs(p - centre), axis=1)
        fields.append(f.reshape(resolution, resolution, resolution))
    return np.stack(fields).astype(np.float32)


def cached_points(key: str, make) -> np.ndarray:
    """The points ``make()`` returns, cached as ``<build>/bench/novelty/<key>.npy``."""
    path = build_dir() / "bench" / "novelty" / f"{key}.npy"
    if path.is_file():
        return np.load(path)
    points = make()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npy")
    np.save(tmp, points)
    tmp.replace(path)
    return points


def point_sets(args) -> tuple[np.ndarray, np.ndarray, str]:
    """``samples (N, P, 3)``, ``training (T, P, 3)`` float32 and where they come from."""
    profile = load_profile(args.profile)
    truncation, seed = profile.data.truncation, 0
    if args.quick:
        fields = analytic_fields(args.samples + args.train, 24, seed)
        samples = _mesh_points(scale_sdf(fields[:args.samples], truncation), "sdf", args.points, seed, 0)[2]
        training = _Training.of(fields[args.samples:], truncation, args.points, seed).points
        return samples, training, f"analytic spheres and boxes, 24^3, truncation {truncation}"
    data = profile.data
    dataset = Path(args.dataset) if args.dataset else dataset_folder(
        data.source, data.resolution, None, data.sdf_band, data.min_part_voxels, data.sdf_mode)
    if not (dataset / args.category / "manifest.json").is_file():
        raise SystemExit(f"no {args.category} dataset at {dataset}: build it with `paper-repro data --profile "
                         f"{args.profile}`, pass --dataset DIR, or run with --quick")
    manifest = load_manifest(dataset, args.category)
    digest = manifest["manifest_hash"][:16]

    def split_points(split: str, count: int | None, stream_of):
        lo, hi = manifest["splits"][split]
        count = hi - lo if count is None else min(count, hi - lo)
        key = f"{args.category}-{digest}-{split}{count}-p{args.points}-s{seed}"
        return cached_points(key, lambda: stream_of(np.asarray(load_split(dataset, args.category, split)[:count])))

    # The evaluation's streams: the reference (test) shapes 0, the training shapes their own.
    samples = split_points("test", args.samples,
                           lambda f: _mesh_points(scale_sdf(f, truncation), "sdf", args.points, seed, 0)[2])
    training = split_points("train", args.train, lambda f: _Training.of(f, truncation, args.points, seed).points)
    return samples, training, f"{dataset / args.category} (test shapes vs training split)"


def timed(f):
    """``(f(), wall seconds, CPU seconds of the process)``."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = f()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def brute_force(samples: np.ndarray, training: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`nearest_training_chamfer` computed before the search: the full matrix."""
    d = pairwise_chamfer(samples, training, backend="kdtree")
    index = d.argmin(axis=1)
    return d[np.arange(len(d)), index], index


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="cpu64")
    parser.add_argument("--category", default="chair")
    parser.add_argument("--samples", type=int, default=8, help="test shapes searched for (rows)")
    parser.add_argument("--train", type=int, default=None, help="training shapes (default: the whole split)")
    parser.add_argument("--points", type=int, default=2048)
    parser.add_argument("--brute-samples", type=int, default=None,
                        help="time the brute force on the first K samples only, scaled to all (default: all)")
    parser.add_argument("--dataset", default=None, help="dataset folder (default: the profile's under the data root)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads, the searches' thread count")
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parse_with_quick(parser, argv, {"profile": "smoke", "samples": 3, "train": 12, "points": 256,
                                           "brute_samples": 2})
    if args.threads:
        torch.set_num_threads(args.threads)
    samples, training, source = point_sets(args)
    n, t = len(samples), len(training)
    k = n if args.brute_samples is None else max(1, min(args.brute_samples, n))

    (distance, index), wall_new, cpu_new = timed(lambda: nearest_training_chamfer(samples, training))
    (brute_d, brute_i), wall_brute, cpu_brute = timed(lambda: brute_force(samples[:k], training))
    agree = bool(np.array_equal(index[:k], brute_i) and distance[:k].tobytes() == brute_d.tobytes())
    counts: dict = {}
    chamfer._nearest_chamfer_kdtree(samples.astype(np.float64), training.astype(np.float64), counts)
    scale = n / k
    report = {
        "source": source, "samples": n, "training": t, "points": args.points, "brute_samples": k,
        "threads": torch.get_num_threads(), "machine": machine(),
        "search_wall_s": wall_new, "search_cpu_s": cpu_new,
        "brute_wall_s": wall_brute * scale, "brute_cpu_s": cpu_brute * scale, "brute_scaled": k < n,
        "speedup_wall": wall_brute * scale / wall_new, "speedup_cpu": cpu_brute * scale / cpu_new,
        "agree": agree, "query_fraction": counts["point_queries"] / counts["brute_point_queries"],
        "refined_per_sample": counts["refined"] / max(n, 1), "full_per_sample": counts["full"] / max(n, 1),
        "median_nearest_cd": float(np.median(distance)),
    }
    scaled = f" (timed on {k}, x {scale:.3g})" if k < n else ""
    print(f"## novelty search: {n} samples x {t} training shapes x {args.points} points, "
          f"{report['threads']} threads, {report['machine']}\n\n{source}\n")
    print("| | wall s | CPU s |\n|---|---|---|")
    print(f"| brute force (full matrix){scaled} | {report['brute_wall_s']:.2f} | {report['brute_cpu_s']:.2f} |")
    print(f"| exact search | {wall_new:.2f} | {cpu_new:.2f} |")
    print(f"| ratio | {report['speedup_wall']:.1f}x | {report['speedup_cpu']:.1f}x |\n")
    print(f"identical to the brute force (distance bit for bit, index): {agree}")
    print(f"point queries: {100 * report['query_fraction']:.2f} % of the brute force's; per sample "
          f"{report['refined_per_sample']:.1f} of {t} candidates refined past the first bound, "
          f"{report['full_per_sample']:.1f} computed in full; median nearest CD {report['median_nearest_cd']:.3g}")
    write_json(args.json, report)
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
