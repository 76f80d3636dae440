"""What a network does, recorded from one forward pass: the layers drawn as paper Figs. 1 and 2.

:func:`record_layers` runs one forward pass through a network with forward hooks on its
modules and returns what each layer did (:class:`Layer`: operation, kernel, stride, per-sample
input and output shape, the norms and activations around it, and which earlier layers feed
it, so a U-Net's skip connections are recorded, not assumed). :func:`network_layers` does so
for the pair :func:`paper_repro.models.build_models` builds for a profile
(:func:`record_networks` also counts their parameters); :func:`skip_connections`,
:func:`receptive_field` and :func:`shape_label` read the layers.
:mod:`paper_repro.figures.architecture` draws them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import torch
import torch.nn as nn
from torch.overrides import TorchFunctionMode

from ..config import Profile
from ..kinds import check_kind
from .build import build_models, count_parameters
from .lfg import sample_z

__all__ = [
    "Layer",
    "record_layers",
    "record_networks",
    "network_layers",
    "skip_connections",
    "receptive_field",
    "shape_label",
]


@dataclass(frozen=True)
class Layer:
    """One layer of a network as one forward pass ran it, with the ops grouped around it.

    Attributes
    ----------
    name : qualified name of the layer in the network (``"ups.0.0"``, ``"encoder.2.0"``).
    op : ``"linear"``, ``"conv"`` or ``"up-conv"`` (a transposed convolution).
    in_shape, out_shape : per-sample shapes (batch dropped), ``(C, D, H, W)`` for fields or
        ``(n,)`` for vectors: the input of the layer's first op and the output of its last.
    kernel, stride : of a convolution (cubic: one number each); None for a linear layer.
    ops : what the layer applies, in order, e.g. ``("concat", "ReLU", "up-conv 4³/2", "BN")``;
        ``"concat"``, ``"reshape"`` and ``"flatten"`` name wiring between modules.
    sources : indices of earlier layers whose outputs make up the input, concatenated along
        channels in this order (empty: only network inputs).
    args : indices of the network's forward arguments that feed the input directly.
    """

    name: str
    op: str
    in_shape: tuple[int, ...]
    out_shape: tuple[int, ...]
    kernel: int | None
    stride: int | None
    ops: tuple[str, ...]
    sources: tuple[int, ...]
    args: tuple[int, ...]

    @property
    def label(self) -> str:
        """The layer alone: ``"up-conv 5³/2"``, ``"conv 3³/1"`` or ``"linear"``."""
        return _layer_label(self.op, self.kernel, self.stride)


def _layer_label(op: str, kernel: int | None, stride: int | None) -> str:
    return op if kernel is None else f"{op} {kernel}³/{stride}"


def _layer_op(module: nn.Module) -> str | None:
    if isinstance(module, nn.ConvTranspose3d):
        return "up-conv"
    if isinstance(module, nn.Conv3d):
        return "conv"
    if isinstance(module, nn.Linear):
        return "linear"
    return None


def _op_label(module: nn.Module) -> str:
    """Short name of a non-layer module (norm, activation, dropout)."""
    if isinstance(module, nn.modules.batchnorm._BatchNorm):
        return "BN"
    if isinstance(module, nn.LeakyReLU):
        return f"LReLU {module.negative_slope:g}"
    if isinstance(module, nn.modules.dropout._DropoutNd):
        return f"dropout {module.p:g}"
    return {nn.ReLU: "ReLU", nn.Tanh: "tanh", nn.Sigmoid: "sigmoid"}.get(type(module), type(module).__name__)


def _cubic(value) -> int:
    """The one number of a cubic kernel or stride (``(5, 5, 5)`` -> 5)."""
    values = set(value) if isinstance(value, tuple) else {value}
    if len(values) != 1:
        raise ValueError(f"only cubic kernels and strides are drawn, got {value}")
    return int(values.pop())


def _tensors(obj):
    """The tensors in nested args / kwargs of a call (``torch.cat`` takes a list)."""
    if isinstance(obj, torch.Tensor):
        yield obj
    elif isinstance(obj, (list, tuple)):
        for item in obj:
            yield from _tensors(item)
    elif isinstance(obj, dict):
        for item in obj.values():
            yield from _tensors(item)


class _Provenance(TorchFunctionMode):
    """Carries "which recorded op produced this tensor" through every torch function call.

    ``producers`` maps ``id(tensor)`` to the producer ids of its inputs, in argument order, so
    a ``torch.cat`` of two layer outputs lists both and a ``view`` keeps its input's producer.
    Every mapped tensor is kept alive in ``keep`` so that its ``id`` is never reused.
    """

    def __init__(self, producers: dict[int, tuple[int, ...]], keep: list) -> None:
        super().__init__()
        self.producers, self.keep = producers, keep

    def __torch_function__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        if isinstance(out, torch.Tensor) and id(out) not in self.producers:
            found: list[int] = []
            for t in _tensors((args, kwargs)):
                found += [p for p in self.producers.get(id(t), ()) if p not in found]
            if found:
                self.producers[id(out)] = tuple(found)
                self.keep.append(out)
        return out


@dataclass(frozen=True)
class _Call:
    """One leaf-module call: its name, module, input producers and per-sample shapes."""

    name: str
    module: nn.Module
    producers: tuple[int, ...]
    in_shape: tuple[int, ...]
    out_shape: tuple[int, ...]


def _parent(name: str) -> str:
    return name.rsplit(".", 1)[0] if "." in name else ""


def record_layers(module: nn.Module, *inputs: torch.Tensor) -> list[Layer]:
    """The layers of ``module`` as one forward pass on ``inputs`` runs them.

    Every ``Linear``, ``Conv3d`` and ``ConvTranspose3d`` starts a layer; each other leaf
    module (norm, activation, dropout) joins the layer of its own container that follows
    it (the decoder's ReLU before its up-convolution), or else the layer before it.
    Concatenations and reshapes between modules are found by following tensors through
    every torch call, so the layers list which earlier layers feed each one.

    Parameters
    ----------
    module : the network; run once in eval mode without gradients, then put back in the
        mode it was in.
    inputs : its forward arguments, e.g. ``z`` (B, z_dim) or ``low, high`` (B, 1, R, R, R).

    Returns
    -------
    list of :class:`Layer`, in execution order.
    """
    calls: list[_Call] = []
    pending: dict[int, tuple[tuple[int, ...], tuple[int, ...]]] = {}
    producers: dict[int, tuple[int, ...]] = {id(x): (-1 - k,) for k, x in enumerate(inputs)}
    keep: list = list(inputs)

    def before(mod, args):
        x = next(_tensors(args))
        pending[id(mod)] = (producers.get(id(x), ()), tuple(x.shape[1:]))

    def after(mod, args, out):
        made, in_shape = pending.pop(id(mod))
        calls.append(_Call(names[id(mod)], mod, made, in_shape, tuple(out.shape[1:])))
        producers[id(out)] = (len(calls) - 1,)
        keep.append(out)

    names = {id(m): n for n, m in module.named_modules() if not list(m.children())}
    leaves = [m for m in module.modules() if id(m) in names]
    handles = [h for m in leaves for h in (m.register_forward_pre_hook(before), m.register_forward_hook(after))]
    was_training = module.training
    module.eval()
    try:
        with torch.no_grad(), _Provenance(producers, keep):
            module(*inputs)
    finally:
        for h in handles:
            h.remove()
        module.train(was_training)
    return _group(calls)


def _group(calls: list[_Call]) -> list[Layer]:
    """Group leaf calls into layers, one per Linear or convolution (see :func:`record_layers`)."""
    heads = [i for i, c in enumerate(calls) if _layer_op(c.module) is not None]
    if not heads:
        raise ValueError("the network has no Linear, Conv3d or ConvTranspose3d layer to draw")
    owner = {}
    for i, c in enumerate(calls):
        if i in heads:
            owner[i] = i
            continue
        nxt = next((j for j in heads if j > i), None)
        prev = next((j for j in reversed(heads) if j < i), None)
        owner[i] = nxt if nxt is not None and (prev is None or _parent(calls[nxt].name) == _parent(c.name)) else prev
    layer_of = {j: k for k, j in enumerate(heads)}
    layers: list[Layer] = []
    for j in heads:
        members = [i for i in range(len(calls)) if owner[i] == j]
        first = calls[members[0]]
        sources = tuple(dict.fromkeys(layer_of[owner[p]] for p in first.producers if p >= 0))
        args = tuple(-1 - p for p in first.producers if p < 0)
        ops: list[str] = []
        feeds = [layers[s].out_shape for s in sources]
        if len(sources) + len(args) > 1:
            ops.append("concat")
        elif len(feeds) == 1 and feeds[0] != first.in_shape:
            ops.append("flatten" if len(first.in_shape) == 1 else "reshape")
        for k, i in enumerate(members):
            c = calls[i]
            if k and calls[members[k - 1]].out_shape != c.in_shape:
                ops.append("flatten" if len(c.in_shape) == 1 else "reshape")
            op = _layer_op(c.module)
            ops.append(_op_label(c.module) if op is None else _layer_label(op, *_geometry(c.module)))
        layers.append(Layer(calls[j].name, _layer_op(calls[j].module), first.in_shape, calls[members[-1]].out_shape,
                            *_geometry(calls[j].module), tuple(ops), sources, args))
    return layers


def _geometry(module: nn.Module) -> tuple[int | None, int | None]:
    """(kernel, stride) of a convolution, (None, None) for a linear layer."""
    if isinstance(module, nn.Linear):
        return None, None
    return _cubic(module.kernel_size), _cubic(module.stride)


def _example_inputs(kind: str, role: str, profile: Profile) -> tuple[torch.Tensor, ...]:
    """Forward arguments of one sample: a latent ``(1, z_dim)`` or fields ``(1, 1, R, R, R)``.

    A latent generator maps ``z`` to a field, its discriminator scores a field; the HFG maps
    ``low`` to ``high`` and its discriminator scores ``(low, high)`` pairs.
    """
    r = profile.data.resolution
    spec = check_kind(kind)
    if role == "generator" and spec.latent:
        return (sample_z(1, spec.z_dim(profile), seed=0),)
    pair = role == "discriminator" and not spec.latent
    return tuple(torch.zeros(1, 1, r, r, r) for _ in range(2 if pair else 1))


def record_networks(kind: str, profile: Profile) -> tuple[dict[str, list[Layer]], dict[str, int]]:
    """The recorded layers and the parameter counts of ``build_models(kind, profile)``.

    The networks are built on a forked RNG, so recording leaves torch's global RNG as it was
    (a notebook that trains next draws the same numbers with or without a figure of them).

    Parameters
    ----------
    kind : ``"lfg"``, ``"hfg"`` or ``"voxel"``.
    profile : the profile whose section of that name configures the networks; one sample of
        ``profile.data.resolution`` goes through each.

    Returns
    -------
    layers : ``{"generator": [Layer, ...], "discriminator": [Layer, ...]}``.
    parameters : ``{"generator": n, "discriminator": n}``, scalar parameters of each network.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        nets = dict(zip(("generator", "discriminator"), build_models(kind, profile)))
    layers = {role: record_layers(net, *_example_inputs(kind, role, profile)) for role, net in nets.items()}
    return layers, {role: count_parameters(net) for role, net in nets.items()}


def network_layers(kind: str, profile: Profile) -> dict[str, list[Layer]]:
    """The recorded layers of the ``(generator, discriminator)`` that ``build_models`` gives:
    ``{"generator": [Layer, ...], "discriminator": [Layer, ...]}``, the first half of
    :func:`record_networks` (same parameters)."""
    return record_networks(kind, profile)[0]


def skip_connections(layers: Sequence[Layer]) -> list[tuple[int, int]]:
    """``(from, to)`` layer indices of every connection that skips ahead: a source of layer
    ``to`` other than the layer just before it."""
    return [(s, k) for k, layer in enumerate(layers) for s in layer.sources if s != k - 1]


def receptive_field(layers: Sequence[Layer]) -> int:
    """Side, in input cells, of the cube one output cell of a chain of convolutions sees:
    ``1 + sum_i (k_i - 1) * prod_{j < i} s_j``."""
    side, jump = 1, 1
    for layer in layers:
        if layer.kernel is None:
            raise ValueError(f"layer {layer.name!r} is not a convolution")
        side += (layer.kernel - 1) * jump
        jump *= layer.stride
    return side


def shape_label(shape: Sequence[int]) -> str:
    """``(512, 4, 4, 4)`` -> ``"512×4³"``; ``(1, 4, 8, 8)`` -> ``"1×4×8×8"``; ``(200,)`` -> ``"200"``."""
    shape = tuple(int(s) for s in shape)
    if len(shape) == 4 and len(set(shape[1:])) == 1:
        return f"{shape[0]}×{shape[1]}³"
    return "×".join(map(str, shape))
