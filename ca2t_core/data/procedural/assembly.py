"""Category-free assemblies: random bodies with random parts on random faces.

Beside the 20 categories, whose joints follow their category, an ``Assembly`` is a body (a box,
a cylinder, an L-shape, a stack of boxes or a hollow shell open on one face; flat to tall) with
parts put where geometry allows: panels and lids lying on faces, drawers and doors filling a
shell's opening, knobs and buttons on faces, levers, sliding panels and telescoping rods. Parts
often come in rows of similar ones, and every joint is drawn by
:func:`ca2t_core.data.joint_options.randomize_joints` from what the part's geometry allows, so nothing
but the image tells which part moved and how.
"""
from __future__ import annotations

import numpy as np

from . import materials as M
from . import primitives as P
from .builder import DEG, ObjectBuilder

FACES = ("front", "top", "left", "right")  # the back and bottom are rarely seen


def _look(rng) -> dict:
    pal = M.Palette(rng)
    pal.set("body", M.WOODS + M.PAINTS + M.PLASTICS + M.METALS)
    pal.set("part", M.WOODS + M.PAINTS + M.PLASTICS + M.METALS)
    if rng.random() < 0.5:
        pal.roles["part"] = M.Material("part", pal["body"].diffuse, pal["body"].roughness)
    pal.derive("interior", "body", 0.7)
    pal.set("handle", M.METALS + ("black_plastic",))
    return pal.roles


def _face_frame(face: str, lo, hi):
    """(k, s, t1, t2): the face's normal axis k and sign s, and its two tangent axes."""
    k, s = {"front": (1, -1.0), "top": (2, 1.0), "left": (0, -1.0), "right": (0, 1.0)}[face]
    t1, t2 = [a for a in range(3) if a != k]
    return k, s, t1, t2


def _handle(rng, lo, hi, k, s, t1, t2, mat):
    """A small bar on a panel's outer face: near one edge, centred or (None) absent."""
    where = rng.choice(["edge", "centre", "none"], p=[0.45, 0.3, 0.25])
    if where == "none":
        return None
    ext = hi - lo
    c = (lo + hi) / 2.0
    t = t1 if rng.random() < 0.5 else t2
    if where == "edge":
        c[t] = lo[t] + ext[t] * (0.12 if rng.random() < 0.5 else 0.88)
    other = t2 if t == t1 else t1
    size = np.full(3, 0.015)
    size[other] = max(0.03, 0.35 * ext[other])
    size[t] = max(0.012, min(0.03, 0.1 * ext[t]))
    face = hi[k] if s > 0 else lo[k]
    a, b = c - size / 2, c + size / 2
    a[k], b[k] = (face, face + s * 0.02) if s > 0 else (face - 0.02, face)
    return (np.minimum(a, b), np.maximum(a, b), mat)


