"""A hypothesis drawn at its camera: what the joint critic compares with the photo.

One hypothesis is a set of moving points, a joint and its magnitude, seen by a camera. The
critic (``ca2t_core.model.critic``) reads the photo stacked with these maps of the hypothesis,
all at :data:`VIEW_SIZE` px in the coordinates of the square network input image:

    0 moving    the moving part, visible, where the hypothesis puts it
    1 static    the rest of the object, visible
    2 depth     nearness of the visible surface: 1 + (camera distance - depth), 0 off the object
    3 rest      the moving part, visible, at rest (where it was: the photo shows the opening there)

Photo and drawings are cropped to one square :class:`Window` around the object as the camera
sees it at rest (:func:`object_window`, a margin around its projected box): the critic sees
the object at about the same size whether the photo frames it tightly or from afar, and a
window is the photo's, shared by every hypothesis of it.

Drawn by point splatting with a z-buffer through :meth:`CameraPose.project` (the frame and
in-plane sign of the dataset), as ``render_compare`` draws its masks; no Blender. About 0.5 ms
per hypothesis at 64 px for 4096 points.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.camera import CameraPose
from ..geometry.motion import MotionParams, apply_motion
from .render_compare import splat_labels

__all__ = ["VIEW_SIZE", "VIEW_CHANNELS", "Window", "object_window", "draw_hypothesis", "photo_view",
           "rest_buffers"]

VIEW_SIZE = 64
VIEW_CHANNELS = ("moving", "static", "depth", "rest")
SPLAT = 1          # a (SPLAT + 1)^2 pixel square per point at VIEW_SIZE
WINDOW_MARGIN = 1.8           # the window's side over the object's projected box at rest: opened parts reach out of
                              # it (at 1.35 a wide-open door left the window; validation fell 0.59 -> 0.52)
WINDOW_SIDE = (0.3, 1.2)      # ... in units of the photo's side: at most 3.3x zoom, a little past the frame


@dataclass(frozen=True)
class Window:
    """A square of the photo: top-left corner ``(u0, v0)`` and ``side``, in units of the photo's
    side (0..1 covers it; x right, y down)."""

    u0: float = 0.0
    v0: float = 0.0
    side: float = 1.0


def object_window(points, pose: CameraPose) -> Window:
    """The :class:`Window` around (N, 3) rest-state points seen by ``pose``."""
    uv, depth = pose.project(np.asarray(points, dtype=np.float64).reshape(-1, 3), 1, 1)
    uv = uv[np.isfinite(uv).all(1) & (depth > 0)]
    if len(uv) == 0:
        return Window()
    lo, hi = uv.min(0), uv.max(0)
    side = float(np.clip(WINDOW_MARGIN * (hi - lo).max(), *WINDOW_SIDE))
    c = 0.5 * (lo + hi)
    return Window(float(c[0] - side / 2), float(c[1] - side / 2), side)


def _zbuffer(points, moving, pose: CameraPose, size: int, window: Window = Window()):
    """(size, size) int8 labels (0 off, 1 static, 2 moving) and (size, size) float32 depth of
    the nearest splatted point, in ``window``."""
    uv, depth = pose.project(points, 1, 1)
    uv = (uv - np.array([window.u0, window.v0])) * (size / window.side)
    # depth in float32 for the depth order, as the critic was trained
    return splat_labels(uv, depth.astype(np.float32), moving, size, SPLAT, with_depth=True)


def draw_hypothesis(points, moving, motion: MotionParams, pose: CameraPose, size: int = VIEW_SIZE,
                    rest: tuple = None, window: Window = Window()) -> np.ndarray:
    """(4, size, size) float32 maps (:data:`VIEW_CHANNELS`) of rest-state ``points`` (N, 3,
    normalized) whose ``moving`` (N,) bool points follow ``motion`` (its magnitude), seen by
    ``pose`` in ``window`` of its image. ``rest``: :func:`rest_buffers` at this pose and window
    when the caller has it (several magnitudes of one joint share it)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    mov = np.asarray(moving, bool).reshape(-1)
    art = pts.copy()
    if mov.any():
        art[mov] = apply_motion(pts[mov], motion)
    label, depth = _zbuffer(art, mov, pose, size, window)
    rest_label = (rest if rest is not None else _zbuffer(pts, mov, pose, size, window))[0]
    out = np.zeros((4, size, size), np.float32)
    out[0] = label == 2
    out[1] = label == 1
    out[2] = np.where(label > 0, 1.0 + (pose.distance - depth), 0.0)
    out[3] = rest_label == 2
    return out


def rest_buffers(points, moving, pose: CameraPose, size: int = VIEW_SIZE, window: Window = Window()) -> tuple:
    """The rest state's (labels, depth) at ``pose``, for :func:`draw_hypothesis` ``rest``."""
    return _zbuffer(np.asarray(points, dtype=np.float64).reshape(-1, 3), moving, pose, size, window)


def photo_view(image, size: int = VIEW_SIZE, window: Window = Window()) -> np.ndarray:
    """(3, size, size) float32 in [0, 1]: ``window`` of the (H, W, 3) uint8 square network input
    image, resampled (bilinear; black past the photo's border) to ``size``."""
    from PIL import Image
    img = Image.fromarray(np.asarray(image, dtype=np.uint8)[..., :3])
    w, h = img.size
    box = (window.u0 * w, window.v0 * h, (window.u0 + window.side) * w, (window.v0 + window.side) * h)
    if window == Window():
        out = img.resize((size, size), Image.BOX)
    else:
        r = max(1, int(round(size / window.side)))      # the photo's side at the window's scale
        small = img.resize((r, r), Image.BOX) if r < w else img
        f = small.size[0] / w
        out = small.transform((size, size), Image.EXTENT, tuple(b * f for b in box), Image.BILINEAR)
    return np.transpose(np.asarray(out, dtype=np.float32) / 255.0, (2, 0, 1)).copy()
