"""Every metric of every row against one class's reference shapes: :func:`evaluate_rows`.

The rows are :class:`~paper_repro.evaluation.rows.RowSamples`; the result is a
:class:`~paper_repro.evaluation.records.RowsResult`. What each column is, and the decisions
behind them (samples without surface, the voxel baseline's spectrum, the intervals), are in
:mod:`paper_repro.evaluation`'s docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from tqdm.auto import tqdm

from .. import metrics
from ..geometry import scale_sdf, unscale_sdf
from ..mesh import field_to_mesh, voxels_to_mesh
from ..metrics import centred_bootstrap_interval, centred_interval, per_sample_interval
from ..spectral import band_energy, radial_power_spectrum
from ..timing import Timings
from .records import Interval, PerSample, ReferenceResult, RowResult, RowsResult, Spectrum
from .report import METRIC_BY_KEY, METRICS, WHOLE_SHARE
from .rows import RowSamples

__all__ = ["MESH_SETTINGS", "VOXEL_THRESHOLD", "evaluate_rows"]

#: :func:`~paper_repro.mesh.field_to_mesh` settings for every SDF surface (references too).
MESH_SETTINGS = {"level": 0.0, "smooth": "taubin", "smooth_steps": 5, "components": "all", "close_boundary": True}
#: Occupancy above which a voxel baseline cell is filled (as :func:`~paper_repro.mesh.voxels_to_mesh`).
VOXEL_THRESHOLD = 0.5

# Surface-point stream of the training shapes (novelty): after the reference's 0 and every
# row's 1, 2, ..., so their points never repeat another set's.
_TRAIN_STREAM = 10_000

#: The steps :func:`evaluate_rows` times, in report order.
_STEPS = ("meshing", "points", "chamfer", "bootstrap", "spectral", "other", "novelty", "reference")


def _bounds(key: str) -> tuple[float, float]:
    return METRIC_BY_KEY[key].bounds


# =========================================================================== intervals
def _set_intervals(distances: metrics.PointSetDistances, n_boot: int, seed: int) -> dict[str, dict]:
    """MMD, COV and 1-NNA intervals from the library's bootstrap (:data:`~paper_repro.metrics.stats.METHOD`)."""
    cis = metrics.bootstrap_point_set_metrics(distances, n_boot=n_boot, seed=seed)
    sizes = distances.gen_ref.shape
    return {k: centred_interval(ci.estimate, ci.low, ci.high, ci.std, sizes, _bounds(k)) for k, ci in cis.items()}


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


def _spectral(fields: np.ndarray, data: np.ndarray, cutoff: float, mask: str, n_boot: int,
              seed: int) -> tuple[dict[str, dict | None], Spectrum]:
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
    spectrum = Spectrum(k=tuple(fid["k"].tolist()), power=tuple(fid["power_generated"].tolist()),
                        power_data=tuple(fid["power_data"].tolist()),
                        relative_error=tuple(None if not np.isfinite(v) else float(v) for v in fid["relative_error"]))
    return out, spectrum

# =========================================================================== core
def _mesh_points(fields: np.ndarray, representation: str, points: int, seed: int, stream: int):
    """Meshes, which have a surface, and ``(S, points, 3)`` points of those that do."""
    meshes = _meshes(fields, representation)
    has = np.array([_has_surface(m) for m in meshes], dtype=bool)
    return meshes, has, _surface_points(meshes, has, points, seed, stream)


@dataclass(frozen=True)
class _Reference:
    """The reference shapes of a class, prepared once: truncation-scaled fields (M, R, R, R),
    which have a surface (M,), their points (S, points, 3), the reference-to-reference Chamfer
    matrix (S, S) and their own metric values."""

    scaled: np.ndarray
    has_surface: np.ndarray
    points: np.ndarray
    ref_ref: np.ndarray
    metrics: dict[str, float | None]


def _reference(fields: np.ndarray, truncation: float, points: int, seed: int, device) -> _Reference:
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
    return _Reference(scaled, has, pts, _host(ref_ref), own)


