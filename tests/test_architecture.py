"""Figs. 1 and 2: the layers :mod:`paper_repro.models.layers` records agree with the networks,
and the diagrams of :mod:`paper_repro.figures.architecture` say what the layers say, without
labels running into each other.

Every expectation is computed from the profile or from the module itself (its layers, or a
forward pass of its own), never typed in, except the paper's own statement of Sec. 4.1
(``512×4×4×4`` ... ``64×64×64``), which the paper profile must reproduce.
"""

from __future__ import annotations

import itertools
from functools import lru_cache

import pytest
import torch
import torch.nn as nn
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text

from paper_repro.config import load_profile
from paper_repro.figures import hfg_architecture_figure, lfg_architecture_figure
from paper_repro.models import (
    build_models,
    network_layers,
    receptive_field,
    record_layers,
    sample_z,
    shape_label,
    skip_connections,
)

PROFILES = ("smoke", "cpu", "paper")


@lru_cache(maxsize=None)
def recorded(kind: str, name: str):
    """(profile, layers, (generator, discriminator)) of one model kind, recorded once per session;
    the networks are a fresh pair of the same profile, to check the layers against."""
    profile = load_profile(name)
    return profile, network_layers(kind, profile), build_models(kind, profile)


def layers_of(module: nn.Module) -> dict[str, nn.Module]:
    return dict(module.named_modules())


def side(shape) -> int:
    return shape[1]


# --------------------------------------------------------------------------- recording, on toy nets
class TwoBranches(nn.Module):
    """Two convolutions of the input, concatenated, then ReLU + conv in one container."""

    def __init__(self) -> None:
        super().__init__()
        self.a = nn.Sequential(nn.Conv3d(1, 2, 3, padding=1), nn.LeakyReLU(0.1))
        self.b = nn.Conv3d(1, 3, 3, stride=2, padding=1)
        self.head = nn.Sequential(nn.ReLU(), nn.Conv3d(5, 1, 1))

    def forward(self, x):
        a = self.a(x)  # (B, 2, 8, 8, 8)
        b = nn.functional.interpolate(self.b(x), scale_factor=2.0)  # (B, 3, 8, 8, 8)
        return self.head(torch.cat([a, b], dim=1))  # (B, 1, 8, 8, 8)


def test_record_follows_concatenation_and_groups_ops():
    net = TwoBranches().train()
    stages = record_layers(net, torch.zeros(2, 1, 8, 8, 8))
    assert [s.name for s in stages] == ["a.0", "b", "head.1"]
    assert [s.op for s in stages] == ["conv", "conv", "conv"]
    a, b, head = stages
    assert a.ops == ("conv 3³/1", "LReLU 0.1") and a.args == (0,) and a.sources == ()
    assert (b.kernel, b.stride, b.out_shape) == (3, 2, (3, 4, 4, 4))
    # the interpolation is no module: the head reads b's output through it, and a's through the cat
    assert head.sources == (0, 1) and head.in_shape == (5, 8, 8, 8)
    assert head.ops == ("concat", "ReLU", "conv 1³/1"), "a ReLU before the conv of its container is the conv's"
    assert skip_connections(stages) == [(0, 2)]
    assert net.training, "recording puts the module back in the mode it was in"


def test_record_sees_reshapes_between_modules():
    profile, stages, (g, d) = recorded("lfg", "smoke")
    assert stages["generator"][0].ops[:2] == ("linear", "reshape")
    assert stages["discriminator"][-1].ops[0] == "flatten"


def test_receptive_field_matches_the_gradient_of_one_output_cell():
    chain = nn.Sequential(nn.Conv3d(1, 1, 4, 2, 1), nn.Conv3d(1, 1, 4, 2, 1), nn.Conv3d(1, 1, 3, 1, 1))
    for conv in chain:
        nn.init.constant_(conv.weight, 1.0)
    x = torch.zeros(1, 1, 48, 48, 48, requires_grad=True)
    out = chain(x)
    c = out.shape[-1] // 2
    out[0, 0, c, c, c].backward()
    seen = (x.grad[0, 0].abs().sum(dim=(1, 2)) != 0).sum().item()  # cells along x that reach the output cell
    assert receptive_field(record_layers(chain, torch.zeros(1, 1, 48, 48, 48))) == seen


