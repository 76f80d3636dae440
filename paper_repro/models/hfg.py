"""The High-Frequency Generator and its PatchGAN discriminator (paper Sec. 4.2, Fig. 2).

A 3D pix2pix: a U-Net maps the low-frequency part of a field to its high-frequency part,
and a patch discriminator judges ``(low, high)`` pairs patch by patch.

The U-Net's output is **linear** (no tanh, unlike pix2pix): the high-frequency part is a
small signed residual, ``x - lowpass(x)``, with no natural bound, and a tanh would both
distort it and cap it at +-1.

The paper puts the encoder's LeakyReLU after each convolution and the decoder's ReLU before
each up-convolution. pix2pix puts the LeakyReLU before each down-convolution instead; the two
are the same network, because the skip tensors then only reach the decoder through its ReLU
and ``relu(leaky_relu(x)) == relu(x)``.
"""

from __future__ import annotations

import torch
import torch.nn as nn

from ..config import HFGConfig
from .blocks import down_block, init_weights, resize_conv, up_conv

__all__ = ["HFGenerator", "PatchDiscriminator"]


def _unet_widths(cfg: HFGConfig) -> list[int]:
    """Encoder width per level: base, 2 base, 4 base, ... capped at max_channels."""
    return [min(cfg.base_channels * 2**i, cfg.max_channels) for i in range(cfg.depth)]


def _check_fields(x: torch.Tensor, name: str) -> None:
    if x.dim() != 5 or x.shape[1] != 1:
        raise ValueError(f"expected {name} fields (B, 1, R, R, R), got {tuple(x.shape)}")


class HFGenerator(nn.Module):
    """``low (B, 1, R, R, R) -> high (B, 1, R, R, R)``: a 3D U-Net with skip connections.

    Encoder level ``i`` (of ``cfg.depth``): stride-2 Conv3d (kernel ``cfg.kernel_size``) to
    width ``w_i = min(base_channels * 2^i, max_channels)``, BatchNorm (not on level 0),
    LeakyReLU(0.2); resolution ``R / 2^(i+1)``. Decoder level ``i`` (innermost first):
    ReLU, stride-2 up-convolution, BatchNorm, dropout (``cfg.dropout``), then concatenation
    with the encoder output of level ``i - 1``, so the next up-convolution sees
    ``2 w_{i-1}`` channels. The outermost up-convolution goes to 1 channel with a bias and
    no activation (linear output); with ``cfg.output_upsample == "resize"`` it is a
    nearest-neighbour doubling and a stride-1 convolution instead
    (:func:`~paper_repro.models.blocks.resize_conv`).
    """

    def __init__(self, cfg: HFGConfig) -> None:
        super().__init__()
        self.cfg = cfg
        w, k = _unet_widths(cfg), cfg.kernel_size
        self.encoder = nn.ModuleList(
            down_block(1 if i == 0 else w[i - 1], w[i], k, norm=i > 0) for i in range(cfg.depth)
        )
        # decoder[i] up-samples level i's features (w_i channels at the innermost level,
        # 2 w_i with the skip elsewhere) to w_{i-1} channels at R / 2^i; decoder[0] is the
        # output layer, to 1 channel at R.
        last = resize_conv if cfg.output_upsample == "resize" else up_conv
        decoder = [nn.Sequential(nn.ReLU(), last(2 * w[0] if cfg.depth > 1 else w[0], 1, k))]
        for i in range(1, cfg.depth):
            cin = w[i] if i == cfg.depth - 1 else 2 * w[i]
            layers: list[nn.Module] = [nn.ReLU(), up_conv(cin, w[i - 1], k, bias=False), nn.BatchNorm3d(w[i - 1])]
            if cfg.dropout > 0:
                layers.append(nn.Dropout3d(cfg.dropout))
            decoder.append(nn.Sequential(*layers))
        self.decoder = nn.ModuleList(decoder)
        self.apply(init_weights)

    def forward(self, low: torch.Tensor) -> torch.Tensor:
        """``low`` (B, 1, R, R, R) -> predicted high-frequency part (B, 1, R, R, R)."""
        _check_fields(low, "low-frequency")
        skips = []
        h = low
        for enc in self.encoder:
            h = enc(h)  # level i: (B, w_i, R / 2^(i+1), ...)
            skips.append(h)
        h = skips.pop()  # innermost: (B, w_{depth-1}, R / 2^depth, ...)
        for dec in reversed(self.decoder[1:]):
            h = dec(h)  # (B, w_{i-1}, R / 2^i, ...)
            h = torch.cat([h, skips.pop()], dim=1)  # (B, 2 w_{i-1}, R / 2^i, ...)
        return self.decoder[0](h)  # (B, 1, R, R, R)


class PatchDiscriminator(nn.Module):
    """``(low, high)`` pairs ``(B, 1, R, R, R)`` each -> patch logits ``(B, 1, r, r, r)``.

    The pair ``(low, cfg.disc_high_gain * high)`` is concatenated to ``(B, 2, R, R, R)``, then
    ``cfg.disc_layers`` stride-2 Conv3d (kernel ``cfg.kernel_size``, widths ``disc_channels *
    2^i``) with LeakyReLU(0.2) and BatchNorm on all but the first, then a stride-1 ``3^3``
    convolution (padding 1) to one channel: one raw logit per patch, ``r = R / 2^disc_layers``.
    With the paper defaults (kernel 4, 3 layers) each logit sees a 38^3 patch of the 64^3 input.
    """

    def __init__(self, cfg: HFGConfig) -> None:
        super().__init__()
        self.cfg = cfg
        widths = [2] + [cfg.disc_channels * 2**i for i in range(cfg.disc_layers)]
        self.downs = nn.Sequential(
            *(down_block(widths[i], widths[i + 1], cfg.kernel_size, norm=i > 0) for i in range(cfg.disc_layers))
        )
        self.logit = nn.Conv3d(widths[-1], 1, 3, stride=1, padding=1)
        self.apply(init_weights)

    def forward(self, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
        """``low``, ``high`` (B, 1, R, R, R) -> (B, 1, R / 2^L, R / 2^L, R / 2^L) logits."""
        _check_fields(low, "low-frequency")
        _check_fields(high, "high-frequency")
        x = torch.cat([low, self.cfg.disc_high_gain * high], dim=1)  # (B, 2, R, R, R)
        return self.logit(self.downs(x))  # (B, 1, r, r, r)
