"""Tests of paper_repro.spectral: the identities of a Fourier split, on fields of known modes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from paper_repro import spectral
from paper_repro.grid import grid_points
from paper_repro.spectral import (
    MASKS,
    band_energy,
    highpass,
    lowpass,
    mode_mask,
    radial_power_spectrum,
    split,
)

R = 16
C = 3


def random_batch(b: int = 3, r: int = R, dtype=np.float64, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal((b, r, r, r)).astype(dtype)


def plane_wave(r: int, k: tuple[int, int, int], phase: float = 0.0) -> np.ndarray:
    """``cos(2 pi k . x + phase)`` sampled at the cell centres of the project's grid."""
    p = grid_points(r)
    return np.cos(2 * np.pi * (p @ np.asarray(k, dtype=np.float64)) + phase).reshape(r, r, r)


# --- identities -------------------------------------------------------------------------------


@pytest.mark.parametrize("mask", MASKS)
def test_low_plus_high_is_input(mask):
    x = random_batch()
    low, high = split(x, C, mask)
    np.testing.assert_allclose(low + high, x, atol=1e-12)
    np.testing.assert_allclose(highpass(x, C, mask), high, atol=1e-12)
    xt = torch.from_numpy(x)
    lt, ht = split(xt, C, mask)
    torch.testing.assert_close(lt + ht, xt, atol=1e-12, rtol=0)


@pytest.mark.parametrize("mask", ["box", "sphere"])
def test_lowpass_is_idempotent_and_highpass_kills_low(mask):
    x = random_batch()
    low = lowpass(x, C, mask)
    np.testing.assert_allclose(lowpass(low, C, mask), low, atol=1e-12)
    np.testing.assert_allclose(lowpass(highpass(x, C, mask), C, mask), 0.0, atol=1e-12)


@pytest.mark.parametrize("mask", ["box_asym", "gaussian"])
def test_weighted_masks_are_not_projections(mask):
    x = random_batch()
    low = lowpass(x, C, mask)
    assert np.abs(lowpass(low, C, mask) - low).max() > 1e-3


@pytest.mark.parametrize("mask", MASKS)
def test_output_is_real_and_matches_complex_fft(mask):
    """The rfft route equals Re(ifftn(w * fftn(x))) with the documented full-spectrum weights,
    and for these Hermitian weights the complex route's imaginary part vanishes."""
    x = random_batch(b=2)
    w = mode_mask(R, C, mask)
    ref = np.fft.ifftn(w * np.fft.fftn(x, axes=(1, 2, 3)), axes=(1, 2, 3))
    assert np.abs(ref.imag).max() < 1e-12
    low = lowpass(x, C, mask)
    assert low.dtype == np.float64 and not np.iscomplexobj(low)
    np.testing.assert_allclose(low, ref.real, atol=1e-12)
    lt = lowpass(torch.from_numpy(x), C, mask)
    assert lt.dtype == torch.float64 and not lt.is_complex()


def test_box_asym_is_the_real_part_of_the_original_asymmetric_filter():
    """The original code zeroed every mode outside -c..c-1 on a complex FFT; its real part is
    what ``box_asym`` returns."""
    x = random_batch(b=2)
    k = np.fft.fftfreq(R, 1.0 / R).round()
    inside = (k >= -C) & (k <= C - 1)
    raw = (inside[:, None, None] & inside[None, :, None] & inside[None, None, :]).astype(float)
    ref = np.fft.ifftn(raw * np.fft.fftn(x, axes=(1, 2, 3)), axes=(1, 2, 3))
    assert np.abs(ref.imag).max() > 1e-3  # the raw mask does not give a real field
    np.testing.assert_allclose(lowpass(x, C, "box_asym"), ref.real, atol=1e-12)


# --- exact mode counts --------------------------------------------------------------------------


def test_box_mode_count_matches_the_paper():
    m = mode_mask(64, 8, "box")
    assert m.sum() == 17**3
    assert set(np.unique(m)) == {0.0, 1.0}
    # The paper's high band: any axis with a mode in [-32, -9] U [9, 31].
    k = np.fft.fftfreq(64, 1.0 / 64).round()
    high_axis = (np.abs(k) >= 9)
    high = high_axis[:, None, None] | high_axis[None, :, None] | high_axis[None, None, :]
    np.testing.assert_array_equal(m == 0, high)
    assert sorted(k[high_axis].astype(int)) == list(range(-32, -8)) + list(range(9, 32))


