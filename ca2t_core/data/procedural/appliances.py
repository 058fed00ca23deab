"""Appliances: Refrigerator, Microwave, Oven, Dishwasher, WashingMachine and Safe.

Boxy bodies are hollow carcasses (:mod:`.casework`) with control strips, knobs and feet fused
into or added to the body; washing machines have a round porthole and drum. Sizes in metres.
"""
from __future__ import annotations

import numpy as np

from . import materials as M
from . import primitives as P
from .builder import DEG, ObjectBuilder, lid_hinge, side_hinge
from .casework import Carcass, Cell, Column, Style, add_fronts, build_carcass


def appliance_look(rng, body=None) -> dict:
    pal = M.Palette(rng)
    b = pal.set("body", body or M.APPLIANCE)
    pal.roles["front"] = M.Material("front", b.diffuse, b.roughness)
    pal.set("interior", ("white_plastic", "grey_plastic", "dark_steel"))
    pal.derive("drawer", "interior", 1.0)
    pal.set("handle", ("steel", "chrome", "black_plastic", "brushed_aluminium"))
    pal.set("glass", "dark_glass")
    pal.set("panel", ("black_plastic", "grey_plastic", "white_plastic", "dark_steel"))
    pal.set("button", ("black_plastic", "steel", "grey_plastic"))
    pal.set("base", ("black_plastic", "dark_steel"))
    pal.roles["accent"] = pal["front"]
    return pal.roles


def _knobs(n: int, x0: float, x1: float, z: float, y_face: float, r: float, mat) -> list:
    """``n`` round knobs evenly along x0..x1 at height z on a face at ``y_face`` (to -Y)."""
    out = []
    for k in range(n):
        x = x0 + (x1 - x0) * (k + 0.5) / n
        prof = [(0, 0), (r, 0), (r, 0.6 * r), (0.8 * r, 0.9 * r), (0, 0.9 * r)]
        m = P.lathe(prof, mat, axis="y", segments=14)
        m = P.rotated(m, (0, 0, 1), np.pi)
        out.append(P.translated(m, (x, y_face - 0.0005, z)))
    return out


def _feet(W: float, D: float, h: float, mat) -> list:
    s = 0.04
    return [((x, y, 0.0), (x + s, y + s, h), mat)
            for x in (-W / 2 + 0.03, W / 2 - 0.03 - s) for y in (-D / 2 + 0.03, D / 2 - 0.03 - s)]


def refrigerator(b: ObjectBuilder, rng) -> None:
    """Top freezer, bottom freezer (door or drawer, French doors above), side by side, or a
    small under-counter fridge with one door."""
    mats = appliance_look(rng)
    kind = rng.choice(["top_freezer", "bottom_freezer", "side_by_side", "mini"], p=[0.32, 0.32, 0.28, 0.08])
    W = rng.uniform(0.55, 0.95) if kind != "side_by_side" else rng.uniform(0.85, 1.0)
    H = rng.uniform(1.5, 1.95) if kind != "mini" else rng.uniform(0.8, 0.9)
    style = Style(fronts="overlay", panel="flat", handle=str(rng.choice(["bar", "round_bar", "lip"])),
                  front_thickness=float(rng.uniform(0.04, 0.07)), handle_size=float(rng.uniform(0.018, 0.028)),
                  gap=float(rng.uniform(0.004, 0.008)), door_angle=float(rng.uniform(100, 130) * DEG),
                  drawer_share=float(rng.uniform(0.6, 0.85)))
    c = Carcass(W, rng.uniform(0.6, 0.75), H, wall=float(rng.uniform(0.035, 0.055)), back=0.03)
    hinge = str(rng.choice(["door_left", "door_right"]))
    if kind == "top_freezer":
        c.columns = [Column(1.0, [Cell(hinge, rng.uniform(2.0, 2.8), int(rng.integers(2, 5))), Cell(hinge, 1.0, 1)])]
    elif kind == "bottom_freezer":
        bottom = Cell("drawer" if rng.random() < 0.5 else hinge, 1.0, 0)
        top = Cell("door_double" if W > 0.75 and rng.random() < 0.6 else hinge, rng.uniform(1.8, 2.6),
                   int(rng.integers(2, 5)))
        c.columns = [Column(1.0, [bottom, top])]
    elif kind == "side_by_side":
        c.columns = [Column(rng.uniform(0.8, 1.0), [Cell("door_left", 1.0, int(rng.integers(3, 6)))]),
                     Column(1.0, [Cell("door_right", 1.0, int(rng.integers(2, 5)))])]
    else:
        c.columns = [Column(1.0, [Cell(hinge, 1.0, int(rng.integers(1, 3)))])]
    if rng.random() < 0.5:
        c.base, c.base_height = "plinth", float(rng.uniform(0.03, 0.08))
        c.height += c.base_height
    build_carcass(b, c, style, mats, rng)


