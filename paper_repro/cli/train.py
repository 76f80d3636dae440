"""``paper-repro train lfg|hfg|voxel --profile cpu --class chair --out DIR ...``.

A thin wrapper over :func:`paper_repro.training.train`. Exit status: 0 trained (or nothing
left to train); 1 the run could not go on: it diverged (the last good checkpoint is kept),
or ``--out`` holds a run and neither ``--resume`` nor ``--overwrite`` was given; 2 a bad
argument or file (unknown profile, nothing to resume, a damaged checkpoint, a missing
dataset, a folder in use or not writable, no CUDA), reported by :mod:`paper_repro.cli`.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..kinds import KINDS
from .args import CATEGORY_HELP, add_profile_arguments, category_name, non_negative_int, resolve_profile

HELP = "train the LFG, the HFG or the voxel 3D-GAN baseline"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``paper-repro train``."""
    parser.add_argument("kind", choices=tuple(KINDS), help="which model to train")
    add_profile_arguments(parser, help="profile",
                          set_help="recorded in the run's config.yaml")
    parser.add_argument("--category", "--class", dest="category", default="chair", type=category_name,
                        help=CATEGORY_HELP)
    parser.add_argument("--out", type=Path, default=None,
                        help="run folder (default: build/runs/<profile>/<class>/<kind>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out (its checkpoint.pt must exist)")
    parser.add_argument("--overwrite", action="store_true", help="start afresh over an existing run in --out")
    parser.add_argument("--steps", type=int, default=None, help="generator updates to reach (default: profile)")
    parser.add_argument("--device", default=None, help="torch device (default: cuda when present, else cpu)")
    parser.add_argument("--data-root", type=Path, default=None, help="root of built datasets (default: data/)")
    parser.add_argument("--dataset-dir", type=Path, default=None, help="a built dataset folder to use as is")
    parser.add_argument("--deterministic", action="store_true", help="torch.use_deterministic_algorithms")
    parser.add_argument("--monitor", type=non_negative_int, default=32, metavar="N",
                        help="LFG and voxel: after every checkpoint, mesh N samples of fixed latents and log their "
                             "largest-piece share and set metrics against the validation split to quality.csv "
                             "(0: off; default 32)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _validation_fields(args: argparse.Namespace, profile):
    """The validation split the quality monitor compares samples with (the dataset is built by
    then: the monitor first measures after the first checkpoint)."""
    from ..data import ensure_dataset, load_split

    folder = args.dataset_dir if args.dataset_dir is not None else ensure_dataset(
        profile, [args.category], root=args.data_root, progress=False)
    return load_split(folder, args.category, "val", resolution=profile.data.resolution,
                      truncation=profile.data.truncation)


def run(args: argparse.Namespace) -> int:
    """Run :func:`~paper_repro.training.train` from parsed arguments."""
    from .. import training  # looked up at call time: tests replace training.train
    from ..evaluation import SURFACE_LEVELS, QualityMonitor
    from ..paths import run_dir

    profile = resolve_profile(args)
    monitor = None
    if args.monitor and args.kind in SURFACE_LEVELS:
        out = args.out if args.out is not None else run_dir(profile.name, args.category, args.kind)
        monitor = QualityMonitor(args.kind, profile, out, samples=args.monitor, seed=profile.train.seed,
                                 reference=lambda: _validation_fields(args, profile))
    try:
        result = training.train(args.kind, profile, args.category, args.out, device=args.device,
                                resume=args.resume, dataset_dir=args.dataset_dir, data_root=args.data_root,
                                steps=args.steps, progress=not args.no_progress, overwrite=args.overwrite,
                                deterministic=args.deterministic, on_checkpoint=monitor)
    except (training.TrainingDiverged, training.RunExistsError) as exc:
        print(f"paper-repro train: error: {exc}", file=sys.stderr)
        return 1
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"{result.kind} {result.category}: step {result.step}, skip rate {result.skip_rate:.2f}, "
              f"{result.seconds:.1f} s -> {result.checkpoint}")
    return 0
