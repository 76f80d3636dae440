"""Run the pip package ``mesh-to-sdf`` on one mesh, for ``bench/sdf.py --real --mesh-to-sdf``.

    python bench/_mesh_to_sdf_child.py IN.npz OUT.npy

``IN.npz`` holds ``v`` (V, 3), ``f`` (F, 3) and the query points ``p`` (N, 3) in the mesh's
frame; ``OUT.npy`` gets the field at ``p`` (N,) float32, **positive inside** (our convention;
mesh-to-sdf's own is negative inside), and the child prints its wall seconds as JSON.

A process of its own: mesh-to-sdf must be imported before pyrender and OpenGL, and it renders
100 depth scans of the mesh, here offscreen through OSMesa (``PYOPENGL_PLATFORM=osmesa``). It
is installed by the bench into ``build/bench-extras/mesh-to-sdf`` (never into the project's
environment) and found through ``PYTHONPATH``. Its defaults are used: surface points from the
scans, the sign from the normals of the 11 nearest scanned points.
"""

import json
import os
import sys
import time

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import mesh_to_sdf  # noqa: E402  (before anything imports pyrender or OpenGL)
import numpy as np  # noqa: E402
import trimesh  # noqa: E402


def main(src: str, dst: str) -> None:
    data = np.load(src)
    mesh = trimesh.Trimesh(data["v"], data["f"], process=False)
    t = time.perf_counter()
    field = mesh_to_sdf.mesh_to_sdf(mesh, np.ascontiguousarray(data["p"]))
    seconds = time.perf_counter() - t
    np.save(dst, -np.asarray(field, dtype=np.float32))
    print(json.dumps({"seconds": seconds}))


if __name__ == "__main__":
    main(*sys.argv[1:3])
