"""Furniture with doors and drawers: StorageFurniture (cupboards, base cabinets, sideboards),
DrawerChest, Wardrobe and Table (desks and tables with drawers).

Each function draws proportions, a front layout and a look from ``rng`` and returns the filled
:class:`~.builder.ObjectBuilder`. Sizes are in metres.
"""
from __future__ import annotations

import numpy as np

from . import materials as M
from . import primitives as P
from .builder import DEG, ObjectBuilder
from .casework import Carcass, Cell, Column, Style, build_carcass


def furniture_look(rng) -> dict:
    """Materials by role for a piece of furniture: wood or paint, fronts matching or not."""
    pal = M.Palette(rng)
    body = pal.set("body", M.WOODS if rng.random() < 0.55 else M.PAINTS)
    if rng.random() < 0.7:
        front = M.Material("front", body.diffuse, body.roughness)
        pal.roles["front"] = front
    else:
        pal.set("front", M.WOODS + M.PAINTS)
    pal.derive("interior", "body", 0.8 if rng.random() < 0.5 else 1.1)
    pal.derive("drawer", "front", 0.9)
    pal.set("handle", M.METALS + ("black_plastic",))
    pal.derive("accent", "front", 0.92)
    pal.set("glass", "glass")
    pal.derive("base", "body", 0.7)
    pal.roles["top"] = pal["body"] if rng.random() < 0.6 else pal.set("top", M.WOODS)
    return pal.roles


def furniture_style(rng, fronts=None, panel=None, handle=None, door_angle=None) -> Style:
    return Style(
        fronts=fronts or ("overlay" if rng.random() < 0.6 else "inset"),
        panel=panel or str(rng.choice(["flat", "flat", "shaker", "glass"])),
        handle=handle or str(rng.choice(["bar", "round_bar", "knob", "lip", "bar"])),
        front_thickness=float(rng.uniform(0.016, 0.024)),
        handle_size=float(rng.uniform(0.010, 0.016)),
        gap=float(rng.uniform(0.003, 0.006)),
        door_angle=float(door_angle if door_angle is not None else rng.uniform(90, 120) * DEG),
        drawer_share=float(rng.uniform(0.6, 0.9)),
    )


def _base(rng, carcass: Carcass) -> None:
    kind = rng.choice(["plinth", "legs", "none"], p=[0.45, 0.35, 0.2])
    carcass.base = str(kind)
    carcass.base_height = 0.0 if kind == "none" else float(rng.uniform(0.05, 0.15 if kind == "legs" else 0.1))
    carcass.height += carcass.base_height


def _drawer_rows(n: int, rng) -> list:
    """``n`` drawer cells, bottom to top: equal, or deeper ones at the bottom."""
    fr = np.sort(rng.uniform(0.8, 1.3, n))[::-1] if rng.random() < 0.5 else np.ones(n)
    return [Cell("drawer", float(f)) for f in fr]


def storage_furniture(b: ObjectBuilder, rng) -> None:
    """A cabinet: cupboard (one or two doors), base cabinet (drawers over doors), sideboard
    (several columns of doors and drawers) or bookcase (open shelves over doors)."""
    kind = rng.choice(["cupboard", "base", "sideboard", "bookcase"], p=[0.3, 0.3, 0.25, 0.15])
    mats = furniture_look(rng)
    style = furniture_style(rng)
    shelves = int(rng.integers(0, 3))
    if kind == "cupboard":
        w = rng.uniform(0.4, 1.1)
        c = Carcass(w, rng.uniform(0.35, 0.55), rng.uniform(0.6, 1.4))
        door_kind = "door_double" if w > 0.55 and rng.random() < 0.85 else str(rng.choice(["door_left", "door_right"]))
        c.columns = [Column(1.0, [Cell(door_kind, 1.0, shelves)])]
    elif kind == "base":
        w = rng.uniform(0.5, 1.2)
        c = Carcass(w, rng.uniform(0.45, 0.6), rng.uniform(0.7, 0.9))
        ncol = 2 if w > 0.8 else 1
        cols = []
        for k in range(ncol):
            dk = "door_double" if ncol == 1 and w > 0.65 else ("door_left" if k == 0 else "door_right")
            cols.append(Column(1.0, [Cell(dk, 1.0, min(shelves, 1)), Cell("drawer", rng.uniform(0.22, 0.35))]))
        c.columns = cols
    elif kind == "sideboard":
        ncol = int(rng.integers(2, 5))
        c = Carcass(rng.uniform(0.35, 0.5) * ncol, rng.uniform(0.4, 0.55), rng.uniform(0.6, 0.95))
        cols = []
        for k in range(ncol):
            r = rng.random()
            if r < 0.35:
                cols.append(Column(1.0, _drawer_rows(int(rng.integers(2, 5)), rng)))
            elif r < 0.5 and ncol > 2:
                cols.append(Column(1.0, [Cell("open", 1.0, shelves)]))
            else:
                dk = "door_left" if k < ncol / 2 else "door_right"
                cols.append(Column(1.0, [Cell(dk, 1.0, shelves)]))
        if not any(cell.kind != "open" for col in cols for cell in col.rows):
            cols[0] = Column(1.0, [Cell("door_left", 1.0, shelves)])
        c.columns = cols
    else:
        w = rng.uniform(0.6, 1.2)
        c = Carcass(w, rng.uniform(0.3, 0.45), rng.uniform(1.2, 2.0))
        dk = "door_double" if w > 0.7 else str(rng.choice(["door_left", "door_right"]))
        c.columns = [Column(1.0, [Cell(dk, rng.uniform(0.35, 0.5), shelves),
                                  Cell("open", 1.0, int(rng.integers(1, 4)))])]
    c.wall = float(rng.uniform(0.016, 0.025))
    _base(rng, c)
    if rng.random() < 0.4:
        c.top_thickness = float(rng.uniform(0.02, 0.04))
        c.top_overhang = float(rng.uniform(0.0, 0.03))
    build_carcass(b, c, style, mats, rng)


