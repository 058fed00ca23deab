"""Triangles rasterized with a z-buffer in numpy: the label image of a camera view.

    labels, depth = rasterize_labels(triangles, triangle_labels, pose, size)

A pixel takes the label of the nearest triangle that covers one of its sample points: with
``subsamples`` = 1 the pixel's centre (``(x + 0.5, y + 0.5)``, the convention of
:meth:`CameraPose.project`), with ``subsamples`` = k a k x k grid inside it, so a surface that
covers part of the pixel in front of another still shows there. Depth is interpolated
perspective-correctly (``1 / depth`` is linear in the image). Vectorised over triangles: each
triangle's rows are cut to the span it covers, so the work follows the covered sample points,
not the triangle count or its bounding box. No anti-aliasing and no lighting: a pixel is one
triangle's or background. numpy only, so Blender's own Python can run it while rendering.
"""
from __future__ import annotations

import numpy as np

from .camera import CameraPose
from .pseudo_parts import weld_vertices

__all__ = ["closed_and_outward", "nearest_samples", "rasterize_labels"]

# Covered sample points handled per pass: bounds the memory of a view of large triangles.
_CHUNK = 1 << 21


def rasterize_labels(triangles, labels, pose: CameraPose, size: int, background: int = 0,
                     subsamples: int = 1, cull=None):
    """``triangles`` (T, 3, 3) object-frame vertices, ``labels`` (T,) uint8 ->
    ((size, size) uint8 label of the nearest covering triangle, ``background`` elsewhere;
    (size, size) float64 its depth, inf elsewhere). Triangles behind the camera are dropped.
    ``cull`` (T,) bool: triangles of closed, outward-wound surfaces (:func:`closed_and_outward`),
    dropped when they face away from the camera: seen from outside, such a triangle is always
    behind the surface's own front, so the labels stay the same and half the samples go."""
    k = int(subsamples)
    size = int(size)
    grid = size * k
    tris = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    labels = np.asarray(labels).reshape(-1)
    uv, depth = pose.project(tris.reshape(-1, 3), size, size)
    uv, depth = uv.reshape(-1, 3, 2) * k, depth.reshape(-1, 3)  # in sample-grid units
    keep = np.isfinite(uv).all(axis=(1, 2)) & (depth > 0).all(1)
    uv, depth, labels = uv[keep], depth[keep], labels[keep]
    # 1 / depth as a plane a x + b y + c over each triangle (zero image area: seen edge-on, dropped).
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    live = np.abs(area) > 1e-12
    if cull is not None:
        # Counter-clockwise (outward) triangles facing the camera have a negative signed area
        # in image coordinates (y down).
        live &= ~(np.asarray(cull, bool).reshape(-1)[keep] & (area > 0))
    uv, depth, labels, e1, e2, area = uv[live], depth[live], labels[live], e1[live], e2[live], area[live]
    inv = 1.0 / depth
    d1, d2 = inv[:, 1] - inv[:, 0], inv[:, 2] - inv[:, 0]
    plane_a = (d1 * e2[:, 1] - d2 * e1[:, 1]) / area
    plane_b = (d2 * e1[:, 0] - d1 * e2[:, 0]) / area
    plane_c = inv[:, 0] - plane_a * uv[:, 0, 0] - plane_b * uv[:, 0, 1]
    # Rows of sample centres each triangle spans, clipped to the grid.
    y0 = np.clip(np.ceil(uv[..., 1].min(1) - 0.5), 0, grid).astype(np.int64)
    y1 = np.clip(np.floor(uv[..., 1].max(1) - 0.5), -1, grid - 1).astype(np.int64)
    rows = np.maximum(y1 - y0 + 1, 0)
    best_depth = np.full(grid * grid, np.inf)
    best_label = np.full(grid * grid, background, dtype=np.uint8)
    span = np.ceil(uv[..., 0].max(1) - uv[..., 0].min(1)).astype(np.int64) + 1
    ends = np.cumsum(rows * span)  # a bound of each triangle's points, for the passes
    start = 0
    while start < len(rows):
        base = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, base + _CHUNK, side="right")), start + 1)
        part = slice(start, stop)
        _rasterize_rows(uv[part], labels[part], plane_a[part], plane_b[part], plane_c[part], y0[part],
                        rows[part], grid, best_depth, best_label)
        start = stop
    return nearest_samples(best_label.reshape(grid, grid), best_depth.reshape(grid, grid), k)


def nearest_samples(labels, depth, k: int):
    """(size, size) label and depth of each pixel's nearest sample, of (size k, size k) sample
    maps: the first of equals in row-major order within the pixel (an argmin over its k x k
    samples), taken over strided views instead of a transposed copy."""
    if k == 1:
        return labels, depth
    depth_out, label_out = depth[::k, ::k].copy(), labels[::k, ::k].copy()
    for sy in range(k):
        for sx in range(k):
            if sy or sx:
                d = depth[sy::k, sx::k]
                nearer = d < depth_out
                depth_out[nearer] = d[nearer]
                label_out[nearer] = labels[sy::k, sx::k][nearer]
    return label_out, depth_out


