"""Meshes -> per-class SDF datasets: parallel, sharded, resumable, atomic, locked.

Layout of a built dataset (``out`` is e.g. :func:`paper_repro.paths.dataset_dir`
``("procedural", 64)`` = ``data/procedural/r64``)::

    out/<class>/shapes/00012.npy    (R, R, R) float32 SDF of shape 12 (only when ok)
    out/<class>/shapes/00012.json   its record: source, seed or path, status, reason,
                                    normalization, split, and the key it was built under
    out/<class>/sdf.npy             (N, R, R, R) float32, the N ok shapes, rows ordered
                                    train, then val, then test (each by shape index)
    out/<class>/manifest.json       every shape (ok or skipped + reason), the row ranges of
                                    the splits, the resolved build parameters, identity,
                                    integrity record, provenance and ``manifest_hash``

Reading is :mod:`paper_repro.data.dataset`'s job (manifest and array checked on load).

How a build proceeds
--------------------
Each shape is built by one task (in worker processes; in this process for ``workers=1``
unless ``isolate``, which ``paper-repro data`` sets) that writes its ``.npy`` and then its
``.json`` record, each atomically (:mod:`paper_repro.io`). A record is the shape's
completion mark, so a killed build resumes where it stopped: shapes whose record exists and
matches the current key are skipped. ``shard=(i, n)`` builds only the shapes with
``index % n == i``; whichever invocation finds every shape of a class done merges the class
into ``sdf.npy`` and writes ``manifest.json`` last. Since each shape's field
depends only on its own input, sharded, resumed and one-shot builds give identical bytes.
One writer at a time per class folder (a lock file naming its PID; a stale lock is taken over).

Chosen shapes
-------------
:func:`ensure_shapes` gives the fields of a few shapes of a profile's dataset (by shape index,
or by position within a split, as :func:`~paper_repro.data.dataset.load_split` orders its rows)
without building the rest: from ``sdf.npy`` when the class is merged, else from the same
``shapes/`` files, building the missing ones under the class folder's lock, so that a later
full build reuses them (they are its own tasks, under the same key) and the bytes are those of
the rows a full build gives. A split's membership is :func:`~paper_repro.data.plan.assign_split`
of each shape, as the merge computes it; for shapes not built yet it assumes that they build
(procedural shapes always have so far: a skipped one would have no row and shift the rows
after it in its split), and a chosen shape that does not build is an error.

Identity
--------
A shape's key is what its field *is* a function of: source, class, resolution, padding, the
band if any (``sdf_band``), the mode if not the default (``sdf_mode``),
:data:`paper_repro.geometry.SDF_ALGORITHM_VERSION` (the mesh -> field computation), and the input itself: the procedural
``(seed, GENERATOR_VERSION)``, or the SHA-256 of a mesh file's bytes (an edited mesh is
rebuilt; a moved one with the same bytes and id is not). Never the text of the source code:
a refactor that changes no value keeps every cached dataset valid. Whoever changes a stored
value bumps that version (or the procedural ``GENERATOR_VERSION``) by hand.

Stored values
-------------
``float32`` raw signed distances in unit-cube units (positive inside, the grid of
:mod:`paper_repro.grid`), computed by :func:`paper_repro.geometry.mesh_to_sdf` after
:func:`paper_repro.geometry.normalize_mesh`. The scaling the generators train on,
``clip(sdf / truncation, -1, 1)``, is applied when training, with the training profile's
``data.truncation``: one dataset serves every scaling. A banded dataset (``band=b``,
``data.sdf_band``, folder ``r<R>-band<b>``) stores the exact field where ``|sdf| < b`` and
``+-b`` beyond: the same scaled fields for every ``truncation <= b``, and training refuses
a larger truncation on it. ``sdf_mode="faces"`` (``data.sdf_mode``, folder ``r<R>-faces``)
stores the distance to every face instead of to the solid's boundary
(:attr:`~paper_repro.config.DataConfig.sdf_mode`).

Faults
------
Bad input (unreadable file, empty mesh, NaN/inf vertices, only degenerate faces, faces that
are not triangles, as :func:`paper_repro.geometry.validate_mesh` judges) is recorded with its
reason, reported on the console, and left out of ``sdf.npy``: never zero-filled, never fatal
to the batch. A fault of the environment (an ``OSError`` while writing: disk full, file-size
limit, permission; a worker killed; out of memory) is *not* recorded: the shape stays to do,
the command exits non-zero, and the next run retries it.
"""

