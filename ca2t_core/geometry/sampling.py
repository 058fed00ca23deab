"""Area-weighted surface sampling of triangle meshes, with per-point face, part and link labels.

All functions take an ``np.random.Generator`` and are deterministic given it. Points are uniform
over the surface: a face is drawn with probability proportional to its area, then a point is
drawn uniformly inside it (square-root barycentric mapping). Units are those of the vertices.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["face_areas", "sample_labeled", "sample_object", "sample_per_part", "sample_surface"]


def face_areas(vertices, faces) -> np.ndarray:
    """(F,) float64 triangle areas. The cross product is written out per component: the same
    products and sums as ``np.linalg.norm(np.cross(...), axis=1)`` (bit for bit), several times
    faster on a million faces."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        return np.zeros(0)
    # One coordinate at a time (contiguous columns gather twice as fast as rows of three).
    vx, vy, vz = (np.ascontiguousarray(v[:, k]) for k in range(3))
    f0, f1, f2 = (np.ascontiguousarray(f[:, k]) for k in range(3))
    ax, ay, az = vx[f0], vy[f0], vz[f0]
    abx, aby, abz = vx[f1] - ax, vy[f1] - ay, vz[f1] - az
    acx, acy, acz = vx[f2] - ax, vy[f2] - ay, vz[f2] - az
    x = aby * acz - abz * acy
    y = abz * acx - abx * acz
    z = abx * acy - aby * acx
    return 0.5 * np.sqrt(x * x + y * y + z * z)


def _areas_of(v: np.ndarray, f: np.ndarray, areas) -> np.ndarray:
    """``areas`` (F,) when the caller computed them (``face_areas``), else computed here."""
    if areas is None:
        return face_areas(v, f)
    areas = np.asarray(areas, dtype=np.float64).reshape(-1)
    if len(areas) != len(f):
        raise InputError(f"{len(areas)} face areas for {len(f)} faces")
    return areas


def _points_in_faces(v: np.ndarray, f: np.ndarray, face_index: np.ndarray, rng) -> np.ndarray:
    r1 = np.sqrt(rng.random(len(face_index)))
    r2 = rng.random(len(face_index))
    tri = f[face_index]
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    return ((1.0 - r1)[:, None] * a + (r1 * (1.0 - r2))[:, None] * b + (r1 * r2)[:, None] * c)


def _check_mesh(vertices, faces):
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        raise InputError("the mesh has no faces; give a mesh with at least one triangle")
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(f"mesh faces index vertices 0..{f.max()} but there are only {len(v)} vertices")
    return v, f


def sample_surface(vertices, faces, count: int, rng: np.random.Generator, areas=None):
    """``count`` points uniform over the surface.

    ``vertices`` (V, 3), ``faces`` (F, 3) int; ``areas`` (F,) their :func:`face_areas` when
    known (a million-face mesh is sampled several times). Returns ``points`` (count, 3) float64 and
    ``face_index`` (count,) int64. A mesh whose faces all have zero area (degenerate) is sampled
    at its face corners instead, with faces drawn uniformly. Raises InputError for a mesh
    without faces.
    """
    v, f = _check_mesh(vertices, faces)
    count = int(count)
    if count <= 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    areas = _areas_of(v, f, areas)
    total = areas.sum()
    if not total > 0:
        face_index = rng.integers(0, len(f), count).astype(np.int64)
        return _points_in_faces(v, f, face_index, rng), face_index
    cdf = np.cumsum(areas)
    face_index = np.searchsorted(cdf, rng.random(count) * cdf[-1], side="right").astype(np.int64)
    # a draw of exactly cdf[-1] (float rounding) would fall past the end
    np.minimum(face_index, len(f) - 1, out=face_index)
    return _points_in_faces(v, f, face_index, rng), face_index


def sample_labeled(vertices, faces, face_labels, count: int, rng: np.random.Generator, areas=None):
    """``count`` surface points with the label of the face each lies on.

    ``face_labels`` (F,) any integer dtype. Returns ``points`` (count, 3) float64 and ``labels``
    (count,) with the dtype of ``face_labels``.
    """
    labels = np.asarray(face_labels)
    if len(labels) != len(np.asarray(faces).reshape(-1, 3)):
        raise InputError(f"{len(labels)} face labels for {len(np.asarray(faces).reshape(-1, 3))} faces")
    points, face_index = sample_surface(vertices, faces, count, rng, areas)
    return points, labels[face_index]


