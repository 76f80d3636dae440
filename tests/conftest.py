"""Fixtures shared by every test module, written once: analytic fields, the GL skip, and
``jobs_in_process`` for tests that inject faults into a command's jobs, ``pool_sizes`` to see
the worker pools a call started.

Signed distances follow the project's convention (``paper_repro.grid``): positive inside,
``(R, R, R)`` arrays indexed ``[x, y, z]`` over cell centres of ``[-0.5, 0.5]^3``.
Test modules import the helpers directly (``from conftest import sphere_sdf, needs_gl``).
"""

from __future__ import annotations

import numpy as np
import pytest

from paper_repro.grid import grid_points
from paper_repro.render import gl_unavailable_reason

__all__ = ["GL_REASON", "needs_gl", "sphere_sdf", "box_sdf", "random_spheres", "jobs_in_process",
           "pool_sizes"]

#: Why no offscreen GL context can be made here, or None when one can.
GL_REASON = gl_unavailable_reason()
#: Marks a test that renders; skipped (with the reason) where there is no offscreen GL.
needs_gl = pytest.mark.skipif(GL_REASON is not None, reason=f"no offscreen GL: {GL_REASON}")


def sphere_sdf(res: int, radius: float = 0.3, centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Exact SDF of a sphere: ``(res, res, res)`` float64, positive inside."""
    d = np.linalg.norm(grid_points(res) - np.asarray(centre, dtype=float), axis=1)
    return (radius - d).reshape((res,) * 3)


def box_sdf(res: int, half=(0.3, 0.2, 0.25), centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Exact SDF of an axis-aligned box of half-sides ``half``: ``(res, res, res)`` float64."""
    q = np.abs(grid_points(res) - np.asarray(centre, dtype=float)) - np.asarray(half, dtype=float)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    return -outside.reshape((res,) * 3)


def random_spheres(n: int, res: int, seed: int = 0) -> np.ndarray:
    """``(n, res, res, res)`` float32 SDFs of spheres of random radius in [0.15, 0.35] and
    centre in [-0.1, 0.1]^3 (seeded)."""
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.15, 0.35, n)
    centres = rng.uniform(-0.1, 0.1, (n, 3))
    return np.stack([sphere_sdf(res, r, c) for r, c in zip(radii, centres)]).astype(np.float32)


@pytest.fixture
def jobs_in_process(monkeypatch):
    """Run the jobs of ``paper-repro data`` / ``sdf`` called in-process (``cli.main``) in the
    test's own process, as the library does for one worker, instead of in a worker process
    (``isolate=True``): a fault injected with ``monkeypatch`` then reaches them."""
    from paper_repro import parallel
    from paper_repro.data import build
    from paper_repro.geometry import sdf_files

    real = parallel.run_jobs

    def in_process(fn, jobs, workers, note, *, isolate=False):
        return real(fn, jobs, workers, note, isolate=False)

    for module in (build, sdf_files):
        monkeypatch.setattr(module, "run_jobs", in_process)


@pytest.fixture
def pool_sizes(monkeypatch) -> list[int]:
    """The worker counts of the :func:`paper_repro.parallel.job_pool` pools started while the
    test runs, in order (empty: everything ran in the test's process)."""
    from paper_repro import parallel

    sizes: list[int] = []
    real = parallel.job_pool

    def spy(workers: int):
        sizes.append(workers)
        return real(workers)

    monkeypatch.setattr(parallel, "job_pool", spy)
    return sizes
