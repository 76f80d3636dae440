"""A local ShapeNetCore tree, read by class name.

Two layouts are recognised, per model folder:

- v1: ``<root>/<synset>/<model_id>/model.obj``
- v2: ``<root>/<synset>/<model_id>/models/model_normalized.obj``

Frame and symmetry
------------------
ShapeNetCore meshes are stored with ``+y`` up, which is this project's frame
(:mod:`paper_repro.grid`); no rotation is applied. Models of a class are consistently aligned,
with ``x`` as the left-right axis, so the plane of bilateral symmetry of chairs, tables and cars
is ``x = 0`` once :func:`paper_repro.geometry.normalize_mesh` has centred the bounding box: the
symmetry axis the paper's test-time mirroring assumes (:data:`paper_repro.grid.SYMMETRY_AXIS`).
Which way along ``z`` a model faces is not used anywhere. The meshes are only approximately
symmetric (and v1's known left-right flips of some models change nothing for mirror-symmetric
classes); nothing here enforces symmetry.

Nothing is downloaded: point :func:`paper_repro.paths.shapenet_root` (``$PAPER_REPRO_SHAPENET``)
or ``--shapenet-root`` at a copy you have.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ReproError

__all__ = ["SYNSETS", "MODEL_FILES", "ShapeNetError", "synset_dir", "list_models"]

#: Class name -> ShapeNetCore synset id.
SYNSETS = {"chair": "03001627", "table": "04379243", "car": "02958343"}

#: Mesh file inside a model folder, per ShapeNetCore version, in lookup order.
MODEL_FILES = {"v2": Path("models") / "model_normalized.obj", "v1": Path("model.obj")}


class ShapeNetError(ReproError, FileNotFoundError):
    """The ShapeNet root or a class's synset folder is missing, or the class is unknown."""


def synset_dir(root: str | Path, category: str) -> Path:
    """The folder ``<root>/<synset>`` of ``category``, checked to exist.

    Raises
    ------
    ShapeNetError
        naming the root or the synset folder that is missing, or the unknown class.
    """
    if category not in SYNSETS:
        raise ShapeNetError(f"no ShapeNet synset for class {category!r} (known: {', '.join(SYNSETS)})")
    if root is None:
        raise ShapeNetError("no ShapeNet root given: pass --shapenet-root or set $PAPER_REPRO_SHAPENET")
    root = Path(root)
    if not root.is_dir():
        raise ShapeNetError(f"ShapeNet root {root} does not exist or is not a folder")
    folder = root / SYNSETS[category]
    if not folder.is_dir():
        raise ShapeNetError(
            f"ShapeNet root {root} has no folder {SYNSETS[category]} for class {category!r} "
            "(expected a ShapeNetCore v1 or v2 tree: <root>/<synset>/<model_id>/...)"
        )
    return folder


def list_models(root: str | Path, category: str) -> list[tuple[str, Path]]:
    """All models of ``category`` under ``root``, sorted by model id.

    A model folder counts when it holds a v2 or a v1 mesh path (v2 is preferred where both
    exist); folders without either are ignored. The mesh itself is not opened here: a broken
    file -- and a path that is no regular file (a folder named ``model.obj``, a dangling or
    looping link) -- is the dataset builder's to report, with its reason.

    Returns
    -------
    list of ``(model_id, path_to_obj)``, sorted by ``model_id``.
    """
    folder = synset_dir(root, category)
    models = []
    for model_dir in sorted(p for p in folder.iterdir() if p.is_dir()):
        for rel in MODEL_FILES.values():
            if os.path.lexists(model_dir / rel):
                models.append((model_dir.name, model_dir / rel))
                break
    return models
