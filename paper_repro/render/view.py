"""Interactive 3D views of meshes and fields, for notebooks and their static HTML export.

:func:`show` turns a mesh, a field's zero level set or a list of them into a
:class:`MeshView`, which Jupyter displays as a WebGL view you can rotate (drag), pan
(shift- or right-drag), zoom (wheel, pinch) and reset (double click). The HTML is
self-contained: the geometry and the viewer, ``viewer.js`` beside this module (plain WebGL,
under 300 lines, no library), are inlined in one ``<script>``. Nothing is fetched, there is no
widget and no kernel connection, so the view works offline, in JupyterLab and VS Code, and in
the HTML that ``jupyter nbconvert --to html`` writes (``python -m paper_repro.notebooks
--html``). In a headless run (papermill, CI) the view costs what building its HTML costs:
milliseconds, never a GL context.

Why not a library viewer: trimesh's ``scene_to_html`` is offline too, but inlines all of
three.js (0.7 MB) in every view; k3d and pythreejs are ipywidgets, whose nbconvert HTML
needs the widget state saved in the notebook (papermill does not) and loads the widget
manager, and k3d's bundle, from unpkg or cdnjs.

Size: vertices are quantized to uint16 over the scene's box (a step of 1.5e-5 of its side),
faces are uint16 indices (uint32 past 65 535 vertices), both base64: about 12 bytes per face,
plus 10 KB of viewer. Above ``max_faces`` (default :data:`MAX_FACES`, about 0.5 MB) the
meshes are simplified by vertex clustering first.

Example
-------
>>> import trimesh
>>> from paper_repro.render import show
>>> view = show(trimesh.creation.icosphere(radius=0.4))
>>> view.n_meshes, view.n_faces, view.nbytes < 60_000
(1, 1280, True)
"""

from __future__ import annotations

import base64
import functools
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import trimesh

from ..io import atomic_write_text
from ..mesh import field_to_mesh, voxels_to_mesh
from .gl import NEUTRAL_COLOR, View, as_view

__all__ = ["MAX_FACES", "MeshView", "show"]

#: Faces one view carries before its meshes are simplified (about 0.5 MB of HTML).
MAX_FACES = 40_000

_VIEWER_JS = Path(__file__).with_name("viewer.js")
_GAP = 1.15  # distance between the cells of a list, in units of the largest mesh's side
_QUANT = 65535  # uint16 vertex quantization steps over the scene's side
_CLUSTER_CELLS = (256, 192, 128, 96, 64, 48, 32, 24, 16, 12, 8, 4)  # coarser and coarser
_HINT = "drag: rotate · shift-drag: pan · wheel: zoom · double-click: reset"
_ids = itertools.count()


@dataclass(frozen=True)
class MeshView:
    """A self-contained interactive view; Jupyter displays it through :meth:`_repr_html_`.

    Attributes
    ----------
    html : the ``<div>`` and ``<script>`` of the view (no ``<html>`` page around it).
    n_meshes : meshes in the view (a field without surface counts, as an empty cell).
    n_faces : triangles the view carries.
    n_faces_input : triangles of the meshes given (more than ``n_faces`` when simplified).
    """

    html: str
    n_meshes: int
    n_faces: int
    n_faces_input: int

    @property
    def nbytes(self) -> int:
        """Size of :attr:`html` in bytes (UTF-8)."""
        return len(self.html.encode("utf-8"))

    def _repr_html_(self) -> str:
        return self.html

    def __repr__(self) -> str:
        simplified = f", simplified from {self.n_faces_input}" if self.n_faces < self.n_faces_input else ""
        return f"MeshView({self.n_meshes} mesh(es), {self.n_faces} faces{simplified}, {self.nbytes / 1024:.0f} KB)"

    def save(self, path: str | os.PathLike, title: str = "paper_repro view") -> Path:
        """Write the view as a standalone HTML page (atomically) and return ``path``."""
        page = (f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{_escape(title)}</title></head>\n'
                f"<body>\n{self.html}\n</body></html>\n")
        return atomic_write_text(path, page)


