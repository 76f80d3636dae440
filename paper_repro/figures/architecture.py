"""Paper Figs. 1 and 2: the LFG and HFG block diagrams, drawn from the networks themselves.

The diagrams are not drawn by hand: :func:`paper_repro.models.layers.record_networks` runs
one forward pass through the pair :func:`paper_repro.models.build_models` builds for a
profile and records each layer as a :class:`~paper_repro.models.layers.Layer`, and the
figure functions draw those layers: a tensor is a box whose height grows with ``log2`` of
its resolution and whose width with ``log2`` of its channels, labelled ``C×R³``; an arrow is
a layer, labelled with its kernel and stride.

- :func:`lfg_architecture_figure` (Fig. 1): ``z -> C0×4³ -> ... -> 1×R³``, the test-time
  Fourier low-pass (cutoff and mask from ``profile.spectral``), and the mirror discriminator.
- :func:`hfg_architecture_figure` (Fig. 2): the 3D pix2pix U-Net with its skip connections,
  and the PatchGAN discriminator with its grid of patch logits and their receptive field.

At the paper profile Fig. 1 reads ``z ∈ ℝ²⁰⁰ -> 512×4³ -> 256×8³ -> 128×16³ -> 64×32³ ->
1×64³``, as the paper's Sec. 4.1 states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Polygon, Rectangle

from ..config import Profile
from ..models import Layer, receptive_field, record_networks, shape_label, skip_connections
from .layout import bare_axis

__all__ = ["lfg_architecture_figure", "hfg_architecture_figure"]


#: Inches per unit of the diagrams' data coordinates (the figure is sized from its content).
UNIT = 0.42

#: Face colours of a tensor by what made it.
COLORS = {
    "input": "#cfd8dc",
    "linear": "#b0bec5",
    "conv": "#90caf9",
    "up-conv": "#ffcc80",
    "output": "#a5d6a7",
    "lowpass": "#e1bee7",
}

_SUPERSCRIPT = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")  # the exponent of ``z ∈ ℝ²⁰⁰``
_LABEL_SIZE = 8.5  # shape labels under the boxes, points
_OP_SIZE = 7.5  # layer labels on the arrows, points
_LINE = 1.25  # line height, in font sizes


def _text_size(text: str, size: float) -> tuple[float, float]:
    """Rough (width, height) of ``text`` at ``size`` points, in data units."""
    lines = text.split("\n")
    per_unit = 72.0 * UNIT
    return max(map(len, lines)) * 0.53 * size / per_unit, len(lines) * _LINE * size / per_unit


def _box_size(shape: Sequence[int]) -> tuple[float, float, float, float]:
    """(width, height, depth dx, depth dy) of a tensor's box: height grows with ``log2`` of the
    resolution, width with ``log2`` of the channels; a vector ``(n,)`` is a flat bar."""
    if len(shape) == 1:
        return 0.22, 0.35 + 0.12 * math.log2(max(shape[0], 1)), 0.0, 0.0
    channels, side = shape[0], max(shape[1:])
    h = 0.35 + 0.32 * math.log2(side)
    return 0.14 + 0.09 * math.log2(channels), h, 0.32 * h, 0.24 * h


def _shade(color: str, amount: float) -> tuple[float, float, float]:
    """``color`` mixed with white (``amount > 0``) or black (``amount < 0``)."""
    rgb = to_rgb(color)
    target = 1.0 if amount > 0 else 0.0
    return tuple(c + (target - c) * abs(amount) for c in rgb)


class _Canvas:
    """One axis in data units (:data:`UNIT` inches each) that remembers what was drawn where,
    so that the figure can be cut to its content."""

    def __init__(self) -> None:
        self.fig = Figure()
        self.ax = self.fig.add_axes((0, 0, 1, 1))
        bare_axis(self.ax)
        self.x0 = self.y0 = math.inf
        self.x1 = self.y1 = -math.inf

    def grow(self, x0: float, y0: float, x1: float, y1: float) -> None:
        self.x0, self.y0 = min(self.x0, x0), min(self.y0, y0)
        self.x1, self.y1 = max(self.x1, x1), max(self.y1, y1)

    def text(self, x: float, y: float, s: str, *, size: float = _LABEL_SIZE, ha: str = "center", va: str = "center",
             **kwargs) -> None:
        w, h = _text_size(s, size)
        left = {"left": x, "center": x - w / 2, "right": x - w}[ha]
        bottom = {"bottom": y, "center": y - h / 2, "top": y - h, "baseline": y}[va]
        self.grow(left, bottom, left + w, bottom + h)
        self.ax.text(x, y, s, fontsize=size, ha=ha, va=va, linespacing=1.15, **kwargs)

    def tensor(self, x: float, yc: float, shape: Sequence[int], color: str, label: str | None = None,
               caption: str | None = None) -> tuple[float, float, float, float]:
        """A box for a tensor of per-sample ``shape``, its front face's left edge at ``x`` and
        its footprint centred on ``yc``; ``label`` (default its shape) under it, ``caption``
        above. Returns the footprint ``(x0, y0, x1, y1)``."""
        w, h, dx, dy = _box_size(shape)
        y = yc - (h + dy) / 2
        front = Rectangle((x, y), w, h, facecolor=color, edgecolor="0.25", lw=0.7)
        top = Polygon([(x, y + h), (x + dx, y + h + dy), (x + w + dx, y + h + dy), (x + w, y + h)],
                      facecolor=_shade(color, 0.45), edgecolor="0.25", lw=0.7)
        side = Polygon([(x + w, y), (x + w + dx, y + dy), (x + w + dx, y + h + dy), (x + w, y + h)],
                       facecolor=_shade(color, -0.18), edgecolor="0.25", lw=0.7)
        for patch in (front, top, side):
            self.ax.add_patch(patch)
        box = (x, y, x + w + dx, y + h + dy)
        self.grow(*box)
        mid = x + (w + dx) / 2
        self.text(mid, y - 0.1, shape_label(shape) if label is None else label, va="top")
        if caption:
            self.text(mid, y + h + dy + 0.1, caption, va="bottom", style="italic")
        return box

    def op_box(self, x: float, yc: float, text: str, color: str) -> tuple[float, float, float, float]:
        """A rounded box for an operation that is not a layer (the low-pass). Returns its extent."""
        w, h = _text_size(text, _LABEL_SIZE)
        w, h = w + 0.35, h + 0.3
        self.ax.add_patch(FancyBboxPatch((x, yc - h / 2), w, h, boxstyle="round,pad=0.02,rounding_size=0.15",
                                         facecolor=color, edgecolor="0.25", lw=0.8))
        self.text(x + w / 2, yc, text)
        self.grow(x, yc - h / 2, x + w, yc + h / 2)
        return x, yc - h / 2, x + w, yc + h / 2

    def arrow(self, start: tuple[float, float], end: tuple[float, float], *, dashed: bool = False,
              color: str = "0.25") -> None:
        self.ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=10, lw=1.1, color=color,
                                          ls="--" if dashed else "-", shrinkA=0, shrinkB=0))

    def finish(self, margin: float = 0.25) -> Figure:
        """Fit the axis to what was drawn and size the figure to match (equal aspect)."""
        x0, y0, x1, y1 = self.x0 - margin, self.y0 - margin, self.x1 + margin, self.y1 + margin
        self.ax.set_xlim(x0, x1)
        self.ax.set_ylim(y0, y1)
        self.fig.set_size_inches((x1 - x0) * UNIT, (y1 - y0) * UNIT)
        return self.fig


def _ops_text(layer: Layer, drop: Sequence[str] = ()) -> str:
    """The arrow label of a layer: its ops in order, broken after the layer's own operation."""
    ops = [o for o in layer.ops if o not in drop]
    main = ops.index(layer.label)
    head, tail = ", ".join(ops[:main + 1]), ", ".join(ops[main + 1:])
    return head + ("\n" + tail if tail else "")


