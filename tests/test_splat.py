"""The point splats of render-and-compare and of the critic's drawings, batched and layered, against
a z-buffer written out pixel by pixel: the nearest point wins a pixel, of equally near points the
later one. Ties are made on purpose: points on a plane that faces the camera share their depth."""
import numpy as np
import pytest

from ca2t_core.geometry.camera import CameraPose, project_points
from ca2t_core.geometry.motion import MotionParams, apply_motion
from ca2t_core.refinement import render_compare
from ca2t_core.refinement.hypothesis_view import VIEW_SIZE, Window, draw_hypotheses, object_window
from ca2t_core.refinement.render_compare import (
    ArticulatedScene,
    Targets,
    View,
    mask_score,
    render_masks,
    score_views,
    splat_labels,
    splat_winners,
)

FRONT = CameraPose(0.0, 0.0, 0.0, 40.0, 3.0)   # looks along +Y: depth is a function of y alone


def reference_winners(uv, depth, size, radius):
    """(size, size) index of the winning point, -1 where none: every point, every pixel."""
    pad = radius + 1
    best = {}
    for i, ((u, v), d) in enumerate(zip(uv, depth, strict=True)):
        if not (np.isfinite(u) and np.isfinite(v) and d > 0):
            continue
        x0 = int(np.clip(np.floor(u - 0.5 * radius), -pad, size + pad - 1 - radius))
        y0 = int(np.clip(np.floor(v - 0.5 * radius), -pad, size + pad - 1 - radius))
        for y in range(y0, y0 + radius + 1):
            for x in range(x0, x0 + radius + 1):
                inside = 0 <= x < size and 0 <= y < size
                if inside and ((y, x) not in best or (-d, i) >= (-depth[best[y, x]], best[y, x])):
                    best[y, x] = i
    out = np.full((size, size), -1)
    for (y, x), i in best.items():
        out[y, x] = i
    return out


def tied_points(rng, n=300):
    """Points on a few planes facing FRONT (many equal depths), some off the image, one behind the camera."""
    pts = np.stack([rng.uniform(-0.8, 0.8, n), rng.choice([-0.3, 0.0, 0.2], n), rng.uniform(-0.8, 0.8, n)], 1)
    pts[:5, 0] = [4.0, -4.0, 0.1, 0.2, 0.3]          # two past the image's sides
    pts[5] = [0.0, -3.5, 0.0]                         # behind the camera
    return pts


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_splat_labels_and_winners_match_the_pixel_by_pixel_zbuffer(dtype):
    rng = np.random.default_rng(0)
    pts = tied_points(rng)
    moving = rng.random(len(pts)) < 0.4
    uv, depth = FRONT.project(pts, 24, 24)
    depth = depth.astype(dtype)
    assert len(np.unique(depth)) < len(depth) / 10          # the ties are there
    for radius in (1, 2):
        want = reference_winners(uv, depth, 24, radius)
        assert np.array_equal(splat_winners(uv, depth, 24, radius), want)
        label, near = splat_labels(uv, depth, moving, 24, radius, with_depth=True)
        on = want >= 0
        assert np.array_equal(label, np.where(on, np.where(moving[np.maximum(want, 0)], 2, 1), 0))
        assert np.array_equal(near[on], depth[want[on]].astype(np.float32))
        silhouette, _ = splat_labels(uv, depth, moving, 24, radius, by_depth=False)
        assert np.array_equal(silhouette > 0, on)


def test_a_batch_of_renders_is_a_call_each():
    rng = np.random.default_rng(1)
    pts = np.stack([tied_points(rng, 200), rng.normal(0, 0.4, (200, 3))])
    poses = [FRONT, CameraPose(30.0, 20.0, 10.0, 50.0, 2.5)]
    uv, depth = project_points(poses, pts, 32, 32)
    for r, pose in enumerate(poses):
        one_uv, one_depth = pose.project(pts[r], 32, 32)
        assert np.array_equal(one_uv, uv[r], equal_nan=True) and np.array_equal(one_depth, depth[r])
    moving = rng.random((2, 200)) < 0.3
    for dtype in (np.float64, np.float32):
        labels, near = splat_labels(uv, depth.astype(dtype), moving, 32, with_depth=True)
        for r in range(2):
            one, one_near = splat_labels(uv[r], depth[r].astype(dtype), moving[r], 32, with_depth=True)
            assert np.array_equal(labels[r], one) and np.array_equal(near[r], one_near)


def test_batched_scores_are_the_scores_of_one_view_each():
    rng = np.random.default_rng(2)
    pts = tied_points(rng, 400)
    moving = pts[:, 0] > 0.3
    hinge = MotionParams("revolute", [0, 0, 1], [0.8, -0.3, 0], 0.6)
    target = render_masks(pts, moving, FRONT, 64)
    targets = Targets(target[0].astype(np.float32), target[1].astype(np.float32))
    scene = ArticulatedScene(pts, moving, hinge, targets)
    views = [View(0.0, 0.0, 0.0, 40.0, m, mag) for m in (1.0, 1.2) for mag in (0.0, 0.3, 0.6, 1.2)]
    got = score_views([(scene, v) for v in views])
    for v, g in zip(views, got, strict=True):
        pose = scene.pose(v)
        sil, part = render_masks(scene.articulated(v.magnitude), moving, pose, 64)
        assert g == mask_score(sil, part, targets.object, targets.part)
    assert len(set(got.tolist())) > 2


