"""The room around a rendered object: floor, walls and distractor objects (``ca2t render --clutter``).

    clutter = plan_clutter(rng, articulated_vertices, pose)      # plain data, in the sample JSON
    pieces = room_pieces(clutter)         # meshes the renderer builds (floor, walls, distractors)
    tris = occluder_triangles(clutter, pose, articulated_vertices, size)  # (T, 3, 3): what the label
                                          # mask z-buffers as background (the distractors that can hide it)

Photos are taken in rooms: the object stands on a floor in front of one or two walls (a corner),
with 1-5 furniture-like distractors (boxes, cylinders, shelves, tables, stacks of boxes) beside
and behind it, and in :data:`OCCLUDER_SHARE` of the images one low distractor in front that hides
part of it (where one fits between the camera and the object: about one image in eight).
Everything is in the normalized object frame of the sample; nothing touches the articulated
object: the floor is just below its lowest articulated point, the walls beyond its
articulated bounding box, the distractors' footprints (circles in the ground plane) outside that
box widened by :data:`GAP`. The camera is the sample's, so the framing is as without clutter.

Walls and floor never hide the object from the camera (the floor lies below every point of it,
the walls behind it as the camera sees it, and the floor is left out when the camera is below
it), so only the distractors' triangles go into the label mask's z-buffer
(:func:`occluder_triangles`); the mask counts walls, floor and distractors as background.

Surfaces are textured with geometry, so Workbench shows them too: a grid whose cells take one
of a few shades (``paint``: one colour; ``noise``: random shades per cell; ``tiles``: a checker;
``planks``: long cells of wood shades; ``stripes``: wallpaper bands). Cycles adds a procedural
noise on top (``render_scripts/room.py``).

numpy and the standard library only: Blender's own Python runs it.
"""
from __future__ import annotations

import colorsys
import math

import numpy as np

__all__ = ["DISTRACTOR_SHAPES", "GAP", "MAX_DISTRACTORS", "OCCLUDER_SHARE", "SURFACE_KINDS",
           "footprint_clear", "occluder_triangles", "plan_clutter", "room_pieces"]

MAX_DISTRACTORS = 5
OCCLUDER_SHARE = 0.15       # images with one distractor in front of the object
GAP = 0.03                  # normalized units between the object's box and anything placed beside it
DISTRACTOR_SHAPES = ("box", "cylinder", "shelf", "table", "stack")
SURFACE_KINDS = ("paint", "noise", "tiles", "planks", "stripes")
CYLINDER_SEGMENTS = 16
MAX_CELLS = 96              # grid cells per side of a wall or the floor


def _srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _hsv(h, s, v) -> list:
    """Linear RGB of a display-space HSV colour."""
    return [float(x) for x in _srgb_to_linear(colorsys.hsv_to_rgb(h % 1.0, s, v))]


def _shades(rng, base_hsv, count: int, spread: float) -> list:
    h, s, v = base_hsv
    return [_hsv(h + rng.uniform(-0.02, 0.02), s, float(np.clip(v * (1 + rng.uniform(-spread, spread)), 0.03, 1.0)))
            for _ in range(count)]


# ---- the plan (plain data) -------------------------------------------------------------------------