def drawer_chest(b: ObjectBuilder, rng) -> None:
    """A chest of drawers: one to three columns of two to six drawers, maybe two small drawers
    side by side on top."""
    mats = furniture_look(rng)
    style = furniture_style(rng, panel=str(rng.choice(["flat", "shaker"])))
    ncol = int(rng.choice([1, 1, 2, 3]))
    nrow = int(rng.integers(2, 7))
    w = rng.uniform(0.4, 0.6) * ncol + (0.2 if ncol == 1 and rng.random() < 0.5 else 0.0)
    c = Carcass(w, rng.uniform(0.38, 0.55), rng.uniform(0.12, 0.2) * nrow + 0.1)
    shares = np.sort(rng.uniform(0.8, 1.3, nrow))[::-1] if rng.random() < 0.5 else np.ones(nrow)
    c.columns = [Column(1.0, [Cell("drawer", float(f)) for f in shares]) for _ in range(ncol)]
    if ncol == 1 and nrow >= 3 and rng.random() < 0.4:
        # two small drawers side by side on top: split into two columns sharing the lower rows
        # is not a grid, so stack a second carcass on top instead
        top = Carcass(w, c.depth, 0.16, x_center=0.0)
        top.columns = [Column(1.0, [Cell("drawer")]), Column(1.0, [Cell("drawer")])]
    else:
        top = None
    c.wall = float(rng.uniform(0.016, 0.025))
    _base(rng, c)
    carcasses = [c]
    if top is not None:
        top.wall = c.wall
        top.z_bottom = c.height
        carcasses.append(top)
        if rng.random() < 0.5:
            top.top_thickness = float(rng.uniform(0.02, 0.035))
            top.top_overhang = float(rng.uniform(0.0, 0.025))
    elif rng.random() < 0.5:
        c.top_thickness = float(rng.uniform(0.02, 0.035))
        c.top_overhang = float(rng.uniform(0.0, 0.025))
    build_carcass(b, carcasses, style, mats, rng)


def wardrobe(b: ObjectBuilder, rng) -> None:
    """A wardrobe: tall, two or three door columns (double doors or single ones), a hanging
    rail and a shelf inside, sometimes a row of drawers at the bottom."""
    mats = furniture_look(rng)
    style = furniture_style(rng, panel=str(rng.choice(["flat", "flat", "shaker"])),
                            handle=str(rng.choice(["bar", "round_bar", "knob"])))
    ncol = int(rng.choice([1, 2, 3], p=[0.45, 0.35, 0.2]))
    W = rng.uniform(0.45, 0.65) * max(ncol, 1) * (2 if ncol == 1 else 1)
    c = Carcass(W, rng.uniform(0.5, 0.65), rng.uniform(1.7, 2.2))
    drawers = rng.random() < 0.45
    cols = []
    for k in range(ncol):
        if ncol == 1:
            dk = "door_double"
        elif ncol == 2:
            dk = "door_left" if k == 0 else "door_right"
        else:
            dk = ["door_left", "door_double", "door_right"][k] if rng.random() < 0.5 else \
                ["door_left", "door_left", "door_right"][k]
        rows = [Cell(dk, 1.0, int(rng.integers(0, 2)))]
        if drawers:
            rows.insert(0, Cell("drawer", rng.uniform(0.1, 0.14)))
        cols.append(Column(1.0, rows))
    c.columns = cols
    c.wall = float(rng.uniform(0.018, 0.028))
    _base(rng, c)
    c.layout()
    # a hanging rail across the top of each door cell (its own piece of the body)
    rails = []
    for cell in c.cells():
        if cell.kind.startswith("door"):
            ox0, ox1, oz0, oz1 = cell.opening
            z = oz1 - 0.08
            rails.append(P.cylinder(((ox0 + ox1) / 2, 0.0, z), 0.013, ox1 - ox0, mats["handle"], axis="x", segments=10))
    build_carcass(b, c, style, mats, rng, extra_meshes=rails)


