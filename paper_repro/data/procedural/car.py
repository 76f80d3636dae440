"""Procedural cars (length along z, nose at +z): sedan, SUV, pickup, sports; spoked or disc wheels."""

from __future__ import annotations


import numpy as np

from .primitives import _Assembly, _beam, _box, _cylinder, _loft, _pick, _prism_x, _torus, _u
from .variants import VARIANTS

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


def _wheel(add, centre, radius: float, width: float, style: str, spokes: int, spoke_w: float, fl: float) -> None:
    """Tyre (elliptical torus), hub and spokes or a disc, axis along x, via ``add``.

    The tyre's inner edge is the rim: a separate rim ring would intersect the tyre all around,
    and those intersections dominate the cost of clipping the soup to its boundary.
    """
    c = np.asarray(centre, float)
    rim = radius * 0.62
    radial = (radius - rim) / 2
    if radial < fl / 2:  # the tyre's tube is at least the thinnest part
        radial = fl / 2
        rim = radius - 2 * radial
    ax = np.array([1.0, 0.0, 0.0])
    add(_torus(c, ax, rim + radial, radial, width / 2, sections=20, tube=8), "tyre")
    face = c[0] + width * 0.3
    add(_cylinder((face - width * 0.55, c[1], c[2]), (face + width * 0.15, c[1], c[2]), max(rim * 0.3, fl / 2),
                  sections=12), "hub")
    if style == "disc":
        disc = _cylinder((face - width * 0.12, c[1], c[2]), (face + width * 0.05, c[1], c[2]), rim * 1.04, sections=20)
        add(disc, "disc")
        return
    for k in range(spokes):
        t = 2 * np.pi * k / spokes
        d = np.array([0.0, np.cos(t), np.sin(t)])
        p0 = np.array([face, c[1], c[2]]) + d * rim * 0.2
        p1 = np.array([face - width * 0.05, c[1], c[2]]) + d * rim * 1.06
        add(_beam(p0, p1, spoke_w, max(width * 0.22, fl), up=ax), "spoke")


def build_car(rng: np.random.Generator, floor: float) -> tuple[_Assembly, str, dict]:
    """One car's parts, drawn from ``rng``; thin parts at least ``floor`` of its longest side.

    Returns ``(assembly, variant, params)``: the parts, the drawn kinds joined by ``/``, and the
    drawn dimensions (metres) and kinds.
    """
    body = _pick(rng, VARIANTS["car"]["body"])
    ranges = _CAR_BODY[body]
    L, W, cl, belt, roof, R = (_u(rng, *r) for r in ranges)
    style = _pick(rng, VARIANTS["car"]["wheel"], [0.75, 0.25])
    tw = _u(rng, 0.2, 0.3)
    size = L
    fl = floor * size  # thinnest part the grid holds, metres
    tw = max(tw, fl)  # tyre width
    thin = max(size * _u(rng, 0.02, 0.03), fl)
    asm = _Assembly()
    hw = W / 2
    over_f = L * _u(rng, 0.16, 0.21)
    wb = L * _u(rng, 0.57, 0.62)
    zf_ax, zr_ax = L / 2 - over_f, L / 2 - over_f - wb
    # Wheel wells: the full-width body is split below the shoulder around each wheel.
    well = R + _u(rng, 0.04, 0.08)
    shoulder = 2 * R * _u(rng, 0.8, 0.92) + (cl * 0.3 if body == "sports" else 0.0)
    belt_f, belt_r = belt - _u(rng, 0.0, 0.1), belt
    # the body above the wells holds the ends together: at least fl thick, at most half the side
    shoulder = min(shoulder, belt_f - max(0.12, min(fl, 0.5 * (belt_f - cl))))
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
    bump_h = max(_u(rng, 0.1, 0.18), fl)
    for z, name in ((L / 2 + 0.02, "front_bumper"), (-L / 2 - 0.02, "rear_bumper")):
        asm.centre(_box((W * 0.96, bump_h, thin * 2), (0, cl + ch + bump_h / 2, z)), name)
    mz = z_cab_f - 0.12
    mirror = _beam((xb - 0.05, y_cb + 0.12, mz), (hw + 0.16, y_cb + 0.14, mz - 0.05), max(0.1, fl), thin * 1.6,
                   up=(0, 0, 1))
    asm.pair(mirror, "mirror")
    extras = []
    if body == "suv" and rng.random() < 0.7:
        rx, z0, z1 = xt - 0.12, z_cab_r + rw, z_cab_f - ws
        asm.pair(_box((thin * 1.2, thin * 1.2, z1 - z0 - 0.1), (rx, roof + 0.07, (z0 + z1) / 2)), "roof_rail")
        for z in (z_cab_f - ws - 0.1, z_cab_r + rw + 0.1):
            asm.pair(_box((thin, max(0.08, fl), thin * 1.5), (rx, roof + 0.03, z)), "rail_post")
        extras.append("roof_rails")
    if body == "suv" and rng.random() < 0.4:
        zs, ys = -L / 2 - tw / 2 - 0.02, (shoulder + belt) / 2
        asm.centre(_torus((0, ys, zs), (0, 0, 1), R * 0.81, max(R * 0.19, fl / 2), tw / 2, sections=28, tube=10),
                   "spare_tyre")
        asm.centre(_cylinder((0, ys, zs - tw * 0.3), (0, ys, zs + tw * 0.5), R * 0.64, sections=28), "spare_cover")
        extras.append("spare")
    if body in ("sports", "sedan") and rng.random() < (0.6 if body == "sports" else 0.2):
        wing_y = belt_r + _u(rng, 0.12, 0.28)
        wz = -L / 2 + tail * 0.8
        asm.pair(_box((thin, wing_y - belt_r + 0.06, max(0.12, fl)), (hw * 0.6, (wing_y + belt_r) / 2 - 0.03, wz)),
                 "wing_strut")
        wing = (W * _u(rng, 0.75, 0.95), thin * 1.2, max(_u(rng, 0.2, 0.32), fl))
        asm.centre(_box(wing, (0, wing_y, wz - 0.03), tilt=np.deg2rad(8)), "wing")
        extras.append("wing")

    spokes = int(rng.choice([4, 5, 6]))
    spoke_w = max(size * _u(rng, 0.02, 0.025), fl)
    xw = hw + _u(rng, 0.02, 0.05) - tw / 2
    for z in (zf_ax, zr_ax):
        _wheel(asm.pair, (xw, R, z), R, tw, style, spokes, spoke_w, fl)
        # The axle ties the wheels to the floor: without it a wheel whose well is wider than a
        # voxel floats free of the body on the grid.
        asm.centre(_cylinder((-xw, R, z), (xw, R, z), max(R * 0.12, fl / 2), sections=12), "axle")
    params = dict(body=body, wheel=style, length=L, width=W, clearance=cl, belt=belt, roof=roof, wheel_radius=R,
                  tyre_width=tw, wheelbase=wb, spokes=spokes if style == "spokes" else 0, thin=min(thin, spoke_w),
                  size=size, extras="+".join(extras) or "none")
    return asm, f"{body}/{style}" + "".join(f"/{e}" for e in extras), params
