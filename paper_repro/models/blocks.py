"""Layers shared by the LFG, the HFG and the voxel baseline, defined once.

Every stride-2 layer here changes the resolution by exactly a factor of two, for kernel 4
(pix2pix, the original LFG code) and kernel 5 (the paper's LFG) alike:

- :func:`down_conv`: ``Conv3d(k, stride=2, padding=(k - 1) // 2)``, ``n -> n / 2`` for even n;
- :func:`up_conv`: ``ConvTranspose3d(k, stride=2, padding=(k - 1) // 2,
  output_padding=k % 2)``, ``n -> 2 n`` (kernel 5: padding 2, output padding 1);
- :func:`resize_conv`: nearest-neighbour doubling, then a stride-1 ``Conv3d`` of odd kernel,
  ``n -> 2 n`` without the up-convolution's checkerboard (the HFG's ``output_upsample``).

A bias is dropped wherever BatchNorm follows, since the norm's shift subsumes it.

:class:`GemmConvTranspose3d` is a drop-in ``nn.ConvTranspose3d`` (same parameters, same
``state_dict``, same output to float rounding) for up-convolutions with very few output
channels, such as the last layers of the LFG and the HFG (to 1 channel at 64^3), which
oneDNN runs several times below the machine's convolution throughput on CPU.
"""

from __future__ import annotations

import torch
import torch.nn as nn

__all__ = [
    "LEAKY_SLOPE",
    "down_conv",
    "up_conv",
    "resize_conv",
    "down_block",
    "up_block",
    "NARROW_OUT",
    "GemmConvTranspose3d",
    "init_weights",
]

#: Slope of every LeakyReLU (paper Eq. 4: 0.2).
LEAKY_SLOPE = 0.2

#: Up-convolutions with fewer output channels than this use :class:`GemmConvTranspose3d`
#: (oneDNN fills an AVX2 register with 8 output channels).
NARROW_OUT = 8


def _halving_padding(kernel_size: int) -> int:
    if kernel_size < 2:
        raise ValueError(f"a stride-2 kernel must be at least 2 wide, got {kernel_size}")
    return (kernel_size - 1) // 2


def down_conv(cin: int, cout: int, kernel_size: int, *, bias: bool = True) -> nn.Conv3d:
    """Stride-2 ``Conv3d`` that exactly halves an even resolution. (B, cin, n, n, n) -> (B, cout, n/2, ...)."""
    return nn.Conv3d(cin, cout, kernel_size, stride=2, padding=_halving_padding(kernel_size), bias=bias)


def up_conv(cin: int, cout: int, kernel_size: int, *, bias: bool = True) -> nn.ConvTranspose3d:
    """Stride-2 ``ConvTranspose3d`` that exactly doubles the resolution.

    (B, cin, n, n, n) -> (B, cout, 2n, 2n, 2n). Below :data:`NARROW_OUT` output channels
    it is a :class:`GemmConvTranspose3d`: the same layer, computed faster on CPU.
    """
    cls = GemmConvTranspose3d if cout < NARROW_OUT else nn.ConvTranspose3d
    p = _halving_padding(kernel_size)
    return cls(cin, cout, kernel_size, stride=2, padding=p, output_padding=kernel_size % 2, bias=bias)


def resize_conv(cin: int, cout: int, kernel_size: int, *, bias: bool = True) -> nn.Sequential:
    """Nearest-neighbour doubling, then a stride-1 ``Conv3d`` of odd kernel (``kernel_size``, or
    ``kernel_size - 1`` when even) with 'same' padding: (B, cin, n, n, n) -> (B, cout, 2n, 2n,
    2n), like :func:`up_conv`, without its checkerboard at the output's Nyquist frequency."""
    k = kernel_size if kernel_size % 2 else kernel_size - 1
    if k < 1:
        raise ValueError(f"a resize convolution needs a kernel of at least 1, got {kernel_size}")
    return nn.Sequential(nn.Upsample(scale_factor=2, mode="nearest"),
                         nn.Conv3d(cin, cout, k, stride=1, padding=k // 2, bias=bias))


def down_block(cin: int, cout: int, kernel_size: int, norm: bool = True) -> nn.Sequential:
    """``down_conv`` -> BatchNorm3d (if ``norm``) -> LeakyReLU(0.2). Halves the resolution."""
    layers: list[nn.Module] = [down_conv(cin, cout, kernel_size, bias=not norm)]
    if norm:
        layers.append(nn.BatchNorm3d(cout))
    layers.append(nn.LeakyReLU(LEAKY_SLOPE, inplace=True))
    return nn.Sequential(*layers)


def up_block(cin: int, cout: int, kernel_size: int) -> nn.Sequential:
    """``up_conv`` -> BatchNorm3d -> ReLU. Doubles the resolution."""
    return nn.Sequential(
        up_conv(cin, cout, kernel_size, bias=False),
        nn.BatchNorm3d(cout),
        nn.ReLU(inplace=True),
    )


class GemmConvTranspose3d(nn.ConvTranspose3d):
    """``nn.ConvTranspose3d`` that runs ATen's own GEMM + col2vol kernel on CPU.

    Same parameters, ``state_dict``, autograd and output (to float rounding: only the
    summation order differs) as ``nn.ConvTranspose3d``. On CPU, torch sends transposed
    convolutions to oneDNN, whose kernels vectorise over output channels (8 floats per AVX2
    register): with one output channel 7/8 of every multiply-add is wasted, and the LFG's
    last layer (64 -> 1 channel, 32^3 -> 64^3) runs at under a tenth of the other layers'
    GFLOP/s.
    ATen's ``slow_conv_transpose3d`` instead multiplies ``(cout k^3, cin)`` by
    ``(cin, n^3)`` in one MKL GEMM and scatters the columns (col2vol), which does not care
    how narrow the output is. For wide outputs oneDNN is faster, so :func:`up_conv` only
    picks this class below :data:`NARROW_OUT` output channels. Other devices, dtypes that
    differ from the weight's (autocast) and ``output_size`` use ``nn.ConvTranspose3d``.
    """

    def forward(self, x: torch.Tensor, output_size=None) -> torch.Tensor:
        if output_size is not None or x.device.type != "cpu" or x.dtype != self.weight.dtype or self.groups != 1:
            return super().forward(x, output_size)
        return torch.ops.aten.slow_conv_transpose3d(
            x, self.weight, self.kernel_size, self.bias, self.stride, self.padding, self.output_padding, self.dilation
        )


def init_weights(module: nn.Module) -> None:
    """DCGAN initialisation, for ``net.apply(init_weights)``.

    Convolution, transposed convolution and linear weights ~ N(0, 0.02), biases 0;
    BatchNorm scales ~ N(1, 0.02), shifts 0. Uses torch's global RNG, so ``torch.manual_seed``
    before building a network makes it reproducible.
    """
    if isinstance(module, (nn.Conv3d, nn.ConvTranspose3d, nn.Linear)):
        nn.init.normal_(module.weight, 0.0, 0.02)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
    elif isinstance(module, nn.modules.batchnorm._BatchNorm):
        nn.init.normal_(module.weight, 1.0, 0.02)
        nn.init.zeros_(module.bias)
