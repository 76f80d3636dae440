"""Procedural tables: rectangular or round tops on legs, pedestals or trestles; aprons, stretchers, shelves."""

from __future__ import annotations

from typing import Any

import numpy as np

from .primitives import _Assembly, _beam, _box, _cylinder, _pick, _u
from .variants import VARIANTS

# ----------------------------------------------------------------------------------------------
# Tables
# ----------------------------------------------------------------------------------------------


def build_table(rng: np.random.Generator, floor: float) -> tuple[_Assembly, str, dict]:
    """One table's parts, drawn from ``rng``; thin parts at least ``floor`` of its longest side.

    Returns ``(assembly, variant, params)``: the parts, the drawn kinds joined by ``/``, and the
    drawn dimensions (metres) and kinds.
    """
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
    fl = floor * size  # thinnest part the grid holds, metres
    tt = max(size * _u(rng, 0.025, 0.045), fl)
    lt = max(size * _u(rng, 0.03, 0.05), fl)
    thin = max(size * _u(rng, 0.02, 0.03), fl)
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
            ah, at = max(size * _u(rng, 0.05, 0.08), fl), thin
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
        col_r = max(size * _u(rng, 0.03, 0.06), fl)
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
        bar_h = max(size * _u(rng, 0.035, 0.05), fl)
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
