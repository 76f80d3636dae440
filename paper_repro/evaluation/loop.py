"""The evaluation loop: sample every row, run every metric against the test split, time it.

:func:`sample_rows` draws the samples of each row of :data:`ROWS` (models trained if needed),
:func:`evaluate_rows` computes every column of :data:`~paper_repro.evaluation.report.METRICS`
with its interval, and :func:`evaluate` does both for each class and writes
``evaluation.json`` and ``evaluation.md``; :func:`load_or_evaluate` reuses a stored result that
still matches. What is compared, and why, is in :mod:`paper_repro.evaluation`'s docstring.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import resource
import time
import tracemalloc
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import torch
from tqdm.auto import tqdm

from .. import metrics, paths
from ..config import CATEGORIES, Profile, profile_to_dict
from ..data import ensure_dataset, load_manifest, load_split
from ..errors import ReproError
from ..geometry import scale_sdf, unscale_sdf
from ..io import atomic_write_json, atomic_write_text
from ..kinds import KINDS
from ..mesh import field_to_mesh, voxels_to_mesh
from ..metrics import centred_bootstrap_interval, centred_interval, per_sample_interval
from ..paths import EVALUATION_MD, results_path
from ..pretrained import ensure_trained, shipped_dir
from ..provenance import git_revision
from ..sampling import DEFAULT_SYMMETRY, Sampler, VoxelSampler, symmetrize
from ..spectral import band_energy, radial_power_spectrum
from .report import (
    METRIC_BY_KEY,
    METRICS,
    WHOLE_SHARE,
    compare_rows,
    evaluation_markdown,
)

__all__ = [
    "ROWS",
    "MESH_SETTINGS",
    "VOXEL_THRESHOLD",
    "EvaluationError",
    "RowSamples",
    "sample_rows",
    "evaluate_rows",
    "evaluate",
    "load_or_evaluate",
]

#: The rows of the table, in order.
ROWS = ("train split", "voxel 3D-GAN", "LFG raw", "LFG low-pass", "LFG + HFG", "LFG + HFG + symmetry")

#: :func:`~paper_repro.mesh.field_to_mesh` settings for every SDF surface (references too).
MESH_SETTINGS = {"level": 0.0, "smooth": "taubin", "smooth_steps": 5, "components": "all", "close_boundary": True}
#: Occupancy above which a voxel baseline cell is filled (as :func:`~paper_repro.mesh.voxels_to_mesh`).
VOXEL_THRESHOLD = 0.5

# Surface-point stream of the training shapes (novelty): after the reference's 0 and every
# row's 1, 2, ..., so their points never repeat another set's.
_TRAIN_STREAM = 10_000


class EvaluationError(ReproError, ValueError):
    """Bad arguments of an evaluation (unknown class, non-positive sizes) or an unusable split."""


@dataclass(frozen=True)
class RowSamples:
    """The samples of one row.

    Attributes
    ----------
    name : row label, e.g. ``"LFG + HFG"``.
    fields : (N, R, R, R) float32. ``representation="sdf"``: truncation-scaled SDF in [-1, 1],
        positive inside (generator units); ``representation="voxel"``: occupancy in [0, 1].
    representation : ``"sdf"`` or ``"voxel"`` (:data:`paper_repro.kinds.REPRESENTATIONS`).
    """

    name: str
    fields: np.ndarray
    representation: str = "sdf"


def _bounds(key: str) -> tuple[float, float]:
    return METRIC_BY_KEY[key].bounds


# =========================================================================== intervals
def _set_intervals(distances: metrics.PointSetDistances, n_boot: int, seed: int) -> dict[str, dict]:
    """MMD, COV and 1-NNA intervals from the library's bootstrap, median-centred.

    The median comes from a second pass with ``alpha=1`` (quantile 0.5 at both ends) over the
    same resamples (same seed).
    """
    cis = metrics.bootstrap_point_set_metrics(distances, n_boot=n_boot, seed=seed)
    medians = metrics.bootstrap_point_set_metrics(distances, n_boot=n_boot, seed=seed, alpha=1.0)
    sizes = distances.gen_ref.shape
    return {k: centred_interval(ci.estimate, ci.low, ci.high, ci.std, medians[k].low, sizes, _bounds(k))
            for k, ci in cis.items()}


# =========================================================================== surfaces
def _meshes(fields: np.ndarray, representation: str) -> list:
    """One mesh per field; an empty one (``metadata["empty"]``) where there is no surface."""
    if representation == "voxel":
        return [voxels_to_mesh(f, VOXEL_THRESHOLD, allow_empty=True) for f in fields]
    return [field_to_mesh(f, allow_empty=True, **MESH_SETTINGS) for f in fields]


def _has_surface(mesh) -> bool:
    return len(mesh.faces) > 0 and float(mesh.area) > 0.0


def _surface_points(meshes: Sequence, has_surface: np.ndarray, points: int, seed: int, stream: int) -> np.ndarray:
    """``(S, points, 3)`` float32 points of the meshes with a surface; mesh ``i`` of row
    ``stream`` is sampled with the seed ``[seed, stream, i]``."""
    out = [metrics.sample_surface_points(m, n=points, seed=[seed, stream, i])
           for i, m in enumerate(meshes) if has_surface[i]]
    return np.stack(out) if out else np.zeros((0, points, 3), np.float32)


def _radial_spectra(fields: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shells ``(K,)`` and per-sample radial power spectra ``(N, K)``."""
    per = [radial_power_spectrum(f) for f in fields]
    return per[0][0], np.stack([p for _, p in per])