def _host(matrix) -> np.ndarray:
    """A Chamfer matrix as a numpy array (the CUDA path returns a tensor)."""
    return np.asarray(matrix.cpu().numpy() if isinstance(matrix, torch.Tensor) else matrix)


def _per_sample(values: np.ndarray, has: np.ndarray, dtype=float) -> tuple:
    """Values of the samples with a surface spread back over all samples, None for the others."""
    out: list = [None] * len(has)
    for i, v in zip(np.flatnonzero(has), values):
        out[i] = dtype(v)
    return tuple(out)


def evaluate_rows(rows: Sequence[RowSamples], reference_fields: np.ndarray, *, truncation: float, cutoff: float,
                  mask: str = "box", points: int = 2048, seed: int = 0, n_boot: int = 1000, device="cpu",
                  train_fields: np.ndarray | None = None, progress: bool = True) -> RowsResult:
    """Every metric of every row against one class's reference shapes.

    Parameters
    ----------
    rows : the samples of each row (:class:`~paper_repro.evaluation.rows.RowSamples`).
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
    RowsResult
        ``reference`` (:class:`~paper_repro.evaluation.records.ReferenceResult`: the test
        shapes, the training shapes meshed for the novelty, the test shapes' own values and
        median nearest-train CD), ``rows`` (row name ->
        :class:`~paper_repro.evaluation.records.RowResult`: metric key -> interval or None for
        n/a, in the order of :data:`~paper_repro.evaluation.report.METRICS`, notes, per-sample
        values with ``nearest_train_index`` into ``train_fields``, the spectra) and
        ``timings`` (seconds per step; ``novelty`` holds the training shapes' meshes and
        points and every nearest-train search).
    """
    timings = Timings(*_STEPS)
    with timings("reference"):
        ref = _reference(np.asarray(reference_fields), truncation, points, seed, device)
    with timings("novelty"):
        train = _Training.of(train_fields, truncation, points, seed)
        own_nearest = None
        if train.points_available and len(ref.points):
            own_nearest = float(np.median(metrics.nearest_training_chamfer(ref.points, train.points,
                                                                          device=device)[0]))
    data_occupancy = np.where(np.asarray(reference_fields) > 0, 1.0, -1.0).astype(np.float32)
    settings = _RowSettings(truncation, cutoff, mask, points, seed, n_boot, device)
    out_rows = {row.name: _evaluate_row(row, stream, ref, train, data_occupancy, settings, timings)
                for stream, row in enumerate(tqdm(rows, desc="rows", unit="row", disable=not progress, leave=False),
                                             start=1)}
    reference = ReferenceResult(
        n_shapes=int(len(ref.has_surface)), n_empty=int((~ref.has_surface).sum()), n_points=int(len(ref.points)),
        n_train=0 if train_fields is None else int(len(train_fields)), n_train_empty=int((~train.has_surface).sum()),
        metrics={**ref.metrics, "nearest_train_cd": own_nearest})
    return RowsResult(reference, out_rows, timings.seconds)


@dataclass(frozen=True)
class _Training:
    """The training shapes the novelty column compares with: which have a surface (T,), their
    points (S, points, 3) and the training-split index of each point set (S,)."""

    has_surface: np.ndarray
    points: np.ndarray
    rows: np.ndarray

    @property
    def points_available(self) -> bool:
        return len(self.points) > 0

    @classmethod
    def of(cls, fields: np.ndarray | None, truncation: float, points: int, seed: int) -> _Training:
        if fields is None:
            return cls(np.zeros(0, dtype=bool), np.zeros((0, points, 3), np.float32), np.zeros(0, dtype=np.int64))
        _, has, pts = _mesh_points(scale_sdf(np.asarray(fields), truncation), "sdf", points, seed, _TRAIN_STREAM)
        return cls(has, pts, np.flatnonzero(has))


@dataclass(frozen=True)
class _RowSettings:
    """The settings every row is evaluated with (see :func:`evaluate_rows`)."""

    truncation: float
    cutoff: float
    mask: str
    points: int
    seed: int
    n_boot: int
    device: object

    def interval(self, values: np.ndarray, key: str, reduce=np.mean) -> Interval | None:
        """The per-sample interval of column ``key``."""
        return Interval.from_json(per_sample_interval(values, self.n_boot, self.seed, _bounds(key), reduce))


