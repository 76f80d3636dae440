"""Procedural chairs: four legs, a swivel star base or a sled; solid, slatted or railed backs; arms."""

from __future__ import annotations

from typing import Any

import numpy as np

from .primitives import _Assembly, _beam, _box, _cylinder, _pick, _rot_x, _u
from .variants import VARIANTS

# ----------------------------------------------------------------------------------------------
# Chairs
# ----------------------------------------------------------------------------------------------


def build_chair(rng: np.random.Generator, floor: float) -> tuple[_Assembly, str, dict]:
    """One chair's parts, drawn from ``rng``; thin parts at least ``floor`` of its longest side.

    Returns ``(assembly, variant, params)``: the parts, the drawn kinds joined by ``/``, and the
    drawn dimensions (metres) and kinds.
    """
    base = _pick(rng, VARIANTS["chair"]["base"], [0.5, 0.25, 0.25])
    back = _pick(rng, VARIANTS["chair"]["back"], [0.4, 0.3, 0.3])
    arms = bool(rng.random() < (0.6 if base == "swivel" else 0.35))
    sw = _u(rng, 0.42, 0.6)  # seat width (x)
    sd = _u(rng, 0.4, 0.55)  # seat depth (z)
    sh = _u(rng, 0.42, 0.5)  # seat top height
    bh = _u(rng, 0.35, 0.6)  # back height above the seat
    star = _u(rng, 0.28, 0.34)  # swivel star radius
    size = max(sh + bh, 2 * star if base == "swivel" else sw)
    fl = floor * size  # thinnest part the grid holds, metres
    lt = max(size * _u(rng, 0.03, 0.045), fl)  # leg / post thickness
    thin = max(size * _u(rng, 0.02, 0.03), fl)  # slats, rails, stretchers, tubes
    st = max(_u(rng, 0.06, 0.09) if base == "swivel" else _u(rng, 0.03, 0.06), fl)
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
        mech = max(_u(rng, 0.04, 0.07), fl)
        asm.centre(_box((sw * 0.45, mech, sd * 0.45), (0, under - mech / 2, 0)), "mechanism")
        asm.centre(_cylinder((0, base_h - 0.02, 0), (0, under - mech + 0.01, 0), col_r, sections=16), "column")
        asm.centre(_cylinder((0, base_h - 0.03, 0), (0, base_h + 0.12, 0), col_r * 1.6, sections=16), "shroud")
        n_arms = 5 if rng.random() < 0.7 else 4
        angles = np.arange(n_arms) * 2 * np.pi / n_arms + (0.0 if n_arms == 5 else np.pi / 4)
        caster_r = max(_u(rng, 0.022, 0.03), fl / 2)
        arm_w, arm_h = lt * 1.1, max(lt * 0.8, fl)
        for psi in angles:
            s, c = np.sin(psi), np.cos(psi)
            if s < -1e-9:
                continue  # the -x arms are the mirror images of the +x ones
            centred = abs(s) < 1e-9
            s = 0.0 if centred else s
            tip = np.array([star * s, base_h - arm_h / 2, star * c])
            arm = _beam((0, base_h, 0), tip, arm_w, arm_h)
            stem = _cylinder(tip, tip - (0, base_h - 2 * caster_r - arm_h / 2, 0), max(lt * 0.3, fl / 2), sections=8)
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
    rail_h = max(_u(rng, 0.05, 0.1), fl)
    posts = back != "solid" or base != "swivel" and rng.random() < 0.5
    if posts:
        asm.pair(post((xp, under, zp), (xp, top, zp), lt), "back_post")
    if back == "solid":
        ph = bh * _u(rng, 0.55, 0.95)
        pw = 2 * xp + (-lt if posts else lt)
        pt = max(lt * 0.9, fl)  # panel thickness
        asm.centre(_box((pw, ph, pt), (0, top - ph / 2, zp)), "back_panel")
        if base == "swivel" and ph < bh - 0.02:
            spine_w = sw * 0.25
            spine = (spine_w, top - ph - under + 0.04, pt)
            asm.centre(_box(spine, (0, (top - ph + under) / 2, zp - lt * 0.5)), "spine")
        elif not posts:
            asm.centre(_box((pw, top - ph - sh + 0.02, pt), (0, (top - ph + sh) / 2, zp)), "back_lower")
        params.update(panel_height=ph)
    else:
        asm.centre(_box((2 * xp + lt, rail_h, lt), (0, top - rail_h / 2, zp)), "top_rail")
        low = sh + _u(rng, 0.04, 0.12)
        if back == "vertical_slats":
            n = int(rng.integers(3, 8))
            sl_w = max(_u(rng, 0.025, 0.06), fl)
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
                asm.centre(_box((2 * xp, max(_u(rng, 0.03, 0.06), fl), thin), (0, y, zp)), "rail")
            params.update(rails=n)
    asm.transform(first, lambda v: _rot_x(v, -tilt, sh, zp))

    if arms:
        ah = sh + _u(rng, 0.18, 0.26)
        aw = max(_u(rng, 0.04, 0.07), fl)
        xa = sw / 2 - aw / 2 + _u(rng, 0.0, 0.03)
        if base == "swivel":
            asm.pair(_box((thin * 1.5, ah - under, lt * 1.5), (xa, (ah + under) / 2, -sd * 0.05)), "arm_support")
            asm.pair(_box((aw, max(lt * 0.8, fl), sd * _u(rng, 0.45, 0.6)), (xa, ah, -sd * 0.05)), "arm_pad")
        else:
            za = sd / 2 - _u(rng, 0.02, 0.08)
            asm.pair(post((xa, under, za), (xa, ah, za), lt), "arm_post")
            asm.pair(_box((aw, max(lt * 0.8, fl), za - zp + lt), (xa, ah, (za + zp) / 2)), "arm_rail")
        params.update(arm_height=ah)
    variant = f"{base}/{back}/{'arms' if arms else 'no_arms'}"
    params["size"] = size
    return asm, variant, params
