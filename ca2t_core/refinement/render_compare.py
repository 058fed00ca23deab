"""Render and compare: how well an articulated object at a camera explains the photo.

- :func:`render_masks`: the object's silhouette and its visible moving part, by point splatting
  with a z-buffer, through :meth:`CameraPose.project` (so frame, in-plane sign and vertical fov
  are those of the dataset). No Blender; about half a millisecond at 64 px for 2048 points.
- :func:`foreground_estimate`: a soft foreground from the photo alone, for models that predict
  no 2D masks: the background is a smooth colour field (quadratic in x, y) fitted robustly to the
  image border, and the foreground is where the photo departs from it.
- :func:`mask_score`: soft IoU of the rendered silhouette with the target object mask, plus that
  of the visible moving part with the target part mask when one is given.
- :func:`refine_view`: a local pattern search over the camera (azimuth, elevation, in-plane, FOV,
  framing) and the motion's magnitude that maximises the score; :func:`magnitude_sweep` tries a
  list of magnitudes at one camera (a new one must beat the network's by a given gain).

Targets are (H, W) float maps in [0, 1] in the coordinates of the square network input image,
which covers the camera's field of view; they are area-averaged to :data:`RENDER_SIZE`. The
camera distance is parametrised by a framing ``margin``: the distance at which the articulated
object's bounding sphere fills the view with that margin (``camera.fit_distance``), so the
search does not trade FOV against distance along the one direction the image barely constrains.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.camera import CameraPose, fit_distance
from ..geometry.motion import PRISMATIC, MotionParams, apply_motion

__all__ = ["ArticulatedScene", "CAMERA_STEPS", "FOV_BOUNDS", "MAGNITUDE_MAX", "MAGNITUDE_STEP",
           "MARGIN_BOUNDS", "MASK_CONFIDENCE", "PALETTE_COLOURS", "PART_WEIGHT", "RENDER_SIZE",
           "SCENE_POINTS", "SMOOTH_BACKGROUND_SPREAD", "SPLAT_RADIUS", "Targets", "View",
           "default_magnitudes", "downsample", "foreground_estimate", "magnitude_sweep", "mask_score",
           "pattern_search", "refine_view", "render_masks", "soft_iou", "splat_labels"]

RENDER_SIZE = 64
SPLAT_RADIUS = 1            # pixels at RENDER_SIZE: a 2x2 splat fills a few thousand points' silhouette
SCENE_POINTS = 2048         # points rendered at most (an even stride of those given)
MASK_CONFIDENCE = 0.8       # a target mask is used only when some pixel of it reaches this value
# The moving-part IoU's weight next to the silhouette's (the default of RefineSettings.part_weight,
# which says how it was chosen).
PART_WEIGHT = 0.5
FOV_BOUNDS = (12.0, 75.0)
MARGIN_BOUNDS = (0.8, 1.8)
PALETTE_COLOURS = 160       # border colours kept as the background's palette
SMOOTH_BACKGROUND_SPREAD = 0.04  # border residual below which the background counts as a smooth field
# Start steps of the search: azimuth, elevation, in-plane, fov (degrees), margin, magnitude
# (radians or normalized units, set per type).
CAMERA_STEPS = np.array([6.0, 6.0, 5.0, 8.0, 0.06])
MAGNITUDE_STEP = {"revolute": np.radians(12.0), "prismatic": 0.06}
MAGNITUDE_MAX = {"revolute": np.pi, "prismatic": 1.5}


# ---- rendering -------------------------------------------------------------------------------
def render_masks(points, moving, pose: CameraPose, size: int = RENDER_SIZE,
                 radius: int = SPLAT_RADIUS, with_part: bool = True):
    """(size, size) bool silhouette and (size, size) bool visible-moving-part mask of (N, 3)
    articulated points (``moving`` (N,) bool) seen by ``pose``; the nearest point wins a pixel.
    ``with_part=False`` skips the depth order (the part mask is then None)."""
    uv, depth = pose.project(points, size, size)
    label, _ = splat_labels(uv, depth, moving, size, radius, by_depth=with_part)
    return label > 0, (label == 2 if with_part else None)


def splat_labels(uv, depth, moving, size: int, radius: int = SPLAT_RADIUS, by_depth: bool = True,
                 with_depth: bool = False):
    """(size, size) int8 labels (0 off, 1 static, 2 moving) of points at pixel coordinates ``uv``
    (N, 2) with ``depth`` (N,) and ``moving`` (N,) bool, and with ``with_depth`` the (size, size)
    float32 depth of the point that won each pixel (else None). ``by_depth=False`` skips the
    depth order (any point may win a pixel: the silhouette alone)."""
    ok = np.isfinite(uv).all(1) & (depth > 0)
    # A splat of (radius + 1)^2 pixels starting at the nearest pixel corner: the silhouette
    # grows by radius / 2 pixels at its edges on average. The map has a border of ``pad``
    # pixels that takes every splat off the image (coordinates are clipped into it), so the
    # writes need no bounds test.
    pad = radius + 1
    wide = size + 2 * pad
    x = np.clip(np.floor(uv[ok, 0] - 0.5 * radius), -pad, size + pad - 1 - radius).astype(np.int64)
    y = np.clip(np.floor(uv[ok, 1] - 0.5 * radius), -pad, size + pad - 1 - radius).astype(np.int64)
    base = (y + pad) * wide + (x + pad)
    value = np.where(np.asarray(moving, bool)[ok], 2, 1).astype(np.int8)
    d = depth[ok]
    if by_depth:
        order = np.argsort(-d, kind="stable")   # far first: nearer points overwrite
        base, value, d = base[order], value[order], d[order]
    r = np.arange(0, radius + 1)
    offsets = (r[:, None] * wide + r[None, :]).ravel()
    idx = (base[:, None] + offsets[None]).ravel()
    label = np.zeros(wide * wide, np.int8)
    # Repeated indices: the last (nearest) write wins.
    label[idx] = np.repeat(value, len(offsets))
    crop = (slice(pad, pad + size), slice(pad, pad + size))
    near = None
    if with_depth:
        near = np.zeros(wide * wide, np.float32)
        near[idx] = np.repeat(d.astype(np.float32), len(offsets))
        near = near.reshape(wide, wide)[crop]
    return label.reshape(wide, wide)[crop], near


def downsample(mask, size: int = RENDER_SIZE) -> np.ndarray:
    """(size, size) float32 area average of an (H, W) map (H, W multiples of size, else bilinear)."""
    m = np.asarray(mask, dtype=np.float32)
    h, w = m.shape
    if h == size and w == size:
        return m
    if h % size == 0 and w % size == 0:
        return m.reshape(size, h // size, size, w // size).mean((1, 3))
    from PIL import Image
    return np.asarray(Image.fromarray(m).resize((size, size), Image.BILINEAR), dtype=np.float32)


def foreground_estimate(image, size: int = RENDER_SIZE, border: int = 2) -> np.ndarray:
    """(size, size) float32 soft foreground of an (H, W, 3) uint8 square photo.

    The background is modelled as a quadratic colour field over the image fitted to the outer
    ``border`` pixels (twice, dropping the border pixels the first fit explains worst: an object
    may touch the border); a pixel's foreground value rises from 0 to 1 as its distance from
    that field goes from 3 to 6 times the border's residual spread. Where the field does not fit
    the border (a patterned background) the distance is to the nearest border colour instead.
    """
    img = np.asarray(image, dtype=np.float32)[..., :3] / 255.0
    img = np.stack([downsample(img[..., c], size) for c in range(3)], -1)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / (size - 1) - 0.5
    basis = np.stack([np.ones_like(xx), xx, yy, xx * xx, yy * yy, xx * yy], -1)
    ring = np.zeros((size, size), bool)
    ring[:border], ring[-border:], ring[:, :border], ring[:, -border:] = True, True, True, True
    a, b = basis[ring], img[ring]
    use = np.ones(len(a), bool)
    for _ in range(2):
        coef, *_ = np.linalg.lstsq(a[use], b[use], rcond=None)
        res = np.linalg.norm(a @ coef - b, axis=1)
        use = res <= np.quantile(res, 0.8)
    resid = np.linalg.norm(basis @ coef - img, axis=-1)
    spread = max(float(np.median(res[use])) * 1.5, 0.02)
    smooth = np.clip((resid - 3.0 * spread) / (3.0 * spread), 0.0, 1.0)
    # Patterned backgrounds (noise, cells) defeat a smooth field (its border residual is large):
    # there a pixel is background when its colour is one the border shows.
    palette = b[:: max(1, len(b) // PALETTE_COLOURS)]
    d = np.sqrt(np.maximum(((img.reshape(-1, 1, 3) - palette[None]) ** 2).sum(-1), 0.0)).min(1)
    dp = np.sqrt(((palette[:, None] - palette[None]) ** 2).sum(-1))
    np.fill_diagonal(dp, np.inf)
    noise = max(float(np.median(dp.min(1))), 0.015)
    colour = np.clip((d.reshape(size, size) - 3.0 * noise) / (3.0 * noise), 0.0, 1.0)
    return (smooth if spread < SMOOTH_BACKGROUND_SPREAD else colour).astype(np.float32)


def soft_iou(rendered, target) -> float:
    """IoU of a bool map with a soft [0, 1] map: sum(min) / sum(max)."""
    r = np.asarray(rendered, dtype=np.float32)
    t = np.asarray(target, dtype=np.float32)
    union = np.maximum(r, t).sum()
    return float(np.minimum(r, t).sum() / union) if union > 0 else 0.0


def mask_score(silhouette, part, object_target, part_target=None, part_weight: float = PART_WEIGHT) -> float:
    """Silhouette soft IoU, plus ``part_weight`` times the moving part's when a part target is
    given. Higher is better; at most 1 (1 + part_weight with a part target)."""
    s = soft_iou(silhouette, object_target)
    if part_target is not None:
        s += part_weight * soft_iou(part, part_target)
    return s


@dataclass
class Targets:
    """What the photo says, at :data:`RENDER_SIZE`: ``object`` (S, S) float, ``part`` (S, S)
    float or None; ``estimated`` when ``object`` is a foreground estimate, not a model's mask."""

    object: np.ndarray
    part: np.ndarray = None
    estimated: bool = False

    @classmethod
    def from_inputs(cls, image=None, object_mask=None, part_mask=None, size: int = RENDER_SIZE) -> Targets:
        """A mask that is nowhere sure (its largest value under :data:`MASK_CONFIDENCE`: a
        model's head that has not learnt to say "here") is left out: the object's is replaced
        by the photo's foreground estimate, the part's dropped."""
        part = downsample(part_mask, size) if part_mask is not None else None
        if part is not None and not part.max() >= MASK_CONFIDENCE:
            part = None
        obj = downsample(object_mask, size) if object_mask is not None else None
        if obj is not None and (obj.max() >= MASK_CONFIDENCE or image is None):
            return cls(obj, part, False)
        if image is None:
            raise ValueError("render-and-compare needs an object mask or the photo")
        return cls(foreground_estimate(image, size), part, True)