def _evaluate_row(row: RowSamples, stream: int, ref: _Reference, train: _Training, data_occupancy: np.ndarray,
                  s: _RowSettings, timings: Timings) -> RowResult:
    """Every column of one row; its surface points use the seed stream ``stream``."""
    fields = np.asarray(row.fields, dtype=np.float32)
    voxel = row.representation == "voxel"
    with timings("meshing"):
        meshes = _meshes(fields, row.representation)
        has = np.array([_has_surface(m) for m in meshes], dtype=bool)
    with timings("points"):
        pts = _surface_points(meshes, has, s.points, s.seed, stream)
    notes: list[str] = []
    m: dict[str, Interval | None] = {}
    if len(pts) and len(ref.points):
        with timings("chamfer"):
            d = metrics.PointSetDistances(_host(metrics.pairwise_chamfer(pts, ref.points, device=s.device)),
                                          _host(metrics.pairwise_chamfer(pts, device=s.device)), ref.ref_ref)
        with timings("bootstrap"):
            m.update({k: Interval.from_json(v) for k, v in _set_intervals(d, s.n_boot, s.seed).items()})
    else:
        m.update(dict.fromkeys(("mmd_cd", "cov_cd", "one_nna_cd")))
        notes.append("no point metrics: no " + ("sample" if len(ref.points) else "reference shape")
                     + " has a surface")
    with timings("novelty"):
        nearest, nearest_index = np.zeros(0), np.zeros(0, dtype=np.int64)
        if train.points_available and len(pts):
            nearest, nearest_index = metrics.nearest_training_chamfer(pts, train.points, device=s.device)
            nearest_index = train.rows[nearest_index]
        m["nearest_train_cd"] = s.interval(nearest, "nearest_train_cd", np.median)
    with timings("spectral"):
        if voxel:
            occupancy = np.where(fields > VOXEL_THRESHOLD, 1.0, -1.0).astype(np.float32)
            spec, spectrum = _spectral(occupancy, data_occupancy, s.cutoff, s.mask, s.n_boot, s.seed)
            notes.append("spectral metrics: +-1 occupancy vs the test shapes' +-1 occupancy")
            eikonal = np.full(len(fields), np.nan)
        else:
            spec, spectrum = _spectral(fields, ref.scaled, s.cutoff, s.mask, s.n_boot, s.seed)
            eikonal = metrics.eikonal_error(unscale_sdf(fields, s.truncation)).reshape(-1)
            eikonal[~has] = np.nan
        m.update({k: Interval.from_json(v) for k, v in spec.items()})
    with timings("other"):
        m["eikonal"] = None if voxel else s.interval(eikonal, "eikonal")
        quality = metrics.mesh_quality([mesh for mesh, h in zip(meshes, has) if h])
        share = quality["largest_piece_share"]
        m["watertight"] = s.interval(quality["watertight"].astype(float), "watertight")
        m["components"] = s.interval(quality["components"].astype(float), "components")
        m["largest_piece"] = s.interval(share, "largest_piece", np.median)
        m["whole"] = s.interval((share >= WHOLE_SHARE).astype(float), "whole")
        m["empty"] = s.interval((~has).astype(float), "empty")
        novelty = train.points_available
        per_sample = PerSample(
            empty=tuple((~has).tolist()),
            eikonal=tuple(None if not np.isfinite(v) else float(v) for v in eikonal),
            largest_piece_share=_per_sample(share, has),
            nearest_train_cd=_per_sample(nearest, has) if novelty else (None,) * len(has),
            nearest_train_index=_per_sample(nearest_index, has, int) if novelty else (None,) * len(has))
    return RowResult(representation=row.representation, n_samples=len(fields), n_empty=int((~has).sum()),
                     notes=tuple(notes), metrics={metric.key: m[metric.key] for metric in METRICS},
                     per_sample=per_sample, spectrum=spectrum)
