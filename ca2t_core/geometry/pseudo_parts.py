"""Pseudo-parts (paper Sec. 3.3): candidate moving parts of an unsegmented rest-state mesh.

A pseudo-part is a connected component of faces that share a vertex. Mesh files split vertices
at UV seams and normal breaks (OBJ and glTF imports do), so vertices at the same position
(within ``weld_tolerance`` times the bounding-box diagonal) count as one vertex first. Components
smaller than ``min_area_share`` of the total surface area (screws, handles' caps, loose
triangles) are merged into the nearest larger component: the one whose bounding box is closest
to the small component's area-weighted centroid (ties, e.g. a centroid inside several boxes,
go to the nearest centroid).

Part ids are ordered by descending area (ties: the part holding the lower face index first), so
part 0 is the largest. A mesh that is one piece comes back as all zeros; the predictor then has
a single candidate and falls back to splitting individual faces by their points' movable score.

Components are found with a vectorised union-find (root hooking plus pointer jumping over the
edge list), numpy only.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from .sampling import face_areas

__all__ = ["connected_labels", "pseudo_parts", "renumbered", "weld_vertices"]


def weld_vertices(vertices, tolerance: float) -> np.ndarray:
    """(V,) int64 id per vertex, equal for vertices on the same ``tolerance``-sized grid cell.

    Positions are rounded to a grid of spacing ``tolerance`` (absolute units); two vertices
    closer than that but on either side of a cell boundary stay apart, which only matters for
    tolerances near the mesh's own feature size.
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if len(v) == 0:
        return np.zeros(0, np.int64)
    lo = _column_min(v)
    q = np.rint((v - lo) / tolerance).astype(np.int64)
    span = _column_max(q) + 1
    if np.prod(span.astype(np.float64)) < 2.0 ** 62:
        # one int64 key per vertex: much faster than np.unique(axis=0)
        key = (q[:, 0] * span[1] + q[:, 1]) * span[2] + q[:, 2]
        _, inverse = np.unique(key, return_inverse=True)
    else:
        _, inverse = np.unique(q, axis=0, return_inverse=True)
    return inverse.reshape(-1).astype(np.int64)


def _column_min(x: np.ndarray) -> np.ndarray:
    # per-column reductions are several times faster than x.min(0) on (N, 3) arrays
    return np.array([x[:, k].min() for k in range(x.shape[1])])


def _column_max(x: np.ndarray) -> np.ndarray:
    return np.array([x[:, k].max() for k in range(x.shape[1])])


def connected_labels(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) int64 component label per node of the undirected graph with edges ``a[i]-b[i]``;
    each label is the smallest node index of its component."""
    parent = np.arange(n, dtype=np.int64)
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    # Every node starts as its own root, so the first round hooks the edges' own ends. A root
    # is only ever hooked under a smaller one, so no cycle can form and each component ends at
    # its smallest node, whatever order the hooks took.
    ra, rb = a, b
    while len(a):
        np.minimum.at(parent, np.maximum(ra, rb), np.minimum(ra, rb))
        while True:  # pointer jumping until every node points at its root
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
        ra, rb = parent[a], parent[b]
        open_ = np.flatnonzero(ra != rb)
        if not len(open_):
            break
        a, b, ra, rb = a[open_], b[open_], ra[open_], rb[open_]
    return parent


def _box_distance(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(S, L) distance from points (S, 3) to boxes (L, 3)-(L, 3); 0 inside."""
    d = np.maximum(lo[None] - points[:, None], 0.0) + np.maximum(points[:, None] - hi[None], 0.0)
    return np.linalg.norm(d, axis=2)


def renumbered(ids: np.ndarray, n: int, dtype=np.int64):
    """(the distinct values of ``ids`` (int, any shape, values in 0..n-1) in increasing order,
    each id's position among them, as ``dtype``): ``np.unique(ids, return_inverse=True)`` in
    linear time, by a mask and a count instead of a sort."""
    present = np.zeros(n, bool)
    present[ids] = True
    rank = np.cumsum(present, dtype=dtype)
    rank -= 1
    return np.flatnonzero(present), rank[ids]