def microwave(b: ObjectBuilder, rng) -> None:
    """A microwave: a cavity with a left-hinged glass door and a control panel on the right,
    a glass turntable inside, on small feet or built in above a warming drawer."""
    mats = appliance_look(rng, body=("white_paint", "black_paint", "steel", "grey_paint"))
    W, D, H = rng.uniform(0.44, 0.6), rng.uniform(0.33, 0.45), rng.uniform(0.25, 0.34)
    feet = float(rng.uniform(0.008, 0.015))
    style = Style(fronts="overlay", panel="glass", handle=str(rng.choice(["bar", "lip", "round_bar"])),
                  front_thickness=float(rng.uniform(0.025, 0.04)), handle_size=float(rng.uniform(0.012, 0.02)),
                  gap=float(rng.uniform(0.003, 0.005)), door_angle=float(rng.uniform(90, 110) * DEG))
    below = None
    if rng.random() < 0.35:
        # built in above a warming drawer of the same width
        dh = float(rng.uniform(0.6, 0.9) * H)
        below = Carcass(W, D, dh, wall=0.015, back=0.01, z_bottom=feet)
        below.columns = [Column(1.0, [Cell("drawer")])]
        below.layout()
        feet += dh
    c = Carcass(W, D, H, wall=float(rng.uniform(0.012, 0.02)), back=0.01, z_bottom=feet)
    panel_w = rng.uniform(0.22, 0.3)
    c.columns = [Column(1.0 - panel_w, [Cell("door_left")]), Column(panel_w, [Cell("panel")])]
    c.layout()
    panel = c.columns[1].rows[0]
    px0, px1, pz0, pz1 = panel.opening
    y0 = c.front_y0(style)
    # the control panel comes forward to the door's face; buttons and a display on it
    g, t = style.gap, c.wall
    x_panel0 = px0 - t / 2 + g / 2
    extra = [((x_panel0, y0, feet), (W / 2, c.front_y, feet + H), mats["panel"])]
    extra += [((x_panel0 + 0.01, y0 - 0.003, pz1 - 0.06), (W / 2 - 0.01, y0, pz1 - 0.025), mats["glass"])]
    nb = int(rng.integers(2, 5))
    bw = (W / 2 - x_panel0 - 0.03) / 2
    for r in range(nb):
        for k in range(2):
            bx0 = x_panel0 + 0.012 + k * (bw + 0.006)
            bz1 = pz1 - 0.08 - r * 0.03
            extra.append(((bx0, y0 - 0.004, bz1 - 0.02), (bx0 + bw, y0, bz1), mats["button"]))
    if below is None:
        extra += _feet(W, D, feet, mats["base"])
    else:
        extra += below.body_boxes(mats, style)
    cavity = c.columns[0].rows[0].opening
    plate = P.cylinder(((cavity[0] + cavity[1]) / 2, 0.0, cavity[2] + 0.012), 0.42 * min(cavity[1] - cavity[0], D),
                       0.006, mats["interior"], segments=24)
    b.add_body(P.box_union(c.body_boxes(mats, style) + extra), plate)
    add_fronts(b, c, style, mats, rng)
    if below is not None:
        add_fronts(b, below, Style(fronts="overlay", panel="flat", handle=style.handle,
                                   front_thickness=style.front_thickness, handle_size=style.handle_size,
                                   gap=style.gap, drawer_share=float(rng.uniform(0.6, 0.85))), mats, rng)


