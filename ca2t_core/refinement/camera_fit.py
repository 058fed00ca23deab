"""A camera that holds: the rest-state silhouette aligned with the photo's object mask from many
starts, before any joint is chosen.

    cameras = fit_cameras(points, targets, guess)     # [(CameraPose, silhouette score)], best first

The pose branch's first guess is within 30 degrees for 80-87% of held-out images; a local search
from it cannot leave the wrong basin (a back view read as a front view, a left view as a right
one). Here the silhouette of the object at rest is scored (soft IoU, ``render_compare``) from
:data:`AZIMUTH_OFFSETS` around the guess and around its mirror image (azimuth negated), at its
elevation and the opposite one, each framed to the target's size; the best
:data:`SEARCHED_STARTS` are searched locally over azimuth, elevation, in-plane, fov and framing
(``refine_views``, batched), and the distinct best cameras come back. The guess itself is always
one start, so the fit never scores below it.
"""
from __future__ import annotations

import numpy as np

from ..geometry.camera import CameraPose, rotation_error_deg
from ..geometry.motion import REVOLUTE, MotionParams
from .render_compare import ArticulatedScene, Targets, View, initial_margins, refine_views, score_views

__all__ = ["AZIMUTH_OFFSETS", "SEARCHED_STARTS", "fit_cameras", "start_poses"]

AZIMUTH_OFFSETS = (0.0, 45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 180.0)
SEARCHED_STARTS = 3
SEARCH_EVALS = 60
DISTINCT_DEG = 15.0      # cameras closer than this count as one


def start_poses(guess: CameraPose) -> list:
    """The guess first, then every azimuth offset around it and around its mirror (azimuth
    negated), at its elevation and the opposite one; in-plane, fov and distance the guess's."""
    out = []
    for az in (guess.azimuth, -guess.azimuth):
        for el in (guess.elevation, -guess.elevation):
            for off in AZIMUTH_OFFSETS:
                pose = CameraPose(az + off, el, guess.inplane, guess.fov, guess.distance)
                if not any(rotation_error_deg(pose, p) < 1.0 for p in out):
                    out.append(pose)
    return out


def fit_cameras(points, targets: Targets, guess: CameraPose, keep: int = 3, starts: int = SEARCHED_STARTS,
                evals: int = SEARCH_EVALS) -> list:
    """[(CameraPose, score)] of at most ``keep`` distinct cameras, best first: the rest-state
    ``points`` (N, 3, normalized) seen against ``targets.object`` (``render_compare.Targets``),
    from :func:`start_poses` of ``guess``, the best ``starts`` searched locally."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    still = MotionParams(REVOLUTE, np.array([0.0, 0.0, 1.0]), np.zeros(3), 0.0)
    scene = ArticulatedScene(pts, np.zeros(len(pts), bool), still, Targets(targets.object, None, targets.estimated))
    poses = start_poses(guess)
    margins = initial_margins([(scene, p, 0.0) for p in poses])
    views = [View(p.azimuth, p.elevation, p.inplane, p.fov, float(m), 0.0) for p, m in zip(poses, margins, strict=True)]
    scores = score_views([(scene, v) for v in views])
    order = list(np.argsort(-scores, kind="stable")[:starts])
    if 0 not in order:            # the guess is always searched
        order[-1] = 0
    found = refine_views([(scene, views[k], evals) for k in order], camera=True, magnitude=False)
    # The guess's own basin first: a silhouette does not tell a box's front from its back (the
    # pose branch, which reads the appearance, does); the other starts follow by score, as
    # cameras for a judge that reads the photo to choose among.
    first = order.index(0)
    found = [found[first]] + sorted(found[:first] + found[first + 1:], key=lambda r: -r[1])
    out = []
    for view, score in found:
        pose = scene.pose(view)
        if not any(rotation_error_deg(pose, p) < DISTINCT_DEG for p, _ in out):
            out.append((pose, float(score)))
        if len(out) == keep:
            break
    return out
