"""The multi-start camera fit: from a guess off by a few tens of degrees it finds the camera whose
rest silhouette matches the object mask, searches the guess's own basin first, and keeps
distinct cameras."""
import numpy as np

from ca2t_core.geometry.camera import CameraPose, fit_distance, rotation_error_deg
from ca2t_core.refinement.camera_fit import fit_cameras, start_poses
from ca2t_core.refinement.render_compare import Targets, render_masks


def _l_shape(n=4000, seed=0):
    """An L of two boxes: no symmetry a silhouette could confuse."""
    rng = np.random.default_rng(seed)
    a = rng.uniform([-0.5, -0.2, -0.5], [0.5, 0.2, -0.1], (n // 2, 3))
    b = rng.uniform([-0.5, -0.2, -0.1], [-0.1, 0.2, 0.5], (n // 2, 3))
    return np.concatenate([a, b])


def test_the_fit_recovers_a_camera_the_guess_missed():
    pts = _l_shape()
    truth = CameraPose(30.0, 20.0, 0.0, 40.0, fit_distance(float(np.linalg.norm(pts, axis=1).max()), 40.0))
    silhouette, _ = render_masks(pts, np.zeros(len(pts), bool), truth)
    guess = CameraPose(12.0, 8.0, 0.0, 40.0, truth.distance)
    cams = fit_cameras(pts, Targets(silhouette.astype(np.float32)), guess)
    assert rotation_error_deg(guess, truth) > 15
    assert rotation_error_deg(cams[0][0], truth) < 6
    assert all(rotation_error_deg(a, b) >= 15 for (a, _), (b, _) in zip(cams, cams[1:], strict=False))


def test_the_starts_cover_flips_and_begin_with_the_guess():
    guess = CameraPose(20.0, 10.0, 5.0, 40.0, 2.5)
    starts = start_poses(guess)
    assert starts[0] == guess
    angles = {(round(p.azimuth) % 360, round(p.elevation)) for p in starts}
    assert (200, 10) in angles          # front / back
    assert (340, 10) in angles          # left / right (the mirror)
    assert (20, -10) in angles          # the opposite elevation
    assert len(starts) == 32