def oven(b: ObjectBuilder, rng) -> None:
    """A range or built-in oven: bottom-hinged glass door(s), a knob strip on top, maybe a
    storage drawer below, a cooktop with burners on ranges."""
    mats = appliance_look(rng)
    kind = rng.choice(["range", "builtin", "double"], p=[0.4, 0.25, 0.35])
    W = rng.uniform(0.5, 0.76)
    D = rng.uniform(0.55, 0.65)
    H = {"range": rng.uniform(0.85, 0.95), "builtin": rng.uniform(0.55, 0.62), "double": rng.uniform(0.9, 1.1)}[kind]
    style = Style(fronts="overlay", panel="glass", handle=str(rng.choice(["round_bar", "bar"])),
                  front_thickness=float(rng.uniform(0.03, 0.05)), handle_size=float(rng.uniform(0.016, 0.024)),
                  gap=float(rng.uniform(0.003, 0.006)), door_angle=float(rng.uniform(80, 95) * DEG),
                  drawer_share=float(rng.uniform(0.6, 0.85)))
    c = Carcass(W, D, H, wall=float(rng.uniform(0.02, 0.035)), back=0.02)
    strip = Cell("panel", rng.uniform(0.14, 0.2))
    rows = []
    if kind == "range" and rng.random() < 0.7:
        rows.append(Cell("drawer", rng.uniform(0.2, 0.28)))
    rows.append(Cell("flap_down", 1.0, int(rng.integers(1, 3))))
    if kind == "double":
        rows.append(Cell("flap_down", rng.uniform(0.7, 1.0), 1))
    rows.append(strip)
    c.columns = [Column(1.0, rows)]
    if kind == "range":
        c.base, c.base_height = "plinth", float(rng.uniform(0.04, 0.1))
        c.height += c.base_height
        c.top_thickness, c.top_overhang = float(rng.uniform(0.01, 0.02)), 0.0
    c.layout()
    sx0, sx1, sz0, sz1 = strip.opening
    y_face = c.front_y
    extra = [((-W / 2 + c.wall, y_face - 0.01, sz0 + 0.005), (W / 2 - c.wall, y_face, sz1 - 0.005), mats["panel"])]
    meshes = _knobs(int(rng.integers(3, 7)), sx0, sx1, (sz0 + sz1) / 2, y_face - 0.01,
                    float(min(0.025, 0.3 * (sz1 - sz0))), mats["button"])
    if kind == "range":
        top = c.z_bottom + c.height + c.top_thickness
        for bx in (-W / 4, W / 4):
            for by in (-D / 5, D / 5):
                meshes.append(P.cylinder((bx, by, top + 0.006), rng.uniform(0.05, 0.09), 0.012, mats["panel"],
                                         segments=18))
    b.add_body(P.box_union(c.body_boxes(mats, style) + extra), *meshes)
    add_fronts(b, c, style, mats, rng)