def _grid(rng, n_max: int):
    """Rows x columns of similar parts on a face."""
    rows, cols = int(rng.integers(1, n_max + 1)), int(rng.integers(1, n_max + 1))
    if rows * cols > 4:
        cols = max(1, 4 // rows)
    return rows, cols


def _panels_on_face(b, rng, lo, hi, face, mats, gap):
    """Thin panels lying on a solid body's face (doors, flaps, lids, sliding covers)."""
    k, s, t1, t2 = _face_frame(face, lo, hi)
    rows, cols = _grid(rng, 2)
    th = float(rng.uniform(0.012, 0.03))
    face_c = hi[k] if s > 0 else lo[k]
    margin = float(rng.uniform(0.0, 0.12)) * float(min(hi[t1] - lo[t1], hi[t2] - lo[t2]))
    a0, a1 = lo[t1] + margin, hi[t1] - margin
    c0, c1 = lo[t2] + margin, hi[t2] - margin
    for i in range(cols):
        for j in range(rows):
            plo, phi = np.zeros(3), np.zeros(3)
            plo[t1] = a0 + (a1 - a0) * i / cols + gap
            phi[t1] = a0 + (a1 - a0) * (i + 1) / cols - gap
            plo[t2] = c0 + (c1 - c0) * j / rows + gap
            phi[t2] = c0 + (c1 - c0) * (j + 1) / rows - gap
            plo[k], phi[k] = (face_c + gap, face_c + gap + th) if s > 0 else (face_c - gap - th, face_c - gap)
            boxes = [(plo, phi, mats["part"])]
            h = _handle(rng, plo, phi, k, s, t1, t2, mats["handle"])
            if h is not None:
                boxes.append(h)
            n = np.zeros(3)
            n[k] = s
            b.add_part("panel", P.box_union(boxes), "prismatic", n, (plo + phi) / 2, 0.0,
                       0.5 * float(min(phi[t1] - plo[t1], phi[t2] - plo[t2])))


def _small_parts_on_face(b, rng, lo, hi, face, mats, gap):
    """Knobs, dials and buttons in a row on a face."""
    k, s, t1, t2 = _face_frame(face, lo, hi)
    n_parts = int(rng.integers(1, 4))
    ext = hi - lo
    r = float(min(0.05, 0.12 * min(ext[t1], ext[t2]), 0.5 * ext[t1] / (n_parts + 1)))
    r = max(r, 0.01)
    face_c = hi[k] if s > 0 else lo[k]
    length = float(rng.uniform(0.6, 1.6)) * r
    axis_name = "xyz"[k]
    for i in range(n_parts):
        c = (lo + hi) / 2.0
        c[t1] = lo[t1] + ext[t1] * (i + 1) / (n_parts + 1)
        c[t2] = lo[t2] + ext[t2] * float(rng.uniform(0.2, 0.8))
        c[k] = face_c + s * (gap + length / 2)
        if rng.random() < 0.6:
            mesh = P.cylinder(c, r, length, mats["handle"], axis=axis_name, segments=16)
            label = "knob"
        else:
            half = np.full(3, r)
            half[k] = length / 2
            mesh = P.box(c - half, c + half, mats["handle"])
            label = "button"
        n = np.zeros(3)
        n[k] = s
        b.add_part(label, mesh, "revolute", n, c, 0.0, 120 * DEG)


def _rod(b, rng, lo, hi, mats):
    """A telescoping rod or lever standing in the top, sliding up."""
    c = (lo + hi) / 2.0
    ext = hi - lo
    r = float(rng.uniform(0.01, 0.03))
    length = float(rng.uniform(0.3, 0.8)) * ext[2]
    c[0] += float(rng.uniform(-0.3, 0.3)) * ext[0]
    c[1] += float(rng.uniform(-0.3, 0.3)) * ext[1]
    top = hi[2]
    mesh = P.cylinder((c[0], c[1], top - 0.4 * length + length / 2 + 0.003), r, length, mats["handle"],
                      segments=12)
    b.add_part("rod", mesh, "prismatic", (0, 0, 1), (c[0], c[1], top), 0.0, 0.6 * length)


def _shell(b, rng, W, D, H, mats, gap):
    """A hollow shell open at the front, its opening filled with doors and drawers."""
    wall = float(rng.uniform(0.015, 0.03))
    lo, hi = np.array([-W / 2, -D / 2, 0.0]), np.array([W / 2, D / 2, H])
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    boxes = [((x0, y0, z0), (x1, y1, z0 + wall), mats["body"]), ((x0, y0, z1 - wall), (x1, y1, z1), mats["body"]),
             ((x0, y0, z0), (x0 + wall, y1, z1), mats["body"]), ((x1 - wall, y0, z0), (x1, y1, z1), mats["body"]),
             ((x0, y1 - wall, z0), (x1, y1, z1), mats["body"]),
             ((x0 + wall, y1 - wall - 0.002, z0 + wall), (x1 - wall, y1 - wall, z1 - wall), mats["interior"])]
    b.add_body(P.box_union(boxes))
    rows, cols = _grid(rng, 3)
    th = float(rng.uniform(0.015, 0.025))
    for i in range(cols):
        for j in range(rows):
            ax0 = x0 + wall + (W - 2 * wall) * i / cols + gap
            ax1 = x0 + wall + (W - 2 * wall) * (i + 1) / cols - gap
            az0 = z0 + wall + (H - 2 * wall) * j / rows + gap
            az1 = z0 + wall + (H - 2 * wall) * (j + 1) / rows - gap
            plo, phi = np.array([ax0, y0 - th, az0]), np.array([ax1, y0 - 0.001, az1])
            boxes = [(plo, phi, mats["part"])]
            h = _handle(rng, plo, phi, 1, -1.0, 0, 2, mats["handle"])
            if h is not None:
                boxes.append(h)
            if rng.random() < 0.45:  # a drawer: a tray behind the front
                depth = float(rng.uniform(0.6, 0.9)) * (D - wall)
                t = 0.008
                tray = [((ax0 + t, y0, az0 + t), (ax1 - t, y0 + depth, az0 + 2 * t), mats["interior"]),
                        ((ax0 + t, y0, az0 + t), (ax0 + 2 * t, y0 + depth, az1 - 3 * t), mats["interior"]),
                        ((ax1 - 2 * t, y0, az0 + t), (ax1 - t, y0 + depth, az1 - 3 * t), mats["interior"]),
                        ((ax0 + t, y0 + depth - t, az0 + t), (ax1 - t, y0 + depth, az1 - 3 * t), mats["interior"])]
                b.add_part("drawer", P.box_union(boxes + tray), "prismatic", (0, -1, 0), (plo + phi) / 2,
                           0.0, 0.8 * depth)
            else:
                b.add_part("door", P.box_union(boxes), "revolute", (0, 0, -1), (ax0, y0 - th, az0), 0.0,
                           100 * DEG)
    return lo, hi


def _solid_body(b, rng, W, D, H, mats):
    """A box, cylinder, L-shape or stack; returns the faces parts may lie on and the box."""
    kind = rng.choice(["box", "cylinder", "l_shape", "stack"], p=[0.4, 0.2, 0.2, 0.2])
    lo, hi = np.array([-W / 2, -D / 2, 0.0]), np.array([W / 2, D / 2, H])
    if kind == "box":
        b.add_body(P.box(lo, hi, mats["body"]))
        return lo, hi, list(FACES)
    if kind == "cylinder":
        r = min(W, D) / 2
        b.add_body(P.cylinder((0, 0, H / 2), r, H, mats["body"], segments=28))
        lo, hi = np.array([-r, -r, 0.0]), np.array([r, r, H])
        return lo, hi, ["top"]
    if kind == "l_shape":
        h2 = float(rng.uniform(0.3, 0.7)) * H
        boxes = [(lo, (hi[0], hi[1], h2), mats["body"]),
                 ((lo[0], 0.0, h2), (hi[0], hi[1], H), mats["body"])]
        b.add_body(P.box_union(boxes))
        # parts go on the low front; the top of the upper block
        return lo, np.array([hi[0], hi[1], h2]), ["front", "left", "right"]
    # stack: a wider box under a narrower one; parts on the lower box
    h2 = float(rng.uniform(0.4, 0.7)) * H
    shrink = float(rng.uniform(0.5, 0.85))
    boxes = [(lo, (hi[0], hi[1], h2), mats["body"]),
             ((lo[0] * shrink, lo[1] * shrink, h2), (hi[0] * shrink, hi[1] * shrink, H), mats["body"])]
    b.add_body(P.box_union(boxes))
    return lo, np.array([hi[0], hi[1], h2]), ["front", "left", "right"]


def assembly(b: ObjectBuilder, rng) -> None:
    """One random assembly (see the module docstring), flat to tall, 0.2-1.5 m."""
    mats = _look(rng)
    W = float(rng.uniform(0.2, 1.2))
    D = float(rng.uniform(0.2, 0.8))
    H = float(np.exp(rng.uniform(np.log(0.15), np.log(1.5))))
    gap = float(rng.uniform(0.002, 0.006))
    if rng.random() < 0.45:
        lo, hi = _shell(b, rng, W, D, H, mats, gap)
        if rng.random() < 0.3:
            _small_parts_on_face(b, rng, lo, hi, "top", mats, gap)
        return
    lo, hi, faces = _solid_body(b, rng, W, D, H, mats)
    face = str(rng.choice(faces))
    if face == "top" and hi[2] < H - 1e-9:
        face = "front"
    _panels_on_face(b, rng, lo, hi, face, mats, gap)
    extra = rng.random()
    if extra < 0.3:
        others = [f for f in faces if f != face]
        if others:
            _small_parts_on_face(b, rng, lo, hi, str(rng.choice(others)), mats, gap)
    elif extra < 0.45 and face != "top" and hi[2] >= H - 1e-9:
        _rod(b, rng, lo, hi, mats)