@dataclass(frozen=True)
class _Node:
    """A node of a drawn chain: a tensor of per-sample ``shape`` (``label`` under it, default
    its shape; ``caption`` above), or, without a shape, an operation box showing ``label``."""

    shape: tuple[int, ...] | None
    color: str
    label: str | None = None
    caption: str | None = None

    def width(self) -> float:
        if self.shape is None:
            return _text_size(self.label, _LABEL_SIZE)[0] + 0.35
        w, _, dx, _ = _box_size(self.shape)
        return w + dx

    def overhang(self, text: str | None) -> float:
        """How far ``text`` centred on the node sticks out on each side."""
        if self.shape is None or not text:
            return 0.0
        return max(0.0, (_text_size(text, _LABEL_SIZE)[0] - self.width()) / 2)


def _chain(canvas: _Canvas, x: float, yc: float, nodes: Sequence[_Node], arrows: Sequence[str]) -> list:
    """Draw ``nodes`` left to right on the line ``yc`` from ``x``, joined by arrows labelled
    ``arrows`` (one fewer), spaced so that no label meets another. Returns each node's
    footprint ``(x0, y0, x1, y1)``."""
    boxes = []
    for k, node in enumerate(nodes):
        if k:
            prev = nodes[k - 1]
            shape_labels = prev.overhang(prev.label or shape_label(prev.shape or ())) + node.overhang(
                node.label or shape_label(node.shape or ()))
            captions = 2 * max(prev.overhang(prev.caption), node.overhang(node.caption))  # beside the arrow label
            gap = max(1.0, _text_size(arrows[k - 1], _OP_SIZE)[0] + captions + 0.35, shape_labels + 0.3)
            start = boxes[-1][2]
            x = start + gap
            canvas.arrow((start + 0.06, yc), (x - 0.06, yc))
            canvas.text(start + gap / 2, yc + 0.1, arrows[k - 1], size=_OP_SIZE, va="bottom")
        if node.shape is None:
            boxes.append(canvas.op_box(x, yc, node.label, node.color))
        else:
            boxes.append(canvas.tensor(x, yc, node.shape, node.color, node.label, node.caption))
    return boxes


