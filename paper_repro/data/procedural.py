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
Legs, slats, stretchers, armrests, tubes, spokes, wings and rails are sized relative to the
shape's longest side ``L``: about ``0.02 L`` to ``0.045 L``, i.e. 1 to 3 voxels at ``64^3`` once
the longest side fills ``0.9`` of the cube. They are what gives the fields real high frequencies.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

__all__ = [
    "CATEGORIES",
    "GENERATOR_VERSION",
    "ProceduralShape",
    "GENERATORS",
    "VARIANTS",
    "make_shape",
    "make_chair",
    "make_table",
    "make_car",
    "shape_rng",
]

CATEGORIES = ("chair", "table", "car")

#: Bumped whenever a generator changes its output; cached datasets record it.
GENERATOR_VERSION = 1

#: The kinds each generator draws from, by aspect (documented here, checked by the tests).
VARIANTS = {
    "chair": {
        "base": ("four_legs", "swivel", "sled"),
        "back": ("solid", "vertical_slats", "horizontal_rails"),
        "arms": ("arms", "no_arms"),
    },
    "table": {
        "top": ("rectangular", "round"),
        "support": ("four_legs", "pedestal", "trestle"),
        "stretcher": ("none", "h", "box", "shelf"),
    },
    "car": {
        "body": ("sedan", "suv", "pickup", "sports"),
        "wheel": ("spokes", "disc"),
    },
}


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


# ----------------------------------------------------------------------------------------------
# Primitives. Each returns (V (n, 3) float64, F (m, 3) int64), closed; orientation is fixed
# by _Assembly. Circles come from _ring, whose points are built in mirrored pairs, so that a
# primitive centred on x = 0 with its axis in the x = 0 plane (or along x) is exactly symmetric.
# ----------------------------------------------------------------------------------------------

Mesh = tuple[np.ndarray, np.ndarray]


def _ring(n: int) -> np.ndarray:
    """(n, 2) points of the unit circle, point 0 at (0, 1); (a, b) and (-a, b) both exact."""
    k = np.arange(n)
    t = np.pi / 2 + 2 * np.pi * k / n
    c = np.stack([np.cos(t), np.sin(t)], axis=1)
    partner = (-k) % n  # the angle pi - t
    out = np.empty_like(c)
    out[:, 0] = (c[:, 0] - c[partner, 0]) / 2
    out[:, 1] = (c[:, 1] + c[partner, 1]) / 2
    return out


def _basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors u, v orthogonal to ``axis``; u = +x whenever the axis lies in x = 0."""
    a = axis / np.linalg.norm(axis)
    if a[0] == 0.0:
        u = np.array([1.0, 0.0, 0.0])
    elif a[1] == 0.0 and a[2] == 0.0:
        u = np.array([0.0, 1.0, 0.0])
    else:
        u = np.cross(a, [0.0, 1.0, 0.0] if abs(a[1]) < 0.9 else [0.0, 0.0, 1.0])
        u /= np.linalg.norm(u)
    v = np.cross(a, u)
    if a[0] == 0.0:
        v[0] = 0.0  # exactly, so that x stays u's share alone
    return u, v


def _cap_fan(start: int, n: int, reverse: bool) -> np.ndarray:
    k = np.arange(1, n - 1)
    f = np.stack([np.full_like(k, start), start + k, start + k + 1], axis=1)
    return f[:, ::-1] if reverse else f


def _loft(rings: list[np.ndarray]) -> Mesh:
    """Closed tube through ``rings`` (each (n, 3), convex, same n), capped at both ends."""
    n = len(rings[0])
    verts = np.concatenate(rings)
    faces = []
    i = np.arange(n)
    j = (i + 1) % n
    for r in range(len(rings) - 1):
        a, b = r * n + i, r * n + j
        c, d = (r + 1) * n + i, (r + 1) * n + j
        faces += [np.stack([a, b, d], 1), np.stack([a, d, c], 1)]
    faces += [_cap_fan(0, n, True), _cap_fan((len(rings) - 1) * n, n, False)]
    return verts, np.concatenate(faces).astype(np.int64)


def _cylinder(p0, p1, radius: float, radius1: float | None = None, sections: int = 16) -> Mesh:
    """Cylinder (or frustum, ``radius1`` at ``p1``) from point ``p0`` to ``p1``."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    u, v = _basis(p1 - p0)
    ring = _ring(sections)
    rings = []
    for p, r in ((p0, radius), (p1, radius if radius1 is None else radius1)):
        rings.append(p + (r * ring[:, :1]) * u + (r * ring[:, 1:]) * v)
    return _loft(rings)


