"""Building fixtures and sanitary ware: Door (in its frame), Window (sliding, hung, casement,
awning sashes), Toilet (seat and lid) and Faucet (swivelling spout, lever or turning handles).

Sizes in metres; the frame or body is the root link.
"""
from __future__ import annotations

import numpy as np

from . import materials as M
from . import primitives as P
from .builder import DEG, ObjectBuilder, lid_hinge, side_hinge, top_hinge
from .casework import panel_boxes


def frame_boxes(x0, x1, z0, z1, y0, y1, width: float, mat, sill: bool = True) -> list:
    """A rectangular frame around the opening x0..x1, z0..z1 (jambs, head and sill), from y0
    (front) to y1, members ``width`` wide."""
    boxes = [((x0 - width, y0, z0 - (width if sill else 0.0)), (x0, y1, z1 + width), mat),
             ((x1, y0, z0 - (width if sill else 0.0)), (x1 + width, y1, z1 + width), mat),
             ((x0, y0, z1), (x1, y1, z1 + width), mat)]
    if sill:
        boxes.append(((x0, y0, z0 - width), (x1, y1, z0), mat))
    return boxes


def _lever(xc: float, zc: float, y_face: float, toward: float, mat) -> list:
    """A door lever: a rose on the face and a bar pointing ``toward`` (+1 right, -1 left)."""
    rose = ((xc - 0.025, y_face - 0.01, zc - 0.04), (xc + 0.025, y_face, zc + 0.04), mat)
    neck = ((xc - 0.008, y_face - 0.05, zc - 0.008), (xc + 0.008, y_face - 0.01, zc + 0.008), mat)
    x_end = xc + toward * 0.12
    bar = ((min(xc, x_end) - 0.008, y_face - 0.065, zc - 0.009), (max(xc, x_end) + 0.008, y_face - 0.045, zc + 0.009),
           mat)
    return [rose, neck, bar]


def door(b: ObjectBuilder, rng) -> None:
    """A door in its frame: one leaf (hinged left or right) or a pair, flat, panelled or half
    glazed, with a lever handle; opens outward towards -Y."""
    pal = M.Palette(rng)
    leaf = pal.set("front", M.WOODS + M.PAINTS)
    pal.roles["body"] = (M.Material("body", leaf.diffuse, leaf.roughness) if rng.random() < 0.5
                         else pal.set("body", M.PAINTS + M.WOODS))
    pal.set("handle", ("steel", "brass", "black_paint", "chrome"))
    pal.set("glass", "glass")
    pal.derive("accent", "front", 0.93)
    double = rng.random() < 0.65
    Wo = rng.uniform(1.2, 1.8) if double else rng.uniform(0.72, 0.96)
    Ho = rng.uniform(1.95, 2.2)
    fw, fd = rng.uniform(0.04, 0.1), rng.uniform(0.1, 0.2)
    t = rng.uniform(0.035, 0.05)
    g = float(rng.uniform(0.003, 0.006))
    threshold = rng.random() < 0.5
    yf, yb = -fd / 2, fd / 2
    x0, x1 = -Wo / 2, Wo / 2
    z0 = fw if threshold else 0.0
    # jambs and head, and a threshold under the leaf or jambs down to the floor
    boxes = frame_boxes(x0, x1, z0, z0 + Ho, yf, yb, fw, pal["body"], sill=threshold)
    # a stop strip inside the frame behind the leaf (the leaf shuts against it)
    stop = 0.015
    y_stop = yf + t + g
    boxes += [((x0, y_stop, z0), (x0 + stop, y_stop + 0.02, z0 + Ho), pal["body"]),
              ((x1 - stop, y_stop, z0), (x1, y_stop + 0.02, z0 + Ho), pal["body"]),
              ((x0, y_stop, z0 + Ho - stop), (x1, y_stop + 0.02, z0 + Ho), pal["body"])]
    b.add_body(P.box_union(boxes))
    style = str(rng.choice(["flat", "shaker", "glass"], p=[0.35, 0.4, 0.25]))
    angle = float(rng.uniform(90, 110) * DEG)
    hinge = str(rng.choice(["left", "right"]))
    leaves = [("left", x0 + g, -g / 2), ("right", g / 2, x1 - g)] if double else \
        [(hinge, x0 + g, x1 - g)]
    for side, lx0, lx1 in leaves:
        lz0, lz1 = z0 + g, z0 + Ho - g
        bx = panel_boxes(lx0, lx1, lz0, lz1, yf, yf + t, style if style != "glass" else "shaker",
                         pal["front"], pal["glass"], pal["accent"])
        if style == "glass":
            # glazed upper part: a frame with a pane over a solid lower panel
            zm = lz0 + 0.5 * (lz1 - lz0)
            bx = [((lx0, yf, lz0), (lx1, yf + t, zm), pal["front"])]
            bx += panel_boxes(lx0, lx1, zm, lz1, yf, yf + t, "glass", pal["front"], pal["glass"])
        xh = lx1 - 0.07 if side == "left" else lx0 + 0.07
        face = yf - (0.3 * t if style != "flat" else 0.0)
        bx += _lever(xh, lz0 + rng.uniform(0.95, 1.05), face, -1.0 if side == "left" else 1.0, pal["handle"])
        # the rose reaches back to the leaf's face
        bx.append(((xh - 0.02, face - 0.002, lz0 + 0.9), (xh + 0.02, yf, lz0 + 1.1), pal["handle"]))
        axis, origin = side_hinge((lx0, yf, lz0), (lx1, yf + t, lz1), side)
        b.add_part("door", P.box_union(bx), "revolute", axis, origin, 0.0, angle)