from __future__ import annotations

import contextlib
import hashlib
import operator
import os
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from tqdm.auto import tqdm

from .. import geometry, grid, paths
from ..config import CATEGORIES, DataConfig, Profile, check_category, require_profile
from ..io import atomic_path, atomic_save_npy, atomic_write_json
from ..locks import check_writable, folder_lock
from ..parallel import default_workers, run_jobs
from . import procedural, shapenet
from .plan import (
    ClassPlan,
    dataset_folder,
    ShapeTask,
    check_build_arguments,
    check_folder,
    check_memory,
    parse_shard,
    plan_class,
    read_json,
)
from .dataset import (
    SPLITS,
    DatasetError,
    content_hash,
    load_manifest,
    load_rows,
    load_split,
    manifest_problem,
    spot_check_rows,
)

__all__ = ["ClassReport", "BuildReport", "build_dataset", "ensure_dataset", "ensure_shapes"]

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


def _load_input(task: ShapeTask) -> tuple[np.ndarray, np.ndarray, dict]:
    if task.source == "procedural":
        shape = procedural.make_shape(task.category, task.index, task.seed, resolution=task.resolution,
                                      part_voxels=task.part_voxels)
        vertices, faces = shape.vertices, shape.faces
        info = {"variant": shape.variant, "params": shape.params}
    else:
        vertices, faces = geometry.load_mesh(task.path, file_type=task.file_type)
        info = {"file_type": task.file_type} if task.source == "meshes" else {}
    vertices, faces = geometry.validate_mesh(vertices, faces, task.label())  # drops zero-area faces
    return vertices, faces, info


def _build_one(task: ShapeTask) -> dict:
    """Build, write and record one shape; returns its record (``status`` ok / skipped / failed).

    ``failed`` (a fault of the environment: memory, or an OSError while writing) is returned
    but never written, so that the next run retries the shape.
    """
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
    sdf = None
    try:
        vertices, faces, info = _load_input(task)
        record.update(info, n_vertices=int(len(vertices)), n_faces=int(len(faces)))
        normalized, norm = geometry.normalize_mesh(vertices, padding=task.padding)
        sdf = np.asarray(geometry.mesh_to_sdf(normalized, faces, task.resolution, band=task.band,
                                              clip_hidden=geometry.SDF_MODES[task.sdf_mode],
                                              budget=geometry.Budget(task.max_seconds)), dtype=np.float32)
        r = task.resolution
        if sdf.shape != (r, r, r):
            raise geometry.MeshError(f"{task.label()}: SDF has shape {sdf.shape}, expected {(r, r, r)}")
        if not np.isfinite(sdf).all():
            raise geometry.MeshError(f"{task.label()}: SDF has non-finite values")
        # Zero is legitimate (a table top thinner than a voxel at 16^3), so it is only noted.
        record["inside_cells"] = int((sdf > 0).sum())
        record["normalization"] = norm.to_dict()
        record.update(status="ok", reason=None, sdf_sha256=hashlib.sha256(sdf.tobytes()).hexdigest())
    except MemoryError as exc:  # not the input's fault: leave unrecorded, a rerun retries
        return {**record, "status": "failed", "reason": f"out of memory: {exc}"}
    except geometry.SdfTooSlow as exc:  # slow is not bad: unrecorded, a rerun with more time builds it
        return {**record, "status": "failed", "reason": f"{task.rel_path or task.label()}: {exc}"}
    except Exception as exc:  # noqa: BLE001 - bad input must never stop the batch
        if task.path is not None and task.key.get("content_sha256") is not None and not os.path.exists(task.path):
            # Present when the build was planned, gone now: missing, not bad. Left unrecorded,
            # so it is built when it is back.
            return {**record, "status": "failed",
                    "reason": f"{task.rel_path}: missing (moved or deleted during the build); rerun when it is back"}
        reason = str(exc) if isinstance(exc, geometry.MeshError) else f"{type(exc).__name__}: {exc}"
        if task.path is not None:  # recorded relative to the root, so the hash is location-free
            reason = reason.replace(task.path, task.rel_path)
        label = task.rel_path if task.path is not None else task.label()
        if label not in reason:
            reason = f"{label}: {reason}"
        record.update(status="skipped", reason=reason, normalization=None)
        sdf = None
    target = task.npy if sdf is not None else task.record_path
    try:
        if sdf is not None:
            atomic_save_npy(task.npy, np.ascontiguousarray(sdf))
        target = task.record_path
        atomic_write_json(task.record_path, record)
    except OSError as exc:  # disk full, file-size limit, permission: the environment's fault
        return {**record, "status": "failed", "reason": f"cannot write {target}: {exc.strerror or exc}"}
    return record


