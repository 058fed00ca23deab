"""Mesh building blocks for procedural objects: closed triangle meshes in metres, numpy only.

Every function returns an :class:`~ca2t_core.geometry.articulated.Mesh` whose faces wind counter-clockwise
seen from outside (outward normals), so area, sampling and shading agree. The shapes:

- :func:`box` and :func:`box_union`: axis-aligned boxes, alone or fused into one watertight,
  connected piece (a cabinet carcass with its walls, shelves and plinth; a drawer with its front
  and handle), so connected components see one part where the object has one part;
- :func:`loft`: convex cross-sections stacked along an axis (rounded and bevelled boxes,
  cylinders, elliptic slabs);
- :func:`lathe`: a profile revolved about an axis (knobs, trash cans, toilet bowls, pots, rings);
- :func:`slab_with_round_hole`: a box with a round blind hole in one face (a washing machine's
  porthole and drum);
- :func:`tube`: a circle swept along a polyline (faucet spouts, bent handles).
"""
from __future__ import annotations

import numpy as np

from ...geometry.articulated import Material, Mesh
from ...geometry.motion import MotionParams

__all__ = ["box", "box_union", "cylinder", "ellipse", "lathe", "loft", "merge", "rotated", "rounded_box",
           "rounded_rect", "slab_with_round_hole", "solid", "translated", "tube"]

_AXES = {"x": 0, "y": 1, "z": 2}


# ---- assembling ----------------------------------------------------------------------------
def solid(vertices, faces, material: Material, material_ids=None, materials=None) -> Mesh:
    """A Mesh from (V, 3) vertices and (F, 3) faces, all faces in ``material`` unless
    ``material_ids`` (F,) and ``materials`` are given."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if material_ids is None:
        return Mesh(v, f, np.zeros(len(f), np.int32), [material])
    return Mesh(v, f, np.asarray(material_ids, dtype=np.int32), list(materials))


def merge(meshes) -> Mesh:
    """One mesh from many, with materials of the same name shared (one ``newmtl`` each)."""
    meshes = [m for m in meshes if m is not None and len(m.faces)]
    merged = Mesh.concatenate(meshes)
    names, remap, unique = {}, [], []
    for mat in merged.materials:
        if mat.name not in names:
            names[mat.name] = len(unique)
            unique.append(mat)
        remap.append(names[mat.name])
    if not unique:
        return merged
    ids = np.asarray(remap, dtype=np.int32)[merged.material_ids]
    return Mesh(merged.vertices, merged.faces, ids, unique, merged.uvs)


def translated(mesh: Mesh, offset) -> Mesh:
    m = np.eye(4)
    m[:3, 3] = offset
    return mesh.transformed(m)


def rotated(mesh: Mesh, axis, angle: float, origin=(0.0, 0.0, 0.0)) -> Mesh:
    """``mesh`` rotated by ``angle`` radians about ``axis`` through ``origin`` (right-hand rule)."""
    return mesh.transformed(MotionParams("revolute", axis, origin, angle).matrix())


def _oriented(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Faces of a closed mesh flipped, if needed, so the signed volume is positive (outward)."""
    t = v[f]
    vol = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum()
    return f[:, ::-1].copy() if vol < 0 else f


def _embed(local: np.ndarray, axis: str) -> np.ndarray:
    """(N, 3) points built along local z moved so that local z becomes ``axis`` ('x', 'y', 'z');
    local (u, v) become the other two axes in cyclic order (x: (y, z), y: (z, x), z: (x, y))."""
    k = _AXES[axis]
    out = np.empty_like(local)
    out[:, k] = local[:, 2]
    out[:, (k + 1) % 3] = local[:, 0]
    out[:, (k + 2) % 3] = local[:, 1]
    return out


# ---- boxes ---------------------------------------------------------------------------------
def box(lo, hi, material: Material) -> Mesh:
    """An axis-aligned box from corner ``lo`` (3,) to ``hi`` (3,), 12 triangles."""
    return box_union([(lo, hi, material)])