def test_sphere_mode_count_is_lattice_points_in_ball():
    c = 8
    expected = sum(1 for v in itertools.product(range(-c, c + 1), repeat=3) if sum(a * a for a in v) <= c * c)
    assert mode_mask(64, c, "sphere").sum() == expected
    assert mode_mask(32, 4, "sphere").sum() == 257  # |k|^2 <= 16


def test_box_asym_weights():
    c = 8
    m = mode_mask(64, c, "box_asym")
    assert m.sum() == (2 * c) ** 3  # same total weight as the original mask
    assert (m == 1).sum() == (2 * c - 1) ** 3  # the symmetric inner box
    assert (m > 0).sum() == 2 * (2 * c) ** 3 - (2 * c - 1) ** 3
    assert set(np.unique(m)) == {0.0, 0.5, 1.0}
    # Hermitian: w(k) == w(-k)
    np.testing.assert_array_equal(m, np.roll(m[::-1, ::-1, ::-1], 1, axis=(0, 1, 2)))


def test_gaussian_weights():
    m = mode_mask(32, 4, "gaussian")
    assert m[0, 0, 0] == 1.0
    assert m[4, 0, 0] == pytest.approx(np.exp(-0.5))
    assert m[3, 4, 0] == pytest.approx(np.exp(-25 / 32))


def test_unknown_mask_and_bad_input():
    with pytest.raises(ValueError, match="known: box"):
        lowpass(random_batch(), C, "cube")
    with pytest.raises(ValueError, match="non-negative"):
        mode_mask(16, -1)
    with pytest.raises(ValueError, match="expected a field"):
        lowpass(np.zeros((4, 4)), 1)


# --- fields of known modes ----------------------------------------------------------------------


def test_known_modes_split_exactly():
    r, c = 32, 4
    low_modes = [((0, 0, 0), 0.0), ((1, 2, 0), 0.3), ((4, -4, 4), 1.0), ((0, 3, -2), -np.pi / 2)]
    high_modes = [((5, 0, 0), 0.0), ((1, 2, 9), 0.7), ((16, 0, 0), 0.0), ((-3, 7, 15), 2.0)]
    low_true = sum((i + 1) * plane_wave(r, k, ph) for i, (k, ph) in enumerate(low_modes))
    high_true = sum((i + 1) * plane_wave(r, k, ph) for i, (k, ph) in enumerate(high_modes))
    low, high = split(low_true + high_true, c, "box")
    np.testing.assert_allclose(low, low_true, atol=1e-10)
    np.testing.assert_allclose(high, high_true, atol=1e-10)


def test_sphere_removes_box_corner_modes():
    r, c = 32, 4
    corner = plane_wave(r, (3, 3, 0))  # |k| = 4.24: inside the box, outside the ball
    inner = plane_wave(r, (2, 2, 2), 0.4)  # |k| = 3.46
    np.testing.assert_allclose(lowpass(corner + inner, c, "box"), corner + inner, atol=1e-10)
    np.testing.assert_allclose(lowpass(corner + inner, c, "sphere"), inner, atol=1e-10)


def test_box_asym_halves_a_real_cosine_at_the_cutoff():
    r, c = 32, 4
    edge = plane_wave(r, (c, 0, 0), 0.3)  # holds +c (dropped) and -c (kept): half survives
    inner = plane_wave(r, (c - 1, 1 - c, 2), 1.0)
    np.testing.assert_allclose(lowpass(edge + inner, c, "box_asym"), 0.5 * edge + inner, atol=1e-10)


def test_gaussian_scales_each_mode():
    r, c = 32, 4
    k = (2, 3, 1)
    wave = plane_wave(r, k, 0.2)
    np.testing.assert_allclose(lowpass(wave, c, "gaussian"), np.exp(-14 / 32) * wave, atol=1e-10)


# --- array types, shapes, dtypes ----------------------------------------------------------------


@pytest.mark.parametrize("mask", MASKS)
def test_numpy_torch_agree(mask):
    x = random_batch(dtype=np.float32)
    low_np = lowpass(x, C, mask)
    low_t = lowpass(torch.from_numpy(x), C, mask)
    assert low_np.dtype == np.float32 and low_t.dtype == torch.float32
    np.testing.assert_allclose(low_t.numpy(), low_np, atol=1e-5)