def sample_per_part(vertices, faces, face_parts, per_part: int = 100, rng: np.random.Generator = None,
                    areas=None):
    """``per_part`` points on each part: (P, per_part, 3) float64, row p for part id p.

    ``face_parts`` (F,) int part ids 0..P-1 (e.g. from ``pseudo_parts``). A part whose faces have
    zero total area is sampled at its face corners; a part id without faces (a gap in 0..P-1)
    gets the centroid of the whole mesh repeated, so the output always has P rows.
    """
    if rng is None:
        raise ValueError("sample_per_part needs an rng (np.random.default_rng(seed))")
    v, f = _check_mesh(vertices, faces)
    parts = np.asarray(face_parts, dtype=np.int64).reshape(-1)
    if len(parts) != len(f):
        raise InputError(f"{len(parts)} face part ids for {len(f)} faces")
    if parts.min() < 0:
        raise InputError("part ids must be non-negative (0..P-1)")
    n_parts = int(parts.max()) + 1
    per_part = int(per_part)
    areas = _areas_of(v, f, areas)
    out = np.empty((n_parts, per_part, 3))
    # One global draw: for each part, faces ordered by part, area-cumulated within the part.
    order = np.argsort(parts, kind="stable")
    p_sorted, a_sorted = parts[order], areas[order]
    starts = np.searchsorted(p_sorted, np.arange(n_parts), side="left")
    ends = np.searchsorted(p_sorted, np.arange(n_parts), side="right")
    part_area = np.bincount(parts, weights=areas, minlength=n_parts)
    cum = np.cumsum(a_sorted)
    base = np.concatenate([[0.0], cum])[starts]
    u = rng.random((n_parts, per_part))
    target = base[:, None] + u * part_area[:, None]
    idx = np.searchsorted(cum, target, side="right")
    idx = np.clip(idx, starts[:, None], np.maximum(ends - 1, starts)[:, None])
    # zero-area parts: pick faces uniformly within the part instead
    flat = part_area <= 0
    if np.any(flat):
        n_faces = np.maximum(ends - starts, 1)
        uniform = starts[:, None] + np.floor(u * n_faces[:, None]).astype(np.int64)
        idx[flat] = np.minimum(uniform[flat], np.maximum(ends - 1, 0)[flat][:, None])
    face_index = order[np.clip(idx, 0, len(f) - 1)].reshape(-1)
    out[:] = _points_in_faces(v, f, face_index, rng).reshape(n_parts, per_part, 3)
    empty = ends == starts
    if np.any(empty):
        out[empty] = v[f].reshape(-1, 3).mean(0)
    return out


def sample_object(obj, count: int, rng: np.random.Generator, motions=None):
    """``count`` points over all links of an ``ArticulatedObject``, area-weighted over the whole
    object, with the index of each point's link in ``obj.links``.

    ``motions``: as for ``ArticulatedObject.mesh`` (link name -> MotionParams applied to its
    subtree), None for the rest state. Returns ``points`` (count, 3) float64 in the object's raw
    canonical frame and ``link_index`` (count,) int64.
    """
    matrices = {link.name: np.eye(4) for link in obj.links}
    for name, motion in (motions or {}).items():
        m = motion.matrix()
        for n in obj.subtree(name):
            matrices[n] = m @ matrices[n]
    verts, faces, labels, offset = [], [], [], 0
    for i, link in enumerate(obj.links):
        mesh = link.mesh
        if len(mesh.faces) == 0:
            continue
        m = matrices[link.name]
        verts.append(np.asarray(mesh.vertices, dtype=np.float64) @ m[:3, :3].T + m[:3, 3])
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        labels.append(np.full(len(mesh.faces), i, np.int64))
        offset += len(mesh.vertices)
    if not faces:
        raise InputError(f"object {obj.name!r} has no faces in any link")
    return sample_labeled(np.concatenate(verts), np.concatenate(faces), np.concatenate(labels), count, rng)
