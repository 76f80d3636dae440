"""Procedural solid materials for the textured renders of Fig. 4: wood, fabric and leather.

A material is a function of the 3-D point (and the normal): ``material(points (N, 3),
normals (N, 3), seed, bounds) -> (N, 3)`` linear RGB in [0, 1], with a ``name`` and a
``roughness``. Being solid, it needs no surface parametrisation, and both sides of a UV seam
get the same colour; :func:`paper_repro.render.texture.bake` paints it into an atlas. Every
material is seeded (value noise on a seeded lattice); no image is downloaded. Lengths are in
world units of the unit-cube frame (``+y`` up).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "value_noise",
    "fbm",
    "WoodMaterial",
    "FabricMaterial",
    "LeatherMaterial",
    "MATERIALS",
    "CATEGORY_MATERIALS",
    "as_material",
]


_LATTICE = 256  # period of the noise lattice, in lattice cells


def _fade(t: np.ndarray) -> np.ndarray:
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)  # quintic: C2-continuous between cells


def value_noise(points: np.ndarray, seed: int) -> np.ndarray:
    """Seeded value noise on the integer lattice: random values at lattice points,
    interpolated with a quintic fade.

    Parameters
    ----------
    points : (N, 3) float, in lattice units (one cell per unit).
    seed : selects the lattice values.

    Returns
    -------
    (N,) float64 in [0, 1], continuous in ``points``, periodic with period 256.
    """
    rng = np.random.default_rng(seed)
    perm = rng.permutation(_LATTICE)
    values = rng.random(_LATTICE)
    p = np.asarray(points, dtype=np.float64)
    cell = np.floor(p)
    f = _fade(p - cell)
    i = cell.astype(np.int64) % _LATTICE
    out = np.zeros(len(p))
    for corner in range(8):
        d = [(corner >> k) & 1 for k in range(3)]
        h = perm[(perm[(perm[(i[:, 0] + d[0]) % _LATTICE] + i[:, 1] + d[1]) % _LATTICE] + i[:, 2] + d[2]) % _LATTICE]
        w = np.prod([f[:, k] if d[k] else 1.0 - f[:, k] for k in range(3)], axis=0)
        out += w * values[h]
    return out


def fbm(points: np.ndarray, seed: int, octaves: int = 4, gain: float = 0.5) -> np.ndarray:
    """Fractal sum of :func:`value_noise` octaves (each twice the frequency, ``gain`` times
    the amplitude of the last, with its own seed); ``points`` (N, 3) in units of the first
    octave's cell. Returns (N,) float64 in [0, 1]."""
    total, amplitude, norm = np.zeros(len(points)), 1.0, 0.0
    for k in range(octaves):
        total += amplitude * value_noise(np.asarray(points) * 2.0**k, seed + 7919 * k)
        norm += amplitude
        amplitude *= gain
    return total / norm


