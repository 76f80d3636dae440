"""Chamfer distance between point sets, paired or as a full matrix.

:func:`chamfer_distance` for paired point sets and :func:`pairwise_chamfer` for the ``(N, M)``
matrix between two collections, computed in blocks so memory stays bounded. Every metric on
point clouds (:mod:`paper_repro.metrics.sets`) is computed from these matrices, except the
nearest set of another collection on the CPU (novelty), which an exact branch and bound finds
with a few percent of the matrix's nearest-neighbour queries (:func:`_nearest_chamfer_kdtree`,
the same result bit for bit). Distances are in squared world units (the grid convention of
:mod:`paper_repro.grid`).
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch
from scipy.spatial import cKDTree

__all__ = ["chamfer_distance", "pairwise_chamfer"]

# Entries of one distance block of pairwise_chamfer (float32: 4 bytes each, so 128 MiB).
_BLOCK_ENTRIES = 2**25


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


def _chamfer_from_nn(x_to_y: np.ndarray, y_to_x: np.ndarray) -> float:
    """Chamfer distance from the nearest-neighbour distances ``(P,)`` and ``(Q,)`` of each
    point of ``x`` in ``y`` and of each point of ``y`` in ``x``, in the sets' point order
    (float64; the KD-tree backend and the nearest-set search both end here, so their values
    agree bit for bit)."""
    return np.mean(x_to_y**2) + np.mean(y_to_x**2)


def _pairwise_chamfer_kdtree(x: np.ndarray, y: np.ndarray, symmetric: bool) -> np.ndarray:
    n, m = len(x), len(y)
    trees_x = [cKDTree(p) for p in x]
    trees_y = trees_x if symmetric else [cKDTree(p) for p in y]
    out = np.zeros((n, m))

    def row(i: int) -> None:
        for j in range(i if symmetric else 0, m):
            out[i, j] = _chamfer_from_nn(trees_y[j].query(x[i])[0], trees_x[i].query(y[j])[0])
            if symmetric:
                out[j, i] = out[i, j]

    # cKDTree.query releases the GIL, so rows run in parallel threads.
    with ThreadPoolExecutor(max_workers=max(1, torch.get_num_threads())) as pool:
        list(pool.map(row, range(n)))
    return out


# =========================================================================== nearest set
#: Centres per set of the nearest-set search (:func:`_nearest_chamfer_kdtree`): the points
#: whose distances every candidate gets first, each standing for its cluster in the bounds.
_CENTRES = 32
#: Points per set the centres are chosen among (:func:`_farthest_points`).
_FARTHEST_AMONG = 256
# Relative shrink of the two terms of the triangle bound d(p, Y) >= d(c, Y) - |p - c|, far
# above their few-ulp rounding (cKDTree's and numpy's distances), so that the bound computed
# in floats stays below the float distance it bounds.
_TRIANGLE_SLACK = 1e-12


def _farthest_points(points: np.ndarray, k: int) -> np.ndarray:
    """Indices ``(S, k)`` of ``k <= n`` distinct points of each set ``points (S, n, 3)``,
    spread over it: farthest-point sampling, from point 0, among every ``ceil(n /
    _FARTHEST_AMONG)``-th point (all of them for small sets), vectorised over the sets."""
    n_sets, n, _ = points.shape
    rows = np.arange(n_sets)
    among = np.arange(0, n, max(1, min(-(-n // _FARTHEST_AMONG), n // k)))  # >= k indices
    sub = points[:, among]
    square = np.einsum("snd,snd->sn", sub, sub)
    chosen = np.zeros((n_sets, k), np.int64)
    reach = np.full(square.shape, np.inf)  # squared distance to the nearest chosen point
    for m in range(k):
        if m:
            chosen[:, m] = np.argmax(reach, axis=1)
        c = sub[rows, chosen[:, m]]
        np.minimum(reach, square - 2.0 * np.einsum("snd,sd->sn", sub, c) + np.einsum("sd,sd->s", c, c)[:, None],
                   out=reach)
        reach[rows, chosen[:, m]] = -np.inf  # never chosen twice
    return among[chosen]


class _Clustered:
    """A collection of point sets, each cut into clusters around ``k`` centres.

    The centres are :func:`_farthest_points`; every other point joins the cluster of its
    nearest centre. A set's points are kept in a grouped order: the centres first, then the
    clusters one after the other.

    Parameters
    ----------
    points : (S, n, 3) float64, n >= 1.
    pool : threads for the KD-trees.

    Attributes
    ----------
    trees : S ``cKDTree`` of the sets in their given point order (as the KD-tree backend
        builds them).
    k : centres per set, ``min(_CENTRES, n)``.
    order : (S, n) int64, grouped position -> index into the given set.
    grouped : (S, n, 3) float64, the points in grouped order.
    starts : (S, k + 1) int64, cluster ``c`` of set ``s`` holds the grouped positions
        ``starts[s, c]:starts[s, c + 1]`` (``starts[s, 0] = k``).
    sizes : (S, k) int64, points per cluster (its centre not counted).
    cluster : (S, n - k) int64, the cluster of each grouped position from ``k`` on.
    offset : (S, n - k) float64, its distance to its centre (world units).
    """

    def __init__(self, points: np.ndarray, pool: ThreadPoolExecutor):
        n_sets, n, _ = points.shape
        self.trees = list(pool.map(cKDTree, points))
        k = self.k = min(_CENTRES, n)
        rows = np.arange(n_sets)
        centre = _farthest_points(points, k)
        centres = points[rows[:, None], centre]  # (S, k, 3)
        nearest = np.zeros((n_sets, n), np.int64)
        for s, found in enumerate(pool.map(lambda s: cKDTree(centres[s]).query(points[s])[1], range(n_sets))):
            nearest[s] = found
        rank = np.full((n_sets, n), -1, np.int64)
        rank[rows[:, None], centre] = np.arange(k)
        is_centre = rank >= 0
        self.order = np.argsort(np.where(is_centre, rank - k, nearest), axis=1, kind="stable")
        self.grouped = points[rows[:, None], self.order]
        self.cluster = nearest[rows[:, None], self.order[:, k:]]
        self.sizes = np.bincount((nearest + rows[:, None] * k)[~is_centre], minlength=n_sets * k).reshape(n_sets, k)
        self.starts = k + np.concatenate([np.zeros((n_sets, 1), np.int64), np.cumsum(self.sizes, axis=1)], axis=1)
        to_centre = self.grouped[:, k:] - self.grouped[rows[:, None], self.cluster]
        self.offset = np.sqrt(np.einsum("snd,snd->sn", to_centre, to_centre))

    def cluster_sums(self, values: np.ndarray, sets: np.ndarray) -> np.ndarray:
        """Per-cluster sums of per-point values: ``values (R, n - k)`` of the sets ``sets
        (R,)`` in grouped order -> ``(R, k)`` float64 (0 for an empty cluster)."""
        out = np.zeros((len(sets), self.k))
        members = values.shape[1]
        if members == 0 or len(sets) == 0:
            return out
        filled = self.sizes[sets] > 0
        first = (np.arange(len(sets))[:, None] * members + self.starts[sets, :-1] - self.k)[filled]
        out[filled] = np.add.reduceat(values.reshape(-1), first)
        return out

    def positions(self, s: int, clusters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The grouped positions of some non-empty clusters ``(c,)`` of set ``s``, one
        cluster after the other, and where each cluster's run begins in them: ``((L,),
        (c,))`` int64."""
        lo, length = self.starts[s, clusters], self.sizes[s, clusters]
        first = np.cumsum(length) - length
        return np.repeat(lo - first, length) + np.arange(length.sum()), first