def _sash(x0, x1, z0, z1, y0, y1, rail, mat, glass, handle_at=None, hmat=None) -> list:
    """Boxes of a glazed sash: a frame of ``rail`` wide members around a pane, and a small
    handle block at ``handle_at`` (x, z) on its face."""
    mid = (y0 + y1) / 2
    boxes = [((x0, y0, z0), (x0 + rail, y1, z1), mat), ((x1 - rail, y0, z0), (x1, y1, z1), mat),
             ((x0, y0, z0), (x1, y1, z0 + rail), mat), ((x0, y0, z1 - rail), (x1, y1, z1), mat),
             ((x0 + rail, mid - 0.003, z0 + rail), (x1 - rail, mid + 0.003, z1 - rail), glass)]
    if handle_at is not None:
        hx, hz = handle_at
        # kept within the sash so it never reaches the frame
        boxes.append(((hx - 0.01, y0 - 0.025, max(hz - 0.05, z0)), (hx + 0.01, y0, min(hz + 0.05, z1)), hmat or mat))
    return boxes


def window(b: ObjectBuilder, rng) -> None:
    """A window frame with sashes: two sliding side by side, two hung (lower up, upper down),
    one or two casements hinged at the sides, or one or two awnings hinged at the top."""
    pal = M.Palette(rng)
    pal.set("body", ("white_plastic", "white_paint", "oak", "walnut", "dark_steel", "grey_paint"))
    pal.roles["front"] = M.Material("front", pal["body"].diffuse, pal["body"].roughness)
    pal.set("glass", "glass")
    pal.set("handle", ("steel", "white_plastic", "brass", "black_plastic"))
    kind = rng.choice(["sliding", "hung", "casement", "awning"], p=[0.28, 0.24, 0.3, 0.18])
    W = rng.uniform(0.8, 1.6) if kind in ("sliding", "casement") else rng.uniform(0.6, 1.1)
    H = rng.uniform(0.6, 1.0) if kind == "sliding" else rng.uniform(0.8, 1.5)
    fw, fd = rng.uniform(0.04, 0.08), rng.uniform(0.08, 0.14)
    g = float(rng.uniform(0.003, 0.005))
    st = rng.uniform(0.035, 0.05)   # sash thickness
    rail = rng.uniform(0.035, 0.06)
    yf, yb = -fd / 2, fd / 2
    x0, x1, z0, z1 = -W / 2, W / 2, fw, fw + H
    boxes = frame_boxes(x0, x1, z0, z1, yf, yb, fw, pal["body"])
    # a sill projecting to the front
    boxes.append(((x0 - fw - 0.02, yf - 0.04, 0.0), (x1 + fw + 0.02, yf, 0.6 * fw), pal["body"]))
    sash, glass, hm = pal["front"], pal["glass"], pal["handle"]
    parts = []
    if kind == "sliding":
        ov = rail  # the sashes overlap by one stile in the middle
        ya = yf + 0.01
        yb_ = ya + st + g
        # right sash on the front track slides left; left sash on the back track slides right
        sa = (0.0 - ov / 2, x1 - g, z0 + g, z1 - g, ya, ya + st)
        sb = (x0 + g, 0.0 + ov / 2, z0 + g, z1 - g, yb_, yb_ + st)
        w_sash = sa[1] - sa[0]
        share = rng.uniform(0.6, 0.9)
        parts.append(("sash", _sash(*sa, rail, sash, glass, (sa[1] - rail / 2 - 0.02, (z0 + z1) / 2), hm),
                      "prismatic", (-1.0, 0.0, 0.0), (sa[1], ya, z0), share * (w_sash - ov)))
        parts.append(("sash", _sash(*sb, rail, sash, glass), "prismatic", (1.0, 0.0, 0.0), (sb[0], yb_, z0),
                      share * (w_sash - ov)))
        if yb_ + st + 0.005 > yb:
            boxes.append(((x0, yb, z0 - fw), (x1, yb_ + st + 0.01, z1 + fw), pal["body"]))
    elif kind == "hung":
        ov = rail
        ya = yf + 0.01
        yb_ = ya + st + g
        zm = (z0 + z1) / 2
        lower = (x0 + g, x1 - g, z0 + g, zm + ov / 2, ya, ya + st)
        upper = (x0 + g, x1 - g, zm - ov / 2, z1 - g, yb_, yb_ + st)
        h_sash = lower[3] - lower[2]
        share = rng.uniform(0.6, 0.9)
        parts.append(("sash", _sash(*lower, rail, sash, glass, ((x0 + x1) / 2, lower[3] - rail / 2), hm),
                      "prismatic", (0.0, 0.0, 1.0), ((x0 + x1) / 2, ya, lower[2]), share * (h_sash - ov)))
        parts.append(("sash", _sash(*upper, rail, sash, glass), "prismatic", (0.0, 0.0, -1.0),
                      ((x0 + x1) / 2, yb_, upper[3]), share * (h_sash - ov)))
    elif kind == "casement":
        two = W > 0.9 or rng.random() < 0.6
        angle = float(rng.uniform(70, 100) * DEG)
        leaves = [("left", x0 + g, -g / 2), ("right", g / 2, x1 - g)] if two else \
            [(str(rng.choice(["left", "right"])), x0 + g, x1 - g)]
        for side, a, c in leaves:
            hx = c - rail / 2 if side == "left" else a + rail / 2
            bx = _sash(a, c, z0 + g, z1 - g, yf, yf + st, rail, sash, glass, (hx, (z0 + z1) / 2), hm)
            axis, origin = side_hinge((a, yf, z0 + g), (c, yf + st, z1 - g), side)
            parts.append(("sash", bx, "revolute", axis, origin, angle))
    else:
        two = H > 0.9 and rng.random() < 0.8
        angle = float(rng.uniform(40, 70) * DEG)
        zm = (z0 + z1) / 2
        rows = [(z0 + g, zm - g / 2), (zm + g / 2, z1 - g)] if two else [(z0 + g, z1 - g)]
        for a, c in rows:
            bx = _sash(x0 + g, x1 - g, a, c, yf, yf + st, rail, sash, glass, ((x0 + x1) / 2, a + rail / 2), hm)
            axis, origin = top_hinge((x0 + g, yf, a), (x1 - g, yf + st, c))
            parts.append(("sash", bx, "revolute", axis, origin, angle))
    b.add_body(P.box_union(boxes))
    for label, bx, jt, axis, origin, upper in parts:
        b.add_part(label, P.box_union(bx), jt, axis, origin, 0.0, float(upper))


