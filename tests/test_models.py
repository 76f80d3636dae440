"""Tests of paper_repro.models: shapes, ranges, parameter counts, skips, the registry.

Forward passes run at the smoke and cpu profiles; paper-size networks are only built for
their parameter counts.
"""

from __future__ import annotations

import dataclasses

import pytest
import torch
import torch.nn as nn

from paper_repro.config import HFG_OUTPUT_UPSAMPLES, ConfigError, HFGConfig, load_profile, override_profile
from paper_repro.models import (
    MODELS,
    GemmConvTranspose3d,
    HFGenerator,
    LFDiscriminator,
    LFGenerator,
    PatchDiscriminator,
    VoxelGenerator,
    build_models,
    count_parameters,
    sample_z,
)
from paper_repro.models.blocks import down_block, init_weights, up_block, up_conv

PROFILES = ["smoke", "cpu"]


@pytest.fixture(scope="module", params=PROFILES)
def profile(request):
    return load_profile(request.param)


# --- blocks -------------------------------------------------------------------------------------


@pytest.mark.parametrize("k", [3, 4, 5])
def test_blocks_halve_and_double_exactly(k):
    x = torch.randn(2, 3, 8, 8, 8)
    assert up_block(3, 5, k)(x).shape == (2, 5, 16, 16, 16)
    assert down_block(3, 5, k)(x).shape == (2, 5, 4, 4, 4)
    assert down_block(3, 5, k, norm=False)(x).shape == (2, 5, 4, 4, 4)


def test_up_conv_padding_for_the_paper_kernels():
    k5 = up_conv(4, 2, 5)
    assert (k5.padding, k5.output_padding) == ((2, 2, 2), (1, 1, 1))
    k4 = up_conv(4, 2, 4)
    assert (k4.padding, k4.output_padding) == ((1, 1, 1), (0, 0, 0))


@pytest.mark.parametrize("k", [3, 4, 5])
@pytest.mark.parametrize("cout", [1, 3])
def test_gemm_conv_transpose_equals_conv_transpose(k, cout):
    torch.manual_seed(0)
    fast = up_conv(6, cout, k)
    assert type(fast) is GemmConvTranspose3d  # narrow outputs get the GEMM kernel
    nn.init.normal_(fast.bias)
    ref = nn.ConvTranspose3d(6, cout, k, stride=2, padding=fast.padding, output_padding=fast.output_padding)
    ref.load_state_dict(fast.state_dict())  # the same parameters, the same keys
    x = torch.randn(2, 6, 5, 6, 7, dtype=torch.float64)
    ref, fast = ref.double(), fast.double()
    xa, xb = x.clone().requires_grad_(), x.clone().requires_grad_()
    ya, yb = ref(xa), fast(xb)
    assert yb.shape == ya.shape == (2, cout, 10, 12, 14)
    assert "SlowConvTranspose3D" in type(yb.grad_fn).__name__
    torch.testing.assert_close(yb, ya, rtol=0, atol=1e-12)
    g = torch.randn_like(ya)
    ya.backward(g)
    yb.backward(g)
    torch.testing.assert_close(xb.grad, xa.grad, rtol=0, atol=1e-12)
    torch.testing.assert_close(fast.weight.grad, ref.weight.grad, rtol=0, atol=1e-10)
    torch.testing.assert_close(fast.bias.grad, ref.bias.grad, rtol=0, atol=1e-10)


def test_gemm_conv_transpose_float32_and_fallbacks():
    torch.manual_seed(1)
    fast = up_conv(64, 1, 5, bias=False)
    ref = nn.ConvTranspose3d(64, 1, 5, stride=2, padding=2, output_padding=1, bias=False)
    ref.load_state_dict(fast.state_dict())
    x = torch.randn(1, 64, 8, 8, 8)
    with torch.no_grad():
        torch.testing.assert_close(fast(x), ref(x), rtol=0, atol=1e-5)  # summation order only
        # output_size is handled by nn.ConvTranspose3d's path
        torch.testing.assert_close(fast(x, output_size=[16, 16, 16]), ref(x), rtol=0, atol=1e-5)
    assert type(up_conv(64, 8, 5)) is nn.ConvTranspose3d


def test_init_weights_is_dcgan():
    torch.manual_seed(0)
    net = nn.Sequential(nn.Conv3d(64, 64, 3), nn.BatchNorm3d(4096), nn.Linear(300, 300))
    net.apply(init_weights)
    conv, bn, lin = net
    assert conv.weight.std().item() == pytest.approx(0.02, rel=0.05)
    assert abs(conv.weight.mean().item()) < 1e-3 and conv.bias.abs().max() == 0
    assert bn.weight.mean().item() == pytest.approx(1.0, abs=2e-3)
    assert bn.weight.std().item() == pytest.approx(0.02, rel=0.1) and bn.bias.abs().max() == 0
    assert lin.weight.std().item() == pytest.approx(0.02, rel=0.05)


