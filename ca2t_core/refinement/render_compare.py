"""Render and compare: how well an articulated object at a camera explains the photo.

- :func:`render_masks`: the object's silhouette and its visible moving part, by point splatting
  with a z-buffer, through :meth:`CameraPose.project` (so frame, in-plane sign and vertical fov
  are those of the dataset). No Blender. :func:`render_views` / :func:`score_views` render many
  views in one batch (the numbers of a call each, a fraction of the Python overhead).
- :func:`foreground_estimate`: a soft foreground from the photo alone, for models that predict
  no 2D masks: the background is a smooth colour field (quadratic in x, y) fitted robustly to the
  image border, and the foreground is where the photo departs from it.
- :func:`mask_score`: soft IoU of the rendered silhouette with the target object mask, plus that
  of the visible moving part with the target part mask when one is given.
- :func:`refine_view`: a local pattern search over the camera (azimuth, elevation, in-plane, FOV,
  framing) and the motion's magnitude that maximises the score (:func:`refine_views`: several
  searches side by side, each round's renders one batch); :func:`magnitude_sweep` tries a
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

from ..geometry.camera import CameraPose, fit_distance, project_points
from ..geometry.motion import PRISMATIC, MotionParams, apply_motion

__all__ = ["ArticulatedScene", "CAMERA_STEPS", "FOV_BOUNDS", "MAGNITUDE_MAX", "MAGNITUDE_STEP", "MARGIN_BOUNDS",
           "MASK_CONFIDENCE", "PALETTE_COLOURS", "PART_WEIGHT", "RENDER_BATCH", "RENDER_SIZE", "SCENE_POINTS",
           "SMOOTH_BACKGROUND_SPREAD", "SPLAT_RADIUS", "Targets", "View", "default_magnitudes",
           "downsample", "foreground_estimate", "initial_margins", "magnitude_sweep", "magnitude_sweeps", "mask_score",
           "pattern_search", "pattern_steps", "refine_views", "refine_view", "render_masks", "render_views",
           "score_views", "soft_iou", "splat_labels", "splat_winners"]

RENDER_SIZE = 64
SPLAT_RADIUS = 1            # pixels at RENDER_SIZE: a 2x2 splat fills a few thousand points' silhouette
SCENE_POINTS = 2048         # points rendered at most (an even stride of those given)
RENDER_BATCH = 16           # views rendered together, to bound the batch's memory (8 to 64 ran alike)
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
    depth order (any point may win a pixel: the silhouette alone).

    Leading axes are separate renders: ``uv`` (R, N, 2), ``depth`` (R, N) and ``moving`` (N,)
    or (R, N) give (R, size, size) maps, the same as a call each and faster than R calls.
    A pixel goes to the nearest point that covers it; of points at the same depth, to the later.
    """
    writes = _Writes(uv, depth, size, radius, by_depth)
    moving = np.broadcast_to(np.asarray(moving, bool), writes.shape).reshape(-1)
    value = np.where(moving[writes.point], 2, 1).astype(np.int8)
    label = writes.scatter(value, np.int8, 0)
    near = writes.scatter(writes.depth[writes.point].astype(np.float32), np.float32, 0) if with_depth else None
    return label, near


def splat_winners(uv, depth, size: int, radius: int = SPLAT_RADIUS) -> np.ndarray:
    """(size, size) int64: the index (into the N points of ``uv`` (N, 2), ``depth`` (N,)) of the
    point that wins each pixel under :func:`splat_labels`' rule, -1 where none does; leading
    axes of ``uv`` and ``depth`` are renders, as there."""
    writes = _Writes(uv, depth, size, radius, True)
    return writes.scatter(writes.point % max(writes.shape[-1], 1), np.int64, -1)