def _gaps(at_centre: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Squared lower bounds ``max(0, d(c) - |p - c|)^2`` of points' squared nearest-neighbour
    distances from their centre's distance ``d(c)`` and offset ``|p - c|`` (same shapes),
    shrunk by :data:`_TRIANGLE_SLACK`."""
    gap = np.maximum(at_centre * (1.0 - _TRIANGLE_SLACK) - offset * (1.0 + _TRIANGLE_SLACK), 0.0)
    return gap * gap


class _NearestSearch:
    """The rows of one :func:`_nearest_chamfer_kdtree` call: both collections clustered,
    and the step-1 distances of every row's centres to every candidate.

    Parameters
    ----------
    x : (N, P, 3) float64, the rows; y : (T, Q, 3) float64, the candidates; P, Q >= 1.
    pool : threads for the preparation.
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, pool: ThreadPoolExecutor):
        self.x, self.y = x, y
        (n, self.p, _), (self.t, self.q, _) = x.shape, y.shape
        self.xs, self.ys = _Clustered(x, pool), _Clustered(y, pool)
        # The float sums of a bound and of the distance each round by at most n * eps
        # relative (non-negative terms, any order), so a bound above bar * (1 + slack) is
        # above the distance.
        self.slack = max(1e-9, 8.0 * (self.p + self.q) * np.finfo(np.float64).eps)
        kx = self.xs.k
        x_centres = self.xs.grouped[:, :kx].reshape(-1, 3)
        # Every row's centres against each candidate tree in one query: (N, T, kx).
        self.centre_x = np.stack(list(pool.map(lambda tree: tree.query(x_centres)[0].reshape(n, kx),
                                               self.ys.trees)), axis=1)
        self.y_centres = self.ys.grouped[:, :self.ys.k].reshape(-1, 3)

    def row(self, i: int) -> tuple[float, int, np.ndarray]:
        """Row ``i``'s nearest candidate: ``(distance, index, work)``, ``work`` the counts
        ``[point queries, refined, full, rounds]`` (int64)."""
        xs, ys, p, q, t = self.xs, self.ys, self.p, self.q, self.t
        tree_x = xs.trees[i]
        work = np.array([t * (xs.k + ys.k) + p + q, 0, 1, 0], np.int64)
        # Step 1: every candidate's centres exact, both ways, and its clusters bounded.
        cx = self.centre_x[i]  # (T, kx)
        cy = tree_x.query(self.y_centres)[0].reshape(t, ys.k)  # (T, ky)
        base = np.stack([np.einsum("tk,tk->t", cx, cx), np.einsum("tk,tk->t", cy, cy)], axis=1)  # (T, 2)
        bound = np.concatenate([xs.cluster_sums(_gaps(cx[:, xs.cluster[i]], xs.offset[i]), np.full(t, i)),
                                ys.cluster_sums(_gaps(np.take_along_axis(cy, ys.cluster, axis=1), ys.offset),
                                                np.arange(t))], axis=1)  # (T, kx + ky)
        guess = np.concatenate([cx * cx * xs.sizes[i], cy * cy * ys.sizes], axis=1)
        low, estimate = self._total(base, bound), self._total(base, guess)
        # Step 2: the best guess computed in full is the bar; the others in reach are refined.
        seed = int(np.argmin(estimate))
        best = _chamfer_from_nn(ys.trees[seed].query(self.x[i])[0], tree_x.query(self.y[seed])[0])
        alive = np.flatnonzero(low <= best * (1.0 + self.slack))
        alive = alive[alive != seed]
        work[1] = len(alive)
        if not len(alive):
            return best, seed, work
        return self._refine(i, alive, cx[alive], cy[alive], base[alive], bound[alive], guess[alive],
                            best, seed, work)

    def _total(self, base: np.ndarray, clusters: np.ndarray) -> np.ndarray:
        """Distances ``(A,)`` from the centres' sums ``base (A, 2)`` (x side, y side) and
        per-cluster sums ``(A, kx + ky)`` (x clusters, then y clusters)."""
        kx = self.xs.k
        return ((base[:, 0] + clusters[:, :kx].sum(axis=1)) / self.p
                + (base[:, 1] + clusters[:, kx:].sum(axis=1)) / self.q)

    def _refine(self, i, alive, cx, cy, base, value, guess, best, best_j, work):
        """Steps 2 and 3 for the candidates ``alive (A,)`` of row ``i`` (see
        :func:`_nearest_chamfer_kdtree`); ``value`` holds their cluster bounds and becomes
        their exact cluster sums as clusters are evaluated."""
        xs, ys, p, q = self.xs, self.ys, self.p, self.q
        kx, tree_x, xi = xs.k, xs.trees[i], xs.grouped[i]
        m = len(alive)
        sizes = np.concatenate([np.broadcast_to(xs.sizes[i], (m, kx)), ys.sizes[alive]], axis=1)
        gain = (guess - value) / np.repeat([p, q], [kx, ys.k])  # estimated rise of the bound
        per_point = np.where(sizes > 0, gain / np.maximum(sizes, 1), -np.inf)
        ranked = np.argsort(-per_point, axis=1, kind="stable")  # empty clusters last
        cum_gain = np.cumsum(np.take_along_axis(gain, ranked, axis=1), axis=1)
        n_clusters = (sizes > 0).sum(axis=1)
        done = np.zeros(m, np.int64)  # clusters evaluated: the first done[a] ranked ones
        # Nearest-neighbour distances in grouped order, the centres' known.
        dist_x = np.concatenate([cx, np.zeros((m, p - kx))], axis=1)
        dist_y = np.concatenate([cy, np.zeros((m, q - ys.k))], axis=1)
        bound = self._total(base, value)
        limit = best * (1.0 + self.slack)
        x_to_y, y_to_x = np.empty(p), np.empty(q)
        active = np.arange(m)  # the candidates still in the race
        while len(active):
            work[3] += 1
            # Each evaluates the clusters its estimate says it takes to pass the bar (>= 1).
            risen = np.where(done[active] > 0, cum_gain[active, np.maximum(done[active] - 1, 0)], 0.0)
            target = risen + (limit - bound[active])
            upto = np.clip((cum_gain[active] < target[:, None]).sum(axis=1) + 1,
                           done[active] + 1, n_clusters[active])
            y_points, y_runs = [], []
            for a, stop in zip(active, upto):
                j = alive[a]
                chosen = ranked[a, done[a]:stop]
                done[a] = stop
                on_x, on_y = chosen[chosen < kx], chosen[chosen >= kx]
                if len(on_x):
                    where, first = xs.positions(i, on_x)
                    d = dist_x[a, where] = ys.trees[j].query(xi[where])[0]
                    value[a, on_x] = np.add.reduceat(d * d, first)
                    work[0] += len(where)
                if len(on_y):
                    where, first = ys.positions(j, on_y - kx)
                    y_points.append(ys.grouped[j, where])
                    y_runs.append((a, on_y, where, first))
            if y_points:  # every candidate's y side in one query of the row's tree
                found = tree_x.query(np.concatenate(y_points))[0]
                at = 0
                for a, on_y, where, first in y_runs:
                    d = dist_y[a, where] = found[at:at + len(where)]
                    value[a, on_y] = np.add.reduceat(d * d, first)
                    at += len(where)
                work[0] += at
            bound[active] = self._total(base[active], value[active])
            complete = done[active] == n_clusters[active]
            for a in active[complete]:  # step 3: every point known
                j = alive[a]
                work[2] += 1
                x_to_y[xs.order[i]], y_to_x[ys.order[j]] = dist_x[a], dist_y[a]
                cd = _chamfer_from_nn(x_to_y, y_to_x)
                if cd < best or (cd == best and j < best_j):
                    best, best_j = cd, int(j)
                    limit = best * (1.0 + self.slack)
            active = active[~complete & (bound[active] <= limit)]
        return best, best_j, work