# --- LFG and the voxel baseline -------------------------------------------------------------------


def test_sample_z():
    z = sample_z(1000, 7, seed=3)
    assert z.shape == (1000, 7) and z.dtype == torch.float32
    assert z.min() >= -1 and z.max() <= 1 and z.min() < -0.99 and z.max() > 0.99
    torch.testing.assert_close(z, sample_z(1000, 7, seed=3), rtol=0, atol=0)
    assert not torch.equal(z, sample_z(1000, 7, seed=4))
    g = torch.Generator().manual_seed(3)
    torch.testing.assert_close(sample_z(1000, 7, generator=g), z, rtol=0, atol=0)
    with pytest.raises(ValueError, match="not both"):
        sample_z(2, 2, seed=1, generator=g)


def test_lfg_shapes_and_range(profile):
    cfg = profile.lfg
    r = profile.data.resolution
    g, d = LFGenerator(cfg), LFDiscriminator(cfg)
    x = g(sample_z(2, cfg.z_dim, seed=0))
    assert x.shape == (2, 1, r, r, r)
    assert x.min() >= -1 and x.max() <= 1
    assert d(x).shape == (2,)


def test_voxel_shapes_and_range(profile):
    cfg = profile.voxel
    r = profile.data.resolution
    g, d = VoxelGenerator(cfg), LFDiscriminator(cfg)
    g.out[0].bias.data.fill_(-3.0)  # push towards 0 to see the sigmoid, not a tanh
    x = g(sample_z(2, cfg.z_dim, seed=0))
    assert x.shape == (2, 1, r, r, r)
    assert x.min() >= 0 and x.max() <= 1 and x.mean() < 0.2
    assert d(x).shape == (2,)


def test_voxel_generator_is_the_lfg_with_a_sigmoid():
    cfg = load_profile("smoke").voxel
    torch.manual_seed(0)
    lfg = LFGenerator(cfg)
    torch.manual_seed(0)
    vox = VoxelGenerator(cfg)
    assert isinstance(vox.out[-1], nn.Sigmoid) and isinstance(lfg.out[-1], nn.Tanh)
    assert type(lfg.out[0]) is GemmConvTranspose3d
    z = sample_z(2, cfg.z_dim, seed=1)
    # tanh(a) = 2 sigmoid(2a) - 1 cannot be used directly; compare the pre-activations instead.
    pre_l = lfg.out[0](lfg.ups(lfg.project_norm(lfg.project(z).view(2, -1, 4, 4, 4))))
    pre_v = vox.out[0](vox.ups(vox.project_norm(vox.project(z).view(2, -1, 4, 4, 4))))
    torch.testing.assert_close(pre_l, pre_v)
    torch.testing.assert_close(vox(z), torch.sigmoid(pre_v))


def test_discriminator_rejects_wrong_shape():
    cfg = load_profile("smoke").lfg
    with pytest.raises(ValueError, match=r"\(B, 1, 16, 16, 16\)"):
        LFDiscriminator(cfg)(torch.zeros(2, 16, 16, 16))


def test_lfg_kernel_4_option():
    cfg = dataclasses.replace(load_profile("smoke").lfg, kernel_size=4)
    g, d = LFGenerator(cfg), LFDiscriminator(cfg)
    x = g(sample_z(3, cfg.z_dim, seed=0))
    assert x.shape == (3, 1, 16, 16, 16) and d(x).shape == (3,)
    assert g.ups[0][0].kernel_size == (4, 4, 4) and g.out[0].kernel_size == (4, 4, 4)
    assert count_parameters(g) == lfg_generator_count(cfg.z_dim, cfg.channels, 4)
    assert count_parameters(d) == lfg_discriminator_count(cfg.channels, 4)


# Closed-form parameter counts. With widths c_0..c_{n-1}, latent z and kernel k:
#   generator  = z * 64 c_0                        Linear to c_0 x 4^3 (no bias: BN follows)
#              + 2 c_0                             its BatchNorm (scale, shift)
#              + sum_i (c_i c_{i+1} k^3 + 2 c_{i+1})   up-convs (no bias) + BatchNorm
#              + c_{n-1} k^3 + 1                   last up-conv to 1 channel, with bias
#   discriminator = c_{n-1} k^3 + c_{n-1}          first conv 1 -> c_{n-1}, with bias, no BN
#              + sum_i (c_{i+1} c_i k^3 + 2 c_i)   convs (no bias) + BatchNorm
#              + 64 c_0 + 1                        Linear to one logit, with bias
def lfg_generator_count(z, c, k):
    ups = sum(c[i] * c[i + 1] * k**3 + 2 * c[i + 1] for i in range(len(c) - 1))
    return z * 64 * c[0] + 2 * c[0] + ups + c[-1] * k**3 + 1


