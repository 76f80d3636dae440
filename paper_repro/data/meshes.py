"""A folder of your own meshes as one shape class: any file trimesh reads, found by content.

``paper-repro data --source meshes --meshes DIR --class NAME`` walks ``DIR`` recursively and
takes every file whose *content* is a triangle-mesh format (OBJ, PLY, STL ascii or binary, OFF,
GLB) whatever its name (an STL called ``model.obj`` is read as STL), plus every file whose
extension names a mesh format even when its content does not look like one (so that a broken
``chair.obj`` is reported as skipped, with its reason, rather than passed over). Other files
(textures, ``.mtl``, notes) are left out and counted. Shape ids are the paths relative to
``DIR``, so a file keeps its id (and its split) when others are added.

Frame: meshes are used in their own frame, normalized into the unit cube by
:func:`paper_repro.geometry.normalize_mesh`; the project's mirror symmetry assumes ``x = 0``
is the plane of bilateral symmetry and ``+y`` is up (as ShapeNet). Rotate your meshes first if
they differ, or sample with ``--no-symmetry``.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ReproError
from ..geometry import MESH_SUFFIXES, mesh_format

__all__ = ["MeshFolderError", "list_mesh_files"]

class MeshFolderError(ReproError, FileNotFoundError):
    """The folder of meshes is missing, is not a folder, or holds no mesh file."""


def list_mesh_files(root: str | os.PathLike) -> tuple[list[tuple[str, Path, str | None]], list[str]]:
    """The mesh files under ``root``, recursively, sorted by relative path.

    Returns
    -------
    meshes : list of ``(shape_id, path, file_type)``: ``shape_id`` the POSIX path relative to
        ``root``; ``file_type`` from :func:`mesh_format`, else from the extension, else None
        (a path that is not a readable regular file: it is kept so that the builder reports it).
    ignored : relative paths of the files left out (not meshes by content or by name).

    Raises
    ------
    MeshFolderError
        ``root`` is missing or not a folder.
    """
    root = Path(root)
    if not root.is_dir():
        raise MeshFolderError(f"{root}: no such folder of meshes")
    meshes, ignored = [], []
    seen_dirs: set[tuple[int, int]] = set()
    for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
        try:
            st = os.stat(dirpath)
        except OSError:
            continue
        if (st.st_dev, st.st_ino) in seen_dirs:  # a symlink loop: walk each real folder once
            dirnames[:] = []
            continue
        seen_dirs.add((st.st_dev, st.st_ino))
        dirnames.sort()
        here = Path(dirpath)
        for name in sorted(filenames) + [d for d in dirnames if Path(d).suffix.lower() in MESH_SUFFIXES]:
            path = here / name
            rel = path.relative_to(root).as_posix()
            if path.is_dir():  # a folder named like a mesh: report it, do not descend as a mesh
                meshes.append((rel, path, None))
                continue
            fmt = mesh_format(path)
            suffix_fmt = MESH_SUFFIXES.get(path.suffix.lower())
            if fmt is not None or suffix_fmt is not None:
                # a dangling or looping link named like a mesh is kept: the builder reports it
                meshes.append((rel, path, fmt or suffix_fmt))
            else:
                ignored.append(rel)
    meshes.sort(key=lambda m: m[0])
    return meshes, sorted(ignored)
