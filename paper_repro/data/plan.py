"""What a dataset build will do, decided before any work: validated arguments, one task per
shape (with the key that is its identity), and the check that a class folder holds no other
dataset. :mod:`paper_repro.data.build` runs the tasks and merges the results.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import geometry, paths
from ..config import DataConfig, check_category
from ..errors import printable
from ..parallel import available_memory
from ..provenance import git_revision
from . import meshes, procedural, shapenet
from .dataset import SPLITS, DatasetError, canonical_hash

__all__ = [
    "SOURCES",
    "MIN_RESOLUTION",
    "MAX_RESOLUTION",
    "BYTES_PER_VOXEL",
    "assign_split",
    "check_build_arguments",
    "check_memory",
    "estimate_worker_bytes",
    "read_json",
    "parse_shard",
    "ShapeTask",
    "ClassPlan",
    "plan_class",
    "dataset_folder",
    "check_folder",
]


def read_json(path: Path) -> dict | None:
    """The JSON object at ``path``, or None when it is missing, unreadable or not an object
    (a list, a number: a record or manifest edited by hand is as good as none)."""
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return obj if isinstance(obj, dict) else None


SOURCES = ("procedural", "shapenet", "meshes")

#: Accepted grid resolutions.
MIN_RESOLUTION, MAX_RESOLUTION = 8, 512

#: Peak bytes per grid cell of one worker building one shape: bench/sdf.py measured 937 MiB
#: at 128^3 on a 375k-face mesh (about 470 per cell; at 64^3 the mesh itself dominates). The
#: build is refused up front when the workers would not fit.
BYTES_PER_VOXEL = 480

def assign_split(category: str, shape_id: str, seed: int, fractions: Sequence[float] = DataConfig.split) -> str:
    """Deterministic split of one shape: a seeded SHA-256 of ``(category, shape_id)``.

    A shape keeps its split when the dataset grows, since nothing else enters the hash.
    """
    digest = hashlib.sha256(f"paper_repro.split/{int(seed)}/{category}/{shape_id}".encode()).digest()
    u = int.from_bytes(digest[:8], "little") / 2.0**64
    edges = np.cumsum(fractions)
    for name, edge in zip(SPLITS, edges):
        if u < edge:
            return name
    return SPLITS[-1]


# ------------------------------------------------------------------------------- one shape


@dataclass(frozen=True)
class ShapeTask:
    """Everything a worker needs for one shape (picklable, small)."""

    category: str
    index: int
    shape_id: str
    source: str
    seed: int
    resolution: int
    padding: float
    split: str
    key: dict
    class_dir: str
    path: str | None = None  # file sources: absolute path of the mesh
    rel_path: str | None = None  # file sources: path relative to the root, as recorded
    file_type: str | None = None  # file sources: format told from the content
    band: float | None = None  # mesh_to_sdf's band (None: exact everywhere)
    part_voxels: float = procedural.MIN_PART_VOXELS  # procedural: thinnest part, voxels of the grid
    sdf_mode: str = DataConfig.sdf_mode  # what the distance measures (a key of geometry.SDF_MODES)
    max_seconds: float | None = None  # time budget of the SDF (not part of the key: values are the same)

    @property
    def npy(self) -> Path:
        return Path(self.class_dir) / paths.SHAPES_DIRNAME / f"{self.index:05d}.npy"

    @property
    def record_path(self) -> Path:
        return Path(self.class_dir) / paths.SHAPES_DIRNAME / f"{self.index:05d}.json"

    def label(self) -> str:
        return self.path if self.path is not None else f"procedural {self.category} #{self.index} (seed {self.seed})"


# ------------------------------------------------------------------------------- planning


@dataclass
class ClassPlan:
    category: str
    class_dir: Path
    tasks: list[ShapeTask]  # every shape of the class, in index order
    build: dict  # the resolved build parameters recorded in the manifest (hashed)
    identity: dict  # versions and input hashes the fields are a function of (not hashed)
    provenance: dict


def _file_sha256(path: Path) -> str | None:
    """SHA-256 of a regular file's bytes, or None (missing, unreadable, or no longer a
    regular file: the listing checked, but a file can be swapped for a FIFO since)."""
    h = hashlib.sha256()
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:  # unreadable input: the task reports it
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size > meshes.MAX_MESH_BYTES:
            return None
        for block in iter(lambda: os.read(fd, 1 << 20), b""):
            h.update(block)
    except OSError:
        return None
    finally:
        os.close(fd)
    return h.hexdigest()


def _file_items(source: str, category: str, root: Path, count: int | None) -> list[tuple]:
    """``(index, shape_id, path, rel_path, file_type)`` of every input file of a class."""
    if source == "shapenet":
        found = [(mid, p, None) for mid, p in shapenet.list_models(root, category)]
        if not found:
            raise shapenet.ShapeNetError(f"no models of class {category!r} under {root}")
    else:
        listing = meshes.list_mesh_files(root)
        if listing.ignored:
            print(f"{category}: {len(listing.ignored)} files under {root} are not meshes, left out "
                  f"(e.g. {', '.join(printable(n) for n in listing.ignored[:3])})", file=sys.stderr)
        for name, reason in listing.refused:
            print(f"skipped: {category} {name}: {reason}", file=sys.stderr)
        if not listing.meshes:
            raise meshes.MeshFolderError(f"{printable(str(root))}: holds no mesh file "
                                         "(OBJ, PLY, STL, OFF, GLB)")
        found = list(listing.meshes)
    if count is not None:
        found = found[: int(count)]
    return [(i, sid, str(p), Path(p).relative_to(root).as_posix(), fmt) for i, (sid, p, fmt) in enumerate(found)]


def dataset_folder(source: str, resolution: int, root: Path | None = None, band: float | None = None,
                   part_voxels: float = procedural.MIN_PART_VOXELS, sdf_mode: str = DataConfig.sdf_mode) -> Path:
    """:func:`paths.dataset_dir` of a build: the part floor names the folder only for a
    procedural source at a floor other than the default, the SDF mode only when it is not
    the default (the key's rules, :func:`plan_class`)."""
    named = source == "procedural" and float(part_voxels) != procedural.MIN_PART_VOXELS
    return paths.dataset_dir(source, resolution, root, band, float(part_voxels) if named else None,
                             None if sdf_mode == DataConfig.sdf_mode else sdf_mode)


def plan_class(source, category, resolution, count, out_dir, seed, padding, split, root, band=None,
               part_voxels=procedural.MIN_PART_VOXELS, max_seconds=None, sdf_mode=DataConfig.sdf_mode) -> ClassPlan:
    class_dir = Path(out_dir) / category
    key = {"source": source, "category": category, "resolution": int(resolution), "padding": float(padding),
           "sdf_version": geometry.SDF_ALGORITHM_VERSION}
    # A band changes the stored values beyond it: part of the key. Absent when exact, so the
    # exact datasets keep the identity they had before bands existed.
    banded = {} if band is None else {"sdf_band": float(band)}
    key.update(banded)
    # Another mode is another field; absent at the default, so datasets built before the mode
    # was a setting keep their identity.
    if sdf_mode != DataConfig.sdf_mode:
        key["sdf_mode"] = str(sdf_mode)
    identity: dict[str, Any] = {"sdf_version": geometry.SDF_ALGORITHM_VERSION}
    provenance: dict[str, Any] = {"git_revision": git_revision()}
    if source == "procedural":
        key["seed"] = int(seed)
        key["generator_version"] = procedural.GENERATOR_VERSION
        # Another part floor is another shape; absent at the default, so datasets built before
        # the floor was a setting keep their identity.
        if float(part_voxels) != procedural.MIN_PART_VOXELS:
            key["min_part_voxels"] = float(part_voxels)
        identity["generator_version"] = procedural.GENERATOR_VERSION
        items = [(i, f"{i:05d}", None, None, None) for i in range(int(count))]
        hashes = [None] * len(items)
    else:
        root = Path(root).resolve()
        items = _file_items(source, category, root, count)
        hashes = [_file_sha256(Path(it[2])) for it in items]
        identity["inputs_sha256"] = canonical_hash([[it[1], h] for it, h in zip(items, hashes)])
        provenance[f"{source}_root"] = str(root)
    tasks = [
        ShapeTask(category=category, index=i, shape_id=sid, source=source, seed=int(seed), resolution=int(resolution),
              padding=float(padding), split=assign_split(category, sid, seed, split),
              key=dict(key, id=sid, path=rel, **({"content_sha256": h} if p is not None else {})),
              class_dir=str(class_dir), path=p, rel_path=rel, file_type=fmt, band=banded.get("sdf_band"),
              part_voxels=float(part_voxels), max_seconds=max_seconds, sdf_mode=str(sdf_mode))
        for (i, sid, p, rel, fmt), h in zip(items, hashes)
    ]
    build = {
        "source": source,
        "category": category,
        "resolution": int(resolution),
        "count": len(tasks),
        "padding": float(padding),
        "seed": int(seed),
        "split_fractions": [float(f) for f in split],
        "generator_version": procedural.GENERATOR_VERSION if source == "procedural" else None,
        "ids_sha256": canonical_hash([t.shape_id for t in tasks]),
        **banded,
        **({"min_part_voxels": key["min_part_voxels"]} if "min_part_voxels" in key else {}),
        **({"sdf_mode": key["sdf_mode"]} if "sdf_mode" in key else {}),
    }
    return ClassPlan(category, class_dir, tasks, build, identity, provenance)


#: Build parameters that define a dataset folder: another value there is another dataset.
_DEFINING = ("source", "category", "resolution", "padding", "seed", "split_fractions", "sdf_band", "min_part_voxels",
             "sdf_mode")
#: Defining parameters that are absent at their default (an absent one still differs from a value).
_ABSENT_AT_DEFAULT = ("sdf_band", "min_part_voxels", "sdf_mode")


def _existing_build(class_dir: Path) -> dict | None:
    """The defining parameters of what ``class_dir`` already holds (merged or partial), or None."""
    manifest = read_json(class_dir / paths.MANIFEST_NAME)
    if manifest and isinstance(manifest.get("build"), dict):
        return {k: manifest["build"].get(k) for k in _DEFINING}
    shards = class_dir / paths.SHAPES_DIRNAME
    for record_path in sorted(shards.glob("*.json"))[:1] if shards.is_dir() else []:
        key = (read_json(record_path) or {}).get("key") or {}
        return {"source": key.get("source"), "category": key.get("category"), "resolution": key.get("resolution"),
                "padding": key.get("padding"), "seed": key.get("seed", None), "split_fractions": None,
                "sdf_band": key.get("sdf_band"), "min_part_voxels": key.get("min_part_voxels"),
                "sdf_mode": key.get("sdf_mode")}
    return None


def check_folder(plan: ClassPlan, overwrite: bool) -> None:
    """Refuse to build into a class folder that holds another dataset, unless ``overwrite``."""
    old = _existing_build(plan.class_dir)
    if old is None:
        return
    new = {k: plan.build.get(k) for k in _DEFINING}
    differ = [k for k in _DEFINING if (old.get(k) is not None or k in _ABSENT_AT_DEFAULT) and old.get(k) != new[k]
              and not (k == "seed" and plan.build["source"] != "procedural")]
    if not differ:
        return
    if not overwrite:
        what = ", ".join(f"{k} {old[k]} (asked: {new[k]})" for k in differ)
        raise DatasetError(f"{plan.class_dir} holds another dataset: {what}; pass --overwrite to replace it, "
                           "or choose another --out")
    for name in (paths.SDF_NAME, paths.MANIFEST_NAME):
        (plan.class_dir / name).unlink(missing_ok=True)
    shutil.rmtree(plan.class_dir / paths.SHAPES_DIRNAME, ignore_errors=True)


def parse_shard(shard: tuple[int, int] | str) -> tuple[int, int]:
    if isinstance(shard, str):
        try:
            i, n = (int(s) for s in shard.split("/"))
        except ValueError:
            raise DatasetError(f"--shard must look like 'i/n', got {shard!r}") from None
    else:
        i, n = (int(s) for s in shard)
    if n < 1 or not 0 <= i < n:
        raise DatasetError(f"--shard {i}/{n}: need 0 <= i < n")
    return i, n


def estimate_worker_bytes(resolution: int) -> int:
    """Rough peak memory of one worker building one ``resolution^3`` field, in bytes."""
    return int(resolution) ** 3 * BYTES_PER_VOXEL


def check_build_arguments(source: str, categories: Sequence[str], resolution: int, count: int | None,
                          padding: float, split: Sequence[float], workers: int) -> None:
    """Validate a build's arguments up front, before anything is written or allocated.

    Raises
    ------
    DatasetError
        naming the argument and the accepted range.
    """
    if source not in SOURCES:
        raise DatasetError(f"unknown source {source!r} (known: {', '.join(SOURCES)})")
    if not categories:
        raise DatasetError("no class given")
    for c in categories:
        check_category(c)
        if source == "procedural" and c not in procedural.GENERATORS:
            raise DatasetError(f"no procedural generator for class {c!r} (known: {', '.join(procedural.GENERATORS)}); "
                               "for your own meshes use --source meshes --meshes DIR --class NAME")
        if source == "shapenet" and c not in shapenet.SYNSETS:
            raise DatasetError(f"unknown ShapeNet class {c!r} (known: {', '.join(shapenet.SYNSETS)})")
    if source == "meshes" and len(categories) != 1:
        raise DatasetError(f"--source meshes builds one class from one folder, got {len(categories)} classes")
    if isinstance(resolution, bool) or not MIN_RESOLUTION <= int(resolution) <= MAX_RESOLUTION:
        raise DatasetError(f"--resolution must be in {MIN_RESOLUTION}..{MAX_RESOLUTION}, got {resolution}")
    if count is not None and int(count) < 1:
        raise DatasetError(f"--count must be >= 1, got {count}")
    if source == "procedural" and count is None:
        raise DatasetError("a procedural build needs --count")
    if not (np.isfinite(padding) and 0.0 <= padding < 0.45):
        raise DatasetError(f"--padding must be a finite number in [0, 0.45), got {padding}")
    if len(split) != 3 or not all(np.isfinite(f) and f >= 0 for f in split) or abs(sum(split) - 1.0) > 1e-6:
        raise DatasetError(f"split must be three fractions >= 0 summing to 1, got {tuple(split)}")
    if int(workers) < 1:
        raise DatasetError(f"--workers must be >= 1, got {workers}")
    check_memory(resolution, workers)


def check_memory(resolution: int, workers: int, workers_flag: str = "--workers",
                 resolution_flag: str = "--resolution") -> None:
    """Refuse up front ``workers`` processes of ``resolution^3`` fields that would not fit in
    the free memory (:func:`estimate_worker_bytes`), with a :class:`DatasetError` naming both."""
    need, have = estimate_worker_bytes(resolution) * int(workers), available_memory()
    if have is not None and need > have:
        raise DatasetError(f"{int(resolution)}^3 fields with {int(workers)} workers need about {need / 2**30:.1f} GiB, "
                           f"{have / 2**30:.1f} GiB are free: use fewer {workers_flag} or a lower {resolution_flag}")