def _smoothstep(lo: float, hi: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _mix(a: Sequence[float], b: Sequence[float], t: np.ndarray) -> np.ndarray:
    """(N, 3): ``a`` where ``t`` = 0, ``b`` where ``t`` = 1."""
    return np.asarray(a)[None] * (1.0 - t[:, None]) + np.asarray(b)[None] * t[:, None]


# --------------------------------------------------------------------------- materials
@dataclass(frozen=True)
class WoodMaterial:
    """Solid wood: growth rings round a log axis along the grain, warped by noise, with fine
    pores along the grain and a slow colour drift.

    The grain runs along the longer horizontal extent (``x`` or ``z``) of the surface's box
    (``bounds``); the log's axis passes below it, so a table top shows long, gently curved grain
    lines and its edges show the rings' arcs. Lengths are in world units; colours linear RGB.
    """

    name: str = "wood"
    light: tuple = (0.66, 0.47, 0.30)
    dark: tuple = (0.36, 0.22, 0.12)
    ring_spacing: float = 0.03
    roughness: float = 0.55

    def __call__(self, points: np.ndarray, normals: np.ndarray, seed: int, bounds=None) -> np.ndarray:
        """Linear RGB (N, 3) in [0, 1] at ``points`` (N, 3); ``normals`` (N, 3) are unused.
        ``bounds`` (2, 3), the box of the whole surface, places the log (default: the points' box)."""
        p = np.asarray(points, dtype=np.float64)
        if len(p) == 0:
            return np.zeros((0, 3))
        lo, hi = (p.min(axis=0), p.max(axis=0)) if bounds is None else np.asarray(bounds, dtype=np.float64)
        ext = hi - lo
        along, across = (0, 2) if ext[0] >= ext[2] else (2, 0)
        rng = np.random.default_rng(seed)
        axis_y = lo[1] - rng.uniform(0.3, 0.8) * max(ext[1], 0.1)
        axis_c = (lo[across] + hi[across]) / 2 + rng.uniform(-0.5, 0.5) * max(ext[across], 0.1)
        grain = p[:, [along, 1, across]]  # (along the grain, up, across)
        warp = fbm(grain * np.array([1.5, 6.0, 6.0]), seed + 1, octaves=3) - 0.5
        radius = np.hypot(p[:, 1] - axis_y, p[:, across] - axis_c) + 2.5 * self.ring_spacing * warp
        phase = np.mod(radius / self.ring_spacing, 1.0)
        late = _smoothstep(0.55, 0.9, phase) * (1.0 - _smoothstep(0.93, 1.0, phase))  # dark late wood
        pores = fbm(grain * np.array([6.0, 120.0, 120.0]), seed + 2, octaves=2)
        drift = fbm(grain * np.array([2.0, 3.0, 3.0]), seed + 3, octaves=2)
        t = np.clip(0.62 * late + 0.38 * _smoothstep(0.35, 0.75, pores), 0.0, 1.0)
        return np.clip(_mix(self.light, self.dark, t) * (0.85 + 0.3 * drift)[:, None], 0.0, 1.0)


@dataclass(frozen=True)
class FabricMaterial:
    """Upholstery fabric: a plain weave of yarns ``pitch`` apart with slightly uneven yarns
    and faint mottling.

    The weave is projected along the world axes and blended by the normal (tri-planar), so it
    needs no surface parametrisation and is the same on both sides of a chart seam.
    """

    name: str = "fabric"
    color: tuple = (0.36, 0.46, 0.62)
    pitch: float = 0.009
    roughness: float = 0.9

    def __call__(self, points: np.ndarray, normals: np.ndarray, seed: int, bounds=None) -> np.ndarray:
        """Linear RGB (N, 3) in [0, 1] at ``points`` (N, 3) with unit ``normals`` (N, 3);
        ``bounds`` is unused."""
        p = np.asarray(points, dtype=np.float64)
        n = np.abs(np.asarray(normals, dtype=np.float64))
        weights = n**4 / np.maximum((n**4).sum(axis=1, keepdims=True), 1e-12)
        shade = np.zeros(len(p))
        rng = np.random.default_rng(seed)
        yarn = 1.0 + 0.16 * (rng.random((3, _LATTICE)) - 0.5)  # per-yarn brightness
        for k in range(3):  # the weave on the plane across axis k
            u, v = (p[:, (k + 1) % 3] / self.pitch, p[:, (k + 2) % 3] / self.pitch)
            iu, iv = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
            fu, fv = u - iu, v - iv
            warp_up = (iu + iv) % 2 == 0  # plain weave: warp and weft alternate cell by cell
            across = np.where(warp_up, fv, fu)  # across the visible yarn
            along = np.where(warp_up, fu, fv)
            bulge = np.sqrt(np.clip(np.sin(np.pi * across), 0.0, 1.0)) * (0.85 + 0.15 * np.sin(np.pi * along))
            which = np.where(warp_up, iv, iu) % _LATTICE
            shade += weights[:, k] * (0.7 + 0.3 * bulge) * yarn[k, which]
        mottle = fbm(p * 12.0, seed + 1, octaves=3)
        return np.clip(np.asarray(self.color)[None] * (shade * (0.95 + 0.2 * mottle))[:, None], 0.0, 1.0)


@dataclass(frozen=True)
class LeatherMaterial:
    """Leather: a fine pebbled grain (ridged noise: dark creases where the noise crosses its
    middle) over a slow mottling of tone."""

    name: str = "leather"
    color: tuple = (0.30, 0.16, 0.09)
    grain: float = 90.0  # noise cells per world unit
    roughness: float = 0.45

    def __call__(self, points: np.ndarray, normals: np.ndarray, seed: int, bounds=None) -> np.ndarray:
        """Linear RGB (N, 3) in [0, 1] at ``points`` (N, 3); ``normals`` (N, 3) and ``bounds``
        are unused."""
        p = np.asarray(points, dtype=np.float64)
        ridge = np.abs(2.0 * fbm(p * self.grain, seed, octaves=2) - 1.0)
        crease = 1.0 - _smoothstep(0.0, 0.12, ridge)
        mottle = fbm(p * 5.0, seed + 1, octaves=3)
        tone = (0.8 + 0.4 * mottle) * (1.0 - 0.45 * crease)
        return np.clip(np.asarray(self.color)[None] * tone[:, None], 0.0, 1.0)


#: The procedural materials by name: callables ``(points (N, 3), normals (N, 3), seed, bounds)
#: -> (N, 3)`` linear RGB (``bounds`` (2, 3): the box of the whole surface), with ``name`` and
#: ``roughness``.
MATERIALS = {m.name: m for m in (WoodMaterial(), FabricMaterial(), LeatherMaterial())}
#: The material of each furniture class in the rendered scene.
CATEGORY_MATERIALS = {"table": "wood", "chair": "fabric"}


def as_material(material):
    """The material of :data:`MATERIALS` named ``material``, or ``material`` itself (a callable).

    Raises
    ------
    ValueError
        for an unknown name.
    """
    if isinstance(material, str):
        try:
            return MATERIALS[material]
        except KeyError:
            raise ValueError(f"unknown material {material!r} (known: {', '.join(MATERIALS)})") from None
    return material