def box_union(boxes) -> Mesh:
    """The boundary of the union of axis-aligned boxes ``[(lo, hi, material), ...]``.

    The union is voxelised on the grid of all box coordinates, and one quad is emitted per cell
    face between a filled and an empty cell, so boxes that touch or overlap become one watertight
    piece without T-junctions. A cell covered by several boxes takes the material of the last.
    Boxes with zero extent on an axis are ignored. Cost grows with the number of distinct
    coordinates per axis, so keep unions to a few dozen boxes.
    """
    boxes = [(np.asarray(lo, float), np.asarray(hi, float), mat) for lo, hi, mat in boxes]
    boxes = [(np.minimum(lo, hi), np.maximum(lo, hi), mat) for lo, hi, mat in boxes]
    boxes = [b for b in boxes if np.all(b[1] - b[0] > 1e-9)]
    if not boxes:
        return Mesh.empty()
    materials, mat_index = [], {}
    for _, _, mat in boxes:
        if mat.name not in mat_index:
            mat_index[mat.name] = len(materials)
            materials.append(mat)
    # distinct coordinates per axis; rounding merges coordinates equal up to float noise
    coords = [np.unique(np.round(np.concatenate([[b[0][k], b[1][k]] for b in boxes]), 9)) for k in range(3)]
    n = [len(c) for c in coords]
    grid = np.full((n[0] + 1, n[1] + 1, n[2] + 1), -1, np.int32)  # one empty layer of padding
    for lo, hi, mat in boxes:
        i0 = [int(np.searchsorted(coords[k], round(float(lo[k]), 9))) for k in range(3)]
        i1 = [int(np.searchsorted(coords[k], round(float(hi[k]), 9))) for k in range(3)]
        # cells are indexed 1..n-1 (0 and n are padding)
        grid[i0[0] + 1:i1[0] + 1, i0[1] + 1:i1[1] + 1, i0[2] + 1:i1[2] + 1] = mat_index[mat.name]
    quads, mids = [], []
    for k in range(3):
        others = [a for a in range(3) if a != k]
        a = np.moveaxis(grid, k, 0)
        lower, upper = a[:-1], a[1:]
        # pair p: padded cells p and p + 1 meet at the grid plane coords[k][p]
        for filled, empty, outward in ((lower, upper, 1), (upper, lower, -1)):
            p, j, m = np.nonzero((filled >= 0) & (empty < 0))
            if len(p) == 0:
                continue
            # padded cell j spans grid vertices j - 1 .. j along its axis
            corners = np.zeros((len(p), 4, 3), np.int64)
            for c, (dj, dm) in enumerate(((-1, -1), (0, -1), (0, 0), (-1, 0))):
                corners[:, c, k] = p
                corners[:, c, others[0]] = j + dj
                corners[:, c, others[1]] = m + dm
            # the quad's normal is e[others[0]] x e[others[1]]: +k except for k = 1 (x cross z = -y)
            if (outward < 0) != (k == 1):
                corners = corners[:, ::-1]
            quads.append(corners)
            mids.append(filled[p, j, m])
    corners = np.concatenate(quads)
    mid = np.concatenate(mids)
    key = (corners[..., 0] * n[1] + corners[..., 1]) * n[2] + corners[..., 2]
    used, inverse = np.unique(key.reshape(-1), return_inverse=True)
    verts = np.stack([coords[0][used // (n[1] * n[2])], coords[1][(used // n[2]) % n[1]],
                      coords[2][used % n[2]]], 1)
    q = inverse.reshape(-1, 4)
    faces = np.stack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], 1).reshape(-1, 3)
    return Mesh(verts, faces, np.repeat(mid, 2).astype(np.int32), materials)


# ---- lofts and lathes ----------------------------------------------------------------------
def rounded_rect(half_u: float, half_v: float, radius: float, segments: int = 4) -> np.ndarray:
    """(4 * (segments + 1), 2) counter-clockwise outline of a rectangle with rounded corners;
    ``radius`` is clipped to the half extents, 0 gives sharp corners (4 points)."""
    r = float(np.clip(radius, 0.0, min(half_u, half_v)))
    if r < 1e-6 or segments < 1:
        return np.array([[half_u, -half_v], [half_u, half_v], [-half_u, half_v], [-half_u, -half_v]])
    pts = []
    centres = [(half_u - r, -half_v + r, -np.pi / 2), (half_u - r, half_v - r, 0.0),
               (-half_u + r, half_v - r, np.pi / 2), (-half_u + r, -half_v + r, np.pi)]
    for cu, cv, a0 in centres:
        a = a0 + np.linspace(0.0, np.pi / 2, segments + 1)
        pts.append(np.stack([cu + r * np.cos(a), cv + r * np.sin(a)], 1))
    return np.concatenate(pts)


