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

Hostile folders: only regular files (or links to them) are ever opened. A FIFO, a socket, a
device, a link to one of them (``z.obj -> /dev/zero``), a file larger than
:data:`MAX_MESH_BYTES` or a name that is not valid UTF-8 is *refused*: listed with its reason
and left out, never read, so that the listing cannot block or read without end.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ReproError, printable
from ..geometry import MESH_SUFFIXES, mesh_format

__all__ = ["MAX_MESH_BYTES", "MeshFolderError", "MeshListing", "list_mesh_files"]

#: Largest mesh file read (bytes): an OBJ of about 20 million faces. Larger files are refused.
MAX_MESH_BYTES = 2 * 2**30


class MeshFolderError(ReproError, FileNotFoundError):
    """The folder of meshes is missing, is not a folder, or holds no mesh file."""


@dataclass(frozen=True)
class MeshListing:
    """What :func:`list_mesh_files` found under a folder.

    Attributes
    ----------
    meshes : ``(shape_id, path, file_type)`` per mesh file, sorted by ``shape_id``, the POSIX
        path relative to the root; ``file_type`` from :func:`mesh_format`, else from the
        extension, else None (a folder named like a mesh, or a dangling link: kept so that the
        builder reports it).
    ignored : relative paths of the files left out because they are not meshes.
    refused : ``(name, reason)`` of the entries never opened (not a regular file, too large,
        a name that is not UTF-8); ``name`` is printable.
    """

    meshes: list[tuple[str, Path, str | None]] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)
    refused: list[tuple[str, str]] = field(default_factory=list)


def _refusal(path: Path, rel: str) -> str | None:
    """Why ``path`` must not be opened, or None when it may be."""
    try:
        rel.encode("utf-8")
    except UnicodeEncodeError:
        return "its name is not valid UTF-8: rename it"
    try:
        st = os.stat(path)  # follows links: what a read would open
    except OSError:
        return None  # dangling or looping link: kept, the builder reports it
    if stat.S_ISDIR(st.st_mode):
        return None
    if not stat.S_ISREG(st.st_mode):
        what = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "not a regular file")
        via = " (through a link)" if path.is_symlink() else ""
        return f"{what}{via}, not a mesh file: never read"
    if st.st_size > MAX_MESH_BYTES:
        return f"{st.st_size / 2**30:.1f} GiB, more than the {MAX_MESH_BYTES / 2**30:g} GiB read from one mesh file"
    return None


def list_mesh_files(root: str | os.PathLike) -> MeshListing:
    """The mesh files under ``root``, recursively (see :class:`MeshListing`).

    Raises
    ------
    MeshFolderError
        ``root`` is missing or not a folder.
    """
    root = Path(root)
    if not root.is_dir():
        raise MeshFolderError(f"{printable(str(root))}: no such folder of meshes")
    listing = MeshListing()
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
            reason = _refusal(path, rel)
            if reason is not None:
                listing.refused.append((printable(rel), reason))
                continue
            if path.is_dir():  # a folder named like a mesh: report it, do not descend as a mesh
                listing.meshes.append((rel, path, None))
                continue
            fmt = mesh_format(path)
            suffix_fmt = MESH_SUFFIXES.get(path.suffix.lower())
            if fmt is not None or suffix_fmt is not None:
                # a dangling or looping link named like a mesh is kept: the builder reports it
                listing.meshes.append((rel, path, fmt or suffix_fmt))
            else:
                listing.ignored.append(rel)
    listing.meshes.sort(key=lambda m: m[0])
    listing.ignored.sort()
    listing.refused.sort()
    return listing
