"""Shape sources and the SDF dataset builder.

- :mod:`~paper_repro.data.procedural`: chairs, tables and cars assembled from primitives,
  deterministic per ``(class, index, seed)``, mirror-symmetric about ``x = 0``.
- :mod:`~paper_repro.data.shapenet`: a local ShapeNetCore v1 / v2 tree, by class name.
- :mod:`~paper_repro.data.build`: meshes -> per-class ``(N, R, R, R)`` float32 SDF arrays with
  manifests and splits (``paper-repro data``), and the loaders training uses.
"""

from .build import BuildReport, build_dataset, ensure_dataset, load_manifest, load_split
from .procedural import GENERATORS, ProceduralShape, make_shape
from .shapenet import SYNSETS, list_models

__all__ = [
    "BuildReport",
    "build_dataset",
    "ensure_dataset",
    "load_manifest",
    "load_split",
    "GENERATORS",
    "ProceduralShape",
    "make_shape",
    "SYNSETS",
    "list_models",
]
