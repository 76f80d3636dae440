"""Reading a built SDF dataset: manifests checked against their hash, arrays against theirs.

A dataset class folder (written by :mod:`paper_repro.data.build`) holds
:data:`paper_repro.paths.SDF_NAME`, a ``(N, R, R, R)`` float32 stack of raw signed distances
(unit-cube units, positive inside, the grid of :mod:`paper_repro.grid`), and
:data:`paper_repro.paths.MANIFEST_NAME`, which says what each row is.

Identity and integrity
----------------------
``manifest_hash`` is a SHA-256 of the manifest's content (build parameters, every shape's
record, the row ranges of the splits and the SHA-256 of the array's values), leaving out the
parts that describe rather than define the data (:data:`UNHASHED`: provenance such as the
git revision, the identity versions and the integrity record), so the same data has the same
hash on every machine and commit, and a refactor of the code changes nothing.

Loading checks the array every time: its file size, the SHA-256 of a fixed sample of rows
recorded at merge time, and (the default, ``verify="rows"``) every row it returns against its
shape's own ``sdf_sha256``, so that a row edited anywhere (a NaN, a flipped sign) is refused
naming the row and the shape; this costs one pass over the rows returned, which a training run
reads anyway. ``verify="sample"`` skips the per-row pass; ``verify="full"`` also checks the
whole array against ``array.sha256``. A mismatch is a :class:`DatasetError` naming the file.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..errors import BadDataError, ReproError
from ..paths import MANIFEST_NAME, SDF_NAME

__all__ = [
    "CorruptDatasetError",
    "SPLITS",
    "UNHASHED",
    "DatasetError",
    "DatasetMissingError",
    "canonical_hash",
    "content_hash",
    "spot_check_rows",
    "rows_sha256",
    "load_manifest",
    "manifest_problem",
    "load_split",
    "load_rows",
    "verify_array",
    "verify_rows",
]

SPLITS = ("train", "val", "test")

#: Manifest keys outside ``manifest_hash``: they describe how and where the data was made, or
#: how to check the file, not what the data is.
UNHASHED = ("manifest_hash", "provenance", "identity", "integrity")

#: Rows hashed for the cheap check on every load (evenly spaced, first and last included).
SPOT_CHECK_ROWS = 16


class DatasetError(ReproError, ValueError):
    """A dataset is missing, was built for other parameters, or does not match its record."""


class DatasetMissingError(DatasetError, FileNotFoundError):
    """The dataset (a class's manifest or array) has not been built."""


class CorruptDatasetError(DatasetError, BadDataError):
    """A built dataset's files do not match their record: a manifest that is not valid JSON or
    not its hash, an array of the wrong shape or size, a row that differs (exit status 1)."""


def canonical_hash(obj: Any) -> str:
    """SHA-256 of ``obj`` as canonical JSON (sorted keys, no white space)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def content_hash(manifest: dict) -> str:
    """The ``manifest_hash`` a manifest should carry: :func:`canonical_hash` of its content."""
    return canonical_hash({k: v for k, v in manifest.items() if k not in UNHASHED})


def spot_check_rows(n: int) -> list[int]:
    """The rows of an ``n``-row array that the cheap check hashes (sorted, unique; the manifest
    keeps them under ``integrity["sample_rows"]``)."""
    if n <= 0:
        return []
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, min(n, SPOT_CHECK_ROWS))})


def rows_sha256(array: np.ndarray, rows: list[int]) -> str:
    """SHA-256 of the bytes of ``array[rows]`` in order."""
    h = hashlib.sha256()
    for row in rows:
        h.update(np.ascontiguousarray(array[row]).tobytes())
    return h.hexdigest()


def load_manifest(dataset_dir: str | Path, category: str) -> dict:
    """The manifest of one built class, its ``manifest_hash`` checked.

    Raises
    ------
    DatasetError
        the class has not been merged yet, or the manifest is not valid JSON, or it does not
        match its hash (edited or corrupted).
    """
    path = Path(dataset_dir) / category / MANIFEST_NAME
    if not path.is_file():
        raise DatasetMissingError(f"no built dataset for class {category!r}: {path} is missing "
                           "(run `paper-repro data` or ensure_dataset)")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:  # UnicodeDecodeError included
        raise CorruptDatasetError(f"{path}: not valid JSON ({str(exc)[:120]})") from None
    if not isinstance(manifest, dict):
        raise CorruptDatasetError(f"{path}: a manifest is a JSON object, this one is a {type(manifest).__name__} "
                           "(edited or corrupted); rebuild with `paper-repro data`")
    if content_hash(manifest) != manifest.get("manifest_hash"):
        raise CorruptDatasetError(f"{path}: content does not match manifest_hash (edited or corrupted)")
    problem = manifest_problem(manifest)
    if problem:
        raise CorruptDatasetError(f"{path}: {problem} (edited or corrupted); rebuild with `paper-repro data`")
    return manifest


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def manifest_problem(manifest: Any) -> str | None:
    """What is wrong with the structure of a manifest (the keys and types that loading and a
    resumed build read), or None. The integrity record is outside ``manifest_hash``, so its
    types are checked here, not by the hash."""
    if not isinstance(manifest, dict):
        return f"a manifest is a JSON object, not a {type(manifest).__name__}"
    build, array, splits = manifest.get("build"), manifest.get("array"), manifest.get("splits")
    if not isinstance(build, dict) or not _is_int(build.get("resolution")):
        return "'build' must be an object with an integer 'resolution'"
    if not (isinstance(array, dict) and isinstance(array.get("file"), str) and isinstance(array.get("sha256"), str)
            and isinstance(array.get("shape"), list)):
        return "'array' must be an object with 'file', 'shape' and 'sha256'"
    if not _is_int(manifest.get("n_ok")) or manifest["n_ok"] < 0:
        return "'n_ok' must be a whole number"
    if not (isinstance(splits, dict) and all(isinstance(splits.get(k), list) and len(splits[k]) == 2
                                             and all(_is_int(v) for v in splits[k]) for k in SPLITS)):
        return f"'splits' must map {', '.join(SPLITS)} to [start, stop] row ranges"
    if not all(0 <= splits[k][0] <= splits[k][1] <= manifest["n_ok"] for k in SPLITS):
        return f"'splits' ranges must lie within the {manifest['n_ok']} rows"
    shapes = manifest.get("shapes")
    if not isinstance(shapes, list) or not all(isinstance(e, dict) and _is_int(e.get("index")) for e in shapes):
        return "'shapes' must be a list of shape records"
    integrity = manifest.get("integrity")
    if integrity is not None:
        if not isinstance(integrity, dict):
            return f"'integrity' must be an object, not a {type(integrity).__name__}"
        rows = integrity.get("sample_rows")
        if not (_is_int(integrity.get("file_size")) and isinstance(integrity.get("sample_sha256"), str)
                and isinstance(rows, list) and all(_is_int(r) and 0 <= r < max(manifest["n_ok"], 1) for r in rows)):
            return "'integrity' must hold 'file_size', 'sample_rows' (row numbers) and 'sample_sha256'"
    return None


def verify_array(path: Path, manifest: dict, array: np.ndarray, full: bool = False) -> None:
    """Check ``array`` (the memory-mapped :data:`~paper_repro.paths.SDF_NAME`) against
    ``manifest``: shape, file size, the sampled rows' hash, and with ``full`` every value.

    Raises
    ------
    DatasetError
        naming ``path`` and what differs.
    """
    expected = manifest["array"]["shape"]
    if list(array.shape) != expected:
        raise CorruptDatasetError(f"{path}: array of shape {list(array.shape)}, the manifest says {expected}")
    integrity = manifest.get("integrity") or {}
    size = integrity.get("file_size")
    if size is not None and path.stat().st_size != size:
        raise CorruptDatasetError(f"{path}: {path.stat().st_size} bytes, the manifest says {size} (truncated or replaced)")
    rows = integrity.get("sample_rows")
    if rows is not None and rows_sha256(array, rows) != integrity.get("sample_sha256"):
        raise CorruptDatasetError(f"{path}: sampled rows do not match the recorded hash (corrupted or replaced); "
                           "rebuild with `paper-repro data`")
    if full:
        h = hashlib.sha256()
        for row in range(len(array)):
            h.update(np.ascontiguousarray(array[row]).tobytes())
        if h.hexdigest() != manifest["array"]["sha256"]:
            raise CorruptDatasetError(f"{path}: values do not match the recorded sha256 (corrupted); rebuild with `paper-repro data`")


def verify_rows(path: Path, manifest: dict, array: np.ndarray, rows: Iterable[int]) -> None:
    """Check ``rows`` (row numbers) of ``array`` against their shapes' ``sdf_sha256``, one by one.

    Raises
    ------
    DatasetError
        naming the first row (and its shape) whose bytes differ from its record.
    """
    by_row = {e["row"]: e for e in manifest["shapes"] if isinstance(e.get("row"), int)}
    for row in rows:
        entry = by_row.get(row)
        if entry is None:
            raise CorruptDatasetError(f"{path}: row {row} belongs to no shape of the manifest (edited or corrupted)")
        if hashlib.sha256(np.ascontiguousarray(array[row]).tobytes()).hexdigest() != entry.get("sdf_sha256"):
            raise CorruptDatasetError(f"{path}: row {row} (shape {entry.get('id')!s:.80}) does not match its recorded "
                               "sha256 (edited or corrupted); rebuild with `paper-repro data`")


def _check_verify(verify: str) -> None:
    if verify not in ("rows", "sample", "full"):
        raise ValueError(f"verify must be 'rows', 'sample' or 'full', got {verify!r}")


def _check_resolution(dataset_dir: str | Path, category: str, manifest: dict, resolution: int | None) -> int:
    """The manifest's resolution, or a :class:`DatasetError` naming both when it is not ``resolution``."""
    r = int(manifest["build"]["resolution"])
    if resolution is not None and int(resolution) != r:
        raise DatasetError(f"{Path(dataset_dir) / category}: dataset built at {r}^3, but the profile needs "
                           f"{int(resolution)}^3 (build one with `paper-repro data --resolution {int(resolution)}`)")
    return r


def _open_array(dataset_dir: str | Path, category: str, manifest: dict, verify: str) -> tuple[Path, np.ndarray]:
    """The class's array, memory-mapped read-only, checked against ``manifest``
    (:func:`verify_array`; every value with ``verify="full"``), and its path."""
    path = Path(dataset_dir) / category / manifest["array"]["file"]
    if path.name != SDF_NAME:
        raise DatasetError(f"{path}: unexpected array file name (expected {SDF_NAME})")
    try:
        array = np.load(path, mmap_mode="r")
    except (ValueError, OSError) as exc:
        if not path.is_file():
            raise DatasetMissingError(f"{path}: missing; rebuild with `paper-repro data`") from None
        raise CorruptDatasetError(f"{path}: not a readable .npy array ({exc}); rebuild with `paper-repro data`") from None
    verify_array(path, manifest, array, full=verify == "full")
    return path, array


def load_split(dataset_dir: str | Path, category: str, split: str = "train", *, resolution: int | None = None,
               truncation: float | None = None, verify: str = "rows") -> np.ndarray:
    """The fields of one split (or ``"all"``) of one class.

    Parameters
    ----------
    dataset_dir : folder holding one sub-folder per class (e.g. ``data/procedural/r32``).
    category : class name.
    split : ``"train"``, ``"val"``, ``"test"`` or ``"all"``.
    resolution : when given, the resolution the caller's profile needs; a dataset built for
        another one is a :class:`DatasetError` naming both.
    truncation : when given, the scaling the caller trains with; a dataset stored exact only
        within a smaller band (``build.sdf_band``) is a :class:`DatasetError`.
    verify : ``"rows"`` (default: file size, the sampled rows' hash, and every returned row
        against its shape's hash), ``"sample"`` (the first two only) or ``"full"`` (``"rows"``
        and the whole array against ``array.sha256``; reads the whole file).

    Returns
    -------
    (N, R, R, R) float32, a read-only memory map into the class's array (rows of a split are
    contiguous), raw signed distances, positive inside, grid of :mod:`paper_repro.grid`.
    """
    _check_verify(verify)
    manifest = load_manifest(dataset_dir, category)
    r = _check_resolution(dataset_dir, category, manifest, resolution)
    band = manifest["build"].get("sdf_band")
    if truncation is not None and band is not None and float(truncation) > float(band):
        raise DatasetError(f"{Path(dataset_dir) / category}: dataset stored exact only within {band} of the surface, "
                           f"but the profile scales by truncation {truncation}: its fields would be clamped "
                           f"(build one with `paper-repro data --band B` for some B >= {truncation}, or without --band)")
    if split == "all":
        lo, hi = 0, manifest["n_ok"]
    elif split in SPLITS:
        lo, hi = manifest["splits"][split]
    else:
        raise ValueError(f"unknown split {split!r} (known: {', '.join(SPLITS)}, all)")
    if manifest["n_ok"] == 0:
        return np.zeros((0, r, r, r), np.float32)
    path, array = _open_array(dataset_dir, category, manifest, verify)
    if verify != "sample":
        verify_rows(path, manifest, array, range(lo, hi))
    return array[lo:hi]


def load_rows(dataset_dir: str | Path, category: str, rows: Iterable[int], *, manifest: dict | None = None,
              resolution: int | None = None, verify: str = "rows") -> np.ndarray:
    """Chosen rows of one built class's array, checked like :func:`load_split`'s.

    Parameters
    ----------
    dataset_dir, category, resolution, verify : as :func:`load_split` (``"rows"`` checks only
        the rows returned, so a few rows of a large class cost a few rows).
    rows : row numbers of the class's array (``manifest["splits"]`` gives each split's range;
        each shape record's ``row``), any order, repeats allowed.
    manifest : the class's manifest when the caller has just loaded it with
        :func:`load_manifest` (else it is loaded).

    Returns
    -------
    (K, R, R, R) float32 in the order of ``rows`` (a copy, not a memory map): raw signed
    distances, positive inside, grid of :mod:`paper_repro.grid`.

    Raises
    ------
    IndexError
        a row outside ``0 .. n_ok - 1``.
    """
    _check_verify(verify)
    manifest = load_manifest(dataset_dir, category) if manifest is None else manifest
    r = _check_resolution(dataset_dir, category, manifest, resolution)
    rows = [int(row) for row in rows]
    outside = [row for row in rows if not 0 <= row < manifest["n_ok"]]
    if outside:
        raise IndexError(f"{Path(dataset_dir) / category}: row {outside[0]} is outside the "
                         f"{manifest['n_ok']} rows of the dataset")
    if not rows:
        return np.zeros((0, r, r, r), np.float32)
    path, array = _open_array(dataset_dir, category, manifest, verify)
    if verify != "sample":
        verify_rows(path, manifest, array, sorted(set(rows)))
    return np.stack([np.asarray(array[row]) for row in rows])