def _nearest_chamfer_kdtree(x: np.ndarray, y: np.ndarray, counts: dict | None = None
                            ) -> tuple[np.ndarray, np.ndarray]:
    """For each set of ``x``, the nearest set of ``y`` by Chamfer distance, exactly.

    The same result as ``d = _pairwise_chamfer_kdtree(x, y, False)`` followed by
    ``d.argmin(axis=1)``, bit for bit, at a small fraction of its nearest-neighbour queries:
    an exact branch and bound over the candidates ``y[j]`` of each row ``x[i]`` (rows in
    threads). ``CD = sum_x d(x, Y)^2 / P + sum_y d(y, X)^2 / Q`` has non-negative terms, so
    exact terms for some points and lower bounds for the others bound it from below.

    1. Every set is cut into :data:`_CENTRES` clusters (:class:`_Clustered`). For every
       candidate, the centres' nearest-neighbour distances are computed exactly, both ways;
       each other point ``p`` of a cluster with centre ``c`` is bounded by
       ``max(0, d(c) - |p - c|)`` (triangle inequality) and estimated by ``d(c)``. The sums
       give each candidate a lower bound and an estimate of its distance.
    2. The candidate of smallest estimate is computed in full (as the brute force does):
       its distance is the bar. A candidate whose lower bound exceeds the bar by more than a
       relative slack (``1e-9``, far above the rounding of the float sums) can neither reach
       nor tie it and is dropped. The others are refined together in rounds: each evaluates
       whole clusters exactly, the largest estimated gain per point first and as many as its
       estimate says it takes to pass the bar, and is dropped as soon as its bound does.
    3. A candidate with every cluster evaluated has its distance computed as
       :func:`_chamfer_from_nn` of its distances put back in the sets' point order: the very
       arrays and sums of the KD-tree backend (a cKDTree query answers each point on its
       own). If it beats the bar, it becomes the bar. The smallest distance wins, the
       smaller index on ties.

    Parameters
    ----------
    x : (N, P, 3) float64; y : (T, Q, 3) float64, T >= 1.
    counts : dict, optional
        Filled with the work done: ``point_queries`` (nearest-neighbour queries made),
        ``brute_point_queries`` (``N * T * (P + Q)``, the brute force's), ``refined``
        (candidates that passed step 1), ``full`` (candidates computed in full, the rows'
        first ones included) and ``rounds`` (refinement rounds), each summed over the rows.

    Returns
    -------
    distance : (N,) float64, squared world units; index : (N,) int64.
    """
    n, p, _ = x.shape
    t, q, _ = y.shape
    if p == 0 or q == 0:  # nothing to cluster: the brute force's answer (NaN distances)
        d = _pairwise_chamfer_kdtree(x, y, False)
        index = d.argmin(axis=1) if n else np.zeros(0, dtype=np.int64)
        rows = [(d[i, index[i]], index[i], np.array([t * (p + q), 0, t, 0])) for i in range(n)]
    else:
        with ThreadPoolExecutor(max_workers=max(1, torch.get_num_threads())) as pool:
            rows = list(pool.map(_NearestSearch(x, y, pool).row, range(n)))
    if counts is not None:
        work = np.sum([r[2] for r in rows], axis=0) if rows else np.zeros(4, np.int64)
        counts.update(point_queries=int(work[0]), brute_point_queries=n * t * (p + q), refined=int(work[1]),
                      full=int(work[2]), rounds=int(work[3]))
    return (np.array([r[0] for r in rows], dtype=np.float64),
            np.array([r[1] for r in rows], dtype=np.int64))