def lfg_discriminator_count(c, k):
    downs = sum(c[i + 1] * c[i] * k**3 + 2 * c[i] for i in range(len(c) - 1))
    return c[-1] * k**3 + c[-1] + downs + 64 * c[0] + 1


def test_paper_lfg_parameter_counts():
    cfg = load_profile("paper").lfg
    assert (cfg.z_dim, cfg.channels, cfg.kernel_size) == (200, (512, 256, 128, 64), 5)
    g, d = LFGenerator(cfg), LFDiscriminator(cfg)
    # 200*32768 + 1024 + (131072 + 32768 + 8192)*125 + 2*(256 + 128 + 64) + 64*125 + 1
    assert count_parameters(g) == lfg_generator_count(200, cfg.channels, 5) == 28_067_521
    # 64*125 + 64 + (8192 + 32768 + 131072)*125 + 2*(128 + 256 + 512) + 32768 + 1
    assert count_parameters(d) == lfg_discriminator_count(cfg.channels, 5) == 21_546_625
    gv = VoxelGenerator(load_profile("paper").voxel)
    assert count_parameters(gv) == lfg_generator_count(200, cfg.channels, 4)


# --- HFG --------------------------------------------------------------------------------------------


def test_hfg_shapes_and_linear_output(profile):
    cfg = profile.hfg
    r = profile.data.resolution
    g, d = HFGenerator(cfg), PatchDiscriminator(cfg)
    low = torch.randn(2, 1, r, r, r)
    high = g(low)
    assert high.shape == (2, 1, r, r, r)
    patches = d(low, high)
    p = r // 2**cfg.disc_layers
    assert patches.shape == (2, 1, p, p, p)
    g.decoder[0][-1].bias.data.fill_(5.0)  # a linear output is not bounded to [-1, 1]
    assert g(low).mean() > 4


def test_hfg_widths_double_and_cap():
    cfg = HFGConfig(base_channels=8, max_channels=32, depth=4)
    g = HFGenerator(cfg)
    assert [enc[0].out_channels for enc in g.encoder] == [8, 16, 32, 32]
    assert [dec[1].in_channels for dec in g.decoder] == [16, 32, 64, 32]
    assert g.decoder[0][1].out_channels == 1
    assert isinstance(g.encoder[0][1], nn.LeakyReLU) and not any(isinstance(m, nn.BatchNorm3d) for m in g.encoder[0])
    assert all(isinstance(m[-1], nn.LeakyReLU) for m in g.encoder)
    assert all(isinstance(m[0], nn.ReLU) for m in g.decoder)


def test_hfg_skip_connections_are_used():
    cfg = load_profile("smoke").hfg
    torch.manual_seed(0)
    g = HFGenerator(cfg).eval()
    low = torch.randn(2, 1, 16, 16, 16)
    with torch.no_grad():
        base = g(low)

    def zero_half(first: bool):
        def hook(module, args):
            (h,) = args
            h = h.clone()
            half = h.shape[1] // 2
            if first:
                h[:, :half] = 0
            else:
                h[:, half:] = 0
            return (h,)

        return hook

    for first in (True, False):  # the decoder path, then the level-0 skip
        handle = g.decoder[0].register_forward_pre_hook(zero_half(first))
        with torch.no_grad():
            changed = g(low)
        handle.remove()
        assert (changed - base).abs().max() > 1e-4


def test_hfg_output_is_local():
    """In eval mode a voxel of the input only moves nearby output voxels (a convolutional
    net, no global layers)."""
    cfg = HFGConfig(base_channels=4, max_channels=8, depth=2, disc_channels=4, disc_layers=2)
    torch.manual_seed(0)
    g = HFGenerator(cfg).eval()
    low = torch.randn(1, 1, 32, 32, 32, requires_grad=True)
    g(low)[0, 0, 2, 2, 2].backward()
    touched = low.grad[0, 0].abs() > 0
    assert touched[2, 2, 2]
    assert not touched[20:, :, :].any() and not touched[:, 20:, :].any()


def test_dropout_option():
    cfg = dataclasses.replace(load_profile("smoke").hfg, dropout=0.5)
    g = HFGenerator(cfg)
    assert any(isinstance(m, nn.Dropout3d) for m in g.modules())
    assert not any(isinstance(m, nn.Dropout3d) for m in HFGenerator(load_profile("smoke").hfg).modules())


def test_patch_discriminator_rejects_unpaired_input():
    d = PatchDiscriminator(load_profile("smoke").hfg)
    with pytest.raises(ValueError, match="high-frequency"):
        d(torch.zeros(1, 1, 16, 16, 16), torch.zeros(1, 16, 16, 16))


