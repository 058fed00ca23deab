"""Metrics on hand-made cases with known answers."""
import math

import numpy as np
import pytest

from ca2t_core.geometry.motion import MotionParams
from ca2t_core.model.metrics import (
    METRIC_KEYS,
    SampleResult,
    aggregate,
    articulate,
    axis_error_deg,
    chamfer_distance,
    f1_score,
    mag_p_error,
    mag_r_error_deg,
    nearest_both_ways,
    origin_l1,
    pose_accuracy,
    score_sample,
    seg_accuracy,
    type_accuracy,
)


def rev(axis=(0, 0, 1), origin=(0, 0, 0), mag=1.0):
    return MotionParams("revolute", axis, origin, mag)


def pri(axis=(0, -1, 0), mag=0.3):
    return MotionParams("prismatic", axis, (0, 0, 0), mag)


def test_pose_and_type_accuracy():
    assert pose_accuracy([0, 10, 29.9, 30, 90]) == pytest.approx(0.6)
    assert pose_accuracy([5, 50], threshold=60) == 1.0
    assert math.isnan(pose_accuracy([]))
    assert type_accuracy(["revolute", "prismatic", "revolute"], ["revolute", "revolute",
                                                                 "revolute"]) == pytest.approx(2 / 3)


def test_axis_error_canonicalizes_sign_and_counts_flips():
    e = axis_error_deg([[0, 0, 1], [0, 0, -1], [0, 0, 1], [1, 0, 0], [0, 0, 2]],
                       [1.0, -1.0, 1.0, 1.0, 1.0],
                       [[0, 0, 1], [0, 0, 1], [0, 0, -1], [0, 0, 1], [0, 1, 1]],
                       [0.5, 0.5, 1.0, 1.0, 1.0])
    # same; (-a, -m) == (a, m); flipped axis with same sign is 180; perpendicular; 45 degrees
    np.testing.assert_allclose(e, [0, 0, 180, 90, 45], atol=1e-9)


def test_origin_and_magnitude_errors():
    np.testing.assert_allclose(origin_l1([[0, 0, 0], [1, 1, 1]], [[0.1, -0.2, 0.3], [1, 1, 1]]), [0.6, 0.0])
    np.testing.assert_allclose(mag_r_error_deg([np.pi / 2, -np.pi / 2], [np.pi / 4, np.pi / 2]), [45.0, 0.0])
    np.testing.assert_allclose(mag_p_error([0.5, -0.2], [0.3, 0.2]), [0.2, 0.0])


def test_seg_accuracy():
    assert seg_accuracy([1, 0, 1, 1], [1, 1, 1, 0]) == 0.5
    assert seg_accuracy(np.ones(1000, bool), np.r_[np.ones(900, bool), np.zeros(100, bool)]) == pytest.approx(0.9)


def test_chamfer_and_nearest_distances():
    a = np.array([[0, 0, 0], [1, 0, 0]], float)
    b = np.array([[0, 0, 0.5]], float)
    ab, ba = nearest_both_ways(a, b)
    np.testing.assert_allclose(ab, [0.5, math.sqrt(1.25)])
    np.testing.assert_allclose(ba, [0.5])
    assert chamfer_distance(a, b) == pytest.approx((0.5 + math.sqrt(1.25)) / 2 + 0.5)
    assert chamfer_distance(a, a) == pytest.approx(0.0, abs=1e-7)
    # a flat cloud shifted by d along its normal: every nearest neighbour is d away
    p = np.random.default_rng(0).uniform(-0.5, 0.5, (3000, 3)) * [1, 1, 0]
    assert chamfer_distance(p, p + [0, 0, 0.25]) == pytest.approx(0.5, rel=1e-9)
    q = np.random.default_rng(1).uniform(-0.5, 0.5, (700, 3))
    d = np.sqrt(((p[:, None] - q[None]) ** 2).sum(-1))
    pq, qp = nearest_both_ways(p, q, chunk=97)
    np.testing.assert_allclose(pq, d.min(1), atol=1e-9)
    np.testing.assert_allclose(qp, d.min(0), atol=1e-9)


def test_f1_score():
    gt = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], float)
    pred = np.array([[0, 0, 0.05], [1, 0, 0.05], [10, 0, 0]], float)
    # precision 2/3, recall 2/4
    assert f1_score(pred, gt) == pytest.approx(2 * (2 / 3) * 0.5 / (2 / 3 + 0.5))
    assert f1_score(gt, gt) == 1.0
    assert f1_score(gt + 5, gt) == 0.0
    assert f1_score(pred, gt, threshold=20) == 1.0


def test_articulate_and_score_sample():
    pts = np.array([[0.5, 0, 0], [0, 0, 0.2], [-0.3, 0.1, 0]], float)
    moving = np.array([True, False, False])
    m = rev(mag=np.pi / 2)
    np.testing.assert_allclose(articulate(pts, moving, m), [[0, 0.5, 0], [0, 0, 0.2], [-0.3, 0.1, 0]], atol=1e-12)
    # a perfect prediction, once with the flipped equivalent motion
    flipped = MotionParams("revolute", [0, 0, -1], [0, 0, 0], -np.pi / 2)
    r = score_sample(3.0, flipped, m, pts, moving, moving)
    assert r.seg_acc == 1.0 and r.chamfer == pytest.approx(0.0, abs=1e-7) and r.f1 == 1.0
    # the complementary part moved: every point is mislabelled
    r = score_sample(3.0, m, m, pts, np.array([False, True, True]), moving)
    assert r.seg_acc == 0.0 and r.chamfer > 0.1


