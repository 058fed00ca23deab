"""Casework shared by furniture and appliances: hollow carcasses with openings, and the fronts
that close them (doors, flaps, drawers) with their handles.

A carcass is one watertight piece (:func:`~.primitives.box_union` of walls, back, dividers,
shelves, plinth or legs and top), open at the front where a cell has an opening, so an open door
shows shelves and a pulled drawer leaves a hole. Fronts are separate pieces with a gap of a few
millimetres to the carcass and to each other, so connected components separate them.

Layout: the carcass interior is split into columns (left to right), each column into rows
(bottom to top); every cell gets a kind: ``door_left``/``door_right`` (hinged on that side),
``door_double`` (two doors), ``drawer``, ``flap_down`` (hinged at the bottom), ``flap_up``
(hinged at the top), ``open`` (a shelf cell without a front) or ``panel`` (a closed front that
is part of the body, e.g. an appliance's control strip). Fronts are ``inset`` (flush with the
carcass front, inside the opening) or ``overlay`` (in front of the carcass, covering its edges).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import primitives as P
from .builder import DEG, ObjectBuilder, bottom_hinge, side_hinge, top_hinge

__all__ = ["Carcass", "Cell", "Column", "FRONT_KINDS", "Style", "add_fronts", "build_carcass", "door",
           "drawer", "handle", "panel_boxes"]

FRONT_KINDS = ("door_left", "door_right", "door_double", "drawer", "flap_down", "flap_up")


@dataclass
class Cell:
    """One cell of a carcass front: its ``kind``, its share ``frac`` of the column (or row), the
    number of interior ``shelves`` and, once laid out, its opening (x0, x1, z0, z1) in metres."""

    kind: str
    frac: float = 1.0
    shelves: int = 0
    opening: tuple = None
    front: tuple = None  # (x0, x1, z0, z1) of its front panel


@dataclass
class Column:
    frac: float
    rows: list = field(default_factory=list)  # bottom to top


@dataclass
class Style:
    """How fronts look: ``fronts`` inset/overlay, panel ``panel`` (flat, shaker, glass),
    ``handle`` (bar, round_bar, knob, lip, none), thicknesses and the gap, in metres."""

    fronts: str = "overlay"
    panel: str = "flat"
    handle: str = "bar"
    front_thickness: float = 0.018
    handle_size: float = 0.012
    gap: float = 0.004
    door_angle: float = 100 * DEG
    drawer_share: float = 0.75  # how far drawers slide, as a share of their depth


# ---- handles -------------------------------------------------------------------------------
def handle(style: str, center, length: float, vertical: bool, y_face: float, mat, size: float,
           anchor: float | None = None):
    """Handle geometry on a front whose face is at ``y_face`` (handles stick out to -Y).

    ``center`` (x, z) on the face; ``length`` along the handle (vertical or horizontal);
    ``size`` its cross-section; box stand-offs reach back to ``anchor`` (default ``y_face``) so
    they fuse with the front even over a recessed panel. Returns (boxes for a box_union with the
    front, other meshes).
    """
    cx, cz = center
    anchor = y_face if anchor is None else anchor
    s = size
    d = 2.2 * s  # stand-off depth
    half = length / 2
    if style == "bar":
        if vertical:
            bar = ((cx - s / 2, y_face - d - s, cz - half), (cx + s / 2, y_face - d, cz + half))
            st = [((cx - s / 2, y_face - d, z - s / 2), (cx + s / 2, anchor, z + s / 2))
                  for z in (cz - half + s, cz + half - s)]
        else:
            bar = ((cx - half, y_face - d - s, cz - s / 2), (cx + half, y_face - d, cz + s / 2))
            st = [((x - s / 2, y_face - d, cz - s / 2), (x + s / 2, anchor, cz + s / 2))
                  for x in (cx - half + s, cx + half - s)]
        return [(lo, hi, mat) for lo, hi in [bar] + st], []
    if style == "round_bar":
        r = s / 2
        e = half - r
        if vertical:
            ends = [np.array([cx, 0, cz - e]), np.array([cx, 0, cz + e])]
        else:
            ends = [np.array([cx - e, 0, cz]), np.array([cx + e, 0, cz])]
        path = []
        out = np.array([0.0, y_face - d, 0.0])
        face = np.array([0.0, y_face - 0.0005, 0.0])
        a, b = ends
        path = [a + face, a + (face + out) / 2, a + out, (a + b) / 2 + out, b + out, b + (face + out) / 2, b + face]
        return [], [P.tube(np.array(path), r, mat, segments=8)]
    if style == "knob":
        r = 1.1 * s
        prof = [(0, 0), (0.55 * r, 0), (0.45 * r, 0.9 * d), (r, 1.1 * d), (r, 1.1 * d + 0.6 * r), (0,
                                                                                                   1.1 * d + 0.8 * r)]
        # a lathe along y grows towards +y; flip it so it grows out of the face towards -y
        m = P.lathe(prof, mat, center=(0, 0, 0), axis="y", segments=12)
        m = P.rotated(m, (0, 0, 1), np.pi)
        return [], [P.translated(m, (cx, y_face - 0.0005, cz))]
    if style == "lip":
        if vertical:
            return [((cx - s / 2, y_face - 1.5 * s, cz - half), (cx + s / 2, anchor, cz + half), mat)], []
        return [((cx - half, y_face - 1.5 * s, cz - s / 2), (cx + half, anchor, cz + s / 2), mat)], []
    return [], []


def panel_boxes(x0, x1, z0, z1, y0, y1, style: str, mat, glass=None, accent=None):
    """Boxes of a front panel spanning x0..x1, y0..y1 (y0 is the front face), z0..z1.

    ``flat``: one slab; ``shaker``: a slab with a raised frame on its face; ``glass``: a frame
    with a glass pane in the middle (``glass`` material)."""
    w, h = x1 - x0, z1 - z0
    rail = min(0.18 * min(w, h), 0.07)
    if style == "shaker" and w > 4 * rail and h > 4 * rail:
        t = 0.3 * (y1 - y0)
        boxes = [((x0, y0, z0), (x1, y1, z1), mat)]
        a = accent or mat
        boxes += [((x0, y0 - t, z0), (x0 + rail, y0, z1), a), ((x1 - rail, y0 - t, z0), (x1, y0, z1), a),
                  ((x0, y0 - t, z0), (x1, y0, z0 + rail), a), ((x0, y0 - t, z1 - rail), (x1, y0, z1), a)]
        return boxes
    if style == "glass" and glass is not None and w > 3 * rail and h > 3 * rail:
        mid = (y0 + y1) / 2
        pane = 0.25 * (y1 - y0)
        return [((x0, y0, z0), (x0 + rail, y1, z1), mat), ((x1 - rail, y0, z0), (x1, y1, z1), mat),
                ((x0, y0, z0), (x1, y1, z0 + rail), mat), ((x0, y0, z1 - rail), (x1, y1, z1), mat),
                ((x0 + rail, mid - pane, z0 + rail), (x1 - rail, mid + pane, z1 - rail), glass)]
    return [((x0, y0, z0), (x1, y1, z1), mat)]


# ---- fronts --------------------------------------------------------------------------------
def door(builder: ObjectBuilder, rect, y0: float, style: Style, kind: str, mats: dict, rng,
         label: str = "door", angle: float | None = None, handle_style: str | None = None,
         handle_length: float | None = None) -> str:
    """A hinged front over ``rect`` (x0, x1, z0, z1), front face at ``y0``, added to ``builder``.

    ``kind``: ``door_left``/``door_right`` (vertical hinge on that side), ``flap_down`` (bottom
    hinge), ``flap_up`` (top hinge). The handle sits at the free edge. Returns the link name.
    """
    x0, x1, z0, z1 = rect
    t = style.front_thickness
    y1 = y0 + t
    boxes = panel_boxes(x0, x1, z0, z1, y0, y1, style.panel, mats["front"], mats.get("glass"),
                        mats.get("accent"))
    hs = handle_style or style.handle
    w, h = x1 - x0, z1 - z0
    inset = 0.06 * min(w, h) + 1.5 * style.handle_size
    y_face = y0 - (0.3 * t if style.panel == "shaker" else 0.0)
    if kind in ("door_left", "door_right"):
        length = handle_length or min(0.45 * h, max(0.1, rng.uniform(0.12, 0.35) * h))
        zc = z0 + np.clip(rng.uniform(0.4, 0.65) * h, length / 2 + inset, h - length / 2 - inset)
        xc = x1 - inset if kind == "door_left" else x0 + inset
        hb, hm = handle(hs, (xc, zc), length, True, y_face, mats["handle"], style.handle_size, y0)
    else:
        length = handle_length or min(0.8 * w, max(0.1, rng.uniform(0.3, 0.7) * w))
        zc = z1 - inset if kind == "flap_down" else z0 + inset
        hb, hm = handle(hs, ((x0 + x1) / 2, zc), length, False, y_face, mats["handle"], style.handle_size, y0)
    mesh = P.merge([P.box_union(boxes + hb)] + hm)
    lo, hi = np.array([x0, y0, z0]), np.array([x1, y1, z1])
    if kind in ("door_left", "door_right"):
        axis, origin = side_hinge(lo, hi, "left" if kind == "door_left" else "right")
    elif kind == "flap_down":
        axis, origin = bottom_hinge(lo, hi)
    else:
        axis, origin = top_hinge(lo, hi)
    a = style.door_angle if angle is None else angle
    return builder.add_part(label, mesh, "revolute", axis, origin, 0.0, a)


def drawer(builder: ObjectBuilder, rect, opening, y0: float, depth: float, style: Style,
           mats: dict, rng, label: str = "drawer", handle_style: str | None = None) -> str:
    """A drawer: a front over ``rect`` (x0, x1, z0, z1) with its face at ``y0`` and an open-top
    tray behind it, ``depth`` deep, inside ``opening`` (x0, x1, z0, z1) with clearance. It
    slides along -Y by up to ``style.drawer_share`` of its depth. Returns the link name."""
    x0, x1, z0, z1 = rect
    ox0, ox1, oz0, oz1 = opening
    t = style.front_thickness
    g = style.gap
    y1 = y0 + t
    wall = max(0.008, 0.6 * t)
    tx0, tx1 = max(x0, ox0 + g), min(x1, ox1 - g)
    tz0 = max(z0, oz0 + g)
    tz1 = tz0 + max(0.03, min(z1, oz1 - g) - tz0) * rng.uniform(0.7, 0.9)
    ty1 = y1 + depth
    mat, inner = mats["front"], mats.get("drawer", mats["front"])
    boxes = panel_boxes(x0, x1, z0, z1, y0, y1, style.panel if style.panel != "glass" else "flat",
                        mat, None, mats.get("accent"))
    boxes += [((tx0, y1, tz0), (tx1, ty1, tz0 + wall), inner),          # tray bottom
              ((tx0, y1, tz0), (tx0 + wall, ty1, tz1), inner),          # left wall
              ((tx1 - wall, y1, tz0), (tx1, ty1, tz1), inner),          # right wall
              ((tx0, ty1 - wall, tz0), (tx1, ty1, tz1), inner)]         # back wall
    hs = handle_style or style.handle
    w, h = x1 - x0, z1 - z0
    y_face = y0 - (0.3 * t if style.panel == "shaker" else 0.0)
    hb, hm = [], []
    if hs == "knob" and w > 0.5:
        for xc in (x0 + 0.25 * w, x1 - 0.25 * w):
            b, m = handle(hs, (xc, (z0 + z1) / 2), 0.0, False, y_face, mats["handle"], style.handle_size, y0)
            hb += b
            hm += m
    elif hs == "lip":
        hb, hm = handle(hs, ((x0 + x1) / 2, z1 - 0.75 * style.handle_size), 0.9 * w, False, y_face,
                        mats["handle"], style.handle_size, y0)
    else:
        length = min(0.8 * w, max(0.08, rng.uniform(0.25, 0.5) * w))
        zc = (z0 + z1) / 2 if h < 0.25 else z1 - min(0.08, 0.25 * h)
        hb, hm = handle(hs, ((x0 + x1) / 2, zc), length, False, y_face, mats["handle"], style.handle_size, y0)
    mesh = P.merge([P.box_union(boxes + hb)] + hm)
    share = style.drawer_share
    return builder.add_part(label, mesh, "prismatic", (0.0, -1.0, 0.0), (0.5 * (x0 + x1), y0, 0.5 * (z0 + z1)),
                            0.0, share * (ty1 - y0))


# ---- carcass -------------------------------------------------------------------------------
@dataclass
class Carcass:
    """A hollow box ``width`` x ``depth`` x ``height`` (metres) standing on ``base`` (``plinth``,
    ``legs`` or ``none``, ``base_height`` tall) with walls ``wall`` thick. Its front is at
    y = -depth / 2; it spans x in ``x_center`` +- width / 2 and z from ``z_bottom`` to
    ``z_bottom + height`` (plus the ``top_thickness`` of a top board overhanging by
    ``top_overhang``)."""

    width: float
    depth: float
    height: float
    wall: float = 0.018
    back: float = 0.008
    base: str = "none"
    base_height: float = 0.0
    top_overhang: float = 0.0
    top_thickness: float = 0.0
    columns: list = field(default_factory=list)
    x_center: float = 0.0
    z_bottom: float = 0.0

    @property
    def front_y(self) -> float:
        return -self.depth / 2

    @property
    def interior(self) -> tuple:
        """(x0, x1, z0, z1) inside the walls."""
        t = self.wall
        return (self.x_center - self.width / 2 + t, self.x_center + self.width / 2 - t,
                self.z_bottom + self.base_height + t, self.z_bottom + self.height - t)

    def layout(self) -> None:
        """Fill in every cell's opening from the column and row shares."""
        t = self.wall
        x0, x1, z0, z1 = self.interior
        n = len(self.columns)
        fr = np.array([c.frac for c in self.columns], float)
        widths = (x1 - x0 - (n - 1) * t) * fr / fr.sum()
        x = x0
        for col, w in zip(self.columns, widths, strict=True):
            m = len(col.rows)
            rf = np.array([r.frac for r in col.rows], float)
            heights = (z1 - z0 - (m - 1) * t) * rf / rf.sum()
            z = z0
            for row, h in zip(col.rows, heights, strict=True):
                row.opening = (x, x + w, z, z + h)
                z += h + t
            x += w + t

    def cells(self) -> list:
        return [r for c in self.columns for r in c.rows]

    def body_boxes(self, mats: dict, style: Style) -> list:
        """Boxes of the carcass: walls, back, dividers, shelves, base and top."""
        t, W, D = self.wall, self.width, self.depth
        yf, yb = -D / 2, D / 2
        zb = self.z_bottom + self.base_height
        H = self.z_bottom + self.height
        body, inner = mats["body"], mats.get("interior", mats["body"])
        x0, x1 = self.x_center - W / 2, self.x_center + W / 2
        boxes = [((x0, yf, zb), (x0 + t, yb, H), body), ((x1 - t, yf, zb), (x1, yb, H), body),
                 ((x0, yf, zb), (x1, yb, zb + t), body), ((x0, yf, H - t), (x1, yb, H), body),
                 ((x0, yb - self.back, zb), (x1, yb, H), body)]
        # shelves stay behind inset fronts; cell backs are painted in the interior colour so an
        # open front reads as hollow
        shelf_y0 = yf + (style.front_thickness + style.gap + 0.01 if style.fronts == "inset" else 0.01)
        for ci, col in enumerate(self.columns):
            for ri, row in enumerate(col.rows):
                ox0, ox1, oz0, oz1 = row.opening
                if ri > 0:  # divider below this cell
                    boxes.append(((ox0, yf, oz0 - t), (ox1, yb - self.back, oz0), body))
                if row.kind == "panel":
                    boxes.append(((ox0, yf, oz0), (ox1, yb - self.back, oz1), body))
                    continue
                for s in range(row.shelves):
                    zs = oz0 + (oz1 - oz0) * (s + 1) / (row.shelves + 1)
                    boxes.append(((ox0, shelf_y0, zs - 0.6 * t), (ox1, yb - self.back, zs + 0.6 * t), inner))
                boxes.append(((ox0, yb - self.back - 0.002, oz0), (ox1, yb - self.back, oz1), inner))
            if ci > 0:
                ox0 = col.rows[0].opening[0]
                boxes.append(((ox0 - t, yf, zb + t), (ox0, yb - self.back, H - t), body))
        if self.base == "plinth" and self.base_height > 0:
            inset = min(0.03, 0.1 * D)
            boxes.append(((x0 + 0.01, yf + inset, self.z_bottom), (x1 - 0.01, yb - 0.01, zb), mats.get("base", body)))
        elif self.base == "legs" and self.base_height > 0:
            s = min(0.05, 0.1 * W, 0.1 * D)
            for lx in (x0, x1 - s):
                for ly in (yf, yb - s):
                    boxes.append(((lx, ly, self.z_bottom), (lx + s, ly + s, zb), mats.get("base", body)))
        if self.top_thickness > 0:
            o = self.top_overhang
            boxes.append(((x0 - o, yf - o, H), (x1 + o, yb + min(o, 0.01), H + self.top_thickness),
                          mats.get("top", body)))
        return boxes

    def front_rect(self, cell: Cell, style: Style) -> tuple:
        """(x0, x1, z0, z1) of the front closing ``cell``: inset fronts sit in the opening with
        the gap all round; overlay fronts cover the walls up to the carcass edge or halfway over
        a divider, with the gap between neighbours (and below a top board)."""
        ox0, ox1, oz0, oz1 = cell.opening
        g, t = style.gap, self.wall
        if style.fronts == "inset":
            return (ox0 + g, ox1 - g, oz0 + g, oz1 - g)
        ix0, ix1, iz0, iz1 = self.interior
        outer, inner = t - g / 2, t / 2 - g / 2
        fx0 = ox0 - (outer if abs(ox0 - ix0) < 1e-9 else inner)
        fx1 = ox1 + (outer if abs(ox1 - ix1) < 1e-9 else inner)
        fz0 = oz0 - (outer if abs(oz0 - iz0) < 1e-9 else inner)
        top_outer = abs(oz1 - iz1) < 1e-9
        fz1 = oz1 + ((t - g if self.top_thickness > 0 else outer) if top_outer else inner)
        return (fx0, fx1, fz0, fz1)

    def front_y0(self, style: Style) -> float:
        """y of the fronts' front faces."""
        if style.fronts == "inset":
            return self.front_y
        return self.front_y - style.gap - style.front_thickness


