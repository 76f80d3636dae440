"""The ablation table (issue 6): every metric of :mod:`paper_repro.metrics`, for each model
variant, against the held-out test split, with bootstrap confidence intervals.

What is compared
----------------
For each class, the reference set is the **test split** of the profile's dataset. The rows
(:data:`ROWS`) each hold ``n`` samples (default: as many as there are test shapes), all drawn
with fixed seeds:

``"train split"``
    ``n`` training shapes drawn without replacement (seeded; with replacement only when the
    split is smaller than ``n``): real shapes that are not the references, the bound a
    generator can hope for.
``"voxel 3D-GAN"``
    The Wu et al. baseline (:class:`~paper_repro.sampling.VoxelSampler`, no symmetry), meshed
    as cubes by :func:`~paper_repro.mesh.voxels_to_mesh` (occupancy > 0.5): its true look.
``"LFG raw"``, ``"LFG low-pass"``, ``"LFG + HFG"``
    The stages ``raw``, ``low`` and ``final`` of one batch of
    :class:`~paper_repro.sampling.Sampler` with symmetry ``"none"``: the same latents in all
    three rows, so the rows differ only by the stage.
``"LFG + HFG + symmetry"``
    That batch's final fields made mirror-symmetric by ``symmetrize(final, mode="average")``.
    Since the sampler symmetrises every stage after the networks ran and the operator is
    linear, this equals the final stage of a sampler built with ``symmetry="average"`` on the
    same latents (up to float rounding), without running the networks twice.

Surfaces
    Reference shapes, training shapes and LFG/HFG samples are all meshed by
    :func:`~paper_repro.mesh.field_to_mesh` with :data:`MESH_SETTINGS` on their
    truncation-scaled fields (``clip(sdf / truncation, -1, 1)``, the generators' units), so
    both sides of every comparison pass through marching cubes and smoothing identically.

Metrics (:data:`METRICS`), each with a 95 % bootstrap interval
--------------------------------------------------------------
``mmd_cd``, ``cov_cd``, ``one_nna_cd``
    PointFlow's set metrics on ``points`` surface points per shape
    (:func:`~paper_repro.metrics.sample_surface_points`, seeded per shape). The three Chamfer
    matrices are computed once per row (the reference-to-reference one once per class) and
    :func:`~paper_repro.metrics.bootstrap_point_set_metrics` resamples them.
``spectral_error``
    Relative error of the radially averaged power per shell above the cutoff, averaged over
    the shells (:func:`~paper_repro.metrics.spectral_fidelity`), against the test fields.
    Bootstrap: generated and test fields resampled independently, on per-sample spectra.
``hf_energy_ratio``
    Mean high-pass energy of the row over the data's (the same function; 1 is ideal, below 1
    smoother than the data, above 1 noisier).
``eikonal``
    Mean ``| |grad f| - 1 |`` within two voxels of the surface
    (:func:`~paper_repro.metrics.eikonal_error`) after mapping the field back to world
    distances (:func:`~paper_repro.geometry.unscale_sdf`); bootstrap over samples.
``watertight``, ``components``
    :func:`~paper_repro.metrics.mesh_quality` over the samples with a surface; bootstrap over
    samples. Fewer components is not always better: thin parts of real shapes break apart at
    a coarse grid, so the target is the test shapes' own mean (reported with them).
``empty``
    Fraction of the ``n`` samples whose mesh has no surface; bootstrap over samples.

Decisions
---------
Samples without surface
    A sample whose field has no zero crossing (or whose mesh has no area) is counted in
    ``empty`` and **left out** of the point metrics, the Eikonal error and the mesh quality,
    never zero-filled; the row's point metrics are then over fewer samples (which by itself
    raises MMD and lowers COV). Reference shapes without surface at this resolution (parts
    thinner than a voxel) are left out of the reference point set and counted in the JSON.
The voxel baseline's spectrum
    The baseline does not produce a distance field, so comparing its spectrum with the data's
    SDF would measure the representation, not the model. Its spectral metrics compare its
    occupancy as a +-1 field (``2 [o > 0.5] - 1``, what its cubes show) with the test shapes'
    occupancy in the same form (``2 [sdf > 0] - 1``); the table marks these values with a
    dagger: they are comparable across classes, not with the other rows. Its Eikonal error is
    n/a (no distance field).
Intervals
    Every interval is a percentile bootstrap interval (``n_boot`` replicates, seed ``seed``,
    the same resamples for every row) **shifted so that the replicates' median sits on the
    estimate**: resamples with repeated shapes bias MMD up and COV down
    (:func:`~paper_repro.metrics.bootstrap_point_set_metrics`), and the absolute value in the
    spectral error biases it up, so an unshifted interval can miss its own estimate. The
    width is the bootstrap's spread; for plain means the shift is negligible. Fractions are
    clipped to [0, 1].
What the numbers say
    :func:`compare_rows` calls LFG + HFG better or worse than raw and low-pass LFG on a metric
    only where the two 95 % intervals do not overlap (for 1-NNA: the intervals of the
    distance to 50 %, for components: to the test shapes' mean); otherwise "no clear difference (CIs overlap)". Non-overlap is a
    conservative test; overlap does not show that two rows are equal. Intervals resting on
    fewer than :data:`MIN_SAMPLES` samples or references are not judged at all.

Outputs
-------
``<out>/<profile>/evaluation.json`` (the dict :func:`evaluate` returns: settings, git revision,
dataset and checkpoint provenance, timings, peak memory, every interval, spectra) and
``evaluation.md`` (:func:`evaluation_markdown`), both written atomically. ``<out>`` defaults to
:func:`paper_repro.paths.results_root`.

Example
-------
>>> results = evaluate("cpu", ["chair"], n_boot=200)        # doctest: +SKIP
>>> ci = results["classes"]["chair"]["rows"]["LFG + HFG"]["metrics"]["one_nna_cd"]  # doctest: +SKIP
>>> sorted(ci)                                                # doctest: +SKIP
['estimate', 'high', 'low', 'n', 'n_reference', 'std']
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import resource
import sys
import time
import tracemalloc
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import torch
from tqdm.auto import tqdm

from . import metrics, paths
from .config import CATEGORIES, ConfigError, load_profile, profile_to_dict
from .data.build import ensure_dataset, load_manifest, load_split
from .geometry import scale_sdf, unscale_sdf
from .io import atomic_write_json, atomic_write_text
from .mesh import field_to_mesh, voxels_to_mesh
from .paths import results_path
from .provenance import git_revision
from .pretrained import ensure_trained, shipped_dir
from .sampling import Sampler, VoxelSampler, symmetrize

__all__ = [
    "ROWS",
    "OURS",
    "ABLATED",
    "METRICS",
    "Metric",
    "MESH_SETTINGS",
    "VOXEL_THRESHOLD",
    "MIN_SAMPLES",
    "RowSamples",
    "sample_rows",
    "evaluate_rows",
    "compare_rows",
    "evaluate",
    "load_or_evaluate",
    "evaluation_markdown",
    "add_arguments",
    "run_cli",
]

#: The rows of the table, in order.
ROWS = ("train split", "voxel 3D-GAN", "LFG raw", "LFG low-pass", "LFG + HFG", "LFG + HFG + symmetry")
#: The row the ablation is about, and the rows it is compared with in "what the numbers say".
OURS = "LFG + HFG"
ABLATED = ("LFG raw", "LFG low-pass")

#: :func:`~paper_repro.mesh.field_to_mesh` settings for every SDF surface (references too).
MESH_SETTINGS = {"level": 0.0, "smooth": "taubin", "smooth_steps": 5, "components": "all", "close_boundary": True}
#: Occupancy above which a voxel baseline cell is filled (as :func:`~paper_repro.mesh.voxels_to_mesh`).
VOXEL_THRESHOLD = 0.5

#: Fewest samples (and references) behind both intervals for :func:`compare_rows` to judge.
MIN_SAMPLES = 5


@dataclass(frozen=True)
class Metric:
    """One column of the table.

    ``better`` is ``"lower"``, ``"higher"``, ``"reference"`` (closest to the test shapes' own
    value is best) or a target value (``0.5`` for 1-NNA, ``1.0`` for the energy ratio); ``scale`` multiplies the values shown in the table only.
    ``bounds`` clip the interval (fractions stay in [0, 1]).
    """

    key: str
    label: str
    better: str | float
    scale: float = 1.0
    bounds: tuple[float, float] = (-math.inf, math.inf)

    @property
    def header(self) -> str:
        """Column title: label, display scale, and which way is better (``→0.5``: target)."""
        arrow = self.better if isinstance(self.better, str) else f"→{self.better:g}"
        arrow = {"lower": "↓", "higher": "↑", "reference": "→test"}.get(arrow, arrow)
        scale = f" (×{self.scale:g})" if self.scale != 1.0 else ""
        return f"{self.label}{scale} {arrow}"


_UNIT = (0.0, 1.0)

#: The columns, in order.
METRICS = (
    Metric("mmd_cd", "MMD-CD", "lower", scale=1e3, bounds=(0.0, math.inf)),
    Metric("cov_cd", "COV-CD", "higher", bounds=_UNIT),
    Metric("one_nna_cd", "1-NNA-CD", 0.5, bounds=_UNIT),
    Metric("spectral_error", "spectral error", "lower", bounds=(0.0, math.inf)),
    Metric("hf_energy_ratio", "HF energy ratio", 1.0, bounds=(0.0, math.inf)),
    Metric("eikonal", "Eikonal error", "lower", bounds=(0.0, math.inf)),
    Metric("watertight", "watertight", "higher", bounds=_UNIT),
    Metric("components", "components", "reference", bounds=(0.0, math.inf)),
    Metric("empty", "no surface", "lower", bounds=_UNIT),
)
_METRIC = {m.key: m for m in METRICS}


@dataclass(frozen=True)
class RowSamples:
    """The samples of one row.

    Attributes
    ----------
    name : row label, e.g. ``"LFG + HFG"``.
    fields : (N, R, R, R) float32. ``kind="sdf"``: truncation-scaled SDF in [-1, 1], positive
        inside (generator units); ``kind="voxel"``: occupancy in [0, 1].
    kind : ``"sdf"`` or ``"voxel"``.
    """

    name: str
    fields: np.ndarray
    kind: str = "sdf"


# =========================================================================== intervals
def _interval(statistic: Callable[..., float], sizes: Sequence[int], n_boot: int, seed: int,
              metric: Metric, alpha: float = 0.05) -> dict | None:
    """A median-centred percentile interval of ``statistic`` (see the module docstring).

    ``statistic(*indices)`` is evaluated by :func:`paper_repro.metrics.bootstrap_ci`; its
    replicates are recorded here so that their median is known.
    """
    values: list[float] = []

    def record(*idx):
        v = float(statistic(*idx))
        values.append(v)
        return v

    if not math.isfinite(float(statistic(*(np.arange(s) for s in sizes)))):
        return None  # e.g. no resolved band: n/a rather than a NaN interval
    ci = metrics.bootstrap_ci(record, sizes, n_boot=n_boot, seed=seed, alpha=alpha)
    reps = np.asarray(values[1:])  # the first call is the estimate
    return _centred(ci.estimate, ci.low, ci.high, ci.std, float(np.median(reps)), metric, sizes)


def _centred(estimate: float, low: float, high: float, std: float, median: float, metric: Metric,
             sizes: Sequence[int]) -> dict:
    shift = estimate - median
    lo, hi = metric.bounds
    out = {
        "estimate": float(estimate),
        "low": float(min(max(low + shift, lo), estimate)),
        "high": float(max(min(high + shift, hi), estimate)),
        "std": float(std),
        "n": int(sizes[0]),
    }
    if len(sizes) > 1:
        out["n_reference"] = int(sizes[1])
    return out


def _mean_interval(values: np.ndarray, n_boot: int, seed: int, metric: Metric) -> dict | None:
    """Interval of the mean of per-sample ``values`` (finite entries only); None if none."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if len(values) == 0:
        return None
    return _interval(lambda idx: values[idx].mean(), (len(values),), n_boot, seed, metric)


