"""Shape sources, the SDF dataset builder and its reader.

- :mod:`~paper_repro.data.procedural`: chairs, tables and cars assembled from primitives,
  deterministic per ``(class, index, seed)``, mirror-symmetric about ``x = 0``, made for the
  resolution of the dataset (thin parts a grid can hold).
- :mod:`~paper_repro.data.shapenet`: a local ShapeNetCore v1 / v2 tree, by class name.
- :mod:`~paper_repro.data.meshes`: a folder of your own meshes as one class.
- :mod:`~paper_repro.data.build`: meshes -> per-class ``(N, R, R, R)`` float32 SDF arrays with
  manifests and splits (``paper-repro data``); :func:`ensure_dataset` for a profile, and
  :func:`ensure_shapes` for a few of its shapes without building the rest.
- :mod:`~paper_repro.data.dataset`: loading them back, checked (:func:`load_split`,
  :func:`load_rows`).
"""

from .build import BuildReport, build_dataset, ensure_dataset, ensure_shapes
from .dataset import DatasetError, load_manifest, load_rows, load_split
from .meshes import MeshFolderError, list_mesh_files
from .procedural import GENERATORS, ProceduralShape, make_shape
from .shapenet import SYNSETS, list_models

__all__ = [
    "BuildReport",
    "build_dataset",
    "ensure_dataset",
    "ensure_shapes",
    "DatasetError",
    "load_manifest",
    "load_rows",
    "load_split",
    "list_mesh_files",
    "MeshFolderError",
    "GENERATORS",
    "ProceduralShape",
    "make_shape",
    "SYNSETS",
    "list_models",
]
