"""Training checkpoints and exported generator weights: writing, checking, loading.

Two file formats, both plain ``torch.save`` archives that ``torch.load(path,
weights_only=True)`` reads (only tensors, dicts, lists, tuples, numbers, strings, None):

``checkpoint.pt`` (:data:`CHECKPOINT_FORMAT`), everything a run needs to continue bit for bit:

=================  ==========================================================================
``format``         ``"paper_repro.checkpoint"``; ``format_version`` (int)
``kind``           ``"lfg"``, ``"hfg"`` or ``"voxel"``
``step``           completed generator updates
``generator``      G state dict (float32); ``discriminator`` D state dict
``optimizer_g``    Adam state dicts; ``optimizer_d``
``rng``            ``torch`` (uint8 tensor), ``cuda`` (list of uint8 tensors, empty without
                   CUDA), ``numpy`` (dict: ``keys`` int64 tensor, ``pos``, ``has_gauss``,
                   ``cached_gaussian``), ``python`` (dict: ``version``, ``state`` int64
                   tensor, ``gauss_next``), ``z`` (the latent generator's state)
``sampler``        data order: ``generator`` state, current ``perm``, ``cursor``, ``epoch``
``skip``           discriminator-skip state: ``prev_accuracy``, ``skipped``, ``steps``
``profile``        the resolved profile, :func:`paper_repro.config.profile_to_dict`
``category``       shape class; ``manifest_hash`` of the dataset; ``git_rev``; ``seed``
``world_size``     processes that trained it; ``fingerprints`` one parameter hash per rank
``seconds``        training wall time so far
``generator_ema``  only with ``train.ema_decay``: ``weights`` (the averaged G's state dict)
                   and ``updates``
=================  ==========================================================================

``generator.pt`` (:data:`WEIGHTS_FORMAT`), small and inference-only: ``format``,
``format_version``, ``kind``, ``generator`` (floating tensors cast to float16 by default; the
weight average when the run kept one), ``averaged`` (bool), ``profile``, ``category``,
``manifest_hash``, ``git_rev``, ``step``.

A truncated, foreign, wrong-shape or wrong-dtype file raises :class:`CheckpointError` (a
:class:`~paper_repro.errors.ReproError`) naming the file and the reason. A write that fails
(disk full, file-size limit) raises the ``OSError`` and leaves the previous file intact.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import random
import zipfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch
from torch import nn

from ..config import ConfigError, Profile, profile_from_dict, profile_to_dict
from ..errors import BadDataError, ReproError
from ..io import atomic_path
from ..models import build_models
from ..parallel import available_memory
from ..paths import CHECKPOINT_NAME, WEIGHTS_NAME

__all__ = [
    "CorruptCheckpointError",
    "CHECKPOINT_FORMAT",
    "WEIGHTS_FORMAT",
    "FORMAT_VERSION",
    "RESUMABLE_CHANGES",
    "UNUSED_BY_KIND",
    "CheckpointError",
    "CheckpointNotFoundError",
    "capture_rng",
    "restore_rng",
    "save_checkpoint",
    "load_checkpoint",
    "check_resumable",
    "load_module_state",
    "state_fingerprint",
    "export_weights",
    "sampling_state",
    "load_generator",
]

CHECKPOINT_FORMAT = "paper_repro.checkpoint"
WEIGHTS_FORMAT = "paper_repro.weights"
FORMAT_VERSION = 1

_REQUIRED = {
    CHECKPOINT_FORMAT: (
        "kind", "step", "generator", "discriminator", "optimizer_g", "optimizer_d", "rng",
        "sampler", "skip", "profile", "category", "manifest_hash", "git_rev", "seed",
    ),
    WEIGHTS_FORMAT: ("kind", "step", "generator", "profile", "manifest_hash", "git_rev"),
}

#: Profile entries that may change between a run and its resumption: how long it runs, how
#: often it reports and how its samples are rendered. Everything else changes the trajectory,
#: so it must match.
RESUMABLE_CHANGES = frozenset(
    {"name", "train.steps", "train.checkpoint_every", "train.log_every", "train.num_threads", "render.size",
     "render.scene_scale"}
)

#: Profile entries (keys or ``section.`` prefixes) that a model's training never reads: a run
#: of that kind resumes whatever they hold (retuning the voxel baseline does not stop an LFG
#: run from continuing). The LFG trains on the full field (the low-pass is for sampling), the
#: HFG on data pairs (not on LFG output), the voxel baseline on occupancy (no scaling).
UNUSED_BY_KIND = {
    "lfg": ("hfg.", "voxel.", "voxel_train.", "spectral.", "train.l1_lambda"),
    "hfg": ("lfg.", "voxel.", "voxel_train."),
    "voxel": ("lfg.", "hfg.", "spectral.", "data.truncation", "train.l1_lambda"),
}

_ZIP_MAGIC = b"PK\x03\x04"  # torch.save writes a zip archive

#: Largest generator :func:`load_generator` builds from a file's stored profile (float32
#: bytes); the paper's LFG is about 107 MiB. A larger one is refused before allocation.
MAX_GENERATOR_BYTES = 4 * 2**30



class CheckpointError(ReproError, RuntimeError):
    """A checkpoint or weights file is truncated, foreign, or does not fit the model."""


class CheckpointNotFoundError(CheckpointError, FileNotFoundError):
    """No checkpoint or weights file where one was named."""


class CorruptCheckpointError(CheckpointError, BadDataError):
    """The file's content is refused: empty, truncated, not a torch archive, foreign objects,
    an unknown format, missing keys, weights of the wrong shape, dtype or value, or a stored
    profile that does not load or is too large (exit status 1)."""


# --------------------------------------------------------------------------- RNG states
def capture_rng(generators: Mapping[str, torch.Generator]) -> dict[str, Any]:
    """Every random state a training step reads, as tensors and plain values.

    Parameters
    ----------
    generators : named ``torch.Generator`` objects owned by the run (e.g. ``{"z": gen}``).
    """
    _, keys, pos, has_gauss, cached = np.random.get_state()
    py_version, py_state, py_gauss = random.getstate()
    state = {
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
        "numpy": {
            "keys": torch.from_numpy(np.asarray(keys, dtype=np.int64)),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached),
        },
        "python": {
            "version": int(py_version),
            "state": torch.tensor(py_state, dtype=torch.int64),
            "gauss_next": py_gauss,
        },
    }
    for name, gen in generators.items():
        state[name] = gen.get_state()
    return state


def restore_rng(state: Mapping[str, Any], generators: Mapping[str, torch.Generator]) -> None:
    """Inverse of :func:`capture_rng`; CUDA states are restored when CUDA is present."""
    torch.set_rng_state(state["torch"])
    if state["cuda"] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    np_state = state["numpy"]
    np.random.set_state(
        ("MT19937", np_state["keys"].numpy().astype(np.uint32), np_state["pos"],
         np_state["has_gauss"], np_state["cached_gaussian"])
    )
    py = state["python"]
    random.setstate((py["version"], tuple(int(v) for v in py["state"].tolist()), py["gauss_next"]))
    for name, gen in generators.items():
        gen.set_state(state[name])


# --------------------------------------------------------------------------- write / read
def save_checkpoint(path: str | os.PathLike, payload: Mapping[str, Any]) -> Path:
    """``torch.save`` ``payload`` atomically (:func:`paper_repro.io.atomic_path`: a temporary
    file beside ``path``, fsync, rename).

    A run killed while writing leaves the previous checkpoint intact.

    Raises
    ------
    OSError
        the write failed (disk full, file-size limit, permission); ``path`` keeps its previous
        content and no temporary file is left.
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            writer = _RecordingWriter(fh)
            try:
                torch.save(dict(payload), writer)
            except RuntimeError:
                if writer.error is None:
                    raise
                # torch reports a failed write as an opaque RuntimeError; give the OSError
                raise _write_failed(path, writer.error) from None
    return path  # atomic_path flushed it to the disk (fsync) before the rename