def _spectral(fields: np.ndarray, data: np.ndarray, cutoff: float, mask: str, n_boot: int, seed: int) -> dict:
    """Spectral error and energy ratio with intervals, and the mean spectra for the figures.

    The estimate is :func:`paper_repro.metrics.spectral_fidelity`'s; the bootstrap resamples
    per-sample spectra (the batch spectrum is the mean of them), which is the same statistic.
    """
    fid = metrics.spectral_fidelity(fields, data, cutoff, mask)
    k, p_gen = _radial_spectra(fields)
    _, p_data = _radial_spectra(data)
    band = np.isin(k, fid["band_k"])  # cutoff < k <= Nyquist, as spectral_fidelity compares
    resolved = p_data.mean(0)[band] > 1e-12 * p_data.mean(0).max(initial=0.0)
    e_gen = band_energy(fields, cutoff, mask)[1].reshape(-1)
    e_data = band_energy(data, cutoff, mask)[1].reshape(-1)

    def errors(g, d):
        pg, pd = p_gen[g].mean(0)[band][resolved], p_data[d].mean(0)[band][resolved]
        return np.abs(pg - pd) / pd

    def error(g, d):
        e = errors(g, d)
        return np.mean(e) if len(e) else math.nan

    def worst(g, d):
        e = errors(g, d)
        return np.max(e) if len(e) else math.nan

    def ratio(g, d):
        return e_gen[g].mean() / e_data[d].mean() if e_data[d].mean() > 0 else math.nan

    sizes = (len(fields), len(data))
    out = {"spectral_error": centred_bootstrap_interval(error, sizes, n_boot, seed, _bounds("spectral_error")),
           "spectral_worst": centred_bootstrap_interval(worst, sizes, n_boot, seed, _bounds("spectral_worst")),
           "hf_energy_ratio": centred_bootstrap_interval(ratio, sizes, n_boot, seed, _bounds("hf_energy_ratio"))}
    if out["spectral_error"] is not None:
        assert math.isclose(out["spectral_error"]["estimate"], fid["mean_relative_error"], rel_tol=1e-6)
    spectrum = {"k": fid["k"].tolist(), "power": fid["power_generated"].tolist(),
                "power_data": fid["power_data"].tolist(),
                "relative_error": [None if not np.isfinite(v) else float(v) for v in fid["relative_error"]]}
    return {**out, "spectrum": spectrum}




# =========================================================================== core
def _mesh_points(fields: np.ndarray, representation: str, points: int, seed: int, stream: int):
    """Meshes, which have a surface, and ``(S, points, 3)`` points of those that do."""
    meshes = _meshes(fields, representation)
    has = np.array([_has_surface(m) for m in meshes], dtype=bool)
    return meshes, has, _surface_points(meshes, has, points, seed, stream)