class _Writes:
    """The pixel writes of a point splat: each point a square of (radius + 1)^2 pixels starting at
    the pixel corner nearest to it, so the silhouette grows by radius / 2 pixels at its edges
    on average. The maps have a border of ``pad`` pixels that takes every splat off the image
    (coordinates are clipped into it), so the writes need no bounds test; each render has its
    own map in one flat array. ``point``: flat indices of the points written (those in front of
    the camera), far first when ``by_depth`` (nearer points overwrite)."""

    def __init__(self, uv, depth, size: int, radius: int, by_depth: bool):
        depth = np.asarray(depth)
        self.shape = depth.shape
        self.size, self.pad = size, radius + 1
        n = depth.shape[-1] if depth.ndim else 1
        self.depth = depth.reshape(-1)
        uv = np.asarray(uv).reshape(-1, 2)
        u, v = uv[:, 0], uv[:, 1]
        ok = np.isfinite(u) & np.isfinite(v) & (self.depth > 0)
        self.point = np.arange(len(ok)) if ok.all() else np.flatnonzero(ok)
        if len(self.point) < len(ok):
            u, v = u[self.point], v[self.point]
        pad, wide = self.pad, size + 2 * self.pad
        self.wide = wide
        x = np.clip(np.floor(u - 0.5 * radius), -pad, size + pad - 1 - radius).astype(np.int64)
        y = np.clip(np.floor(v - 0.5 * radius), -pad, size + pad - 1 - radius).astype(np.int64)
        render = self.point // max(n, 1)
        base = render * (wide * wide) + (y + pad) * wide + (x + pad)
        if by_depth:
            order = _far_first(self.depth[self.point], render)
            base, self.point = base[order], self.point[order]
        r = np.arange(0, radius + 1)
        offsets = (r[:, None] * wide + r[None, :]).ravel()
        idx = np.empty((len(base), len(offsets)), np.int64)
        for k, o in enumerate(offsets):
            idx[:, k] = base + o
        self.idx, self.per_point = idx.reshape(-1), len(offsets)

    def scatter(self, values, dtype, empty) -> np.ndarray:
        """(..., size, size) maps of ``values`` (one per written point, in ``point``'s order),
        ``empty`` where no point writes; repeated indices: the last (nearest) write wins."""
        renders = int(np.prod(self.shape[:-1])) if len(self.shape) > 1 else 1
        out = np.full(renders * self.wide * self.wide, empty, dtype)
        rep = np.empty((len(values), self.per_point), dtype)
        rep[:] = np.asarray(values, dtype)[:, None]
        out[self.idx] = rep.reshape(-1)
        pad, size = self.pad, self.size
        out = out.reshape(-1, self.wide, self.wide)[:, pad:pad + size, pad:pad + size]
        return out.reshape(self.shape[:-1] + (size, size))


def _far_first(depth, render) -> np.ndarray:
    """The order of points by render, then far to near, then by index: the order of a stable
    sort of ``-depth`` within each render. ``render`` (M,) ascending render ids of ``depth`` (M,) > 0.

    Stable sorts are slow here (timsort); the unstable SIMD sorts are several times faster. A
    float32 depth makes one int64 key of (depth, index) that no two points share; a
    float64 depth is sorted per render and a stable sort taken only where two depths are equal.
    """
    m = len(depth)
    if depth.dtype == np.float32 and m < 2 ** 32:
        # Positive float32s order as their bit patterns do: 31 bits of far-first depth, then the
        # index (points of other renders write other maps, so their order among them is free).
        far = (np.int64(0x7FFFFFFF) - depth.view(np.int32)).astype(np.int64)
        return np.sort((far << 32) | np.arange(m, dtype=np.int64)) & np.int64(2 ** 32 - 1)
    cuts = np.flatnonzero(np.diff(render)) + 1
    orders = []
    for lo, hi in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [m]]), strict=True):
        key = -depth[lo:hi]
        order = np.argsort(key)
        if (key[order[1:]] == key[order[:-1]]).any():
            order = np.argsort(key, kind="stable")
        orders.append(order + lo)
    return np.concatenate(orders) if orders else np.zeros(0, np.int64)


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
        self._moving_index = np.flatnonzero(self.moving)
        # The largest distance of the points that stay put from the centre: the same at every magnitude.
        still = np.linalg.norm(self.points[~self.moving], axis=1)
        self._still_radius = float(still.max()) if len(still) else -np.inf
        self.distance = distance   # a known camera distance (the true camera's) instead of the framing
        self.part_weight = part_weight

    def articulated(self, magnitude: float) -> np.ndarray:
        """(N, 3) the points at ``magnitude`` (the last one asked for is kept: a camera search
        renders one magnitude many times)."""
        if self._cache is not None and self._cache[0] == magnitude:
            return self._cache[1]
        p = self.points.copy()
        m = MotionParams(self.motion.type, self.motion.axis, self.motion.origin, magnitude)
        moved = apply_motion(self.points[self._moving_index], m)
        p[self._moving_index] = moved
        radius = max(self._still_radius, float(np.linalg.norm(moved, axis=1).max()) if len(moved) else -np.inf)
        self._cache = (magnitude, p, radius)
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
        return float(score_views([(self, view)])[0])