def _beam(p0, p1, width: float, height: float, up=(0.0, 1.0, 0.0)) -> Mesh:
    """Box from ``p0`` to ``p1`` with a ``width`` x ``height`` section; ``height`` along ``up``."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    a = (p1 - p0) / np.linalg.norm(p1 - p0)
    up = np.asarray(up, float)
    h = up - np.dot(up, a) * a
    h /= np.linalg.norm(h)
    w = np.cross(a, h)
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float) / 2
    rings = [p + (width * corners[:, :1]) * w + (height * corners[:, 1:]) * h for p in (p0, p1)]
    return _loft(rings)


def _box(size, centre=(0.0, 0.0, 0.0), tilt: float = 0.0) -> Mesh:
    """Axis-aligned box of ``size`` (sx, sy, sz) at ``centre``, optionally tilted about x."""
    sx, sy, sz = (float(s) / 2 for s in size)
    ring = np.array([[sx, sy], [-sx, sy], [-sx, -sy], [sx, -sy]])
    rings = [np.column_stack([ring, np.full(4, z)]) for z in (-sz, sz)]
    v, f = _loft(rings)
    if tilt:
        v = _rot_x(v, tilt, 0.0, 0.0)
    return v + np.asarray(centre, float), f


def _torus(centre, axis, major: float, radial: float, axial: float, sections: int = 24, tube: int = 10) -> Mesh:
    """Torus around ``axis`` with an elliptical tube (``radial`` x ``axial`` semi-axes)."""
    c = np.asarray(centre, float)
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    u, v = _basis(a)
    ring = _ring(sections)
    t = 2 * np.pi * np.arange(tube) / tube
    verts = []
    for ca, sa in zip(np.cos(t), np.sin(t)):
        r = major + radial * ca
        verts.append(c + (r * ring[:, :1]) * u + (r * ring[:, 1:]) * v + (axial * sa) * a)
    verts = np.concatenate(verts)
    i = np.arange(sections)[:, None]
    k = np.arange(tube)[None, :]
    idx = lambda kk, ii: (kk % tube) * sections + (ii % sections)  # noqa: E731
    a0, a1, b0, b1 = idx(k, i), idx(k, i + 1), idx(k + 1, i), idx(k + 1, i + 1)
    faces = np.concatenate([np.stack([a0, a1, b1], -1).reshape(-1, 3), np.stack([a0, b1, b0], -1).reshape(-1, 3)])
    return verts, faces.astype(np.int64)


def _prism_x(profile_zy, half_width: float, x_offset: float = 0.0) -> Mesh:
    """A convex side profile ``(k, 2)`` of (z, y) points extruded along x over +-``half_width``."""
    p = np.asarray(profile_zy, float)
    d = np.roll(p, -1, 0) - p
    cross = d[:, 0] * np.roll(d, -1, 0)[:, 1] - d[:, 1] * np.roll(d, -1, 0)[:, 0]
    if not (np.all(cross > 0) or np.all(cross < 0)):
        raise AssertionError(f"side profile is not convex: {p.tolist()}")
    rings = [np.column_stack([np.full(len(p), x_offset + s * half_width), p[:, 1], p[:, 0]]) for s in (-1, 1)]
    return _loft(rings)


def _rot_x(v: np.ndarray, angle: float, pivot_y: float, pivot_z: float) -> np.ndarray:
    """Rotate points about the x-parallel line through (y, z) = pivot; x is left untouched."""
    c, s = np.cos(angle), np.sin(angle)
    out = v.copy()
    y, z = v[:, 1] - pivot_y, v[:, 2] - pivot_z
    out[:, 1] = pivot_y + c * y - s * z
    out[:, 2] = pivot_z + s * y + c * z
    return out


def _signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


class _Assembly:
    """Collects parts: centred ones as they are, paired ones with their x-mirrored copy."""

    def __init__(self) -> None:
        self.parts: list[Mesh] = []
        self.names: list[str] = []

    def _add(self, mesh: Mesh, name: str) -> None:
        v, f = mesh
        if _signed_volume(v, f) < 0:
            f = f[:, ::-1]
        self.parts.append((v, np.ascontiguousarray(f)))
        self.names.append(name)

    def centre(self, mesh: Mesh, name: str) -> None:
        """A part symmetric about x = 0 by construction."""
        self._add(mesh, name)

    def pair(self, mesh: Mesh, name: str) -> None:
        """A part on the +x side, plus its mirror image."""
        v, f = mesh
        self._add((v, f), name + "_r")
        mirrored = v * np.array([-1.0, 1.0, 1.0])
        self._add((mirrored, f), name + "_l")

    def transform(self, start: int, fn: Callable[[np.ndarray], np.ndarray]) -> None:
        """Apply an x-preserving map to the vertices of parts ``start:`` (e.g. a tilt)."""
        self.parts[start:] = [(fn(v), f) for v, f in self.parts[start:]]

    def mesh(self) -> Mesh:
        offsets = np.cumsum([0] + [len(v) for v, _ in self.parts[:-1]])
        verts = np.concatenate([v for v, _ in self.parts])
        faces = np.concatenate([f + o for (_, f), o in zip(self.parts, offsets)])
        return verts.astype(np.float64), faces.astype(np.int64)


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _pick(rng: np.random.Generator, options, p=None) -> str:
    return str(options[int(rng.choice(len(options), p=p))])


def _plain(params: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in params.items():
        if isinstance(v, (bool, np.bool_)):
            out[k] = bool(v)
        elif isinstance(v, (int, np.integer)):
            out[k] = int(v)
        elif isinstance(v, (float, np.floating)):
            out[k] = round(float(v), 6)
        else:
            out[k] = v
    return out


# ----------------------------------------------------------------------------------------------
# Chairs
# ----------------------------------------------------------------------------------------------


def _chair(rng: np.random.Generator) -> tuple[_Assembly, str, dict]:
    base = _pick(rng, VARIANTS["chair"]["base"], [0.5, 0.25, 0.25])
    back = _pick(rng, VARIANTS["chair"]["back"], [0.4, 0.3, 0.3])
    arms = bool(rng.random() < (0.6 if base == "swivel" else 0.35))
    sw = _u(rng, 0.42, 0.6)  # seat width (x)
    sd = _u(rng, 0.4, 0.55)  # seat depth (z)
    sh = _u(rng, 0.42, 0.5)  # seat top height
    bh = _u(rng, 0.35, 0.6)  # back height above the seat
    star = _u(rng, 0.28, 0.34)  # swivel star radius
    size = max(sh + bh, 2 * star if base == "swivel" else sw)
    lt = size * _u(rng, 0.03, 0.045)  # leg / post thickness
    thin = size * _u(rng, 0.02, 0.03)  # slats, rails, stretchers, tubes
    st = _u(rng, 0.06, 0.09) if base == "swivel" else _u(rng, 0.03, 0.06)
    tilt = np.deg2rad(_u(rng, 0, 15))
    asm = _Assembly()
    asm.centre(_box((sw, st, sd), (0, sh - st / 2, 0)), "seat")
    under = sh - st
    ins = lt / 2 + _u(rng, 0.0, 0.03)
    xl, zf, zb = sw / 2 - ins, sd / 2 - ins, -(sd / 2 - ins)
    round_legs = bool(rng.random() < 0.5)
    params: dict[str, Any] = dict(base=base, back=back, arms=arms, seat_width=sw, seat_depth=sd,
                                  seat_height=sh, back_height=bh, leg=lt, thin=thin, tilt_deg=np.rad2deg(tilt))

    def post(p0, p1, t):
        return _cylinder(p0, p1, t / 2, sections=12) if round_legs else _beam(p0, p1, t, t, up=(0, 0, 1))

    if base == "four_legs":
        splay = _u(rng, 0.0, 0.05) if rng.random() < 0.4 else 0.0
        for z, zs, name in ((zf, 1, "front_leg"), (zb, -1, "back_leg")):
            asm.pair(post((xl + splay, 0, z + zs * splay), (xl, under, z), lt), name)
        stretch = _pick(rng, ("none", "side", "h", "box"))
        ys = _u(rng, 0.12, 0.25)
        out = splay * (1 - ys / under)  # where the splayed legs are at the stretcher height
        xs, zfs, zbs = xl + out, zf + out, zb - out
        if stretch in ("side", "h", "box"):
            asm.pair(_cylinder((xs, ys, zfs), (xs, ys, zbs), thin / 2, sections=10), "side_stretcher")
        if stretch == "h":
            asm.centre(_cylinder((-xs, ys, 0), (xs, ys, 0), thin / 2, sections=10), "cross_stretcher")
        if stretch == "box":
            for z, name in ((zfs, "front_stretcher"), (zbs, "back_stretcher")):
                asm.centre(_cylinder((-xs, ys + thin, z), (xs, ys + thin, z), thin / 2, sections=10), name)
        params.update(stretcher=stretch, splay=splay, round_legs=round_legs)
    elif base == "swivel":
        base_h = _u(rng, 0.08, 0.11)
        col_r = lt * _u(rng, 0.6, 0.9)
        mech = _u(rng, 0.04, 0.07)
        asm.centre(_box((sw * 0.45, mech, sd * 0.45), (0, under - mech / 2, 0)), "mechanism")
        asm.centre(_cylinder((0, base_h - 0.02, 0), (0, under - mech + 0.01, 0), col_r, sections=16), "column")
        asm.centre(_cylinder((0, base_h - 0.03, 0), (0, base_h + 0.12, 0), col_r * 1.6, sections=16), "shroud")
        n_arms = 5 if rng.random() < 0.7 else 4
        angles = np.arange(n_arms) * 2 * np.pi / n_arms + (0.0 if n_arms == 5 else np.pi / 4)
        caster_r = _u(rng, 0.022, 0.03)
        arm_w, arm_h = lt * 1.1, lt * 0.8
        for psi in angles:
            s, c = np.sin(psi), np.cos(psi)
            if s < -1e-9:
                continue  # the -x arms are the mirror images of the +x ones
            centred = abs(s) < 1e-9
            s = 0.0 if centred else s
            tip = np.array([star * s, base_h - arm_h / 2, star * c])
            arm = _beam((0, base_h, 0), tip, arm_w, arm_h)
            stem = _cylinder(tip, tip - (0, base_h - 2 * caster_r - arm_h / 2, 0), lt * 0.3, sections=8)
            axis = np.array([c, 0.0, -s]) if not centred else np.array([1.0, 0.0, 0.0])
            ctr = np.array([tip[0], caster_r, tip[2]])
            wheel = _cylinder(ctr - axis * lt * 0.5, ctr + axis * lt * 0.5, caster_r, sections=12)
            add = asm.centre if centred else asm.pair
            for part, name in ((arm, "star_arm"), (stem, "caster_stem"), (wheel, "caster")):
                add(part, name)
        params.update(star_radius=star, star_arms=n_arms, column_radius=col_r)
    else:  # sled: a bent tube on each side, runner on the floor
        tr = thin / 2 * _u(rng, 1.0, 1.3)
        xr = sw / 2 - tr - _u(rng, 0.0, 0.03)
        zrf, zrb = sd / 2 + _u(rng, -0.02, 0.05), -sd / 2 - _u(rng, -0.02, 0.05)
        asm.pair(_cylinder((xr, tr, zrf), (xr, tr, zrb), tr, sections=10), "runner")
        asm.pair(_cylinder((xr, tr, zrf), (xr, under + 0.005, zf), tr, sections=10), "front_upright")
        asm.pair(_cylinder((xr, tr, zrb), (xr, under + 0.005, zb), tr, sections=10), "back_upright")
        if rng.random() < 0.5:
            asm.centre(_cylinder((-xr, tr, zrb), (xr, tr, zrb), tr, sections=10), "rear_bar")
        asm.pair(_cylinder((xr, under - tr, zf), (xr, under - tr, zb), tr, sections=10), "seat_rail")
        params.update(tube=2 * tr)
        xl = xr

    # The back is built upright, then tilted about the seat's rear edge.
    first = len(asm.parts)
    top = sh + bh
    zp = zb if base != "swivel" else -sd / 2 + lt / 2
    xp = xl if base != "swivel" else sw / 2 - lt
    rail_h = _u(rng, 0.05, 0.1)
    posts = back != "solid" or base != "swivel" and rng.random() < 0.5
    if posts:
        asm.pair(post((xp, under, zp), (xp, top, zp), lt), "back_post")
    if back == "solid":
        ph = bh * _u(rng, 0.55, 0.95)
        pw = 2 * xp + (-lt if posts else lt)
        asm.centre(_box((pw, ph, lt * 0.9), (0, top - ph / 2, zp)), "back_panel")
        if base == "swivel" and ph < bh - 0.02:
            spine_w = sw * 0.25
            spine = (spine_w, top - ph - under + 0.04, lt * 0.9)
            asm.centre(_box(spine, (0, (top - ph + under) / 2, zp - lt * 0.5)), "spine")
        elif not posts:
            asm.centre(_box((pw, top - ph - sh + 0.02, lt * 0.9), (0, (top - ph + sh) / 2, zp)), "back_lower")
        params.update(panel_height=ph)
    else:
        asm.centre(_box((2 * xp + lt, rail_h, lt), (0, top - rail_h / 2, zp)), "top_rail")
        low = sh + _u(rng, 0.04, 0.12)
        if back == "vertical_slats":
            n = int(rng.integers(3, 8))
            sl_w = _u(rng, 0.025, 0.06)
            xs = np.linspace(-(xp - lt / 2 - sl_w), xp - lt / 2 - sl_w, n)
            slat_size = (sl_w, top - rail_h - low + 0.01, thin)
            for k, x in enumerate(xs):  # the middle slat (odd n) is centred, the +x ones paired
                if 2 * k + 1 == n:
                    asm.centre(_box(slat_size, (0.0, (top - rail_h + low) / 2, zp)), "slat")
                elif 2 * k + 1 > n:
                    asm.pair(_box(slat_size, (float(x), (top - rail_h + low) / 2, zp)), "slat")
            params.update(slats=n)
        else:
            n = int(rng.integers(2, 5))
            ys = np.linspace(low, top - rail_h - 0.05, n)
            for y in ys:
                asm.centre(_box((2 * xp, _u(rng, 0.03, 0.06), thin), (0, y, zp)), "rail")
            params.update(rails=n)
    asm.transform(first, lambda v: _rot_x(v, -tilt, sh, zp))

    if arms:
        ah = sh + _u(rng, 0.18, 0.26)
        aw = _u(rng, 0.04, 0.07)
        xa = sw / 2 - aw / 2 + _u(rng, 0.0, 0.03)
        if base == "swivel":
            asm.pair(_box((thin * 1.5, ah - under, lt * 1.5), (xa, (ah + under) / 2, -sd * 0.05)), "arm_support")
            asm.pair(_box((aw, lt * 0.8, sd * _u(rng, 0.45, 0.6)), (xa, ah, -sd * 0.05)), "arm_pad")
        else:
            za = sd / 2 - _u(rng, 0.02, 0.08)
            asm.pair(post((xa, under, za), (xa, ah, za), lt), "arm_post")
            asm.pair(_box((aw, lt * 0.8, za - zp + lt), (xa, ah, (za + zp) / 2)), "arm_rail")
        params.update(arm_height=ah)
    variant = f"{base}/{back}/{'arms' if arms else 'no_arms'}"
    params["size"] = size
    return asm, variant, params


# ----------------------------------------------------------------------------------------------
# Tables
# ----------------------------------------------------------------------------------------------


def _table(rng: np.random.Generator) -> tuple[_Assembly, str, dict]:
    top = _pick(rng, VARIANTS["table"]["top"], [0.6, 0.4])
    if top == "round":
        support = _pick(rng, ("four_legs", "pedestal"), [0.5, 0.5])
    else:
        support = _pick(rng, VARIANTS["table"]["support"], [0.5, 0.2, 0.3])
    h = _u(rng, 0.68, 0.78) if rng.random() < 0.8 else _u(rng, 0.4, 0.5)
    if top == "round":
        w = d = _u(rng, 0.6, 1.2)
    else:
        w = _u(rng, 0.8, 1.8)
        d = w * _u(rng, 0.45, 0.8)
    size = max(w, d, h)
    tt = size * _u(rng, 0.025, 0.045)
    lt = size * _u(rng, 0.03, 0.05)
    thin = size * _u(rng, 0.02, 0.03)
    under = h - tt
    asm = _Assembly()
    if top == "round":
        asm.centre(_cylinder((0, under, 0), (0, h, 0), w / 2, sections=40), "top")
    else:
        asm.centre(_box((w, tt, d), (0, h - tt / 2, 0)), "top")
    stretcher = "none"
    params: dict[str, Any] = dict(top=top, support=support, width=w, depth=d, height=h, top_thickness=tt, leg=lt,
                                  thin=thin)
    round_legs = bool(rng.random() < 0.5)
    taper = _u(rng, 0.6, 1.0)

    def leg(p0, p1, t):
        if round_legs:
            return _cylinder(p0, p1, t / 2, t / 2 * taper, sections=12)
        return _beam(p0, p1, t, t, up=(0, 0, 1))

    if support == "four_legs":
        if top == "round":
            xl = zl = w / 2 * _u(rng, 0.5, 0.65)
        else:
            xl, zl = w / 2 - lt / 2 - _u(rng, 0.0, 0.08), d / 2 - lt / 2 - _u(rng, 0.0, 0.06)
        splay = _u(rng, 0.0, 0.06) if rng.random() < 0.3 else 0.0
        for z, name in ((zl, "front_leg"), (-zl, "back_leg")):
            asm.pair(leg((xl + splay, 0, z + np.sign(z) * splay), (xl, under, z), lt), name)
        if top == "rectangular" and rng.random() < 0.6:
            ah, at = size * _u(rng, 0.05, 0.08), thin
            asm.pair(_box((at, ah, 2 * zl), (xl - lt / 2 + at / 2, under - ah / 2, 0)), "side_apron")
            for z, name in ((zl, "front_apron"), (-zl, "back_apron")):
                asm.centre(_box((2 * xl, ah, at), (0, under - ah / 2, z - np.sign(z) * (lt / 2 - at / 2))), name)
            params["apron"] = ah
        stretcher = _pick(rng, ("none", "h", "box", "shelf") if top == "rectangular" else ("none", "h", "box"))
        ys = h * _u(rng, 0.15, 0.35)
        out = splay * (1 - ys / under)  # where the splayed legs are at the stretcher height
        xs, zs = xl + out, zl + out
        if stretcher in ("h", "box"):
            asm.pair(_cylinder((xs, ys, zs), (xs, ys, -zs), thin / 2, sections=10), "side_stretcher")
        if stretcher == "h":
            asm.centre(_cylinder((-xs, ys, 0), (xs, ys, 0), thin / 2, sections=10), "cross_stretcher")
        if stretcher == "box":
            for z, name in ((zs, "front_stretcher"), (-zs, "back_stretcher")):
                asm.centre(_cylinder((-xs, ys, z), (xs, ys, z), thin / 2, sections=10), name)
        if stretcher == "shelf":
            asm.centre(_box((2 * xs, thin, 2 * zs), (0, ys, 0)), "shelf")
        params.update(splay=splay, round_legs=round_legs)
    elif support == "pedestal":
        two = top == "rectangular" and w > 1.3
        col_r = size * _u(rng, 0.03, 0.06)
        foot = _pick(rng, ("disc", "cross", "star"))
        reach = min(w, d) / 2 * _u(rng, 0.5, 0.8)

        def pedestal(x: float, add) -> None:
            add(_cylinder((x, 0, 0), (x, under + 0.01, 0), col_r, col_r * _u(rng, 0.6, 1.0), sections=20), "column")
            if foot == "disc":
                add(_cylinder((x, 0, 0), (x, thin * 1.5, 0), reach, sections=32), "foot_disc")
            elif foot == "cross":
                add(_beam((x, thin, -reach), (x, thin, reach), lt, thin * 2), "foot_z")
                add(_beam((x - reach, thin, 0), (x + reach, thin, 0), lt, thin * 2), "foot_x")
            else:  # four feet on the diagonals, each one a mirrored pair
                for zs in (1, -1):
                    tip = (x + reach * 0.7, thin / 2, zs * reach * 0.7)
                    asm.pair(_beam((x, thin * 1.5, 0), tip, lt, thin * 2), "foot")
                    if add is asm.pair:
                        tip = (x - reach * 0.7, thin / 2, zs * reach * 0.7)
                        asm.pair(_beam((x, thin * 1.5, 0), tip, lt, thin * 2), "foot")
            add(_box((col_r * 4, thin, col_r * 4), (x, under - thin / 2, 0)), "top_plate")

        if two:
            pedestal(w / 2 * _u(rng, 0.45, 0.6), asm.pair)
        else:
            pedestal(0.0, asm.centre)
        params.update(column_radius=col_r, foot=foot, pedestals=2 if two else 1)
    else:  # trestle: an end frame near each side, tied by a long stretcher
        xt = w / 2 - _u(rng, 0.08, 0.18)
        zt = d / 2 - _u(rng, 0.03, 0.08)
        bar_h = size * _u(rng, 0.035, 0.05)
        asm.pair(_box((lt, bar_h, 2 * zt), (xt, bar_h / 2, 0)), "foot_bar")
        asm.pair(_box((lt, bar_h, 2 * zt * 0.9), (xt, under - bar_h / 2, 0)), "top_bar")
        if rng.random() < 0.5:
            asm.pair(_box((lt, under - 2 * bar_h + 0.02, d * _u(rng, 0.2, 0.4)), (xt, under / 2, 0)), "upright_panel")
            params["trestle"] = "panel"
        else:
            for z in (zt * 0.55, -zt * 0.55):
                asm.pair(_box((lt, under - 2 * bar_h + 0.02, lt), (xt, under / 2, z)), "upright_post")
            params["trestle"] = "posts"
        ys = h * _u(rng, 0.25, 0.5)
        asm.centre(_box((2 * xt, thin * 1.5, thin * 1.5), (0, ys, 0)), "long_stretcher")
        stretcher = "h"
    params["stretcher"] = stretcher
    params["size"] = size
    return asm, f"{top}/{support}/{stretcher}", params


# ----------------------------------------------------------------------------------------------
# Cars (length along z, nose at +z)
# ----------------------------------------------------------------------------------------------

_CAR_BODY = {
    #         length        width        clearance     belt          roof          wheel radius
    "sedan": ((4.3, 5.0), (1.75, 1.9), (0.15, 0.2), (0.85, 0.95), (1.38, 1.5), (0.31, 0.34)),
    "suv": ((4.4, 4.9), (1.85, 2.0), (0.22, 0.28), (1.0, 1.12), (1.68, 1.85), (0.37, 0.41)),
    "pickup": ((5.0, 5.6), (1.9, 2.0), (0.24, 0.3), (1.02, 1.12), (1.75, 1.9), (0.39, 0.43)),
    "sports": ((4.2, 4.6), (1.85, 1.95), (0.1, 0.13), (0.68, 0.78), (1.08, 1.22), (0.32, 0.35)),
}

# Cabin footprint as a fraction of the length, its front set back from the front axle in wheel
# radii, and the windshield / rear window runs in units of the cabin height (slope = 1 / run).
_CABIN = {
    "sedan": {"length": (0.42, 0.5), "setback": (0.2, 1.2), "windshield": (1.3, 1.8), "rear_window": (1.1, 1.6)},
    "suv": {"length": (0.6, 0.68), "setback": (0.2, 1.2), "windshield": (0.9, 1.3), "rear_window": (0.05, 0.25)},
    "pickup": {"length": (0.3, 0.42), "setback": (0.2, 1.2), "windshield": (0.7, 1.0), "rear_window": (0.1, 0.25)},
    "sports": {"length": (0.4, 0.48), "setback": (1.2, 2.2), "windshield": (1.6, 2.2), "rear_window": (1.3, 2.0)},
}


def _wheel(add, centre, radius: float, width: float, style: str, spokes: int, spoke_w: float) -> None:
    """Tyre (elliptical torus), hub and spokes or a disc, axis along x, via ``add``.

    The tyre's inner edge is the rim: a separate rim ring would intersect the tyre all around,
    and those intersections dominate the cost of clipping the soup to its boundary.
    """
    c = np.asarray(centre, float)
    rim = radius * 0.62
    radial = (radius - rim) / 2
    ax = np.array([1.0, 0.0, 0.0])
    add(_torus(c, ax, rim + radial, radial, width / 2, sections=20, tube=8), "tyre")
    face = c[0] + width * 0.3
    add(_cylinder((face - width * 0.55, c[1], c[2]), (face + width * 0.15, c[1], c[2]), rim * 0.3, sections=12), "hub")
    if style == "disc":
        disc = _cylinder((face - width * 0.12, c[1], c[2]), (face + width * 0.05, c[1], c[2]), rim * 1.04, sections=20)
        add(disc, "disc")
        return
    for k in range(spokes):
        t = 2 * np.pi * k / spokes
        d = np.array([0.0, np.cos(t), np.sin(t)])
        p0 = np.array([face, c[1], c[2]]) + d * rim * 0.2
        p1 = np.array([face - width * 0.05, c[1], c[2]]) + d * rim * 1.06
        add(_beam(p0, p1, spoke_w, width * 0.22, up=ax), "spoke")


def _car(rng: np.random.Generator) -> tuple[_Assembly, str, dict]:
    body = _pick(rng, VARIANTS["car"]["body"])
    ranges = _CAR_BODY[body]
    L, W, cl, belt, roof, R = (_u(rng, *r) for r in ranges)
    style = _pick(rng, VARIANTS["car"]["wheel"], [0.75, 0.25])
    tw = _u(rng, 0.2, 0.3)
    size = L
    thin = size * _u(rng, 0.02, 0.03)
    asm = _Assembly()
    hw = W / 2
    over_f = L * _u(rng, 0.16, 0.21)
    wb = L * _u(rng, 0.57, 0.62)
    zf_ax, zr_ax = L / 2 - over_f, L / 2 - over_f - wb
    # Wheel wells: the full-width body is split below the shoulder around each wheel.
    well = R + _u(rng, 0.04, 0.08)
    shoulder = 2 * R * _u(rng, 0.8, 0.92) + (cl * 0.3 if body == "sports" else 0.0)
    belt_f, belt_r = belt - _u(rng, 0.0, 0.1), belt
    shoulder = min(shoulder, belt_f - 0.12)
    nose, tail = L * _u(rng, 0.06, 0.1), L * _u(rng, 0.03, 0.07)
    y_nose = shoulder + (belt_f - shoulder) * _u(rng, 0.25, 0.5)
    y_tail = shoulder + (belt_r - shoulder) * _u(rng, 0.4, 0.8)
    ch = min(0.12, (shoulder - cl) * 0.4)
    top = shoulder + 0.02
    front = [(zf_ax + well + ch, cl), (L / 2, cl), (L / 2, top), (zf_ax + well, top), (zf_ax + well, cl + ch)]
    sill = [(zr_ax + well + ch, cl), (zf_ax - well - ch, cl), (zf_ax - well, cl + ch), (zf_ax - well, top),
            (zr_ax + well, top), (zr_ax + well, cl + ch)]
    rear = [(-L / 2, cl), (zr_ax - well - ch, cl), (zr_ax - well, cl + ch), (zr_ax - well, top), (-L / 2, top)]
    for prof, name in ((front, "front_block"), (sill, "sill_block"), (rear, "rear_block")):
        asm.centre(_prism_x(prof, hw), name)
    floor_centre = (0, (shoulder + cl) / 2 + 0.05, (zf_ax + zr_ax) / 2)
    asm.centre(_box((W - 2 * tw - 0.1, shoulder - cl, wb), floor_centre), "floor")

    cabin = _CABIN[body]
    cab_bot = L * _u(rng, *cabin["length"])
    z_cab_f = zf_ax - R * _u(rng, *cabin["setback"])
    z_cab_r = max(z_cab_f - cab_bot, -L / 2 + tail + 0.1)
    if body == "pickup":
        z_bed_f = z_cab_r
        bed_floor = shoulder + (belt_r - shoulder) * _u(rng, 0.1, 0.3)
        zb = z_bed_f + 0.02
        front_body = [(zb, shoulder), (L / 2, shoulder), (L / 2, y_nose), (L / 2 - nose, belt_f), (zb, belt_r)]
        asm.centre(_prism_x(front_body, hw), "front_body")
        bed = [(-L / 2, shoulder), (zb + 0.08, shoulder), (zb + 0.08, bed_floor), (-L / 2, bed_floor)]
        asm.centre(_prism_x(bed, hw), "bed_floor")
        wall = thin * _u(rng, 1.0, 1.4)
        wall_h, wall_y = belt_r - bed_floor + 0.02, (belt_r + bed_floor) / 2
        asm.pair(_box((wall, wall_h, z_bed_f + L / 2), (hw - wall / 2, wall_y, (z_bed_f - L / 2) / 2)), "bed_wall")
        asm.centre(_box((W - 2 * wall, wall_h, wall), (0, wall_y, -L / 2 + wall / 2)), "tailgate")
        cab_top_belt = belt_r
    else:
        prof = [(-L / 2, shoulder), (L / 2, shoulder), (L / 2, y_nose), (L / 2 - nose, belt_f),
                (-L / 2 + tail, belt_r), (-L / 2, y_tail)]
        asm.centre(_prism_x(prof, hw), "upper_body")
        cab_top_belt = belt_f + (belt_r - belt_f) * (L / 2 - nose - z_cab_f) / (L - nose - tail)
    # Cabin: a loft from the belt rectangle to a narrower, shorter roof rectangle.
    ws = (roof - belt) * _u(rng, *cabin["windshield"])
    rw = (roof - belt) * _u(rng, *cabin["rear_window"])
    if (z_cab_f - ws) - (z_cab_r + rw) < 0.3:
        scale = (z_cab_f - z_cab_r - 0.3) / (ws + rw)
        ws, rw = ws * scale, rw * scale
    y_cb = min(cab_top_belt, belt_f) - 0.05
    tumble = _u(rng, 0.08, 0.2)
    xb, xt = hw - 0.03, hw - 0.03 - tumble
    rect = lambda x, y, z0, z1: np.array([[x, y, z1], [-x, y, z1], [-x, y, z0], [x, y, z0]])  # noqa: E731
    asm.centre(_loft([rect(xb, y_cb, z_cab_r, z_cab_f), rect(xt, roof, z_cab_r + rw, z_cab_f - ws)]), "cabin")

    # Bumpers, mirrors and the class's own thin parts.
    bump_h = _u(rng, 0.1, 0.18)
    for z, name in ((L / 2 + 0.02, "front_bumper"), (-L / 2 - 0.02, "rear_bumper")):
        asm.centre(_box((W * 0.96, bump_h, thin * 2), (0, cl + ch + bump_h / 2, z)), name)
    mz = z_cab_f - 0.12
    mirror = _beam((xb - 0.05, y_cb + 0.12, mz), (hw + 0.16, y_cb + 0.14, mz - 0.05), 0.1, thin * 1.6, up=(0, 0, 1))
    asm.pair(mirror, "mirror")
    extras = []
    if body == "suv" and rng.random() < 0.7:
        rx, z0, z1 = xt - 0.12, z_cab_r + rw, z_cab_f - ws
        asm.pair(_box((thin * 1.2, thin * 1.2, z1 - z0 - 0.1), (rx, roof + 0.07, (z0 + z1) / 2)), "roof_rail")
        for z in (z_cab_f - ws - 0.1, z_cab_r + rw + 0.1):
            asm.pair(_box((thin, 0.08, thin * 1.5), (rx, roof + 0.03, z)), "rail_post")
        extras.append("roof_rails")
    if body == "suv" and rng.random() < 0.4:
        zs, ys = -L / 2 - tw / 2 - 0.02, (shoulder + belt) / 2
        asm.centre(_torus((0, ys, zs), (0, 0, 1), R * 0.81, R * 0.19, tw / 2, sections=28, tube=10), "spare_tyre")
        asm.centre(_cylinder((0, ys, zs - tw * 0.3), (0, ys, zs + tw * 0.5), R * 0.64, sections=28), "spare_cover")
        extras.append("spare")
    if body in ("sports", "sedan") and rng.random() < (0.6 if body == "sports" else 0.2):
        wing_y = belt_r + _u(rng, 0.12, 0.28)
        wz = -L / 2 + tail * 0.8
        asm.pair(_box((thin, wing_y - belt_r + 0.06, 0.12), (hw * 0.6, (wing_y + belt_r) / 2 - 0.03, wz)), "wing_strut")
        wing = (W * _u(rng, 0.75, 0.95), thin * 1.2, _u(rng, 0.2, 0.32))
        asm.centre(_box(wing, (0, wing_y, wz - 0.03), tilt=np.deg2rad(8)), "wing")
        extras.append("wing")

    spokes = int(rng.choice([4, 5, 6]))
    spoke_w = size * _u(rng, 0.02, 0.025)
    xw = hw + _u(rng, 0.02, 0.05) - tw / 2
    for z in (zf_ax, zr_ax):
        _wheel(asm.pair, (xw, R, z), R, tw, style, spokes, spoke_w)
    params = dict(body=body, wheel=style, length=L, width=W, clearance=cl, belt=belt, roof=roof, wheel_radius=R,
                  tyre_width=tw, wheelbase=wb, spokes=spokes if style == "spokes" else 0, thin=min(thin, spoke_w),
                  size=size, extras="+".join(extras) or "none")
    return asm, f"{body}/{style}" + "".join(f"/{e}" for e in extras), params


# ----------------------------------------------------------------------------------------------
# Public API
# ----------------------------------------------------------------------------------------------


def _make(category: str, builder, index: int, seed: int) -> ProceduralShape:
    asm, variant, params = builder(shape_rng(category, index, seed))
    v, f = asm.mesh()
    v[:, 1] -= v[:, 1].min()  # tilted legs' end caps dip a little below the floor
    params = _plain(params)
    params["parts"] = len(asm.parts)
    return ProceduralShape(vertices=v, faces=f, category=category, index=int(index), seed=int(seed), variant=variant,
                           params=params)


def make_chair(index: int, seed: int = 0) -> ProceduralShape:
    """Chair ``index`` of ``seed``: four legs, swivel star base or sled; solid, slatted or
    railed back; with or without arms. About 0.45-0.65 m wide, 0.8-1.1 m tall."""
    return _make("chair", _chair, index, seed)


def make_table(index: int, seed: int = 0) -> ProceduralShape:
    """Table ``index`` of ``seed``: rectangular or round top on four legs, one or two
    pedestals or trestles, with or without aprons, stretchers or a shelf. 0.6-1.8 m wide."""
    return _make("table", _table, index, seed)


def make_car(index: int, seed: int = 0) -> ProceduralShape:
    """Car ``index`` of ``seed``: sedan, SUV, pickup or sports car; lower body from extruded
    side profiles with wheel wells, a tapered cabin loft, bumpers, mirrors, spoked or disc
    wheels, and per class roof rails, spare tyre, rear wing or an open bed. 4.2-5.6 m long."""
    return _make("car", _car, index, seed)


#: category -> generator ``(index, seed=0) -> ProceduralShape``.
GENERATORS: dict[str, Callable[..., ProceduralShape]] = {"chair": make_chair, "table": make_table, "car": make_car}


def make_shape(category: str, index: int, seed: int = 0) -> ProceduralShape:
    """Shape ``index`` of class ``category`` (one of :data:`CATEGORIES`) under ``seed``.

    Returns
    -------
    ProceduralShape with ``vertices`` (V, 3) float64 in metres and ``faces`` (F, 3) int64,
    +y up, +z front, exactly mirror-symmetric about x = 0. Same triple, same arrays.
    """
    try:
        gen = GENERATORS[category]
    except KeyError:
        raise ValueError(f"unknown procedural category {category!r} (known: {', '.join(CATEGORIES)})") from None
    if int(index) < 0:
        raise ValueError(f"shape index must be >= 0, got {index}")
    return gen(index, seed)