def dishwasher(b: ObjectBuilder, rng) -> None:
    """A dishwasher: a bottom-hinged door over a tall cavity with racks (or two stacked dish
    drawers), a control strip on top (or controls on the door's top edge), a kick plinth."""
    mats = appliance_look(rng)
    W, D, H = rng.uniform(0.45, 0.6), rng.uniform(0.55, 0.62), rng.uniform(0.8, 0.86)
    style = Style(fronts="overlay", panel="flat", handle=str(rng.choice(["bar", "round_bar", "lip"])),
                  front_thickness=float(rng.uniform(0.025, 0.04)), handle_size=float(rng.uniform(0.014, 0.022)),
                  gap=float(rng.uniform(0.003, 0.006)), door_angle=float(rng.uniform(85, 95) * DEG))
    c = Carcass(W, D, H, wall=float(rng.uniform(0.02, 0.03)), back=0.02)
    if rng.random() < 0.5:
        # a dish drawer: two stacked drawers instead of a door
        rows = [Cell("drawer", 1.0), Cell("drawer", rng.uniform(0.8, 1.0))]
        style.handle = "lip" if rng.random() < 0.5 else "bar"
        style.drawer_share = float(rng.uniform(0.6, 0.85))
    else:
        rows = [Cell("flap_down", 1.0, int(rng.integers(1, 3)))]
    strip = None
    if rng.random() < 0.6:
        strip = Cell("panel", rng.uniform(0.08, 0.13))
        rows.append(strip)
    c.columns = [Column(1.0, rows)]
    c.base, c.base_height = "plinth", float(rng.uniform(0.06, 0.12))
    c.height += c.base_height
    c.layout()
    extra, meshes = [], []
    if strip is not None:
        sx0, sx1, sz0, sz1 = strip.opening
        extra.append(((sx0 + 0.3 * (sx1 - sx0), c.front_y - 0.004, sz0 + 0.02), (sx1 - 0.03, c.front_y, sz1 - 0.02),
                      mats["panel"]))
        meshes = _knobs(1, sx0, sx0 + 0.25 * (sx1 - sx0), (sz0 + sz1) / 2, c.front_y, 0.018, mats["button"])
    b.add_body(P.box_union(c.body_boxes(mats, style) + extra), *meshes)
    add_fronts(b, c, style, mats, rng)