def toilet(b: ObjectBuilder, rng) -> None:
    """A toilet: an elliptic bowl on a pedestal, a tank at the back, a ring seat and a lid on
    it, both hinged at the back. The lid hangs from the seat, so lifting the seat lifts the
    closed lid with it and the lid can open alone."""
    pal = M.Palette(rng)
    pal.set("body", "ceramic")
    seat_look = ("white_plastic", "ceramic", "black_plastic", "oak", "grey_plastic")
    pal.set("seat", seat_look)
    pal.roles["lid"] = M.Material("lid", pal["seat"].diffuse, pal["seat"].roughness)
    pal.set("inner", "ceramic")
    pal.set("button", ("chrome", "steel"))
    R = rng.uniform(0.17, 0.21)       # rim radius across (x)
    e = rng.uniform(1.2, 1.4)         # elongation along y
    Hr = rng.uniform(0.36, 0.42)      # rim height
    cy = 0.0
    w = 0.012
    prof = [(0.0, 0.0), (0.6 * R, 0.0), (0.5 * R, 0.12), (0.75 * R, 0.22), (R, Hr - 0.03), (R, Hr),
            (R - w, Hr), (0.55 * R, Hr - 0.1), (0.25 * R, Hr - 0.2), (0.0, Hr - 0.2)]
    bowl = P.lathe(prof, pal["body"], center=(0.0, cy, 0.0), segments=28, scale=(1.0, e),
                   materials=[pal["body"]] * 6 + [pal["inner"]] * 3)
    g = float(rng.uniform(0.003, 0.006))
    ts, lt = rng.uniform(0.015, 0.025), rng.uniform(0.015, 0.025)
    # seat: an elliptic ring on the rim
    ro, ri = R + 0.01, R - rng.uniform(0.05, 0.07)
    zs = Hr + g
    seat = P.lathe([(ri, 0.0), (ro, 0.0), (ro, ts), (ri, ts)], pal["seat"], center=(0.0, cy, zs), segments=28,
                   scale=(1.0, e), closed=True)
    ys_back = cy + e * ro
    # lid: an elliptic slab over the seat whose back edge lies behind the seat's by lt + g,
    # so the two stand side by side when both are up
    yl_back = ys_back + lt + g
    y_front = cy - e * ro
    ry = (yl_back - y_front) / 2
    zl = zs + ts + g
    lid_sec = P.ellipse(ro, ry, 28)
    lid = P.loft([lid_sec * 0.97, lid_sec, lid_sec, lid_sec * 0.95], [zl, zl + 0.004, zl + lt - 0.004, zl + lt],
                 pal["lid"], center=(0.0, y_front + ry, 0.0))
    up_s = float(rng.uniform(90, 100) * DEG)
    up_l = float(rng.uniform(90, 100) * DEG)
    # the tank stands behind the lid's swing, leaning back past 90 degrees included
    lean = (2 * ry + lt + g) * np.sin(max(up_s, up_l) - np.pi / 2) + 0.03
    ty0 = yl_back + lean
    tw, td, th = rng.uniform(0.34, 0.46), rng.uniform(0.14, 0.2), rng.uniform(0.3, 0.4)
    tank = P.rounded_box((-tw / 2, ty0, Hr - 0.02), (tw / 2, ty0 + td, Hr - 0.02 + th), pal["body"],
                         radius=0.02, bevel=0.01)
    # a block joining the pedestal to the tank, kept below the bowl's cavity
    neck = P.box((-0.12, cy + e * 0.6 * R, 0.05), (0.12, ty0 + 0.01, Hr - 0.14), pal["body"])
    button = P.cylinder((0.0, ty0 + td / 2, Hr - 0.02 + th + 0.004), 0.025, 0.008, pal["button"], segments=14)
    b.add_body(bowl, tank, neck, button)
    axis, origin = lid_hinge((-ro, y_front, zs), (ro, ys_back, zs + ts))
    seat_link = b.add_part("seat", seat, "revolute", axis, origin, 0.0, up_s)
    axis, origin = lid_hinge((-ro, y_front, zl), (ro, yl_back, zl + lt))
    b.add_part("lid", lid, "revolute", axis, origin, 0.0, up_l, parent=seat_link)


