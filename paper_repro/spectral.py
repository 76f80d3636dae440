"""The Fourier split of a field into low and high frequencies (paper Sec. 4.4).

The paper's low-pass is ``sigma(x) = F^-1(P_omega(F(x)))``: transform, zero every mode above
the cutoff, transform back. At 64^3 it keeps the integer modes ``[-8, 8]`` on every axis and
calls the rest, ``[-32, -9] U [9, 31]``, high frequency. The high-frequency part is the
remainder, ``highpass(x) = x - lowpass(x)``, so ``low + high == x`` holds for every mask.

Frequencies are integers ``k_i`` in cycles per grid side: mode ``k`` along an axis of ``n``
cells is ``exp(2 pi i k m / n)``, with ``k`` in ``-n//2 .. (n-1)//2`` (numpy's ``fftfreq``
order; for even ``n`` the Nyquist mode is ``-n/2``). The filters act on the last three axes
and work on numpy arrays and torch tensors alike, of shape ``(R, R, R)``, ``(B, R, R, R)``
or, for tensors, ``(B, 1, R, R, R)``. They use real FFTs (``rfftn`` over the last three
axes, ``irfftn`` back), so the output is real by construction; torch tensors keep autograd.

Masks
-----
``"box"``
    The paper's: keep every mode with ``|k_x|, |k_y|, |k_z| <= cutoff``; ``(2c + 1)^3`` modes.
``"sphere"``
    Keep ``|k| <= cutoff``: isotropic, no preferred axes.
``"box_asym"``
    The original code's ``-cutoff .. cutoff - 1`` on every axis (``(2c)^3`` modes of a
    complex FFT). That set is not closed under ``k -> -k`` (``-c`` is kept, ``+c`` is not),
    so on a real field it does not give a real result. We define it as what the original
    complex pipeline yields once its imaginary part is dropped, ``Re(ifftn(H * fftn(x)))``,
    which equals filtering with the Hermitian-symmetrised weights ``(H(k) + H(-k)) / 2``:
    1 on the inner box ``|k_i| <= c - 1``, 1/2 on the shell modes in the kept set or in its
    mirror but not both, 0 elsewhere. Applying the raw 0/1 mask to the half spectrum of
    ``rfftn`` instead would not be well defined: ``irfftn`` silently assumes Hermitian
    symmetry, so the result would depend on which axis is halved (that axis would lose
    ``-c``, the others keep half of it) and on how the backend discards the imaginary
    parts of the ``k_z = 0`` plane. This weighted filter is not a projection
    (``lowpass`` is not idempotent).
``"gaussian"``
    ``exp(-|k|^2 / (2 sigma^2))`` with ``sigma = cutoff`` (in modes): the smooth low-pass
    the paper's text mentions. Not a projection either.

Masks are built once per ``(shape, cutoff, mask)`` (and device and dtype, for torch) and
cached.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Union

import numpy as np
import torch

__all__ = [
    "MASKS",
    "mode_mask",
    "lowpass",
    "highpass",
    "split",
    "radial_power_spectrum",
    "band_energy",
]

#: The supported mask names.
MASKS = ("box", "sphere", "box_asym", "gaussian")

Field = Union[np.ndarray, torch.Tensor]


def _integer_freqs(n: int) -> np.ndarray:
    """Integer modes of an axis of ``n`` cells in FFT order, ``(n,)`` int64."""
    return np.fft.fftfreq(n, d=1.0 / n).round().astype(np.int64)


def _full_mask(shape: tuple[int, int, int], cutoff: float, mask: str) -> np.ndarray:
    """Weights of every mode of the full (complex) spectrum, ``shape`` float64 in FFT order."""
    if mask not in MASKS:
        raise ValueError(f"unknown spectral mask {mask!r} (known: {', '.join(MASKS)})")
    if not cutoff >= 0:
        raise ValueError(f"cutoff must be non-negative, got {cutoff}")
    kx, ky, kz = np.meshgrid(*(_integer_freqs(n) for n in shape), indexing="ij")
    k2 = kx**2 + ky**2 + kz**2
    if mask == "box":
        return (np.maximum(np.maximum(abs(kx), abs(ky)), abs(kz)) <= cutoff).astype(np.float64)
    if mask == "sphere":
        return (k2 <= cutoff**2).astype(np.float64)
    if mask == "gaussian":
        if cutoff == 0:
            return (k2 == 0).astype(np.float64)
        return np.exp(-k2 / (2.0 * cutoff**2))
    # box_asym: the kept set H and its mirror H(-k), averaged (see the module docstring).
    def inside(a: np.ndarray) -> np.ndarray:
        return (a >= -cutoff) & (a <= cutoff - 1)

    kept = inside(kx) & inside(ky) & inside(kz)
    mirrored = inside(-kx) & inside(-ky) & inside(-kz)
    return 0.5 * (kept.astype(np.float64) + mirrored.astype(np.float64))


@lru_cache(maxsize=64)
def _half_mask_np(shape: tuple[int, int, int], cutoff: float, mask: str) -> np.ndarray:
    """The mask on ``rfftn``'s half spectrum, ``(n0, n1, n2 // 2 + 1)`` float64, read-only."""
    half = _full_mask(shape, cutoff, mask)[:, :, : shape[2] // 2 + 1].copy()
    half.flags.writeable = False
    return half


@lru_cache(maxsize=64)
def _half_mask_torch(
    shape: tuple[int, int, int], cutoff: float, mask: str, device: torch.device, dtype: torch.dtype
) -> torch.Tensor:
    return torch.tensor(_half_mask_np(shape, cutoff, mask), dtype=dtype, device=device)


def mode_mask(resolution: int | tuple[int, int, int], cutoff: float, mask: str = "box") -> np.ndarray:
    """Weight of every Fourier mode that :func:`lowpass` applies.

    Parameters
    ----------
    resolution : R, or the three axis lengths.
    cutoff : the cutoff in integer modes (``sigma`` for ``"gaussian"``).
    mask : one of :data:`MASKS`.

    Returns
    -------
    (R, R, R) float64 array in numpy FFT order (``np.fft.fftfreq``; use ``np.fft.fftshift``
    to centre it): 1 for kept modes and 0 for removed ones (fractional weights for
    ``"box_asym"`` and ``"gaussian"``). For example ``mode_mask(64, 8).sum() == 17**3``.
    """
    shape = (resolution,) * 3 if np.isscalar(resolution) else tuple(resolution)
    return _full_mask(tuple(int(n) for n in shape), cutoff, mask)


def _check_field(field: Field) -> None:
    if field.ndim < 3:
        raise ValueError(f"expected a field (R, R, R) or a batch (B, R, R, R), got shape {tuple(field.shape)}")
    # One NaN would spread through the FFT to every cell of its field, silently.
    finite = bool(torch.isfinite(field).all()) if isinstance(field, torch.Tensor) else bool(
        np.isfinite(np.asarray(field)).all())
    if not finite:
        raise ValueError("the field holds NaN or infinite values; a low-pass of it would be NaN everywhere")


def lowpass(field: Field, cutoff: float, mask: str = "box") -> Field:
    """Keep the Fourier modes of ``field`` up to ``cutoff`` (paper: box, cutoff 8 at 64^3).

    Parameters
    ----------
    field : numpy array or torch tensor, (R, R, R), (B, R, R, R) or (B, 1, R, R, R);
        filtered over its last three axes (x, y, z of :mod:`paper_repro.grid`).
    cutoff : largest kept integer mode (``sigma`` in modes for ``"gaussian"``).
    mask : one of :data:`MASKS`; see the module docstring.

    Returns
    -------
    Real array or tensor of the same shape, type and device. numpy float32 stays float32 and
    float64 stays float64 (other dtypes become float64); torch float32/float64 keep their
    dtype, half precision is computed in float32 and cast back, integer tensors become
    float32. Differentiable for tensors.
    """
    _check_field(field)
    shape = tuple(int(n) for n in field.shape[-3:])
    axes = (-3, -2, -1)
    if isinstance(field, torch.Tensor):
        out_dtype = field.dtype if field.is_floating_point() else torch.float32
        x = field if field.dtype in (torch.float32, torch.float64) else field.float()
        spec = torch.fft.rfftn(x, dim=axes)
        weights = _half_mask_torch(shape, float(cutoff), mask, x.device, x.dtype)
        out = torch.fft.irfftn(spec * weights, s=shape, dim=axes)
        return out.to(out_dtype)
    x = np.asarray(field)
    if x.dtype not in (np.float32, np.float64):
        x = x.astype(np.float64)
    spec = np.fft.rfftn(x, axes=axes)
    weights = _half_mask_np(shape, float(cutoff), mask).astype(x.dtype, copy=False)
    return np.fft.irfftn(spec * weights, s=shape, axes=axes).astype(x.dtype, copy=False)


def highpass(field: Field, cutoff: float, mask: str = "box") -> Field:
    """``field - lowpass(field, cutoff, mask)``: the high-frequency part. Same conventions."""
    return split(field, cutoff, mask)[1]


def split(field: Field, cutoff: float, mask: str = "box") -> tuple[Field, Field]:
    """Split ``field`` into ``(low, high)`` with ``low + high == field`` (to rounding).

    ``low`` is :func:`lowpass`; ``high`` is the remainder. Shapes and types as
    :func:`lowpass`; this is the HFG's training pair ``(x_lf, x_hf)``.
    """
    low = lowpass(field, cutoff, mask)
    if isinstance(field, torch.Tensor):
        return low, field.to(low.dtype) - low
    return low, np.asarray(field).astype(low.dtype, copy=False) - low


# --- analysis, for figures and evaluation ---------------------------------------------------


def _batch_numpy(field: Field) -> tuple[np.ndarray, bool]:
    """``(B, n0, n1, n2)`` float64 numpy copy of a field or batch, and whether it was a batch."""
    _check_field(field)
    if isinstance(field, torch.Tensor):
        field = field.detach().to("cpu", torch.float64).numpy()
    x = np.asarray(field, dtype=np.float64)
    batched = x.ndim > 3
    return x.reshape((-1,) + x.shape[-3:]), batched


def _mode_power(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-mode power ``|F_k|^2 / N^2`` on the half spectrum, ``(B, n0, n1, m)``, and the
    multiplicity ``(m,)`` of each half-spectrum column (2 where the mirror column is implied).

    Normalised so that ``sum over the full spectrum == mean(x**2)`` (Parseval).
    """
    n = x.shape[-1]
    spec = np.fft.rfftn(x, axes=(-3, -2, -1))
    power = (spec.real**2 + spec.imag**2) / float(np.prod(x.shape[-3:])) ** 2
    mult = np.full(n // 2 + 1, 2.0)
    mult[0] = 1.0
    if n % 2 == 0:
        mult[-1] = 1.0
    return power, mult


def radial_power_spectrum(field: Field) -> tuple[np.ndarray, np.ndarray]:
    """Radially averaged power spectrum, averaged over the batch.

    Parameters
    ----------
    field : (R, R, R) or (B, R, R, R) numpy array or torch tensor (also (B, 1, R, R, R)).

    Returns
    -------
    k : (n,) float64, the integer shells ``0, 1, ...`` of ``|k|`` (a mode belongs to shell
        ``round(|k|)``); only shells that hold at least one mode.
    power : (n,) float64, mean of ``|F_k|^2 / R^6`` over the modes of each shell, averaged over
        the batch. With this normalisation ``sum(power * modes_per_shell) == mean(field**2)``.
    """
    x, _ = _batch_numpy(field)
    power, mult = _mode_power(x)
    shape = x.shape[-3:]
    f0, f1 = _integer_freqs(shape[0]), _integer_freqs(shape[1])
    f2 = np.arange(shape[2] // 2 + 1)
    kx, ky, kz = np.meshgrid(f0, f1, f2, indexing="ij")
    shell = np.rint(np.sqrt(kx**2 + ky**2 + kz**2)).astype(np.int64).ravel()
    weight = np.broadcast_to(mult, kx.shape).ravel()
    counts = np.bincount(shell, weights=weight)
    totals = np.bincount(shell, weights=(power.mean(axis=0) * mult).ravel())
    keep = counts > 0
    return np.nonzero(keep)[0].astype(np.float64), totals[keep] / counts[keep]


def band_energy(field: Field, cutoff: float, mask: str = "box") -> tuple[np.ndarray, np.ndarray]:
    """Mean energy per voxel below and above the cutoff, per sample.

    The spectrum's energy is shared between the bands by the mask's weights ``w(k)``:
    ``low = sum w |F_k|^2 / N^2``, ``high = sum (1 - w) |F_k|^2 / N^2`` (``N = R^3``), so
    ``low + high == mean(field**2)`` (Parseval). For the projecting masks (``"box"``,
    ``"sphere"``) they are ``mean(lowpass(field)**2)`` and ``mean(highpass(field)**2)``.

    Parameters
    ----------
    field : (R, R, R) or (B, R, R, R) numpy array or torch tensor (also (B, 1, R, R, R)).
    cutoff, mask : as :func:`lowpass`.

    Returns
    -------
    low_energy, high_energy : float64 numpy arrays, shape (B,) for a batch, () for a field.
    """
    x, batched = _batch_numpy(field)
    power, mult = _mode_power(x)
    w = _half_mask_np(tuple(x.shape[-3:]), float(cutoff), mask)
    low = (power * (w * mult)).sum(axis=(1, 2, 3))
    high = (power * ((1.0 - w) * mult)).sum(axis=(1, 2, 3))
    if not batched:
        return low[0], high[0]
    return low, high