def washing_machine(b: ObjectBuilder, rng) -> None:
    """A front loader (round door on a porthole with a drum, detergent drawer top left) or a
    top loader (round drum opening in the top, lid hinged at the back, console behind it)."""
    mats = appliance_look(rng, body=("white_paint", "white_plastic", "grey_paint", "steel"))
    W, D, H = rng.uniform(0.58, 0.62), rng.uniform(0.5, 0.65), rng.uniform(0.82, 0.9)
    g = float(rng.uniform(0.004, 0.007))
    if rng.random() < 0.75:
        top_h = rng.uniform(0.12, 0.16)
        zc = (H - top_h) * rng.uniform(0.5, 0.56)
        r_hole = min(rng.uniform(0.15, 0.2), 0.42 * (H - top_h), 0.4 * W)
        lower = P.slab_with_round_hole((-W / 2, -D / 2, 0.0), (W / 2, D / 2, H - top_h), (0.0, zc), r_hole,
                                       0.7 * D, mats["body"], mats["interior"], face="-y")
        # the console on top: a carcass with a detergent drawer on the left and a panel
        style = Style(fronts="inset", panel="flat", handle="lip", front_thickness=0.02,
                      handle_size=0.012, gap=g, drawer_share=float(rng.uniform(0.6, 0.85)))
        top = Carcass(W, D, top_h, wall=0.02, back=0.02, z_bottom=H - top_h)
        top.columns = [Column(rng.uniform(0.3, 0.4), [Cell("drawer")]), Column(0.65, [Cell("panel")])]
        top.layout()
        px0, px1, pz0, pz1 = top.columns[1].rows[0].opening
        knobs = _knobs(1, px1 - 0.12, px1 - 0.02, (pz0 + pz1) / 2, -D / 2, 0.028, mats["button"])
        display = [((px0 + 0.03, -D / 2 - 0.003, pz0 + 0.03), (px0 + 0.03 + 0.3 * (px1 - px0), -D / 2, pz1 - 0.03),
                    mats["glass"])]
        b.add_body(lower, P.box_union(top.body_boxes(mats, style) + display), *knobs)
        add_fronts(b, top, style, mats, rng)
        # round door: a ring with a domed glass, a little larger than the porthole
        R = r_hole + rng.uniform(0.03, 0.06)
        t = rng.uniform(0.04, 0.06)
        y0 = -D / 2 - g - t
        rg = r_hole * 0.85
        prof = [(0.0, -0.35 * t), (0.6 * rg, -0.3 * t), (rg, 0.0), (R - 0.02, 0.0), (R, 0.2 * t), (R, t), (0.0, t)]
        mats_seg = [mats["glass"], mats["glass"], mats["panel"], mats["front"], mats["front"], mats["front"]]
        ring = P.lathe(prof, mats["front"], axis="y", segments=32, materials=mats_seg)
        # the lathe's heights run along +y from y0: the glass dome bulges 0.35 t in front of it
        ring = P.translated(ring, (0.0, y0, zc))
        handle = P.box_union([((R - 0.05, y0 - 0.015, zc - 0.05), (R - 0.02, y0, zc + 0.05), mats["handle"])])
        door_mesh = P.merge([ring, handle])
        lo = np.array([-R, y0, zc - R])
        hi = np.array([R, y0 + t, zc + R])
        axis, origin = side_hinge(lo, hi, "left")
        b.add_part("door", door_mesh, "revolute", axis, origin, 0.0, float(rng.uniform(95, 120) * DEG))
    else:
        console_d = rng.uniform(0.1, 0.14)
        zc_y = -console_d / 2  # the drum is centred in front of the console
        r_hole = min(rng.uniform(0.18, 0.22), 0.4 * (D - console_d))
        body = P.slab_with_round_hole((-W / 2, -D / 2, 0.0), (W / 2, D / 2, H), (0.0, zc_y), r_hole,
                                      0.75 * H, mats["body"], mats["interior"], face="+z")
        console = P.box_union([((-W / 2, D / 2 - console_d, H), (W / 2, D / 2, H + 0.1), mats["panel"])])
        knobs = _knobs(2, -W / 3, W / 3, H + 0.05, D / 2 - console_d, 0.025, mats["button"])
        b.add_body(body, console, *knobs)
        lt = rng.uniform(0.02, 0.035)
        lo = np.array([-W / 2 + 0.01, -D / 2 + 0.01, H + g])
        hi = np.array([W / 2 - 0.01, D / 2 - console_d - g, H + g + lt])
        lid = P.rounded_box(lo, hi, mats["front"], radius=0.02, bevel=0.006, axis="z")
        lip = P.box_union([((-0.08, lo[1] - 0.012, H + g + 0.3 * lt), (0.08, lo[1] + 0.001, H + g + lt),
                            mats["handle"])])
        axis, origin = lid_hinge(lo, hi)
        # the console behind the lid stops it at about 90 degrees
        b.add_part("lid", P.merge([lid, lip]), "revolute", axis, origin, 0.0, float(rng.uniform(85, 90) * DEG))


def _wheel_handle(cx: float, cz: float, y_face: float, r: float, mat) -> list:
    """A safe's spoked wheel: a hub and three or four spokes with ball ends, out of a face."""
    out = [P.cylinder((cx, y_face - 0.02, cz), 0.25 * r, 0.04, mat, axis="y", segments=12)]
    for k in range(3):
        a = np.pi / 2 + k * 2 * np.pi / 3
        p0 = np.array([cx, y_face - 0.035, cz])
        p1 = p0 + r * np.array([np.cos(a), 0.0, np.sin(a)])
        out.append(P.tube(np.stack([p0, p1]), 0.008, mat, segments=8))
        out.append(P.lathe([(0, -0.015), (0.012, -0.01), (0.015, 0.0), (0.012, 0.01), (0, 0.015)], mat,
                           center=p1, axis="y", segments=10))
    return out