def _done_record(task: ShapeTask) -> dict | None:
    """The task's record if it is complete and was built under the same key, else None."""
    record = read_json(task.record_path)
    if not record or record.get("key") != task.key or record.get("status") not in ("ok", "skipped"):
        return None
    if record["status"] == "ok" and not task.npy.is_file():
        return None
    return record


def _is_complete(plan: ClassPlan) -> bool:
    """Whether the plan's class folder holds a merged dataset of the same build and identity
    whose array is present at its recorded size."""
    manifest = read_json(plan.class_dir / paths.MANIFEST_NAME)
    sdf = plan.class_dir / paths.SDF_NAME
    return bool(
        manifest
        and manifest_problem(manifest) is None
        and manifest.get("build") == plan.build
        and manifest.get("identity") == plan.identity
        and sdf.is_file()
        and sdf.stat().st_size == (manifest.get("integrity") or {}).get("file_size")
    )


def _read_shape(npy: Path, record: dict, resolution: int) -> np.ndarray:
    """The ``(R, R, R)`` float32 field of one built shape, checked against its record's
    ``sdf_sha256`` (what the merge copies into ``sdf.npy``, byte for byte)."""
    r = int(resolution)
    field_ = np.load(npy)
    if field_.shape != (r, r, r) or field_.dtype != np.float32:
        raise DatasetError(f"{npy}: shape file is {field_.shape} {field_.dtype}, expected {(r, r, r)} float32")
    if hashlib.sha256(field_.tobytes()).hexdigest() != record["sdf_sha256"]:
        raise DatasetError(f"{npy}: shape file does not match its record (corrupted); delete it and rerun")
    return field_


# ------------------------------------------------------------------------------- merging


def _merge(plan: ClassPlan, records: list[dict]) -> dict:
    """Write ``sdf.npy`` (rows by split, then index) and then ``manifest.json``.

    The array is streamed row by row through a plain file (a class of thousands of 64^3
    shapes never has to fit in memory, and a full disk is an ``OSError``, not a bus error as
    it would be through a memory map).
    """
    r = plan.build["resolution"]
    ok = [rec for rec in records if rec["status"] == "ok"]
    ordered = sorted(ok, key=lambda rec: (SPLITS.index(rec["split"]), rec["index"]))
    rows, bounds, start = {}, {}, 0
    for name in SPLITS:
        n = sum(1 for rec in ordered if rec["split"] == name)
        bounds[name] = [start, start + n]
        start += n
    digest, sampled = hashlib.sha256(), hashlib.sha256()
    spot = spot_check_rows(len(ordered))
    spot_set = set(spot)
    out = plan.class_dir / paths.SDF_NAME
    with atomic_path(out) as tmp:
        with open(tmp, "wb") as fh:
            header = {"descr": np.lib.format.dtype_to_descr(np.dtype(np.float32)), "fortran_order": False,
                      "shape": (len(ordered), r, r, r)}
            np.lib.format.write_array_header_1_0(fh, header)
            for row, rec in enumerate(ordered):
                data = _read_shape(plan.class_dir / paths.SHAPES_DIRNAME / f"{rec['index']:05d}.npy", rec, r).tobytes()
                fh.write(data)
                digest.update(data)
                if row in spot_set:
                    sampled.update(data)
                rows[rec["index"]] = row
            file_size = fh.tell()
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
        "scaling": {"formula": "clip(sdf / truncation, -1, 1)", "applied": False,
                    "truncation": "the training profile's data.truncation (not part of the dataset)"},
        "splits": bounds,
        "n_ok": len(ordered),
        "n_skipped": len(records) - len(ordered),
        "shapes": shapes,
    }
    manifest["manifest_hash"] = content_hash(manifest)
    manifest["identity"] = plan.identity
    manifest["integrity"] = {"file_size": file_size, "sample_rows": spot, "sample_sha256": sampled.hexdigest()}
    manifest["provenance"] = plan.provenance
    atomic_write_json(plan.class_dir / paths.MANIFEST_NAME, manifest)
    return manifest


