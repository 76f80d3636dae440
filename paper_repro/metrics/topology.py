"""Topology of extracted meshes: watertightness, connected pieces, and how whole a shape is.

:func:`mesh_quality` counts watertight meshes and connected components over a collection;
:func:`largest_piece_share` is the share of a mesh's surface area in its largest connected
piece (1 for a whole shape; issue 11: a chair whose legs float apart scores below 1). Pieces
are faces joined by shared edges, as ``trimesh.Trimesh.split``, in both.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import trimesh

from .points import _vertices_faces

__all__ = ["largest_piece_share", "mesh_quality"]


def _as_trimesh(mesh) -> trimesh.Trimesh:
    if isinstance(mesh, trimesh.Trimesh):
        return mesh
    vertices, faces = _vertices_faces(mesh)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=True)


def _pieces(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """Face indices of each connected piece (faces joined by shared edges); [] without faces."""
    if len(mesh.faces) == 0:
        return []
    return trimesh.graph.connected_components(mesh.face_adjacency, min_len=1,
                                              nodes=np.arange(len(mesh.faces)))


def _largest_share(mesh: trimesh.Trimesh, pieces: Sequence[np.ndarray]) -> float:
    area = mesh.area_faces if len(pieces) else np.zeros(0)
    total = float(area.sum())
    if not total > 0.0:
        return 0.0
    return float(max(area[p].sum() for p in pieces) / total)


def largest_piece_share(mesh) -> float:
    """Share of the surface area that lies in the largest connected piece of a mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (vertices, faces)
        ``vertices (V, 3)`` float, ``faces (F, 3)`` int; pieces are faces joined by shared
        edges (vertices of a ``(vertices, faces)`` pair are merged first, as trimesh does).

    Returns
    -------
    float in [0, 1]: 1 for a mesh in one piece, ``area(largest) / area(all)`` otherwise. By
    rule **0 for an empty mesh** (no faces, or no area): a sample without surface is not a
    whole shape.
    """
    m = _as_trimesh(mesh)
    return _largest_share(m, _pieces(m))


def mesh_quality(meshes: Sequence) -> dict:
    """Watertightness, connected components and largest-piece share of extracted meshes.

    Parameters
    ----------
    meshes : sequence of trimesh.Trimesh or (vertices, faces)
        An empty mesh (no faces, e.g. marching cubes found no surface) counts as not
        watertight with 0 components and a largest-piece share of 0.

    Returns
    -------
    dict with

    * ``n_meshes`` : int;
    * ``watertight_fraction`` : float, fraction with ``trimesh.Trimesh.is_watertight``;
    * ``mean_components`` : float, mean number of connected components (faces joined by
      shared edges, as ``trimesh.Trimesh.split``);
    * ``single_component_fraction`` : float, fraction with exactly one component;
    * ``empty_fraction`` : float, fraction without faces;
    * ``watertight`` : (n,) bool, ``components`` : (n,) int64, ``largest_piece_share`` :
      (n,) float64 (:func:`largest_piece_share`), per mesh.
    """
    watertight = np.zeros(len(meshes), dtype=bool)
    components = np.zeros(len(meshes), dtype=np.int64)
    share = np.zeros(len(meshes), dtype=np.float64)
    for i, mesh in enumerate(meshes):
        m = _as_trimesh(mesh)
        if len(m.faces) == 0:
            continue
        watertight[i] = m.is_watertight
        groups = _pieces(m)
        components[i] = len(groups)
        share[i] = _largest_share(m, groups)
    n = max(1, len(meshes))
    return {
        "n_meshes": len(meshes),
        "watertight_fraction": float(watertight.sum() / n),
        "mean_components": float(components.sum() / n),
        "single_component_fraction": float((components == 1).sum() / n),
        "empty_fraction": float((components == 0).sum() / n),
        "watertight": watertight,
        "components": components,
        "largest_piece_share": share,
    }