def test_recording_leaves_the_global_rng_alone():
    state = torch.get_rng_state()
    network_layers("hfg", load_profile("smoke"))
    assert torch.equal(torch.get_rng_state(), state), "a figure cell must not change what a later training draws"


def test_shape_label():
    assert shape_label((512, 4, 4, 4)) == "512×4³"
    assert shape_label((1, 4, 8, 8)) == "1×4×8×8"
    assert shape_label((200,)) == "200"


# --------------------------------------------------------------------------- the LFG (Fig. 1)
@pytest.mark.parametrize("name", PROFILES)
def test_lfg_stages_agree_with_the_generator(name):
    profile, stages, (g, _) = recorded("lfg", name)
    st = stages["generator"]
    cfg = profile.lfg
    ups = [s for s in st if s.op == "up-conv"]
    assert len(ups) == len(cfg.channels)
    assert st[0].op == "linear" and st[0].in_shape == (cfg.z_dim,)
    assert st[0].out_shape == (cfg.channels[0], 4, 4, 4)
    with torch.no_grad():
        out = g.eval()(sample_z(1, cfg.z_dim, seed=0))
    r = profile.data.resolution
    assert st[-1].out_shape == tuple(out.shape[1:]) == (1, r, r, r)
    layers = layers_of(g)
    for k, s in enumerate(st[1:], start=1):
        layer = layers[s.name]
        assert isinstance(layer, nn.ConvTranspose3d)
        assert (s.kernel, s.stride) == (layer.kernel_size[0], layer.stride[0]) == (cfg.kernel_size, 2)
        assert s.in_shape == st[k - 1].out_shape and s.sources == (k - 1,)
        assert (s.in_shape[0], s.out_shape[0]) == (layer.in_channels, layer.out_channels)
        assert side(s.out_shape) == 2 * side(s.in_shape)
    assert [s.out_shape[0] for s in ups] == [*cfg.channels[1:], 1]
    assert skip_connections(st) == []


@pytest.mark.parametrize("name", PROFILES)
def test_lfg_discriminator_mirrors_the_generator(name):
    profile, stages, (_, d) = recorded("lfg", name)
    gen, dis = stages["generator"], stages["discriminator"]
    convs = [s for s in dis if s.op == "conv"]
    assert [s.out_shape for s in convs] == [s.in_shape for s in reversed(gen[1:])]
    assert dis[0].in_shape == gen[-1].out_shape
    head = dis[-1]
    assert head.op == "linear" and head.out_shape == (layers_of(d)[head.name].out_features,) == (1,)
    assert head.in_shape == (layers_of(d)[head.name].in_features,)


def test_paper_lfg_reads_as_the_paper_states():
    """Paper Sec. 4.1: z in R^200, projected to 512x4x4x4, up-convolutions to 64x64x64."""
    profile, stages, _ = recorded("lfg", "paper")
    labels = [shape_label(stages["generator"][0].in_shape)] + [shape_label(s.out_shape) for s in stages["generator"]]
    assert labels == ["200", "512×4³", "256×8³", "128×16³", "64×32³", "1×64³"]


# --------------------------------------------------------------------------- the HFG (Fig. 2)
@pytest.mark.parametrize("name", PROFILES)
def test_unet_stages_and_skips_agree_with_the_module(name):
    profile, stages, (g, _) = recorded("hfg", name)
    st = stages["generator"]
    depth = profile.hfg.depth
    down = [k for k, s in enumerate(st) if s.op == "conv"]
    up = [k for k, s in enumerate(st) if s.op == "up-conv"]
    assert len(down) == len(up) == depth
    layers = layers_of(g)
    for s in st:
        layer = layers[s.name]
        assert (s.in_shape[0], s.out_shape[0]) == (layer.in_channels, layer.out_channels)
        assert (s.kernel, s.stride) == (layer.kernel_size[0], layer.stride[0])
    skips = skip_connections(st)
    assert len(skips) == depth - 1
    # one skip per encoder level but the innermost, each into the decoder level of its resolution
    assert sorted(s for s, _ in skips) == down[:-1]
    for s, t in skips:
        assert st[t].sources == (t - 1, s)
        assert st[t].in_shape == (st[t - 1].out_shape[0] + st[s].out_shape[0], *st[s].out_shape[1:])
    with torch.no_grad():
        low = torch.zeros(1, 1, *(profile.data.resolution,) * 3)
        assert st[-1].out_shape == tuple(g.eval()(low).shape[1:])