def _layer_nodes(layers: Sequence[Layer], first: _Node, last_label: str | None = None,
                 last_caption: str | None = None) -> tuple[list[_Node], list[str]]:
    """The nodes and arrow labels of a chain of layers: ``first`` (the network input), then each
    layer's output, the last in the output colour. A concatenation of the input is named by
    ``first``'s caption, so arrows leave it out."""
    nodes = [first] + [_Node(st.out_shape, COLORS[st.op]) for st in layers[:-1]]
    nodes.append(_Node(layers[-1].out_shape, COLORS["output"], last_label, last_caption))
    return nodes, [_ops_text(st, drop=("concat",)) for st in layers]


def _chain_height(shapes: Sequence[Sequence[int]]) -> float:
    """Height of the tallest box of a chain."""
    return max(_box_size(s)[1] + _box_size(s)[3] for s in shapes)


def _millions(n: int) -> str:
    return f"{n / 1e6:.2f} M" if n >= 1e5 else f"{n / 1e3:.1f} k"


#: How each low-pass mask (:data:`paper_repro.spectral.MASKS`) reads on the diagram, cutoff ``c``.
_MASK_TEXT = {
    "box": "keeps |kᵢ| ≤ {c} on every axis",
    "sphere": "keeps |k| ≤ {c}",
    "box_asym": "keeps −{c} ≤ kᵢ ≤ {c_1}",
    "gaussian": "Gaussian, σ = {c} modes",
}


def _lowpass_text(profile: Profile) -> str:
    c = profile.spectral.cutoff
    return "low-pass σ = F⁻¹ P F\n" + _MASK_TEXT[profile.spectral.mask].format(c=c, c_1=c - 1)


def _title(canvas: _Canvas, x: float, y: float, text: str, size: float = 10.0) -> None:
    canvas.text(x, y, text, size=size, ha="left", va="bottom", weight="bold")