def render_views(pairs, with_part: bool = True) -> np.ndarray:
    """(R, size, size) int8 labels (0 off, 1 static, 2 visible moving part) of R (scene, view)
    ``pairs``, scenes of one photo (the same size and number of points), in batches of
    :data:`RENDER_BATCH`; the depth order only ``with_part``."""
    if not pairs:
        return np.zeros((0, 0, 0), np.int8)
    size = pairs[0][0].size
    out = []
    for lo in range(0, len(pairs), RENDER_BATCH):
        points, moving, poses = [], [], []
        for scene, view in pairs[lo:lo + RENDER_BATCH]:
            scene.evaluations += 1
            points.append(scene.articulated(view.magnitude))
            poses.append(scene.pose(view))
            moving.append(scene.moving)
        uv, depth = project_points(poses, np.stack(points), size, size)
        out.append(splat_labels(uv, depth, np.stack(moving), size, by_depth=with_part)[0])
    return np.concatenate(out)


def score_views(pairs) -> np.ndarray:
    """(R,) mask scores (:func:`mask_score`) of R (scene, view) ``pairs`` against their scenes'
    targets, rendered in one batch: the same numbers as a :meth:`ArticulatedScene.score` each."""
    if not pairs:
        return np.zeros(0)
    with_part = pairs[0][0].targets.part is not None
    labels = render_views(pairs, with_part)
    return np.array([mask_score(label > 0, label == 2 if with_part else None, scene.targets.object,
                                scene.targets.part, scene.part_weight)
                     for label, (scene, _) in zip(labels, pairs, strict=True)])


def initial_margins(items) -> np.ndarray:
    """Per (scene, pose, magnitude) of ``items``: the margin whose silhouette has the target's
    area (apparent size ~ 1 / margin), 1.1 where either is empty."""
    views = [(scene, View(pose.azimuth, pose.elevation, pose.inplane, pose.fov, 1.0, magnitude))
             for scene, pose, magnitude in items]
    out = []
    for label, (scene, _) in zip(render_views(views, with_part=False), views, strict=True):
        area, target = float((label > 0).sum()), float(scene.targets.object.sum())
        out.append(1.1 if target <= 0 or area == 0 else float(np.clip(np.sqrt(area / target), *MARGIN_BOUNDS)))
    return np.array(out)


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
    search = pattern_steps(x0, steps, free, min_scale, max_evals)
    try:
        ask = next(search)
        while True:
            ask = search.send([f(x) for x in ask])
    except StopIteration as done:
        return done.value