def _rasterize_rows(uv, labels, plane_a, plane_b, plane_c, y0, rows, grid, best_depth, best_label) -> None:
    """One pass: every (triangle, row) pair, the span of sample centres it covers, then the
    points of the spans z-buffered into ``best_depth`` / ``best_label`` (flat, grid x grid)."""
    n_pairs = int(rows.sum())
    if n_pairs == 0:
        return
    tri = np.repeat(np.arange(len(rows)), rows)
    y = y0[tri] + (np.arange(n_pairs) - np.repeat(np.cumsum(rows) - rows, rows))
    cy = y + 0.5
    # With the corners ordered by height (top, middle, bottom), a row crosses the long edge
    # top-bottom and one short edge: top-middle above the middle corner, middle-bottom below it.
    order = np.argsort(uv[:, :, 1], axis=1)
    corner = np.take_along_axis(uv, order[:, :, None], axis=1)   # (T, 3, 2) top, middle, bottom
    (tx, ty), (mx, my), (bx, by) = corner[:, 0].T, corner[:, 1].T, corner[:, 2].T

    def slope(x_a, y_a, x_b, y_b):
        dy = y_b - y_a
        return np.divide(x_b - x_a, dy, out=np.zeros_like(dy), where=dy > 0)
    long_slope, upper_slope, lower_slope = slope(tx, ty, bx, by), slope(tx, ty, mx, my), slope(mx, my, bx, by)
    x_long = tx[tri] + (cy - ty[tri]) * long_slope[tri]
    upper = cy < my[tri]
    x_short = np.where(upper, tx[tri] + (cy - ty[tri]) * upper_slope[tri],
                       mx[tri] + (cy - my[tri]) * lower_slope[tri])
    lo, hi = np.minimum(x_long, x_short), np.maximum(x_long, x_short)
    x0 = np.clip(np.ceil(lo - 0.5 - 1e-9), 0, grid).astype(np.int64)
    x1 = np.clip(np.floor(hi - 0.5 + 1e-9), -1, grid - 1).astype(np.int64)
    width = np.maximum(x1 - x0 + 1, 0)
    total = int(width.sum())
    if total == 0:
        return
    # Every covered sample k of the pass lies on pair p at x = x0[p] + (k - first[p]): its pixel
    # and its 1 / depth are a per-pair base plus a per-pair step times k, so a sample costs two
    # repeats and a few adds. The key orders the samples by pixel, nearest (largest 1 / depth)
    # first: the pixel in the high 32 bits, the complement of 1 / depth's float32 bits (ordered
    # as integers for positive floats) in the low ones.
    first = np.cumsum(width) - width
    cx = x0 + 0.5
    step = plane_a[tri]
    inv_start = step * cx + plane_b[tri] * cy + plane_c[tri]
    k = np.arange(total)
    pixel = np.repeat(y * grid + x0 - first, width) + k
    inv = np.repeat(inv_start - step * first, width) + np.repeat(step, width) * k
    bits = inv.astype(np.float32).view(np.uint32)
    key = (pixel.astype(np.uint64) << np.uint64(32)) | (np.uint32(0xFFFFFFFF) - bits).astype(np.uint64)
    order = np.argsort(key)
    sorted_pixel = pixel[order]
    head = np.ones(total, bool)
    head[1:] = sorted_pixel[1:] != sorted_pixel[:-1]
    winner = order[head]
    # The winners' depth exactly, from their pair (the base-plus-step form above is for ordering).
    pair = np.repeat(np.arange(n_pairs), width)[winner]
    z = 1.0 / (inv_start[pair] + step[pair] * (winner - first[pair]))
    pixel = sorted_pixel[head]
    nearer = z < best_depth[pixel]
    best_depth[pixel[nearer]] = z[nearer]
    best_label[pixel[nearer]] = labels[tri[pair[nearer]]]


def closed_and_outward(vertices, faces, tolerance: float = 1e-7) -> bool:
    """Whether the triangles ``faces`` (F, 3) over ``vertices`` (V, 3) close up consistently:
    with vertices welded by position (``tolerance`` relative to the bounding box), every
    directed edge a->b is matched by one b->a. Such a surface has an inside; it is wound
    outward when its signed volume is positive."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not len(f):
        return False
    span = float(np.ptp(v, axis=0).max()) or 1.0
    w = weld_vertices(v, span * tolerance)[f]
    a = np.concatenate([w[:, 0], w[:, 1], w[:, 2]])
    b = np.concatenate([w[:, 1], w[:, 2], w[:, 0]])
    keep = a != b
    a, b = a[keep], b[keep]
    n = int(w.max()) + 1
    forward = np.sort(a * n + b)
    backward = np.sort(b * n + a)
    if len(forward) != len(backward) or not np.array_equal(forward, backward):
        return False
    t = v[f]
    volume = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0
    return bool(volume > 0)