def _row_top(yc: float, shapes: Sequence[Sequence[int]]) -> float:
    """Top of a chain row centred on ``yc``, above its captions."""
    return yc + _chain_height(shapes) / 2 + 0.55


def lfg_architecture_figure(profile: Profile) -> Figure:
    """Paper Fig. 1: the Low-Frequency Generator and its mirror discriminator, as built.

    The layers come from :func:`~paper_repro.models.layers.record_networks` (``"lfg"``), one
    forward pass of the networks of ``profile``: ``z (z_dim,) -> linear -> C0×4³ -> up-conv
    (kernel, stride 2) ... -> 1×R³`` and tanh, then the test-time Fourier low-pass with the
    cutoff and mask of ``profile.spectral`` (not part of training), whose output goes to the
    HFG; below, the discriminator ``1×R³ -> ... -> C0×4³ -> linear -> 1 logit``.

    Parameters
    ----------
    profile : e.g. ``load_profile("paper")`` (``R = 64``, widths 512-256-128-64, kernel 5).

    Returns
    -------
    matplotlib.figure.Figure sized to its content; not saved.
    """
    layers, params = record_networks("lfg", profile)
    g, d = layers["generator"], layers["discriminator"]
    canvas = _Canvas()
    z_dim = g[0].in_shape[0]
    z = _Node(g[0].in_shape, COLORS["input"], f"z ∈ ℝ{str(z_dim).translate(_SUPERSCRIPT)}", "z ~ U[−1, 1]")
    nodes, arrows = _layer_nodes(g, z, last_caption="SDF")
    nodes += [_Node(None, COLORS["lowpass"], _lowpass_text(profile)),
              _Node(g[-1].out_shape, COLORS["lowpass"], None, "low frequencies → HFG")]
    _chain(canvas, 0.0, 0.0, nodes, [*arrows, "test time", ""])
    g_shapes = [n.shape for n in nodes if n.shape is not None]
    _title(canvas, 0.0, _row_top(0.0, g_shapes),
           f"Generator G   ({_millions(params['generator'])} parameters; the low-pass is applied at test time only)")

    d_shapes = [d[0].in_shape, *(st.out_shape for st in d)]
    yd = -(_chain_height(g_shapes) / 2 + _chain_height(d_shapes) / 2 + 2.6)
    field = _Node(d[0].in_shape, COLORS["input"], None, "SDF: real or G(z)")
    _chain(canvas, 0.0, yd, *_layer_nodes(d, field, f"{shape_label(d[-1].out_shape)} logit\n(real / fake)"))
    _title(canvas, 0.0, _row_top(yd, d_shapes),
           f"Discriminator D, the mirror of G   ({_millions(params['discriminator'])} parameters)")
    _title(canvas, 0.0, canvas.y1 + 0.35, f"Fig. 1  Low-Frequency Generator (LFG), {profile.name} profile", size=12)
    _legend(canvas)
    return canvas.finish()


def _legend(canvas: _Canvas) -> None:
    """How to read the boxes and arrows, under the diagram."""
    canvas.text(canvas.x0, canvas.y0 - 0.3, "box height ∝ log₂ resolution, width ∝ log₂ channels, labelled "
                "channels×side³ per sample;  k³/s: kernel k, stride s;  shapes recorded from one forward pass",
                size=_OP_SIZE, ha="left", va="top", color="0.35")