# ------------------------------------------------------------------------------- building


def _run_tasks(tasks: list[ShapeTask], workers: int, progress: bool, isolate: bool = False) -> list[dict]:
    """Run ``tasks`` (``isolate``: in worker processes even for one worker, see
    :func:`paper_repro.parallel.run_jobs`); returns the records of those that ran (a dead worker
    loses the rest)."""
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
        run_jobs(_build_one, [(t,) for t in tasks], workers, note, isolate=isolate)
    except BrokenProcessPool:
        tqdm.write(f"a worker process died (killed, or out of memory); {len(tasks) - len(records)} shapes "
                   "not built; rerun the same command to resume", file=sys.stderr)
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
    root: str | Path | None = None,
    split: Sequence[float] = DataConfig.split,
    band: float | None = None,
    overwrite: bool = False,
    progress: bool = True,
    part_voxels: float = procedural.MIN_PART_VOXELS,
    max_seconds: float | None = None,
    sdf_mode: str = DataConfig.sdf_mode,
    isolate: bool = False,
) -> BuildReport:
    """Build (or resume, or complete) the SDF dataset of ``categories`` under ``out_dir``.

    Parameters
    ----------
    source : ``"procedural"`` (:mod:`paper_repro.data.procedural`), ``"shapenet"``
        (:mod:`paper_repro.data.shapenet`, read from ``root``) or ``"meshes"`` (one class from
        the folder ``root``, :mod:`paper_repro.data.meshes`).
    categories : class names: procedural generators, ShapeNet classes, or (meshes) any one
        name :func:`paper_repro.config.check_category` accepts.
    resolution : grid resolution ``R`` (:data:`MIN_RESOLUTION` .. :data:`MAX_RESOLUTION`).
    count : shapes per class; for file sources the first ``count`` by id (None: all).
    out_dir : dataset folder; one sub-folder per class (layout in the module docstring).
    workers : processes (default: all cores); 1 builds in this process unless ``isolate``.
    shard : ``(i, n)`` or ``"i/n"``: build only shapes with ``index % n == i``.
    seed : seed of the procedural shapes and of the split.
    padding : passed to :func:`paper_repro.geometry.normalize_mesh`.
    root : the ShapeNetCore tree, or the folder of meshes.
    split : train / val / test fractions (:attr:`paper_repro.config.DataConfig.split`).
    band : world units, or None (exact everywhere): store ``mesh_to_sdf(..., band=band)``,
        exact where ``|sdf| < band`` and ``+-band`` beyond (:attr:`~paper_repro.config.DataConfig.sdf_band`).
        Part of the dataset's key: another band is another dataset.
    overwrite : replace a class folder that holds a dataset of other parameters (otherwise
        that is an error).
    progress : show a tqdm bar (skipped shapes are always reported on stderr).
    part_voxels : procedural only: thinnest part in voxels of ``resolution``
        (:attr:`~paper_repro.config.DataConfig.min_part_voxels`). Part of the key.
    max_seconds : SDF seconds per shape; a shape past it stops, is reported as too slow (with
        the stage) and counted as failed, not skipped: nothing is recorded, so a rerun with a
        larger budget builds it. Not part of the key.
    sdf_mode : ``"boundary"`` (default, Eq. 1) or ``"faces"`` (the distance to every face, in
        bounded time): :attr:`~paper_repro.config.DataConfig.sdf_mode`. Part of the key when
        not the default: another mode is another dataset.
    isolate : build even with one worker (or one shape to do) in a worker process, so that
        Ctrl-C stops within a second inside one long shape (what ``paper-repro data`` does; see
        :func:`paper_repro.parallel.run_jobs`). The same bytes either way.

    Returns
    -------
    BuildReport; a class is ``merged`` once all its shapes (of every shard) are done.

    Raises
    ------
    DatasetError for bad arguments or a folder holding another dataset;
    :class:`~paper_repro.data.shapenet.ShapeNetError` /
    :class:`~paper_repro.data.meshes.MeshFolderError` when the input folder is missing;
    a lock error when another build writes the same class. Bad meshes never raise.
    """
    start = time.perf_counter()
    categories = list(categories)
    workers = default_workers() if workers is None else int(workers)
    check_build_arguments(source, categories, resolution, count, float(padding), split, workers)
    if band is not None and not (np.isfinite(band) and band > 0):
        raise DatasetError(f"--band must be a positive distance in unit-cube units, got {band}")
    if not (np.isfinite(part_voxels) and 0 < part_voxels <= 16):
        raise DatasetError(f"--part-voxels must be in (0, 16], got {part_voxels}")
    if sdf_mode not in geometry.SDF_MODES:
        raise DatasetError(f"--sdf-mode must be one of {', '.join(geometry.SDF_MODES)}, got {sdf_mode!r}")
    shard_i, shard_n = parse_shard(shard)
    out_dir = check_writable(Path(out_dir), what="dataset folder")
    if source != "procedural" and root is None:
        raise DatasetError(f"--source {source} needs " + ("--shapenet-root (or $PAPER_REPRO_SHAPENET)"
                                                          if source == "shapenet" else "--meshes DIR"))
    if max_seconds is not None and not max_seconds > 0:
        raise DatasetError(f"--max-seconds must be positive, got {max_seconds}")
    plans = [plan_class(source, c, resolution, count, out_dir, seed, padding, split, root, band, part_voxels,
                        max_seconds, sdf_mode)
             for c in categories]
    with contextlib.ExitStack() as locks:
        for plan in plans:
            # One writer per shard of a class folder: shards build disjoint shapes, so they may
            # run at once (a cluster array); the last to finish merges, atomically.
            name = paths.LOCK_NAME if shard_n == 1 else f"{paths.LOCK_NAME}.shard-{shard_i}-of-{shard_n}"
            locks.enter_context(folder_lock(plan.class_dir, what="dataset class folder", name=name))
            check_folder(plan, overwrite)
            if shard_n == 1:
                _remove_debris(plan.class_dir)  # concurrent shards may own temp files
        try:
            reports = _build_locked(plans, shard_i, shard_n, workers, progress, isolate)
        except BaseException:
            # Ctrl-C or a failure: the workers are stopped by now (parallel.job_pool), so a
            # temporary file one of them was writing has no owner; still under the lock.
            if shard_n == 1:
                for plan in plans:
                    _remove_debris(plan.class_dir)
            raise
    return BuildReport(out_dir=out_dir, classes=reports, seconds=time.perf_counter() - start)


