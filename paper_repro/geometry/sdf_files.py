"""Signed distance grids of mesh files, one ``.npy`` and one ``.json`` per mesh: what
``paper-repro sdf`` writes (:mod:`paper_repro.cli.sdf` only parses its arguments).

:func:`sdf_file` loads a mesh (:func:`~paper_repro.geometry.load_mesh`), normalizes it into
the unit cube (:func:`~paper_repro.geometry.normalize_mesh`) and samples
:func:`~paper_repro.geometry.mesh_to_sdf` on the grid of :mod:`paper_repro.grid`.
Without normalization the values are in the mesh's own units, on the same cells mapped back
into its frame: a cube of side ``longest side / (1 - 2 * padding)`` centred at its
bounding-box centre (the ``extent`` of the record). :func:`write_sdf_files` does many meshes,
in parallel, reporting a broken mesh by name and going on with the others.
"""

from __future__ import annotations

import os
import sys
import time
from glob import escape as glob_escape
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import printable
from ..grid import EXTENT
from ..io import atomic_save_npy, atomic_write_json
from ..parallel import run_jobs
from .mesh_io import MeshError, Normalization, load_mesh, normalize_mesh
from .budget import Budget, SdfTooSlow
from .sdf import SDF_ALGORITHM_VERSION, SDF_MODES, mesh_to_sdf

__all__ = ["SdfFileInfo", "SdfTooSlowRecord", "sdf_file", "write_sdf_file", "write_sdf_files"]

#: A single mesh's SDF run prints its stages once it has taken this long.
_STAGE_LINES_AFTER = 3.0


@dataclass(frozen=True)
class SdfTooSlowRecord:
    """A mesh stopped past its time budget (not bad input: rebuild it with a larger budget or
    ``mode="faces"``): the file, the stage that was running, seconds and the budget."""

    source: str
    stage: str
    seconds: float
    max_seconds: float

    def __str__(self) -> str:
        return (f"{self.source}: too slow: past {self.max_seconds:g} s (stopped after {self.seconds:.1f} s in stage "
                f"'{self.stage}'); rebuild with a larger --max-seconds or --sdf-mode faces (paper-repro sdf and "
                "paper-repro data)")


@dataclass(frozen=True)
class SdfFileInfo:
    """What :func:`sdf_file` computed, as recorded in ``<stem>.json``.

    Attributes
    ----------
    source : str, the mesh file.
    resolution : int, ``R``: the field is ``(R, R, R)`` float32 indexed ``[x, y, z]`` at cell
        centres, positive inside (:mod:`paper_repro.grid`).
    normalized : bool, values in unit-cube units (True) or in the mesh's units (False).
    extent : ((3,), (3,)) tuples of float, the low and high corner of the sampled cube, in
        the frame of the values (``[-0.5, 0.5]^3`` when normalized, else the mesh's frame).
    normalization : the map from the mesh's frame to the unit cube (applied or not).
    padding : float, margin of :func:`normalize_mesh`.
    band : float or None, unit-cube units (see :func:`mesh_to_sdf`), None: exact everywhere.
    sign : str, the ``sign`` mode of :func:`mesh_to_sdf`.
    mode : str, ``"boundary"`` (Eq. 1) or ``"faces"`` (distance to every face), see :data:`SDF_MODES`.
    vertices, faces : int, of the mesh as loaded (zero-area faces dropped).
    seconds : float, wall time of load + normalize + SDF.
    """

    source: str
    resolution: int
    normalized: bool
    extent: tuple[tuple[float, float, float], tuple[float, float, float]]
    normalization: Normalization
    padding: float
    band: float | None
    sign: str
    vertices: int
    faces: int
    seconds: float
    mode: str = "boundary"

    def to_dict(self) -> dict[str, Any]:
        """The JSON record, with the transform spelled out as ``x_unit = scale * x + translation``."""
        norm = self.normalization
        return {
            "source": printable(self.source),
            "resolution": self.resolution,
            "shape": [self.resolution] * 3,
            "dtype": "float32",
            "grid": "cell centres, array axes [x, y, z], positive inside (paper_repro.grid)",
            "normalized": self.normalized,
            "units": "unit cube" if self.normalized else "mesh",
            "extent": {"lo": list(self.extent[0]), "hi": list(self.extent[1])},
            "voxel_size": (self.extent[1][0] - self.extent[0][0]) / self.resolution,
            "normalization": {**norm.to_dict(), "translation": [-c * norm.scale for c in norm.centre],
                              "applied": self.normalized, "padding": self.padding},
            "band": self.band,
            "sign": self.sign,
            "sdf_mode": self.mode,
            "vertices": self.vertices,
            "faces": self.faces,
            "seconds": round(self.seconds, 4),
            "sdf_algorithm_version": SDF_ALGORITHM_VERSION,
        }