# ---- scene and search ------------------------------------------------------------------------
@dataclass
class View:
    """A camera (azimuth, elevation, in-plane, fov in degrees; framing ``margin``) and the
    motion's ``magnitude``: the variables of the search."""

    azimuth: float
    elevation: float
    inplane: float
    fov: float
    margin: float
    magnitude: float

    def vector(self) -> np.ndarray:
        return np.array([self.azimuth, self.elevation, self.inplane, self.fov, self.margin, self.magnitude])

    @classmethod
    def of(cls, x) -> View:
        return cls(*[float(v) for v in x])


class ArticulatedScene:
    """Rest-state points (N, 3) normalized, a ``moving`` (N,) bool mask and a joint ``motion``
    (its magnitude is the search's): renders and scores views against ``targets``. At most
    ``max_points`` of the points are rendered. ``distance``: the camera distance when it is known
    (then a view's ``margin`` is ignored). ``part_weight``: the moving part's IoU's weight in the
    score (:func:`mask_score`)."""

    def __init__(self, points, moving, motion: MotionParams, targets: Targets, size: int = RENDER_SIZE,
                 max_points: int = SCENE_POINTS, distance: float | None = None, part_weight: float = PART_WEIGHT):
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        stride = max(1, len(points) // max_points)
        self.points = points[::stride]
        self.moving = np.asarray(moving, bool).reshape(-1)[::stride]
        self.motion = motion
        self.targets = targets
        self.size = size
        self.evaluations = 0
        self._cache = None
        self.distance = distance   # a known camera distance (the true camera's) instead of the framing
        self.part_weight = part_weight

    def articulated(self, magnitude: float) -> np.ndarray:
        """(N, 3) the points at ``magnitude`` (the last one asked for is kept: a camera search
        renders one magnitude many times)."""
        if self._cache is not None and self._cache[0] == magnitude:
            return self._cache[1]
        p = self.points.copy()
        m = MotionParams(self.motion.type, self.motion.axis, self.motion.origin, magnitude)
        p[self.moving] = apply_motion(p[self.moving], m)
        self._cache = (magnitude, p, float(np.linalg.norm(p, axis=1).max()))
        return p

    def pose(self, view: View, articulated=None) -> CameraPose:
        if articulated is None:
            self.articulated(view.magnitude)
            radius = self._cache[2]
        else:
            radius = float(np.linalg.norm(articulated, axis=1).max())
        distance = self.distance if self.distance is not None else fit_distance(radius, view.fov, view.margin)
        return CameraPose(view.azimuth, view.elevation, view.inplane, view.fov, distance)

    def score(self, view: View) -> float:
        self.evaluations += 1
        pts = self.articulated(view.magnitude)
        sil, part = render_masks(pts, self.moving, self.pose(view), self.size,
                                 with_part=self.targets.part is not None)
        return mask_score(sil, part, self.targets.object, self.targets.part, self.part_weight)

    def initial_margin(self, pose: CameraPose, magnitude: float) -> float:
        """The margin whose silhouette has the target's area (apparent size ~ 1 / margin)."""
        view = View(pose.azimuth, pose.elevation, pose.inplane, pose.fov, 1.0, magnitude)
        sil, _ = render_masks(self.articulated(magnitude), self.moving, self.pose(view), self.size)
        target = float(self.targets.object.sum())
        if target <= 0 or sil.sum() == 0:
            return 1.1
        return float(np.clip(np.sqrt(sil.sum() / target), *MARGIN_BOUNDS))


def _clip(x, motion_type: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64).copy()
    x[1] = np.clip(x[1], -89.0, 89.0)
    x[3] = np.clip(x[3], *FOV_BOUNDS)
    x[4] = np.clip(x[4], *MARGIN_BOUNDS)
    x[5] = np.clip(x[5], 0.0, MAGNITUDE_MAX[motion_type])
    return x


def pattern_search(f, x0, steps, free, min_scale: float = 0.125, max_evals: int = 150):
    """Maximise ``f`` by coordinate steps: try +/- ``steps[i]`` on each ``free`` coordinate, take
    the first that improves, halve all steps when none does, stop below ``min_scale`` or after
    ``max_evals`` calls. Returns (x, f(x))."""
    x = np.asarray(x0, dtype=np.float64)
    fx = f(x)
    scale, evals = 1.0, 1
    while scale >= min_scale and evals < max_evals:
        improved = False
        for i in free:
            for s in (1.0, -1.0):
                y = x.copy()
                y[i] += s * steps[i] * scale
                fy = f(y)
                evals += 1
                if fy > fx + 1e-9:
                    x, fx, improved = y, fy, True
                    break
        if not improved:
            scale *= 0.5
    return x, fx


def refine_view(scene: ArticulatedScene, view: View, camera: bool = True, magnitude: bool = True,
                max_evals: int = 150):
    """Local search from ``view`` over the camera and/or the magnitude; returns (View, score)."""
    t = scene.motion.type
    steps = np.concatenate([CAMERA_STEPS, [MAGNITUDE_STEP[t]]])
    free = ([0, 1, 2, 3, 4] if camera else []) + ([5] if magnitude else [])

    def f(x):
        return scene.score(View.of(_clip(x, t)))
    x, fx = pattern_search(f, _clip(view.vector(), t), steps, free, max_evals=max_evals)
    return View.of(_clip(x, t)), fx


def magnitude_sweep(scene: ArticulatedScene, view: View, values, keep: float = None,
                    gain: float = 0.0) -> tuple:
    """The best of ``values`` as the magnitude at a fixed camera; returns (View, score, score at
    ``keep``). With ``keep`` (one of ``values``, the network's magnitude), another value wins
    only when it scores at least ``gain`` more."""
    best, kept = (view, -np.inf), None
    for m in values:
        v = View(view.azimuth, view.elevation, view.inplane, view.fov, view.margin, float(m))
        s = scene.score(v)
        if keep is not None and abs(float(m) - abs(keep)) < 1e-12:
            kept = (v, s)
        if s > best[1]:
            best = (v, s)
    if kept is not None and best[1] - kept[1] < gain:
        best = kept
    return best[0], best[1], (kept[1] if kept is not None else None)


def default_magnitudes(motion_type: str, predicted: float) -> np.ndarray:
    """Magnitudes a sweep tries: the prediction and a spread over the type's usual range."""
    if motion_type == PRISMATIC:
        grid = np.array([0.05, 0.12, 0.2, 0.3, 0.45, 0.6])
    else:
        grid = np.radians([10.0, 25.0, 40.0, 60.0, 80.0, 100.0, 130.0])
    return np.unique(np.concatenate([[abs(predicted)], grid]))