def table(b: ObjectBuilder, rng) -> None:
    """A desk (top on one or two drawer pedestals, maybe a centre drawer) or a table with a row
    of apron drawers between four legs."""
    mats = furniture_look(rng)
    style = furniture_style(rng, panel="flat", handle=str(rng.choice(["bar", "knob", "lip", "round_bar"])))
    W, D, H = rng.uniform(0.9, 1.7), rng.uniform(0.5, 0.8), rng.uniform(0.70, 0.78)
    top_t = rng.uniform(0.025, 0.045)
    zt = H - top_t
    top_box = ((-W / 2, -D / 2 - 0.01, zt), (W / 2, D / 2, H), mats["top"])
    extra = [top_box]
    carcasses = []
    if rng.random() < 0.55:
        # desk: pedestals with drawers (or a door under a drawer) under the top
        sides = ["left", "right"] if rng.random() < 0.45 else [str(rng.choice(["left", "right"]))]
        pw = rng.uniform(0.35, 0.48)
        for side in sides:
            cx = (-W / 2 + pw / 2) if side == "left" else (W / 2 - pw / 2)
            p = Carcass(pw, D - 0.02, zt, x_center=cx)
            p.base, p.base_height = "plinth", rng.uniform(0.02, 0.06)
            n = int(rng.integers(2, 5))
            if rng.random() < 0.25:
                p.columns = [Column(1.0, [Cell("door_left" if side == "right" else "door_right", 3.0, 1),
                                          Cell("drawer", 1.0)])]
            else:
                p.columns = [Column(1.0, [Cell("drawer", 1.0) for _ in range(n)])]
            p.wall = 0.018
            carcasses.append(p)
        # legs where there is no pedestal
        leg = rng.uniform(0.04, 0.06)
        if len(sides) == 1:
            lx = W / 2 - leg if sides[0] == "left" else -W / 2
            for ly in (-D / 2 + 0.01, D / 2 - leg - 0.01):
                extra.append(((lx, ly, 0.0), (lx + leg, ly + leg, zt), mats["base"]))
        if rng.random() < 0.6:
            # centre drawer in a shallow apron carcass between pedestal(s) and leg/pedestal
            x0 = -W / 2 + (pw if "left" in sides else leg)
            x1 = W / 2 - (pw if "right" in sides else leg)
            ah = rng.uniform(0.09, 0.14)
            a = Carcass(x1 - x0, D - 0.04, ah, x_center=(x0 + x1) / 2, z_bottom=zt - ah)
            a.wall = 0.015
            nd = 1 if x1 - x0 < 0.9 else int(rng.integers(1, 3))
            a.columns = [Column(1.0, [Cell("drawer")]) for _ in range(nd)]
            carcasses.append(a)
    else:
        # table: four legs and an apron with one to three drawers
        leg = rng.uniform(0.04, 0.07)
        for lx in (-W / 2 + 0.02, W / 2 - 0.02 - leg):
            for ly in (-D / 2 + 0.02, D / 2 - 0.02 - leg):
                extra.append(((lx, ly, 0.0), (lx + leg, ly + leg, zt), mats["base"]))
        ah = rng.uniform(0.1, 0.15)
        x0, x1 = -W / 2 + 0.02 + leg, W / 2 - 0.02 - leg
        a = Carcass(x1 - x0, D - 0.04 - 2 * leg, ah, x_center=0.0, z_bottom=zt - ah)
        a.wall = 0.015
        a.depth = D - 0.04
        nd = int(rng.integers(2, 4)) if x1 - x0 > 0.8 else int(rng.integers(1, 3))
        a.columns = [Column(1.0, [Cell("drawer")]) for _ in range(nd)]
        carcasses.append(a)
    build_carcass(b, carcasses, style, mats, rng, extra_body=extra)
