"""Motion parameters: hinges stay put, drawers slide, (a, m) == (-a, -m), interpolation."""
import numpy as np
import pytest

from ca2t_core.geometry.motion import MotionParams, apply_motion, keyframe_magnitudes, rotation_matrix

# a door on the front (-Y) face, hinged on its left edge (x = -0.4) along +Z
HINGE_ORIGIN = np.array([-0.4, -0.5, 0.0])
DOOR = np.array([[-0.4, -0.5, -0.3], [0.4, -0.5, -0.3], [0.4, -0.5, 0.3], [-0.4, -0.5, 0.3], [0.0, -0.5, 0.0]])


def door_motion(mag):
    return MotionParams("revolute", [0, 0, 1], HINGE_ORIGIN, mag)


def test_rotation_matrix_right_hand_rule():
    r = rotation_matrix([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    r = rotation_matrix([0, 0, 5], 0.7)                           # axis need not be unit
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_door_stays_on_its_hinge():
    on_axis = HINGE_ORIGIN + np.outer(np.linspace(-1, 1, 7), [0, 0, 1])
    for mag in (0.3, -1.2, np.pi):
        np.testing.assert_allclose(apply_motion(on_axis, door_motion(mag)), on_axis, atol=1e-12)
        moved = apply_motion(DOOR, door_motion(mag))
        # distances to the hinge axis and heights are preserved
        rad0 = np.linalg.norm((DOOR - HINGE_ORIGIN)[:, :2], axis=1)
        rad1 = np.linalg.norm((moved - HINGE_ORIGIN)[:, :2], axis=1)
        np.testing.assert_allclose(rad1, rad0, atol=1e-12)
        np.testing.assert_allclose(moved[:, 2], DOOR[:, 2], atol=1e-12)


def test_door_opens_outwards_with_negative_magnitude_about_plus_z():
    moved = apply_motion(DOOR, door_motion(-np.pi / 2))
    # the free edge (x = 0.4) swings to the front: y = -0.5 - 0.8
    np.testing.assert_allclose(moved[1], [-0.4, -1.3, -0.3], atol=1e-12)


def test_drawer_slides_along_its_axis():
    drawer = np.random.default_rng(0).uniform(-0.3, 0.3, (50, 3))
    m = MotionParams("prismatic", [0, -2, 0], [9, 9, 9], 0.25)   # origin is irrelevant
    moved = apply_motion(drawer, m)
    np.testing.assert_allclose(moved - drawer, np.tile([0, -0.25, 0], (50, 1)), atol=1e-12)
    np.testing.assert_allclose(m.axis, [0, -1, 0])


@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_canonical_flip_gives_identical_points(kind):
    pts = np.random.default_rng(1).normal(size=(40, 3))
    m = MotionParams(kind, [0.3, -0.2, 0.9], [0.1, 0.2, -0.3], -0.8)
    c = m.canonical()
    assert c.magnitude == pytest.approx(0.8) and np.allclose(c.axis, -m.axis)
    np.testing.assert_allclose(apply_motion(pts, c), apply_motion(pts, m), atol=1e-12)
    assert c.canonical() is c


def test_interpolation_and_extrapolation():
    m = door_motion(1.0)
    p = DOOR[1:2]
    np.testing.assert_allclose(apply_motion(p, m, t=0.0), p, atol=1e-12)
    half_twice = apply_motion(apply_motion(p, m, t=0.5), m, t=0.5)
    np.testing.assert_allclose(half_twice, apply_motion(p, m), atol=1e-12)
    np.testing.assert_allclose(apply_motion(p, m, t=2.0), apply_motion(p, door_motion(2.0)), atol=1e-12)
    d = MotionParams("prismatic", [1, 0, 0], [0, 0, 0], 0.2)
    np.testing.assert_allclose(apply_motion(p, d, t=1.5) - p, [[0.3, 0, 0]], atol=1e-12)


def test_keyframe_magnitudes():
    m = door_motion(1.0)
    np.testing.assert_allclose(keyframe_magnitudes(m, 5), [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(keyframe_magnitudes(m, 3, extrapolate=2.0), [0, 1, 2])
    loop = keyframe_magnitudes(m, 5, loop=True)
    assert loop[0] == 0 and loop[-1] == 0 and loop.max() == 1.0 and len(loop) == 5
    with pytest.raises(ValueError):
        keyframe_magnitudes(m, 1)


def test_validation_and_dict_round_trip():
    with pytest.raises(ValueError):
        MotionParams("twist", [0, 0, 1], [0, 0, 0], 1.0)
    with pytest.raises(ValueError):
        MotionParams("revolute", [0, 0, 0], [0, 0, 0], 1.0)
    with pytest.raises(ValueError):
        MotionParams("revolute", [0, 0, 1], [0, np.nan, 0], 1.0)
    m = door_motion(0.7)
    back = MotionParams.from_dict(m.to_dict())
    np.testing.assert_allclose(back.matrix(), m.matrix())
    assert back.type == m.type


def test_matrix_matches_apply_motion():
    m = MotionParams("revolute", [1, 1, 0], [0.2, 0, 0.1], 0.9)
    p = np.random.default_rng(2).normal(size=(10, 3))
    h = np.c_[p, np.ones(10)] @ m.matrix().T
    np.testing.assert_allclose(h[:, :3], apply_motion(p, m), atol=1e-12)


def test_canonical_origin_is_the_axis_point_closest_to_the_frame_origin():
    m = MotionParams("revolute", [0, 0, 1], [0.3, -0.2, 0.7], 0.5)
    c = m.canonical()
    np.testing.assert_allclose(c.origin, [0.3, -0.2, 0.0], atol=1e-12)
    pts = np.random.default_rng(2).normal(size=(20, 3))
    np.testing.assert_allclose(apply_motion(pts, c), apply_motion(pts, m), atol=1e-12)
