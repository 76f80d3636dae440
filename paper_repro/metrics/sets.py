"""Set metrics: how a collection of generated shapes compares with a collection of real ones.

MMD-CD, COV-CD and 1-NNA-CD exactly as defined in PointFlow's evaluation code
(``stevenygd/PointFlow``, ``metrics/evaluation_metrics.py``: ``distChamfer``, ``lgan_mmd_cov``
and ``knn`` with ``k = 1``), from point sets (:func:`mmd_cov`, :func:`one_nna`,
:func:`point_set_metrics`) or from precomputed distance matrices (:class:`PointSetDistances`,
:func:`mmd_cov_from_distances`, :func:`one_nna_from_distances`);
:func:`bootstrap_point_set_metrics` resamples generated and reference indices and
re-evaluates on the precomputed matrices (no new Chamfer distances).

Novelty (the paper's conclusion: generated shapes are "different from examples given in the
training set"): :func:`nearest_training_chamfer`, each sample's Chamfer distance to its
nearest training shape and which one it is.

Every matrix comes from :func:`paper_repro.metrics.chamfer.pairwise_chamfer` (squared world
units).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from .chamfer import _backend, _float64_sets, _nearest_chamfer_kdtree, pairwise_chamfer
from .stats import ConfidenceInterval, bootstrap_ci

__all__ = [
    "PointSetDistances",
    "point_set_distances",
    "mmd_cov_from_distances",
    "one_nna_from_distances",
    "mmd_cov",
    "one_nna",
    "point_set_metrics",
    "bootstrap_point_set_metrics",
    "nearest_training_chamfer",
]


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


def nearest_training_chamfer(samples, training, **kwargs) -> tuple[np.ndarray, np.ndarray]:
    """Each sample's Chamfer distance to its nearest training shape (novelty).

    A sample that copies a training shape sits at the distance between two samplings of one
    surface (0 for the very same points); held-out real shapes measured the same way give the
    distance a new shape of the class typically has from the training set.

    On the CPU (the ``"kdtree"`` backend) the nearest shape is found by an exact branch and
    bound, not the full ``(N, T)`` matrix. Each point set is cut into 32 clusters around
    farthest-point centres. For every candidate the centres' nearest-neighbour distances are
    computed both ways; with the triangle inequality for the other points they give a lower
    bound and an estimate of its distance. The candidate of best estimate is computed in
    full; every other candidate whose bound does not exceed the best distance so far is
    refined, a few clusters at a time, and dropped once its bound exceeds it (by a relative
    slack of 1e-9, far above float rounding, so ties and near-ties are always computed in
    full); the survivors are computed in full. The result is exactly that of
    ``pairwise_chamfer(samples, training, backend="kdtree")`` followed by the row minimum:
    the same float64 distance bit for bit (a full candidate's nearest-neighbour distances and
    their sums are the brute force's own), the same index (the first on ties), from about
    3 % of its nearest-neighbour queries on surface points of 64^3 shapes
    (``bench/novelty.py``; the algorithm is ``_nearest_chamfer_kdtree`` in
    :mod:`paper_repro.metrics.chamfer`). The ``"torch"`` backend (another device) takes the
    row minimum of :func:`~paper_repro.metrics.chamfer.pairwise_chamfer`.

    Parameters
    ----------
    samples : (N, P, 3) point sets, world frame; N may be 0.
    training : (T, Q, 3) point sets of the training shapes, T >= 1.
    **kwargs
        As :func:`~paper_repro.metrics.chamfer.pairwise_chamfer` (``device``, ``backend``, ...).

    Returns
    -------
    distance : (N,) float64, ``min_j CD(samples[i], training[j])``, squared world units.
    index : (N,) int64, the ``j`` reaching it (first on ties).
    """
    if len(training) == 0:
        raise ValueError("nearest_training_chamfer needs at least one training shape")
    backend, _ = _backend(samples, kwargs.get("device"), kwargs.get("backend", "auto"))
    if backend == "kdtree" and set(kwargs) <= {"chunk", "device", "backend"}:
        return _nearest_chamfer_kdtree(_float64_sets(samples), _float64_sets(training))
    d = pairwise_chamfer(samples, training, **kwargs)
    d = d.cpu().numpy() if isinstance(d, torch.Tensor) else np.asarray(d)
    index = d.argmin(axis=1) if d.shape[0] else np.zeros(0, dtype=np.int64)
    return d[np.arange(d.shape[0]), index], index.astype(np.int64)