def pattern_steps(x0, steps, free, min_scale: float = 0.125, max_evals: int = 150):
    """:func:`pattern_search` as a generator, so that several searches can share batched
    renders: it yields the points it needs next (a coordinate's + and - step together, the
    - one asked for ahead: it is used only when the + one does not improve) and is sent their
    values; it returns (x, f(x)), the very path and answer of :func:`pattern_search`."""
    x = np.asarray(x0, dtype=np.float64)
    fx = (yield [x])[0]
    scale, evals = 1.0, 1
    while scale >= min_scale and evals < max_evals:
        improved = False
        for i in free:
            trials = []
            for s in (1.0, -1.0):
                y = x.copy()
                y[i] += s * steps[i] * scale
                trials.append(y)
            values = yield trials
            for y, fy in zip(trials, values, strict=True):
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
    return refine_views([(scene, view, max_evals)], camera, magnitude)[0]


def refine_views(searches, camera: bool = True, magnitude: bool = True) -> list:
    """:func:`refine_view` of each (scene, view, max_evals) of ``searches`` (scenes of one
    photo), run side by side so that each round's renders of all of them form one batch; the
    same (View, score) per search as one call each."""
    running, results = [], [None] * len(searches)
    for k, (scene, view, max_evals) in enumerate(searches):
        t = scene.motion.type
        steps = np.concatenate([CAMERA_STEPS, [MAGNITUDE_STEP[t]]])
        free = ([0, 1, 2, 3, 4] if camera else []) + ([5] if magnitude else [])
        search = pattern_steps(_clip(view.vector(), t), steps, free, max_evals=max_evals)
        running.append((k, scene, t, search, next(search)))
    while running:
        pairs = [(scene, View.of(_clip(x, t))) for _, scene, t, _, ask in running for x in ask]
        scores = score_views(pairs).tolist()
        still, at = [], 0
        for k, scene, t, search, ask in running:
            values, at = scores[at:at + len(ask)], at + len(ask)
            try:
                still.append((k, scene, t, search, search.send(values)))
            except StopIteration as done:
                x, fx = done.value
                results[k] = (View.of(_clip(x, t)), fx)
        running = still
    return results


def magnitude_sweep(scene: ArticulatedScene, view: View, values, keep: float | None = None,
                    gain: float = 0.0) -> tuple:
    """The best of ``values`` as the magnitude at a fixed camera; returns (View, score, score at
    ``keep``). With ``keep`` (one of ``values``, the network's magnitude), another value wins
    only when it scores at least ``gain`` more."""
    return magnitude_sweeps([(scene, view, values, keep, gain)])[0]


def magnitude_sweeps(sweeps) -> list:
    """:func:`magnitude_sweep` of each (scene, view, values, keep, gain) of ``sweeps`` (scenes of
    one photo), every view of all of them rendered in one batch."""
    views = [[View(view.azimuth, view.elevation, view.inplane, view.fov, view.margin, float(m)) for m in values]
             for _, view, values, _, _ in sweeps]
    scores = score_views([(sweep[0], v) for sweep, vs in zip(sweeps, views, strict=True) for v in vs]).tolist()
    out, at = [], 0
    for (_, _, _, keep, gain), vs in zip(sweeps, views, strict=True):
        best, kept = (vs[0], -np.inf), None
        for v, s in zip(vs, scores[at:at + len(vs)], strict=True):
            if keep is not None and abs(v.magnitude - abs(keep)) < 1e-12:
                kept = (v, s)
            if s > best[1]:
                best = (v, s)
        if kept is not None and best[1] - kept[1] < gain:
            best = kept
        out.append((best[0], best[1], kept[1] if kept is not None else None))
        at += len(vs)
    return out


def default_magnitudes(motion_type: str, predicted: float) -> np.ndarray:
    """Magnitudes a sweep tries: the prediction and a spread over the type's usual range."""
    if motion_type == PRISMATIC:
        grid = np.array([0.05, 0.12, 0.2, 0.3, 0.45, 0.6])
    else:
        grid = np.radians([10.0, 25.0, 40.0, 60.0, 80.0, 100.0, 130.0])
    return np.unique(np.concatenate([[abs(predicted)], grid]))
