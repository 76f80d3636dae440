"""Procedural chairs, tables and cars: triangle soups of primitives, deterministic per shape.

Every shape is a function of ``(category, index, seed)`` only: a :class:`numpy.random.Generator`
is seeded from a SHA-256 of the triple (never Python's salted ``hash``), so a shape is the same
on every machine, process and run.

Frame and units
---------------
World frame of :mod:`paper_repro.grid`: ``+y`` up (the floor is ``y = 0``), ``x`` left-right,
``z`` front-back with ``+z`` the front (where a sitter's knees or a car's nose point). Units are
metres; :func:`paper_repro.geometry.normalize_mesh` later scales each shape into the unit cube.

Mirror symmetry
---------------
Every shape is exactly mirror-symmetric about the plane ``x = 0`` (array axis
:data:`paper_repro.grid.SYMMETRY_AXIS`), as the paper's test-time symmetry assumes: each part is
either *centred* (built from primitives whose vertex rings are constructed in mirrored pairs, so
``x -> -x`` maps the vertex set onto itself bit for bit) or one of a *pair* (built on the
``+x`` side and copied with ``x`` negated).

Soups
-----
Parts are concatenated without a boolean union: they overlap and intersect, each part is a
closed, outward-oriented triangle mesh, and no vertices are shared between parts. The SDF code
(:func:`paper_repro.geometry.mesh_to_sdf`) takes the solid as the union, via the winding number.

Thin parts
----------
Legs, slats, stretchers, armrests, tubes, spokes, wings and rails are drawn relative to the
shape's longest side ``L``: about ``0.02 L`` to ``0.045 L``, i.e. 1 to 3 voxels at ``64^3`` once
the longest side fills ``0.9`` of the cube. They are what gives the fields real high frequencies.

A grid cannot hold a part thinner than about a voxel: marching cubes of such a field falls
apart into floating pieces (at 32^3 the nominal chair legs are 0.6-1.3 voxels thick). So a
shape is made *for* a resolution: ``make_shape(..., resolution=R)`` raises every thin part to
at least :data:`MIN_PART_VOXELS` voxels of an ``R^3`` grid (same draws, same layout; only
thicknesses grow), which keeps 64^3 shapes fine and gives 32^3 shapes parts a 32^3 grid can
represent. ``resolution=None`` gives the nominal thicknesses.
"""


from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .car import build_car
from .chair import build_chair
from .primitives import _plain
from .table import build_table
from .variants import VARIANTS

__all__ = [
    "GENERATOR_VERSION",
    "MIN_PART_VOXELS",
    "min_thickness",
    "ProceduralShape",
    "GENERATORS",
    "BUILDERS",
    "VARIANTS",
    "make_shape",
    "make_chair",
    "make_table",
    "make_car",
    "shape_rng",
]

#: Bumped whenever a generator changes its output; cached datasets record it.
#: 2: thin parts raised to MIN_PART_VOXELS of the build resolution.
GENERATOR_VERSION = 2

#: Thinnest part, in voxels of the resolution a shape is made for.
MIN_PART_VOXELS = 2.0

#: Share of the unit cube the longest side fills after normalization (``1 - 2 * padding`` at
#: the default padding of 0.05): what turns metres into voxels.
_FILL = 0.9


def min_thickness(resolution: int | None, part_voxels: float = MIN_PART_VOXELS) -> float:
    """Thinnest part as a fraction of a shape's longest side: ``part_voxels`` voxels of an
    ``R^3`` grid (0 for None)."""
    return 0.0 if resolution is None else float(part_voxels) / (_FILL * int(resolution))



@dataclass(frozen=True)
class ProceduralShape:
    """One generated shape.

    Attributes
    ----------
    vertices : (V, 3) float64, metres, world frame (+y up, +z front), symmetric about x = 0.
    faces : (F, 3) int64, outward-oriented triangles of the concatenated parts.
    category, index, seed : the triple the shape is a function of.
    variant : the drawn kinds joined by ``/``, e.g. ``"swivel/solid/arms"``.
    params : the drawn dimensions and kinds (plain JSON types), including ``thin``, the
        smallest thin-part thickness in metres, and ``size``, the longest side.
    """

    vertices: np.ndarray = field(repr=False)
    faces: np.ndarray = field(repr=False)
    category: str
    index: int
    seed: int
    variant: str
    params: dict = field(default_factory=dict)