def reference_drawing(points, moving, motion, pose, size, window):
    """The critic's four maps from one z-buffer of all the points (the definition)."""
    art = points.copy()
    if moving.any():
        art[moving] = apply_motion(points[moving], motion)

    def zbuffer(p):
        uv, depth = pose.project(p, 1, 1)
        uv = (uv - np.array([window.u0, window.v0])) * (size / window.side)
        return splat_labels(uv, depth.astype(np.float32), moving, size, 1, with_depth=True)
    label, near = zbuffer(art)
    rest, _ = zbuffer(points)
    return np.stack([label == 2, label == 1, np.where(label > 0, 1.0 + (pose.distance - near), 0.0),
                     rest == 2]).astype(np.float32)


def test_layered_drawings_are_one_zbuffer_each():
    rng = np.random.default_rng(3)
    pts = tied_points(rng, 600)
    door = pts[:, 0] > 0.2
    other = (pts[:, 2] > 0.4) & ~door
    tilted = CameraPose(25.0, 15.0, -5.0, 45.0, 2.8)
    window = object_window(pts, FRONT)
    hinge = MotionParams("revolute", [0, 0, 1], [0.8, -0.3, 0], 1.0)
    slide = MotionParams("prismatic", [0, -1, 0], [0, 0, 0], 0.3)
    items = [(door, MotionParams(hinge.type, hinge.axis, hinge.origin, m), pose)
             for m in (0.0, 0.4, 1.2) for pose in (FRONT, tilted)]
    items += [(other, slide, FRONT), (other, slide.scaled(2.0), tilted),
              (np.zeros(len(pts), bool), slide, FRONT), (np.ones(len(pts), bool), hinge, tilted)]
    for win in (window, Window()):
        got = draw_hypotheses(pts, items, VIEW_SIZE, win)
        assert got.shape == (len(items), 4, VIEW_SIZE, VIEW_SIZE)
        for k, (mov, motion, pose) in enumerate(items):
            assert np.array_equal(got[k], reference_drawing(pts, mov, motion, pose, VIEW_SIZE, win)), k


def sequential_pattern_search(f, x0, steps, free, min_scale=0.125, max_evals=150):
    """The search one evaluation at a time, as it was written first (the reference)."""
    x = np.asarray(x0, dtype=np.float64)
    fx, scale, evals = f(x), 1.0, 1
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


def test_searches_side_by_side_take_the_path_of_one_search_each():
    from ca2t_core.refinement.render_compare import pattern_search, refine_view, refine_views

    def bumpy(x):
        return float(-np.sum((x - [1.3, -0.7, 0.2]) ** 2) + 0.3 * np.sin(5 * x).sum())
    for max_evals in (7, 40, 150):
        want = sequential_pattern_search(bumpy, [0, 0, 0], np.array([0.5, 0.4, 0.3]), [0, 1, 2], max_evals=max_evals)
        got = pattern_search(bumpy, [0, 0, 0], np.array([0.5, 0.4, 0.3]), [0, 1, 2], max_evals=max_evals)
        assert np.array_equal(got[0], want[0]) and got[1] == want[1]
    rng = np.random.default_rng(6)
    pts = tied_points(rng, 400)
    door = pts[:, 0] > 0.3
    truth = MotionParams("revolute", [0, 0, 1], [0.8, -0.3, 0], 0.7)
    shown = pts.copy()
    shown[door] = apply_motion(pts[door], truth)
    sil, part = render_masks(shown, door, CameraPose(8.0, 5.0, 0.0, 40.0, 3.0), 64)
    targets = Targets(sil.astype(np.float32), part.astype(np.float32))
    scenes = [ArticulatedScene(pts, door, MotionParams("revolute", [0, 0, 1], [0.8, -0.3, 0], 0.3), targets),
              ArticulatedScene(pts, door, MotionParams("revolute", [0, 0, -1], [0.8, -0.3, 0], 0.3), targets),
              ArticulatedScene(pts, pts[:, 2] > 0.5, MotionParams("prismatic", [0, -1, 0], [0, 0, 0], 0.1), targets)]
    start = View(0.0, 0.0, 0.0, 40.0, 1.2, 0.3)
    for camera, evals in ((True, 60), (False, 12)):
        together = refine_views([(s, start, evals) for s in scenes], camera=camera)
        for scene, (view, score) in zip(scenes, together, strict=True):
            t = scene.motion.type
            steps = np.concatenate([render_compare.CAMERA_STEPS, [render_compare.MAGNITUDE_STEP[t]]])
            free = ([0, 1, 2, 3, 4] if camera else []) + [5]
            def score_of(x, scene=scene, t=t):
                return scene.score(View.of(render_compare._clip(x, t)))
            x, fx = sequential_pattern_search(score_of, render_compare._clip(start.vector(), t), steps, free,
                                              max_evals=evals)
            assert view == View.of(render_compare._clip(x, t)) and score == fx
            assert refine_view(scene, start, camera=camera, max_evals=evals) == (view, score)
