"""Geometry, the first stage of the pipeline: mesh -> unit cube -> signed distance grid (Sec. 3).

The modules, in pipeline order:

1. :mod:`~paper_repro.geometry.mesh_io`: :func:`load_mesh` / :func:`validate_mesh` give a
   triangle mesh as ``(V, 3) float64`` vertices and ``(F, 3) int64`` faces, or a
   :class:`MeshError` naming the file and the problem; :func:`normalize_mesh` centres the
   bounding box at the origin and scales its longest side to ``1 - 2 * padding`` (default 0.9
   of the unit cube ``[-0.5, 0.5]^3``), recording the :class:`Normalization`.
2. :mod:`~paper_repro.geometry.winding`: :func:`winding_number`, the generalized winding number
   ``w`` of the soup (Jacobson et al. 2013); the solid is ``{x : w(x) > 1/2}``.
3. :mod:`~paper_repro.geometry.clip`: :func:`clip_to_boundary`, the parts of the soup that bound
   that solid; faces inside it (the hidden parts of overlapping pieces) are not boundary.
4. :mod:`~paper_repro.geometry.sdf`: :func:`mesh_to_sdf`, the paper's Eq. 1 on the grid of
   :mod:`paper_repro.grid`: positive inside, negative outside, of magnitude the exact distance
   to the solid's boundary (optionally exact only within a band and clamped beyond it).
   :mod:`~paper_repro.geometry.sdf_files`: :func:`sdf_file` / :func:`write_sdf_files`, the same
   for mesh files, as ``paper-repro sdf`` writes them.
5. :mod:`~paper_repro.geometry.scaling`: :func:`scale_sdf` / :func:`unscale_sdf`, the truncated
   ``[-1, 1]`` field of the tanh generators. Stored datasets keep raw distances.

Beside them: :mod:`~paper_repro.geometry.diagnostics` (:func:`gradient_norm`,
:func:`ray_parity_inside`, :func:`sign_comparison`), and the private helpers that the steps
share: :mod:`~paper_repro.geometry.soup` (a soup's topology and search trees),
:mod:`~paper_repro.geometry.triangles` (vectorized triangle geometry) and
:mod:`~paper_repro.geometry.certificate` (where the distance to all faces is the boundary's).

All coordinates are in the frame the mesh is given in: :func:`mesh_to_sdf` samples the mesh
where it stands, so call :func:`normalize_mesh` first to fill the unit cube.
"""

from __future__ import annotations

from .budget import Budget, SdfTooSlow
from .clip import clip_to_boundary
from .diagnostics import SignComparison, gradient_norm, ray_parity_inside, sign_comparison
from .mesh_io import MESH_SUFFIXES, MeshError, MeshNotFoundError, Normalization, load_mesh, mesh_format, normalize_mesh, validate_mesh
from .scaling import scale_sdf, unscale_sdf
from .sdf import SDF_ALGORITHM_VERSION, SDF_MODES, mesh_to_sdf
from .sdf_files import SdfFileInfo, SdfTooSlowRecord, sdf_file, write_sdf_file, write_sdf_files
from .winding import FAST_WINDING_TOLERANCE, winding_number

from . import budget, clip, diagnostics, mesh_io, scaling, sdf, sdf_files, winding

#: What the modules export, together.
__all__ = [*budget.__all__, *clip.__all__, *diagnostics.__all__, *mesh_io.__all__, *scaling.__all__, *sdf.__all__, *sdf_files.__all__, *winding.__all__]