def sdf_file(path: str | os.PathLike, resolution: int, *, normalize: bool = True, padding: float = 0.05,
             band: float | None = None, sign: str = "auto", mode: str = "boundary",
             max_seconds: float | None = None, stage_lines: bool = False) -> tuple[np.ndarray, SdfFileInfo]:
    """The signed distance grid of one mesh file.

    Parameters
    ----------
    path : a mesh file trimesh reads (OBJ, PLY, STL, OFF, GLB...; see :func:`load_mesh`).
    resolution : int, ``R``.
    normalize : bool
        True: the mesh is normalized into the unit cube, values in unit-cube units. False:
        values in the mesh's units on the same cells mapped back into its frame (the
        normalized field divided by the scale: distances are invariant under the move).
    padding : float, see :func:`normalize_mesh`.
    band : float, optional, in unit-cube units: exact within, clamped beyond (see
        :func:`mesh_to_sdf`); without normalization the clamp is at ``band / scale``.
    sign : see :func:`mesh_to_sdf`.
    mode : ``"boundary"`` (Eq. 1, default) or ``"faces"``: see :data:`SDF_MODES`.
    max_seconds : float, optional: stop with :class:`SdfTooSlow` past this many seconds of SDF.
    stage_lines : bool: print each stage to stderr once the SDF has taken a few seconds.

    Returns
    -------
    sdf : (R, R, R) float32 indexed ``[x, y, z]``, positive inside.
    info : :class:`SdfFileInfo`.

    Raises
    ------
    MeshError
        the file cannot be read or holds no valid mesh (the message starts with the path).
    SdfTooSlow
        past ``max_seconds`` (its ``stage`` names the step that was running).
    """
    start = time.perf_counter()
    vertices, faces = load_mesh(path)
    unit, norm = normalize_mesh(vertices, padding)

    def line(stage: str, seconds: float) -> None:
        if seconds >= _STAGE_LINES_AFTER and stage != "done":
            print(f"{path}: {stage} ({seconds:.0f} s)", file=sys.stderr, flush=True)

    budget = Budget(max_seconds, line if stage_lines else None)
    try:
        sdf = mesh_to_sdf(unit, faces, resolution, band=band, sign=sign, clip_hidden=SDF_MODES[mode], budget=budget)
    except MeshError as exc:
        raise MeshError(f"{printable(path)}: {exc}") from exc
    lo, hi = np.full(3, EXTENT[0]), np.full(3, EXTENT[1])
    if not normalize:
        if not 1e-30 < 1.0 / norm.scale < 1e30:  # float32 distances would underflow or overflow
            raise MeshError(f"{printable(path)}: the mesh is {1.0 / norm.scale:.3g} units across, outside what "
                            "float32 distances in its own units hold (1e-30 .. 1e30): drop --no-normalize")
        sdf = (sdf / np.float32(norm.scale)).astype(np.float32)
        lo, hi = norm.invert(lo), norm.invert(hi)
    info = SdfFileInfo(
        source=str(path), resolution=int(resolution), normalized=bool(normalize),
        extent=(tuple(float(x) for x in lo), tuple(float(x) for x in hi)),  # type: ignore[arg-type]
        normalization=norm, padding=float(padding), band=None if band is None else float(band), sign=sign,
        vertices=len(vertices), faces=len(faces), seconds=time.perf_counter() - start, mode=mode)
    return sdf, info


def write_sdf_file(path: str | os.PathLike, out_dir: str | os.PathLike, resolution: int,
                   **options: Any) -> SdfFileInfo:
    """:func:`sdf_file`, written atomically as ``<out_dir>/<stem>.npy`` and ``<stem>.json``.

    ``options`` are those of :func:`sdf_file`. The ``.npy`` is written first, so a ``.json``
    always describes a complete field. Returns the info.
    """
    sdf, info = sdf_file(path, resolution, **options)
    out = Path(out_dir)
    stem = Path(path).stem
    atomic_save_npy(out / f"{stem}.npy", np.ascontiguousarray(sdf, dtype=np.float32))
    atomic_write_json(out / f"{stem}.json", info.to_dict())
    return info


