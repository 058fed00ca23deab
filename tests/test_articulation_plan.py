"""The pure side of applying a prediction: face selection, pivot, keyframes, frames, URDF object."""
import numpy as np
import pytest

from ca2t_core.editing.articulation_plan import (
    KeyframeSettings,
    articulated_result,
    axis_arrow_matrix,
    camera_matrix_world,
    joint_limits,
    keyframes,
    motion_in_frame,
    moving_triangles,
    part_transform,
    pivot_point,
    polygon_parts,
    polygon_selection,
    select_moving_parts,
    similarity_scale,
    transform_matrix,
    transform_points,
    triangle_areas,
    value_at_frame,
)
from ca2t_core.geometry.articulated import Mesh
from ca2t_core.geometry.camera import CameraPose
from ca2t_core.geometry.frame import Normalization
from ca2t_core.geometry.motion import MotionParams, apply_motion, rotation_matrix


def _random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_moving_triangles_follow_their_part():
    parts = np.array([0, 2, 1, 2, 0])
    moving = np.array([False, False, True])
    assert moving_triangles(parts, moving).tolist() == [False, True, False, True, False]
    with pytest.raises(ValueError):
        moving_triangles(np.array([3]), moving)


def test_polygon_moves_with_the_majority_of_its_area():
    # polygon 0: two triangles, the big one moving; polygon 1: the big one resting; polygon 2: one tri.
    tri_polygon = np.array([0, 0, 1, 1, 2])
    tri_moving = np.array([True, False, False, True, True])
    area = np.array([3.0, 1.0, 3.0, 1.0, 0.5])
    assert polygon_selection(tri_polygon, tri_moving, area, 4).tolist() == [True, False, True, False]


def test_selected_parts_always_leave_a_body_and_a_part():
    prob = np.array([0.2, 0.9, 0.4])
    assert select_moving_parts([False, True, False], prob).tolist() == [False, True, False]
    assert select_moving_parts([False, False, False], prob).tolist() == [False, True, False]
    assert select_moving_parts([True, True, True], prob).tolist() == [False, True, True]
    from ca2t_core.errors import InputError
    with pytest.raises(InputError, match="one piece.*Separate > By Loose Parts"):  # the user's to fix
        select_moving_parts([True], [1.0])


def test_polygon_part_is_the_part_of_its_largest_triangle():
    tri_polygon = np.array([1, 0, 1, 0, 2])
    tri_parts = np.array([4, 5, 6, 7, 8])
    area = np.array([1.0, 2.0, 3.0, 1.0, 0.1])
    assert polygon_parts(tri_polygon, tri_parts, area, 3).tolist() == [5, 6, 8]


def test_triangle_areas():
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 3, 0.0]])
    assert triangle_areas(v, [[0, 1, 2]])[0] == pytest.approx(3.0)


def test_revolute_pivot_is_on_the_axis_next_to_the_part():
    motion = MotionParams("revolute", [0, 0, 1], [0.3, -0.5, -4.0], 1.0)
    door = np.array([[0.3, -0.5, 0.0], [0.9, -0.55, 1.0]])
    p = pivot_point(motion, door)
    np.testing.assert_allclose(p, [0.3, -0.5, 0.5])  # on the axis, at the door's mid height
    slide = MotionParams("prismatic", [0, -1, 0], [9, 9, 9], 0.2)
    np.testing.assert_allclose(pivot_point(slide, door), door.mean(0))


def test_keyframes_rest_to_magnitude_with_loop_and_extrapolation():
    s = KeyframeSettings(1, 48)
    assert keyframes(0.8, s) == [(1, 0.0), (48, 0.8)]
    s = KeyframeSettings(10, 20, loop=True, extrapolate=1.5)
    assert keyframes(0.8, s) == [(10, 0.0), (20, pytest.approx(1.2)), (30, 0.0)]
    assert s.last_frame == 30
    assert value_at_frame(0.8, s, 15) == pytest.approx(0.6)
    assert value_at_frame(0.8, s, 25) == pytest.approx(0.6)
    assert joint_limits(0.8, s) == (0.0, pytest.approx(1.2))
    assert joint_limits(-0.5, KeyframeSettings()) == (-0.5, 0.0)
    with pytest.raises(ValueError):
        KeyframeSettings(5, 5)


@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_part_transform_reproduces_the_motion(kind):
    rng = np.random.default_rng(1)
    motion = MotionParams(kind, rng.normal(size=3), rng.normal(size=3), 0.7)
    part = rng.normal(size=(20, 3))
    pivot = pivot_point(motion, part)
    local = part - pivot  # the part's mesh, stored relative to its origin
    for t in (0.0, 0.3, 1.0, 1.8):
        loc, aa = part_transform(kind, motion.axis, pivot, t * motion.magnitude)
        moved = transform_points(transform_matrix(loc, aa), local)
        np.testing.assert_allclose(moved, apply_motion(part, motion, t), atol=1e-9)