def _reference(fields: np.ndarray, truncation: float, points: int, seed: int, device) -> dict:
    """Meshes, points and reference-to-reference Chamfer matrix of the reference shapes."""
    scaled = scale_sdf(fields, truncation)
    meshes, has, pts = _mesh_points(scaled, "sdf", points, seed, stream=0)
    ref_ref = metrics.pairwise_chamfer(pts, device=device) if len(pts) else np.zeros((0, 0))
    # The test shapes' own values: the target of "components", and the floor of the others.
    quality = metrics.mesh_quality([m for m, h in zip(meshes, has) if h])
    eikonal = metrics.eikonal_error(unscale_sdf(scaled, truncation)).reshape(-1)[has]
    share = quality["largest_piece_share"]
    own = {"eikonal": float(np.mean(eikonal)) if len(eikonal) else None,
           "watertight": float(np.mean(quality["watertight"])) if has.any() else None,
           "components": float(np.mean(quality["components"])) if has.any() else None,
           "largest_piece": float(np.median(share)) if has.any() else None,
           "whole": float(np.mean(share >= WHOLE_SHARE)) if has.any() else None}
    return {"scaled": scaled, "has_surface": has, "points": pts, "metrics": own,
            "ref_ref": ref_ref.cpu().numpy() if isinstance(ref_ref, torch.Tensor) else ref_ref}


def _per_sample(values: np.ndarray, has: np.ndarray, dtype=float) -> list:
    """Values of the samples with a surface spread back over all samples, None for the others."""
    out: list = [None] * len(has)
    for i, v in zip(np.flatnonzero(has), values):
        out[i] = dtype(v)
    return out