def _write_one(path: str, out_dir: str, resolution: int, options: dict):
    """(path, info or None, error message or :class:`SdfTooSlowRecord`): one job of
    :func:`write_sdf_files`. A broken mesh (or a fault of the SDF code on it) is reported, not
    raised, so the other meshes go on; a fault of the environment (``OSError``: disk full) is
    raised."""
    try:
        return path, write_sdf_file(path, out_dir, resolution, **options), ""
    except SdfTooSlow as exc:
        return path, None, SdfTooSlowRecord(path, exc.stage, exc.seconds, exc.max_seconds)
    except MeshError as exc:
        return path, None, str(exc)
    except OSError:
        raise
    except Exception as exc:  # noqa: BLE001 - reported with the mesh's name, the run goes on
        return path, None, f"{printable(path)}: {type(exc).__name__}: {exc}"


def _remove_debris(out_dir: str | os.PathLike, paths: Sequence[str]) -> None:
    """Delete the temporary files of ``paths``' outputs that ended workers left in ``out_dir``."""
    for p in paths:
        for tmp in Path(out_dir).glob(f".{glob_escape(Path(p).stem)}.*.tmp"):
            tmp.unlink(missing_ok=True)


def write_sdf_files(paths: Sequence[str | os.PathLike], out_dir: str | os.PathLike, resolution: int, *,
                    workers: int = 1, progress: bool = True, isolate: bool = False,
                    **options: Any) -> dict[str, SdfFileInfo | SdfTooSlowRecord | str]:
    """:func:`write_sdf_file` of many meshes, ``workers`` processes at a time.

    A mesh that fails (:class:`MeshError`: unreadable, not a triangle mesh, invalid) is
    reported on stderr by name and skipped; the others are still written. A mesh past
    ``max_seconds`` is reported as too slow (:class:`SdfTooSlowRecord`), not as failed. One
    mesh with ``progress`` prints its stages once it takes more than a few seconds (instead of a
    bar), several meshes a bar of meshes. Workers are killed
    with the parent (no orphans) and run one thread each. Two meshes of the same stem would
    overwrite each other's files: that is an error before anything is computed.

    With ``workers=1`` (or one mesh) the meshes are computed in this process, unless
    ``isolate``: then in one worker process, so that Ctrl-C stops within a second even inside
    one long mesh (what ``paper-repro sdf`` does; see :func:`paper_repro.parallel.run_jobs`).
    The fields are the same bytes either way.

    Returns
    -------
    dict: path (str, as given) -> its :class:`SdfFileInfo`, a :class:`SdfTooSlowRecord`, or the
    error message (str).
    """
    from tqdm.auto import tqdm

    paths = [str(p) for p in paths]
    stems: dict[str, str] = {}
    for p in paths:
        other = stems.setdefault(Path(p).stem, p)
        if other != p:
            raise MeshError(f"{p}: same name as {other}: both would be written as {Path(p).stem}.npy")
    results: dict[str, SdfFileInfo | str] = {}
    # One mesh: its stage lines are the progress (a bar beside them, which the worker's lines
    # cannot move, would be drawn twice).
    single = progress and len(paths) == 1
    bar = tqdm(total=len(paths), desc=f"sdf {resolution}^3", unit="mesh", disable=not progress or single,
               file=sys.stderr)

    def note(path: str, info: SdfFileInfo | None, error) -> None:
        results[path] = info if info is not None else error
        if info is None:
            tqdm.write(str(error) if isinstance(error, SdfTooSlowRecord) else f"failed: {error}", file=sys.stderr)
        bar.update(1)

    if single:
        options = {**options, "stage_lines": True}

    try:
        run_jobs(_write_one, [(p, str(out_dir), resolution, options) for p in paths], workers,
                 lambda result: note(*result), isolate=isolate)
    except BaseException:
        _remove_debris(out_dir, paths)  # what ended workers were writing
        raise
    finally:
        bar.close()
    return {p: results[p] for p in paths if p in results}
