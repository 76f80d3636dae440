"""From latent vectors to fields, meshes and images: the paper's test-time pipeline (Sec. 4.4).

.. math:: S = \\sigma(L(z)) + H(\\sigma(L(z))), \\qquad z \\sim U[-1, 1]^{200}

:class:`Sampler` runs it batched and keeps every stage, because the figures show them side
by side: ``raw = L(z)``, ``low = sigma(raw)``, ``detail = H(low)`` and ``final = low +
detail``. :class:`VoxelSampler` draws the voxel 3D-GAN baseline the same way.

Mirror symmetry
    The paper "enforces mirror symmetry at test time" without saying how. The default,
    :data:`DEFAULT_SYMMETRY` = ``"copy"``, writes the ``x < 0`` half's mirror image over the
    ``x > 0`` half, as the original code did (any defect of the kept half is duplicated).
    ``"average"`` replaces a field by ``(f + mirror(f)) / 2``: the orthogonal projection onto
    symmetric fields, which changes each half least but, on samples that are not quite
    symmetric, halves the power of their incoherent high frequencies and thins a part where it
    meets a shifted mirror image (measured in the README's "Status": worst spectral band 0.51
    against 0.29 with ``"copy"`` for chairs, 0.47 against 0.24 for tables). The mirror is
    ``x -> -x``, array axis :data:`paper_repro.grid.SYMMETRY_AXIS`, exact on the cell-centred
    grid. Both modes are linear, and they are applied to every stage after the networks ran
    (the networks see the paper's unsymmetrised data flow), so ``final == low + detail`` still
    holds exactly.

Example
-------
>>> from paper_repro.paths import checkpoint_dir
>>> lfg, hfg = checkpoint_dir("cpu64", "chair", "lfg"), checkpoint_dir("cpu64", "chair", "hfg")
>>> sampler = Sampler.from_checkpoints(lfg, hfg)          # doctest: +SKIP
>>> stages = sampler.sample(16, seed=0)                  # doctest: +SKIP
>>> stages.final.shape, stages.final.dtype               # doctest: +SKIP
((16, 32, 32, 32), dtype('float32'))
>>> mesh = stages.mesh(0)  # a trimesh.Trimesh in the unit cube    # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import torch
from torch import nn

from .config import Profile, override_profile
from .errors import ReproError
from .grid import SYMMETRY_AXIS
from .mesh import field_to_mesh, voxels_to_mesh
from .models.lfg import sample_z
from .spectral import lowpass
from .training import CheckpointError, load_generator, resolve_device

__all__ = [
    "SYMMETRY_MODES",
    "INTERPOLATIONS",
    "STAGES",
    "Stages",
    "symmetrize",
    "DEFAULT_SYMMETRY",
    "interpolate_latents",
    "latent_arithmetic",
    "SamplingError",
    "check_choice",
    "check_at_least",
    "Sampler",
    "VoxelSampler",
    "SAMPLING_SECTIONS",
    "check_sampling_settings",
]

SYMMETRY_MODES = ("average", "copy", "none")
#: The test-time symmetry of :class:`Sampler` and of the evaluation's symmetry row.
DEFAULT_SYMMETRY = "copy"
INTERPOLATIONS = ("linear", "slerp")
#: Stage names of S in pipeline order (``detail`` is None without an HFG, or for the voxel baseline).
STAGES = ("raw", "low", "detail", "final")
_ARRAYS = ("z", *STAGES)  # the array fields of :class:`Stages`


class SamplingError(ReproError, ValueError):
    """A sampling setting that cannot work (batch size, output format, view, image size)."""


def check_choice(what: str, value, choices: Sequence) -> None:
    """A :class:`SamplingError` naming ``what`` unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise SamplingError(f"{what} must be one of {tuple(choices)}, got {value!r}")


def check_at_least(what: str, value: int, least: int) -> None:
    """A :class:`SamplingError` naming ``what`` unless ``value >= least``."""
    if value < least:
        raise SamplingError(f"{what} must be >= {least}, got {value}")


