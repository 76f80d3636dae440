"""Chamfer distance between point sets, paired or as a full matrix.

:func:`chamfer_distance` for paired point sets and :func:`pairwise_chamfer` for the ``(N, M)``
matrix between two collections, computed in blocks so memory stays bounded. Every metric on
point clouds (:mod:`paper_repro.metrics.sets`) is computed from these matrices. Distances are
in squared world units (the grid convention of :mod:`paper_repro.grid`).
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