def pseudo_parts(vertices, faces, min_area_share: float = 0.002,
                 weld_tolerance: float = 1e-6, areas=None) -> np.ndarray:
    """Pseudo-part id per face: (F,) int64 with ids 0..P-1, part 0 the largest by area.

    ``vertices`` (V, 3) in any unit, ``faces`` (F, 3) int. ``min_area_share``: components below
    this share of the total area are merged into the nearest larger one (0 keeps all).
    ``weld_tolerance``: vertex welding distance relative to the bounding-box diagonal.
    ``areas`` (F,): the faces' areas when the caller has them (``sampling.face_areas``).
    Raises InputError for a mesh without faces or with out-of-range indices.
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        raise InputError("the mesh has no faces: pseudo-parts need a triangle mesh "
                         "(select a mesh object with faces)")
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(f"mesh faces index vertices up to {f.max()} but there are only {len(v)} vertices")
    if not np.isfinite(v.sum()):
        raise InputError("the mesh has non-finite vertex coordinates (NaN or inf); clean it up first")

    diag = float(np.linalg.norm(_column_max(v) - _column_min(v)))
    weld = weld_vertices(v, weld_tolerance * diag) if diag > 0 else np.zeros(len(v), np.int64)
    fw = weld[f]
    n_nodes = int(weld.max()) + 1
    label = connected_labels(n_nodes, np.concatenate([fw[:, 0], fw[:, 1]]),
                             np.concatenate([fw[:, 1], fw[:, 2]]))
    comp = renumbered(label[fw[:, 0]], n_nodes)[1].astype(np.int64)
    n_comp = int(comp.max()) + 1
    if n_comp == 1:
        return np.zeros(len(f), np.int64)

    areas = face_areas(v, f) if areas is None else np.asarray(areas, dtype=np.float64).reshape(-1)
    if len(areas) != len(f):
        raise InputError(f"{len(areas)} face areas for {len(f)} faces")
    comp_area = np.bincount(comp, weights=areas, minlength=n_comp)
    total = comp_area.sum()
    small = comp_area < min_area_share * total
    if small.all():
        small[np.argmax(comp_area)] = False  # something has to stay
    if small.any():
        comp = renumbered(_merge_small(v, f, areas, comp, n_comp, small), n_comp)[1].astype(np.int64)
        n_comp = int(comp.max()) + 1
        comp_area = np.bincount(comp, weights=areas, minlength=n_comp)

    # deterministic order: descending area, then first face
    first_face = np.full(n_comp, len(f), np.int64)
    np.minimum.at(first_face, comp, np.arange(len(f), dtype=np.int64))
    order = np.lexsort((first_face, -comp_area))
    rank = np.empty(n_comp, np.int64)
    rank[order] = np.arange(n_comp)
    return rank[comp]


def _merge_small(v, f, areas, comp, n_comp, small) -> np.ndarray:
    """``comp`` with every small component relabelled to its nearest large component."""
    centers = v[f].mean(1)                                   # (F, 3) face centroids
    w = areas + 1e-300                                       # zero-area components still count
    cw = np.stack([np.bincount(comp, weights=w * centers[:, k], minlength=n_comp) for k in range(3)], 1)
    centroid = cw / np.bincount(comp, weights=w, minlength=n_comp)[:, None]
    corners = v[f].reshape(-1, 3)
    corner_comp = np.repeat(comp, 3)
    lo = np.full((n_comp, 3), np.inf)
    hi = np.full((n_comp, 3), -np.inf)
    for k in range(3):
        np.minimum.at(lo[:, k], corner_comp, corners[:, k])
        np.maximum.at(hi[:, k], corner_comp, corners[:, k])
    eps = 1e-9 * float(np.linalg.norm(_column_max(v) - _column_min(v)))
    large_ids = np.flatnonzero(~small)
    small_ids = np.flatnonzero(small)
    target = np.empty(n_comp, np.int64)
    target[large_ids] = large_ids
    chunk = max(1, 4_000_000 // max(len(large_ids), 1))
    for s in range(0, len(small_ids), chunk):
        ids = small_ids[s:s + chunk]
        box = _box_distance(centroid[ids], lo[large_ids], hi[large_ids])
        cen = np.linalg.norm(centroid[ids][:, None] - centroid[large_ids][None], axis=2)
        # box distance first; the centroid distance only breaks ties (centroid inside boxes)
        near = box <= box.min(1, keepdims=True) + eps
        target[ids] = large_ids[np.argmin(np.where(near, cen, np.inf), axis=1)]
    return target[comp]