def _surface(rng, role: str) -> dict:
    """A wall's or the floor's texture: ``kind``, ``colors`` (linear RGB shades), ``cell`` (u, v
    normalized units), ``seed`` (per-cell shades), ``roughness``."""
    if role == "floor":
        kind = ("paint", "noise", "tiles", "planks", "planks")[int(rng.integers(5))]
    else:
        kind = ("paint", "paint", "noise", "stripes", "tiles")[int(rng.integers(5))]
    if kind == "planks":  # wood: browns, or a grey-washed floor
        base = (rng.uniform(0.04, 0.11), rng.uniform(0.3, 0.75), rng.uniform(0.25, 0.75))
        if rng.random() < 0.25:
            base = (rng.random(), rng.uniform(0.0, 0.12), rng.uniform(0.35, 0.8))
        colors = _shades(rng, base, 4, 0.18)
        w = rng.uniform(0.06, 0.2)
        cell = [w, w * rng.uniform(4.0, 10.0)]
    elif kind == "tiles":
        a = (rng.random(), rng.uniform(0.0, 0.5), rng.uniform(0.3, 0.95))
        b = (a[0] + rng.uniform(-0.1, 0.1), a[1] * rng.uniform(0.3, 1.0), rng.uniform(0.1, 0.95))
        colors = [_hsv(*a), _hsv(*b)]
        c = rng.uniform(0.1, 0.45)
        cell = [c, c]
    elif kind == "stripes":
        a = (rng.random(), rng.uniform(0.05, 0.45), rng.uniform(0.5, 0.95))
        colors = [_hsv(*a), _hsv(a[0] + rng.uniform(-0.15, 0.15), a[1] * rng.uniform(0.3, 1.2),
                              a[2] * rng.uniform(0.7, 1.0))]
        cell = [rng.uniform(0.04, 0.25), 100.0]
    else:  # paint (walls mostly pale) or paint with a cloudy shade per cell
        if role == "floor":
            base = (rng.random(), rng.uniform(0.0, 0.35), rng.uniform(0.15, 0.75))
        else:
            base = (rng.random(), rng.uniform(0.0, 0.35) * (rng.random() < 0.8), rng.uniform(0.45, 0.97))
        colors = [_hsv(*base)] if kind == "paint" else _shades(rng, base, 3, 0.1)
        c = 100.0 if kind == "paint" else rng.uniform(0.2, 0.8)
        cell = [c, c]
    return {"kind": kind, "colors": colors, "cell": [float(x) for x in cell],
            "seed": int(rng.integers(2 ** 31)), "roughness": float(rng.uniform(0.3, 0.95)),
            "noise": float(rng.uniform(0.0, 0.25))}


def _distractor_colour(rng) -> list:
    h, s, v = rng.random(), rng.uniform(0.0, 0.8) * (rng.random() > 0.25), rng.uniform(0.15, 0.9)
    return _hsv(h, s, v)


def _distractor(rng, scale: float, shape: str | None = None, low: bool = False) -> dict:
    """A distractor's shape, ``size`` [width, depth, height] (normalized units; the object's largest
    extent is about 1), yaw and colours (one per box of a stack, else one)."""
    shape = shape or DISTRACTOR_SHAPES[int(rng.integers(len(DISTRACTOR_SHAPES)))]
    u = scale * rng.uniform(0.35, 1.1)
    width, depth = u * rng.uniform(0.4, 1.0), u * rng.uniform(0.3, 0.9)
    height = u * rng.uniform(0.3, 0.8) if low else u * rng.uniform(0.4, 1.5)
    if shape == "cylinder":
        depth = width
    if shape == "shelf":
        depth = min(depth, 0.6 * width)
        height = max(height, width) if not low else height
    levels = int(rng.integers(2, 4)) if shape in ("shelf", "stack") else 1
    colours = [_distractor_colour(rng) for _ in range(levels if shape == "stack" else 1)]
    yaw = float(rng.uniform(-math.pi, math.pi)) if rng.random() < 0.4 else float(
        rng.integers(4) * 0.5 * math.pi + rng.normal(0.0, 0.05))
    return {"shape": shape, "size": [float(width), float(depth), float(height)], "yaw": yaw,
            "levels": levels, "colors": colours, "roughness": float(rng.uniform(0.2, 0.9))}


def _footprint_radius(d: dict) -> float:
    w, dep, _ = d["size"]
    return 0.5 * math.hypot(w, dep)


def footprint_clear(center, radius: float, box_lo, box_hi, gap: float = GAP) -> bool:
    """Whether a circle (``center`` (2,), ``radius``) in the ground plane stays outside the box
    ``[box_lo, box_hi]`` (each (2,)) widened by ``gap``."""
    # plain floats: placement calls this a few thousand times a sample
    dx = max(float(box_lo[0]) - gap - float(center[0]), float(center[0]) - float(box_hi[0]) - gap, 0.0)
    dy = max(float(box_lo[1]) - gap - float(center[1]), float(center[1]) - float(box_hi[1]) - gap, 0.0)
    return math.hypot(dx, dy) > radius


