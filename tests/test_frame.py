"""Canonical frame conversions and normalization, including motions through normalization."""
import numpy as np
import pytest

from ca2t_core.geometry.frame import (
    CANONICAL_TO_PARTNET,
    PARTNET_TO_CANONICAL,
    Normalization,
    canonical_to_partnet,
    partnet_to_canonical,
)
from ca2t_core.geometry.motion import MotionParams, apply_motion


def test_partnet_axes_map_to_the_canonical_frame():
    # PartNet-Mobility: y up, front towards +z. Canonical: z up, front towards -y.
    np.testing.assert_allclose(partnet_to_canonical([[0, 1, 0]]), [[0, 0, 1]])   # up
    np.testing.assert_allclose(partnet_to_canonical([[0, 0, 1]]), [[0, -1, 0]])  # front
    np.testing.assert_allclose(partnet_to_canonical([[1, 0, 0]]), [[1, 0, 0]])   # right stays


def test_partnet_round_trip_and_matrices_agree():
    p = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_allclose(canonical_to_partnet(partnet_to_canonical(p)), p)
    np.testing.assert_allclose(p @ PARTNET_TO_CANONICAL[:3, :3].T, partnet_to_canonical(p))
    np.testing.assert_allclose(CANONICAL_TO_PARTNET @ PARTNET_TO_CANONICAL, np.eye(4))
    assert np.linalg.det(PARTNET_TO_CANONICAL[:3, :3]) == pytest.approx(1.0)  # a rotation, no mirror


def test_normalization_puts_the_box_in_the_unit_cube():
    pts = np.random.default_rng(1).uniform([-3, 10, 2], [5, 12, 3], (500, 3))
    n = Normalization.from_points(pts)
    q = n.apply(pts)
    lo, hi = q.min(0), q.max(0)
    np.testing.assert_allclose((lo + hi) / 2, 0, atol=1e-12)
    assert (hi - lo).max() == pytest.approx(1.0)
    np.testing.assert_allclose(n.invert(q), pts)
    np.testing.assert_allclose(np.c_[pts, np.ones(500)] @ n.matrix().T, np.c_[q, np.ones(500)])
    assert Normalization.from_dict(n.to_dict()) == n
    with pytest.raises(ValueError):
        Normalization.from_points(np.zeros((0, 3)))
    with pytest.raises(ValueError):
        Normalization.from_points(np.ones((4, 3)))


@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_motion_commutes_with_normalization(kind):
    rng = np.random.default_rng(2)
    pts = rng.uniform([-3, 10, 2], [5, 12, 3], (100, 3))
    n = Normalization.from_points(pts)
    m = MotionParams(kind, [0.2, -0.5, 0.8], [1.0, 11.0, 2.5], 2.0 if kind == "prismatic" else 0.9)
    moved_then_normalized = n.apply(apply_motion(pts, m))
    mn = n.motion_to_normalized(m)
    normalized_then_moved = apply_motion(n.apply(pts), mn)
    np.testing.assert_allclose(normalized_then_moved, moved_then_normalized, atol=1e-12)
    np.testing.assert_allclose(mn.axis, m.axis)
    if kind == "prismatic":
        assert mn.magnitude == pytest.approx(m.magnitude * n.scale)
    else:
        assert mn.magnitude == pytest.approx(m.magnitude)
    back = n.motion_from_normalized(mn)
    np.testing.assert_allclose(back.origin, m.origin, atol=1e-12)
    assert back.magnitude == pytest.approx(m.magnitude)


def test_motion_through_partnet_conversion():
    # a motion defined on PartNet-Mobility coordinates, re-expressed by rotating axis and origin
    p = np.random.default_rng(3).normal(size=(30, 3))
    m_pn = MotionParams("revolute", [0, 1, 0], [0.3, 0, -0.2], 0.6)
    r = PARTNET_TO_CANONICAL[:3, :3]
    m_c = MotionParams("revolute", r @ m_pn.axis, r @ m_pn.origin, m_pn.magnitude)
    np.testing.assert_allclose(partnet_to_canonical(apply_motion(p, m_pn)),
                               apply_motion(partnet_to_canonical(p), m_c), atol=1e-12)
