"""Typed, frozen configuration with the paper's values as defaults.

A *profile* is a YAML file in ``configs/`` (``smoke``, ``cpu``, ``paper``) that overrides
some of these defaults; every key it names must exist here, or loading fails with the key's
full name. Code receives the resolved :class:`Profile` object and never walks dicts by string.

Example
-------
>>> from paper_repro.config import load_profile
>>> prof = load_profile("paper")
>>> prof.lfg.kernel_size, prof.data.resolution, prof.spectral.cutoff
(5, 64, 8)
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from .errors import ReproError, printable, shorten
from .paths import CONFIGS_DIR

__all__ = [
    "CATEGORIES",
    "check_category",
    "classes_for",
    "DataConfig",
    "SpectralConfig",
    "GeneratorConfig",
    "HFGConfig",
    "HFG_OUTPUT_UPSAMPLES",
    "TrainConfig",
    "TrainOverrides",
    "RenderConfig",
    "Profile",
    "ConfigError",
    "PROFILES",
    "SDF_MODES",
    "load_profile",
    "override_profile",
    "require_profile",
    "load_yaml",
    "check_profile_name",
    "MAX_PROFILE_BYTES",
    "MAX_YAML_NODES",
    "profile_from_dict",
    "profile_to_dict",
]

#: The paper's three ShapeNet classes, also the procedural generator's classes: the defaults
#: wherever classes are named. Any other name (:func:`check_category`) works for a dataset you
#: build from your own meshes (``paper-repro data --source meshes``).
CATEGORIES = ("chair", "table", "car")

_CLASS_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


class ConfigError(ReproError, ValueError):
    """A profile names an unknown key, has a value of the wrong type, or is inconsistent."""


def check_category(name: str) -> str:
    """``name`` if it can name a shape class (it names folders: letters, digits, ``_``, ``-``,
    ``.``, starting with a letter or digit, at most 64 characters).

    Raises
    ------
    ConfigError
        naming the bad class name.
    """
    if not isinstance(name, str) or not _CLASS_NAME.fullmatch(name):
        raise ConfigError(f"bad class name {name!r}: use letters, digits, '_', '-' or '.' "
                          "(starting with a letter or digit, at most 64 characters)")
    return name


def check_profile_name(name: str) -> str:
    """``name`` if it can name a profile: the rules of :func:`check_category`, since a
    profile's name becomes a folder (``build/samples/<profile>/...``), so it is never a path.

    Raises
    ------
    ConfigError
        naming the bad profile name.
    """
    if not isinstance(name, str) or not _CLASS_NAME.fullmatch(name):
        raise ConfigError(f"bad profile name {shorten(repr(name), 80)}: a profile is a name ({', '.join(PROFILES)}, "
                          "or letters, digits, '_', '-', '.' naming configs/<name>.yaml) or the path of an existing "
                          ".yaml file")
    return name


def classes_for(category: str) -> tuple[str, ...]:
    """The shape classes a run over ``category`` covers.

    Parameters
    ----------
    category : ``"all"``, or one class name (e.g. ``"chair"``).

    Returns
    -------
    tuple of str
        :data:`CATEGORIES` for ``"all"``, else ``(category,)``.

    Raises
    ------
    ConfigError
        for a name that cannot name a class (see :func:`check_category`).
    """
    return CATEGORIES if category == "all" else (check_category(category),)


@dataclass(frozen=True)
class DataConfig:
    """How shapes become training fields.

    Attributes
    ----------
    source : "procedural", "shapenet" (``$PAPER_REPRO_SHAPENET``) or "meshes" (a class built
        from your own folder with ``paper-repro data --source meshes``).
    resolution : grid resolution ``R`` of the SDF (paper: 64).
    count : shapes per class built from the procedural source.
    padding : :func:`paper_repro.geometry.normalize_mesh` scales the longest bounding-box
        side to ``1 - 2 * padding`` of the unit cube.
    truncation : world-unit distance mapped to +-1 when fields are scaled for the tanh
        generators: ``clip(sdf / truncation, -1, 1)``. Stored datasets keep raw distances.
    sdf_band : world units, or None. None: the builder stores the exact field everywhere.
        A band ``b >= truncation``: exact wherever ``|sdf| < b`` and ``+-b`` beyond
        (:func:`~paper_repro.geometry.mesh_to_sdf` with ``band=b``, several times faster);
        the scaled fields the generators see are the same for every ``truncation <= b``.
    split : train / val / test fractions, assigned deterministically per shape.
    seed : seed of the procedural shapes and of the split.
    min_part_voxels : procedural source: thin parts (legs, slats, posts) are at least this
        many voxels of the ``resolution^3`` grid thick (:mod:`paper_repro.data.procedural`);
        another value is another dataset (folder ``r<R>-parts<v>``).
    sdf_mode : what the stored distance measures (:data:`SDF_MODES`, the modes of
        :func:`~paper_repro.geometry.mesh_to_sdf`). ``"boundary"`` (default, the paper's Eq. 1):
        the exact distance to the boundary of the winding-number solid, ignoring faces that
        enclose nothing (inside overlapping CAD pieces, the stretch of an open sheet with no
        inside on either side). ``"faces"``: the plain distance to every face with the same
        winding-number sign: on watertight meshes without hidden faces the same field, on open
        meshes and soups too small near hidden faces (not a distance to any solid's boundary),
        but in bounded time, much faster on CAD soups. Another mode is another dataset
        (folder ``r<R>-faces``); the default keeps the identity datasets had before the setting.
    """

    source: str = "procedural"
    resolution: int = 64
    count: int = 512
    padding: float = 0.05
    truncation: float = 0.25
    sdf_band: float | None = None
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)
    seed: int = 0
    min_part_voxels: float = 2.0
    sdf_mode: str = "boundary"


#: ``data.sdf_mode`` values: the keys of :data:`paper_repro.geometry.SDF_MODES` (spelled here, since
#: the configuration does not import the geometry; a test checks that both agree).
SDF_MODES = ("boundary", "faces")


@dataclass(frozen=True)
class SpectralConfig:
    """The Fourier low-pass that splits a field (paper Sec. 4.4).

    ``cutoff`` is the largest kept integer mode; ``mask`` is ``"box"`` (paper: every
    ``|k_i| <= cutoff``), ``"sphere"`` (``|k| <= cutoff``), ``"box_asym"`` (the original
    code's ``-cutoff .. cutoff - 1``) or ``"gaussian"`` (sigma = ``cutoff`` modes).
    """

    cutoff: int = 8
    mask: str = "box"


@dataclass(frozen=True)
class GeneratorConfig:
    """An up-convolution generator and its mirror discriminator (LFG, and the voxel baseline).

    ``channels`` are the widths at 4^3, 8^3, ...; each entry is followed by one stride-2
    up-convolution, so the output resolution is ``4 * 2 ** len(channels)`` (paper:
    ``(512, 256, 128, 64)`` -> 64^3). ``kernel_size`` is the paper's 5; the original code
    used 4.
    """

    z_dim: int = 200
    channels: tuple[int, ...] = (512, 256, 128, 64)
    kernel_size: int = 5

    @property
    def resolution(self) -> int:
        return 4 * 2 ** len(self.channels)


@dataclass(frozen=True)
class HFGConfig:
    """The 3D pix2pix High-Frequency Generator and its PatchGAN discriminator.

    ``base_channels`` is the width of the first U-Net level, doubled per level up to
    ``max_channels``; ``depth`` is the number of stride-2 down-samplings. The PatchGAN has
    ``disc_layers`` stride-2 convolutions of width ``disc_channels`` (doubling).
    ``disc_high_gain`` multiplies the high part of the pair the PatchGAN sees, ``(low, gain *
    high)``: the data's high part has about a tenth of the low part's spread (standard deviation
    0.031 against 0.30 on the 64^3 chairs), so at gain 1 (the paper, which says nothing of it)
    it reaches the discriminator's first layer ten times weaker than the low part.
    ``output_upsample`` is how the U-Net's last layer doubles the resolution to the output:
    ``"transposed"`` (the paper's, pix2pix's: a stride-2 up-convolution) or ``"resize"``
    (nearest-neighbour doubling, then a stride-1 convolution of odd kernel ``kernel_size``, or
    ``kernel_size - 1`` when that is even: Odena et al. 2016's remedy for the checkerboard a
    strided up-convolution puts at the output's Nyquist frequency; not in the paper). Measured
    on equal-budget chair HFGs at 64^3 (docs/evaluation.md): the overshoot at Nyquist goes, a
    dip at the 32^3 level's Nyquist comes, no lower worst band, 3.9x the pass time.
    """

    base_channels: int = 32
    max_channels: int = 256
    depth: int = 4
    kernel_size: int = 4
    dropout: float = 0.0
    disc_channels: int = 32
    disc_layers: int = 3
    disc_high_gain: float = 1.0
    output_upsample: str = "transposed"


#: ``hfg.output_upsample`` values (:class:`HFGConfig`).
HFG_OUTPUT_UPSAMPLES = ("transposed", "resize")


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation of all three models (paper Sec. 4.3).

    Adam on both sides with the paper's learning rates (discriminator 2e-4, generator 5e-4);
    the discriminator step is skipped while its accuracy on the previous batch exceeds
    ``d_skip_accuracy``. ``l1_lambda`` weighs the HFG's L1 term (original code: 100).
    ``steps`` counts generator updates.

    Two standard GAN stabilisers, off by default (the paper uses neither):
    ``instance_noise`` is the standard deviation of Gaussian noise added to every
    discriminator input, real and generated, decaying linearly to 0 at ``steps`` (Sonderby et
    al. 2017; a run resumed with more steps continues on the longer schedule); ``label_smoothing`` is one-sided, the discriminator's target for real samples
    being ``1 - label_smoothing`` (Salimans et al. 2016).

    ``ema_decay`` (0: off, the paper's setting): sample and export an exponential moving
    average of the generator's weights with this decay per step
    (:class:`~paper_repro.training.gan.EMA`); training itself is unchanged.

    ``precision``: ``"float32"`` (the paper's, the default) or ``"bfloat16"``, mixed precision:
    the forward passes of both networks run under ``torch.autocast`` in bfloat16 (convolutions
    and matrix products; weights, gradients, optimiser state, losses and BatchNorm statistics
    stay float32), about twice as fast on CPUs with AVX512-BF16 or AMX and on CUDA.
    Sampling and evaluation always run in float32.
    """

    batch_size: int = 32
    steps: int = 20000
    lr_g: float = 5e-4
    lr_d: float = 2e-4
    beta1: float = 0.5
    beta2: float = 0.999
    d_skip_accuracy: float = 0.8
    l1_lambda: float = 100.0
    instance_noise: float = 0.0
    label_smoothing: float = 0.0
    ema_decay: float = 0.0
    precision: str = "float32"
    checkpoint_every: int = 500
    log_every: int = 10
    seed: int = 0
    num_threads: int = 0  # torch CPU threads; 0 keeps torch's default


@dataclass(frozen=True)
class TrainOverrides:
    """Settings of :class:`TrainConfig` that one model trains with instead (None: as ``train``).

    The voxel baseline follows Wu et al. (2016), "Learning a Probabilistic Latent Space of
    Object Shapes via 3D Generative-Adversarial Modeling", Sec. 3.3: Adam with beta1 0.5,
    generator learning rate 0.0025, discriminator 1e-5, the discriminator updated only while
    its accuracy on the last batch is at most 0.8 (``d_skip_accuracy``, as ours), batch 100.
    """

    batch_size: int | None = None
    lr_g: float | None = 2.5e-3
    lr_d: float | None = 1e-5
    beta1: float | None = 0.5
    d_skip_accuracy: float | None = None
    instance_noise: float | None = None
    label_smoothing: float | None = None

    def apply(self, train: TrainConfig) -> TrainConfig:
        """``train`` with every setting given here replaced."""
        given = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}
        return dataclasses.replace(train, **given)


@dataclass(frozen=True)
class RenderConfig:
    """How large the figures' renders are (:mod:`paper_repro.render`).

    ``size`` is the side in pixels of one render of one shape (a sample, a stage of the
    pipeline); the furniture scene of Fig. 4 is drawn at ``scene_scale`` times that side. The
    texture atlases of Fig. 4 are baked at ``size`` texels per world unit of length (about
    one texel per pixel of a single render). The paper gives no render size; 640 is ours.
    """

    size: int = 640
    scene_scale: int = 4

    def __post_init__(self) -> None:
        for key, value, hi in (("size", self.size, 8192), ("scene_scale", self.scene_scale, 16)):
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= hi:
                raise ConfigError(f"render.{key} must be an integer in [1, {hi}], got {value!r}")


@dataclass(frozen=True)
class Profile:
    """Everything one run needs. ``voxel`` and ``voxel_train`` configure the Wu et al. 3D-GAN
    baseline (its network, and where its optimisation differs from ``train``)."""

    name: str = "paper"
    data: DataConfig = field(default_factory=DataConfig)
    spectral: SpectralConfig = field(default_factory=SpectralConfig)
    lfg: GeneratorConfig = field(default_factory=GeneratorConfig)
    hfg: HFGConfig = field(default_factory=HFGConfig)
    voxel: GeneratorConfig = field(default_factory=lambda: GeneratorConfig(kernel_size=4))
    train: TrainConfig = field(default_factory=TrainConfig)
    voxel_train: TrainOverrides = field(default_factory=TrainOverrides)
    render: RenderConfig = field(default_factory=RenderConfig)

    def train_for(self, kind: str) -> TrainConfig:
        """The :class:`TrainConfig` model ``kind`` trains with: ``train``, and for the voxel
        baseline ``train`` with :attr:`voxel_train` applied."""
        return self.voxel_train.apply(self.train) if kind == "voxel" else self.train

    def __post_init__(self) -> None:
        check_profile_name(self.name)
        for key, value, lo, hi, closed_hi in _numeric_bounds(self):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= lo
                    and (value <= hi if closed_hi else value < hi)):
                bracket = "]" if closed_hi else ")"
                raise ConfigError(f"profile {self.name!r}: {key} must be a finite number in [{lo:g}, {hi:g}{bracket}, "
                                  f"got {shorten(repr(value), 80)}")
        r = self.data.resolution
        for name in ("lfg", "voxel"):
            g = getattr(self, name)
            if g.resolution != r:
                raise ConfigError(
                    f"profile {self.name!r}: {name}.channels {g.channels} give "
                    f"{g.resolution}^3 but data.resolution is {r}"
                )
        if r % (2 ** self.hfg.depth):
            raise ConfigError(f"profile {self.name!r}: data.resolution {r} is not divisible by 2**hfg.depth")
        if not 0 < self.spectral.cutoff < r // 2:
            raise ConfigError(f"profile {self.name!r}: spectral.cutoff must be in (0, {r // 2})")
        if self.data.source not in ("procedural", "shapenet", "meshes"):
            raise ConfigError(f"profile {self.name!r}: unknown data.source {self.data.source!r} "
                              "(known: procedural, shapenet, meshes)")
        if self.data.sdf_mode not in SDF_MODES:
            raise ConfigError(f"profile {self.name!r}: unknown data.sdf_mode {shorten(repr(self.data.sdf_mode), 80)} "
                              f"(known: {', '.join(SDF_MODES)})")
        if self.train.precision not in TRAIN_PRECISIONS:
            raise ConfigError(f"profile {self.name!r}: unknown train.precision {self.train.precision!r} "
                              f"(known: {', '.join(TRAIN_PRECISIONS)})")
        if self.hfg.output_upsample not in HFG_OUTPUT_UPSAMPLES:
            raise ConfigError(f"profile {self.name!r}: unknown hfg.output_upsample "
                              f"{shorten(repr(self.hfg.output_upsample), 80)} (known: {', '.join(HFG_OUTPUT_UPSAMPLES)})")
        if self.spectral.mask not in ("box", "sphere", "box_asym", "gaussian"):
            raise ConfigError(f"profile {self.name!r}: unknown spectral.mask {self.spectral.mask!r}")
        if abs(sum(self.data.split) - 1.0) > 1e-6:
            raise ConfigError(f"profile {self.name!r}: data.split must sum to 1, got {self.data.split}")
        band = self.data.sdf_band
        if band is not None and not (math.isfinite(band) and band >= self.data.truncation):
            raise ConfigError(f"profile {self.name!r}: data.sdf_band must be >= data.truncation "
                              f"({self.data.truncation}) or null, got {band}: the scaled fields would not be exact")


def _numeric_bounds(p: "Profile"):
    """``(key, value, low, high, high_included)`` of every numeric setting with a range: checked
    when a profile is made, so a bad value is one line naming the key, not a crash hours later."""
    inf = math.inf
    t, d, h = p.train, p.data, p.hfg
    rows = [
        ("data.resolution", d.resolution, 8, 512, True), ("data.count", d.count, 1, inf, False),
        ("data.padding", d.padding, 0.0, 0.45, False), ("data.truncation", d.truncation, 1e-6, inf, False),
        ("train.batch_size", t.batch_size, 1, inf, False), ("train.steps", t.steps, 1, inf, False),
        ("train.lr_g", t.lr_g, 1e-12, inf, False), ("train.lr_d", t.lr_d, 1e-12, inf, False),
        ("train.beta1", t.beta1, 0.0, 1.0, False), ("train.beta2", t.beta2, 0.0, 1.0, False),
        ("train.d_skip_accuracy", t.d_skip_accuracy, 0.0, 1.0, True), ("train.l1_lambda", t.l1_lambda, 0.0, inf, False),
        ("train.instance_noise", t.instance_noise, 0.0, inf, False),
        ("train.label_smoothing", t.label_smoothing, 0.0, 0.5, True), ("train.ema_decay", t.ema_decay, 0.0, 1.0, False),
        ("train.checkpoint_every", t.checkpoint_every, 1, inf, False), ("train.log_every", t.log_every, 1, inf, False),
        ("train.num_threads", t.num_threads, 0, inf, False), ("train.seed", t.seed, 0, inf, False),
        ("data.seed", d.seed, 0, inf, False), ("data.min_part_voxels", d.min_part_voxels, 0.5, 16, True),
        ("hfg.base_channels", h.base_channels, 1, inf, False), ("hfg.max_channels", h.max_channels, h.base_channels, inf, False),
        ("hfg.depth", h.depth, 1, inf, False), ("hfg.kernel_size", h.kernel_size, 1, inf, False),
        ("hfg.dropout", h.dropout, 0.0, 1.0, False), ("hfg.disc_channels", h.disc_channels, 1, inf, False),
        ("hfg.disc_layers", h.disc_layers, 1, inf, False), ("hfg.disc_high_gain", h.disc_high_gain, 1e-6, inf, False),
    ]
    rows += [(f"data.split[{i}]", f, 0.0, 1.0, True) for i, f in enumerate(d.split)]
    v = p.voxel_train
    rows += [(f"voxel_train.{key}", value, lo, hi, closed) for key, value, lo, hi, closed in (
        ("batch_size", v.batch_size, 1, inf, False), ("lr_g", v.lr_g, 1e-12, inf, False),
        ("lr_d", v.lr_d, 1e-12, inf, False), ("beta1", v.beta1, 0.0, 1.0, False),
        ("d_skip_accuracy", v.d_skip_accuracy, 0.0, 1.0, True), ("instance_noise", v.instance_noise, 0.0, inf, False),
        ("label_smoothing", v.label_smoothing, 0.0, 0.5, True)) if value is not None]
    for name in ("lfg", "voxel"):
        g = getattr(p, name)
        rows += [(f"{name}.z_dim", g.z_dim, 1, inf, False), (f"{name}.kernel_size", g.kernel_size, 1, inf, False)]
        rows += [(f"{name}.channels[{i}]", c, 1, inf, False) for i, c in enumerate(g.channels)]
    return rows


#: ``train.precision`` values: float32, or bfloat16 mixed precision (autocast).
TRAIN_PRECISIONS = ("float32", "bfloat16")

#: Named profiles shipped in ``configs/``.
PROFILES = ("smoke", "cpu", "cpu64", "paper")

#: The profile every entry point uses when none is named: ``paper-repro data / train / sample /
#: evaluate``, ``python -m paper_repro.notebooks`` (``make figures``) and the notebooks'
#: ``parameters`` cells (tests/test_notebooks.py checks those literals against it).
DEFAULT_PROFILE = "cpu64"


def _coerce(value: Any, tp: Any, key: str) -> Any:
    """Check ``value`` against annotation ``tp``; convert lists to tuples for tuple fields."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        return _coerce(value, next(a for a in args if a is not type(None)), key)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {shorten(repr(value), 80)}")
        args = typing.get_args(tp)
        item_types = [args[0]] * len(value) if len(args) == 2 and args[1] is Ellipsis else list(args)
        if len(item_types) != len(value):
            raise ConfigError(f"{key}: expected {len(item_types)} items, got {len(value)}")
        return tuple(_coerce(v, t, f"{key}[{i}]") for i, (v, t) in enumerate(zip(value, item_types)))
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if tp in (int, float, str, bool) and not (isinstance(value, tp) and not (tp is int and isinstance(value, bool))):
        raise ConfigError(f"{key}: expected {tp.__name__}, got {shorten(repr(value), 80)}")
    return value


def _build(cls: type, values: Mapping[str, Any], prefix: str, base: Any = None) -> Any:
    if not isinstance(values, Mapping):
        raise ConfigError(f"{prefix or 'profile'}: expected a mapping, got {shorten(repr(values), 80)}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ConfigError(f"unknown config key {shorten(repr(f'{prefix}{unknown[0]}'), 80)} "
                          f"(known: {', '.join(sorted(names))})")
    base = base if base is not None else cls()
    kwargs = {}
    for name, value in values.items():
        tp = hints[name]
        key = f"{prefix}{name}"
        if dataclasses.is_dataclass(tp):
            kwargs[name] = _build(tp, value, f"{key}.", getattr(base, name))
        else:
            kwargs[name] = _coerce(value, tp, key)
    return dataclasses.replace(base, **kwargs)


def profile_from_dict(values: Mapping[str, Any], name: str | None = None) -> Profile:
    """Build a :class:`Profile` from nested overrides of the paper defaults.

    Raises
    ------
    ConfigError
        naming the first unknown key (e.g. ``'train.lr'``) or mistyped value.
    """
    values = dict(values or {})
    if name is not None:
        values.setdefault("name", name)
    return _build(Profile, values, "")


#: Largest profile file read, in bytes (the shipped ones are about 2 kB).
MAX_PROFILE_BYTES = 1 << 20

#: Most YAML nodes a profile (or a ``--set`` value) may expand to, an alias counted as the
#: whole of what it names: a few hundred bytes of nested aliases (a "billion laughs") would
#: otherwise expand to gigabytes when the values are copied.
MAX_YAML_NODES = 10_000


def _expanded_nodes(node: yaml.Node, where: str) -> int:
    """The node count of ``node`` with every alias expanded (memoised on the shared nodes, so
    counting costs one pass over the file's own nodes)."""
    memo: dict[int, int] = {}
    active: set[int] = set()

    def count(n: yaml.Node) -> int:
        key = id(n)
        if key in memo:
            return memo[key]
        if key in active:
            raise ConfigError(f"{where}: a YAML alias refers to itself (a recursive value)")
        active.add(key)
        total = 1
        if isinstance(n, yaml.SequenceNode):
            total += sum(count(c) for c in n.value)
        elif isinstance(n, yaml.MappingNode):
            total += sum(count(k) + count(v) for k, v in n.value)
        active.discard(key)
        if total > MAX_YAML_NODES:
            raise ConfigError(f"{where}: the YAML expands to more than {MAX_YAML_NODES} values (nested aliases?); "
                              "a profile is a few dozen settings")
        memo[key] = total
        return total

    return count(node)


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, reading floats as YAML 1.2 does: ``1e-4`` and ``5E3`` are floats
    (YAML 1.1 wants a dot, ``1.0e-4``, and PyYAML reads ``1e-4`` as a string)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def load_yaml(text: str, where: str) -> Any:
    """``yaml.safe_load(text)`` with alias expansion limited (:data:`MAX_YAML_NODES`), floats
    read as YAML 1.2 does (``1e-4``; :class:`_Loader`) and a short message on bad YAML.

    Parameters
    ----------
    text : the YAML document.
    where : how messages name it (a file, ``--set KEY``).

    Raises
    ------
    ConfigError
        not valid YAML, or it expands to too many values; the message is one short line.
    """
    try:
        node = yaml.compose(text, Loader=_Loader)  # aliases stay shared nodes: cheap
        if node is None:
            return None
        _expanded_nodes(node, where)
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        first = " ".join(str(exc).split())
        raise ConfigError(f"{where}: not valid YAML: {shorten(first, 200)}") from None
    except RecursionError:
        raise ConfigError(f"{where}: the YAML is nested too deeply") from None


def _profile_path(name_or_path: str | Path) -> Path:
    """The YAML file a profile argument names: an existing ``.yaml``/``.yml`` path, or
    ``configs/<name>.yaml`` for a name (:func:`check_profile_name`: never a path)."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise ConfigError(f"no profile file {printable(path)}: it does not exist "
                              f"(or name a shipped profile: {', '.join(PROFILES)})")
        return path
    path = CONFIGS_DIR / f"{check_profile_name(str(name_or_path))}.yaml"
    if not path.is_file():
        raise ConfigError(f"no profile {str(name_or_path)!r}: {path} does not exist (known: {', '.join(PROFILES)})")
    return path


def load_profile(name_or_path: str | Path, **overrides: Any) -> Profile:
    """Load a profile by name (``configs/<name>.yaml``) or from an existing YAML path.

    ``overrides`` are nested mappings applied on top, e.g. ``train={"steps": 10}``.

    A name is never a path (``../x`` is refused); the file must be UTF-8 text of at most
    :data:`MAX_PROFILE_BYTES`, and its YAML may expand to at most :data:`MAX_YAML_NODES`
    values. Every refusal is a one-line :class:`ConfigError` naming the file.
    """
    path = _profile_path(name_or_path)
    shown = printable(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_PROFILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{shown}: cannot read the profile ({exc.strerror})") from None
    if len(raw) > MAX_PROFILE_BYTES:
        raise ConfigError(f"{shown}: more than {MAX_PROFILE_BYTES // 1024} KiB; a profile is a few dozen settings")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{shown}: not UTF-8 text (byte {exc.start} is {raw[exc.start:exc.start + 1]!r}); "
                          "save the profile as UTF-8") from None
    values = load_yaml(text, shown) or {}
    if not isinstance(values, dict):
        raise ConfigError(f"{shown}: a profile must be a mapping, got {type(values).__name__}")
    for section, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(values.get(section), Mapping):
            values[section] = {**values[section], **value}
        else:
            values[section] = value
    try:
        return profile_from_dict(values, name=path.stem)
    except ConfigError as exc:
        # a bad value given as an override is named as such, not as the file's
        given = [f"{s}.{k}" for s, v in overrides.items() for k in (v if isinstance(v, Mapping) else ())]
        source = next((g for g in given if str(exc).startswith(f"{g}:") or f"'{g}'" in str(exc)), None)
        message = f"{shown}: {exc}" if source is None else f"{exc} (an override of {source}, on top of {shown})"
        raise ConfigError(shorten(message, 400)) from None


def require_profile(profile: Any) -> Profile:
    """``profile`` if it is a :class:`Profile`. Library functions take the resolved object; a
    name or a YAML path becomes one once, at the edge (the command line, a notebook), with
    :func:`load_profile`.

    Raises
    ------
    TypeError
        for anything else, e.g. a profile name.
    """
    if not isinstance(profile, Profile):
        raise TypeError(f"expected a Profile, got {profile!r}: resolve a profile name or YAML path once, "
                        "with paper_repro.config.load_profile, and pass the object")
    return profile


def override_profile(profile: Profile, overrides: Mapping[str, Any]) -> Profile:
    """``profile`` with nested ``overrides`` applied on top (as :func:`load_profile` applies its
    own), e.g. ``{"spectral": {"cutoff": 6}}``; the result is checked like any profile.

    Raises
    ------
    ConfigError
        naming the first unknown key or bad value.
    """
    return _build(Profile, dict(overrides), "", base=profile)


def profile_to_dict(profile: Profile) -> dict[str, Any]:
    """The resolved profile as plain YAML-friendly data (tuples become lists)."""

    def plain(obj: Any) -> Any:
        if isinstance(obj, tuple):
            return [plain(v) for v in obj]
        if isinstance(obj, dict):
            return {k: plain(v) for k, v in obj.items()}
        return obj

    return plain(dataclasses.asdict(profile))