#: A split with fewer shapes than this is said to be tiny when a class is merged.
TINY_SPLIT = 5


def _warn_small_splits(category: str, splits: dict[str, list[int]], n_ok: int) -> None:
    """Say on stderr which splits of a merged class are empty or tiny (a 10-mesh class may get
    no test shape at all: evaluation would then have nothing to compare with)."""
    small = {name: hi - lo for name, (lo, hi) in splits.items() if hi - lo < TINY_SPLIT}
    if small and n_ok:
        what = ", ".join(f"{name} {n}" for name, n in small.items())
        print(f"warning: {category}: {'empty' if 0 in small.values() else 'tiny'} split(s) of {n_ok} shapes: {what} "
              "(training uses train, the quality monitor val, evaluation test); add shapes, or change data.split",
              file=sys.stderr)


def _remove_debris(class_dir: Path) -> None:
    """Delete temporary files a killed writer left (only called while holding the lock, so no
    live writer owns them)."""
    for folder in (class_dir, class_dir / paths.SHAPES_DIRNAME):
        for tmp in folder.glob(".*.tmp") if folder.is_dir() else ():
            tmp.unlink(missing_ok=True)


def _build_locked(plans: list[ClassPlan], shard_i: int, shard_n: int, workers: int,
                  progress: bool, isolate: bool = False) -> dict[str, ClassReport]:
    todo: list[ShapeTask] = []
    state: dict[str, dict] = {}
    for plan in plans:
        mine = [t for t in plan.tasks if t.index % shard_n == shard_i]
        complete = _is_complete(plan)
        if complete:
            done = {s["index"]: s for s in read_json(plan.class_dir / paths.MANIFEST_NAME)["shapes"]}
        else:
            done = {t.index: rec for t in mine if (rec := _done_record(t)) is not None}
        state[plan.category] = {"mine": mine, "done": done, "complete": complete, "built": []}
        todo += [t for t in mine if t.index not in done]

    records = _run_tasks(todo, workers, progress, isolate)
    failed: dict[str, int] = {}
    lost = {p.category: sum(t.category == p.category for t in todo) - sum(r["category"] == p.category for r in records)
            for p in plans}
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
                manifest = _merge(plan, recs)
                merged = True
                n_ok = sum(r["status"] == "ok" for r in recs)
                print(f"{plan.category}: {n_ok} of {len(recs)} shapes ok -> {plan.class_dir / paths.SDF_NAME}")
                _warn_small_splits(plan.category, manifest["splits"], n_ok)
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
    return reports


