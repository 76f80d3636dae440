"""``paper-repro evaluate --profile cpu --out results/ [--categories ...] [--n N] [--seed S] [--boot B]
[--set SECTION.KEY=VALUE]``: the ablation table (:func:`paper_repro.evaluation.evaluate`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .args import add_profile_arguments, resolve_profile

HELP = "metrics and the ablation table"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..config import CATEGORIES

    add_profile_arguments(parser, help="profile of the data and models",
                          set_help="recorded in evaluation.json; models trained for the evaluation train with it")
    parser.add_argument("--out", type=Path, default=None,
                        help="output root; files go to OUT/<profile>/ (default: results/, smoke: build/results/)")
    parser.add_argument("--categories", "--classes", dest="categories", default=",".join(CATEGORIES),
                        help="comma-separated categories (default: all)")
    parser.add_argument("--n", type=int, default=None, help="samples per row (default: the test split's size)")
    parser.add_argument("--seed", type=int, default=0, help="seed of latents, points and bootstrap (default 0)")
    parser.add_argument("--boot", type=int, default=1000, help="bootstrap replicates (default 1000)")
    parser.add_argument("--points", type=int, default=2048, help="surface points per shape (default 2048)")
    parser.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument("--train", action="store_true", help="retrain the models instead of using shipped ones")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    """Run ``paper-repro evaluate``; 0 on success. Bad arguments raise
    :class:`~paper_repro.evaluation.EvaluationError` (exit 2 in :mod:`paper_repro.cli`)."""
    from ..evaluation import evaluate

    categories = [c.strip() for c in args.categories.split(",") if c.strip()]
    profile = resolve_profile(args)
    try:
        results = evaluate(profile, categories, n=args.n, points=args.points, seed=args.seed, n_boot=args.boot,
                           device=args.device, out_dir=args.out, train=args.train, progress=not args.no_progress)
    except FileNotFoundError as exc:  # a missing input file is the user's to fix: exit 2, as always
        print(f"paper-repro evaluate: error: {exc}", file=sys.stderr)
        return 2
    for category, entry in results.classes.items():
        print(f"{category}: {entry.n} samples per row, {entry.timings['total']:.1f} s")
    print(f"wrote {results.files['json']} and {results.files['markdown']} in {results.timings['total']:.1f} s")
    return 0
