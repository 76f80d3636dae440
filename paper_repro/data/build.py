"""Meshes -> per-class SDF datasets: parallel, sharded, resumable, atomic.

Layout of a built dataset (``out`` is e.g. :func:`paper_repro.paths.dataset_dir`
``("procedural", 64)`` = ``data/procedural/r64``)::

    out/<class>/shapes/00012.npy    (R, R, R) float32 SDF of shape 12 (only when ok)
    out/<class>/shapes/00012.json   its record: source, seed or path, status, reason,
                                    normalization, split, and the key it was built under
    out/<class>/sdf.npy             (N, R, R, R) float32, the N ok shapes, rows ordered
                                    train, then val, then test (each by shape index)
    out/<class>/manifest.json       every shape (ok or skipped + reason), the row ranges of
                                    the splits, the resolved build parameters, provenance
                                    (git revision, code version) and ``manifest_hash``

How a build proceeds
--------------------
Each shape is built by one task (in a process pool, or in-process for ``workers=1``) that
writes its ``.npy`` and then its ``.json`` record, each atomically (:mod:`paper_repro.io`). A
record is the shape's completion mark, so a killed build resumes where it stopped: shapes
whose record exists and matches the current build key are skipped. ``shard=(i, n)`` builds only
the shapes with ``index % n == i``; whichever invocation finds every shape of a class done
merges the class into ``sdf.npy`` and writes ``manifest.json`` last. Since each shape's field
depends only on its own input, sharded, resumed and one-shot builds give identical bytes.

Stored values
-------------
``float32`` raw signed distances in unit-cube units (positive inside, the grid of
:mod:`paper_repro.grid`), computed by :func:`paper_repro.geometry.mesh_to_sdf` after
:func:`paper_repro.geometry.normalize_mesh`, exactly as that function returns them (float32,
rounding error below 6e-8 of a distance, far under the geometry's own tolerance). The scaling the generators train on,
``clip(sdf / truncation, -1, 1)``, is recorded in the manifest, not applied.

Bad input (unreadable file, empty mesh, NaN/inf vertices, only degenerate faces, faces that
are not triangles, as :func:`paper_repro.geometry.validate_mesh` judges) is recorded with its reason, reported
on the console, and left out of ``sdf.npy``: never zero-filled, never fatal to the batch.

``manifest_hash`` is a SHA-256 of the manifest's content (build parameters, every shape's
record and the hash of ``sdf.npy``), leaving out provenance (git revision, code version, the
ShapeNet root), so the same data has the same hash on every machine and commit.
"""

from __future__ import annotations

import argparse
import ast
import functools
import hashlib
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from tqdm.auto import tqdm

from .. import geometry, grid, paths
from ..provenance import git_revision
from ..config import CATEGORIES, DataConfig, Profile, load_profile
from ..io import atomic_path, atomic_save_npy, atomic_write_json
from . import procedural, shapenet

__all__ = [
    "SOURCES",
    "SPLITS",
    "ClassReport",
    "BuildReport",
    "build_dataset",
    "ensure_dataset",
    "load_manifest",
    "load_split",
    "assign_split",
    "code_version",
    "add_arguments",
    "run_cli",
]

SOURCES = ("procedural", "shapenet")
SPLITS = ("train", "val", "test")
MANIFEST_FORMAT = 1


# ------------------------------------------------------------------------------- reports


@dataclass(frozen=True)
class ClassReport:
    """What one invocation did for one class.

    ``in_shard`` shapes were this invocation's to build: ``built`` of them now, ``reused``
    from an earlier run; ``ok`` and ``skipped`` split them by status (``failed`` were not
    recorded, e.g. a worker that died). ``pending`` shapes of the class (any shard) are not
    done yet; ``merged`` says ``sdf.npy`` and ``manifest.json`` are complete and current.
    """

    category: str
    total: int
    in_shard: int
    built: int = 0
    reused: int = 0
    ok: int = 0
    skipped: int = 0
    failed: int = 0
    pending: int = 0
    merged: bool = False
    skipped_reasons: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class BuildReport:
    """Outcome of :func:`build_dataset`: one :class:`ClassReport` per class."""

    out_dir: Path
    classes: dict[str, ClassReport] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def ok(self) -> int:
        return sum(c.ok for c in self.classes.values())

    @property
    def built(self) -> int:
        return sum(c.built for c in self.classes.values())

    @property
    def skipped(self) -> int:
        return sum(c.skipped for c in self.classes.values())

    @property
    def complete(self) -> bool:
        return all(c.merged for c in self.classes.values())


