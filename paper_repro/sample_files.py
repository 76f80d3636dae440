"""What ``paper-repro sample`` writes: per sample and stage a mesh, a render and (optionally)
the field, plus ``z.npy`` and ``samples.json`` (:func:`write_samples`).

:mod:`paper_repro.sampling` computes the stages of S; this module finds the checkpoints of
a run (:func:`resolve_checkpoints`), refuses output settings before anything is written
(:func:`check_outputs`) and writes the files, every one atomically.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from .config import DEFAULT_PROFILE
from .io import atomic_path, atomic_save_npy, atomic_write_json
from .locks import make_folder
from .mesh import MESH_FORMATS, EmptySurfaceError, export_mesh
from .paths import LATENTS_NAME, SAMPLES_MANIFEST_NAME, checkpoint_dir
from .provenance import git_revision
from .sampling import STAGES, Sampler, SamplingError, Stages, VoxelSampler
from .timing import Timings
from .training import CheckpointNotFoundError

__all__ = ["MESHABLE_STAGES", "CONTACT_SHEET_NAME", "resolve_checkpoints", "check_outputs", "write_samples", "contact_sheet"]


def resolve_checkpoints(category: str, *, profile: str = DEFAULT_PROFILE, checkpoint: str | os.PathLike | None = None,
                        lfg: str | os.PathLike | None = None, hfg: str | os.PathLike | None = None,
                        representation: str = "sdf", use_hfg: bool = True) -> dict[str, Path | None]:
    """Where each model of a run lives: ``{"lfg": ..., "hfg": ...}`` or ``{"voxel": ...}``.

    ``checkpoint`` is a category folder (``checkpoints/<profile>/<category>``, holding
    ``lfg/``, ``hfg/``, ``voxel/``); without it the shipped ``checkpoints/<profile>/<category>``
    is used (``profile`` is the profile's name). ``lfg`` / ``hfg`` name a model's folder or
    file directly and win over both; ``representation="voxel"`` asks for the voxel baseline.

    Raises :class:`~paper_repro.training.CheckpointNotFoundError` (a ``FileNotFoundError``)
    for a model that is not there.
    """
    root = Path(checkpoint) if checkpoint is not None else checkpoint_dir(profile, category, "lfg").parent
    if representation == "voxel":
        return {"voxel": Path(lfg) if lfg is not None else root / "voxel"}
    found = {"lfg": Path(lfg) if lfg is not None else root / "lfg", "hfg": None}
    if use_hfg:
        found["hfg"] = Path(hfg) if hfg is not None else root / "hfg"
    for kind, path in found.items():
        if path is not None and not path.exists():
            hint = " (or pass --no-hfg for LFG-only samples)" if kind == "hfg" else ""
            raise CheckpointNotFoundError(f"no {kind} checkpoint at {path}{hint}")
    return found


#: Stages that :func:`write_samples` can mesh (``detail`` is a residual, not a shape).
MESHABLE_STAGES = ("raw", "low", "final")


def check_outputs(formats: Sequence[str], stages: Sequence[str], view, size: tuple[int, int]) -> None:
    """Refuse, before anything is written, output settings that :func:`write_samples` would
    fail on midway.

    Parameters
    ----------
    formats : ``"png"`` and mesh formats of :data:`paper_repro.mesh.MESH_FORMATS`.
    stages : a subset of :data:`MESHABLE_STAGES`.
    view : a camera preset name of :data:`paper_repro.render.VIEWS` (or a ``View``).
    size : (H, W) image size in pixels, both >= 1.

    Raises
    ------
    SamplingError
        naming the setting and what is allowed.
    """
    from .render import VIEWS

    unknown = sorted(set(formats) - {"png", *MESH_FORMATS})
    if unknown:
        raise SamplingError(f"unknown output format {unknown[0]!r} (known: png, {', '.join(MESH_FORMATS)})")
    bad_stages = sorted(set(stages) - set(MESHABLE_STAGES))
    if bad_stages:
        raise SamplingError(f"stage {bad_stages[0]!r} cannot be meshed (known: {', '.join(MESHABLE_STAGES)})")
    if isinstance(view, str) and view not in VIEWS:
        raise SamplingError(f"unknown view {view!r} (known: {', '.join(VIEWS)})")
    if len(size) != 2 or min(size) < 1:
        raise SamplingError(f"image size must be two positive pixel counts, got {tuple(size)}")


def write_samples(
    sampler: Sampler | VoxelSampler,
    z,
    out_dir: str | os.PathLike,
    *,
    formats: Sequence[str] = ("obj", "png"),
    stages: Sequence[str] = ("final",),
    save_fields: bool = False,
    mesh_kwargs: dict | None = None,
    view: str = "three_quarter",
    size: tuple[int, int] = (512, 512),
    backend: str | None = None,
    progress: bool = True,
    meta: dict | None = None,
) -> dict:
    """Sample ``z`` and write, per sample ``i`` and stage ``s``: ``{i:03d}_{s}.{fmt}`` meshes,
    ``{i:03d}_{s}.png`` renders and (``save_fields``) ``{i:03d}_{s}.npy`` fields for every
    stage; plus ``z.npy``, ``samples.json`` (settings, git revision, timings, empty surfaces)
    and, with ``png``, :data:`CONTACT_SHEET_NAME`: one image of the first stage's renders of
    the first :data:`CONTACT_SHEET_MAX` samples, :data:`CONTACT_SHEET_TILE` pixels a tile, in
    sample order (a light grey tile for a sample without surface).

    Everything is written atomically. A sample whose field has no surface is listed under
    ``"empty"`` in ``samples.json`` and gets no mesh or image. Returns that manifest.

    The settings (:func:`check_outputs`), ``z`` and the renderer are checked before the first
    file is written, so a bad setting leaves no partial output.
    """
    from tqdm import tqdm

    check_outputs(formats, stages, view, size)
    z = sampler.check_z(z)
    if len(z) == 0:
        raise SamplingError("z is empty: nothing to sample")
    # cubes take no smoothing options
    mesh_kwargs = {} if sampler.representation == "voxel" else dict(mesh_kwargs or {})
    out = Path(out_dir)
    writer = _SampleWriter(out, [f for f in formats if f != "png"], stages, save_fields, mesh_kwargs, view)
    with contextlib.ExitStack() as stack:
        if "png" in formats:
            from .render import Renderer

            writer.renderer = Renderer(size=size, backend=backend)  # no GL: fails here, before any output
            stack.callback(writer.renderer.close)
        make_folder(out)
        atomic_save_npy(out / LATENTS_NAME, z.numpy())
        bar = tqdm(total=z.shape[0], desc="sampling", unit="shape", disable=not progress)
        stack.callback(bar.close)
        for start in range(0, z.shape[0], sampler.batch_size):
            with writer.timings("generate"):
                batch = sampler.run(z[start : start + sampler.batch_size])
            for j in range(len(batch)):
                writer.write(batch, j, start + j)
                bar.update(1)
        if writer.renderer is not None:
            _save_png(out / CONTACT_SHEET_NAME, contact_sheet(writer.tiles))
    manifest = {
        "kind": sampler.representation,
        "n": int(z.shape[0]),
        "symmetry": sampler.symmetry,
        "profile": sampler.profile.name,
        "resolution": sampler.profile.data.resolution,
        "truncation": sampler.profile.data.truncation,
        "spectral": dataclasses.asdict(sampler.profile.spectral) if sampler.representation == "sdf" else None,
        "stages": list(stages),
        "formats": list(formats),
        "view": view,
        "size": list(size),
        "mesh": mesh_kwargs,
        "device": str(sampler.device),
        "git_revision": git_revision(),
        "seconds": {k: round(v, 3) for k, v in writer.timings.seconds.items()},
        "empty": writer.empty,
        "checkpoints": sampler.meta,
        **dict(meta or {}),
    }
    atomic_write_json(out / SAMPLES_MANIFEST_NAME, manifest)
    return manifest


@dataclasses.dataclass
class _SampleWriter:
    """The files of one sample: its fields, and per meshed stage its meshes and render; it
    collects the samples without surface and the seconds spent."""

    out: Path
    mesh_formats: Sequence[str]
    stages: Sequence[str]
    save_fields: bool
    mesh_kwargs: dict
    view: str
    renderer: object | None = None
    empty: list[dict] = dataclasses.field(default_factory=list)
    tiles: list[np.ndarray | None] = dataclasses.field(default_factory=list)  # the contact sheet's
    timings: Timings = dataclasses.field(default_factory=lambda: Timings("generate", "mesh", "render"))

    def write(self, batch: Stages, j: int, i: int) -> None:
        """Sample ``j`` of ``batch``, numbered ``i`` in the files' names."""
        if self.save_fields:
            for name in STAGES:
                field = batch.stage(name)
                if field is not None:
                    atomic_save_npy(self.out / f"{i:03d}_{name}.npy", field[j])
        first = True
        for name in self.stages:
            if batch.stage(name) is None:
                continue
            tile = first and self.renderer is not None and len(self.tiles) < CONTACT_SHEET_MAX
            first = False
            with self.timings("mesh"):
                try:
                    mesh = batch.mesh(j, name, **self.mesh_kwargs)
                except EmptySurfaceError as exc:
                    self.empty.append({"index": i, "stage": name, "reason": str(exc)})
                    if tile:
                        self.tiles.append(None)
                    continue
                for fmt in self.mesh_formats:
                    export_mesh(mesh, self.out / f"{i:03d}_{name}.{fmt}")
            if self.renderer is not None:
                with self.timings("render"):
                    image = self.renderer.render(mesh, self.view)
                    _save_png(self.out / f"{i:03d}_{name}.png", image)
                    if tile:
                        self.tiles.append(_thumbnail(image, CONTACT_SHEET_TILE))


#: The one image of a run's samples that ``write_samples`` writes beside them.
CONTACT_SHEET_NAME = "contact_sheet.png"
#: Samples shown on it (the first ones), and pixels per tile side.
CONTACT_SHEET_MAX, CONTACT_SHEET_TILE = 64, 160


def _thumbnail(image: np.ndarray, side: int) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.fromarray(image).resize((side, side), Image.LANCZOS))


def contact_sheet(tiles: Sequence[np.ndarray | None], columns: int | None = None) -> np.ndarray:
    """One image of ``tiles`` in rows of ``columns`` (default: about square, at most 8).

    Parameters
    ----------
    tiles : (t, t, 3) uint8 images of one size, or None for a light grey tile (a sample
        without surface); at least one.

    Returns
    -------
    (rows * t, columns * t, 3) uint8, white where the last row is short.
    """
    side = next((t.shape[0] for t in tiles if t is not None), CONTACT_SHEET_TILE)
    columns = columns or min(8, math.ceil(math.sqrt(len(tiles))))
    rows = math.ceil(len(tiles) / columns)
    sheet = np.full((rows * side, columns * side, 3), 255, np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        sheet[r * side:(r + 1) * side, c * side:(c + 1) * side] = 230 if tile is None else tile[..., :3]
    return sheet


def _save_png(path: Path, image: np.ndarray) -> None:
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(image).save(tmp, format="PNG")