# --------------------------------------------------------------------------- field helpers
def symmetrize(field, axis: int = SYMMETRY_AXIS, mode: str = DEFAULT_SYMMETRY):
    """Make ``field`` mirror-symmetric about the grid's mid-plane normal to ``axis``.

    Parameters
    ----------
    field : numpy array or torch tensor ``(..., R, R, R)`` (the last three axes are x, y, z).
    axis : spatial axis 0, 1 or 2 (default: x, :data:`~paper_repro.grid.SYMMETRY_AXIS`).
    mode : ``"average"`` (``(f + mirror f) / 2``), ``"copy"`` (the low-index half, ``x < 0``,
        mirrored onto the other; an odd grid's middle slice is kept) or ``"none"``.

    Returns
    -------
    Same type, shape and dtype; exactly symmetric: ``flip(out, axis) == out``.
    """
    check_choice("symmetry", mode, SYMMETRY_MODES)
    check_choice("axis (a spatial axis)", axis, (0, 1, 2))
    if mode == "none":
        return field
    dim = field.ndim - 3 + axis
    is_torch = isinstance(field, torch.Tensor)
    mirrored = torch.flip(field, (dim,)) if is_torch else np.flip(field, dim)
    if mode == "average":
        return (field + mirrored) / 2
    n = field.shape[dim]
    shape = [1] * field.ndim
    shape[dim] = n
    upper = (np.arange(n) >= (n + 1) // 2).reshape(shape)  # the x > 0 half
    if is_torch:
        return torch.where(torch.as_tensor(upper, device=field.device), mirrored, field)
    return np.where(upper, mirrored, field)


def interpolate_latents(z0, z1, n: int, method: str = "linear") -> torch.Tensor:
    """``n`` latent vectors from ``z0`` to ``z1``, both ends included.

    Parameters
    ----------
    z0, z1 : (z_dim,) arrays or tensors.
    n : number of steps, >= 2.
    method : ``"linear"`` (the paper's; stays inside the cube ``[-1, 1]^d``) or ``"slerp"``
        (great-circle interpolation of the direction, White 2016; it can leave the cube
        slightly, since the prior is uniform, not Gaussian). Falls back to linear for
        (anti)parallel ends.

    Returns
    -------
    (n, z_dim) float32 tensor on the CPU; row 0 is ``z0`` and row ``n - 1`` is ``z1`` exactly.
    """
    check_choice("method", method, INTERPOLATIONS)
    check_at_least("n (steps of an interpolation)", n, 2)
    a = torch.as_tensor(z0, dtype=torch.float64).flatten().cpu()
    b = torch.as_tensor(z1, dtype=torch.float64).flatten().cpu()
    if a.shape != b.shape:
        raise ValueError(f"z0 and z1 differ in shape: {tuple(a.shape)} vs {tuple(b.shape)}")
    t = torch.linspace(0.0, 1.0, n, dtype=torch.float64)[:, None]
    wa, wb = 1.0 - t, t
    if method == "slerp":
        cos = torch.dot(a, b) / (a.norm() * b.norm()).clamp_min(1e-12)
        omega = torch.arccos(cos.clamp(-1.0, 1.0))
        if math.sin(float(omega)) > 1e-6:
            wa, wb = torch.sin((1.0 - t) * omega) / torch.sin(omega), torch.sin(t * omega) / torch.sin(omega)
    out = (wa * a + wb * b).float()
    out[0], out[-1] = a.float(), b.float()
    return out


def latent_arithmetic(a, b, c) -> torch.Tensor:
    """``a - b + c`` (the paper's shape arithmetic), float32 CPU tensor of the broadcast shape."""
    a, b, c = (torch.as_tensor(v, dtype=torch.float32).cpu() for v in (a, b, c))
    return a - b + c


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Stages:
    """Every stage of a batch of samples, on the host.

    Attributes
    ----------
    z : (B, z_dim) float32, the latent vectors.
    raw : (B, R, R, R) float32, the generator's output (LFG: tanh-scaled SDF, positive inside;
        voxel baseline: sigmoid occupancy).
    low : (B, R, R, R) float32, ``lowpass(raw)`` (None for the voxel baseline).
    detail : (B, R, R, R) float32, the HFG's high frequencies ``H(low)`` (None without HFG).
    final : (B, R, R, R) float32, ``low + detail`` (``low`` without HFG, ``raw`` for voxels).
    representation : ``"sdf"`` or ``"voxel"`` (:data:`paper_repro.kinds.REPRESENTATIONS`): how
        :meth:`mesh` turns a field into a surface.
    symmetry : the mode applied to every stage (see the module docstring).
    truncation : world distance that the SDF value 1 stands for (``clip(sdf / t, -1, 1)``).
    """

    z: np.ndarray
    raw: np.ndarray
    low: np.ndarray | None
    detail: np.ndarray | None
    final: np.ndarray
    representation: str = "sdf"
    symmetry: str = DEFAULT_SYMMETRY
    truncation: float = 0.25

    @property
    def kind(self) -> str:
        """:attr:`representation`, under the name :mod:`paper_repro.render` still reads."""
        return self.representation

    def __len__(self) -> int:
        return int(self.z.shape[0])

    def stage(self, name: str) -> np.ndarray | None:
        """The ``(B, R, R, R)`` array of stage ``name`` (one of :data:`STAGES`)."""
        if name not in STAGES:
            raise ValueError(f"unknown stage {name!r} (known: {', '.join(STAGES)})")
        return getattr(self, name)

    def select(self, index) -> Stages:
        """The samples at ``index`` (int, slice or index array), batch axis kept."""
        index = [index] if isinstance(index, (int, np.integer)) else index
        return Stages._combine([self], lambda arrays: arrays[0][index])

    def mesh(self, i: int, stage: str = "final", **mesh_kwargs):
        """Surface of sample ``i`` at ``stage``: marching cubes for SDF stages
        (:func:`~paper_repro.mesh.field_to_mesh`), cubes for the voxel baseline
        (:func:`~paper_repro.mesh.voxels_to_mesh`). Keyword arguments go to that function.

        Raises :class:`~paper_repro.mesh.EmptySurfaceError` for a field without surface.
        """
        field = self.stage(stage)
        if field is None:
            raise ValueError(f"stage {stage!r} was not computed for these samples")
        if stage == "detail":
            raise ValueError("the detail stage is a residual, not a shape; mesh 'low' or 'final'")
        if self.representation == "voxel":
            return voxels_to_mesh(field[i], **mesh_kwargs)
        return field_to_mesh(field[i], **mesh_kwargs)

    @staticmethod
    def concat(parts: Sequence[Stages]) -> Stages:
        """Join batches computed in chunks (same representation and settings)."""
        return Stages._combine(parts, np.concatenate)

    @staticmethod
    def _combine(parts: Sequence[Stages], combine: Callable[[list[np.ndarray]], np.ndarray]) -> Stages:
        """``parts[0]`` with each array field replaced by ``combine`` of that field over ``parts``
        (a stage that is None in ``parts[0]`` stays None)."""
        first = parts[0]
        arrays = {n: None if getattr(first, n) is None else combine([getattr(p, n) for p in parts]) for n in _ARRAYS}
        return dataclasses.replace(first, **arrays)


# --------------------------------------------------------------------------- samplers
def _host(x: torch.Tensor | None) -> np.ndarray | None:
    """(B, 1, R, R, R) tensor -> (B, R, R, R) float32 numpy on the host."""
    return None if x is None else x.detach().to("cpu", torch.float32).squeeze(1).numpy()


class _LatentSampler:
    """Shared batching, seeding and latent-space walks; subclasses define :meth:`_forward`."""

    representation = "sdf"

    def __init__(self, profile: Profile, z_dim: int, *, device, symmetry: str, batch_size: int):
        check_choice("symmetry", symmetry, SYMMETRY_MODES)
        check_at_least("batch_size", batch_size, 1)
        self.profile = profile
        self.z_dim = int(z_dim)
        self.device = resolve_device(device)
        self.symmetry = symmetry
        self.batch_size = int(batch_size)
        self.meta: dict = {}  # checkpoint provenance, filled by the loaders

    def _forward(self, z: torch.Tensor) -> dict[str, torch.Tensor | None]:  # pragma: no cover
        """The networks' ``raw``, ``low``, ``detail`` stages for one chunk, (b, 1, R, R, R) each or None."""
        raise NotImplementedError

    def _final(self, out: dict[str, torch.Tensor | None]) -> torch.Tensor:  # pragma: no cover
        """The final field from the symmetrised stages."""
        raise NotImplementedError

    def sample_z(self, n: int, seed: int) -> torch.Tensor:
        """``(n, z_dim)`` float32 CPU latents ``U[-1, 1]`` from ``seed`` (same on any device)."""
        return sample_z(n, self.z_dim, seed=seed)

    def check_z(self, z) -> torch.Tensor:
        """``z`` as a ``(B, z_dim)`` float32 tensor, or a :class:`SamplingError`."""
        z = torch.as_tensor(z, dtype=torch.float32)
        if z.ndim != 2 or z.shape[1] != self.z_dim:
            raise SamplingError(f"z must be (B, {self.z_dim}), got {tuple(z.shape)}")
        if not bool(torch.isfinite(z).all()):
            raise SamplingError(f"z holds NaN or infinite values (first at row {int((~torch.isfinite(z)).any(1).nonzero()[0])})")
        return z

    def run(self, z) -> Stages:
        """Every stage for the latents ``z`` (``(B, z_dim)``), in chunks of ``batch_size``."""
        z = self.check_z(z)
        parts = []
        with torch.inference_mode():
            for start in range(0, z.shape[0], self.batch_size):
                chunk = z[start : start + self.batch_size]
                out = self._forward(chunk.to(self.device))
                out = {k: None if v is None else symmetrize(v, SYMMETRY_AXIS, self.symmetry) for k, v in out.items()}
                final = self._final(out)
                parts.append(
                    Stages(
                        z=chunk.cpu().numpy(), raw=_host(out["raw"]), low=_host(out["low"]),
                        detail=_host(out["detail"]), final=_host(final), representation=self.representation,
                        symmetry=self.symmetry, truncation=float(self.profile.data.truncation),
                    )
                )
        if not parts:
            raise SamplingError("z is empty")
        return Stages.concat(parts)

    def sample(self, n: int, seed: int = 0) -> Stages:
        """``n`` samples from the latents of ``seed``."""
        return self.run(self.sample_z(n, seed))

    def interpolate(self, z0, z1, n: int = 9, method: str = "linear") -> Stages:
        """Samples along :func:`interpolate_latents` (the paper's morphing strip has 9)."""
        return self.run(interpolate_latents(z0, z1, n, method))

    def arithmetic(self, a, b, c) -> Stages:
        """Samples of ``a``, ``b``, ``c`` and ``a - b + c`` (rows 0 to 3), for one arithmetic figure."""
        a, b, c = (torch.as_tensor(v, dtype=torch.float32).reshape(1, -1) for v in (a, b, c))
        return self.run(torch.cat([a, b, c, latent_arithmetic(a, b, c)]))


def _eval_on(module: nn.Module, device: torch.device) -> nn.Module:
    return module.to(device).eval()


class Sampler(_LatentSampler):
    """LFG (+ optional HFG) sampling with the paper's low-pass between them.

    Parameters
    ----------
    lfg : ``z (B, z_dim) -> (B, 1, R, R, R)`` tanh field.
    hfg : ``low (B, 1, R, R, R) -> detail (B, 1, R, R, R)``, or None for LFG-only samples
        (then ``final = low``).
    profile : gives the low-pass (``spectral.cutoff``, ``spectral.mask``, which must be the
        HFG's training split), ``data.truncation`` and ``lfg.z_dim``.
    device : where the networks run; results always come back to the host.
    symmetry : one of :data:`SYMMETRY_MODES` (paper: enforced; default :data:`DEFAULT_SYMMETRY`).
    batch_size : latents per forward pass.
    """

    representation = "sdf"

    def __init__(self, lfg: nn.Module, hfg: nn.Module | None = None, *, profile: Profile, device="cpu",
                 symmetry: str = DEFAULT_SYMMETRY, batch_size: int = 8):
        super().__init__(profile, profile.lfg.z_dim, device=device, symmetry=symmetry, batch_size=batch_size)
        self.lfg = _eval_on(lfg, self.device)
        self.hfg = None if hfg is None else _eval_on(hfg, self.device)
        self.cutoff = profile.spectral.cutoff
        self.mask = profile.spectral.mask

    def _forward(self, z: torch.Tensor) -> dict[str, torch.Tensor | None]:
        raw = self.lfg(z)  # (b, 1, R, R, R)
        low = lowpass(raw, self.cutoff, self.mask)
        detail = None if self.hfg is None else self.hfg(low)
        return {"raw": raw, "low": low, "detail": detail}

    def _final(self, out: dict[str, torch.Tensor | None]) -> torch.Tensor:
        return out["low"] if out["detail"] is None else out["low"] + out["detail"]

    @classmethod
    def from_checkpoints(cls, lfg_path, hfg_path=None, *, device="cpu", symmetry: str = DEFAULT_SYMMETRY,
                         batch_size: int = 8, settings: dict | None = None) -> Sampler:
        """Load the generators with :func:`paper_repro.training.load_generator`.

        The low-pass comes from the HFG's profile (the split it was trained on); the LFG's
        and HFG's resolution, latent size and truncation must agree (else a
        :class:`~paper_repro.training.CheckpointError`). ``settings`` are profile overrides
        of :data:`SAMPLING_SECTIONS` applied on top (``{"spectral": {"cutoff": 6}}``, what
        ``paper-repro sample --set`` passes).
        """
        check_sampling_settings(settings or {}, cls.representation)
        lfg, lfg_profile, lfg_meta = load_generator(lfg_path, "lfg", device)
        hfg, profile = None, lfg_profile
        meta = {"lfg": lfg_meta}
        if hfg_path is not None:
            hfg, hfg_profile, meta["hfg"] = load_generator(hfg_path, "hfg", device)
            for what in ("resolution", "truncation"):
                a, b = getattr(lfg_profile.data, what), getattr(hfg_profile.data, what)
                if a != b:
                    raise CheckpointError(f"LFG ({lfg_path}) and HFG ({hfg_path}) disagree on data.{what}: {a} vs {b}")
            profile = dataclasses.replace(lfg_profile, spectral=hfg_profile.spectral)
        if settings:
            profile = override_profile(profile, settings)
        sampler = cls(lfg, hfg, profile=profile, device=device, symmetry=symmetry, batch_size=batch_size)
        sampler.meta = meta
        return sampler


class VoxelSampler(_LatentSampler):
    """The voxel 3D-GAN baseline: ``z -> (B, 1, R, R, R)`` sigmoid occupancy, meshed as cubes.

    Its symmetry defaults to ``"none"``, the baseline as published; ask for
    :data:`DEFAULT_SYMMETRY` to compare like with like.
    """

    representation = "voxel"

    def __init__(self, generator: nn.Module, *, profile: Profile, device="cpu", symmetry: str = "none",
                 batch_size: int = 8):
        super().__init__(profile, profile.voxel.z_dim, device=device, symmetry=symmetry, batch_size=batch_size)
        self.generator = _eval_on(generator, self.device)

    def _forward(self, z: torch.Tensor) -> dict[str, torch.Tensor | None]:
        return {"raw": self.generator(z), "low": None, "detail": None}

    def _final(self, out: dict[str, torch.Tensor | None]) -> torch.Tensor:
        return out["raw"]

    @classmethod
    def from_checkpoint(cls, path, *, device="cpu", symmetry: str = "none", batch_size: int = 8) -> VoxelSampler:
        """Load the baseline with :func:`paper_repro.training.load_generator`."""
        generator, profile, meta = load_generator(path, "voxel", device)
        sampler = cls(generator, profile=profile, device=device, symmetry=symmetry, batch_size=batch_size)
        sampler.meta = {"voxel": meta}
        return sampler


# --------------------------------------------------------------------------- sampling settings
#: Profile sections that may change at sampling time (:meth:`Sampler.from_checkpoints`): the
#: low-pass between the LFG and the HFG. Every other setting is fixed by the checkpoints.
SAMPLING_SECTIONS = ("spectral",)


def check_sampling_settings(settings: dict, representation: str = "sdf") -> None:
    """Refuse profile overrides that sampling cannot honour.

    Parameters
    ----------
    settings : nested overrides, ``{"spectral": {"cutoff": 6}}``.
    representation : ``"sdf"`` (LFG + HFG) or ``"voxel"`` (the baseline, which has no
        sampling-time setting).

    Raises
    ------
    SamplingError
        naming the first setting that cannot change.
    """
    for section, values in settings.items():
        for key in values:
            if representation == "voxel" or section not in SAMPLING_SECTIONS:
                raise SamplingError(f"--set {section}.{key}: sampling can change only "
                                    f"{', '.join(s + '.*' for s in SAMPLING_SECTIONS)} of an LFG + HFG sampler; "
                                    "the networks' settings are the checkpoints'")
