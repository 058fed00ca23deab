"""Things with lids and carried things: Laptop, Box, Chest, TrashCan, Suitcase, KitchenPot.

Bodies are open-topped (box walls fused with :func:`~.primitives.box_union`, or lathed cups), so
a raised lid shows an inside. Sizes in metres.
"""
from __future__ import annotations

import numpy as np

from . import materials as M
from . import primitives as P
from .builder import DEG, ObjectBuilder, lid_hinge
from .casework import Carcass, Cell, Column, Style, add_fronts


def open_box(lo, hi, wall: float, mat, inner=None, floor: float | None = None) -> list:
    """Boxes of an open-top box from ``lo`` to ``hi`` with walls ``wall`` thick; the inside
    faces take ``inner`` (a thin lining layer) when given."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    f = wall if floor is None else floor
    boxes = [((x0, y0, z0), (x1, y1, z0 + f), mat), ((x0, y0, z0), (x0 + wall, y1, z1), mat),
             ((x1 - wall, y0, z0), (x1, y1, z1), mat), ((x0, y0, z0), (x1, y0 + wall, z1), mat),
             ((x0, y1 - wall, z0), (x1, y1, z1), mat)]
    if inner is not None:
        e = 0.001
        boxes.append(((x0 + wall, y0 + wall, z0 + f), (x1 - wall, y1 - wall, z0 + f + e), inner))
    return boxes


def laptop(b: ObjectBuilder, rng) -> None:
    """A closed laptop: a base with keyboard and touchpad, a lid with the screen on its
    underside, hinged at the back edge (opens to 110-135 degrees)."""
    pal = M.Palette(rng)
    shell = pal.set("shell", ("brushed_aluminium", "black_plastic", "grey_plastic", "dark_steel", "white_plastic"))
    pal.roles["lidshell"] = M.Material("lidshell", shell.diffuse, shell.roughness)
    pal.set("keys", ("black_plastic", "grey_plastic"))
    pal.set("screen", "screen")
    pal.derive("pad", "shell", 0.85)
    W, D = rng.uniform(0.28, 0.4), rng.uniform(0.19, 0.27)
    T, lt = rng.uniform(0.012, 0.022), rng.uniform(0.005, 0.01)
    g = float(rng.uniform(0.003, 0.005))
    r = rng.uniform(0.004, 0.012)
    base = P.rounded_box((-W / 2, -D / 2, 0.0), (W / 2, D / 2, T), pal["shell"], radius=r, bevel=0.002)
    # keyboard: a plate of keys fused on the top face, touchpad in front of it
    kx0, kx1 = -0.44 * W, 0.44 * W
    ky0, ky1 = -D / 2 + 0.42 * D, D / 2 - 0.06 * D
    nx, ny = int(rng.integers(10, 15)), 5
    keys = [((kx0, ky0, T - 0.0005), (kx1, ky1, T + 0.0005), pal["keys"])]
    kw, kd = (kx1 - kx0) / nx, (ky1 - ky0) / ny
    for i in range(nx):
        for j in range(ny):
            keys.append(((kx0 + i * kw + 0.1 * kw, ky0 + j * kd + 0.1 * kd, T),
                         (kx0 + (i + 1) * kw - 0.1 * kw, ky0 + (j + 1) * kd - 0.1 * kd, T + 0.0012), pal["keys"]))
    pad = [((-0.15 * W, -D / 2 + 0.06 * D, T - 0.0005), (0.15 * W, -D / 2 + 0.36 * D, T + 0.0003), pal["pad"])]
    b.add_body(base, P.box_union(keys), P.box_union(pad))
    z0 = T + g
    lid = P.rounded_box((-W / 2, -D / 2, z0), (W / 2, D / 2, z0 + lt), pal["lidshell"], radius=r, bevel=0.0015)
    screen = P.box_union([((-0.45 * W, -D / 2 + 0.05 * D, z0 - 0.0004), (0.45 * W, D / 2 - 0.05 * D, z0 + 0.0008),
                           pal["screen"])])
    axis, origin = lid_hinge((-W / 2, -D / 2, z0), (W / 2, D / 2, z0 + lt))
    b.add_part("lid", P.merge([lid, screen]), "revolute", axis, origin, 0.0, float(rng.uniform(110, 135) * DEG))


def box(b: ObjectBuilder, rng) -> None:
    """A box: a hinged lid (flat, or with a skirt over the walls), two flaps hinged on the left
    and right (or front and back) top edges, or a lid sliding out to the front."""
    pal = M.Palette(rng)
    look = rng.choice(["cardboard", "plastic", "wood", "metal"])
    looks = {"cardboard": ("cardboard",), "plastic": M.PLASTICS, "wood": M.WOODS, "metal": M.METALS}[look]
    body = pal.set("body", looks)
    pal.roles["lid"] = M.Material("lid", body.diffuse, body.roughness) if rng.random() < 0.7 else pal.set("lid", looks)
    pal.derive("inner", "body", 0.75)
    pal.set("handle", M.METALS)
    W, D, H = rng.uniform(0.2, 0.6), rng.uniform(0.15, 0.5), rng.uniform(0.1, 0.4)
    wall = float(rng.uniform(0.004, 0.012) if look in ("cardboard", "metal", "plastic") else rng.uniform(0.01, 0.02))
    g = float(rng.uniform(0.002, 0.005))
    b.add_body(P.box_union(open_box((-W / 2, -D / 2, 0.0), (W / 2, D / 2, H), wall, pal["body"], pal["inner"])))
    kind = rng.choice(["lid", "skirt", "flaps", "slide"], p=[0.2, 0.15, 0.55, 0.1])
    lt = max(wall, rng.uniform(0.005, 0.02))
    if kind == "lid":
        lo, hi = np.array([-W / 2, -D / 2, H + g]), np.array([W / 2, D / 2, H + g + lt])
        boxes = [(lo, hi, pal["lid"])]
        if rng.random() < 0.6:  # a lip to lift it by
            boxes.append(((-0.1 * W, -D / 2 - 0.012, H + g), (0.1 * W, -D / 2 + 0.001, H + g + lt), pal["handle"]))
        axis, origin = lid_hinge(lo, hi)
        b.add_part("lid", P.box_union(boxes), "revolute", axis, origin, 0.0, float(rng.uniform(100, 120) * DEG))
    elif kind == "skirt":
        s = min(rng.uniform(0.02, 0.06), 0.5 * H)
        ts = max(0.003, 0.6 * wall)
        x0, x1, y0, y1 = -W / 2 - g - ts, W / 2 + g + ts, -D / 2 - g - ts, D / 2 + g + ts
        zt = H + g
        boxes = [((x0, y0, zt), (x1, y1, zt + lt), pal["lid"]),
                 ((x0, y0, zt - s), (x0 + ts, y1, zt), pal["lid"]), ((x1 - ts, y0, zt - s), (x1, y1, zt), pal["lid"]),
                 ((x0, y0, zt - s), (x1, y0 + ts, zt), pal["lid"]), ((x0, y1 - ts, zt - s), (x1, y1, zt), pal["lid"])]
        axis, origin = lid_hinge((x0, y0, zt - s), (x1, y1, zt + lt), at="bottom")
        b.add_part("lid", P.box_union(boxes), "revolute", axis, origin, 0.0, float(rng.uniform(100, 120) * DEG))
    elif kind == "flaps":
        up = float(rng.uniform(110, 170) * DEG)
        if rng.random() < 0.6:  # left and right flaps meet in the middle
            for side in ("left", "right"):
                xa, xb = (-W / 2, -g / 2) if side == "left" else (g / 2, W / 2)
                lo, hi = np.array([xa, -D / 2, H + g]), np.array([xb, D / 2, H + g + lt])
                m = P.box(lo, hi, pal["lid"])
                if side == "left":
                    axis, origin = np.array([0.0, -1.0, 0.0]), np.array([xa, -D / 2, H + g + lt])
                else:
                    axis, origin = np.array([0.0, 1.0, 0.0]), np.array([xb, -D / 2, H + g + lt])
                b.add_part("flap", m, "revolute", axis, origin, 0.0, up)
        else:  # front and back flaps
            for side in ("front", "back"):
                ya, yb = (-D / 2, -g / 2) if side == "front" else (g / 2, D / 2)
                lo, hi = np.array([-W / 2, ya, H + g]), np.array([W / 2, yb, H + g + lt])
                m = P.box(lo, hi, pal["lid"])
                if side == "front":
                    axis, origin = np.array([1.0, 0.0, 0.0]), np.array([-W / 2, ya, H + g + lt])
                else:
                    axis, origin = np.array([-1.0, 0.0, 0.0]), np.array([-W / 2, yb, H + g + lt])
                b.add_part("flap", m, "revolute", axis, origin, 0.0, up)
    else:
        lo, hi = np.array([-W / 2 + wall / 2, -D / 2, H + g]), np.array([W / 2 - wall / 2, D / 2, H + g + lt])
        boxes = [(lo, hi, pal["lid"]),
                 ((-0.15 * W, -D / 2 + 0.01, H + g + lt), (0.15 * W, -D / 2 + 0.025, H + g + lt + 0.006),
                  pal["handle"])]
        b.add_part("lid", P.box_union(boxes), "prismatic", (0.0, -1.0, 0.0), (0.0, -D / 2, H + g), 0.0,
                   float(rng.uniform(0.5, 0.9) * D))


def chest(b: ObjectBuilder, rng) -> None:
    """A chest: an open-top wooden body (on feet or a plinth, sometimes with a row of drawers
    below) and a flat or barrel-vaulted lid hinged at the back."""
    pal = M.Palette(rng)
    body = pal.set("body", M.WOODS + ("red_paint", "navy_paint", "sage_paint"))
    pal.roles["lid"] = M.Material("lid", body.diffuse, body.roughness)
    pal.roles["front"] = M.Material("front", body.diffuse, body.roughness)
    pal.derive("inner", "body", 0.7)
    pal.derive("interior", "body", 0.7)
    pal.set("handle", ("brass", "dark_steel", "black_paint"))
    pal.derive("drawer", "body", 0.85)
    mats = pal.roles
    W, D, H = rng.uniform(0.6, 1.2), rng.uniform(0.35, 0.6), rng.uniform(0.35, 0.6)
    wall = float(rng.uniform(0.015, 0.03))
    g = float(rng.uniform(0.003, 0.006))
    z_box = 0.0
    boxes, carcass = [], None
    foot = float(rng.uniform(0.03, 0.08)) if rng.random() < 0.6 else 0.0
    if foot:
        s = 0.06
        boxes += [((x, y, 0.0), (x + s, y + s, foot), mats["body"]) for x in (-W / 2, W / 2 - s) for y in (-D / 2,
                                                                                                           D / 2 - s)]
    z_box = foot
    style = Style(fronts="overlay", panel="flat", handle=str(rng.choice(["knob", "bar"])), front_thickness=0.018,
                  handle_size=0.012, gap=g, drawer_share=float(rng.uniform(0.6, 0.85)))
    if rng.random() < 0.6:
        dh = rng.uniform(0.12, 0.2)
        carcass = Carcass(W, D, dh, wall=wall, back=0.008, z_bottom=foot)
        n = 1 if W < 0.65 else 2
        carcass.columns = [Column(1.0, [Cell("drawer")]) for _ in range(n)]
        carcass.layout()
        boxes += carcass.body_boxes(mats, style)
        z_box = foot + dh
    boxes += open_box((-W / 2, -D / 2, z_box), (W / 2, D / 2, z_box + H), wall, mats["body"], mats["inner"])
    # metal corner straps on the front, fused to the body
    if rng.random() < 0.5:
        for x in (-W / 2 + 0.1 * W, W / 2 - 0.1 * W - 0.03):
            boxes.append(((x, -D / 2 - 0.003, z_box), (x + 0.03, -D / 2, z_box + H), mats["handle"]))
    b.add_body(P.box_union(boxes))
    if carcass is not None:
        add_fronts(b, carcass, style, mats, rng)
    top = z_box + H + g
    o = float(rng.uniform(0.0, 0.02))
    if rng.random() < 0.45:
        # barrel lid: a half-ellipse vault along x, hinged at its bottom back edge
        hz = rng.uniform(0.25, 0.5) * (D / 2 + o)
        a = np.linspace(0.0, np.pi, 13)
        sec = np.stack([(D / 2 + o) * np.cos(a), hz * np.sin(a)], 1)  # (y, z) across the vault
        vault = P.loft([sec, sec], [-W / 2 - o, W / 2 + o], mats["lid"], axis="x", center=(0.0, 0.0, top))
        lo, hi = np.array([-W / 2 - o, -D / 2 - o, top]), np.array([W / 2 + o, D / 2 + o, top + hz])
        axis, origin = lid_hinge(lo, hi, at="bottom")
        lid = vault
    else:
        lt = rng.uniform(0.02, 0.04)
        lo, hi = np.array([-W / 2 - o, -D / 2 - o, top]), np.array([W / 2 + o, D / 2 + o, top + lt])
        lid = P.box(lo, hi, mats["lid"])
        axis, origin = lid_hinge(lo, hi)
    lock = P.box((-0.03, lo[1] - 0.01, top - 0.0), (0.03, lo[1] + 0.001, top + 0.05 if hi[2] - top > 0.05 else hi[2]),
                 mats["handle"])
    b.add_part("lid", P.merge([lid, lock]), "revolute", axis, origin, 0.0, float(rng.uniform(95, 115) * DEG))


def trash_can(b: ObjectBuilder, rng) -> None:
    """A trash can: a round tapered bin (one lid hinged at the back, or a butterfly lid: two
    halves hinged on a bar across the middle) or a rectangular one (one or two compartments,
    a lid each); pedal bins get a pedal in front."""
    pal = M.Palette(rng)
    body = pal.set("body", M.METALS + M.PLASTICS)
    pal.roles["lid"] = (M.Material("lid", body.diffuse, body.roughness) if rng.random() < 0.6
                        else pal.set("lid", M.PLASTICS + M.METALS))
    pal.set("inner", ("black_plastic", "grey_plastic"))
    pal.set("trim", ("black_plastic", "dark_steel"))
    g = float(rng.uniform(0.003, 0.006))
    up = float(rng.uniform(90, 110) * DEG)
    if rng.random() < 0.5:
        R, H = rng.uniform(0.11, 0.2), rng.uniform(0.3, 0.7)
        r0 = R * rng.uniform(0.8, 1.0)
        w = 0.004
        prof = [(0.0, 0.0), (r0, 0.0), (R, H), (R - w, H), (r0 - w, w), (0.0, w)]
        meshes = [P.lathe(prof, pal["body"], segments=28, materials=[pal["trim"], pal["body"], pal["body"],
                                                                     pal["inner"], pal["inner"]])]
        if rng.random() < 0.5:
            meshes.append(P.box((-0.05, -r0 - 0.06, 0.005), (0.05, -r0 + 0.01, 0.025), pal["trim"]))  # pedal
        lt = rng.uniform(0.01, 0.03)
        Rl = R + rng.uniform(0.0, 0.01)
        if rng.random() < 0.6:
            # butterfly lid: a bar across the rim and two half lids hinged on it, front and back
            bw = rng.uniform(0.02, 0.04)
            meshes.append(P.box((-R, -bw / 2, H - 0.01), (R, bw / 2, H + g + lt), pal["trim"]))
            c = bw / 2 + g
            a0 = np.arcsin(c / Rl)
            ang = np.linspace(np.pi + a0, 2 * np.pi - a0, 15)
            half = np.stack([Rl * np.cos(ang), Rl * np.sin(ang)], 1)       # y <= -c
            for sgn in (1.0, -1.0):                                          # front, back
                sec = half * np.array([1.0, sgn])
                if sgn < 0:
                    sec = sec[::-1]
                m = P.loft([sec, sec], [H + g, H + g + lt], pal["lid"])
                lo = np.array([-Rl, -Rl if sgn > 0 else c, H + g])
                hi = np.array([Rl, -c if sgn > 0 else Rl, H + g + lt])
                if sgn > 0:
                    axis, origin = lid_hinge(lo, hi)
                else:  # hinged on its front edge: the back half rises towards +Y
                    axis, origin = np.array([1.0, 0.0, 0.0]), np.array([lo[0], lo[1], hi[2]])
                b.add_part("lid", m, "revolute", axis, origin, 0.0, up)
            b.add_body(*meshes)
            return
        b.add_body(*meshes)
        dome = rng.uniform(0.0, 0.5) * Rl
        lprof = [(0.0, 0.0), (Rl, 0.0), (Rl, lt), (0.6 * Rl, lt + 0.6 * dome), (0.0, lt + dome)]
        lid = P.lathe(lprof, pal["lid"], center=(0.0, 0.0, H + g), segments=28)
        lo, hi = np.array([-Rl, -Rl, H + g]), np.array([Rl, Rl, H + g + lt])
        axis, origin = lid_hinge(lo, hi, at="bottom")
        b.add_part("lid", lid, "revolute", axis, origin, 0.0, up)
    else:
        n = 2 if rng.random() < 0.7 else 1
        W = rng.uniform(0.25, 0.4) * n
        D, H = rng.uniform(0.25, 0.45), rng.uniform(0.4, 0.75)
        wall = 0.006
        boxes = open_box((-W / 2, -D / 2, 0.0), (W / 2, D / 2, H), wall, pal["body"], pal["inner"])
        if n == 2:
            boxes.append(((-wall / 2, -D / 2, 0.0), (wall / 2, D / 2, H), pal["body"]))
        b.add_body(P.box_union(boxes))
        lt = rng.uniform(0.015, 0.03)
        for k in range(n):
            xa = -W / 2 + k * W / n + (g / 2 if k else 0.0)
            xb = -W / 2 + (k + 1) * W / n - (g / 2 if k < n - 1 else 0.0)
            lo, hi = np.array([xa, -D / 2, H + g]), np.array([xb, D / 2, H + g + lt])
            boxes = [(lo, hi, pal["lid"]),
                     (((xa + xb) / 2 - 0.04, -D / 2 - 0.015, H + g + 0.3 * lt), ((xa + xb) / 2 + 0.04, -D / 2 + 0.001,
                                                                                 H + g + lt), pal["trim"])]
            axis, origin = lid_hinge(lo, hi)
            b.add_part("lid", P.box_union(boxes), "revolute", axis, origin, 0.0, up)


def suitcase(b: ObjectBuilder, rng) -> None:
    """An upright suitcase on wheels: a telescoping handle at the back slides up, front
    pockets (soft cases) open at the top, a carry handle on top folds up."""
    pal = M.Palette(rng)
    pal.set("body", M.FABRICS)
    pal.set("trim", ("black_plastic", "dark_steel", "grey_plastic"))
    pal.set("metal", ("brushed_aluminium", "dark_steel", "black_plastic"))
    W, D, H = rng.uniform(0.35, 0.5), rng.uniform(0.2, 0.3), rng.uniform(0.5, 0.75)
    wheel = rng.uniform(0.025, 0.04)
    z0 = 2 * wheel
    g = float(rng.uniform(0.003, 0.006))
    r = rng.uniform(0.03, 0.07)
    body = P.rounded_box((-W / 2, -D / 2, z0), (W / 2, D / 2, z0 + H), pal["body"], radius=r, bevel=0.01, axis="y")
    # a zip seam band around the middle of the depth
    seam = P.rounded_box((-W / 2 - 0.003, -0.01, z0 + 0.01), (W / 2 + 0.003, 0.01, z0 + H - 0.01), pal["trim"],
                         radius=r, axis="y")
    wheels = [P.cylinder((x, y, wheel), wheel, 0.02, pal["trim"], axis="x", segments=14)
              for x in (-W / 2 + 0.05, W / 2 - 0.05) for y in (-D / 2 + 0.05, D / 2 - 0.05)]
    struts = [P.box((x - 0.012, y - 0.012, wheel), (x + 0.012, y + 0.012, z0 + 0.002), pal["trim"])
              for x in (-W / 2 + 0.05, W / 2 - 0.05) for y in (-D / 2 + 0.05, D / 2 - 0.05)]
    b.add_body(body, seam, *wheels, *struts)
    # telescoping handle: two rails behind the back face and a grip just above the top
    rw, rd = rng.uniform(0.022, 0.032), rng.uniform(0.014, 0.02)
    sep = rng.uniform(0.5, 0.75) * W
    yb = D / 2 + g
    zt = z0 + H + g
    L = rng.uniform(0.55, 0.8) * H
    mat = pal["metal"]
    boxes = [((-sep / 2 - rw / 2, yb, zt - L), (-sep / 2 + rw / 2, yb + rd, zt + 0.03), mat),
             ((sep / 2 - rw / 2, yb, zt - L), (sep / 2 + rw / 2, yb + rd, zt + 0.03), mat),
             ((-sep / 2 - rw / 2, yb - 0.005, zt + 0.03), (sep / 2 + rw / 2, yb + rd + 0.005, zt + 0.06), pal["trim"])]
    b.add_part("handle", P.box_union(boxes), "prismatic", (0.0, 0.0, 1.0), (0.0, yb, zt), 0.0,
               float(rng.uniform(0.6, 0.85) * L))
    pockets = rng.choice([0, 1, 2], p=[0.25, 0.15, 0.6])
    if pockets:
        # soft-case front pockets: flaps on the front face hinged at their bottom edge
        pt = rng.uniform(0.012, 0.02)
        px0, px1 = -W / 2 + r * 0.6, W / 2 - r * 0.6
        zs = np.linspace(z0 + 0.08 * H, z0 + 0.92 * H, pockets + 1)
        for k in range(pockets):
            lo = np.array([px0, -D / 2 - g - pt, zs[k] + g])
            hi = np.array([px1, -D / 2 - g, zs[k + 1] - g])
            flap = P.rounded_box(lo, hi, pal["body"], radius=0.02, bevel=0.004, axis="y")
            zip_ = P.box((px0 + 0.03, lo[1] - 0.003, hi[2] - 0.02), (px1 - 0.03, lo[1] + 0.001, hi[2] - 0.012),
                         pal["trim"])
            b.add_part("pocket", P.merge([flap, zip_]), "revolute", (1.0, 0.0, 0.0), (px0, lo[1], lo[2]), 0.0,
                       float(rng.uniform(35, 60) * DEG))
    if rng.random() < 0.6:
        # a folding carry handle lying on the top, hinged along its back edge
        hw, hd = rng.uniform(0.12, 0.18), 0.035
        zh = z0 + H + g
        lo, hi = np.array([-hw / 2, -hd / 2 - 0.02, zh]), np.array([hw / 2, hd / 2 - 0.02, zh + 0.012])
        m = P.box_union([(lo, hi, pal["trim"])])
        axis, origin = lid_hinge(lo, hi, at="bottom")
        b.add_part("handle", m, "revolute", axis, origin, 0.0, float(rng.uniform(80, 95) * DEG))


def kitchen_pot(b: ObjectBuilder, rng) -> None:
    """A pot with two side handles and a domed lid with a knob that lifts straight up."""
    pal = M.Palette(rng)
    body = pal.set("body", ("steel", "chrome", "red_paint", "black_paint", "dark_steel", "navy_paint"))
    pal.set("inner", ("steel", "black_plastic", "dark_steel"))
    pal.roles["lid"] = M.Material("lid", body.diffuse, body.roughness) if rng.random() < 0.5 else pal.set("lid",
                                                                                                          ("glass",
                                                                                                           "steel"))
    pal.set("knob", ("black_plastic", "steel"))
    R, H = rng.uniform(0.09, 0.16), rng.uniform(0.08, 0.2)
    w = 0.004
    prof = [(0.0, 0.0), (R * 0.95, 0.0), (R, 0.02), (R, H), (R - w, H), (R - w, w), (0.0, w)]
    pot = P.lathe(prof, pal["body"], segments=28,
                  materials=[pal["body"], pal["body"], pal["body"], pal["body"], pal["inner"], pal["inner"]])
    handles = []
    zh = H * 0.8
    for sgn in (-1, 1):  # loop handles on both sides
        loop = np.array([[sgn * (R - 0.002), -0.03, zh], [sgn * (R + 0.035), -0.03, zh],
                         [sgn * (R + 0.035), 0.03, zh], [sgn * (R - 0.002), 0.03, zh]])
        handles.append(P.tube(loop, 0.006, pal["knob"], segments=8))
    b.add_body(pot, *handles)
    g = float(rng.uniform(0.003, 0.005))
    Rl = R + 0.006
    dome = rng.uniform(0.15, 0.35) * Rl
    lprof = [(0.0, 0.0), (Rl, 0.0), (Rl, 0.006), (0.5 * Rl, 0.006 + 0.8 * dome), (0.0, 0.006 + dome)]
    lid = P.lathe(lprof, pal["lid"], center=(0.0, 0.0, H + g), segments=28)
    top = H + g + 0.006 + dome
    knob = P.lathe([(0, 0), (0.012, 0), (0.01, 0.015), (0.02, 0.02), (0.02, 0.03), (0, 0.032)], pal["knob"],
                   center=(0.0, 0.0, top - 0.002), segments=14)
    b.add_part("lid", P.merge([lid, knob]), "prismatic", (0.0, 0.0, 1.0), (0.0, 0.0, H + g), 0.0,
               float(rng.uniform(0.6, 1.2) * H))