class _RecordingWriter:
    """A file wrapper for ``torch.save`` that keeps the ``OSError`` of a failed write."""

    def __init__(self, fh) -> None:
        self._fh = fh
        self.error: OSError | None = None

    def write(self, data) -> int:
        try:
            return self._fh.write(data)
        except OSError as exc:
            self.error = exc
            raise

    def flush(self) -> None:
        self._fh.flush()


def _write_failed(path: Path, exc: OSError) -> OSError:
    return OSError(exc.errno, f"{path}: writing it failed ({exc.strerror}); the previous file is kept")


def _read(path: Path, map_location: Any) -> Any:
    if not path.is_file():
        raise CheckpointNotFoundError(f"{path}: no such checkpoint file")
    with open(path, "rb") as fh:
        head = fh.read(len(_ZIP_MAGIC))
    if not head:
        raise CorruptCheckpointError(f"{path}: truncated checkpoint (the file is empty)")
    if head != _ZIP_MAGIC:
        raise CorruptCheckpointError(
            f"{path}: foreign file, not a torch.save archive (starts with {head!r}, expected {_ZIP_MAGIC!r})"
        )
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if "Unsupported" in ln] or [type(exc).__name__]
        first = lines[0].split(" was not an allowed")[0]
        raise CorruptCheckpointError(
            f"{path}: foreign checkpoint, it holds objects other than tensors and plain containers "
            f"(refused by weights_only loading: {first})"
        ) from None
    except (RuntimeError, EOFError, OSError, zipfile.BadZipFile) as exc:
        raise CorruptCheckpointError(
            f"{path}: truncated or corrupt checkpoint ({path.stat().st_size} bytes; torch.load: {exc})"
        ) from None