def test_aggregate_keys_subsets_and_empties():
    results = [
        SampleResult(10.0, rev(origin=(0.1, 0, 0), mag=0.5), rev(mag=1.0), seg_acc=1.0, chamfer=0.1, f1=1.0),
        SampleResult(40.0, pri(mag=0.3), rev(mag=np.pi / 2), seg_acc=0.5, chamfer=0.3, f1=0.5),
        SampleResult(20.0, pri(mag=-0.1, axis=(0, 1, 0)), pri(mag=0.3), seg_acc=0.75, chamfer=0.2, f1=0.0),
    ]
    out = aggregate(results)
    assert tuple(out) == METRIC_KEYS and out["n"] == 3
    assert out["pose_acc30"] == pytest.approx(2 / 3)
    assert out["type_acc"] == pytest.approx(2 / 3)
    # axes: 0; (0,-1,0) vs (0,0,1) = 90; canonical pred (0,-1,0) vs (0,-1,0) = 0
    assert out["axis_err_deg"] == pytest.approx(30.0)
    assert out["origin_l1"] == pytest.approx(0.1)               # predicted-revolute only
    # GT revolute: |0.5 - 1.0| rad and |0.3 - pi/2| (the number as it is) -> degrees
    assert out["mag_r_err_deg"] == pytest.approx(np.degrees((0.5 + (np.pi / 2 - 0.3)) / 2))
    assert out["mag_p_err"] == pytest.approx(0.2)
    assert out["seg_acc"] == pytest.approx(0.75)
    assert out["chamfer"] == pytest.approx(0.2) and out["f1_01"] == pytest.approx(0.5)

    only_prismatic = aggregate([results[2]])
    assert only_prismatic["origin_l1"] is None and only_prismatic["mag_r_err_deg"] is None
    assert only_prismatic["mag_p_err"] == pytest.approx(0.2)
    empty = aggregate([])
    assert empty["n"] == 0 and all(empty[k] is None for k in METRIC_KEYS if k != "n")
    no_recon = aggregate([SampleResult(5.0, rev(), rev())])
    assert no_recon["chamfer"] is None and no_recon["seg_acc"] is None and no_recon["pose_acc30"] == 1.0


# ---- success: each condition on its own --------------------------------------------------------
def _turned(axis, deg, about=(1.0, 0.0, 0.0)):
    """``axis`` turned by ``deg`` degrees about ``about``."""
    from ca2t_core.geometry.motion import rotation_matrix
    return rotation_matrix(np.asarray(about, float), math.radians(deg)) @ np.asarray(axis, float)


def test_joint_matches_checks_each_condition_on_its_own():
    from ca2t_core.model.metrics import SUCCESS_AXIS_DEG, SUCCESS_ORIGIN, joint_matches
    gt = rev(origin=(0.3, -0.2, 0.0), mag=1.0)
    assert joint_matches(rev(origin=(0.3, -0.2, 0.0), mag=0.4), gt)           # magnitude is not scored
    # type
    assert not joint_matches(MotionParams("prismatic", gt.axis, gt.origin, 1.0), gt)
    # axis: within the tolerance, past it, reversed (another motion), reversed with the sign (the same)
    assert joint_matches(rev(_turned((0, 0, 1), SUCCESS_AXIS_DEG - 1), (0.3, -0.2, 0.0)), gt)
    assert not joint_matches(rev(_turned((0, 0, 1), SUCCESS_AXIS_DEG + 1), (0.3, -0.2, 0.0)), gt)
    assert not joint_matches(rev((0, 0, -1), (0.3, -0.2, 0.0), 1.0), gt)
    assert joint_matches(rev((0, 0, -1), (0.3, -0.2, 0.0), -1.0), gt)
    # origin: the true one's distance to the predicted line, not to the predicted point
    assert joint_matches(rev(origin=(0.3, -0.2, 0.7)), gt)                    # along the axis
    assert joint_matches(rev(origin=(0.3 + SUCCESS_ORIGIN * 0.8, -0.2, 0.0)), gt)
    assert not joint_matches(rev(origin=(0.3 + SUCCESS_ORIGIN * 1.2, -0.2, 0.0)), gt)
    # prismatic: the origin is not scored, the direction is
    assert joint_matches(pri(mag=0.1), MotionParams("prismatic", (0, -1, 0), (0.5, 0.5, 0.5), 0.3))
    assert not joint_matches(pri((0, 1, 0), 0.1), pri())
    # a magnitude of 0 counts as positive
    assert joint_matches(rev(origin=(0.3, -0.2, 0.0), mag=0.0), gt)
    assert not joint_matches(rev((0, 0, -1), (0.3, -0.2, 0.0), 0.0), gt)


def test_is_success_needs_the_exact_set_of_moving_parts_and_the_joint():
    from ca2t_core.model.metrics import is_success
    gt = rev(origin=(0.3, -0.2, 0.0))
    right = np.array([False, True, False])
    assert is_success(right, right, gt, gt)
    assert not is_success(np.array([False, True, True]), right, gt, gt)        # one part too many
    assert not is_success(np.array([False, False, False]), right, gt, gt)      # none
    assert not is_success(np.array([True, False, False]), right, gt, gt)       # another part
    assert not is_success(right, right, rev(origin=(0.5, -0.2, 0.0)), gt)      # parts right, joint wrong