def _set_intervals(distances: metrics.PointSetDistances, n_boot: int, seed: int) -> dict[str, dict]:
    """MMD, COV and 1-NNA intervals from the library's bootstrap, median-centred.

    The median comes from a second pass with ``alpha=1`` (quantile 0.5 at both ends) over the
    same resamples (same seed).
    """
    cis = metrics.bootstrap_point_set_metrics(distances, n_boot=n_boot, seed=seed)
    medians = metrics.bootstrap_point_set_metrics(distances, n_boot=n_boot, seed=seed, alpha=1.0)
    sizes = distances.gen_ref.shape
    return {k: _centred(ci.estimate, ci.low, ci.high, ci.std, medians[k].low, _METRIC[k], sizes)
            for k, ci in cis.items()}


# =========================================================================== surfaces
def _meshes(fields: np.ndarray, kind: str) -> list:
    """One mesh per field; an empty one (``metadata["empty"]``) where there is no surface."""
    if kind == "voxel":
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
    from .spectral import radial_power_spectrum

    per = [radial_power_spectrum(f) for f in fields]
    return per[0][0], np.stack([p for _, p in per])


def _spectral(fields: np.ndarray, data: np.ndarray, cutoff: float, mask: str, n_boot: int, seed: int) -> dict:
    """Spectral error and energy ratio with intervals, and the mean spectra for the figures.

    The estimate is :func:`paper_repro.metrics.spectral_fidelity`'s; the bootstrap resamples
    per-sample spectra (the batch spectrum is the mean of them), which is the same statistic.
    """
    from .spectral import band_energy

    fid = metrics.spectral_fidelity(fields, data, cutoff, mask)
    k, p_gen = _radial_spectra(fields)
    _, p_data = _radial_spectra(data)
    band = k > cutoff
    resolved = p_data.mean(0)[band] > 1e-12 * p_data.mean(0).max(initial=0.0)
    e_gen = band_energy(fields, cutoff, mask)[1].reshape(-1)
    e_data = band_energy(data, cutoff, mask)[1].reshape(-1)

    def error(g, d):
        pg, pd = p_gen[g].mean(0)[band][resolved], p_data[d].mean(0)[band][resolved]
        return np.mean(np.abs(pg - pd) / pd) if len(pd) else math.nan

    def ratio(g, d):
        return e_gen[g].mean() / e_data[d].mean() if e_data[d].mean() > 0 else math.nan

    sizes = (len(fields), len(data))
    out = {"spectral_error": _interval(error, sizes, n_boot, seed, _METRIC["spectral_error"]),
           "hf_energy_ratio": _interval(ratio, sizes, n_boot, seed, _METRIC["hf_energy_ratio"])}
    if out["spectral_error"] is not None:
        assert math.isclose(out["spectral_error"]["estimate"], fid["mean_relative_error"], rel_tol=1e-6)
    spectrum = {"k": fid["k"].tolist(), "power": fid["power_generated"].tolist(),
                "power_data": fid["power_data"].tolist(),
                "relative_error": [None if not np.isfinite(v) else float(v) for v in fid["relative_error"]]}
    return {**out, "spectrum": spectrum}