def _validate(obj: Any, path: Path, formats: tuple[str, ...], kind: str | None) -> dict[str, Any]:
    if not isinstance(obj, dict):
        raise CorruptCheckpointError(f"{path}: foreign checkpoint, it holds a {type(obj).__name__}, not a dict")
    fmt = obj.get("format")
    if fmt not in formats:
        what = "has no 'format' key" if fmt is None else f"has format {fmt!r}"
        keys = ", ".join(sorted(map(str, obj))[:8])
        raise CorruptCheckpointError(
            f"{path}: foreign checkpoint, it {what} (expected {' or '.join(map(repr, formats))}; keys: {keys})"
        )
    version = obj.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise CorruptCheckpointError(f"{path}: format_version {version!r} is not one this code reads (<= {FORMAT_VERSION})")
    missing = [k for k in _REQUIRED[fmt] if k not in obj]
    if missing:
        raise CorruptCheckpointError(f"{path}: incomplete {fmt} file, missing keys {', '.join(missing)}")
    if kind is not None and obj["kind"] != kind:
        raise CheckpointError(f"{path}: wrong kind, it holds a {obj['kind']!r} model but {kind!r} was asked for")
    return obj


def load_checkpoint(path: str | os.PathLike, kind: str | None = None, *, map_location: Any = "cpu") -> dict[str, Any]:
    """Read and check a full training checkpoint (``weights_only=True``).

    Raises
    ------
    CheckpointError
        when the file is missing, truncated, foreign (not our format, missing keys, another
        kind than ``kind``).
    """
    path = Path(path)
    return _validate(_read(path, map_location), path, (CHECKPOINT_FORMAT,), kind)


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def check_resumable(ckpt: Mapping[str, Any], profile: dict[str, Any], path: str | os.PathLike,
                    kind: str | None = None) -> None:
    """Refuse to resume under a profile that would change the run's trajectory or shapes.

    ``profile`` is :func:`~paper_repro.config.profile_to_dict` of the profile asked for now.
    Only the keys in :data:`RESUMABLE_CHANGES` may differ, and, given the run's ``kind``, the
    entries :data:`UNUSED_BY_KIND` says it never reads.
    """
    try:  # settings newer than the checkpoint take their defaults, as when it is loaded
        old = _flatten(profile_to_dict(profile_from_dict(ckpt["profile"])))
    except ConfigError:
        old = _flatten(ckpt["profile"])
    new = _flatten(profile)
    unused = UNUSED_BY_KIND.get(kind, ())

    def matters(key: str) -> bool:
        return key not in RESUMABLE_CHANGES and not any(key == u or (u.endswith(".") and key.startswith(u))
                                                        for u in unused)

    diffs = [f"{k}: {old.get(k)!r} in the checkpoint, {new.get(k)!r} now"
             for k in sorted(set(old) | set(new)) if matters(k) and old.get(k) != new.get(k)]
    if diffs:
        raise CheckpointError(
            f"{path}: written under a different profile, so its shapes or trajectory do not match "
            f"({'; '.join(diffs[:6])})"
        )