def evaluate_rows(rows: Sequence[RowSamples], reference_fields: np.ndarray, *, truncation: float, cutoff: float,
                  mask: str = "box", points: int = 2048, seed: int = 0, n_boot: int = 1000, device="cpu",
                  train_fields: np.ndarray | None = None, progress: bool = True) -> dict:
    """Every metric of every row against one class's reference shapes.

    Parameters
    ----------
    rows : the samples of each row (:class:`RowSamples`).
    reference_fields : (M, R, R, R) float32 raw signed distances (world units, positive
        inside), the test split as :func:`~paper_repro.data.load_split` returns it.
    truncation : the profile's ``data.truncation`` (generator field 1 = this distance).
    cutoff, mask : the low-pass split (``spectral.cutoff``, ``spectral.mask``).
    points : surface points per shape.
    seed : seed of the surface points and of the bootstrap.
    n_boot : bootstrap replicates.
    device : where the Chamfer matrices are computed (``"cpu"``: exact KD-trees).
    train_fields : (T, R, R, R) float32 raw signed distances of the training split, as
        ``reference_fields``; without them the novelty column (``nearest_train_cd``) is n/a.

    Returns
    -------
    dict with ``reference`` (``n_shapes``, ``n_empty``, ``n_points``, ``n_train`` and
    ``n_train_empty`` (training shapes meshed for the novelty, and how many had no surface)
    and ``metrics``: the test shapes' own Eikonal error, watertight fraction, mean components,
    median largest-piece share, fraction whole and median nearest-train CD), ``rows`` (row
    name -> ``kind``, ``n_samples``, ``n_empty``, ``metrics``: metric key -> ``{"estimate",
    "low", "high", "std", "n"}`` (plus ``"n_reference"`` for two-sample metrics) or None for
    n/a, in the order of :data:`~paper_repro.evaluation.report.METRICS`, ``notes``,
    ``per_sample`` (``empty``, ``eikonal``, ``largest_piece_share``, ``nearest_train_cd``,
    ``nearest_train_index``: index into ``train_fields``; None where a sample has no
    surface), ``spectrum`` (``k``, ``power``, ``power_data``, ``relative_error``)) and
    ``timings`` (seconds per step; ``novelty`` holds the training shapes' meshes and points
    and every nearest-train search).
    """
    timings = {"meshing": 0.0, "points": 0.0, "chamfer": 0.0, "bootstrap": 0.0, "spectral": 0.0, "other": 0.0,
               "novelty": 0.0}
    t0 = time.perf_counter()
    ref = _reference(np.asarray(reference_fields), truncation, points, seed, device)
    timings["reference"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    train_pts = np.zeros((0, points, 3), np.float32)
    train_has = np.zeros(0, dtype=bool)
    if train_fields is not None:
        _, train_has, train_pts = _mesh_points(scale_sdf(np.asarray(train_fields), truncation), "sdf", points, seed,
                                               _TRAIN_STREAM)
    train_rows = np.flatnonzero(train_has)  # the training shapes behind train_pts
    novelty = len(train_pts) > 0
    if novelty and len(ref["points"]):
        ref_nearest = metrics.nearest_training_chamfer(ref["points"], train_pts, device=device)[0]
        ref["metrics"]["nearest_train_cd"] = float(np.median(ref_nearest))
    else:
        ref["metrics"]["nearest_train_cd"] = None
    timings["novelty"] += time.perf_counter() - t0
    data_occupancy = np.where(np.asarray(reference_fields) > 0, 1.0, -1.0).astype(np.float32)
    out_rows: dict[str, dict] = {}
    for stream, row in enumerate(tqdm(rows, desc="rows", unit="row", disable=not progress, leave=False), start=1):
        fields = np.asarray(row.fields, dtype=np.float32)
        t = time.perf_counter()
        meshes = _meshes(fields, row.representation)
        has = np.array([_has_surface(m) for m in meshes], dtype=bool)
        timings["meshing"] += time.perf_counter() - t
        t = time.perf_counter()
        pts = _surface_points(meshes, has, points, seed, stream)
        timings["points"] += time.perf_counter() - t
        result: dict[str, Any] = {"kind": row.representation, "n_samples": len(fields), "n_empty": int((~has).sum()),
                                  "notes": [], "metrics": {}}
        m = result["metrics"]
        if len(pts) and len(ref["points"]):
            t = time.perf_counter()
            gen_ref = metrics.pairwise_chamfer(pts, ref["points"], device=device)
            gen_gen = metrics.pairwise_chamfer(pts, device=device)
            d = metrics.PointSetDistances(*(np.asarray(x.cpu().numpy() if isinstance(x, torch.Tensor) else x)
                                            for x in (gen_ref, gen_gen, ref["ref_ref"])))
            timings["chamfer"] += time.perf_counter() - t
            t = time.perf_counter()
            m.update(_set_intervals(d, n_boot, seed))
            timings["bootstrap"] += time.perf_counter() - t
        else:
            m.update({k: None for k in ("mmd_cd", "cov_cd", "one_nna_cd")})
            result["notes"].append("no point metrics: no " + ("sample" if len(ref["points"]) else "reference shape")
                                   + " has a surface")
        t = time.perf_counter()
        nearest = np.zeros(0)
        nearest_index = np.zeros(0, dtype=np.int64)
        if novelty and len(pts):
            nearest, nearest_index = metrics.nearest_training_chamfer(pts, train_pts, device=device)
            nearest_index = train_rows[nearest_index]
        m["nearest_train_cd"] = per_sample_interval(nearest, n_boot, seed, _bounds("nearest_train_cd"), np.median)
        timings["novelty"] += time.perf_counter() - t
        t = time.perf_counter()
        if row.representation == "voxel":
            occupancy = np.where(fields > VOXEL_THRESHOLD, 1.0, -1.0).astype(np.float32)
            spec = _spectral(occupancy, data_occupancy, cutoff, mask, n_boot, seed)
            result["notes"].append("spectral metrics: +-1 occupancy vs the test shapes' +-1 occupancy")
            eikonal = np.full(len(fields), np.nan)
        else:
            spec = _spectral(fields, ref["scaled"], cutoff, mask, n_boot, seed)
            eikonal = metrics.eikonal_error(unscale_sdf(fields, truncation)).reshape(-1)
            eikonal[~has] = np.nan
        result["spectrum"] = spec.pop("spectrum")
        m.update(spec)
        timings["spectral"] += time.perf_counter() - t
        t = time.perf_counter()
        m["eikonal"] = None if row.representation == "voxel" else per_sample_interval(eikonal, n_boot, seed, _bounds("eikonal"))
        quality = metrics.mesh_quality([mesh for mesh, h in zip(meshes, has) if h])
        share = quality["largest_piece_share"]
        m["watertight"] = per_sample_interval(quality["watertight"].astype(float), n_boot, seed, _bounds("watertight"))
        m["components"] = per_sample_interval(quality["components"].astype(float), n_boot, seed, _bounds("components"))
        m["largest_piece"] = per_sample_interval(share, n_boot, seed, _bounds("largest_piece"), np.median)
        m["whole"] = per_sample_interval((share >= WHOLE_SHARE).astype(float), n_boot, seed, _bounds("whole"))
        m["empty"] = per_sample_interval((~has).astype(float), n_boot, seed, _bounds("empty"))
        result["metrics"] = {metric.key: m[metric.key] for metric in METRICS}
        result["per_sample"] = {"empty": (~has).tolist(),
                                "eikonal": [None if not np.isfinite(v) else float(v) for v in eikonal],
                                "largest_piece_share": _per_sample(share, has),
                                "nearest_train_cd": _per_sample(nearest, has) if novelty else [None] * len(has),
                                "nearest_train_index": _per_sample(nearest_index, has, int) if novelty
                                else [None] * len(has)}
        timings["other"] += time.perf_counter() - t
        out_rows[row.name] = result
    reference = {"n_shapes": int(len(ref["has_surface"])), "n_empty": int((~ref["has_surface"]).sum()),
                 "n_points": int(len(ref["points"])), "n_train": 0 if train_fields is None else int(len(train_fields)),
                 "n_train_empty": int((~train_has).sum()), "metrics": ref["metrics"]}
    return {"reference": reference, "rows": out_rows, "timings": timings}


# =========================================================================== samples
def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _checkpoint_record(meta: dict, folder: Path, manifest_hash: str) -> dict:
    path = Path(meta["path"])
    return {"folder": paths.repo_relative(folder), "file": paths.repo_relative(path), "sha256": _sha256(path),
            "step": meta["step"],
            "git_rev": meta["git_rev"], "manifest_hash": meta["manifest_hash"],
            "trained_on_this_dataset": meta["manifest_hash"] == manifest_hash}


def sample_rows(profile: Profile, category: str, n: int, *, seed: int = 0, device="cpu", train: bool = False,
                progress: bool = True, dataset: Path | None = None) -> tuple[list[RowSamples], dict]:
    """The samples of every row of :data:`ROWS` for one class (models trained if needed).

    Parameters
    ----------
    profile : profile of the data and the models (:func:`~paper_repro.pretrained.ensure_trained`).
    category : the class.
    n : samples per row.
    seed : latent seed of every generator row; the ``"train split"`` draw uses ``[seed, 1]``.
    train : retrain instead of using shipped checkpoints (as ``ensure_trained``).
    dataset : the built dataset folder (default: :func:`~paper_repro.data.build.ensure_dataset`).

    Returns
    -------
    rows : list of :class:`RowSamples`, in the order of :data:`ROWS`.
    provenance : ``checkpoints`` (kind -> folder, file, sha256, step, git_rev, manifest
        hashes) and ``train_indices`` (rows of the train split drawn).
    """
    truncation = profile.data.truncation
    if dataset is None:
        dataset = ensure_dataset(profile, [category], progress=progress)
    manifest_hash = load_manifest(dataset, category)["manifest_hash"]
    train_fields = load_split(dataset, category, "train")
    rng = np.random.default_rng([seed, 1])
    idx = np.sort(rng.choice(len(train_fields), size=n, replace=n > len(train_fields)))
    folders = {k: ensure_trained(k, profile, category, train=train, progress=progress, device=device)
               for k in KINDS}
    sampler = Sampler.from_checkpoints(folders["lfg"], folders["hfg"], device=device, symmetry="none")
    voxel = VoxelSampler.from_checkpoint(folders["voxel"], device=device, symmetry="none")
    stages = sampler.sample(n, seed)
    voxels = voxel.sample(n, seed)
    rows = [
        RowSamples("train split", scale_sdf(np.asarray(train_fields[idx]), truncation)),
        RowSamples("voxel 3D-GAN", voxels.final, representation="voxel"),
        RowSamples("LFG raw", stages.raw),
        RowSamples("LFG low-pass", stages.low),
        RowSamples("LFG + HFG", stages.final),
        RowSamples("LFG + HFG + symmetry", symmetrize(stages.final, mode=DEFAULT_SYMMETRY)),
    ]
    assert tuple(r.name for r in rows) == ROWS
    metas = {**sampler.meta, **voxel.meta}
    provenance = {
        "checkpoints": {k: _checkpoint_record(metas[k], folders[k], manifest_hash) for k in folders},
        "train_indices": idx.tolist(),
        "train_with_replacement": bool(n > len(train_fields)),
        "spectral": {"cutoff": sampler.cutoff, "mask": sampler.mask},
    }
    return rows, provenance


# =========================================================================== evaluation
def _peak_memory(device) -> dict:
    rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    out = {"max_rss_mib": rss_kib / 1024.0}
    if tracemalloc.is_tracing():
        out["tracemalloc_peak_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
    if torch.device(device).type == "cuda":
        out["cuda_max_allocated_mib"] = torch.cuda.max_memory_allocated() / 2**20
    return out


def _check_classes(categories: Sequence[str]) -> None:
    # Membership, not only spelling: the evaluation needs shipped (or trainable) models of
    # each class, and those exist for the procedural classes only.
    unknown = [c for c in categories if c not in CATEGORIES]
    if unknown or not categories:
        raise EvaluationError(f"unknown classes {unknown} (known: {', '.join(CATEGORIES)})")


def evaluate(profile: Profile, categories: Sequence[str] = CATEGORIES, *, n: int | None = None, points: int = 2048,
             seed: int = 0, n_boot: int = 1000, device: str = "cpu", out_dir: str | os.PathLike | None = None,
             train: bool = False, progress: bool = True) -> dict:
    """Run the ablation for ``categories`` and write ``evaluation.json`` and ``evaluation.md``.

    Parameters
    ----------
    profile : the resolved profile of the dataset and the models
        (:func:`paper_repro.config.load_profile`; its name, ``"smoke"``, ``"cpu"`` or
        ``"paper"``, names the shipped checkpoints and the output folder).
    categories : classes, each in :data:`~paper_repro.config.CATEGORIES`.
    n : samples per row; default the number of test shapes of each class.
    points : surface points per shape (PointFlow: 2048).
    seed : seed of the latents, the train-split draw, the surface points and the bootstrap.
    n_boot : bootstrap replicates per interval.
    device : where the generators run and the Chamfer matrices are computed.
    out_dir : root of the outputs (files go to ``<out_dir>/<profile>/``); default
        :func:`paper_repro.paths.results_root`.
    train : retrain the models instead of loading shipped checkpoints.
    progress : progress bars.

    Returns
    -------
    dict, exactly what ``evaluation.json`` holds: ``settings``, ``git_revision``, ``rows``,
    ``metrics`` (key, label, better), ``classes`` (class -> ``dataset``, ``checkpoints``,
    ``reference``, ``rows``, ``comparisons``, ``timings``, ``memory``), ``timings``,
    ``memory`` and ``files``. See :mod:`paper_repro.evaluation` for what each number is.

    Raises
    ------
    EvaluationError
        For an unknown class, a non-positive ``n``, ``points`` or ``n_boot``, or an empty test
        split.
    """
    categories = list(categories)
    _check_classes(categories)
    if n is not None and n < 1:
        raise EvaluationError(f"n must be positive, got {n}")
    if points < 1 or n_boot < 1:
        raise EvaluationError(f"points and n_boot must be positive, got {points} and {n_boot}")
    start = time.perf_counter()
    profile_name = profile.name
    out_json = results_path(profile_name, out_dir)
    out_md = out_json.with_name(EVALUATION_MD)
    results: dict[str, Any] = {
        "format": "paper_repro.evaluation/1",
        "settings": {"profile": profile_name, "categories": categories, "n": n, "points": points, "seed": seed,
                     "n_boot": n_boot, "alpha": 0.05, "device": str(device), "train": train,
                     "mesh_settings": MESH_SETTINGS, "voxel_threshold": VOXEL_THRESHOLD,
                     "whole_share": WHOLE_SHARE,
                     "interval": "percentile bootstrap, shifted so the replicates' median is the estimate"},
        "profile": profile_to_dict(profile),
        "git_revision": git_revision(),
        "rows": list(ROWS),
        "metrics": [{"key": m.key, "label": m.label, "better": m.better, "scale": m.scale} for m in METRICS],
        "classes": {},
    }
    for category in categories:
        t_class = time.perf_counter()
        dataset = ensure_dataset(profile, [category], progress=progress)
        manifest = load_manifest(dataset, category)
        test = np.asarray(load_split(dataset, category, "test"))
        if len(test) == 0:
            raise EvaluationError(f"{category}: the test split of {dataset} is empty")
        n_class = len(test) if n is None else int(n)
        t = time.perf_counter()
        rows, provenance = sample_rows(profile, category, n_class, seed=seed, device=device, train=train,
                                       progress=progress, dataset=dataset)
        t_sampling = time.perf_counter() - t
        spectral = provenance.pop("spectral")
        evaluated = evaluate_rows(rows, test, truncation=profile.data.truncation, cutoff=spectral["cutoff"],
                                  mask=spectral["mask"], points=points, seed=seed, n_boot=n_boot, device=device,
                                  train_fields=np.asarray(load_split(dataset, category, "train")),
                                  progress=progress)
        entry = {
            "dataset": {"folder": paths.repo_relative(dataset), "manifest_hash": manifest["manifest_hash"],
                        "splits": manifest["splits"], "n_test": int(len(test))},
            **provenance,
            "n": n_class,
            "reference": evaluated["reference"],
            "rows": evaluated["rows"],
        }
        entry["comparisons"] = compare_rows(entry)
        entry["timings"] = {"sampling": t_sampling, **evaluated["timings"], "total": time.perf_counter() - t_class}
        entry["memory"] = _peak_memory(device)
        results["classes"][category] = entry
    results["timings"] = {"total": time.perf_counter() - start}
    results["memory"] = _peak_memory(device)
    results["files"] = {"json": str(out_json), "markdown": str(out_md)}
    atomic_write_json(out_json, results)
    atomic_write_text(out_md, evaluation_markdown(results))
    return results


def _stale(results: Mapping, train: bool) -> str | None:
    """Why a stored evaluation no longer describes the checkpoints it would use, or None."""
    profile = results["settings"]["profile"]
    for category, entry in results["classes"].items():
        for kind, rec in entry["checkpoints"].items():
            shipped = None if train else shipped_dir(profile, category, kind)
            if shipped is not None and paths.from_repo_relative(rec["folder"]).resolve() != shipped.resolve():
                return f"{category}/{kind}: a shipped checkpoint appeared at {shipped}"
            path = paths.from_repo_relative(rec["file"])
            if not path.is_file() or _sha256(path) != rec["sha256"]:
                return f"{category}/{kind}: {path} changed since the evaluation"
    return None


def load_or_evaluate(profile: Profile, categories: Sequence[str] = CATEGORIES, *, recompute: bool = False,
                     out_dir: str | os.PathLike | None = None, **kwargs) -> dict:
    """The stored ``evaluation.json`` when it matches the request, else :func:`evaluate`.

    It matches when its settings (classes, ``n``, ``points``, ``seed``, ``n_boot``, ``train``)
    are those asked for, its columns are today's :data:`~paper_repro.evaluation.report.METRICS`
    and every checkpoint it used is unchanged (same SHA-256, and no shipped checkpoint has
    appeared since). ``recompute=True`` always evaluates. Keyword arguments as
    :func:`evaluate`.
    """
    path = results_path(profile.name, out_dir)
    if not recompute and path.is_file():
        try:
            stored = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            stored = None
        wanted = {"categories": list(categories), "n": kwargs.get("n"), "points": kwargs.get("points", 2048),
                  "seed": kwargs.get("seed", 0), "n_boot": kwargs.get("n_boot", 1000),
                  "train": kwargs.get("train", False)}
        if stored is not None and all(stored["settings"].get(k) == v for k, v in wanted.items()):
            reason = _stale(stored, wanted["train"])
            if [m["key"] for m in stored.get("metrics", [])] != [m.key for m in METRICS]:
                reason = "the table's columns changed since the evaluation"
            if reason is None:
                return stored
            print(f"re-evaluating: {reason}")
    return evaluate(profile, categories, out_dir=out_dir, **kwargs)
