"""Which points have another point set within a distance: a ball query, numpy only.

:func:`within` answers, for each of N points, whether any of M others lies strictly closer than
a radius: what a k-d tree's nearest-neighbour query with a distance bound answers, without one.
The others are hashed into cubic cells as wide as the radius, so a point only measures the
others in its own cell and the 26 around it; the candidate pairs are built for many points at
once (searchsorted over the sorted cell keys) and measured in chunks, so memory stays bounded
however dense the points lie. Distances are squared Euclidean, summed over x, y, z in that order,
and compared with the squared radius, as ``scipy.spatial.cKDTree.query(...,
distance_upper_bound=radius)`` does: the same points come out, boundary cases included.
"""
from __future__ import annotations

import numpy as np

__all__ = ["within"]

PAIRS_PER_CHUNK = 1 << 20   # candidate pairs measured at once (a few tens of MB of temporaries)
DENSE_CELLS = 1 << 21       # up to this many cells, a table per cell; beyond, a sorted search
_OFFSETS = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"), -1).reshape(-1, 3)


def within(points, others, radius: float) -> np.ndarray:
    """(N,) bool: some point of ``others`` (M, 3) lies strictly closer than ``radius`` to each of
    ``points`` (N, 3); same units for all three. All False when ``others`` is empty or
    ``radius`` is not positive."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(others, dtype=np.float64).reshape(-1, 3)
    found = np.zeros(len(p), bool)
    radius = float(radius)
    if len(p) == 0 or len(q) == 0 or not radius > 0.0:
        return found
    # The boxes and cells below only choose which pairs to measure; a hair wider than the radius,
    # so that rounding in them can never drop a pair the exact comparison would keep.
    reach = radius * (1.0 + 1e-9)
    # Only the points near the others' box can have a neighbour, and only the others near the
    # points' box can be one: a part touching its body along one side measures few of either.
    lo, hi = q.min(0) - reach, q.max(0) + reach
    cand = np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1))
    if len(cand) == 0:
        return found
    pc = p[cand]
    q = q[np.all((q >= pc.min(0) - reach) & (q <= pc.max(0) + reach), axis=1)]
    if len(q) == 0:
        return found
    origin = q.min(0)
    # cell indices from 2, so that a point's cell (from 1: the point lies within ``reach`` of the
    # others' box) and its neighbours (from 0) all have keys in the box of ``span`` cells
    cq = np.floor((q - origin) / reach).astype(np.int64) + 2
    cp = np.maximum(np.floor((pc - origin) / reach).astype(np.int64) + 2, 1)
    span = np.maximum(cq.max(0), cp.max(0)) + 2
    if np.prod(span.astype(np.float64)) >= 2.0 ** 62:
        # too many cells for one int64 key (points a million radii apart along each axis): every pair
        return _within_pairs(pc, q, radius, found, cand)
    own = _keys(cq, span)
    order = np.argsort(own, kind="stable")
    # (C, 27) keys of each point's cell and its neighbours, and where their others lie in ``order``
    keys = _keys(cp, span)[:, None] + _keys(_OFFSETS, span)[None]
    cells = int(np.prod(span))
    if cells <= DENSE_CELLS:
        per_cell = np.bincount(own, minlength=cells)
        count = per_cell[keys]
        start = (np.cumsum(per_cell) - per_cell)[keys]
    else:   # sparse cells: look the keys up in the sorted ones
        sorted_keys = own[order]
        start = np.searchsorted(sorted_keys, keys, "left")
        count = np.searchsorted(sorted_keys, keys, "right") - start
    per_point = count.sum(1)
    r2 = radius * radius
    # chunks of whole points, each with PAIRS_PER_CHUNK pairs at most plus those of its first point
    cum = np.cumsum(per_point)
    bounds = np.unique(np.searchsorted(cum, np.arange(PAIRS_PER_CHUNK, cum[-1], PAIRS_PER_CHUNK), "right"))
    for a, b in zip(np.r_[0, bounds], np.r_[bounds, len(cp)], strict=True):
        n = count[a:b].reshape(-1)
        total = int(n.sum())
        if total == 0:
            continue
        owner = np.repeat(np.repeat(np.arange(a, b), _OFFSETS.shape[0]), n)
        first = np.repeat(start[a:b].reshape(-1), n)
        step = np.arange(total) - np.repeat(np.cumsum(n) - n, n)
        other = order[first + step]
        d = pc[owner] - q[other]
        hit = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2] < r2
        found[cand[owner[hit]]] = True
    return found


def _keys(cells: np.ndarray, span: np.ndarray) -> np.ndarray:
    """(...,) int64 key of each (..., 3) cell index in a box of ``span`` cells."""
    return (cells[..., 0] * span[1] + cells[..., 1]) * span[2] + cells[..., 2]


def _within_pairs(p: np.ndarray, q: np.ndarray, radius: float, found: np.ndarray, index: np.ndarray) -> np.ndarray:
    """:func:`within` by measuring every pair, a chunk of ``p`` at a time; marks ``found[index]``."""
    r2 = radius * radius
    rows = max(1, PAIRS_PER_CHUNK // len(q))
    for a in range(0, len(p), rows):
        d = p[a:a + rows, None, :] - q[None]
        hit = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2] < r2).any(1)
        found[index[a:a + rows][hit]] = True
    return found
