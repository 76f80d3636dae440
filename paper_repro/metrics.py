"""Numbers for what the paper only shows in pictures (issue 6, "Metrics").

Sections, in the order an evaluation uses them:

1. **Surface points** - :func:`sample_surface_points` draws points uniformly by area from an
   extracted mesh (seeded), :func:`sample_surface_points_batch` does it for a list of meshes.
2. **Chamfer distance** - :func:`chamfer_distance` for paired point sets and
   :func:`pairwise_chamfer` for the ``(N, M)`` matrix between two collections, computed in
   blocks so memory stays bounded.
3. **Set metrics** - MMD-CD, COV-CD and 1-NNA-CD exactly as defined in PointFlow's evaluation
   code (``stevenygd/PointFlow``, ``metrics/evaluation_metrics.py``: ``distChamfer``,
   ``lgan_mmd_cov`` and ``knn`` with ``k = 1``), from point sets (:func:`mmd_cov`,
   :func:`one_nna`, :func:`point_set_metrics`) or from precomputed distance matrices
   (:class:`PointSetDistances`, :func:`mmd_cov_from_distances`,
   :func:`one_nna_from_distances`).
4. **Confidence intervals** - :func:`bootstrap_ci` and :func:`bootstrap_point_set_metrics`,
   which resample generated and reference indices and re-evaluate on the precomputed
   matrices (no new Chamfer distances).
5. **Spectral fidelity** - :func:`spectral_fidelity`: radially averaged power spectra of
   generated and data fields and the relative error of the energy per band above the cutoff
   (spectra from :mod:`paper_repro.spectral`).
6. **SDF validity** - :func:`eikonal_error`: mean ``| |grad f| - 1 |`` near the surface.
7. **Mesh quality** - :func:`mesh_quality`: watertight fraction and connected components.

Point coordinates are world coordinates of the grid convention (:mod:`paper_repro.grid`);
Chamfer distances are in squared world units.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import torch
import trimesh
from scipy.spatial import cKDTree

from .geometry import gradient_norm
from .spectral import band_energy, radial_power_spectrum

__all__ = [
    "sample_surface_points",
    "sample_surface_points_batch",
    "chamfer_distance",
    "pairwise_chamfer",
    "PointSetDistances",
    "point_set_distances",
    "mmd_cov_from_distances",
    "one_nna_from_distances",
    "mmd_cov",
    "one_nna",
    "point_set_metrics",
    "ConfidenceInterval",
    "bootstrap_ci",
    "bootstrap_point_set_metrics",
    "spectral_fidelity",
    "eikonal_error",
    "mesh_quality",
]

# Entries of one distance block of pairwise_chamfer (float32: 4 bytes each, so 128 MiB).
_BLOCK_ENTRIES = 2**25


# ----------------------------------------------------------------------------------------
# 1. Surface points
# ----------------------------------------------------------------------------------------


def _vertices_faces(mesh) -> tuple[np.ndarray, np.ndarray]:
    """``(V, 3) float64`` vertices and ``(F, 3) int64`` faces of a Trimesh or a pair."""
    if isinstance(mesh, trimesh.Trimesh):
        vertices, faces = mesh.vertices, mesh.faces
    else:
        vertices, faces = mesh
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return vertices, faces


def sample_surface_points(mesh, n: int = 2048, seed: int | Sequence[int] = 0) -> np.ndarray:
    """Points drawn uniformly by area from the surface of a triangle mesh.

    A face is chosen with probability proportional to its area, then a point uniform in that
    triangle ``(a, b, c)`` is ``(1 - s) a + s (1 - v) b + s v c`` with ``s = sqrt(u)`` and
    ``u, v ~ U[0, 1)``.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (vertices, faces)
        ``vertices (V, 3)`` float, ``faces (F, 3)`` int, world frame.
    n : int
        Number of points.
    seed : int or sequence of int
        Seed of the ``numpy.random.Generator`` used; equal seeds give equal points.

    Returns
    -------
    (n, 3) float32 array in the mesh's frame.

    Raises
    ------
    ValueError
        If the mesh has no face of positive area.
    """
    vertices, faces = _vertices_faces(mesh)
    tri = vertices[faces]  # (F, 3 corners, 3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = area.sum()
    if not np.isfinite(total) or total <= 0.0:
        raise ValueError("cannot sample a mesh without surface area")
    rng = np.random.default_rng(seed)
    face = rng.choice(len(faces), size=n, p=area / total)
    u, v = rng.random((2, n))
    s = np.sqrt(u)[:, None]
    a, b, c = tri[face, 0], tri[face, 1], tri[face, 2]
    points = (1.0 - s) * a + s * (1.0 - v[:, None]) * b + s * v[:, None] * c
    return points.astype(np.float32)


def sample_surface_points_batch(meshes: Sequence, n: int = 2048, seed: int = 0) -> np.ndarray:
    """:func:`sample_surface_points` for each mesh of a list.

    Mesh ``i`` is sampled with the seed sequence ``[seed, i]``, so its points do not depend on
    the other meshes of the list (and differ from ``sample_surface_points(mesh, seed=seed)``).

    Returns
    -------
    (len(meshes), n, 3) float32 array.
    """
    out = np.empty((len(meshes), n, 3), dtype=np.float32)
    for i, mesh in enumerate(meshes):
        out[i] = sample_surface_points(mesh, n=n, seed=[seed, i])
    return out


# ----------------------------------------------------------------------------------------
# 2. Chamfer distance
# ----------------------------------------------------------------------------------------


def _as_points(x, device=None) -> torch.Tensor:
    """A float tensor of points; float64 stays float64, every other dtype becomes float32."""
    t = x if isinstance(x, torch.Tensor) else torch.as_tensor(np.asarray(x))
    if t.dtype != torch.float64:
        t = t.to(torch.float32)
    if t.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., P, 3), got {tuple(t.shape)}")
    return t if device is None else t.to(device)


def _lift_left(x: torch.Tensor) -> torch.Tensor:
    """``(..., P, 3) -> (..., P, 5)``: ``[x, |x|^2, 1]``, the left factor of :func:`_lift_right`."""
    return torch.cat([x, (x * x).sum(-1, keepdim=True), torch.ones_like(x[..., :1])], dim=-1)


def _lift_right(y: torch.Tensor) -> torch.Tensor:
    """``(..., Q, 3) -> (..., Q, 5)``: ``[-2 y, 1, |y|^2]``.

    ``_lift_left(x) . _lift_right(y) = |x - y|^2``, so one matrix product gives all squared
    distances.
    """
    return torch.cat([-2.0 * y, torch.ones_like(y[..., :1]), (y * y).sum(-1, keepdim=True)],
                     dim=-1)


def _chamfer_from_block(d: torch.Tensor) -> torch.Tensor:
    """Chamfer distances from a block of squared distances ``(A, P, B, Q)`` -> ``(A, B)``.

    The lifted product can dip a rounding error below zero; clamping after the minimum is
    the same as clamping before, since clamping is monotone.
    """
    x_to_y = d.amin(dim=3).clamp_min(0.0).mean(dim=1)  # (A, B): each x point to nearest y
    y_to_x = d.amin(dim=1).clamp_min(0.0).mean(dim=2)  # (A, B): each y point to nearest x
    return x_to_y + y_to_x


def chamfer_distance(a, b):
    """Chamfer distance as in PointFlow: mean squared NN distance each way, summed.

    ``CD(A, B) = mean_{x in A} min_{y in B} |x - y|^2 + mean_{y in B} min_{x in A} |x - y|^2``
    (PointFlow's ``distChamfer`` followed by ``dl.mean(1) + dr.mean(1)``).

    Parameters
    ----------
    a : (P, 3) or (N, P, 3) array or tensor
    b : (Q, 3) or (N, Q, 3) array or tensor; batched inputs are paired index by index.

    Returns
    -------
    float for single sets, ``(N,)`` array for batches; a torch tensor when either input is
    one. Computed in float64 when both inputs are float64, otherwise in float32.
    """
    torch_out = isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor)
    x, y = _as_points(a), _as_points(b)
    if x.dtype != y.dtype:
        x, y = x.to(torch.float32), y.to(torch.float32)
    y = y.to(x.device)
    single = x.dim() == 2
    if single:
        x, y = x[None], y[None]
    if x.dim() != 3 or y.dim() != 3 or x.shape[0] != y.shape[0]:
        raise ValueError(f"expected (P, 3) or paired (N, P, 3) sets, got {tuple(x.shape)}, "
                         f"{tuple(y.shape)}")
    # Centring each pair on its joint mean keeps the lifted product's cancellation small.
    centre = torch.cat([x, y], dim=1).mean(dim=1, keepdim=True)
    xl, yl = _lift_left(x - centre), _lift_right(y - centre).transpose(1, 2)
    step = max(1, _BLOCK_ENTRIES // (x.shape[1] * y.shape[1]))  # pairs per block
    parts = []
    for i in range(0, x.shape[0], step):
        d = torch.bmm(xl[i:i + step], yl[i:i + step])  # (pairs, P, Q) squared distances
        parts.append(d.amin(2).clamp_min(0.0).mean(1) + d.amin(1).clamp_min(0.0).mean(1))
    cd = torch.cat(parts)  # (N,)
    if torch_out:
        return cd[0] if single else cd
    cd = cd.cpu().numpy().astype(np.float64)
    return float(cd[0]) if single else cd


def _pairwise_chamfer_torch(x: torch.Tensor, y: torch.Tensor, symmetric: bool,
                            chunk: int | None) -> torch.Tensor:
    n, p, _ = x.shape
    m, q, _ = y.shape
    if chunk is None:
        chunk = max(1, int(math.sqrt(_BLOCK_ENTRIES / (p * q))))
    # One shift for all sets: distances are translation invariant, rounding is not.
    centre = torch.cat([x.reshape(-1, 3), y.reshape(-1, 3)]).mean(dim=0)
    xl = _lift_left(x - centre).reshape(n * p, 5)  # (N*P, 5)
    yt = _lift_right(y - centre).reshape(m * q, 5).T.contiguous()  # (5, M*Q)
    out = torch.empty(n, m, dtype=torch.float64, device=x.device)
    # One buffer reused by every block: fresh allocations of this size cost as much as the
    # matrix product itself on a CPU.
    buffer = torch.empty(chunk * p * chunk * q, dtype=x.dtype, device=x.device)
    for i0 in range(0, n, chunk):
        i1 = min(n, i0 + chunk)
        for j0 in range(i0 if symmetric else 0, m, chunk):
            j1 = min(m, j0 + chunk)
            d = buffer[: (i1 - i0) * p * (j1 - j0) * q].view((i1 - i0) * p, (j1 - j0) * q)
            torch.mm(xl[i0 * p:i1 * p], yt[:, j0 * q:j1 * q], out=d)
            cd = _chamfer_from_block(d.view(i1 - i0, p, j1 - j0, q)).to(torch.float64)
            out[i0:i1, j0:j1] = cd
            if symmetric:
                out[j0:j1, i0:i1] = cd.T
    return out


def _pairwise_chamfer_kdtree(x: np.ndarray, y: np.ndarray, symmetric: bool) -> np.ndarray:
    n, m = len(x), len(y)
    trees_x = [cKDTree(p) for p in x]
    trees_y = trees_x if symmetric else [cKDTree(p) for p in y]
    out = np.zeros((n, m))

    def row(i: int) -> None:
        for j in range(i if symmetric else 0, m):
            x_to_y = trees_y[j].query(x[i])[0]
            y_to_x = trees_x[i].query(y[j])[0]
            out[i, j] = np.mean(x_to_y**2) + np.mean(y_to_x**2)
            if symmetric:
                out[j, i] = out[i, j]

    # cKDTree.query releases the GIL, so rows run in parallel threads.
    with ThreadPoolExecutor(max_workers=max(1, torch.get_num_threads())) as pool:
        list(pool.map(row, range(n)))
    return out


def pairwise_chamfer(x, y=None, chunk: int | None = None, device=None,
                     backend: str = "auto"):
    """Matrix of Chamfer distances (as :func:`chamfer_distance`) between two collections.

    Parameters
    ----------
    x : (N, P, 3) array or tensor
    y : (M, Q, 3) array or tensor, or None for ``x`` against itself; then only the upper
        triangle is computed, the matrix is mirrored and its diagonal is exactly 0.
    chunk : int, optional
        ``backend="torch"``: number of sets of each side in one block; a block holds
        ``chunk * P * chunk * Q`` squared distances. Default: as many as fit in 2**25
        entries (128 MiB in float32; 2 sets a side at P = Q = 2048).
    device : torch.device or str, optional
        Where to compute with ``backend="torch"`` (e.g. ``"cuda"``). Default: the device of
        ``x`` if it is a tensor, else the CPU.
    backend : {"auto", "torch", "kdtree"}
        ``"torch"``: squared distances by a lifted matrix product in blocks, in float32 unless
        both inputs are float64; runs on any torch device. ``"kdtree"``: exact float64
        nearest neighbours with ``scipy.spatial.cKDTree`` on the CPU, one tree per set, rows
        in threads; about 3x faster than ``"torch"`` on a 2-core CPU at P = 2048 (the two
        agree to ~1e-6 relative). ``"auto"``: ``"torch"`` when the compute device is not the
        CPU, else ``"kdtree"``.

    Returns
    -------
    (N, M) float64: ``out[i, j] = CD(x[i], y[j])``. A tensor on the compute device (the CPU
    for ``"kdtree"``) when ``x`` is a tensor, else a numpy array.
    """
    torch_out = isinstance(x, torch.Tensor)
    symmetric = y is None
    if device is None:
        device = x.device if torch_out else "cpu"
    if backend == "auto":
        backend = "kdtree" if torch.device(device).type == "cpu" else "torch"
    if backend == "torch":
        xt = _as_points(x, device)
        yt = xt if symmetric else _as_points(y, device)
        if xt.dtype != yt.dtype:
            xt, yt = xt.to(torch.float32), yt.to(torch.float32)
        if xt.dim() != 3 or yt.dim() != 3:
            raise ValueError("pairwise_chamfer expects (N, P, 3) and (M, Q, 3) sets")
        out = _pairwise_chamfer_torch(xt, yt, symmetric, chunk)
    elif backend == "kdtree":
        xn = _as_points(x).cpu().numpy().astype(np.float64)
        yn = xn if symmetric else _as_points(y).cpu().numpy().astype(np.float64)
        if xn.ndim != 3 or yn.ndim != 3:
            raise ValueError("pairwise_chamfer expects (N, P, 3) and (M, Q, 3) sets")
        out = torch.from_numpy(_pairwise_chamfer_kdtree(xn, yn, symmetric))
    else:
        raise ValueError(f"unknown backend {backend!r}; expected 'torch' or 'kdtree'")
    if symmetric:
        out = 0.5 * (out + out.T)  # the diagonal blocks' two halves differ by rounding
        out.fill_diagonal_(0.0)
    return out if torch_out else out.cpu().numpy()


# ----------------------------------------------------------------------------------------
# 3. Set metrics (PointFlow's definitions)
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PointSetDistances:
    """The three Chamfer matrices the set metrics need, computed once.

    Attributes
    ----------
    gen_ref : (N, M) float64, ``CD(generated[i], reference[j])``
    gen_gen : (N, N) float64, zero diagonal
    ref_ref : (M, M) float64, zero diagonal
    """

    gen_ref: np.ndarray
    gen_gen: np.ndarray
    ref_ref: np.ndarray


def point_set_distances(generated, reference, chunk: int | None = None, device=None,
                        backend: str = "auto") -> PointSetDistances:
    """The three Chamfer matrices between ``generated (N, P, 3)`` and ``reference (M, P, 3)``.

    Keyword arguments as :func:`pairwise_chamfer`.
    """

    def matrix(x, y=None) -> np.ndarray:
        d = pairwise_chamfer(x, y, chunk=chunk, device=device, backend=backend)
        return d.cpu().numpy() if isinstance(d, torch.Tensor) else d

    return PointSetDistances(gen_ref=matrix(generated, reference),
                             gen_gen=matrix(generated), ref_ref=matrix(reference))


def _mmd_cov(gen_ref: np.ndarray, gen_idx: np.ndarray, ref_idx: np.ndarray):
    d = gen_ref[np.ix_(gen_idx, ref_idx)]  # (n, m)
    mmd = float(d.min(axis=0).mean())
    # Coverage counts reference *shapes*: with a resample, a reference drawn twice is covered
    # when its shape is the nearest reference of some generated sample.
    matched = np.unique(ref_idx[d.argmin(axis=1)])
    cov = float(np.isin(ref_idx, matched).mean())
    return mmd, cov


def mmd_cov_from_distances(gen_ref) -> tuple[float, float]:
    """MMD-CD and COV-CD from the ``(N, M)`` generated-to-reference Chamfer matrix.

    As PointFlow's ``lgan_mmd_cov`` (``lgan_mmd``, ``lgan_cov``):

    * MMD: for each reference, the smallest distance to any generated sample, averaged over
      the references (lower is better).
    * COV: for each generated sample, its nearest reference (first index on ties); the
      number of distinct references so matched over ``M`` (higher is better, at most
      ``min(N, M) / M``).
    """
    d = np.asarray(gen_ref, dtype=np.float64)
    return _mmd_cov(d, np.arange(d.shape[0]), np.arange(d.shape[1]))


def _one_nna(gen_ref, gen_gen, ref_ref, gen_idx, ref_idx) -> dict[str, float]:
    m, n = len(ref_idx), len(gen_idx)
    # Union in PointFlow's order: references first (label 1), then generated (label 0).
    d_rg = gen_ref[np.ix_(gen_idx, ref_idx)].T  # (m, n)
    big = np.block([[ref_ref[np.ix_(ref_idx, ref_idx)], d_rg],
                    [d_rg.T, gen_gen[np.ix_(gen_idx, gen_idx)]]])  # (m+n, m+n)
    # Leave one out: a set is not its own neighbour, nor is another draw of the same shape
    # in a bootstrap resample (that copy would always vote for the right label).
    set_id = np.concatenate([ref_idx, -1 - gen_idx])  # references >= 0, generated < 0
    big[set_id[:, None] == set_id[None, :]] = np.inf
    label = np.concatenate([np.ones(m, bool), np.zeros(n, bool)])
    correct = label[big.argmin(axis=1)] == label  # ties: first index, references first
    return {"accuracy": float(correct.mean()), "accuracy_ref": float(correct[:m].mean()),
            "accuracy_gen": float(correct[m:].mean())}


def one_nna_from_distances(gen_ref, gen_gen, ref_ref) -> float:
    """1-NNA-CD from the three Chamfer matrices (see :class:`PointSetDistances`).

    As PointFlow's ``knn(M_rr, M_rs, M_ss, k=1)``: the sets of the union of references
    (label 1, first) and generated samples (label 0) are each classified by the label of
    their nearest other set (leave-one-out, the diagonal masked with infinity); the accuracy
    over the union is returned. 0.5 is ideal; 1.0 means the two collections are told apart
    perfectly; below 0.5 means generated samples sit closer to references than references to
    each other (0.0 for exact copies of distinct references). Ties go to the first set in the
    order (references, generated); PointFlow's ``topk`` leaves tie order unspecified.

    Returns
    -------
    float in [0, 1].
    """
    gr, gg, rr = (np.asarray(a, dtype=np.float64) for a in (gen_ref, gen_gen, ref_ref))
    return _one_nna(gr, gg, rr, np.arange(gr.shape[0]), np.arange(gr.shape[1]))["accuracy"]


def mmd_cov(generated, reference, **kwargs) -> tuple[float, float]:
    """MMD-CD and COV-CD of ``generated (N, P, 3)`` against ``reference (M, P, 3)``.

    See :func:`mmd_cov_from_distances`; keyword arguments as :func:`pairwise_chamfer`.
    """
    d = pairwise_chamfer(generated, reference, **kwargs)
    return mmd_cov_from_distances(d.cpu().numpy() if isinstance(d, torch.Tensor) else d)


def one_nna(generated, reference, **kwargs) -> float:
    """1-NNA-CD of ``generated (N, P, 3)`` against ``reference (M, P, 3)``, in [0, 1].

    See :func:`one_nna_from_distances`; keyword arguments as :func:`pairwise_chamfer`.
    """
    d = point_set_distances(generated, reference, **kwargs)
    return one_nna_from_distances(d.gen_ref, d.gen_gen, d.ref_ref)


def point_set_metrics(generated, reference=None, distances: PointSetDistances | None = None,
                      **kwargs) -> dict:
    """All set metrics from one computation of the three Chamfer matrices.

    Parameters
    ----------
    generated, reference : (N, P, 3), (M, P, 3) point sets; ignored when ``distances`` is
        given.
    distances : PointSetDistances, optional
        Precomputed matrices.
    **kwargs
        As :func:`pairwise_chamfer`.

    Returns
    -------
    dict with ``mmd_cd``, ``cov_cd``, ``one_nna_cd`` (floats), ``one_nna_cd_ref`` and
    ``one_nna_cd_gen`` (accuracy on each side, PointFlow's ``acc_t`` and ``acc_f``) and
    ``distances`` (the :class:`PointSetDistances`, for :func:`bootstrap_point_set_metrics`).
    """
    if distances is None:
        distances = point_set_distances(generated, reference, **kwargs)
    gr, gg, rr = distances.gen_ref, distances.gen_gen, distances.ref_ref
    mmd, cov = mmd_cov_from_distances(gr)
    nna = _one_nna(gr, gg, rr, np.arange(gr.shape[0]), np.arange(gr.shape[1]))
    return {"mmd_cd": mmd, "cov_cd": cov, "one_nna_cd": nna["accuracy"],
            "one_nna_cd_ref": nna["accuracy_ref"], "one_nna_cd_gen": nna["accuracy_gen"],
            "distances": distances}


# ----------------------------------------------------------------------------------------
# 4. Confidence intervals
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ConfidenceInterval:
    """A point estimate with a percentile bootstrap interval.

    Attributes
    ----------
    estimate : the statistic on the original data
    low, high : the ``alpha / 2`` and ``1 - alpha / 2`` quantiles of the bootstrap replicates
    std : standard deviation of the replicates (bootstrap standard error)
    alpha, n_boot : the interval's level and the number of replicates
    """

    estimate: float
    low: float
    high: float
    std: float
    alpha: float
    n_boot: int


def bootstrap_ci(statistic, sizes: Sequence[int] | None = None, n_boot: int = 1000,
                 seed: int = 0, alpha: float = 0.05) -> ConfidenceInterval:
    """Percentile bootstrap confidence interval.

    Parameters
    ----------
    statistic : (n,) array or callable
        An array: the interval is for its mean, resampling its entries. A callable
        ``statistic(*indices) -> float``: called once with ``np.arange(s)`` for every ``s``
        in ``sizes`` (the estimate), then ``n_boot`` times with indices drawn with
        replacement, independently for each size. For MMD/COV/1-NNA the indices are those of
        the generated and the reference sets (``sizes=(N, M)``) and the callable re-evaluates
        on precomputed distance matrices, as :func:`bootstrap_point_set_metrics` does.
    sizes : sequence of int
        Required with a callable.
    n_boot : int
        Number of bootstrap replicates.
    seed : int
        Seed of the resampling; equal seeds and sizes give equal resamples.
    alpha : float
        ``1 - alpha`` is the interval's coverage.

    Returns
    -------
    ConfidenceInterval
    """
    if not callable(statistic):
        values = np.asarray(statistic, dtype=np.float64).ravel()
        return bootstrap_ci(lambda idx: float(values[idx].mean()), (len(values),),
                            n_boot=n_boot, seed=seed, alpha=alpha)
    if sizes is None:
        raise ValueError("bootstrap_ci needs `sizes` with a callable statistic")
    rng = np.random.default_rng(seed)
    estimate = float(statistic(*(np.arange(s) for s in sizes)))
    reps = np.array([statistic(*(rng.integers(0, s, size=s) for s in sizes))
                     for _ in range(n_boot)], dtype=np.float64)
    low, high = np.quantile(reps, [alpha / 2, 1 - alpha / 2])
    return ConfidenceInterval(estimate=estimate, low=float(low), high=float(high),
                              std=float(reps.std(ddof=1)), alpha=alpha, n_boot=n_boot)


def bootstrap_point_set_metrics(distances: PointSetDistances, n_boot: int = 1000,
                                seed: int = 0, alpha: float = 0.05
                                ) -> dict[str, ConfidenceInterval]:
    """Bootstrap intervals of MMD-CD, COV-CD and 1-NNA-CD from precomputed matrices.

    Each replicate draws ``N`` generated and ``M`` reference indices with replacement and
    re-evaluates the metric on the sub-matrices. Within a replicate a shape drawn twice is
    one shape: 1-NNA does not let a set's copy be its neighbour, and COV counts a reference
    as covered when its shape is matched. All three metrics see the same resamples (same
    seed). A resample holds about 63 % distinct shapes, so the MMD and COV replicates are
    biased (fewer distinct generated samples to take a minimum over, fewer distinct
    references to cover): read those intervals as spread, not as unbiased ranges.

    Returns
    -------
    dict ``mmd_cd``, ``cov_cd``, ``one_nna_cd`` -> :class:`ConfidenceInterval`.
    """
    gr, gg, rr = distances.gen_ref, distances.gen_gen, distances.ref_ref
    sizes = gr.shape
    stats: dict[str, Callable[[np.ndarray, np.ndarray], float]] = {
        "mmd_cd": lambda g, r: _mmd_cov(gr, g, r)[0],
        "cov_cd": lambda g, r: _mmd_cov(gr, g, r)[1],
        "one_nna_cd": lambda g, r: _one_nna(gr, gg, rr, g, r)["accuracy"],
    }
    return {name: bootstrap_ci(f, sizes, n_boot=n_boot, seed=seed, alpha=alpha)
            for name, f in stats.items()}


# ----------------------------------------------------------------------------------------
# 5. Spectral fidelity
# ----------------------------------------------------------------------------------------


def spectral_fidelity(generated_fields, data_fields, cutoff: float, mask: str = "box") -> dict:
    """Compare the power spectra of generated fields with the data's.

    Spectra come from :func:`paper_repro.spectral.radial_power_spectrum` (shells
    ``round(|k|)`` of integer modes, power normalised by Parseval) and the high-frequency
    energy from :func:`paper_repro.spectral.band_energy`, with the mask of the low-pass split.

    Parameters
    ----------
    generated_fields : (N, R, R, R) or (R, R, R) array or tensor
    data_fields : (M, R, R, R) or (R, R, R), same ``R`` and the same units (compare tanh
        fields with tanh fields).
    cutoff : float
        Low-pass cutoff in integer modes (8 at 64^3 in the paper). The bands above it are the
        shells ``k > cutoff``.
    mask : str
        Mask of :func:`paper_repro.spectral.lowpass` for the total high-frequency energy.

    Returns
    -------
    dict with

    * ``k`` : (K,) float64 shell wavenumbers ``0, 1, ...``;
    * ``power_generated``, ``power_data`` : (K,) radially averaged power, averaged over each
      collection;
    * ``band_k`` : (B,) the shells above the cutoff;
    * ``relative_error`` : (B,) ``|E_gen - E_data| / E_data``, the relative error of the
      energy per band (a shell holds the same modes for both, so this is also the relative
      error of the power); NaN where the data's power is below ``1e-12`` of its peak
      (numerically empty bands);
    * ``mean_relative_error`` : float, mean of ``relative_error`` without the NaNs;
    * ``high_energy_generated``, ``high_energy_data`` : float, mean energy per voxel of the
      high-pass part (``mean(highpass(f)**2)``), averaged over each collection;
    * ``high_energy_ratio`` : float, their ratio (> 1: more high-frequency energy than the
      data, e.g. noise; < 1: smoother than the data).
    """
    gen_shape = tuple(generated_fields.shape[-3:])
    if gen_shape != tuple(data_fields.shape[-3:]):
        raise ValueError(f"fields must share one grid, got {gen_shape} and "
                         f"{tuple(data_fields.shape[-3:])}")
    k, power_gen = radial_power_spectrum(generated_fields)
    k_data, power_data = radial_power_spectrum(data_fields)
    assert np.array_equal(k, k_data)  # same grid, same shells
    band = k > cutoff
    p_gen, p_data = power_gen[band], power_data[band]
    resolved = p_data > 1e-12 * power_data.max(initial=0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(resolved, np.abs(p_gen - p_data) / p_data, np.nan)
    high_gen = float(np.mean(band_energy(generated_fields, cutoff, mask)[1]))
    high_data = float(np.mean(band_energy(data_fields, cutoff, mask)[1]))
    return {
        "k": k,
        "power_generated": power_gen,
        "power_data": power_data,
        "band_k": k[band],
        "relative_error": rel,
        "mean_relative_error": float(np.nanmean(rel)) if resolved.any() else math.nan,
        "high_energy_generated": high_gen,
        "high_energy_data": high_data,
        "high_energy_ratio": high_gen / high_data if high_data > 0 else math.nan,
    }


# ----------------------------------------------------------------------------------------
# 6. SDF validity
# ----------------------------------------------------------------------------------------


def eikonal_error(field, band: float | None = None):
    """Mean ``| |grad f| - 1 |`` over the cells near the surface (the paper's Eikonal Eq.).

    The gradient is the central difference with spacing ``1 / R`` on the grid of
    :mod:`paper_repro.grid`; the outermost layer of cells, which has no central difference,
    is left out.

    Parameters
    ----------
    field : (R, R, R) or (N, R, R, R) array or tensor
        Signed distance **in world units**. Generator outputs squashed by tanh, or scaled to
        [-1, 1], must be mapped back to distances first (e.g. ``arctanh(f) * scale``), or the
        error measures the squashing, not the field.
    band : float, optional
        Cells with ``|f| < band`` (world units) count. Default ``2 / R`` (two voxels).

    Returns
    -------
    float for one field, ``(N,)`` float64 array for a batch; NaN for a field with no cell in
    the band (no surface).
    """
    f = field.detach().cpu().numpy() if isinstance(field, torch.Tensor) else np.asarray(field)
    f = f.astype(np.float64)
    single = f.ndim == 3
    if single:
        f = f[None]
    band = 2.0 / f.shape[-1] if band is None else float(band)
    inner = (slice(None), slice(1, -1), slice(1, -1), slice(1, -1))
    grad_norm = gradient_norm(f)[inner]  # (N, R-2, R-2, R-2): central differences only
    near = np.abs(f[inner]) < band
    err = np.abs(grad_norm - 1.0) * near
    count = near.sum(axis=(1, 2, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = np.where(count > 0, err.sum(axis=(1, 2, 3)) / count, np.nan)
    return float(mean[0]) if single else mean


# ----------------------------------------------------------------------------------------
# 7. Mesh quality
# ----------------------------------------------------------------------------------------


def _as_trimesh(mesh) -> trimesh.Trimesh:
    if isinstance(mesh, trimesh.Trimesh):
        return mesh
    vertices, faces = _vertices_faces(mesh)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=True)


def mesh_quality(meshes: Sequence) -> dict:
    """Watertightness and connected components of extracted meshes.

    Parameters
    ----------
    meshes : sequence of trimesh.Trimesh or (vertices, faces)
        An empty mesh (no faces, e.g. marching cubes found no surface) counts as not
        watertight with 0 components.

    Returns
    -------
    dict with

    * ``n_meshes`` : int;
    * ``watertight_fraction`` : float, fraction with ``trimesh.Trimesh.is_watertight``;
    * ``mean_components`` : float, mean number of connected components (faces joined by
      shared edges, as ``trimesh.Trimesh.split``);
    * ``single_component_fraction`` : float, fraction with exactly one component;
    * ``empty_fraction`` : float, fraction without faces;
    * ``watertight`` : (n,) bool, ``components`` : (n,) int, per mesh.
    """
    watertight = np.zeros(len(meshes), dtype=bool)
    components = np.zeros(len(meshes), dtype=np.int64)
    for i, mesh in enumerate(meshes):
        m = _as_trimesh(mesh)
        if len(m.faces) == 0:
            continue
        watertight[i] = m.is_watertight
        groups = trimesh.graph.connected_components(
            m.face_adjacency, min_len=1, nodes=np.arange(len(m.faces)))
        components[i] = len(groups)
    n = max(1, len(meshes))
    return {
        "n_meshes": len(meshes),
        "watertight_fraction": float(watertight.sum() / n),
        "mean_components": float(components.sum() / n),
        "single_component_fraction": float((components == 1).sum() / n),
        "empty_fraction": float((components == 0).sum() / n),
        "watertight": watertight,
        "components": components,
    }