def _unet(canvas: _Canvas, layers: Sequence[Layer], params: int) -> None:
    """The U-Net generator as a U: encoder down the left, decoder up the right, one row per
    resolution, skip connections across; the input at the top left, the output top right.

    A decoder level is drawn as the concatenation its next up-convolution reads: the copied
    skip tensors, then the up-sampled one (``torch.cat`` order is up-sampled first; the
    label gives the channels).
    """
    down = [k for k, st in enumerate(layers) if st.op == "conv"]
    up = [k for k, st in enumerate(layers) if st.op == "up-conv"]
    if not down or not up or max(down) > min(up) or len(down) + len(up) != len(layers):
        raise ValueError("a U-Net is drawn as stride-2 convolutions followed by up-convolutions")
    side0 = layers[0].in_shape[1]

    def level(shape) -> int:
        return round(math.log2(side0 / shape[1]))

    def width(shape) -> float:
        w, _, dx, _ = _box_size(shape)
        return w + dx

    def height(shape) -> float:
        _, h, _, dy = _box_size(shape)
        return h + dy

    skips = skip_connections(layers)
    # the tensors of a decoder level: the skip sources copied into the layer after k, then k's output
    copied = {k: [s for s, t in skips if t == k + 1] for k in up}
    left = {0: ("input", layers[0].in_shape)} | {level(layers[k].out_shape): (k, layers[k].out_shape) for k in down}
    right = {level(layers[k].out_shape): k for k in up}
    depth = max(left)
    members = {j: [*copied[k], k] for j, k in right.items()}
    gap = 0.05

    def group_width(j: int) -> float:
        return sum(width(layers[s].out_shape) for s in members[j]) + gap * (len(members[j]) - 1)

    def group_label(j: int) -> str:
        k = right[j]
        if not copied[k]:
            return shape_label(layers[k].out_shape)
        parts = " ⊕ ".join([*(f"{layers[s].out_shape[0]} skip" for s in copied[k]), str(layers[k].out_shape[0])])
        return f"{shape_label(layers[k + 1].in_shape)}\n({parts})"

    skip_text = "skip: copy, concat"
    skip_w = _text_size(skip_text, _OP_SIZE)[0] + 0.5
    lw = {j: max(width(shape), _text_size(shape_label(shape), _LABEL_SIZE)[0]) for j, (_, shape) in left.items()}
    rw = {j: max(group_width(j), _text_size(group_label(j), _LABEL_SIZE)[0]) for j in right}
    sx = max(1.2, *((lw[j] / 2 + rw[j] / 2 + skip_w) / (2 * (depth - j)) for j in right))
    heights = {j: max([height(left[j][1])] + [height(layers[s].out_shape) for s in members.get(j, [])])
               for j in range(depth + 1)}
    labels = {j: max(_text_size(shape_label(left[j][1]), _LABEL_SIZE)[1],
                     _text_size(group_label(j), _LABEL_SIZE)[1] if j in right else 0.0) for j in range(depth + 1)}
    ys = [0.0]
    for j in range(depth):
        ys.append(ys[-1] - (heights[j] / 2 + labels[j] + 1.1 + heights[j + 1] / 2))

    def bottom(j: int) -> float:  # under the level's labels
        return ys[j] - heights[j] / 2 - labels[j] - 0.2

    def top(j: int) -> float:
        return ys[j] + heights[j] / 2 + 0.08

    boxes = {}
    for j, (who, shape) in left.items():
        first = who == "input"
        boxes[who] = canvas.tensor(j * sx - width(shape) / 2, ys[j], shape, COLORS["input" if first else "conv"],
                                   None, "low-frequency part" if first else None)
    linear = layers[up[-1]].ops[-1] == layers[up[-1]].label  # nothing after the last up-convolution
    out_caption = "high-frequency part" + (" (linear output)" if linear else "")
    copies = {}
    for j, k in right.items():
        x = (2 * depth - j) * sx - group_width(j) / 2
        last = k == up[-1]
        for s in members[j]:
            color = COLORS["conv"] if s != k else COLORS["output" if last else "up-conv"]
            box = canvas.tensor(x, ys[j], layers[s].out_shape, color, "", out_caption if last else None)
            if s == k:
                boxes[k] = box
            else:
                copies[s] = box
            x = box[2] + gap
        canvas.text((2 * depth - j) * sx, boxes[k][1] - 0.1, group_label(j), va="top")

    for k in down:  # encoder, down the left; labels left of the arrows
        j = level(layers[k].out_shape)
        start = ((j - 1) * sx, bottom(j - 1))
        end = (j * sx - (0.25 * width(layers[k].out_shape) if j == depth else 0.0), top(j))
        canvas.arrow(start, end)
        canvas.text(min(start[0], end[0]) - 0.15, (start[1] + end[1]) / 2, _ops_text(layers[k]), size=_OP_SIZE,
                    ha="right")
    for k in up:  # decoder, up the right; labels right of the arrows
        j = level(layers[k].out_shape)
        start = ((2 * depth - j - 1) * sx + (0.25 * width(layers[k].in_shape) if j + 1 == depth else 0.0), top(j + 1))
        end = ((2 * depth - j) * sx, bottom(j))
        canvas.arrow(start, end)
        canvas.text(max(start[0], end[0]) + 0.15, (start[1] + end[1]) / 2, _ops_text(layers[k], drop=("concat",)),
                    size=_OP_SIZE, ha="left")
    for s, _ in skips:  # across the U
        a, b = boxes[s], copies[s]
        y = ys[level(layers[s].out_shape)]
        canvas.arrow((a[2] + 0.1, y), (b[0] - 0.1, y), dashed=True, color="#1565c0")
        canvas.text((a[2] + b[0]) / 2, y + 0.1, skip_text, size=_OP_SIZE, va="bottom", color="#1565c0")
    plural = "" if len(skips) == 1 else "s"
    _title(canvas, canvas.x0, canvas.y1 + 0.3,
           f"Generator G: 3D U-Net, {len(down)} levels, {len(skips)} skip connection{plural}   "
           f"({_millions(params)} parameters)")