def _clearance(direction, radius: float, lo, hi) -> float:
    """The smallest distance along ``direction`` (unit, (2,)) from the origin at which a circle of
    ``radius`` is clear of the box (bisection: the box holds the origin and is convex)."""
    a, b = 0.0, 20.0
    for _ in range(30):  # to 2e-8 normalized units
        m = 0.5 * (a + b)
        if footprint_clear(m * direction, radius, lo, hi):
            b = m
        else:
            a = m
    return b


def _clear_of_others(center, radius, placed) -> bool:
    return all(math.hypot(center[0] - p["center"][0], center[1] - p["center"][1])
               > radius + _footprint_radius(p) + GAP for p in placed)


def _occluder(rng, v, cam, right, floor_z: float, height: float, box_lo, box_hi):
    """A low distractor standing on the line of sight to a point in the lower part of the object,
    beside its centre, just clear of its box: it hides some of the object, not all. None when
    that line passes below the floor there or too near the camera."""
    d = _distractor(rng, 0.8 * max(height, 0.3), ("box", "cylinder", "stack", "box")[int(rng.integers(4))], low=True)
    r = _footprint_radius(d)
    half_wide = 0.5 * float(np.ptp(v[:, :2] @ right))
    target = np.zeros(3)
    target[:2] = rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.7) * half_wide * right
    target[2] = floor_z + rng.uniform(0.15, 0.6) * height
    ray = cam - target
    a, b = 0.0, 1.0
    if not footprint_clear((target + ray)[:2], r, box_lo, box_hi):
        return None  # the camera is inside the box's widened footprint: nowhere to stand
    for _ in range(40):
        m = 0.5 * (a + b)
        if footprint_clear((target + m * ray)[:2], r, box_lo, box_hi):
            b = m
        else:
            a = m
    at = target + min(1.0, b + rng.uniform(0.0, 0.15)) * ray
    if at[2] < floor_z + 0.02 or np.hypot(*(cam - at)[:2]) < r + 0.3:
        return None
    d["size"][2] = float(min(at[2] - floor_z + rng.uniform(0.05, 0.3) * height, 1.2 * height))
    d.update(center=[float(at[0]), float(at[1])], z=floor_z, occluder=True)
    return d


