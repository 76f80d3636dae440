"""``paper-repro data``: build an SDF dataset (procedural shapes, ShapeNet, or your own meshes).

With no arguments it builds what the ``cpu`` profile trains on (the three procedural classes
at the profile's resolution and count) and says so. Examples::

    paper-repro data                                   # the cpu profile's dataset
    paper-repro data --profile paper                   # 64^3, 2048 shapes per class
    paper-repro data --source shapenet --shapenet-root ~/ShapeNetCore.v2 --resolution 64
    paper-repro data --source meshes --meshes ~/my_chairs --category my_chairs --resolution 32
    paper-repro data --profile cpu --set data.count=64   # any profile setting, changed once
    paper-repro data --source meshes --meshes ~/cad_parts --class parts --sdf-mode faces   # CAD soups, faster
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..config import SDF_MODES, DataConfig
from .args import add_profile_arguments, category_list, category_name, resolve_profile

HELP = "build an SDF dataset from procedural shapes, ShapeNet or a folder of your own meshes"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_profile_arguments(parser, help="take defaults (resolution, count, padding, seed, split) from a profile",
                          explicit=True,
                          set_help="the data section gives the defaults above")
    parser.add_argument("--source", choices=("procedural", "shapenet", "meshes"), default=None,
                        help="shape source (default: the profile's, procedural)")
    parser.add_argument("--categories", "--classes", dest="categories", type=category_list, default=None,
                        help="comma-separated categories (default: chair,table,car; --source meshes: --category)")
    parser.add_argument("--category", "--class", dest="category", type=category_name, default=None,
                        help="one category (with --source meshes: the name you give your category)")
    parser.add_argument("--meshes", type=Path, default=None,
                        help="--source meshes: folder searched recursively for mesh files (read by content)")
    parser.add_argument("--shapenet-root", type=Path, default=None,
                        help="ShapeNetCore v1/v2 tree (default: $PAPER_REPRO_SHAPENET)")
    parser.add_argument("--resolution", type=int, default=None, help="grid resolution R, 8..512 (default: profile's)")
    parser.add_argument("--count", type=int, default=None,
                        help="shapes per class (procedural default: profile's; files: all)")
    parser.add_argument("--out", type=Path, default=None, help="dataset folder (default: data/<source>/r<R>)")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: all cores; 1 is one worker, so that Ctrl-C stops at once)")
    parser.add_argument("--shard", default="0/1", help="build every n-th shape starting at i, as 'i/n' (default 0/1)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the procedural shapes and of the split")
    parser.add_argument("--padding", type=float, default=None, help="normalize_mesh padding, in [0, 0.45)")
    band = parser.add_mutually_exclusive_group()
    band.add_argument("--band", type=float, default=None,
                      help="store the SDF exact within this distance of the surface (unit-cube units) and "
                           "clamped beyond: several times faster; must be >= the truncation you train with "
                           "(default: the profile's data.sdf_band, exact everywhere for smoke and cpu)")
    band.add_argument("--exact", action="store_true", help="exact everywhere, whatever the profile's sdf_band")
    parser.add_argument("--part-voxels", type=float, default=None,
                        help="procedural: thinnest part in voxels of the grid (default: the profile's "
                             "data.min_part_voxels)")
    parser.add_argument("--sdf-mode", choices=SDF_MODES, default=None,
                        help="boundary: Eq. 1, distance to the solid's boundary; faces: distance to every face with "
                             "the winding-number sign (approximate on open meshes and soups, faster on CAD soups; "
                             "folder r<R>-faces) (default: the profile's data.sdf_mode, boundary)")
    parser.add_argument("--max-seconds", type=float, default=None,
                        help="SDF seconds per shape; a shape past it is reported as too slow and left for a rerun")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace a class folder that holds a dataset of other parameters")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Exit status 0 when every shape of this shard is done (bad meshes skipped and reported);
    1 when shapes are left to do (a killed worker, a full disk: rerun to resume) or none was
    built; 2 for bad arguments (raised as errors, printed by :mod:`paper_repro.cli`)."""
    from .. import paths
    from ..config import CATEGORIES
    from ..data.build import DatasetError, build_dataset
    from ..data.plan import dataset_folder

    profile = resolve_profile(args)
    profile_name, data = profile.name, profile.data
    source = args.source or data.source
    if args.category and args.categories:
        raise DatasetError("give --class or --classes, not both")
    classes = ([args.category] if args.category else
               args.categories if args.categories else
               [] if source == "meshes" else list(CATEGORIES))
    if source == "meshes" and not classes:
        raise DatasetError("--source meshes needs --class NAME (the name of your class)")
    if source == "meshes" and args.meshes is None:
        raise DatasetError("--source meshes needs --meshes DIR (the folder of your meshes)")
    resolution = data.resolution if args.resolution is None else args.resolution
    band = None if args.exact else data.sdf_band if args.band is None else args.band
    count = args.count if args.count is not None else (data.count if source == "procedural" else None)
    parts = data.min_part_voxels if args.part_voxels is None else args.part_voxels
    mode = data.sdf_mode if args.sdf_mode is None else args.sdf_mode
    out = args.out or dataset_folder(source, resolution, band=band, part_voxels=parts, sdf_mode=mode)
    root = args.meshes if source == "meshes" else (args.shapenet_root or paths.shapenet_root())
    if args.profile is None and args.resolution is None:
        print(f"paper-repro data: building the {profile_name} profile's dataset ({source}, {resolution}^3"
              + (f", exact within {band}" if band is not None else "")
              + (f", sdf mode {mode}" if mode != DataConfig.sdf_mode else "")
              + (f", {count} shapes per class" if count else "") + f") into {out}", file=sys.stderr)
    report = build_dataset(
        source, classes, resolution, count, out, workers=args.workers, shard=args.shard,
        seed=data.seed if args.seed is None else args.seed,
        padding=data.padding if args.padding is None else args.padding,
        root=root, split=data.split, band=band, overwrite=args.overwrite,
        progress=not args.no_progress, part_voxels=parts, max_seconds=args.max_seconds,
        sdf_mode=mode,
        isolate=True,  # even --workers 1 in a worker process: Ctrl-C stops inside a long shape
    )
    for c in report.classes.values():
        state = "merged" if c.merged else f"{c.pending} shapes pending (other shards or a rerun)"
        print(f"{c.category}: shard {args.shard}: {c.ok} ok ({c.built} built now, {c.reused} reused), "
              f"{c.skipped} skipped, {c.failed} failed; class {state}")
    print(f"{report.out_dir} in {report.seconds:.1f} s")
    failed = sum(c.failed for c in report.classes.values())
    if failed:
        print(f"paper-repro data: {failed} shapes could not be built for a fault of the environment (see above); "
              "rerun the same command to resume", file=sys.stderr)
        return 1
    in_shard = sum(c.in_shard for c in report.classes.values())
    return 0 if report.ok > 0 or in_shard == 0 else 1