@pytest.mark.parametrize("name", PROFILES)
def test_patchgan_output_grid_is_what_the_module_gives(name):
    profile, stages, (_, d) = recorded("hfg", name)
    st = stages["discriminator"]
    r = profile.data.resolution
    with torch.no_grad():
        logits = d.eval()(torch.zeros(1, 1, r, r, r), torch.zeros(1, 1, r, r, r))
    assert st[0].args == (0, 1) and st[0].in_shape == (2, r, r, r)
    assert st[-1].out_shape == tuple(logits.shape[1:])
    assert side(st[-1].out_shape) == r // 2 ** profile.hfg.disc_layers
    assert len([s for s in st if s.stride == 2]) == profile.hfg.disc_layers


# --------------------------------------------------------------------------- the figures
def texts(fig: Figure) -> list[Text]:
    return [t for t in fig.findobj(Text) if t.get_text().strip()]


def overlapping_texts(fig: Figure) -> list[tuple[str, str]]:
    """Pairs of labels whose rendered boxes meet, and labels cut by the figure's edge."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    boxes = [(t.get_text(), t.get_window_extent(renderer).shrunk(0.98, 0.9)) for t in texts(fig)]
    bad = [(a, b) for (a, p), (b, q) in itertools.combinations(boxes, 2) if p.overlaps(q)]
    w, h = fig.bbox.width, fig.bbox.height
    return bad + [(a, "edge") for a, p in boxes if p.x0 < 0 or p.y0 < 0 or p.x1 > w or p.y1 > h]


@pytest.fixture(scope="module")
def figures():
    """name -> (lfg figure, hfg figure), each drawn once."""
    return {name: (lfg_architecture_figure(load_profile(name)), hfg_architecture_figure(load_profile(name)))
            for name in PROFILES}


@pytest.mark.parametrize("name", PROFILES)
def test_lfg_figure_labels_every_stage(figures, name):
    profile, stages, _ = recorded("lfg", name)
    fig = figures[name][0]
    assert isinstance(fig, Figure) and fig.canvas.manager is None, "built without pyplot"
    words = "\n".join(t.get_text() for t in texts(fig))
    for st in (*stages["generator"], *stages["discriminator"]):
        assert shape_label(st.out_shape) in words and st.label in words
    assert f"≤ {profile.spectral.cutoff}" in words, "the low-pass box names the profile's cutoff"
    assert profile.name in words


def test_paper_lfg_figure_reads_as_the_paper(figures):
    words = "\n".join(t.get_text() for t in texts(figures["paper"][0]))
    paper = ("z ∈ ℝ²⁰⁰", "512×4³", "256×8³", "128×16³", "64×32³", "1×64³", "up-conv 5³/2", "|kᵢ| ≤ 8")
    for label in paper:
        assert label in words


@pytest.mark.parametrize("name", PROFILES)
def test_hfg_figure_labels_levels_skips_and_patches(figures, name):
    profile, stages, _ = recorded("hfg", name)
    fig = figures[name][1]
    all_text = [t.get_text() for t in texts(fig)]
    words = "\n".join(all_text)
    g, d = stages["generator"], stages["discriminator"]
    for st in g:
        if st.op == "conv":
            assert shape_label(st.out_shape) in words
        else:
            assert shape_label(st.in_shape) in words, "a decoder level is labelled with what it concatenates"
    skips = skip_connections(g)
    assert sum("skip: copy" in t for t in all_text) == len(skips)
    assert f"{len(skips)} skip connection" in words
    assert shape_label(d[-1].out_shape) in words
    assert f"patch of {receptive_field(d)}³ cells" in words


@pytest.mark.parametrize("name", PROFILES)
def test_no_label_runs_into_another(figures, name):
    for fig in figures[name]:
        assert overlapping_texts(fig) == []