def show(shapes, *, titles: Sequence[str] | None = None, columns: int | None = None, color=None,
         view: str | View = "three_quarter", height: int | None = None, max_faces: int = MAX_FACES,
         **mesh_kwargs) -> MeshView:
    """An interactive view of meshes or of fields' zero level sets, side by side.

    Parameters
    ----------
    shapes : what to show, one of
        - a ``trimesh.Trimesh`` (world frame of :mod:`paper_repro.grid`, or any frame);
        - a field, ``(R, R, R)`` float numpy array or torch tensor, positive inside: its zero
          level set by :func:`~paper_repro.mesh.field_to_mesh` (``mesh_kwargs``: ``level``,
          ``smooth``, ``components``...); a bool grid is drawn as cubes
          (:func:`~paper_repro.mesh.voxels_to_mesh`);
        - a batch of fields ``(N, R, R, R)``, or a list mixing all of these.
        A field without surface, or an empty mesh, leaves its cell empty (never an error).
    titles : one label per mesh, drawn above its cell.
    columns : cells per row (default: one row).
    color : RGB floats in [0, 1], one for all or one per mesh; default
        :data:`~paper_repro.render.NEUTRAL_COLOR`.
    view : the starting camera, a name of :data:`~paper_repro.render.VIEWS` or a
        :class:`~paper_repro.render.View`, as the static renders.
    height : of the view in pixels (the width follows the page); default from the layout.
    max_faces : triangles kept in all; bigger inputs are simplified by vertex clustering.

    Returns
    -------
    MeshView
        Its :attr:`~MeshView.html` holds every vertex, loads nothing from the network, and
        has about 12 bytes per face plus 10 KB.

    Raises
    ------
    TypeError
        for anything but meshes and array fields, or ``mesh_kwargs`` without a field.
    ValueError
        for an empty list, a field that is not ``(R, R, R)`` or ``(N, R, R, R)``, non-finite
        vertices, or ``titles``, ``color``, ``columns``, ``height``, ``max_faces`` that do not fit.
    """
    meshes, fields = _to_meshes(shapes, mesh_kwargs)
    if mesh_kwargs and not fields:
        raise TypeError(f"show(): {', '.join(sorted(mesh_kwargs))} only apply to fields (field_to_mesh), "
                        "and no field was given")
    if not meshes:
        raise ValueError("show(): nothing to show (an empty list)")
    n = len(meshes)
    titles = _titles(titles, n)
    colors = _colors(color, n)
    columns = n if columns is None else int(columns)
    if columns < 1:
        raise ValueError(f"show(): columns must be at least 1, got {columns}")
    rows = math.ceil(n / columns)
    if height is None:
        height = int(np.clip(900 * rows / min(columns, n), 260, 460))
    if height < 50 or max_faces < 4 * n:
        raise ValueError(f"show(): height must be at least 50 px and max_faces at least 4 per mesh, "
                         f"got {height} and {max_faces}")
    camera = as_view(view)

    faces_in = [len(m.faces) for m in meshes]
    total = sum(faces_in)
    budget = [max(4, max_faces * f // total) if total > max_faces else f for f in faces_in]
    parts = [_simplified(m, b) for m, b in zip(meshes, budget)]
    spec = _spec(parts, colors, titles, columns, camera, height)
    n_faces = sum(len(f) for _, f in parts)
    spec["hint"] = f"{_HINT} · {n} mesh{'es' if n > 1 else ''}, {n_faces} faces"
    if n_faces < total:
        spec["hint"] += f" (simplified from {total})"
    return MeshView(_html(spec, n, n_faces), n, n_faces, total)


def _spec(parts, colors, titles, columns: int, camera: View, height: int) -> dict:
    """What the viewer reads: the meshes laid out on a grid of cells, the labels, the camera.

    Every cell has the size of the union box of all meshes (so shapes keep their relative size
    and position), cells are ``_GAP`` times its largest side apart, row 0 on top.
    """
    filled = [v for v, f in parts if len(f)]
    frame_lo = np.min([v.min(axis=0) for v in filled], axis=0) if filled else np.full(3, -0.5)
    frame_hi = np.max([v.max(axis=0) for v in filled], axis=0) if filled else np.full(3, 0.5)
    side = float(np.max(frame_hi - frame_lo)) or 1.0
    offsets = [np.array([(i % columns) * _GAP * side, -(i // columns) * _GAP * side, 0.0]) for i in range(len(parts))]
    box_lo, box_hi = frame_lo + np.min(offsets, axis=0), frame_hi + np.max(offsets, axis=0)
    span = float(np.max(box_hi - box_lo)) or 1.0
    top = np.array([(frame_lo[0] + frame_hi[0]) / 2, frame_hi[1] + 0.04 * side, (frame_lo[2] + frame_hi[2]) / 2])

    meshes, labels, fit = [], [], []
    for (vertices, faces), offset, rgb, title in zip(parts, offsets, colors, titles):
        meshes.append(_encode(vertices + offset, faces, box_lo, span, rgb))
        fit += _extremes(vertices + offset) if len(faces) else []
        text = title if len(faces) else f"{title}\n(no surface)".strip()
        if text:
            labels.append({"text": text, "at": _floats(top + offset)})
    return {
        "meshes": meshes, "labels": labels, "lo": _floats(box_lo), "span": span,
        "fit": fit or _floats(np.concatenate([box_lo, box_hi])), "centre": _floats((box_lo + box_hi) / 2),
        "radius": float(np.linalg.norm(box_hi - box_lo) / 2) or 1.0,
        "azimuth": float(camera.azimuth), "elevation": float(np.clip(camera.elevation, -89.0, 89.0)),
        "height": int(height),
    }


# --------------------------------------------------------------------------- inputs
def _to_meshes(shapes, mesh_kwargs: dict) -> tuple[list[trimesh.Trimesh], bool]:
    """Every input as a mesh, and whether any was a field."""
    if isinstance(shapes, trimesh.Trimesh):
        return [_checked(shapes)], False
    if isinstance(shapes, np.ndarray) or hasattr(shapes, "detach"):
        return [_field_mesh(f, mesh_kwargs) for f in _fields(shapes)], True
    if isinstance(shapes, (list, tuple)):
        meshes, fields = [], False
        for item in shapes:
            got, was_field = _to_meshes(item, mesh_kwargs)
            meshes += got
            fields = fields or was_field
        return meshes, fields
    hint = " (a trimesh.Scene: pass scene.to_geometry())" if isinstance(shapes, trimesh.Scene) else ""
    hint = hint or (" (sample stages: pass paper_repro.render.stage_meshes(stages))" if hasattr(shapes, "mesh") else "")
    raise TypeError("show() takes trimesh.Trimesh meshes or (R, R, R) fields (numpy arrays or torch tensors), "
                    f"or a list of them; got {type(shapes).__name__}{hint}")


def _fields(array) -> list[np.ndarray]:
    """``(R, R, R)`` grids of one field or of a batch (leading size-1 axes dropped)."""
    grid = np.asarray(array.detach().cpu().numpy() if hasattr(array, "detach") else array)
    while grid.ndim > 4 and grid.shape[0] == 1:
        grid = grid[0]
    if grid.ndim == 4 and grid.shape[0] == 1:
        grid = grid[0]
    if grid.ndim not in (3, 4) or len(set(grid.shape[-3:])) != 1:
        raise ValueError(f"show(): a field must be a cubic (R, R, R) grid or a batch (N, R, R, R), "
                         f"got shape {tuple(np.shape(grid))}")
    return [grid] if grid.ndim == 3 else list(grid)


def _field_mesh(grid: np.ndarray, mesh_kwargs: dict) -> trimesh.Trimesh:
    if grid.dtype == bool:
        return voxels_to_mesh(grid, allow_empty=True)
    return field_to_mesh(grid, allow_empty=True, **mesh_kwargs)


def _checked(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    if len(mesh.faces) and not np.isfinite(mesh.vertices).all():
        raise ValueError("show(): the mesh has NaN or infinite vertices")
    return mesh


def _titles(titles, n: int) -> list[str]:
    if titles is None:
        return [""] * n
    if isinstance(titles, str) or len(titles) != n:
        raise ValueError(f"show(): titles must have one entry per mesh ({n}), got {titles!r}")
    return [str(t) for t in titles]


def _colors(color, n: int) -> list[tuple[float, float, float]]:
    if color is None:
        color = NEUTRAL_COLOR
    array = np.asarray(color, dtype=float)
    if array.shape == (3,):
        array = np.tile(array, (n, 1))
    if array.shape != (n, 3) or not ((array >= 0) & (array <= 1)).all():
        raise ValueError(f"show(): color must be RGB floats in [0, 1], one triple or one per mesh ({n}), "
                         f"got {color!r}")
    return [tuple(float(c) for c in rgb) for rgb in array]


# --------------------------------------------------------------------------- geometry
def _simplified(mesh: trimesh.Trimesh, target: int) -> tuple[np.ndarray, np.ndarray]:
    """``(V, 3)`` float64 vertices and ``(F, 3)`` int64 faces with at most about ``target`` faces."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) <= target:
        return vertices, faces
    # Vertex clustering (Rossignac & Borrel 1993): snap vertices to a grid, merge each cell's
    # into their mean, drop the triangles that collapse. Coarse, but fast and dependency-free;
    # a preview need not be a quadric decimation.
    lo, side = vertices.min(axis=0), float(np.ptp(vertices, axis=0).max()) or 1.0
    for cells in _CLUSTER_CELLS:
        key = np.clip(np.floor((vertices - lo) / side * cells), 0, cells).astype(np.int64)
        key = (key[:, 0] * (cells + 1) + key[:, 1]) * (cells + 1) + key[:, 2]
        _, cluster, counts = np.unique(key, return_inverse=True, return_counts=True)
        cluster = cluster.reshape(-1)
        merged = cluster[faces]
        merged = merged[(merged[:, 0] != merged[:, 1]) & (merged[:, 1] != merged[:, 2]) & (merged[:, 0] != merged[:, 2])]
        _, first = np.unique(np.sort(merged, axis=1), axis=0, return_index=True)
        merged = merged[np.sort(first)]
        if len(merged) <= target:
            break
    centres = np.zeros((len(counts), 3))
    np.add.at(centres, cluster, vertices)
    centres /= counts[:, None]
    used, compact = np.unique(merged, return_inverse=True)
    return centres[used], compact.reshape(-1, 3)


# The 26 directions to the neighbours of a cell: a mesh's extreme vertices along them are a
# few points whose framing frames the mesh (tighter than its box's corners).
_DIRECTIONS = np.array([d for d in np.ndindex(3, 3, 3) if d != (1, 1, 1)], dtype=np.float64) - 1.0


def _extremes(vertices: np.ndarray) -> list[float]:
    """The vertices farthest along each of :data:`_DIRECTIONS`, flattened (at most 78 floats)."""
    index = np.unique(np.argmax(vertices @ _DIRECTIONS.T, axis=0))
    return _floats(vertices[index].ravel())


def _encode(vertices: np.ndarray, faces: np.ndarray, lo: np.ndarray, span: float, rgb) -> dict:
    """One mesh as the viewer reads it: base64 uint16 vertices over ``[lo, lo + span]^3`` and
    base64 faces (uint16, or uint32 past 65 535 vertices)."""
    quantized = np.rint((vertices - lo) / span * _QUANT).clip(0, _QUANT).astype("<u2")
    wide = len(vertices) > 65535
    index = faces.astype("<u4" if wide else "<u2")
    return {"v": _b64(quantized), "f": _b64(index), "faces": int(len(faces)), "wide": wide, "color": list(rgb)}


def _b64(array: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")


def _floats(vector) -> list[float]:
    return [round(float(x), 6) for x in vector]


# --------------------------------------------------------------------------- HTML
@functools.lru_cache(maxsize=1)
def _viewer_source() -> str:
    """``viewer.js`` without its comment lines and indentation (what every view inlines)."""
    lines = (line.strip() for line in _VIEWER_JS.read_text(encoding="utf-8").splitlines())
    return "\n".join(line for line in lines if line and not line.startswith("//"))


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _html(spec: dict, n_meshes: int, n_faces: int) -> str:
    payload = json.dumps(spec, separators=(",", ":")).replace("</", "<\\/")  # never closes the <script>
    digest = hashlib.sha1(payload.encode("ascii")).hexdigest()[:10]
    element = f"paper-repro-view-{digest}-{next(_ids)}"
    fallback = (f"Interactive 3D view of {n_meshes} mesh{'es' if n_meshes > 1 else ''} ({n_faces} faces): "
                "it needs JavaScript and WebGL (in Jupyter, a trusted notebook).")
    return (f'<div id="{element}" class="paper-repro-view" style="position:relative;width:100%;'
            f'font:12px sans-serif;color:#888;">{_escape(fallback)}</div>\n'
            f"<script>\n{_viewer_source()}\n"
            f'window.paperReproViewer.show(document.currentScript, "{element}", {payload});\n</script>')
