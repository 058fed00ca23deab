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
in-plane sign of the dataset), as ``render_compare`` draws its masks; no Blender.
:func:`draw_hypotheses` draws many in layers: the points that stay put once per set of moving
parts and camera, then each hypothesis' moving points alone, merged pixel by pixel under the
rule of one z-buffer of all: the same maps, and about a fifth of the time of drawing each
hypothesis whole (the critic's ~240 drawings of a photo).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.camera import CameraPose
from ..geometry.motion import MotionParams, apply_motion
from .render_compare import splat_winners

__all__ = ["VIEW_SIZE", "VIEW_CHANNELS", "Window", "object_window", "draw_hypothesis", "draw_hypotheses",
           "photo_view"]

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


def _projected(points, pose: CameraPose, size: int, window: Window):
    """(N, 2) pixel coordinates in ``window`` at ``size`` and (N,) float32 depth (in float32 for
    the depth order, as the critic was trained) of (N, 3) points seen by ``pose``."""
    uv, depth = pose.project(points, 1, 1)
    return (uv - np.array([window.u0, window.v0])) * (size / window.side), depth.astype(np.float32)


def draw_hypothesis(points, moving, motion: MotionParams, pose: CameraPose, size: int = VIEW_SIZE,
                    window: Window = Window()) -> np.ndarray:
    """(4, size, size) float32 maps (:data:`VIEW_CHANNELS`) of rest-state ``points`` (N, 3,
    normalized) whose ``moving`` (N,) bool points follow ``motion`` (its magnitude), seen by
    ``pose`` in ``window`` of its image."""
    return draw_hypotheses(points, [(moving, motion, pose)], size, window)[0]


def draw_hypotheses(points, hypotheses, size: int = VIEW_SIZE, window: Window = Window()) -> np.ndarray:
    """(K, 4, size, size) float32: :func:`draw_hypothesis` of each of K ``hypotheses``, (moving
    (N,) bool, motion, pose) triples of one set of ``points``, the same maps much faster.

    The points that stay put are drawn once per set of moving points and camera, with the
    point that wins each pixel; each hypothesis then splats only its moving points and takes
    the pixels where they win (nearer, or as near and later: the rule of one z-buffer of all).
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.zeros((len(hypotheses), 4, size, size), np.float32)
    groups = {}
    for k, (moving, motion, pose) in enumerate(hypotheses):
        mov = np.asarray(moving, bool).reshape(-1)
        groups.setdefault((mov.tobytes(), pose), (mov, pose, []))[2].append((k, motion))
    rest_of = {}
    for mov, pose, members in groups.values():
        if pose not in rest_of:
            rest_of[pose] = _projected(pts, pose, size, window)
        uv, depth = rest_of[pose]
        still, moved = np.flatnonzero(~mov), np.flatnonzero(mov)
        static = _Layer.splat(uv[still], depth[still], still, size)
        at_rest = _Layer.splat(uv[moved], depth[moved], moved, size)
        rest_label, _ = static.under(at_rest)
        if len(moved):
            art = np.stack([apply_motion(pts[moved], motion) for _, motion in members])
            m_uv, m_depth = _projected(art.reshape(-1, 3), pose, size, window)
            layers = _Layer.splat(m_uv.reshape(len(members), -1, 2), m_depth.reshape(len(members), -1), moved, size)
        else:
            layers = [at_rest] * len(members)   # nothing moves: an empty layer
        for (k, _), layer in zip(members, layers, strict=True):
            label, near = static.under(layer)
            out[k, 0] = label == 2
            out[k, 1] = label == 1
            out[k, 2] = np.where(label > 0, 1.0 + (pose.distance - near), 0.0)
            out[k, 3] = rest_label == 2
    return out


class _Layer:
    """A z-buffer of some of the points, per pixel: whether one of them covers it (``on``), and
    the winner's index among all the points and its float32 depth (0 where none covers it)."""

    def __init__(self, winner, index, depth):
        self.on = winner >= 0
        at = np.where(self.on, winner, 0)
        self.index = index[at] if len(index) else np.zeros(at.shape, np.int64)
        self.depth = np.where(self.on, depth[at], np.float32(0)) if len(depth) else np.zeros(at.shape, np.float32)

    @classmethod
    def splat(cls, uv, depth, index, size: int):
        """The layer of points ``index`` (M,) at ``uv`` (M, 2) with float32 ``depth`` (M,); with
        ``uv`` (R, M, 2) and ``depth`` (R, M), a list of R layers, one per render of them."""
        winners = splat_winners(uv, depth, size, SPLAT)
        if winners.ndim == 2:
            return cls(winners, index, depth)
        return [cls(w, index, d) for w, d in zip(winners, depth, strict=True)]

    def under(self, top) -> tuple:
        """(labels, float32 depth) of this layer (label 1) and ``top`` (label 2) in one z-buffer:
        a pixel is ``top``'s where its point is nearer, or as near and later."""
        wins = top.on & (~self.on | (top.depth < self.depth) | ((top.depth == self.depth) & (top.index > self.index)))
        label = np.where(wins, 2, np.where(self.on, 1, 0)).astype(np.int8)
        return label, np.where(wins, top.depth, self.depth).astype(np.float32)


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
