"""Export of textured meshes (:func:`paper_repro.render.texture.texture_mesh`): OBJ + MTL +
PNG and GLB, each file written atomically, under :func:`textured_dir`."""

from __future__ import annotations

import os
from pathlib import Path

from ..io import atomic_write_bytes, atomic_write_text
from ..paths import build_dir
from .texture import is_textured, seamless_normals

__all__ = ["TEXTURED_DIRNAME", "textured_dir", "export_textured"]

#: Folder under :func:`paper_repro.paths.build_dir` that holds exported textured meshes.
TEXTURED_DIRNAME = "textured"


def textured_dir(profile_name: str) -> Path:
    """Where the notebooks export textured meshes of ``profile_name``:
    ``build_dir() / TEXTURED_DIRNAME / profile_name``."""
    return build_dir() / TEXTURED_DIRNAME / profile_name


def export_textured(mesh, stem: str | os.PathLike) -> dict:
    """Write a textured mesh as ``<stem>.obj`` + ``<stem>.mtl`` + ``<stem>.png`` and as
    ``<stem>.glb``, each file atomically (:mod:`paper_repro.io`).

    The texture and the MTL are written before the OBJ that names them, so an OBJ on disk
    always finds its material. Coordinates are the mesh's own (world frame, ``+y`` up, as
    glTF wants).

    Parameters
    ----------
    mesh : a textured trimesh (:func:`texture_mesh`).
    stem : path without suffix; its folder is created.

    Returns
    -------
    dict with keys ``obj``, ``mtl``, ``png``, ``glb``: the written paths.
    """
    from trimesh.exchange.obj import export_obj

    if not is_textured(mesh):
        raise ValueError("export_textured needs a mesh with UVs and a base-colour texture (see texture_mesh)")
    stem = Path(stem)
    mesh = mesh.copy()
    mesh.visual.material.name = stem.name  # names the MTL's material and its PNG
    mesh.vertex_normals = seamless_normals(mesh)
    text, files = export_obj(mesh, include_normals=True, return_texture=True, mtl_name=f"{stem.name}.mtl")
    paths = {}
    for name in sorted(files, key=lambda n: n.endswith(".mtl")):  # image first, then the MTL
        kind = Path(name).suffix.lstrip(".")
        paths[kind] = atomic_write_bytes(stem.parent / name, files[name])
    paths["obj"] = atomic_write_text(stem.with_suffix(".obj"), text)
    paths["glb"] = atomic_write_bytes(stem.with_suffix(".glb"), mesh.export(file_type="glb"))
    return paths
