"""Step 1 of the geometry pipeline: a triangle mesh from a file or arrays, checked, then
normalized into the unit cube.

:func:`load_mesh` reads anything trimesh reads; :func:`validate_mesh` turns arrays into
``(V, 3) float64`` vertices and ``(F, 3) int64`` faces or raises a :class:`MeshError` naming the
file and the problem; :func:`normalize_mesh` centres the bounding box at the origin and scales
its longest side to ``1 - 2 * padding`` of the unit cube ``[-0.5, 0.5]^3`` of
:mod:`paper_repro.grid`, recording the :class:`Normalization` it applied.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import BadDataError, printable
from .triangles import _face_cross

__all__ = ["MeshError", "MeshNotFoundError", "MESH_SUFFIXES", "mesh_format", "validate_mesh", "load_mesh", "Normalization", "normalize_mesh"]


class MeshError(BadDataError, ValueError):
    """A mesh that cannot become a signed distance field; the message names file and reason
    (exit status 1, bad data)."""


class MeshNotFoundError(MeshError, FileNotFoundError):
    """The mesh file named does not exist (exit status 2, a bad argument)."""

    exit_status = 2


#: Largest vertex coordinate accepted: squared distances and doubled areas must stay finite.
_MAX_COORDINATE = 1e100


def validate_mesh(vertices: Any, faces: Any, name: str = "<array>") -> tuple[np.ndarray, np.ndarray]:
    """Check a triangle mesh given as arrays and drop its zero-area faces.

    Parameters
    ----------
    vertices : (V, 3) array_like of float
    faces : (F, 3) array_like of int, indices into ``vertices``
    name : str
        Named in error messages (the file a mesh came from).

    Returns
    -------
    vertices : (V, 3) float64, C-contiguous
    faces : (F', 3) int64, the faces of non-zero area (``F' <= F``)

    Raises
    ------
    MeshError
        no faces; faces that are not triangles; vertices that are NaN or infinite; face indices
        out of range; only degenerate (zero-area) faces.
    """
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"{name}: vertices must be a (V, 3) array, got shape {v.shape}")
    if f.size == 0:
        raise MeshError(f"{name}: the mesh has no faces")
    if f.ndim != 2 or f.shape[1] != 3:
        raise MeshError(f"{name}: not a triangle mesh: faces have shape {f.shape}, expected (F, 3)")
    if not np.issubdtype(f.dtype, np.integer):
        raise MeshError(f"{name}: face indices must be integers, got dtype {f.dtype}")
    if not np.issubdtype(v.dtype, np.number):
        raise MeshError(f"{name}: vertices must be numbers, got dtype {v.dtype}")
    v = np.ascontiguousarray(v, dtype=np.float64)
    f = np.ascontiguousarray(f, dtype=np.int64)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        raise MeshError(f"{name}: {int(bad.sum())} vertices are NaN or infinite (first: vertex {int(np.argmax(bad))})")
    big = float(np.abs(v).max()) if len(v) else 0.0
    if big > _MAX_COORDINATE:  # areas would overflow to inf and every face look degenerate
        raise MeshError(f"{name}: coordinates up to {big:.3g} in magnitude; rescale the mesh (at most "
                        f"{_MAX_COORDINATE:.0e} is supported)")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(
            f"{name}: face indices out of range [0, {len(v)}): min {int(f.min())}, max {int(f.max())}"
        )
    # Judged on the mesh scaled to unit size: at 1e-170 the areas would underflow to zero.
    unit = v / big if big > 0 else v
    area2 = np.linalg.norm(_face_cross(unit, f), axis=1)
    diag = float(np.linalg.norm(np.ptp(unit[f.ravel()], axis=0)))
    keep = area2 > (1e-12 * diag) ** 2
    if not keep.any():
        raise MeshError(f"{name}: all {len(f)} faces are degenerate (zero area)")
    return v, f[keep] if not keep.all() else f


def load_mesh(path: str | os.PathLike, file_type: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh file (anything trimesh reads: OBJ, STL, PLY, OFF, GLB...).

    The format is ``file_type`` (a trimesh file type: ``"obj"``, ``"stl"``...) if given, else
    what the content is (:func:`mesh_format`: an STL named ``model.obj`` is read as STL),
    else what the extension says (trimesh's other formats).

    Scenes are flattened into one mesh (node transforms applied); vertices are not merged and
    faces are not reordered, but zero-area faces are dropped (:func:`validate_mesh`).

    Returns
    -------
    vertices : (V, 3) float64, in the file's own frame and units
    faces : (F, 3) int64

    Raises
    ------
    MeshError
        the file is missing or unreadable, holds no triangle mesh (points, lines), or fails
        :func:`validate_mesh`; the message starts with the path.
    """
    import trimesh

    path = Path(path)
    name = printable(path)  # a name that is not UTF-8 is shown escaped
    if not path.is_file():
        raise MeshNotFoundError(f"{name}: no such file")
    if file_type is None:
        file_type = mesh_format(path)
    if file_type is None:
        if path.suffix.lower().lstrip(".") not in trimesh.available_formats():
            raise MeshError(f"{name}: unknown mesh format: the content is none of OBJ, PLY, STL, OFF, GLB and the "
                            f"extension {path.suffix or '(none)'!r} is not one trimesh reads")
    try:
        mesh = _trimesh_load(path, name, file_type, force="mesh")
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshError(f"{name}: cannot read mesh: {type(exc).__name__}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshError(f"{name}: not a triangle mesh (read as {type(mesh).__name__})")
    if len(mesh.faces) == 0:  # say why: a file of lines or points is not an empty mesh
        try:
            raw = _trimesh_load(path, name, file_type)
        except Exception:  # noqa: BLE001 - the first load succeeded; keep its diagnosis
            raw = None
        if raw is not None and not isinstance(raw, (trimesh.Trimesh, trimesh.Scene)):
            raise MeshError(f"{name}: not a triangle mesh: it holds a {type(raw).__name__}, no faces")
    return validate_mesh(mesh.vertices, mesh.faces, name=name)


#: Extensions that name a mesh format (lower case, with the dot) -> trimesh ``file_type``.
MESH_SUFFIXES = {".obj": "obj", ".ply": "ply", ".stl": "stl", ".off": "off", ".glb": "glb"}

_HEAD = 4096  # bytes read to tell a format


def _trimesh_load(path: Path, name: str, file_type: str | None, **kwargs: Any):
    """``trimesh.load`` of ``path``; a name that is not UTF-8 (which trimesh cannot open by
    name) is read through an open file instead."""
    import trimesh

    if name == str(path):
        return trimesh.load(path, file_type=file_type, process=False, **kwargs)
    with open(path, "rb") as fh:
        return trimesh.load(fh, file_type=file_type or path.suffix.lower().lstrip("."), process=False, **kwargs)


def mesh_format(path: str | os.PathLike) -> str | None:
    """The triangle-mesh format of ``path`` told from its bytes, or None.

    Returns one of trimesh's ``file_type`` names (``"obj"``, ``"ply"``, ``"stl"``, ``"off"``,
    ``"glb"``), or None when the content is none of them or the file cannot be read.
    Binary STL is recognised by its size (``84 + 50 * n_triangles`` bytes).
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(_HEAD)
        size = path.stat().st_size
    except OSError:
        return None
    if head.startswith(b"glTF"):
        return "glb"
    if head.startswith(b"ply"):
        return "ply"
    if len(head) >= 84 and size == 84 + 50 * struct.unpack("<I", head[80:84])[0]:
        return "stl"  # binary STL: its header may start with anything, even "solid"
    try:
        text = head.decode("utf-8", errors="strict" if b"\x00" not in head else "ignore")
    except UnicodeDecodeError:
        return None
    if b"\x00" in head:
        return None
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        return None
    first = lines[0].split()[0]
    if first.isalnum() and first.endswith("OFF"):  # OFF, COFF, NOFF, STOFF, 4OFF, ...
        return "off"
    if first == "solid" and "facet" in text:
        return "stl"
    keys = {ln.split()[0] for ln in lines}
    if "v" in keys and ("f" in keys or len(head) == _HEAD):
        return "obj"
    return None


@dataclass(frozen=True)
class Normalization:
    """The similarity ``x -> (x - centre) * scale`` that :func:`normalize_mesh` applied.

    Attributes
    ----------
    centre : (3,) tuple of float, bounding-box centre in the mesh's own frame
    scale : float, the uniform scale factor
    """

    centre: tuple[float, float, float]
    scale: float

    def apply(self, points: Any) -> np.ndarray:
        """Mesh frame ``(..., 3)`` -> normalized (unit cube) frame ``(..., 3)`` float64."""
        return (np.asarray(points, dtype=np.float64) - np.asarray(self.centre)) * self.scale

    def invert(self, points: Any) -> np.ndarray:
        """Normalized frame ``(..., 3)`` -> mesh frame ``(..., 3)`` float64."""
        return np.asarray(points, dtype=np.float64) / self.scale + np.asarray(self.centre)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-friendly form, as recorded in dataset manifests."""
        return {"centre": [float(c) for c in self.centre], "scale": float(self.scale)}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "Normalization":
        """Inverse of :meth:`to_dict`."""
        centre = tuple(float(c) for c in values["centre"])
        if len(centre) != 3:
            raise ValueError(f"Normalization centre must have 3 values, got {values['centre']!r}")
        return cls(centre=centre, scale=float(values["scale"]))  # type: ignore[arg-type]


def normalize_mesh(vertices: Any, padding: float = 0.05) -> tuple[np.ndarray, Normalization]:
    """Centre the bounding box at the origin and scale its longest side to ``1 - 2 * padding``.

    With the default ``padding = 0.05`` the shape fills 0.9 of the unit cube ``[-0.5, 0.5]^3``,
    leaving half a voxel more than two voxels of empty margin at 64^3 on its longest axis, so
    the zero level set never touches the grid's border.

    Parameters
    ----------
    vertices : (V, 3) array_like, any frame
    padding : float in [0, 0.5), margin on each side as a fraction of the cube

    Returns
    -------
    vertices : (V, 3) float64 in the unit-cube frame
    normalization : :class:`Normalization` that maps the input onto the output
    """
    if not 0.0 <= padding < 0.5:
        raise ValueError(f"padding must be in [0, 0.5), got {padding}")
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    extent = float((hi - lo).max())
    if not extent > 0:
        raise MeshError("cannot normalize a mesh whose vertices all coincide")
    norm = Normalization(centre=tuple(float(c) for c in (lo + hi) / 2), scale=(1.0 - 2.0 * padding) / extent)
    return norm.apply(v), norm
