"""Time the ablation of one class and measure its peak memory.

    .venv/bin/python bench/evaluate.py [--profile cpu] [--category chair] [--n N] [--boot 1000]
                                       [--points 2048] [--tracemalloc] [--json PATH] [--quick]

The dataset and the models are made ready first, untimed (the shipped checkpoints for the
``cpu`` profile; a ``cpu`` run refuses to start without them rather than train for hours;
``smoke`` trains its tiny models into ``$PAPER_REPRO_BUILD``). Then one call of
:func:`paper_repro.evaluation.evaluate` is timed, with its outputs in a scratch folder so that
``results/`` is left alone. Reported: wall time, its split by step (sampling, meshing,
surface points, Chamfer matrices, bootstrap, spectra, novelty), and the process's peak resident set
size (``ru_maxrss``) before and after the evaluation. ``--tracemalloc`` also traces Python
and numpy allocations (their peak; torch's are not traced), which slows the run, so its
wall time is not comparable.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import torch

from paper_repro.config import load_profile
from paper_repro.data import ensure_dataset, load_split
from paper_repro.evaluation import evaluate
from paper_repro.paths import WEIGHTS_NAME, checkpoint_dir
from paper_repro.kinds import KINDS
from paper_repro.pretrained import ensure_trained

from _common import machine, parse_with_quick, write_json  # bench/_common.py


def max_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="cpu")
    parser.add_argument("--category", default="chair")
    parser.add_argument("--n", type=int, default=None, help="samples per row (default: the test split's size)")
    parser.add_argument("--boot", type=int, default=1000)
    parser.add_argument("--points", type=int, default=2048)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--tracemalloc", action="store_true", help="also trace numpy/Python allocations")
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parse_with_quick(parser, argv, {"profile": "smoke", "n": 4, "boot": 20, "points": 256})

    if args.profile != "smoke":
        missing = [k for k in KINDS
                   if not (checkpoint_dir(args.profile, args.category, k) / WEIGHTS_NAME).is_file()]
        if missing:
            print(f"no shipped {args.profile} checkpoints for {args.category}: {', '.join(missing)} missing under "
                  f"{checkpoint_dir(args.profile, args.category, '')}; run with --profile smoke", file=sys.stderr)
            return 1
    profile = load_profile(args.profile)
    dataset = ensure_dataset(profile, [args.category], progress=False)
    for kind in KINDS:
        ensure_trained(kind, profile, args.category, progress=False)
    n_test = len(load_split(dataset, args.category, "test"))
    rss_before = max_rss_mib()

    if args.tracemalloc:
        tracemalloc.start()
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        results = evaluate(profile, [args.category], n=args.n, points=args.points, n_boot=args.boot,
                           device=args.device, out_dir=Path(out), progress=False)
        wall = time.perf_counter() - t0
    entry = results.classes[args.category]
    report = {
        "profile": args.profile, "category": args.category, "n_test": n_test, "n": entry.n,
        "points": args.points, "n_boot": args.boot, "device": args.device,
        "wall_s": wall, "timings_s": entry.timings,
        "max_rss_before_mib": rss_before, "max_rss_after_mib": max_rss_mib(),
        "tracemalloc_peak_mib": results.memory.get("tracemalloc_peak_mib"),
        "torch_threads": torch.get_num_threads(), "machine": machine(),
    }
    print(f"## evaluate: {args.profile} / {args.category}: {n_test} test shapes, {entry.n} samples per row, "
          f"{len(entry.rows)} rows, {args.points} points, {args.boot} bootstrap replicates\n")
    print("| step | seconds |\n|---|---|")
    for step, seconds in entry.timings.items():
        print(f"| {step} | {seconds:.2f} |")
    print(f"| wall (evaluate call) | {wall:.2f} |\n")
    print(f"peak RSS: {rss_before:.0f} MiB before, {report['max_rss_after_mib']:.0f} MiB after the evaluation"
          + (f"; tracemalloc peak {report['tracemalloc_peak_mib']:.0f} MiB" if args.tracemalloc else "")
          + f"; {report['torch_threads']} torch threads")
    write_json(args.json, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