def ellipse(half_u: float, half_v: float, segments: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    return np.stack([half_u * np.cos(a), half_v * np.sin(a)], 1)


def loft(sections, heights, material: Material, axis: str = "z", center=(0.0, 0.0, 0.0),
         materials=None) -> Mesh:
    """Convex outlines ``sections`` (each (N, 2), same N, counter-clockwise) placed at
    ``heights`` along ``axis`` and joined by quads; both ends are capped (fans from the centre).

    ``materials``: optional list with one Material per band between consecutive sections plus
    two for the caps (bottom, top); default ``material`` everywhere. ``center`` (3,) offsets all.
    """
    sections = [np.asarray(s, float) for s in sections]
    m, n = len(sections), len(sections[0])
    rings = np.concatenate([np.column_stack([s, np.full(n, h)]) for s, h in zip(sections, heights, strict=True)])
    bottom = np.array([[*sections[0].mean(0), heights[0]]])
    top = np.array([[*sections[-1].mean(0), heights[-1]]])
    v = np.concatenate([rings, bottom, top])
    i = np.arange(n)
    j = (i + 1) % n
    faces, band = [], []
    for s in range(m - 1):
        a, b = s * n, (s + 1) * n
        faces += [np.stack([a + i, a + j, b + j], 1), np.stack([a + i, b + j, b + i], 1)]
        band += [np.full(2 * n, s)]
    faces += [np.stack([np.full(n, m * n), j, i], 1),
              np.stack([np.full(n, m * n + 1), (m - 1) * n + i, (m - 1) * n + j], 1)]
    band += [np.full(n, m - 1), np.full(n, m)]
    f = np.concatenate(faces)
    v = _embed(v, axis) + np.asarray(center, float)
    f2 = _oriented(v, f)
    if materials is None:
        return solid(v, f2, material)
    mats = list(materials)
    names = {}
    uniq = []
    for mat in mats:
        names.setdefault(mat.name, len(uniq))
        if names[mat.name] == len(uniq):
            uniq.append(mat)
    ids = np.array([names[mats[b].name] for b in np.concatenate(band)], np.int32)
    return solid(v, f2, material, ids, uniq)


def rounded_box(lo, hi, material: Material, radius: float = 0.0, bevel: float = 0.0,
                axis: str = "z", segments: int = 3) -> Mesh:
    """A box from ``lo`` to ``hi`` whose edges along ``axis`` are rounded by ``radius`` and
    whose two end faces are chamfered by ``bevel`` (metres)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    k = _AXES[axis]
    u, w = (k + 1) % 3, (k + 2) % 3
    hu, hw = (hi[u] - lo[u]) / 2, (hi[w] - lo[w]) / 2
    z0, z1 = lo[k], hi[k]
    b = float(np.clip(bevel, 0.0, 0.45 * min(hu, hw, (z1 - z0))))
    if b > 1e-6:
        inner = rounded_rect(hu - b, hw - b, radius - b, segments) if radius > b else None
        outer = rounded_rect(hu, hw, radius, segments)
        if inner is None or len(inner) != len(outer):
            inner = outer * np.array([(hu - b) / hu, (hw - b) / hw])
        secs, hs = [inner, outer, outer, inner], [z0, z0 + b, z1 - b, z1]
    else:
        outer = rounded_rect(hu, hw, radius, segments)
        secs, hs = [outer, outer], [z0, z1]
    center = (lo + hi) / 2
    center[k] = 0.0
    return loft(secs, hs, material, axis=axis, center=center)


def cylinder(center, radius: float, length: float, material: Material, axis: str = "z",
             segments: int = 20, radius_v=None) -> Mesh:
    """A capped cylinder (elliptic with ``radius_v``) centred at ``center`` along ``axis``."""
    c = np.asarray(center, float)
    k = _AXES[axis]
    sec = ellipse(radius, radius if radius_v is None else radius_v, segments)
    off = c.copy()
    off[k] = 0.0
    return loft([sec, sec], [c[k] - length / 2, c[k] + length / 2], material, axis=axis, center=off)


def lathe(profile, material: Material, center=(0.0, 0.0, 0.0), axis: str = "z",
          segments: int = 24, scale=(1.0, 1.0), closed: bool = False, materials=None) -> Mesh:
    """A closed surface of revolution: ``profile`` (P, 2) rows (radius, height) revolved about
    ``axis`` through ``center``. An end row with radius 0 becomes a pole; with ``closed`` the
    profile is a loop (a ring, a tube with walls), otherwise both ends must be poles.

    ``scale`` (su, sv) stretches the two radial directions (elliptic lathes: toilet bowls).
    ``materials``: optional one Material per profile segment (P - 1, or P when ``closed``).
    """
    prof = np.asarray(profile, float)
    if not closed and (prof[0, 0] > 1e-9 or prof[-1, 0] > 1e-9):
        raise ValueError("an open lathe profile must start and end on the axis (radius 0)")
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    cu, cv = np.cos(a) * scale[0], np.sin(a) * scale[1]
    verts, ring_of = [], []
    for r, h in prof:
        if r <= 1e-9:
            ring_of.append(("pole", len(verts)))
            verts.append(np.array([[0.0, 0.0, h]]))
        else:
            ring_of.append(("ring", len(verts)))
            verts.append(np.column_stack([r * cu, r * cv, np.full(segments, h)]))
    starts = np.cumsum([0] + [len(x) for x in verts[:-1]])
    i = np.arange(segments)
    j = (i + 1) % segments
    faces, seg_of = [], []
    pairs = list(range(len(prof) - 1)) + ([len(prof) - 1] if closed else [])
    for s in pairs:
        t = (s + 1) % len(prof)
        (ka, _), (kb, _) = ring_of[s], ring_of[t]
        A, B = starts[s], starts[t]
        if ka == "ring" and kb == "ring":
            fs = [np.stack([A + i, A + j, B + j], 1), np.stack([A + i, B + j, B + i], 1)]
        elif ka == "pole" and kb == "ring":
            fs = [np.stack([np.full(segments, A), B + j, B + i], 1)]
        elif ka == "ring" and kb == "pole":
            fs = [np.stack([A + i, A + j, np.full(segments, B)], 1)]
        else:
            continue
        for x in fs:
            faces.append(x)
            seg_of.append(np.full(len(x), s))
    v = np.concatenate(verts)
    f = np.concatenate(faces)
    v = _embed(v, axis) + np.asarray(center, float)
    f = _oriented(v, f)
    if materials is None:
        return solid(v, f, material)
    names, uniq = {}, []
    for mat in materials:
        if mat.name not in names:
            names[mat.name] = len(uniq)
            uniq.append(mat)
    ids = np.array([names[materials[s].name] for s in np.concatenate(seg_of)], np.int32)
    return solid(v, f, material, ids, uniq)


# ---- special shapes ------------------------------------------------------------------------
def slab_with_round_hole(lo, hi, hole_center, hole_radius: float, hole_depth: float,
                         material: Material, hole_material: Material = None, face: str = "-y",
                         segments: int = 32) -> Mesh:
    """A box ``lo``..``hi`` with a round blind hole (a drum) sunk into one face.

    ``face``: the face with the hole, ``-y`` (front, washing machines) or ``+z`` (top, top
    loaders); ``hole_center`` (2,) in that face's coordinates ((x, z) for -y, (x, y) for +z),
    ``hole_depth`` < the box depth along the face normal. ``hole_material`` paints the drum.
    The face is a ring of quads from the rectangle's outline to the circle (one outline point per
    circle point, the four corners included), so the piece stays watertight and connected.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    hole_material = hole_material or material
    # work in a local frame: (u, v) across the face, w along the inward normal from w = 0
    if face == "-y":
        U, V, W, w0, depth = 0, 2, 1, lo[1], hi[1] - lo[1]
        sign = 1.0
    elif face == "+z":
        U, V, W, w0, depth = 0, 1, 2, hi[2], hi[2] - lo[2]
        sign = -1.0
    else:
        raise ValueError("face must be '-y' or '+z'")
    cu, cv = hole_center
    u0, u1, v0, v1 = lo[U], hi[U], lo[V], hi[V]
    r = min(hole_radius, 0.95 * min(cu - u0, u1 - cu, cv - v0, v1 - cv))
    # outline points: rays at equal angles from the hole centre plus the four corners
    ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    corners = np.array([[u1, v0], [u1, v1], [u0, v1], [u0, v0]])
    corner_ang = np.mod(np.arctan2(corners[:, 1] - cv, corners[:, 0] - cu), 2 * np.pi)
    ang = np.sort(np.concatenate([ang, corner_ang]))
    d = np.stack([np.cos(ang), np.sin(ang)], 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tu = np.where(d[:, 0] > 0, (u1 - cu) / d[:, 0], np.where(d[:, 0] < 0, (u0 - cu) / d[:, 0], np.inf))
        tv = np.where(d[:, 1] > 0, (v1 - cv) / d[:, 1], np.where(d[:, 1] < 0, (v0 - cv) / d[:, 1], np.inf))
    t = np.minimum(tu, tv)
    outline = np.array([cu, cv]) + d * t[:, None]
    circle = np.array([cu, cv]) + d * r
    n = len(ang)
    hd = min(hole_depth, 0.95 * depth)

    def lift(p2, w):
        out = np.zeros((len(p2), 3))
        out[:, U], out[:, V], out[:, W] = p2[:, 0], p2[:, 1], w0 + sign * w
        return out

    verts = np.concatenate([lift(outline, 0), lift(outline, depth), lift(circle, 0), lift(circle, hd),
                            lift(np.array([[cu, cv]]), hd), lift(outline.mean(0, keepdims=True), depth)])
    OF, OB, CF, CD, HC, BC = 0, n, 2 * n, 3 * n, 4 * n, 4 * n + 1
    i = np.arange(n)
    j = (i + 1) % n
    ring = [np.stack([OF + i, OF + j, CF + j], 1), np.stack([OF + i, CF + j, CF + i], 1)]
    sides = [np.stack([OF + i, OB + i, OB + j], 1), np.stack([OF + i, OB + j, OF + j], 1)]
    back = [np.stack([np.full(n, BC), OB + j, OB + i], 1)]
    drum = [np.stack([CF + i, CF + j, CD + j], 1), np.stack([CF + i, CD + j, CD + i], 1)]
    bottom = [np.stack([np.full(n, HC), CD + i, CD + j], 1)]
    f_body = np.concatenate(ring + sides + back)
    f_drum = np.concatenate(drum + bottom)
    f = np.concatenate([f_body, f_drum])
    ids = np.concatenate([np.zeros(len(f_body), np.int32), np.ones(len(f_drum), np.int32)])
    # make winding consistent: orient the whole closed piece outward, then keep material ids
    t_ = verts[f]
    vol = np.einsum("ij,ij->i", t_[:, 0], np.cross(t_[:, 1], t_[:, 2])).sum()
    if vol < 0:
        f = f[:, ::-1].copy()
    mats = [material] if hole_material.name == material.name else [material, hole_material]
    if len(mats) == 1:
        ids[:] = 0
    return Mesh(verts, f, ids, mats)


def tube(path, radius: float, material: Material, segments: int = 12) -> Mesh:
    """A capped tube of ``radius`` swept along the polyline ``path`` (P, 3), P >= 2.

    Cross-sections use parallel-transported frames, so bends do not twist; the ends are flat caps.
    """
    p = np.asarray(path, float)
    tang = np.gradient(p, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(tang[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    nrm = np.cross(tang[0], ref)
    nrm /= np.linalg.norm(nrm)
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    rings = []
    for k in range(len(p)):
        if k:
            nrm = nrm - tang[k] * (nrm @ tang[k])
            nrm /= np.linalg.norm(nrm)
        bin_ = np.cross(tang[k], nrm)
        rings.append(p[k] + radius * (np.cos(a)[:, None] * nrm + np.sin(a)[:, None] * bin_))
    n, m = segments, len(p)
    v = np.concatenate(rings + [p[:1], p[-1:]])
    i = np.arange(n)
    j = (i + 1) % n
    faces = []
    for s in range(m - 1):
        A, B = s * n, (s + 1) * n
        faces += [np.stack([A + i, A + j, B + j], 1), np.stack([A + i, B + j, B + i], 1)]
    faces += [np.stack([np.full(n, m * n), j, i], 1), np.stack([np.full(n, m * n + 1), (m - 1) * n + i,
                                                                (m - 1) * n + j], 1)]
    f = np.concatenate(faces)
    return solid(v, _oriented(v, f), material)