def shape_rng(category: str, index: int, seed: int = 0) -> np.random.Generator:
    """The generator of one shape, seeded from a SHA-256 of ``(category, index, seed)``."""
    key = f"paper_repro.procedural/{category}/{int(index)}/{int(seed)}".encode()
    return np.random.default_rng(int.from_bytes(hashlib.sha256(key).digest()[:16], "little"))


def _make(category: str, builder, index: int, seed: int, resolution: int | None,
          part_voxels: float = MIN_PART_VOXELS) -> ProceduralShape:
    asm, variant, params = builder(shape_rng(category, index, seed), min_thickness(resolution, part_voxels))
    v, f = asm.mesh()
    v[:, 1] -= v[:, 1].min()  # tilted legs' end caps dip a little below the floor
    params = _plain(params)
    params["parts"] = len(asm.parts)
    params["made_for_resolution"] = resolution
    if float(part_voxels) != MIN_PART_VOXELS:  # absent at the default: older records stay as they were
        params["min_part_voxels"] = float(part_voxels)
    return ProceduralShape(vertices=v, faces=f, category=category, index=int(index), seed=int(seed), variant=variant,
                           params=params)


def make_chair(index: int, seed: int = 0, resolution: int | None = None,
               part_voxels: float = MIN_PART_VOXELS) -> ProceduralShape:
    """Chair ``index`` of ``seed``: four legs, swivel star base or sled; solid, slatted or
    railed back; with or without arms. About 0.45-0.65 m wide, 0.8-1.1 m tall. Thin parts are
    at least :data:`MIN_PART_VOXELS` voxels of a ``resolution^3`` grid (None: nominal)."""
    return _make("chair", build_chair, index, seed, resolution, part_voxels)


def make_table(index: int, seed: int = 0, resolution: int | None = None,
               part_voxels: float = MIN_PART_VOXELS) -> ProceduralShape:
    """Table ``index`` of ``seed``: rectangular or round top on four legs, one or two
    pedestals or trestles, with or without aprons, stretchers or a shelf. 0.6-1.8 m wide.
    Thin parts as :func:`make_chair`."""
    return _make("table", build_table, index, seed, resolution, part_voxels)


def make_car(index: int, seed: int = 0, resolution: int | None = None,
             part_voxels: float = MIN_PART_VOXELS) -> ProceduralShape:
    """Car ``index`` of ``seed``: sedan, SUV, pickup or sports car; lower body from extruded
    side profiles with wheel wells, a tapered cabin loft, bumpers, mirrors, spoked or disc
    wheels, and per class roof rails, spare tyre, rear wing or an open bed. 4.2-5.6 m long.
    Thin parts as :func:`make_chair`."""
    return _make("car", build_car, index, seed, resolution, part_voxels)


#: class -> the builder ``(rng, floor) -> (assembly, variant, params)`` behind its generator;
#: ``floor`` is :func:`min_thickness` of the resolution.
BUILDERS: dict[str, Callable[..., tuple[Any, str, dict]]] = {"chair": build_chair, "table": build_table, "car": build_car}

#: class -> generator ``(index, seed=0, resolution=None, part_voxels=2) -> ProceduralShape``; its keys are the
#: procedural classes (:data:`paper_repro.config.CATEGORIES`).
GENERATORS: dict[str, Callable[..., ProceduralShape]] = {"chair": make_chair, "table": make_table, "car": make_car}


def make_shape(category: str, index: int, seed: int = 0, resolution: int | None = None,
               part_voxels: float = MIN_PART_VOXELS) -> ProceduralShape:
    """Shape ``index`` of class ``category`` (a key of :data:`GENERATORS`) under ``seed``,
    made for an ``resolution^3`` grid (thin parts at least ``part_voxels`` voxels thick,
    default :data:`MIN_PART_VOXELS`; None: nominal thicknesses).

    Returns
    -------
    ProceduralShape with ``vertices`` (V, 3) float64 in metres and ``faces`` (F, 3) int64,
    +y up, +z front, exactly mirror-symmetric about x = 0. Same arguments, same arrays.
    """
    try:
        gen = GENERATORS[category]
    except KeyError:
        raise ValueError(f"unknown procedural category {category!r} (known: {', '.join(GENERATORS)})") from None
    if int(index) < 0:
        raise ValueError(f"shape index must be >= 0, got {index}")
    if resolution is not None and int(resolution) < 1:
        raise ValueError(f"resolution must be >= 1 or None, got {resolution}")
    if not 0 < float(part_voxels) <= 16:
        raise ValueError(f"part_voxels must be in (0, 16], got {part_voxels}")
    return gen(index, seed, resolution, part_voxels)