def faucet(b: ObjectBuilder, rng) -> None:
    """A faucet on a base plate: a column with a spout that swivels about the column, and
    either a single lever on top that lifts or two handles on the sides that turn."""
    pal = M.Palette(rng)
    pal.set("body", ("chrome", "steel", "brass", "black_paint", "brushed_aluminium"))
    pal.roles["spout"] = M.Material("spout", pal["body"].diffuse, pal["body"].roughness)
    pal.roles["handle"] = M.Material("handle", pal["body"].diffuse, pal["body"].roughness) if rng.random() < 0.7 \
        else pal.set("handle", ("white_plastic", "black_plastic", "chrome"))
    g = float(rng.uniform(0.002, 0.004))
    two = rng.random() < 0.7
    rc = rng.uniform(0.018, 0.028)         # column radius
    # column height; with side handles the spout must swing above them
    hc = rng.uniform(0.1, 0.22) if not two else rng.uniform(0.18, 0.26)
    pw = rng.uniform(0.06, 0.09) if not two else rng.uniform(0.2, 0.28)
    plate = P.rounded_box((-pw / 2, -0.03, 0.0), (pw / 2, 0.03, 0.012), pal["body"], radius=0.025, bevel=0.003)
    column = P.lathe([(0, 0.012), (1.15 * rc, 0.012), (rc, 0.03), (rc, hc), (0, hc)], pal["body"], segments=20)
    body = [plate, column]
    # spout: a collar around the column (a gap all round) with a curved tube out to the front
    zc = hc * rng.uniform(0.55, 0.8) if not two else max(0.13, hc * rng.uniform(0.55, 0.75))
    cr0, cr1, ch = rc + g, rc + g + 0.008, 0.03
    collar = P.lathe([(cr0, 0.0), (cr1, 0.0), (cr1, ch), (cr0, ch)], pal["spout"], center=(0, 0, zc), segments=20,
                     closed=True)
    reach = rng.uniform(0.12, 0.22)
    rise = rng.uniform(0.0, 0.08)
    rs = rng.uniform(0.009, 0.014)
    # out to the front along -Y, arching up by ``rise``, with a short nib pointing down at the end
    a = np.linspace(0.0, 1.0, 9)
    path = np.stack([np.zeros_like(a), -(cr1 - 0.004) - reach * a, zc + ch / 2 + rise * np.sin(np.pi * a) * 0.8], 1)
    nib = path[-1] + np.array([0.0, -0.006, -min(0.03, zc - 0.02)])
    path = np.concatenate([path, nib[None]])
    spout = P.tube(path, rs, pal["spout"], segments=10)
    swing = float(rng.uniform(40, 75) * DEG)
    b_parts = [("spout", P.merge([collar, spout]), "revolute", (0.0, 0.0, 1.0), (0.0, 0.0, zc), -swing, swing)]
    if not two:
        # single lever: a cap above the column, lever arm pointing back; lifts about its front edge
        rcap = rc * 0.95
        zcap = hc + g
        cap = P.cylinder((0.0, 0.0, zcap + 0.015), rcap, 0.03, pal["handle"], segments=18)
        arm_l = rng.uniform(0.06, 0.11)
        arm = P.box((-0.007, 0.0, zcap + 0.022), (0.007, rcap + arm_l, zcap + 0.032), pal["handle"])
        lever = P.merge([cap, arm])
        b_parts.append(("handle", lever, "revolute", (1.0, 0.0, 0.0), (0.0, -rcap, zcap), 0.0,
                        float(rng.uniform(30, 60) * DEG)))
    else:
        # two handles on stems at the plate's ends, each turning about its stem
        hx = pw / 2 - 0.03
        for sgn in (-1, 1):
            stem = P.cylinder((sgn * hx, 0.0, 0.012 + 0.025), 0.014, 0.05, pal["body"], segments=14)
            body.append(stem)
            z0 = 0.012 + 0.05 + g
            hub = P.cylinder((sgn * hx, 0.0, z0 + 0.012), 0.016, 0.024, pal["handle"], segments=14)
            if rng.random() < 0.5:
                arm = P.box((sgn * hx - 0.006, -0.07, z0 + 0.012), (sgn * hx + 0.006, 0.0, z0 + 0.022), pal["handle"])
            else:  # a cross handle
                arm = P.box_union([((sgn * hx - 0.045, -0.006, z0 + 0.012), (sgn * hx + 0.045, 0.006, z0 + 0.022),
                                    pal["handle"]),
                                   ((sgn * hx - 0.006, -0.045, z0 + 0.012), (sgn * hx + 0.006, 0.045, z0 + 0.022),
                                    pal["handle"])])
            # the left handle opens counter-clockwise seen from above, the right one clockwise
            b_parts.append(("handle", P.merge([hub, arm]), "revolute", (0.0, 0.0, float(-sgn)),
                            (sgn * hx, 0.0, z0), 0.0, float(rng.uniform(60, 90) * DEG)))
    b.add_body(*body)
    for label, mesh, jt, axis, origin, lo, hi in b_parts:
        b.add_part(label, mesh, jt, axis, origin, lo, hi)