def test_batch_matches_single_fields_and_channel_axis():
    x = random_batch(b=3)
    batch = lowpass(x, C)
    for i in range(3):
        np.testing.assert_allclose(batch[i], lowpass(x[i], C), atol=1e-12)
    xt = torch.from_numpy(x)[:, None]  # (B, 1, R, R, R)
    out = lowpass(xt, C)
    assert out.shape == xt.shape
    np.testing.assert_allclose(out[:, 0].numpy(), batch, atol=1e-12)


def test_dtypes_are_kept():
    x = random_batch(b=1)[0]
    assert lowpass(x.astype(np.float32), C).dtype == np.float32
    assert lowpass((x > 0), C).dtype == np.float64
    assert lowpass(torch.from_numpy(x).half(), C).dtype == torch.float16
    assert lowpass(torch.from_numpy(x > 0).int(), C).dtype == torch.float32


def test_torch_lowpass_is_differentiable():
    x = torch.from_numpy(random_batch(b=1)).requires_grad_()
    w = torch.randn_like(x)
    (lowpass(x, C) * w).sum().backward()
    # lowpass is self-adjoint, so the gradient is lowpass(w)
    torch.testing.assert_close(x.grad, lowpass(w, C))


def test_masks_are_cached():
    spectral._half_mask_np.cache_clear()
    x = random_batch(b=1)
    lowpass(x, C)
    lowpass(x, C)
    info = spectral._half_mask_np.cache_info()
    assert info.misses == 1 and info.hits == 1


# --- analysis -----------------------------------------------------------------------------------


@pytest.mark.parametrize("mask", ["box", "sphere"])
def test_band_energy_parseval(mask):
    x = random_batch(b=4)
    low_e, high_e = band_energy(x, C, mask)
    assert low_e.shape == (4,) and high_e.shape == (4,)
    np.testing.assert_allclose(low_e + high_e, (x**2).mean(axis=(1, 2, 3)), rtol=1e-12)
    low, high = split(x, C, mask)
    np.testing.assert_allclose(low_e, (low**2).mean(axis=(1, 2, 3)), rtol=1e-10)
    np.testing.assert_allclose(high_e, (high**2).mean(axis=(1, 2, 3)), rtol=1e-10)


@pytest.mark.parametrize("mask", ["box_asym", "gaussian"])
def test_band_energy_weighted_masks_sum_to_total(mask):
    x = random_batch(b=2)
    low_e, high_e = band_energy(torch.from_numpy(x), C, mask)
    np.testing.assert_allclose(low_e + high_e, (x**2).mean(axis=(1, 2, 3)), rtol=1e-12)
    assert np.all(low_e > 0) and np.all(high_e > 0)


def test_band_energy_of_single_field_and_known_modes():
    r, c = 32, 4
    x = 2.0 * plane_wave(r, (1, 2, 3), 0.1) + plane_wave(r, (0, 9, 0))
    low_e, high_e = band_energy(x, c)
    assert np.ndim(low_e) == 0
    assert low_e == pytest.approx(2.0)  # mean(a^2 cos^2) = a^2 / 2
    assert high_e == pytest.approx(0.5)


def test_radial_power_spectrum_of_a_plane_wave():
    r = 32
    x = plane_wave(r, (3, 4, 0), 0.5)  # |k| = 5
    k, power = radial_power_spectrum(torch.from_numpy(x)[None, None])
    assert k[0] == 0 and np.all(np.diff(k) == 1)
    assert k[-1] == np.rint(np.sqrt(3) * r / 2)
    f = np.fft.fftfreq(r, 1.0 / r)
    shells = np.rint(np.sqrt(f[:, None, None] ** 2 + f[None, :, None] ** 2 + f[None, None, :] ** 2))
    count5 = (shells == 5).sum()
    assert power[5] == pytest.approx(0.5 / count5)  # mean(cos^2) spread over shell 5
    np.testing.assert_allclose(np.delete(power, 5), 0.0, atol=1e-25)


def test_radial_power_spectrum_parseval_and_batch_average():
    x = random_batch(b=3)
    k, power = radial_power_spectrum(x)
    f = np.fft.fftfreq(R, 1.0 / R)
    shells = np.rint(np.sqrt(f[:, None, None] ** 2 + f[None, :, None] ** 2 + f[None, None, :] ** 2))
    counts = np.bincount(shells.astype(int).ravel())
    np.testing.assert_allclose((power * counts).sum(), (x**2).mean(), rtol=1e-12)
    singles = np.mean([radial_power_spectrum(x[i])[1] for i in range(3)], axis=0)
    np.testing.assert_allclose(power, singles, rtol=1e-12)
