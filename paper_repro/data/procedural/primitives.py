"""Closed, outward-oriented triangle primitives and the assembly of parts into a soup.

Circles come from ``_ring``, whose points are built in mirrored pairs, so that a primitive
centred on ``x = 0`` with its axis in the ``x = 0`` plane (or along ``x``) is exactly
mirror-symmetric; ``_Assembly.pair`` adds a part and its exact mirror image.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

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