def plan_clutter(rng: np.random.Generator, articulated, pose) -> dict:
    """The room of one image, as plain data (the sample JSON's ``clutter``).

    ``articulated`` (V, 3): the object's vertices in the sample's articulated state, normalized
    frame; ``pose``: the sample's ``CameraPose``. Returns ``floor`` (``z``, ``extent`` [x0, x1,
    y0, y1], ``surface``) or None when the camera is below it, ``walls`` (each ``axis`` "x" or "y",
    ``at`` the plane's coordinate, ``span`` [lo, hi] along the wall, ``z`` [bottom, top],
    ``surface``), ``distractors`` (each ``shape``, ``center`` [x, y], ``z`` its base, ``size``
    [width, depth, height], ``yaw`` radians, ``levels``, ``colors``, ``roughness``, ``occluder``).
    """
    v = np.asarray(articulated, dtype=np.float64).reshape(-1, 3)
    lo, hi = v.min(0), v.max(0)
    floor_z = float(lo[2]) - 1e-3
    cam = np.asarray(pose.location(), dtype=np.float64)
    flat = cam[:2] if np.hypot(*cam[:2]) > 1e-6 else np.array([0.0, -1.0])
    toward = flat / np.linalg.norm(flat)          # from the object towards the camera, ground plane
    right = np.array([toward[1], -toward[0]])
    cam_dist = float(np.hypot(*cam[:2]))
    scale = float(max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]))
    height = float(hi[2] - lo[2])
    box_lo, box_hi = lo[:2], hi[:2]

    distractors = []
    for _ in range(int(rng.integers(1, MAX_DISTRACTORS + 1))):
        d = _distractor(rng, scale)
        r = _footprint_radius(d)
        for _try in range(20):
            # behind (0) to beside (+-100 degrees) as the camera sees it
            theta = math.radians(rng.uniform(-100.0, 100.0))
            direction = -math.cos(theta) * toward + math.sin(theta) * right
            rho = _clearance(direction, r, box_lo, box_hi) + rng.uniform(0.0, 0.6) * scale
            c = rho * direction
            if _clear_of_others(c, r, distractors):
                d.update(center=[float(c[0]), float(c[1])], z=floor_z, occluder=False)
                distractors.append(d)
                break
    if rng.random() < OCCLUDER_SHARE:
        occluder = _occluder(rng, v, cam, right, floor_z, height, box_lo, box_hi)
        if occluder is not None and _clear_of_others(occluder["center"], _footprint_radius(occluder), distractors):
            distractors.append(occluder)

    # walls: beyond the object and every distractor; the side wall on the side away
    # from the camera (a corner behind the object as the camera sees it)
    extent_lo, extent_hi = lo[:2].copy(), hi[:2].copy()
    for d in distractors:
        c, r = np.asarray(d["center"]), _footprint_radius(d)
        extent_lo, extent_hi = np.minimum(extent_lo, c - r), np.maximum(extent_hi, c + r)
    reach = max(8.0, cam_dist + 4.0)
    side = -1.0 if cam[0] > 0 else 1.0
    back_y = float(extent_hi[1] + rng.uniform(0.02, 0.6))
    side_x = float((extent_hi[0] + rng.uniform(0.05, 0.8)) if side > 0 else (extent_lo[0] - rng.uniform(0.05, 0.8)))
    show_floor = bool(cam[2] >= floor_z + 0.05)
    bottom = floor_z if show_floor else float(min(floor_z, cam[2]) - reach)
    top = float(floor_z + max(3.0, rng.uniform(2.5, 4.0) * max(height, 0.5), cam[2] - floor_z + reach))
    camera_side = abs(flat[0]) / max(np.hypot(*flat), 1e-9)  # |sin az|: how much the camera looks along x
    walls_wanted = "both" if rng.random() < 0.7 or 0.35 < camera_side < 0.8 else (
        "back" if camera_side <= 0.35 else "side")
    x_span = [side_x, reach] if side < 0 else [-reach, side_x]
    walls = []
    if walls_wanted in ("both", "back"):
        walls.append({"axis": "y", "at": back_y, "span": x_span if walls_wanted == "both" else [-reach, reach],
                      "z": [bottom, top], "surface": _surface(rng, "wall")})
    if walls_wanted in ("both", "side"):
        wall_surface = walls[0]["surface"] if walls and rng.random() < 0.6 else _surface(rng, "wall")
        walls.append({"axis": "x", "at": side_x, "span": [-reach, back_y if walls_wanted == "both" else reach],
                      "z": [bottom, top], "surface": wall_surface})
    floor = None
    if show_floor:
        floor = {"z": floor_z, "extent": [x_span[0] if walls_wanted != "back" else -reach,
                                          x_span[1] if walls_wanted != "back" else reach,
                                          -reach, back_y if walls_wanted != "side" else reach],
                 "surface": _surface(rng, "floor")}
    return {"floor": floor, "walls": walls, "distractors": distractors,
            "occluded": any(d["occluder"] for d in distractors)}


# ---- geometry --------------------------------------------------------------------------------------