def safe(b: ObjectBuilder, rng) -> None:
    """A safe: thick walls, one door (or two stacked compartments) with a dial and a handle
    wheel or bar, hinged left or right, a shelf inside."""
    pal = M.Palette(rng)
    body = pal.set("body", ("black_paint", "grey_paint", "dark_steel", "navy_paint", "sage_paint"))
    pal.roles["front"] = M.Material("front", body.diffuse, body.roughness)
    pal.set("interior", ("grey_paint", "red_paint", "dark_steel"))
    pal.set("handle", ("chrome", "steel", "brass"))
    pal.set("dial", ("chrome", "black_plastic", "brass"))
    mats = pal.roles
    W, D, H = rng.uniform(0.35, 0.7), rng.uniform(0.35, 0.6), rng.uniform(0.3, 1.2)
    hinge = str(rng.choice(["door_left", "door_right"]))
    two = H > 0.5 and rng.random() < 0.7
    style = Style(fronts=str(rng.choice(["inset", "overlay"])), panel="flat", handle="none",
                  front_thickness=float(rng.uniform(0.04, 0.07)), handle_size=0.02,
                  gap=float(rng.uniform(0.003, 0.006)), door_angle=float(rng.uniform(90, 120) * DEG))
    c = Carcass(W, D, H, wall=float(rng.uniform(0.04, 0.08)), back=0.04)
    rows = [Cell(hinge, 1.0, int(rng.integers(0, 2)))]
    if two:
        rows.append(Cell(hinge, rng.uniform(0.6, 1.2), 0))
    c.columns = [Column(1.0, rows)]
    if rng.random() < 0.4:
        c.base, c.base_height = "legs", float(rng.uniform(0.02, 0.05))
        c.height += c.base_height
    c.layout()
    b.add_body(P.box_union(c.body_boxes(mats, style)))
    y0 = c.front_y0(style)
    for cell in c.cells():
        fx0, fx1, fz0, fz1 = c.front_rect(cell, style)
        w, h = fx1 - fx0, fz1 - fz0
        t = style.front_thickness
        boxes = [((fx0, y0, fz0), (fx1, y0 + t, fz1), mats["front"])]
        free = fx1 - 0.18 * w if hinge == "door_left" else fx0 + 0.18 * w
        mid = (fx0 + fx1) / 2
        r = 0.09 * min(w, h) + 0.01
        dial = P.lathe([(0, 0), (r, 0), (r, 0.02), (0.7 * r, 0.03), (0, 0.03)], mats["dial"], axis="y", segments=20)
        dial = P.translated(P.rotated(dial, (0, 0, 1), np.pi), (mid, y0 - 0.0005, fz0 + 0.62 * h))
        if rng.random() < 0.5:
            meshes = _wheel_handle(free if w < 0.45 else mid, fz0 + 0.35 * h, y0, min(0.08, 0.2 * min(w, h)),
                                   mats["handle"])
        else:
            L = min(0.2, 0.4 * h)
            boxes += [((free - 0.012, y0 - 0.05, fz0 + 0.45 * h - L / 2), (free + 0.012, y0 - 0.03,
                                                                           fz0 + 0.45 * h + L / 2), mats["handle"]),
                      ((free - 0.01, y0 - 0.03, fz0 + 0.45 * h - L / 2), (free + 0.01, y0,
                                                                          fz0 + 0.45 * h - L / 2 + 0.02),
                                                                          mats["handle"]),
                      ((free - 0.01, y0 - 0.03, fz0 + 0.45 * h + L / 2 - 0.02), (free + 0.01, y0,
                                                                                 fz0 + 0.45 * h + L / 2),
                                                                                 mats["handle"])]
            meshes = []
        mesh = P.merge([P.box_union(boxes), dial] + meshes)
        axis, origin = side_hinge((fx0, y0, fz0), (fx1, y0 + t, fz1), "left" if hinge == "door_left" else "right")
        b.add_part("door", mesh, "revolute", axis, origin, 0.0, style.door_angle)