def build_carcass(builder: ObjectBuilder, carcasses, style: Style, mats: dict, rng,
                  extra_body=(), extra_meshes=()) -> list:
    """Lay out each carcass of ``carcasses`` (one or a list), add them with the ``extra_body``
    boxes (a desk top, legs, a control strip) as one fused body piece, plus ``extra_meshes``,
    and add one part per front cell to ``builder``. Returns the fronts' link names in cell order."""
    if isinstance(carcasses, Carcass):
        carcasses = [carcasses]
    boxes = list(extra_body)
    for c in carcasses:
        c.layout()
        boxes += c.body_boxes(mats, style)
    builder.add_body(P.box_union(boxes), *extra_meshes)
    names = []
    for carcass in carcasses:
        names += add_fronts(builder, carcass, style, mats, rng)
    return names


def add_fronts(builder: ObjectBuilder, carcass: Carcass, style: Style, mats: dict, rng) -> list:
    """One part per front cell of a laid-out ``carcass``; returns their link names."""
    y0 = carcass.front_y0(style)
    names = []
    for cell in carcass.cells():
        if cell.kind not in FRONT_KINDS:
            continue
        fx0, fx1, fz0, fz1 = carcass.front_rect(cell, style)
        cell.front = (fx0, fx1, fz0, fz1)
        if cell.kind == "drawer":
            # the tray stops a few gaps short of the back panel, overlay or inset
            depth = carcass.depth - carcass.back - style.front_thickness - 3 * style.gap
            names.append(drawer(builder, cell.front, cell.opening, y0, depth * rng.uniform(0.85, 0.95),
                                style, mats, rng))
        elif cell.kind == "door_double":
            mid = (fx0 + fx1) / 2
            names.append(door(builder, (fx0, mid - style.gap / 2, fz0, fz1), y0, style, "door_left", mats, rng))
            names.append(door(builder, (mid + style.gap / 2, fx1, fz0, fz1), y0, style, "door_right", mats, rng))
        else:
            names.append(door(builder, cell.front, y0, style, cell.kind, mats, rng))
    return names