def ensure_dataset(profile: Profile, categories: Sequence[str] | None = None, root: str | Path | None = None,
                   workers: int | None = None, progress: bool = True) -> Path:
    """The dataset folder a profile trains on, built first if needed.

    Procedural and ShapeNet classes are built into :func:`~paper_repro.data.plan.dataset_folder`
    with ``profile.data``'s source, resolution, count, padding, seed, split, band, part floor
    and SDF mode (a no-op when already merged with the same parameters; a partial build
    resumes). A class of your own (``paper-repro data --source meshes``) is never built here:
    it is looked up, already built, under ``dataset_folder("meshes", R, ...)`` (``r<R>``, or
    e.g. ``r<R>-faces`` for ``data.sdf_mode: faces``).

    Returns
    -------
    The dataset folder, e.g. ``data/procedural/r64``, holding one merged folder per class.

    Raises
    ------
    DatasetError
        a class that cannot be built and has not been built, or classes of different sources.
    """
    data = require_profile(profile).data
    categories = [check_category(c) for c in (CATEGORIES if categories is None else categories)]
    buildable = procedural.GENERATORS if data.source == "procedural" else shapenet.SYNSETS
    own = [c for c in categories if data.source == "meshes" or c not in buildable]
    if own:
        out = dataset_folder("meshes", data.resolution, root, data.sdf_band, sdf_mode=data.sdf_mode)
        if len(own) != len(categories):
            raise DatasetError(f"classes {own} are your own (source 'meshes') and {sorted(set(categories) - set(own))} "
                               f"are {data.source}: use them one source at a time")
        for c in own:
            if not (out / c / paths.MANIFEST_NAME).is_file():
                mode = "" if data.sdf_mode == DataConfig.sdf_mode else f" --sdf-mode {data.sdf_mode}"
                raise DatasetError(f"class {c!r} has no {data.source} source and no dataset at {out / c}: build it with "
                                   f"`paper-repro data --source meshes --meshes DIR --class {c} "
                                   f"--resolution {data.resolution}{mode}`")
            load_split(out, c, "all", resolution=data.resolution)  # checks manifest, array, resolution
        return out
    out = dataset_folder(data.source, data.resolution, root, data.sdf_band, data.min_part_voxels, data.sdf_mode)
    is_shapenet = data.source == "shapenet"
    count, source_root = (None, paths.shapenet_root()) if is_shapenet else (data.count, None)
    # Already built: no lock needed to read it (a merge replaces files atomically), so runs
    # started together on one dataset do not refuse each other.
    if all(_is_complete(plan_class(data.source, c, data.resolution, count, out, data.seed, data.padding, data.split,
                                   source_root, data.sdf_band, data.min_part_voxels, sdf_mode=data.sdf_mode))
           for c in categories):
        return out
    report = build_dataset(
        data.source, categories, data.resolution, count, out,
        workers=workers, seed=data.seed, padding=data.padding, split=data.split,
        band=data.sdf_band, root=source_root, progress=progress, part_voxels=data.min_part_voxels,
        sdf_mode=data.sdf_mode,
    )
    empty = [c for c, r in report.classes.items() if not r.merged or r.ok == 0]
    if empty:
        raise DatasetError(f"dataset {out}: classes {empty} could not be built (see the messages above); "
                           "rerun to retry shapes that failed for lack of disk or memory")
    return out