def hfg_architecture_figure(profile: Profile) -> Figure:
    """Paper Fig. 2: the High-Frequency Generator (3D pix2pix U-Net) and its PatchGAN, as built.

    The layers come from :func:`~paper_repro.models.layers.record_networks` (``"hfg"``), one
    forward pass of the networks of ``profile`` on ``1×R³`` fields: the U-Net's stride-2
    convolutions down to ``R / 2^depth``, its up-convolutions back to ``1×R³`` (linear
    output), and each skip connection the forward pass made
    (:func:`~paper_repro.models.layers.skip_connections`), drawn across the U to the decoder
    level it is concatenated into; below, the PatchGAN: the ``(low, high)`` pair as ``2×R³``
    through its convolutions to a grid of patch logits, with the receptive field of one
    logit (:func:`~paper_repro.models.layers.receptive_field`).

    Parameters
    ----------
    profile : e.g. ``load_profile("paper")`` (``R = 64``, depth 4, kernel 4, 3 PatchGAN layers).

    Returns
    -------
    matplotlib.figure.Figure sized to its content; not saved.
    """
    layers, params = record_networks("hfg", profile)
    g, d = layers["generator"], layers["discriminator"]
    canvas = _Canvas()
    _unet(canvas, g, params["generator"])
    x0, top_of_unet = canvas.x0, canvas.y1
    d_shapes = [d[0].in_shape, *(st.out_shape for st in d)]
    yd = canvas.y0 - 1.4 - _chain_height(d_shapes) / 2
    pair = _Node(d[0].in_shape, COLORS["input"], None, "(low, high) pair")
    boxes = _chain(canvas, x0 + 0.3, yd, *_layer_nodes(d, pair, f"{shape_label(d[-1].out_shape)}\npatch logits"))
    rf, side = receptive_field(d), d[0].in_shape[1]
    canvas.text(boxes[-1][2] + 0.4, yd,
                f"one real/fake logit per patch:\neach sees a patch of {rf}³ cells of the {side}³ pair",
                ha="left", size=_LABEL_SIZE)
    _title(canvas, x0 + 0.3, _row_top(yd, d_shapes),
           f"PatchGAN discriminator D: real (low, high) or (low, G(low))   "
           f"({_millions(params['discriminator'])} parameters)")
    _title(canvas, x0 + 0.3, max(canvas.y1, top_of_unet) + 0.35,
           f"Fig. 2  High-Frequency Generator (HFG, 3D pix2pix), {profile.name} profile", size=12)
    _legend(canvas)
    return canvas.finish()
