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

__all__ = ["rasterize_labels"]

# Covered sample points handled per pass: bounds the memory of a view of large triangles.
_CHUNK = 1 << 21


def rasterize_labels(triangles, labels, pose: CameraPose, size: int, background: int = 0,
                     subsamples: int = 1):
    """``triangles`` (T, 3, 3) object-frame vertices, ``labels`` (T,) uint8 ->
    ((size, size) uint8 label of the nearest covering triangle, ``background`` elsewhere;
    (size, size) float64 its depth, inf elsewhere). Triangles behind the camera are dropped."""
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
    if k > 1:  # each pixel: its nearest sample
        sub_depth = best_depth.reshape(size, k, size, k).transpose(0, 2, 1, 3).reshape(size, size, k * k)
        sub_label = best_label.reshape(size, k, size, k).transpose(0, 2, 1, 3).reshape(size, size, k * k)
        nearest = np.argmin(sub_depth, axis=2)[..., None]
        return (np.take_along_axis(sub_label, nearest, 2)[..., 0],
                np.take_along_axis(sub_depth, nearest, 2)[..., 0])
    return best_label.reshape(size, size), best_depth.reshape(size, size)


def _rasterize_rows(uv, labels, plane_a, plane_b, plane_c, y0, rows, grid, best_depth, best_label) -> None:
    """One pass: every (triangle, row) pair, the span of sample centres it covers, then the
    points of the spans z-buffered into ``best_depth`` / ``best_label`` (flat, grid x grid)."""
    n_pairs = int(rows.sum())
    if n_pairs == 0:
        return
    tri = np.repeat(np.arange(len(rows)), rows)
    y = y0[tri] + (np.arange(n_pairs) - np.repeat(np.cumsum(rows) - rows, rows))
    cy = y + 0.5
    # The row's line crosses the triangle between its two crossings of the edges (the third
    # edge either misses the row or meets it at a vertex, which the other two share).
    lo, hi = np.full(n_pairs, np.inf), np.full(n_pairs, -np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        p, q = uv[tri, i], uv[tri, j]
        dy = q[:, 1] - p[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (cy - p[:, 1]) / dy
        hit = (dy != 0) & (t >= -1e-9) & (t <= 1 + 1e-9)
        x = p[:, 0] + np.clip(t, 0.0, 1.0) * (q[:, 0] - p[:, 0])
        lo = np.where(hit, np.minimum(lo, x), lo)
        hi = np.where(hit, np.maximum(hi, x), hi)
    x0 = np.clip(np.ceil(lo - 0.5 - 1e-9), 0, grid).astype(np.int64)
    x1 = np.clip(np.floor(hi - 0.5 + 1e-9), -1, grid - 1).astype(np.int64)
    width = np.where(np.isfinite(lo), np.maximum(x1 - x0 + 1, 0), 0)
    total = int(width.sum())
    if total == 0:
        return
    pair = np.repeat(np.arange(n_pairs), width)
    x = x0[pair] + (np.arange(total) - np.repeat(np.cumsum(width) - width, width))
    y, tri = y[pair], tri[pair]
    z = 1.0 / (plane_a[tri] * (x + 0.5) + plane_b[tri] * (y + 0.5) + plane_c[tri])
    pixel = y * grid + x
    # By pixel, nearest first, in one sort: the pixel in the high bits, the depth's float32 bits
    # (ordered as integers for positive floats) in the low ones.
    key = (pixel.astype(np.uint64) << np.uint64(32)) | z.astype(np.float32).view(np.uint32).astype(np.uint64)
    order = np.argsort(key)
    pixel, z, tri = pixel[order], z[order], tri[order]
    head = np.ones(len(pixel), bool)
    head[1:] = pixel[1:] != pixel[:-1]
    pixel, z, tri = pixel[head], z[head], tri[head]
    nearer = z < best_depth[pixel]
    best_depth[pixel[nearer]] = z[nearer]
    best_label[pixel[nearer]] = labels[tri[nearer]]