# ------------------------------------------------------------------------------- helpers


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


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body:
            first = body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


def code_version(source: str) -> str:
    """Fingerprint of the code a field depends on (grid, geometry, and the generator).

    Hashes the modules' syntax trees without docstrings, so comment and documentation edits
    keep caches valid while any change to the computation invalidates them.
    """
    modules = [grid, geometry] + ([procedural] if source == "procedural" else [])
    h = hashlib.sha256()
    for module in modules:
        tree = _strip_docstrings(ast.parse(Path(module.__file__).read_text(encoding="utf-8")))
        h.update(ast.dump(tree).encode())
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _canonical_hash(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


# ------------------------------------------------------------------------------- one shape


@dataclass(frozen=True)
class _Task:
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
    path: str | None = None  # ShapeNet: absolute path of the OBJ
    rel_path: str | None = None  # ShapeNet: path relative to the root, as recorded

    @property
    def npy(self) -> Path:
        return Path(self.class_dir) / "shapes" / f"{self.index:05d}.npy"

    @property
    def record_path(self) -> Path:
        return Path(self.class_dir) / "shapes" / f"{self.index:05d}.json"

    def label(self) -> str:
        return self.path if self.path is not None else f"procedural {self.category} #{self.index} (seed {self.seed})"


def _load_input(task: _Task) -> tuple[np.ndarray, np.ndarray, dict]:
    if task.source == "procedural":
        shape = procedural.make_shape(task.category, task.index, task.seed)
        vertices, faces = shape.vertices, shape.faces
        info = {"variant": shape.variant, "params": shape.params}
    else:
        vertices, faces = geometry.load_mesh(task.path)
        info = {}
    vertices, faces = geometry.validate_mesh(vertices, faces, task.label())  # drops zero-area faces
    return vertices, faces, info


def _build_one(task: _Task) -> dict:
    """Build, write and record one shape; returns its record (``status`` ok / skipped / failed)."""
    record: dict[str, Any] = {
        "index": task.index,
        "id": task.shape_id,
        "category": task.category,
        "source": task.source,
        "split": task.split,
        "key": task.key,
    }
    if task.source == "procedural":
        record["seed"] = task.seed
    else:
        record["path"] = task.rel_path
    try:
        vertices, faces, info = _load_input(task)
        record.update(info, n_vertices=int(len(vertices)), n_faces=int(len(faces)))
        normalized, norm = geometry.normalize_mesh(vertices, padding=task.padding)
        sdf = np.asarray(geometry.mesh_to_sdf(normalized, faces, task.resolution), dtype=np.float32)
        r = task.resolution
        if sdf.shape != (r, r, r):
            raise geometry.MeshError(f"{task.label()}: SDF has shape {sdf.shape}, expected {(r, r, r)}")
        if not np.isfinite(sdf).all():
            raise geometry.MeshError(f"{task.label()}: SDF has non-finite values")
        # Zero is legitimate (a table top thinner than a voxel at 16^3), so it is only noted.
        record["inside_cells"] = int((sdf > 0).sum())
        record["normalization"] = norm.to_dict()
        atomic_save_npy(task.npy, np.ascontiguousarray(sdf))
        record.update(status="ok", reason=None, sdf_sha256=hashlib.sha256(sdf.tobytes()).hexdigest())
    except MemoryError as exc:  # not the input's fault: leave unrecorded, a rerun retries
        return {**record, "status": "failed", "reason": f"MemoryError: {exc}"}
    except Exception as exc:  # noqa: BLE001 - bad input must never stop the batch
        reason = str(exc) if isinstance(exc, geometry.MeshError) else f"{type(exc).__name__}: {exc}"
        if task.label() not in reason:
            reason = f"{task.label()}: {reason}"
        if task.path is not None:  # recorded relative to the root, so the hash is location-free
            reason = reason.replace(task.path, task.rel_path)
        record.update(status="skipped", reason=reason, normalization=None)
    atomic_write_json(task.record_path, record)
    return record


def _worker_init() -> None:
    # One process per core already; keep libigl and BLAS from starting a thread per core each.
    for var in ("IGL_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"


# ------------------------------------------------------------------------------- planning


@dataclass
class _ClassPlan:
    category: str
    class_dir: Path
    tasks: list[_Task]  # every shape of the class, in index order
    build: dict  # the resolved build parameters recorded in the manifest
    provenance: dict


def _plan_class(source, category, resolution, count, out_dir, seed, padding, split, shapenet_root, code) -> _ClassPlan:
    class_dir = Path(out_dir) / category
    key = {"source": source, "category": category, "resolution": int(resolution), "padding": float(padding), "code": code}
    provenance = {"git_revision": git_revision(), "code_version": code}
    if source == "procedural":
        if count is None or int(count) < 1:
            raise ValueError(f"procedural build needs count >= 1, got {count}")
        key["seed"] = int(seed)
        key["generator_version"] = procedural.GENERATOR_VERSION
        items = [(i, f"{i:05d}", None, None) for i in range(int(count))]
    else:
        root = Path(shapenet_root) if shapenet_root is not None else None
        models = shapenet.list_models(root, category)
        if count is not None:
            models = models[: int(count)]
        if not models:
            raise shapenet.ShapeNetError(f"no models of class {category!r} under {root}")
        items = [(i, mid, str(p), p.relative_to(root).as_posix()) for i, (mid, p) in enumerate(models)]
        provenance["shapenet_root"] = str(root.resolve())
    tasks = [
        _Task(category=category, index=i, shape_id=sid, source=source, seed=int(seed), resolution=int(resolution),
              padding=float(padding), split=assign_split(category, sid, seed, split), key=dict(key, id=sid, path=rel),
              class_dir=str(class_dir), path=p, rel_path=rel)
        for i, sid, p, rel in items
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
        "ids_sha256": _canonical_hash([t.shape_id for t in tasks]),
    }
    return _ClassPlan(category, class_dir, tasks, build, provenance)


def _done_record(task: _Task) -> dict | None:
    """The task's record if it is complete and was built under the same key, else None."""
    record = _read_json(task.record_path)
    if not record or record.get("key") != task.key or record.get("status") not in ("ok", "skipped"):
        return None
    if record["status"] == "ok" and not task.npy.is_file():
        return None
    return record


def _is_complete(class_dir: Path, build: dict, code: str, truncation: float) -> bool:
    """Whether ``class_dir`` holds a merged dataset of ``build``, code ``code`` and ``truncation``."""
    class_dir = Path(class_dir)
    manifest = _read_json(class_dir / paths.MANIFEST_NAME)
    return bool(
        manifest
        and manifest.get("build") == build
        and manifest.get("provenance", {}).get("code_version") == code
        and manifest.get("scaling", {}).get("truncation") == float(truncation)
        and (class_dir / paths.SDF_NAME).is_file()
    )


# ------------------------------------------------------------------------------- merging


def _merge(plan: _ClassPlan, records: list[dict], truncation: float) -> dict:
    """Write ``sdf.npy`` (rows by split, then index) and then ``manifest.json``."""
    r = plan.build["resolution"]
    ok = [rec for rec in records if rec["status"] == "ok"]
    ordered = sorted(ok, key=lambda rec: (SPLITS.index(rec["split"]), rec["index"]))
    rows, bounds, start = {}, {}, 0
    for name in SPLITS:
        n = sum(1 for rec in ordered if rec["split"] == name)
        bounds[name] = [start, start + n]
        start += n
    digest = hashlib.sha256()
    out = plan.class_dir / paths.SDF_NAME
    with atomic_path(out) as tmp:
        # Streamed row by row through a memory map: a 64^3 class of thousands of shapes
        # never has to fit in memory.
        array = (np.lib.format.open_memmap(tmp, mode="w+", dtype=np.float32, shape=(len(ordered), r, r, r))
                 if ordered else np.zeros((0, r, r, r), np.float32))
        for row, rec in enumerate(ordered):
            field_ = np.load(plan.class_dir / "shapes" / f"{rec['index']:05d}.npy")
            if field_.shape != (r, r, r) or field_.dtype != np.float32:
                raise ValueError(f"{plan.class_dir}: shape file {rec['index']:05d}.npy is {field_.shape} {field_.dtype}")
            if hashlib.sha256(field_.tobytes()).hexdigest() != rec["sdf_sha256"]:
                raise ValueError(f"{plan.class_dir}: shape file {rec['index']:05d}.npy does not match its record")
            array[row] = field_
            digest.update(field_.tobytes())
            rows[rec["index"]] = row
        if ordered:
            array.flush()
        else:
            with open(tmp, "wb") as fh:
                np.save(fh, array)
        del array
    shapes = []
    for rec in records:
        entry = {k: v for k, v in rec.items() if k != "key"}
        entry["row"] = rows.get(rec["index"])
        shapes.append(entry)
    manifest = {
        "format": MANIFEST_FORMAT,
        "category": plan.category,
        "build": plan.build,
        "array": {
            "file": paths.SDF_NAME,
            "shape": [len(ordered), r, r, r],
            "dtype": "float32",
            "values": "raw signed distance in unit-cube units, positive inside",
            "grid": "cell centres over [-0.5, 0.5]^3, axes (x, y, z), indexing 'ij'",
            "symmetry_axis": grid.SYMMETRY_AXIS,
            "sha256": digest.hexdigest(),
        },
        "scaling": {"formula": "clip(sdf / truncation, -1, 1)", "truncation": float(truncation), "applied": False},
        "splits": bounds,
        "n_ok": len(ordered),
        "n_skipped": len(records) - len(ordered),
        "shapes": shapes,
    }
    manifest["manifest_hash"] = _canonical_hash(manifest)
    manifest["provenance"] = plan.provenance
    atomic_write_json(plan.class_dir / paths.MANIFEST_NAME, manifest)
    return manifest


# ------------------------------------------------------------------------------- building


def _parse_shard(shard: tuple[int, int] | str) -> tuple[int, int]:
    if isinstance(shard, str):
        try:
            i, n = (int(s) for s in shard.split("/"))
        except ValueError:
            raise ValueError(f"shard must look like 'i/n', got {shard!r}") from None
    else:
        i, n = (int(s) for s in shard)
    if n < 1 or not 0 <= i < n:
        raise ValueError(f"shard {i}/{n}: need 0 <= i < n")
    return i, n


def _run_tasks(tasks: list[_Task], workers: int, progress: bool) -> list[dict]:
    """Run ``tasks``; returns the records of those that ran (a dead worker loses the rest)."""
    records: list[dict] = []
    bar = tqdm(total=len(tasks), desc="sdf", unit="shape", disable=not progress, dynamic_ncols=True)

    def note(rec: dict) -> None:
        records.append(rec)
        if rec["status"] != "ok":
            tqdm.write(f"{rec['status']}: {rec['category']} {rec['id']}: {rec['reason']}", file=sys.stderr)
        elif rec["inside_cells"] == 0:
            tqdm.write(f"note: {rec['category']} {rec['id']}: no cell centre inside the solid at this "
                       "resolution (parts thinner than a voxel); kept", file=sys.stderr)
        bar.update(1)

    try:
        if workers <= 1 or len(tasks) <= 1:
            for task in tasks:
                note(_build_one(task))
        else:
            ctx = get_context("spawn")  # no fork: callers may hold torch / OpenMP threads
            with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=ctx, initializer=_worker_init) as pool:
                futures = [pool.submit(_build_one, t) for t in tasks]
                try:
                    for fut in as_completed(futures):
                        note(fut.result())
                except BrokenProcessPool:
                    tqdm.write(f"a worker process died (crash or out of memory); {len(tasks) - len(records)} shapes "
                               "not built, "
                               "rerun the same command to resume", file=sys.stderr)
                except BaseException:
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise
    finally:
        bar.close()
    return records


def build_dataset(
    source: str,
    categories: Sequence[str],
    resolution: int,
    count: int | None,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    shard: tuple[int, int] | str = (0, 1),
    seed: int = 0,
    padding: float = 0.05,
    shapenet_root: str | Path | None = None,
    split: Sequence[float] = DataConfig.split,
    truncation: float = DataConfig.truncation,
    progress: bool = True,
) -> BuildReport:
    """Build (or resume, or complete) the SDF dataset of ``categories`` under ``out_dir``.

    Parameters
    ----------
    source : ``"procedural"`` (:mod:`paper_repro.data.procedural`) or ``"shapenet"``
        (:mod:`paper_repro.data.shapenet`, read from ``shapenet_root``).
    categories : class names, each in :data:`paper_repro.config.CATEGORIES`.
    resolution : grid resolution ``R``.
    count : shapes per class; for ShapeNet the first ``count`` models by id (None: all).
    out_dir : dataset folder; one sub-folder per class (layout in the module docstring).
    workers : processes (default: all cores); 1 builds in this process.
    shard : ``(i, n)`` or ``"i/n"``: build only shapes with ``index % n == i``.
    seed : seed of the procedural shapes and of the split.
    padding : passed to :func:`paper_repro.geometry.normalize_mesh`.
    split : train / val / test fractions (:attr:`paper_repro.config.DataConfig.split`).
    truncation : recorded in the manifest as the training-time scaling; not applied.
    progress : show a tqdm bar (skipped shapes are always reported on stderr).

    Returns
    -------
    BuildReport; a class is ``merged`` once all its shapes (of every shard) are done.

    Raises
    ------
    ValueError for bad arguments; :class:`~paper_repro.data.shapenet.ShapeNetError` when the
    ShapeNet root or a synset folder is missing. Bad meshes never raise: they are skipped.
    """
    start = time.perf_counter()
    if source not in SOURCES:
        raise ValueError(f"unknown source {source!r} (known: {', '.join(SOURCES)})")
    categories = list(categories)
    unknown = [c for c in categories if c not in CATEGORIES]
    if unknown or not categories:
        raise ValueError(f"unknown classes {unknown} (known: {', '.join(CATEGORIES)})")
    if int(resolution) < 2:
        raise ValueError(f"resolution must be >= 2, got {resolution}")
    if abs(sum(split) - 1.0) > 1e-6 or len(split) != 3:
        raise ValueError(f"split must be three fractions summing to 1, got {split}")
    shard_i, shard_n = _parse_shard(shard)
    workers = _default_workers() if workers is None else max(1, int(workers))
    out_dir = Path(out_dir)
    code = code_version(source)

    plans = [_plan_class(source, c, resolution, count, out_dir, seed, padding, split, shapenet_root, code)
             for c in categories]
    todo: list[_Task] = []
    state: dict[str, dict] = {}
    for plan in plans:
        mine = [t for t in plan.tasks if t.index % shard_n == shard_i]
        complete = _is_complete(plan.class_dir, plan.build, code, truncation)
        if complete:
            done = {s["index"]: s for s in _read_json(plan.class_dir / paths.MANIFEST_NAME)["shapes"]}
        else:
            done = {t.index: rec for t in mine if (rec := _done_record(t)) is not None}
        state[plan.category] = {"mine": mine, "done": done, "complete": complete, "built": []}
        todo += [t for t in mine if t.index not in done]

    records = _run_tasks(todo, workers, progress)
    failed: dict[str, int] = {}
    lost = {c: sum(t.category == c for t in todo) - sum(r["category"] == c for r in records) for c in categories}
    for rec in records:
        if rec["status"] == "failed":
            failed[rec["category"]] = failed.get(rec["category"], 0) + 1
            continue
        state[rec["category"]]["done"][rec["index"]] = rec
        state[rec["category"]]["built"].append(rec)

    reports = {}
    for plan in plans:
        st = state[plan.category]
        merged, pending = st["complete"], 0
        if not merged:
            # Read every record from disk now, after this shard's own: other shards, earlier
            # runs or concurrent jobs wrote the rest. The last shard to finish sees them all.
            recs = [_done_record(t) for t in plan.tasks]
            pending = sum(r is None for r in recs)
            if pending == 0:
                _merge(plan, recs, truncation)
                merged = True
                n_ok = sum(r["status"] == "ok" for r in recs)
                print(f"{plan.category}: {n_ok} of {len(recs)} shapes ok -> {plan.class_dir / 'sdf.npy'}")
        mine = [st["done"].get(t.index) for t in st["mine"]]
        mine = [m for m in mine if m is not None]
        built_ids = {r["index"] for r in st["built"]}
        reports[plan.category] = ClassReport(
            category=plan.category,
            total=len(plan.tasks),
            in_shard=len(st["mine"]),
            built=sum(1 for r in st["built"] if r["status"] == "ok"),
            reused=sum(1 for m in mine if m["index"] not in built_ids),
            ok=sum(1 for m in mine if m["status"] == "ok"),
            skipped=sum(1 for m in mine if m["status"] == "skipped"),
            failed=failed.get(plan.category, 0) + lost.get(plan.category, 0),
            pending=pending,
            merged=merged,
            skipped_reasons=tuple((m["id"], m["reason"]) for m in mine if m["status"] == "skipped"),
        )
    return BuildReport(out_dir=out_dir, classes=reports, seconds=time.perf_counter() - start)


# ------------------------------------------------------------------------------- loading


def load_manifest(dataset_dir: str | Path, category: str) -> dict:
    """The manifest of one built class, its ``manifest_hash`` checked.

    Raises
    ------
    FileNotFoundError when the class has not been merged yet; ValueError when the manifest
    does not match its hash.
    """
    path = Path(dataset_dir) / category / paths.MANIFEST_NAME
    if not path.is_file():
        raise FileNotFoundError(f"no built dataset for class {category!r}: {path} is missing "
                                "(run `paper-repro data` or ensure_dataset)")
    manifest = json.loads(path.read_text(encoding="utf-8"))
    content = {k: v for k, v in manifest.items() if k not in ("manifest_hash", "provenance")}
    if _canonical_hash(content) != manifest.get("manifest_hash"):
        raise ValueError(f"{path}: content does not match manifest_hash (edited or corrupted)")
    return manifest


def load_split(dataset_dir: str | Path, category: str, split: str = "train") -> np.ndarray:
    """The fields of one split (or ``"all"``) of one class.

    Returns
    -------
    (N, R, R, R) float32, a read-only memory map into ``sdf.npy`` (rows of a split are
    contiguous), raw signed distances, positive inside, grid of :mod:`paper_repro.grid`.
    """
    manifest = load_manifest(dataset_dir, category)
    if split == "all":
        lo, hi = 0, manifest["n_ok"]
    elif split in SPLITS:
        lo, hi = manifest["splits"][split]
    else:
        raise ValueError(f"unknown split {split!r} (known: {', '.join(SPLITS)}, all)")
    if manifest["n_ok"] == 0:
        r = manifest["build"]["resolution"]
        return np.zeros((0, r, r, r), np.float32)
    array = np.load(Path(dataset_dir) / category / manifest["array"]["file"], mmap_mode="r")
    if list(array.shape) != manifest["array"]["shape"]:
        raise ValueError(f"{dataset_dir}/{category}/sdf.npy has shape {array.shape}, manifest says {manifest['array']['shape']}")
    return array[lo:hi]


def ensure_dataset(profile: Profile | str, categories: Sequence[str] | None = None, root: str | Path | None = None,
                   workers: int | None = None, progress: bool = True) -> Path:
    """Build the profile's dataset into :func:`paper_repro.paths.dataset_dir` if needed.

    A no-op for classes already merged with the same parameters and code; otherwise builds
    (resuming any partial build) with ``profile.data``'s source, resolution, count, padding,
    seed and split. ShapeNet profiles read ``$PAPER_REPRO_SHAPENET`` and use every model.

    Returns
    -------
    The dataset folder, e.g. ``data/procedural/r64``, holding one merged folder per class.
    """
    if not isinstance(profile, Profile):
        profile = load_profile(profile)
    data = profile.data
    categories = list(CATEGORIES if categories is None else categories)
    out = paths.dataset_dir(data.source, data.resolution, root)
    is_shapenet = data.source == "shapenet"
    report = build_dataset(
        data.source, categories, data.resolution, None if is_shapenet else data.count, out,
        workers=workers, seed=data.seed, padding=data.padding, split=data.split, truncation=data.truncation,
        shapenet_root=paths.shapenet_root() if is_shapenet else None, progress=progress,
    )
    empty = [c for c, r in report.classes.items() if not r.merged or r.ok == 0]
    if empty:
        raise RuntimeError(f"dataset {out}: classes {empty} could not be built (see the messages above)")
    return out


# ------------------------------------------------------------------------------- command line


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``paper-repro data --source procedural --classes chair,table,car --resolution 64 ...``."""
    parser.add_argument("--profile", default=None, help="take defaults from a profile (smoke, cpu, paper or a YAML path)")
    parser.add_argument("--source", choices=SOURCES, default=None, help="shape source (default: the profile's, else procedural)")
    parser.add_argument("--classes", default=",".join(CATEGORIES), help="comma-separated classes (default: all)")
    parser.add_argument("--resolution", type=int, default=None, help="grid resolution R (default: profile's, else 64)")
    parser.add_argument("--count", type=int, default=None,
                        help="shapes per class (procedural default: profile's; ShapeNet default: all models)")
    parser.add_argument("--out", type=Path, default=None, help="dataset folder (default: data/<source>/r<R>)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all cores; 1: in-process)")
    parser.add_argument("--shard", default="0/1", help="build every n-th shape starting at i, as 'i/n' (default 0/1)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the procedural shapes and of the split")
    parser.add_argument("--padding", type=float, default=None, help="normalize_mesh padding (default 0.05)")
    parser.add_argument("--shapenet-root", type=Path, default=None, help="ShapeNetCore v1/v2 tree (default: $PAPER_REPRO_SHAPENET)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_cli(args: argparse.Namespace) -> int:
    """Run ``paper-repro data``; exit status 0 unless nothing could be built (1) or bad arguments (2)."""
    try:
        data = load_profile(args.profile).data if args.profile else DataConfig()
        source = args.source or data.source
        resolution = args.resolution or data.resolution
        count = args.count if args.count is not None else (None if source == "shapenet" else data.count)
        out = args.out or paths.dataset_dir(source, resolution)
        classes = [c.strip() for c in args.classes.split(",") if c.strip()]
        report = build_dataset(
            source, classes, resolution, count, out, workers=args.workers, shard=args.shard,
            seed=data.seed if args.seed is None else args.seed,
            padding=data.padding if args.padding is None else args.padding,
            shapenet_root=args.shapenet_root or paths.shapenet_root(), split=data.split, truncation=data.truncation,
            progress=not args.no_progress,
        )
    except (ValueError, FileNotFoundError) as exc:
        print(f"paper-repro data: error: {exc}", file=sys.stderr)
        return 2
    for c in report.classes.values():
        state = "merged" if c.merged else f"{c.pending} shapes pending (other shards or a rerun)"
        print(f"{c.category}: shard {args.shard}: {c.ok} ok ({c.built} built now, {c.reused} reused), "
              f"{c.skipped} skipped, {c.failed} failed; class {state}")
    print(f"{report.out_dir} in {report.seconds:.1f} s")
    in_shard = sum(c.in_shard for c in report.classes.values())
    return 0 if report.ok > 0 or in_shard == 0 else 1
