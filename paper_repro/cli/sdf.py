"""``paper-repro sdf MESH... --resolution R --out DIR``: signed distance grids of any meshes.

For each mesh (any file trimesh reads: OBJ, PLY, STL, OFF, GLB; read by content when the
extension says nothing) writes ``DIR/<stem>.npy``, the ``(R, R, R)`` float32 field indexed
``[x, y, z]`` at the cell centres of :mod:`paper_repro.grid`, positive inside, and
``DIR/<stem>.json``: resolution, extent, the normalization (scale and translation), band,
sign mode, faces, seconds. By default each mesh is normalized into the unit cube
(:func:`paper_repro.geometry.normalize_mesh`); ``--no-normalize`` keeps the mesh's units, on
the same cells mapped back into its frame (a cube of side ``longest side / (1 - 2 padding)``
centred at its bounding-box centre; the extent is in the JSON and in the message). A broken
mesh is reported by name and skipped; the exit status is 1 if any failed. ``--max-seconds``
stops a mesh past that many seconds of SDF and reports it as too slow, naming the stage (not
as bad input: nothing is written for it; exit status 3 if any was too slow and none failed);
``--sdf-mode faces`` gives the plain distance to every face with the winding-number sign, in
bounded time, and the JSON names the mode. Meshes are computed in worker processes, even
with ``-j 1``, so that Ctrl-C stops within a second inside a long mesh. The work is
:func:`paper_repro.geometry.write_sdf_files`; this module only parses.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..config import SDF_MODES, DataConfig

HELP = "signed distance grids (.npy + .json) of any meshes trimesh reads"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("meshes", nargs="+", metavar="MESH", help="mesh files (OBJ, PLY, STL, OFF, GLB, ...)")
    parser.add_argument("--resolution", "-r", type=int, default=64, help="grid resolution R (default 64)")
    parser.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder (created)")
    parser.add_argument("--no-normalize", dest="normalize", action="store_false",
                        help="keep the mesh's units: sample its own padded bounding cube, not the unit cube")
    parser.add_argument("--padding", type=float, default=0.05,
                        help="margin of the normalization on each side, fraction of the cube (default 0.05)")
    parser.add_argument("--band", type=float, default=None,
                        help="exact within this distance (unit-cube units), clamped beyond; default: exact everywhere")
    parser.add_argument("--sign", choices=("auto", "fast", "exact"), default="auto",
                        help="winding-number evaluation (default auto)")
    parser.add_argument("--sdf-mode", choices=SDF_MODES, default=DataConfig.sdf_mode,
                        help="boundary: Eq. 1, distance to the solid's boundary (default); faces: distance to every "
                             "face with the winding-number sign (approximate on soups, bounded time)")
    parser.add_argument("--max-seconds", type=float, default=None,
                        help="stop a mesh past this many seconds and report it as too slow (default: no limit)")
    parser.add_argument("--workers", "-j", type=int, default=1,
                        help="meshes computed in parallel, each in a worker process (default 1)")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no per-mesh lines")


def run(args: argparse.Namespace) -> int:
    from ..errors import ReproError, printable
    from ..geometry import SdfTooSlowRecord, write_sdf_files

    import math

    from ..data.plan import MAX_RESOLUTION, check_memory
    from ..locks import check_writable

    if not 1 <= args.resolution <= MAX_RESOLUTION:
        raise ReproError(f"--resolution must be in 1..{MAX_RESOLUTION}, got {args.resolution}")
    if args.workers < 1:
        raise ReproError(f"--workers must be at least 1, got {args.workers}")
    if args.band is not None and not (math.isfinite(args.band) and args.band > 0):
        raise ReproError(f"--band must be a positive, finite distance (unit-cube units), got {args.band}")
    if not 0 <= args.padding < 0.5:
        raise ReproError(f"--padding must be in [0, 0.5), got {args.padding}")
    if args.max_seconds is not None and not args.max_seconds > 0:
        raise ReproError(f"--max-seconds must be positive, got {args.max_seconds}")
    check_writable(args.out, "--out")
    check_memory(args.resolution, min(args.workers, len(args.meshes)), "--workers", "--resolution")
    results = write_sdf_files(args.meshes, args.out, args.resolution, workers=args.workers,
                              progress=not args.quiet, normalize=args.normalize, padding=args.padding,
                              band=args.band, sign=args.sign, mode=args.sdf_mode, max_seconds=args.max_seconds,
                              isolate=True)  # even -j 1 in a worker: Ctrl-C stops inside a long mesh
    failed = [p for p, r in results.items() if isinstance(r, str)]
    slow = [p for p, r in results.items() if isinstance(r, SdfTooSlowRecord)]
    if not args.quiet:
        for path, info in results.items():
            if isinstance(info, (str, SdfTooSlowRecord)):
                continue
            lo, hi = info.extent
            units = "unit cube" if info.normalized else "mesh units"
            print(f"{printable(path)}: {info.faces} faces -> {printable(Path(args.out) / Path(path).stem)}.npy "
                  f"({info.resolution}^3, {units}, extent {_fmt(lo)} .. {_fmt(hi)}, {info.seconds:.2f} s)")
    if slow:
        print(f"paper-repro sdf: {len(slow)} of {len(results)} meshes too slow (past --max-seconds "
              f"{args.max_seconds:g}; not written): {', '.join(slow)}", file=sys.stderr)
    if failed:
        print(f"paper-repro sdf: {len(failed)} of {len(results)} meshes failed: {', '.join(map(printable, failed))}",
              file=sys.stderr)
        return 1
    return 3 if slow else 0


def _fmt(x) -> str:
    return "(" + ", ".join(f"{c:.4g}" for c in x) + ")"