_BOX_FACES = np.array([[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
                       [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]])


def _box(lo, hi):
    """(8, 3) vertices and (12, 3) outward triangles of an axis-aligned box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return v, _BOX_FACES.copy()


def _cylinder(radius: float, z0: float, z1: float, n: int = CYLINDER_SEGMENTS):
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(a), radius * np.sin(a)], 1)
    v = np.concatenate([np.c_[ring, np.full(n, z0)], np.c_[ring, np.full(n, z1)], [[0, 0, z0], [0, 0, z1]]])
    i = np.arange(n)
    j = (i + 1) % n
    side = np.concatenate([np.stack([i, j, j + n], 1), np.stack([i, j + n, i + n], 1)])
    caps = np.concatenate([np.stack([np.full(n, 2 * n), j, i], 1), np.stack([np.full(n, 2 * n + 1), i + n, j + n], 1)])
    return v, np.concatenate([side, caps])


def _distractor_parts(d: dict) -> list:
    """[(vertices (V, 3), triangles (F, 3), material index)] of a distractor in its own frame
    (centre of its footprint at the origin, base at z = 0, before the yaw)."""
    w, dep, h = d["size"]
    hw, hd = 0.5 * w, 0.5 * dep
    shape, parts = d["shape"], []
    if shape == "box":
        parts.append(_box([-hw, -hd, 0], [hw, hd, h]) + (0,))
    elif shape == "cylinder":
        parts.append(_cylinder(hw, 0.0, h) + (0,))
    elif shape == "shelf":
        t = max(0.02, 0.04 * max(w, h))
        parts += [_box([-hw, -hd, 0], [-hw + t, hd, h]) + (0,), _box([hw - t, -hd, 0], [hw, hd, h]) + (0,),
                  _box([-hw, hd - t, 0], [hw, hd, h]) + (0,)]
        for k in range(int(d["levels"]) + 1):
            z = k * (h - t) / int(d["levels"])
            parts.append(_box([-hw + t, -hd, z], [hw - t, hd - t, z + t]) + (0,))
    elif shape == "table":
        t, leg = max(0.02, 0.06 * h), max(0.02, 0.08 * min(w, dep))
        parts.append(_box([-hw, -hd, h - t], [hw, hd, h]) + (0,))
        for sx in (-1, 1):
            for sy in (-1, 1):
                cx, cy = sx * (hw - leg), sy * (hd - leg)
                parts.append(_box([cx - 0.5 * leg, cy - 0.5 * leg, 0], [cx + 0.5 * leg, cy + 0.5 * leg, h - t]) + (0,))
    elif shape == "stack":
        z, sw, sd = 0.0, hw, hd
        n = int(d["levels"])
        for k in range(n):
            dz = h / n
            parts.append(_box([-sw, -sd, z], [sw, sd, z + dz]) + (k,))
            z += dz
            sw, sd = sw * 0.8, sd * 0.85
    else:
        raise ValueError(f"unknown distractor shape {shape!r}")
    return parts


def _place(vertices, d: dict) -> np.ndarray:
    c, s = math.cos(d["yaw"]), math.sin(d["yaw"])
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return vertices @ rot.T + np.array([d["center"][0], d["center"][1], d["z"]])


def distractor_mesh(d: dict):
    """((V, 3) vertices in the normalized frame, (F, 3) triangles, (F,) material index)."""
    verts, faces, mats, off = [], [], [], 0
    for v, f, m in _distractor_parts(d):
        verts.append(v)
        faces.append(f + off)
        mats.append(np.full(len(f), m))
        off += len(v)
    return _place(np.concatenate(verts), d), np.concatenate(faces), np.concatenate(mats)


def _grid(origin, u_axis, v_axis, u_len: float, v_len: float, surface: dict, flip: bool):
    """A textured rectangle: (V, 3) vertices, (F, 4) quads, (F,) shade index per quad."""
    cu, cv = surface["cell"]
    nu = int(min(MAX_CELLS, max(1, math.ceil(u_len / cu))))
    nv = int(min(MAX_CELLS, max(1, math.ceil(v_len / cv))))
    us, vs = np.linspace(0.0, u_len, nu + 1), np.linspace(0.0, v_len, nv + 1)
    uu, vv = np.meshgrid(us, vs, indexing="ij")
    verts = (np.asarray(origin, float) + uu.reshape(-1, 1) * np.asarray(u_axis, float)
             + vv.reshape(-1, 1) * np.asarray(v_axis, float))
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    i, j = i.reshape(-1), j.reshape(-1)
    a = i * (nv + 1) + j
    quads = np.stack([a, a + nv + 1, a + nv + 2, a + 1], 1)
    if flip:
        quads = quads[:, ::-1]
    k = len(surface["colors"])
    kind = surface["kind"]
    if kind == "tiles" or kind == "stripes":
        shade = (i + j) % k if kind == "tiles" else i % k
    elif kind in ("noise", "planks"):
        shade = np.random.default_rng(int(surface["seed"])).integers(k, size=len(i))
    else:
        shade = np.zeros(len(i), np.int64)
    return verts, quads, shade


def room_pieces(clutter: dict) -> list:
    """The meshes of a sample's room, each a dict: ``name``, ``vertices`` (V, 3) normalized frame,
    ``faces`` (F, 3 or 4) vertex indices wound towards the object's side, ``materials`` (F,) index
    into ``colors`` (linear RGB), ``roughness``, ``role`` (floor, wall, distractor), ``noise``
    (Cycles' procedural noise amount on the colours)."""
    pieces = []
    f = clutter.get("floor")
    if f is not None:
        x0, x1, y0, y1 = f["extent"]
        v, q, s = _grid([x0, y0, f["z"]], [1, 0, 0], [0, 1, 0], x1 - x0, y1 - y0, f["surface"], flip=False)
        pieces.append({"name": "floor", "role": "floor", "vertices": v, "faces": q, "materials": s,
                       "colors": f["surface"]["colors"], "roughness": f["surface"]["roughness"],
                       "noise": f["surface"]["noise"]})
    for n, w in enumerate(clutter.get("walls", [])):
        lo, hi = w["span"]
        z0, z1 = w["z"]
        if w["axis"] == "y":  # the plane y = at, facing -y (the object's side)
            v, q, s = _grid([lo, w["at"], z0], [1, 0, 0], [0, 0, 1], hi - lo, z1 - z0, w["surface"], flip=False)
        else:                 # the plane x = at, facing the object
            v, q, s = _grid([w["at"], lo, z0], [0, 1, 0], [0, 0, 1], hi - lo, z1 - z0, w["surface"],
                            flip=w["at"] < 0)
        pieces.append({"name": f"wall{n}", "role": "wall", "vertices": v, "faces": q, "materials": s,
                       "colors": w["surface"]["colors"], "roughness": w["surface"]["roughness"],
                       "noise": w["surface"]["noise"]})
    for n, d in enumerate(clutter.get("distractors", [])):
        v, t, m = distractor_mesh(d)
        pieces.append({"name": f"distractor{n}", "role": "distractor", "vertices": v, "faces": t,
                       "materials": m, "colors": d["colors"], "roughness": d["roughness"], "noise": 0.0})
    return pieces


def occluder_triangles(clutter: dict, pose=None, object_vertices=None, size: int = 64) -> np.ndarray:
    """(T, 3, 3) the distractors' triangles (normalized frame): what can stand between the camera
    and the object (walls and floor cannot, see the module docstring).

    With ``pose`` (``CameraPose``) and ``object_vertices`` (V, 3, the articulated object), only
    the distractors that may hide some of it: those whose image box (``size`` px) meets the
    object's and whose nearest point is nearer than the object's farthest. The others cannot
    change a z-buffered label of the object, and leaving them out saves their pixels."""
    meshes = [distractor_mesh(d) for d in clutter.get("distractors", [])]
    if pose is not None and object_vertices is not None and meshes:
        uv, depth = pose.project(np.asarray(object_vertices, np.float64).reshape(-1, 3), size, size)
        lo, hi, far = uv.min(0), uv.max(0), depth.max()
        kept = []
        for v, t, m in meshes:
            duv, dd = pose.project(v, size, size)
            if not (np.isfinite(duv).all() and (dd > 0).all()):
                kept.append((v, t, m))  # reaches behind the camera: keep it, the rasterizer decides
            elif (duv.max(0) >= lo).all() and (duv.min(0) <= hi).all() and dd.min() < far:
                kept.append((v, t, m))
        meshes = kept
    tris = [v[t] for v, t, _ in meshes]
    return np.concatenate(tris) if tris else np.zeros((0, 3, 3))
