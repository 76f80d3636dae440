"""Metrics of fields: spectral fidelity against the data, and SDF validity.

:func:`spectral_fidelity` compares the radially averaged power spectra of generated and data
fields (the relative error of the energy per band above the cutoff, and the high-frequency
energy ratio; spectra from :mod:`paper_repro.spectral`). :func:`eikonal_error` is the mean
``| |grad f| - 1 |`` near the surface. Fields are on the grid of :mod:`paper_repro.grid`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ..geometry import gradient_norm
from ..spectral import band_energy, radial_power_spectrum

__all__ = ["spectral_fidelity", "eikonal_error"]


def spectral_fidelity(generated_fields, data_fields, cutoff: float, mask: str = "box",
                      max_k: float | None = None) -> dict:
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
        Low-pass cutoff in integer modes (8 at 64^3 in the paper). The bands compared are the
        shells ``cutoff < k <= max_k``.
    max_k : float, optional
        Last shell compared; default the grid's Nyquist mode ``R // 2``. Shells beyond it hold
        only the corner modes of the cube (``|k|`` up to ``sqrt(3) R / 2``), with almost no
        power in the data, so a relative error there says nothing about the shapes.
    mask : str
        Mask of :func:`paper_repro.spectral.lowpass` for the total high-frequency energy.

    Returns
    -------
    dict with

    * ``k`` : (K,) float64 shell wavenumbers ``0, 1, ...``;
    * ``power_generated``, ``power_data`` : (K,) radially averaged power, averaged over each
      collection;
    * ``band_k`` : (B,) the shells compared, ``cutoff < k <= max_k``;
    * ``relative_error`` : (B,) ``|E_gen - E_data| / E_data``, the relative error of the
      energy per band (a shell holds the same modes for both, so this is also the relative
      error of the power); NaN where the data's power is below ``1e-12`` of its peak
      (numerically empty bands);
    * ``mean_relative_error`` : float, mean of ``relative_error`` without the NaNs;
    * ``max_relative_error`` : float, the worst band's (power within 25 % of the data's in
      every band is ``max_relative_error <= 0.25``);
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
    nyquist = gen_shape[0] // 2 if max_k is None else max_k
    band = (k > cutoff) & (k <= nyquist)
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
        "max_relative_error": float(np.nanmax(rel)) if resolved.any() else math.nan,
        "high_energy_generated": high_gen,
        "high_energy_data": high_data,
        "high_energy_ratio": high_gen / high_data if high_data > 0 else math.nan,
    }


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
