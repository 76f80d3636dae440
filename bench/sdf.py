"""Benchmark: ``paper_repro.geometry.mesh_to_sdf`` against ``igl.signed_distance``.

    python bench/sdf.py [--resolutions 64 128] [--repeat 3] [--meshes spot.obj counter.stl]

On the test meshes of ``assets/meshes`` (each normalized by ``normalize_mesh``),
at every resolution, this times

- ``igl``: ``igl.signed_distance(P, V, F, SIGNED_DISTANCE_TYPE_WINDING_NUMBER)``, sign flipped
  to our positive-inside convention;
- ``ours``: ``mesh_to_sdf(V, F, R)`` (Eq. 1: hidden faces clipped);
- ``ours-all``: ``mesh_to_sdf(V, F, R, clip_hidden=False)``, distance to every face, which is
  what the reference and ``igl`` measure;

and compares each with the reference: the exact unsigned distance to every face (libigl's
AABB tree) signed by the exact winding number (``w > 1/2`` inside). Columns: best wall time of
``--repeat`` interleaved runs, speed-up over ``igl``, max |error|, and sign agreement with the
exact winding number (points exactly on the surface excluded). ``ours`` measures Eq. 1, the
distance to the solid's boundary, which is never nearer than the distance to all faces: where a
hidden face is nearest it moves away from zero. The last column counts those points and their
largest move ("moved in" would be an error); ``max err`` of ``ours`` is over the other points.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import igl
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from paper_repro.geometry import load_mesh, mesh_to_sdf, normalize_mesh  # noqa: E402
from paper_repro.grid import grid_points  # noqa: E402
from paper_repro.paths import MESHES_DIR  # noqa: E402

MESHES = ("chair_6boxes.obj", "fuze.obj", "spot.obj", "spot_holes.obj", "counter.stl")


def cases(args):
    """Yield ``(name, vertices, faces, R, grid points)`` for every mesh and resolution asked,
    each mesh normalised into the unit cube as the dataset builder does."""
    for name in args.meshes:
        v, f = load_mesh(MESHES_DIR / name)
        v, _ = normalize_mesh(v)
        for r in args.resolutions:
            yield name, v, f, r, grid_points(r)


def best_time(fn, repeat: int):
    """(result of the last call, best wall time over ``repeat`` calls)."""
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return out, best


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--resolutions", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--meshes", nargs="+", default=list(MESHES))
    ap.add_argument("--no-winding", dest="winding", action="store_false",
                    help="skip the second table (exact vs fast winding number, sign modes)")
    args = ap.parse_args(argv)

    header = (f"{'mesh':<16}{'faces':>7}{'R':>5} | {'method':<9}{'time s':>8}{'speed-up':>9}"
              f"{'max err':>10}{'sign ok':>9} | points moved by clipping hidden faces")
    print(header)
    print("-" * len(header))
    for name, v, f, r, p in cases(args):
        d2, _, _ = igl.point_mesh_squared_distance(p, v, f)
        w = igl.winding_number(v, f, p)
        ref = np.where(w > 0.5, 1.0, -1.0) * np.sqrt(d2)
        inside = w > 0.5
        off_surface = d2 > 1e-20

        def run_igl():
            return -igl.signed_distance(p, v, f, igl.SIGNED_DISTANCE_TYPE_WINDING_NUMBER)[0]

        runs = {"igl": run_igl,
                "ours": lambda: mesh_to_sdf(v, f, r).ravel(),
                "ours-all": lambda: mesh_to_sdf(v, f, r, clip_hidden=False).ravel()}
        times = {k: np.inf for k in runs}
        fields = {}
        for _ in range(args.repeat):  # interleaved, so load changes hit every method alike
            for k, fn in runs.items():
                fields[k], t = best_time(fn, 1)
                times[k] = min(times[k], t)
        for k in runs:
            field = fields[k].astype(np.float64)
            err = np.abs(field - ref)
            sign_ok = np.mean(((field > 0) == inside)[off_surface])
            note = ""
            if k == "ours":  # Eq. 1 can only move values away from zero (less surface)
                grown = np.abs(field) - np.abs(ref) > 2e-7
                shrunk = int((np.abs(field) - np.abs(ref) < -2e-7).sum())
                note = f"{int(grown.sum())} moved out, up to {err[grown].max():.1e}" if grown.any() else "none"
                note += f"; {shrunk} moved in" if shrunk else ""
                err = err[~grown]
            print(f"{name:<16}{len(f):>7}{r:>5} | {k:<9}{times[k]:>8.2f}{times['igl'] / times[k]:>8.2f}x"
                  f"{(err.max() if len(err) else 0.0):>10.1e}{100 * sign_ok:>8.3f}% | {note}")
        sys.stdout.flush()
    if args.winding:
        winding_table(args)


def winding_table(args) -> None:
    """Sign by exact vs fast winding number, and the three ``sign`` modes of ``mesh_to_sdf``.

    ``fwn raw``: libigl's fast winding number alone (tree build + query), its max deviation from
    the exact one and how many grid points it puts on the wrong side of 1/2. Then the total
    time of ``mesh_to_sdf`` with each ``sign`` mode and its sign agreement with the exact ``w``.
    """
    print()
    header = (f"{'mesh':<16}{'R':>5} | {'exact w s':>9}{'fwn raw s':>10}{'fwn max dev':>12}{'fwn wrong':>10} | "
              f"{'sdf exact s':>11}{'fast s':>8}{'auto s':>8}{'signs ok (exact/fast/auto)':>30}")
    print(header)
    print("-" * len(header))
    for name, v, f, r, p in cases(args):
        w, t_exact = best_time(lambda: igl.winding_number(v, f, p), 1)

        def fwn():
            tree = igl.FastWindingNumberBVH()
            tree.init(v, f)
            return tree.winding_number(p)

        wf, t_fast = best_time(fwn, 1)
        on = igl.point_mesh_squared_distance(p, v, f)[0] > 1e-20
        wrong = int((((wf > 0.5) != (w > 0.5)) & on).sum())
        times, ok = [], []
        for mode in ("exact", "fast", "auto"):
            sdf, t = best_time(lambda: mesh_to_sdf(v, f, r, sign=mode).ravel(), 1)
            times.append(t)
            ok.append(100 * np.mean(((sdf > 0) == (w > 0.5))[on]))
        print(f"{name:<16}{r:>5} | {t_exact:>9.2f}{t_fast:>10.2f}{np.abs(wf - w).max():>12.1e}{wrong:>10} | "
              f"{times[0]:>11.2f}{times[1]:>8.2f}{times[2]:>8.2f}{'/'.join(f'{x:.3f}' for x in ok):>30}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