def test_patch_discriminator_sees_the_high_part_times_its_gain():
    cfg = load_profile("smoke").hfg
    torch.manual_seed(0)
    plain = PatchDiscriminator(cfg).eval()
    gained = PatchDiscriminator(dataclasses.replace(cfg, disc_high_gain=10.0)).eval()
    gained.load_state_dict(plain.state_dict())  # same weights, no new parameters
    low, high = torch.randn(2, 1, 16, 16, 16), 0.03 * torch.randn(2, 1, 16, 16, 16)
    torch.testing.assert_close(gained(low, high), plain(low, 10.0 * high))
    assert not torch.allclose(gained(low, high), plain(low, high))


# --- determinism, registry ---------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(MODELS))
def test_determinism_under_a_seed(kind):
    prof = load_profile("smoke")
    outs = []
    for _ in range(2):
        torch.manual_seed(123)
        g, d = build_models(kind, prof)
        if kind == "hfg":
            low = torch.randn(2, 1, 16, 16, 16, generator=torch.Generator().manual_seed(5))
            out = g(low)
            outs.append((out, d(low, out)))
        else:
            out = g(sample_z(2, 16, seed=5))
            outs.append((out, d(out)))
    torch.testing.assert_close(outs[0], outs[1], rtol=0, atol=0)


def test_registry_and_build_models():
    prof = load_profile("smoke")
    assert list(MODELS) == ["lfg", "hfg", "voxel"]
    for kind, (g_cls, d_cls) in MODELS.items():
        g, d = build_models(kind, prof)
        assert type(g) is g_cls and type(d) is d_cls
    assert build_models("lfg", prof)[0].cfg == prof.lfg
    assert build_models("voxel", prof)[0].cfg == prof.voxel
    assert build_models("hfg", prof)[1].cfg == prof.hfg
    with pytest.raises(KeyError, match="known: lfg, hfg, voxel"):
        build_models("gan", prof)


def test_count_parameters_trainable_only():
    net = nn.Linear(3, 2)
    assert count_parameters(net) == 8
    net.bias.requires_grad_(False)
    assert count_parameters(net, trainable_only=True) == 6


def test_hfg_parameter_counts_per_profile():
    """Recorded for the report; recomputed from the layer shapes."""
    for name in ("smoke", "cpu", "paper"):
        cfg = load_profile(name).hfg
        w = [min(cfg.base_channels * 2**i, cfg.max_channels) for i in range(cfg.depth)]
        k3 = cfg.kernel_size**3
        enc = k3 * w[0] + w[0] + sum(w[i - 1] * w[i] * k3 + 2 * w[i] for i in range(1, cfg.depth))
        dec_in = [w[i] if i == cfg.depth - 1 else 2 * w[i] for i in range(cfg.depth)]
        dec = 2 * w[0] * k3 + 1 if cfg.depth > 1 else w[0] * k3 + 1
        dec += sum(dec_in[i] * w[i - 1] * k3 + 2 * w[i - 1] for i in range(1, cfg.depth))
        assert count_parameters(HFGenerator(cfg)) == enc + dec


def test_hfg_resize_output_has_no_checkerboard():
    """``hfg.output_upsample``: a strided up-convolution of a constant feature map alternates
    with the output's parity (its checkerboard, at the Nyquist frequency); nearest doubling and
    a stride-1 convolution keep it constant away from the border. Shapes and parameter counts
    of both."""
    torch.manual_seed(0)
    cfg = load_profile("smoke").hfg
    k = cfg.kernel_size
    x = torch.ones(1, 8, 8, 8, 8)
    for mode in HFG_OUTPUT_UPSAMPLES:
        g = HFGenerator(dataclasses.replace(cfg, output_upsample=mode))
        last = g.decoder[0][-1]
        cin = 2 * min(cfg.base_channels, cfg.max_channels)
        layer = last if mode == "transposed" else last[-1]
        kk = k if mode == "transposed" or k % 2 else k - 1
        assert layer.weight.numel() == cin * kk**3
        out = last(torch.ones(1, cin, 8, 8, 8))[0, 0]
        assert out.shape == (16, 16, 16)
        interior = out[4:-4, 4:-4, 4:-4]
        parity = interior[0::2, 0::2, 0::2].mean() - interior[1::2, 1::2, 1::2].mean()
        if mode == "resize":
            assert torch.allclose(interior, interior.flatten()[0].expand_as(interior), atol=1e-5)
        else:
            assert parity.abs() > 1e-3
        r = load_profile("smoke").data.resolution
        assert g(torch.randn(1, 1, r, r, r)).shape == (1, 1, r, r, r)
    with pytest.raises(ConfigError, match="hfg.output_upsample"):
        override_profile(load_profile("smoke"), {"hfg": {"output_upsample": "bilinear"}})