# =========================================================================== core
def _reference(fields: np.ndarray, truncation: float, points: int, seed: int, device) -> dict:
    """Meshes, points and reference-to-reference Chamfer matrix of the reference shapes."""
    scaled = scale_sdf(fields, truncation)
    meshes = _meshes(scaled, "sdf")
    has = np.array([_has_surface(m) for m in meshes], dtype=bool)
    pts = _surface_points(meshes, has, points, seed, stream=0)
    ref_ref = metrics.pairwise_chamfer(pts, device=device) if len(pts) else np.zeros((0, 0))
    # The test shapes' own values: the target of "components", and the floor of the others.
    quality = metrics.mesh_quality([m for m, h in zip(meshes, has) if h])
    eikonal = metrics.eikonal_error(unscale_sdf(scaled, truncation)).reshape(-1)[has]
    own = {"eikonal": float(np.mean(eikonal)) if len(eikonal) else None,
           "watertight": float(np.mean(quality["watertight"])) if has.any() else None,
           "components": float(np.mean(quality["components"])) if has.any() else None}
    return {"scaled": scaled, "has_surface": has, "points": pts, "metrics": own,
            "ref_ref": ref_ref.cpu().numpy() if isinstance(ref_ref, torch.Tensor) else ref_ref}


def evaluate_rows(rows: Sequence[RowSamples], reference_fields: np.ndarray, *, truncation: float, cutoff: float,
                  mask: str = "box", points: int = 2048, seed: int = 0, n_boot: int = 1000, device="cpu",
                  progress: bool = True) -> dict:
    """Every metric of every row against one class's reference shapes.

    Parameters
    ----------
    rows : the samples of each row (:class:`RowSamples`).
    reference_fields : (M, R, R, R) float32 raw signed distances (world units, positive
        inside), the test split as :func:`~paper_repro.data.build.load_split` returns it.
    truncation : the profile's ``data.truncation`` (generator field 1 = this distance).
    cutoff, mask : the low-pass split (``spectral.cutoff``, ``spectral.mask``).
    points : surface points per shape.
    seed : seed of the surface points and of the bootstrap.
    n_boot : bootstrap replicates.
    device : where the Chamfer matrices are computed (``"cpu"``: exact KD-trees).

    Returns
    -------
    dict with ``reference`` (``n_shapes``, ``n_empty``, ``n_points`` and ``metrics``: the
    test shapes' own Eikonal error, watertight fraction and mean components), ``rows`` (row
    name -> ``kind``, ``n_samples``, ``n_empty``, ``metrics``: metric key -> ``{"estimate",
    "low", "high", "std", "n"}`` (plus ``"n_reference"`` for two-sample metrics) or None for
    n/a, ``notes``, ``per_sample`` (``empty``, ``eikonal``), ``spectrum`` (``k``, ``power``,
    ``power_data``, ``relative_error``)) and ``timings`` (seconds per step).
    """
    timings = {"meshing": 0.0, "points": 0.0, "chamfer": 0.0, "bootstrap": 0.0, "spectral": 0.0, "other": 0.0}
    t0 = time.perf_counter()
    ref = _reference(np.asarray(reference_fields), truncation, points, seed, device)
    timings["reference"] = time.perf_counter() - t0
    data_occupancy = np.where(np.asarray(reference_fields) > 0, 1.0, -1.0).astype(np.float32)
    out_rows: dict[str, dict] = {}
    for stream, row in enumerate(tqdm(rows, desc="rows", unit="row", disable=not progress, leave=False), start=1):
        fields = np.asarray(row.fields, dtype=np.float32)
        t = time.perf_counter()
        meshes = _meshes(fields, row.kind)
        has = np.array([_has_surface(m) for m in meshes], dtype=bool)
        timings["meshing"] += time.perf_counter() - t
        t = time.perf_counter()
        pts = _surface_points(meshes, has, points, seed, stream)
        timings["points"] += time.perf_counter() - t
        result: dict[str, Any] = {"kind": row.kind, "n_samples": len(fields), "n_empty": int((~has).sum()),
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
        if row.kind == "voxel":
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
        m["eikonal"] = None if row.kind == "voxel" else _mean_interval(eikonal, n_boot, seed, _METRIC["eikonal"])
        quality = metrics.mesh_quality([mesh for mesh, h in zip(meshes, has) if h])
        m["watertight"] = _mean_interval(quality["watertight"].astype(float), n_boot, seed, _METRIC["watertight"])
        m["components"] = _mean_interval(quality["components"].astype(float), n_boot, seed, _METRIC["components"])
        m["empty"] = _mean_interval((~has).astype(float), n_boot, seed, _METRIC["empty"])
        result["per_sample"] = {"empty": (~has).tolist(),
                                "eikonal": [None if not np.isfinite(v) else float(v) for v in eikonal]}
        timings["other"] += time.perf_counter() - t
        out_rows[row.name] = result
    reference = {"n_shapes": int(len(ref["has_surface"])), "n_empty": int((~ref["has_surface"]).sum()),
                 "n_points": int(len(ref["points"])), "metrics": ref["metrics"]}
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


def sample_rows(profile_name: str, category: str, n: int, *, seed: int = 0, device="cpu", train: bool = False,
                progress: bool = True, dataset: Path | None = None) -> tuple[list[RowSamples], dict]:
    """The samples of every row of :data:`ROWS` for one class (models trained if needed).

    Parameters
    ----------
    profile_name : profile of the models (:func:`~paper_repro.pretrained.ensure_trained`).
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
    profile = load_profile(profile_name)
    truncation = profile.data.truncation
    if dataset is None:
        dataset = ensure_dataset(profile, [category], progress=progress)
    manifest_hash = load_manifest(dataset, category)["manifest_hash"]
    train_fields = load_split(dataset, category, "train")
    rng = np.random.default_rng([seed, 1])
    idx = np.sort(rng.choice(len(train_fields), size=n, replace=n > len(train_fields)))
    folders = {k: ensure_trained(k, profile_name, category, train=train, progress=progress, device=device)
               for k in ("lfg", "hfg", "voxel")}
    sampler = Sampler.from_checkpoints(folders["lfg"], folders["hfg"], device=device, symmetry="none")
    voxel = VoxelSampler.from_checkpoint(folders["voxel"], device=device, symmetry="none")
    stages = sampler.sample(n, seed)
    voxels = voxel.sample(n, seed)
    rows = [
        RowSamples("train split", scale_sdf(np.asarray(train_fields[idx]), truncation)),
        RowSamples("voxel 3D-GAN", voxels.final, kind="voxel"),
        RowSamples("LFG raw", stages.raw),
        RowSamples("LFG low-pass", stages.low),
        RowSamples("LFG + HFG", stages.final),
        RowSamples("LFG + HFG + symmetry", symmetrize(stages.final, mode="average")),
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


# =========================================================================== comparison
def _distance_to(ci: dict, target: float) -> tuple[float, float]:
    """The interval of ``|x - target|`` for ``x`` in ``[low, high]``."""
    lo, hi = ci["low"] - target, ci["high"] - target
    near = 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))
    return near, max(abs(lo), abs(hi))


def _verdict(ours: dict | None, other: dict | None, metric: Metric, reference: float | None = None) -> str:
    target = reference if metric.better == "reference" else metric.better
    if ours is None or other is None or target is None:
        return "n/a"
    counts = [ci.get(k, MIN_SAMPLES) for ci in (ours, other) for k in ("n", "n_reference")]
    if min(counts) < MIN_SAMPLES:
        return "too few samples"
    if target in ("lower", "higher"):
        a, b = (ours["low"], ours["high"]), (other["low"], other["high"])
        sign = 1 if target == "lower" else -1
    else:  # closer to the target is better
        a, b = _distance_to(ours, float(target)), _distance_to(other, float(target))
        sign = 1
    if a[1] < b[0]:
        return "better" if sign == 1 else "worse"
    if a[0] > b[1]:
        return "worse" if sign == 1 else "better"
    return "no clear difference (CIs overlap)"


def compare_rows(class_result: Mapping, ours: str = OURS, against: Sequence[str] = ABLATED) -> list[dict]:
    """What the intervals support: ``ours`` against each row of ``against``, per metric.

    Returns
    -------
    list of ``{"ours", "other", "better": [labels], "worse": [...], "no clear difference":
    [...], "too few samples": [...], "n/a": [...]}``, one per row of ``against``. A metric is
    judged only when both intervals rest on at least :data:`MIN_SAMPLES` samples (and
    references): a bootstrap of one or two shapes has no spread to speak of.
    """
    rows = class_result["rows"]
    out = []
    for other in against:
        groups: dict[str, list[str]] = {"better": [], "worse": [], "no clear difference": [], "too few samples": [],
                                        "n/a": []}
        for metric in METRICS:
            v = _verdict(rows[ours]["metrics"].get(metric.key), rows[other]["metrics"].get(metric.key), metric,
                         class_result["reference"]["metrics"].get(metric.key))
            groups["no clear difference" if v.startswith("no clear") else v].append(metric.label)
        out.append({"ours": ours, "other": other, **groups})
    return out


# =========================================================================== evaluation
def _peak_memory(device) -> dict:
    rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    out = {"max_rss_mib": rss_kib / 1024.0}
    if tracemalloc.is_tracing():
        out["tracemalloc_peak_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
    if torch.device(device).type == "cuda":
        out["cuda_max_allocated_mib"] = torch.cuda.max_memory_allocated() / 2**20
    return out


def evaluate(profile_name: str, categories: Sequence[str] = CATEGORIES, *, n: int | None = None, points: int = 2048,
             seed: int = 0, n_boot: int = 1000, device: str = "cpu", out_dir: str | os.PathLike | None = None,
             train: bool = False, progress: bool = True) -> dict:
    """Run the ablation for ``categories`` and write ``evaluation.json`` and ``evaluation.md``.

    Parameters
    ----------
    profile_name : ``"smoke"``, ``"cpu"`` or ``"paper"``: the dataset and the models.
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
    ``memory`` and ``files``. See the module docstring for what each number is.
    """
    categories = list(categories)
    unknown = [c for c in categories if c not in CATEGORIES]
    if unknown or not categories:
        raise ValueError(f"unknown classes {unknown} (known: {', '.join(CATEGORIES)})")
    if n is not None and n < 1:
        raise ValueError(f"n must be positive, got {n}")
    if points < 1 or n_boot < 1:
        raise ValueError(f"points and n_boot must be positive, got {points} and {n_boot}")
    start = time.perf_counter()
    profile = load_profile(profile_name)
    out_json = results_path(profile_name, out_dir)
    results: dict[str, Any] = {
        "format": "paper_repro.evaluation/1",
        "settings": {"profile": profile_name, "categories": categories, "n": n, "points": points, "seed": seed,
                     "n_boot": n_boot, "alpha": 0.05, "device": str(device), "train": train,
                     "mesh_settings": MESH_SETTINGS, "voxel_threshold": VOXEL_THRESHOLD,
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
            raise ValueError(f"{category}: the test split of {dataset} is empty")
        n_class = len(test) if n is None else int(n)
        t = time.perf_counter()
        rows, provenance = sample_rows(profile_name, category, n_class, seed=seed, device=device, train=train,
                                       progress=progress, dataset=dataset)
        t_sampling = time.perf_counter() - t
        spectral = provenance.pop("spectral")
        evaluated = evaluate_rows(rows, test, truncation=profile.data.truncation, cutoff=spectral["cutoff"],
                                  mask=spectral["mask"], points=points, seed=seed, n_boot=n_boot, device=device,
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
    results["files"] = {"json": str(out_json), "markdown": str(out_json.with_name("evaluation.md"))}
    atomic_write_json(out_json, results)
    atomic_write_text(out_json.with_name("evaluation.md"), evaluation_markdown(results))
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


def load_or_evaluate(profile_name: str, categories: Sequence[str] = CATEGORIES, *, recompute: bool = False,
                     out_dir: str | os.PathLike | None = None, **kwargs) -> dict:
    """The stored ``evaluation.json`` when it matches the request, else :func:`evaluate`.

    It matches when its settings (classes, ``n``, ``points``, ``seed``, ``n_boot``, ``train``)
    are those asked for and every checkpoint it used is unchanged (same SHA-256, and no shipped
    checkpoint has appeared since). ``recompute=True`` always evaluates. Keyword arguments as
    :func:`evaluate`.
    """
    path = results_path(profile_name, out_dir)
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
            if reason is None:
                return stored
            print(f"re-evaluating: {reason}")
    return evaluate(profile_name, categories, out_dir=out_dir, **kwargs)


# =========================================================================== markdown
def _fmt(x: float) -> str:
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    return f"{x:.3g}" if 1e-3 <= abs(x) < 1e4 else f"{x:.2e}"


def _cell(ci: dict | None, metric: Metric, dagger: bool = False) -> str:
    if ci is None:
        return "n/a"
    s = metric.scale
    mark = "†" if dagger else ""
    return f"{_fmt(ci['estimate'] * s)}{mark} [{_fmt(ci['low'] * s)}, {_fmt(ci['high'] * s)}]"


def evaluation_markdown(results: Mapping) -> str:
    """The Markdown report of :func:`evaluate`'s results: one table per class, then what the
    intervals support."""
    st = results["settings"]
    lines = [
        f"# Ablation at the `{st['profile']}` profile",
        "",
        f"Reference: the test split of the procedural data; {st['points']} surface points per shape; "
        f"95 % bootstrap intervals from {st['n_boot']} replicates (estimate [low, high]); seed {st['seed']}; "
        f"git {results['git_revision']}. Rows other than the voxel baseline are meshed by marching cubes "
        "with the same settings as the references. Samples without surface are counted under *no surface* "
        "and left out of the other columns.",
        "",
    ]
    header = "| row | " + " | ".join(m.header for m in METRICS) + " |"
    for category in st["categories"]:  # lists keep the order; the JSON file sorts mapping keys
        entry = results["classes"][category]
        ref = entry["reference"]
        lines += [f"## {category}", "",
                  f"Test shapes: {ref['n_shapes']} ({ref['n_empty']} without surface at this resolution, left "
                  f"out of the point metrics); samples per row: {entry['n']}. The test shapes' own values: "
                  + ", ".join(f"{m.label} {'n/a' if ref['metrics'][m.key] is None else _fmt(ref['metrics'][m.key])}"
                              for m in METRICS if m.key in ref["metrics"]) + ".", "",
                  header, "|" + "---|" * (len(METRICS) + 1)]
        for name in results["rows"]:
            row = entry["rows"][name]
            voxel = row["kind"] == "voxel"
            cells = [_cell(row["metrics"].get(m.key), m, dagger=voxel and m.key in ("spectral_error", "hf_energy_ratio"))
                     for m in METRICS]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines += ["", "† the voxel baseline's spectrum is its ±1 occupancy against the test shapes' ±1 occupancy: "
                  "not comparable with the SDF rows.", "", f"### What the numbers say ({category})", ""]
        for c in entry["comparisons"]:
            parts = [f"**better**: {', '.join(c['better']) or 'none'}",
                     f"**worse**: {', '.join(c['worse']) or 'none'}",
                     f"no clear difference (CIs overlap): {', '.join(c['no clear difference']) or 'none'}"]
            if c["too few samples"]:
                parts.append(f"too few samples to tell (< {MIN_SAMPLES}): {', '.join(c['too few samples'])}")
            if c["n/a"]:
                parts.append(f"n/a: {', '.join(c['n/a'])}")
            lines.append(f"- {c['ours']} vs {c['other']}: " + "; ".join(parts) + ".")
        lines.append("")
    lines += ["Better or worse is claimed only where the two 95 % intervals do not overlap (for 1-NNA-CD, the "
              "intervals of the distance to 50 %); overlapping intervals do not show that two rows are equal. "
              "The numbers describe procedural shapes at this profile's resolution and a small test split; they "
              "say nothing about ShapeNet at 64^3.", ""]
    return "\n".join(lines)


# =========================================================================== command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``paper-repro evaluate --profile cpu --out results/ [--classes ...] [--n N] [--seed S] [--boot B]``."""
    parser.add_argument("--profile", default="cpu", help="profile of the data and models (default: cpu)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output root; files go to OUT/<profile>/ (default: results/, smoke: build/results/)")
    parser.add_argument("--classes", default=",".join(CATEGORIES), help="comma-separated classes (default: all)")
    parser.add_argument("--n", type=int, default=None, help="samples per row (default: the test split's size)")
    parser.add_argument("--seed", type=int, default=0, help="seed of latents, points and bootstrap (default 0)")
    parser.add_argument("--boot", type=int, default=1000, help="bootstrap replicates (default 1000)")
    parser.add_argument("--points", type=int, default=2048, help="surface points per shape (default 2048)")
    parser.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument("--train", action="store_true", help="retrain the models instead of using shipped ones")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run_cli(args: argparse.Namespace) -> int:
    """Run ``paper-repro evaluate``; 0 on success, 2 on bad arguments."""
    classes = [c.strip() for c in args.classes.split(",") if c.strip()]
    try:
        results = evaluate(args.profile, classes, n=args.n, points=args.points, seed=args.seed, n_boot=args.boot,
                           device=args.device, out_dir=args.out, train=args.train, progress=not args.no_progress)
    except (ValueError, ConfigError, FileNotFoundError) as exc:
        print(f"paper-repro evaluate: error: {exc}", file=sys.stderr)
        return 2
    for category, entry in results["classes"].items():
        print(f"{category}: {entry['n']} samples per row, {entry['timings']['total']:.1f} s")
    print(f"wrote {results['files']['json']} and {results['files']['markdown']} "
          f"in {results['timings']['total']:.1f} s")
    return 0