def _merged_shapes(folder: Path, category: str, wanted: list[int], split: str | None, resolution: int) -> np.ndarray:
    """:func:`ensure_shapes` from a merged class: the rows of the chosen shapes of ``sdf.npy``."""
    manifest = load_manifest(folder, category)
    if split is None:
        by_index = {e["index"]: e for e in manifest["shapes"]}
        missing = [i for i in wanted if i not in by_index]
        if missing:
            raise IndexError(f"{folder / category}: no shape {missing[0]} among its {len(by_index)} shapes")
        no_row = [by_index[i] for i in wanted if not isinstance(by_index[i].get("row"), int)]
        if no_row:
            raise DatasetError(f"{folder / category}: shape {no_row[0]['index']} has no field "
                               f"({no_row[0].get('status')}: {no_row[0].get('reason')})")
        rows = [by_index[i]["row"] for i in wanted]
    else:
        lo, hi = (0, manifest["n_ok"]) if split == "all" else manifest["splits"][split]
        outside = [j for j in wanted if not 0 <= j < hi - lo]
        if outside:
            raise IndexError(f"{folder / category}: no shape {outside[0]} in the {split} split of {hi - lo} shapes")
        rows = [lo + j for j in wanted]
    return load_rows(folder, category, rows, manifest=manifest, resolution=resolution)


def _split_members(plan: ClassPlan, records: dict[int, dict | None]) -> dict[str, list[int]]:
    """The shape indices of each split (and ``"all"``) in the order of the rows a merge of
    ``plan`` would give (:func:`_merge`), taking a shape without a record as one that builds."""
    ok = [t for t in plan.tasks if (records.get(t.index) or {}).get("status") != "skipped"]
    members = {name: [t.index for t in ok if t.split == name] for name in SPLITS}
    members["all"] = [i for name in SPLITS for i in members[name]]
    return members


def _build_chosen(plan: ClassPlan, todo: list[ShapeTask], workers: int, progress: bool) -> None:
    """Build ``todo`` (shapes of ``plan``) under the class folder's lock, as a full build would."""
    check_memory(plan.build["resolution"], workers)
    check_writable(plan.class_dir.parent, what="dataset folder")
    with folder_lock(plan.class_dir, what="dataset class folder", name=paths.LOCK_NAME):
        check_folder(plan, overwrite=False)
        todo = [t for t in todo if _done_record(t) is None]  # another process may have built them since
        records = _run_tasks(todo, workers, progress)
    bad = [rec for rec in records if rec["status"] != "ok"]
    if bad:
        rec = bad[0]
        if rec["status"] == "skipped":
            raise DatasetError(f"{plan.class_dir}: procedural shape {rec['index']} did not build ({rec['reason']}), "
                               "so it has no field; procedural shapes are expected always to build, and the rows "
                               "after it in its split are not where ensure_shapes took them to be: build the "
                               "whole class (`paper-repro data`, or ensure_dataset) and read its rows")
        raise DatasetError(f"{plan.class_dir}: shape {rec['index']} was not built ({rec['reason']}); rerun to retry")
    if len(records) < len(todo):
        raise DatasetError(f"{plan.class_dir}: {len(todo) - len(records)} shapes were not built (a worker died); "
                           "rerun to retry")