def _backend(x, device=None, backend: str = "auto") -> tuple[str, object]:
    """The backend (``"torch"`` or ``"kdtree"``) and compute device :func:`pairwise_chamfer`
    uses for ``x`` with these arguments (see there)."""
    if device is None:
        device = x.device if isinstance(x, torch.Tensor) else "cpu"
    if backend == "auto":
        backend = "kdtree" if torch.device(device).type == "cpu" else "torch"
    if backend not in ("torch", "kdtree"):
        raise ValueError(f"unknown backend {backend!r}; expected 'torch' or 'kdtree'")
    return backend, device


def _float64_sets(x) -> np.ndarray:
    """``(N, P, 3)`` point sets as the KD-tree backend computes with them: a float64 numpy
    array on the host (float32 values converted exactly)."""
    xn = _as_points(x).cpu().numpy().astype(np.float64)
    if xn.ndim != 3:
        raise ValueError("pairwise_chamfer expects (N, P, 3) and (M, Q, 3) sets")
    return xn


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
    backend, device = _backend(x, device, backend)
    if backend == "torch":
        xt = _as_points(x, device)
        yt = xt if symmetric else _as_points(y, device)
        if xt.dtype != yt.dtype:
            xt, yt = xt.to(torch.float32), yt.to(torch.float32)
        if xt.dim() != 3 or yt.dim() != 3:
            raise ValueError("pairwise_chamfer expects (N, P, 3) and (M, Q, 3) sets")
        out = _pairwise_chamfer_torch(xt, yt, symmetric, chunk)
    else:
        xn = _float64_sets(x)
        yn = xn if symmetric else _float64_sets(y)
        out = torch.from_numpy(_pairwise_chamfer_kdtree(xn, yn, symmetric))
    if symmetric:
        out = 0.5 * (out + out.T)  # the diagonal blocks' two halves differ by rounding
        out.fill_diagonal_(0.0)
    return out if torch_out else out.cpu().numpy()