def load_module_state(module: nn.Module, state: Mapping[str, torch.Tensor], path: str | os.PathLike, what: str) -> None:
    """``module.load_state_dict(state)``, with a :class:`CheckpointError` that lists mismatches.

    Names, shapes and the kind of dtype must match: ``load_state_dict`` would silently cast
    integer tensors into floating parameters (a model of rounded, mostly zero weights).
    """
    _check_state(module.state_dict(), state, path, what)
    module.load_state_dict(state)


def _check_state(own: Mapping[str, torch.Tensor], state: Mapping[str, torch.Tensor], path: str | os.PathLike,
                 what: str) -> None:
    """The checks of :func:`load_module_state` against a module's ``state_dict`` (which may
    live on the meta device: only names, shapes and dtypes are read)."""
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [
        f"{k} {tuple(state[k].shape)} vs {tuple(v.shape)}"
        for k, v in own.items()
        if k in state and tuple(state[k].shape) != tuple(v.shape)
    ]
    not_float = [
        f"{k} ({state[k].dtype})"
        for k, v in own.items()
        if k in state and v.is_floating_point() and isinstance(state[k], torch.Tensor)
        and not state[k].is_floating_point()
    ]
    if not_float:
        raise CorruptCheckpointError(
            f"{path}: the {what} weights hold integer tensors where floats are expected: " + ", ".join(not_float[:4])
        )
    non_finite = [k for k, v in state.items()
                  if isinstance(v, torch.Tensor) and v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if non_finite:  # would sample NaN fields, reported downstream as shapes "without surface"
        raise CorruptCheckpointError(
            f"{path}: the {what} weights hold NaN or infinite values (a diverged run?): " + ", ".join(non_finite[:4])
        )
    if missing or unexpected or shapes:
        parts = []
        if shapes:
            parts.append("wrong shapes (file vs model): " + ", ".join(shapes[:4]))
        if missing:
            parts.append("missing: " + ", ".join(missing[:4]))
        if unexpected:
            parts.append("unexpected: " + ", ".join(unexpected[:4]))
        raise CorruptCheckpointError(
            f"{path}: the {what} weights do not fit the model built from its profile; " + "; ".join(parts)
        )


def state_fingerprint(module: nn.Module) -> str:
    """SHA-256 of a module's parameters (names, shapes and bytes), to compare ranks or runs."""
    h = hashlib.sha256()
    for name, p in module.named_parameters():
        h.update(name.encode())
        h.update(str(tuple(p.shape)).encode())
        h.update(p.detach().to("cpu", torch.float32).contiguous().numpy().tobytes())
    return h.hexdigest()


# --------------------------------------------------------------------------- inference files
def export_weights(ckpt: str | os.PathLike | Mapping[str, Any], out_path: str | os.PathLike,
                   dtype: torch.dtype = torch.float16) -> Path:
    """Write the small inference-only file of a training checkpoint.

    Parameters
    ----------
    ckpt : path of a ``checkpoint.pt`` or its loaded dict.
    out_path : where to write (atomically), conventionally ``<run>/generator.pt``.
    dtype : floating tensors of the generator are cast to it (integer buffers such as
        BatchNorm's ``num_batches_tracked`` are kept); :func:`load_generator` casts back to
        float32.
    """
    if not isinstance(ckpt, Mapping):
        ckpt = load_checkpoint(ckpt)
    state, averaged = sampling_state(ckpt)
    weights = {k: v.to(dtype) if v.is_floating_point() else v for k, v in state.items()}
    payload = {
        "format": WEIGHTS_FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": ckpt["kind"],
        "step": int(ckpt["step"]),
        "generator": weights,
        "averaged": averaged,
        "profile": ckpt["profile"],
        "category": ckpt.get("category", ""),
        "manifest_hash": ckpt["manifest_hash"],
        "git_rev": ckpt["git_rev"],
    }
    return save_checkpoint(out_path, payload)


def sampling_state(ckpt: Mapping[str, Any], averaged: bool | None = None) -> tuple[Mapping[str, torch.Tensor], bool]:
    """The generator state a checkpoint or weights file samples with, and whether it is the
    weight average: the average when the run kept one (``averaged=None``), or as asked.

    Raises
    ------
    CheckpointError
        ``averaged=True`` for a file without an average.
    """
    has = isinstance(ckpt.get("generator_ema"), Mapping)
    if averaged is None:
        averaged = has or bool(ckpt.get("averaged", False))
    if ckpt.get("format") == WEIGHTS_FORMAT:
        if averaged != bool(ckpt.get("averaged", False)):
            raise CheckpointError(f"the weights file holds only the {'averaged' if ckpt.get('averaged') else 'raw'} "
                                  "generator; use the run's checkpoint.pt for the other")
        return ckpt["generator"], averaged
    if averaged and not has:
        raise CheckpointError("the checkpoint holds no weight average (trained without train.ema_decay)")
    return (ckpt["generator_ema"]["weights"] if averaged else ckpt["generator"]), averaged


def _resolve(path_or_dir: Path) -> Path:
    if not path_or_dir.is_dir():
        return path_or_dir
    for name in (CHECKPOINT_NAME, WEIGHTS_NAME):
        if (path_or_dir / name).is_file():
            return path_or_dir / name
    raise CheckpointNotFoundError(f"{path_or_dir}: holds neither {CHECKPOINT_NAME} nor {WEIGHTS_NAME}")


def load_generator(path_or_dir: str | os.PathLike, kind: str, device: str | torch.device = "cpu",
                   averaged: bool | None = None) -> tuple[nn.Module, Profile, dict[str, Any]]:
    """A trained generator in eval mode, from a full checkpoint or an exported weights file.

    Parameters
    ----------
    path_or_dir : a ``checkpoint.pt`` / ``generator.pt`` file, or a run folder (its
        checkpoint is preferred, being exact float32).
    kind : ``"lfg"``, ``"hfg"`` or ``"voxel"``; a file of another kind is refused.
    device : where the returned module lives.
    averaged : the weight average (True), the raw generator (False), or whichever the file
        samples with (None: the average when the run kept one).

    Returns
    -------
    G : the generator, float32, ``eval()``.
    profile : the resolved :class:`~paper_repro.config.Profile` it was trained with.
    meta : ``path``, ``format``, ``kind``, ``step``, ``category``, ``manifest_hash``, ``git_rev``,
        ``averaged``.
    """
    path = _resolve(Path(path_or_dir))
    obj = _validate(_read(path, "cpu"), path, (CHECKPOINT_FORMAT, WEIGHTS_FORMAT), kind)
    try:
        profile = profile_from_dict(obj["profile"])
    except ConfigError as exc:
        raise CorruptCheckpointError(f"{path}: its profile does not load with this code: {exc}") from None
    try:
        state, averaged = sampling_state(obj, averaged)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    if not isinstance(state, Mapping) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise CorruptCheckpointError(f"{path}: 'generator' is not a state dict of tensors")
    state = {k: v.float() if v.is_floating_point() else v for k, v in state.items()}
    # The stored profile decides what gets built: check its size, names and shapes on the
    # meta device (no memory) before a real tensor is allocated.
    with torch.device("meta"):
        skeleton, _ = build_models(kind, profile)
    need = sum(t.numel() * 4 for t in skeleton.state_dict().values())
    limit = min(MAX_GENERATOR_BYTES, available_memory() or MAX_GENERATOR_BYTES)
    if need > limit:
        raise CorruptCheckpointError(f"{path}: its profile describes a {kind} generator of {need / 2**30:.1f} GiB, more than "
                              f"the {limit / 2**30:.1f} GiB allowed (the paper's LFG is 0.1 GiB): refused before "
                              "allocating it")
    _check_state(skeleton.state_dict(), state, path, "generator")  # names, shapes, dtypes, finiteness
    generator, _ = build_models(kind, profile)
    generator.load_state_dict(state)
    meta = {
        "path": str(path),
        "format": obj["format"],
        "kind": obj["kind"],
        "step": int(obj["step"]),
        "category": obj.get("category", ""),
        "manifest_hash": obj["manifest_hash"],
        "git_rev": obj["git_rev"],
        "averaged": averaged,
    }
    return generator.to(device).eval(), profile, meta