def ensure_shapes(profile: Profile, category: str, indices, *, split: str | None = None,
                  root: str | Path | None = None, dataset: str | Path | None = None, workers: int = 1,
                  progress: bool = False) -> np.ndarray:
    """The fields of chosen shapes of a profile's dataset, building only those shapes.

    The dataset is :func:`ensure_dataset`'s (``profile.data``). A merged class is read from
    its ``sdf.npy``; otherwise (procedural) the chosen shapes are read from, or built into,
    the class's ``shapes/`` files, which a later full build reuses (module docstring,
    "Chosen shapes"). A class of another source is built whole with :func:`ensure_dataset`
    first.

    Parameters
    ----------
    profile : the resolved profile; its ``data`` section names the dataset.
    category : one class.
    indices : which shapes, any order, repeats allowed: shape indices (``split=None``;
        ``0 .. data.count - 1``, the ``NNNNN`` of ``shapes/NNNNN.npy``), or positions within
        ``split``, i.e. ``load_split(dataset, category, split)[j]`` for each ``j``.
    split : None, ``"train"``, ``"val"``, ``"test"`` or ``"all"`` (as :func:`load_split`).
    root : data root, as :func:`ensure_dataset` (default ``$PAPER_REPRO_DATA`` or ``data/``).
    dataset : the dataset folder itself (one sub-folder per class), instead of the profile's
        under ``root``.
    workers : processes for the shapes to build (default 1: in this process, since a handful
        of shapes build in less time than a pool takes to start).
    progress : a tqdm bar over the shapes built.

    Returns
    -------
    (K, R, R, R) float32, one field per index in the order given: raw signed distances in
    unit-cube units, positive inside, grid of :mod:`paper_repro.grid`; the same bytes as those
    rows of :func:`load_split` once the class is built.

    Raises
    ------
    IndexError
        an index outside the class, or a position outside the split.
    DatasetError
        a chosen shape that has no field (skipped when built: see the module docstring for
        what that means for positions within a split), a shape that could not be built, or a
        class folder that holds a dataset of other parameters.
    FolderLockedError
        shapes to build while another process writes the class folder.
    """
    data = require_profile(profile).data
    category = check_category(category)
    if split is not None and split != "all" and split not in SPLITS:
        raise ValueError(f"unknown split {split!r} (known: {', '.join(SPLITS)}, all, or None for shape indices)")
    wanted = [operator.index(i) for i in indices]
    r = data.resolution
    if data.source != "procedural" or category not in procedural.GENERATORS:
        folder = Path(dataset) if dataset is not None else ensure_dataset(profile, [category], root=root,
                                                                           workers=workers, progress=progress)
        return _merged_shapes(folder, category, wanted, split, r)
    folder = Path(dataset) if dataset is not None else dataset_folder(
        "procedural", r, root, data.sdf_band, data.min_part_voxels, data.sdf_mode)
    plan = plan_class("procedural", category, r, data.count, folder, data.seed, data.padding, data.split, None,
                      data.sdf_band, data.min_part_voxels, sdf_mode=data.sdf_mode)
    if _is_complete(plan):
        return _merged_shapes(folder, category, wanted, split, r)
    if split is None:
        outside = [i for i in wanted if not 0 <= i < len(plan.tasks)]
        if outside:
            raise IndexError(f"{plan.class_dir}: no shape {outside[0]} among its {len(plan.tasks)} shapes")
        chosen = wanted
        records = {i: _done_record(plan.tasks[i]) for i in chosen}
    else:
        records = {t.index: _done_record(t) for t in plan.tasks}
        members = _split_members(plan, records)[split]
        outside = [j for j in wanted if not 0 <= j < len(members)]
        if outside:
            raise IndexError(f"{plan.class_dir}: no shape {outside[0]} in the {split} split of {len(members)} shapes")
        chosen = [members[j] for j in wanted]
    skipped = [records[i] for i in chosen if (records[i] or {}).get("status") == "skipped"]
    if skipped:
        raise DatasetError(f"{plan.class_dir}: shape {skipped[0]['index']} has no field (skipped: {skipped[0]['reason']})")
    todo = [plan.tasks[i] for i in sorted(set(chosen)) if records[i] is None]
    if todo:
        _build_chosen(plan, todo, workers, progress)
    fields = []
    for i in chosen:
        record = records[i] or _done_record(plan.tasks[i])
        if record is None:  # built, then removed under us (another build's --overwrite)
            raise DatasetError(f"{plan.tasks[i].record_path}: gone after it was built; rerun")
        fields.append(_read_shape(plan.tasks[i].npy, record, r))
    return np.stack(fields) if fields else np.zeros((0, r, r, r), np.float32)