def test_motion_in_frame_commutes_with_the_change_of_frame():
    rng = np.random.default_rng(2)
    m = np.eye(4)
    m[:3, :3] = _random_rotation(rng) * 2.5
    m[:3, 3] = rng.normal(size=3)
    assert similarity_scale(m) == pytest.approx(2.5)
    pts = rng.normal(size=(10, 3))
    for kind in ("revolute", "prismatic"):
        motion = MotionParams(kind, rng.normal(size=3), rng.normal(size=3), 0.4)
        in_b = motion_in_frame(motion, m)
        np.testing.assert_allclose(transform_points(m, apply_motion(pts, motion)),
                                   apply_motion(transform_points(m, pts), in_b), atol=1e-9)
    squash = np.diag([1.0, 2.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="non-uniform"):
        motion_in_frame(MotionParams("revolute", [1, 0, 0], [0, 0, 0], 1.0), squash)


def test_camera_of_a_pose_sees_the_raw_mesh_as_the_pose_sees_the_normalized_one():
    rng = np.random.default_rng(3)
    raw = rng.uniform(-3, 5, size=(50, 3))
    norm = Normalization.from_points(raw)
    pose = CameraPose(30.0, 20.0, 10.0, 40.0, 2.2)
    cam = camera_matrix_world(pose, norm)
    # Projection with the world camera: into camera frame (inverse matrix), pinhole with the fov.
    inv = np.linalg.inv(cam)
    pc = transform_points(inv, raw)
    f = pose.focal_px(100)
    uv = np.stack([50 + f * pc[:, 0] / -pc[:, 2], 50 - f * pc[:, 1] / -pc[:, 2]], axis=1)
    expected, _ = pose.project(norm.apply(raw), 100, 100)
    np.testing.assert_allclose(uv, expected, atol=1e-8)


def test_axis_arrow_points_along_the_axis():
    for axis in ([0, 0, 1], [0, 0, -1], [1, 2, -0.5]):
        m = axis_arrow_matrix(axis, [1, 2, 3], 0.5)
        tip = transform_points(m, [[0, 0, 1]])[0]
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        np.testing.assert_allclose(tip, np.array([1, 2, 3]) + 0.5 * a, atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(m[:3, :3]), 0.125, atol=1e-12)


def test_articulated_result_holds_the_predicted_joint():
    body = Mesh(np.eye(3), np.array([[0, 1, 2]]), np.zeros(1, np.int32))
    part = Mesh(np.eye(3) + 1, np.array([[0, 1, 2]]), np.zeros(1, np.int32))
    motion = MotionParams("revolute", [0, 0, 2], [1, 0, 0], 1.2)
    obj = articulated_result("cab", body, part, motion, 0.0, 1.2)
    (joint,) = obj.joints
    assert (joint.parent, joint.child, joint.type) == ("link_0", "link_1", "revolute")
    assert (joint.lower, joint.upper) == (0.0, 1.2)
    moved = obj.mesh({"link_1": joint.motion(1.2)})
    np.testing.assert_allclose(moved.vertices[3:], apply_motion(part.vertices, motion), atol=1e-12)
    r = rotation_matrix([0, 0, 1], 1.2)
    np.testing.assert_allclose(joint.motion(1.2).matrix()[:3, :3], r)


def test_articulated_result_round_trips_through_the_partnet_writer(tmp_path):
    from ca2t_core.data.procedural.primitives import box
    from ca2t_core.formats.partnet import load_object, write_object
    from ca2t_core.geometry.articulated import Material
    mat = Material("wood", (0.6, 0.4, 0.2))
    body = box([-0.5, -0.3, 0.0], [0.5, 0.3, 1.0], mat)
    door = box([-0.5, -0.34, 0.0], [0.5, -0.31, 1.0], mat)
    motion = MotionParams("revolute", [0, 0, 1], [-0.5, -0.32, 0.0], 1.1)
    write_object(articulated_result("cab", body, door, motion, 0.0, 1.1), tmp_path / "cab")
    back = load_object(tmp_path / "cab")
    (joint,) = back.joints
    assert joint.type == "revolute"
    assert (joint.lower, joint.upper) == (pytest.approx(0.0), pytest.approx(1.1))
    np.testing.assert_allclose(joint.axis, motion.axis, atol=1e-9)
    moved = apply_motion(back.link(joint.child).mesh.vertices, joint.motion(0.8))
    expected = apply_motion(back.link(joint.child).mesh.vertices, motion, 0.8 / 1.1)
    np.testing.assert_allclose(moved, expected, atol=1e-6)
    np.testing.assert_allclose(np.sort(back.link(joint.child).mesh.vertices, axis=0),
                               np.sort(door.vertices, axis=0), atol=1e-6)
