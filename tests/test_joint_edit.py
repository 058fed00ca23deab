"""Hand edits of a joint without Blender (ca2t_core.editing.joint_edit): snapping the axis to a direction,
the lines of the part's box a joint can use and cycling through them, moving the pivot, and
switching the joint type with the magnitude converted."""
import numpy as np
import pytest
from test_snap_and_verify import LEFT_HINGE, cabinet_points

from ca2t_core.editing import joint_edit
from ca2t_core.geometry.motion import PRISMATIC, REVOLUTE, MotionParams, apply_motion
from ca2t_core.refinement.joint_candidates import BodyGrid


@pytest.fixture(scope="module")
def cabinet():
    return cabinet_points()


def test_snap_axis_keeps_the_direction_of_motion_and_the_line_through_the_pivot():
    m = MotionParams(REVOLUTE, [0.2, 0.1, -0.97], [0.3, -0.2, 0.5], 1.1)
    z = joint_edit.snap_axis(m, [0.0, 0.0, 2.0])
    np.testing.assert_allclose(z.axis, [0.0, 0.0, -1.0])  # the old axis pointed down
    np.testing.assert_allclose(z.origin, m.origin)
    assert z.type == REVOLUTE and z.magnitude == pytest.approx(1.1)
    x = joint_edit.snap_axis(MotionParams(PRISMATIC, [0, 0, 1], [0, 0, 0], 0.2), [1.0, 0.0, 0.0])
    np.testing.assert_allclose(x.axis, [1.0, 0.0, 0.0])  # perpendicular: the positive direction
    with pytest.raises(ValueError):
        joint_edit.snap_axis(m, [0.0, 0.0, 0.0])


def test_move_pivot_keeps_the_axis_and_passes_through_the_point():
    m = MotionParams(REVOLUTE, [0, 0, 1], [0, 0, 0], 0.7)
    p = np.array([0.4, -0.3, 0.9])
    moved = joint_edit.move_pivot(m, p)
    np.testing.assert_allclose(apply_motion(p[None], moved)[0], p)  # the point stays put
    np.testing.assert_allclose(moved.axis, m.axis)


def test_switch_type_moves_the_farthest_point_as_far_and_comes_back():
    door = np.array([[x, y, z] for x in (0.0, 0.5) for y in (-0.33, -0.3) for z in (0.4, 1.2)])
    hinge = MotionParams(REVOLUTE, [0, 0, 1], [0.0, -0.3, 0.0], -1.2)
    slide = joint_edit.switch_type(hinge, door)
    assert slide.type == PRISMATIC
    np.testing.assert_allclose(slide.axis, hinge.axis)
    turned = np.linalg.norm(apply_motion(door, hinge) - door, axis=1).max()
    assert slide.magnitude == pytest.approx(-turned)  # the sign of the turn is kept
    back = joint_edit.switch_type(slide, door)
    assert back.type == REVOLUTE and back.magnitude == pytest.approx(hinge.magnitude)
    np.testing.assert_allclose(back.origin, hinge.origin)
    # Past a half turn no turn moves a point farther than the diameter: the slide is that, and
    # a slide longer than the diameter turns by a half turn.
    assert joint_edit.switch_type(MotionParams(REVOLUTE, [0, 0, 1], [0, -0.3, 0], 4.0), door).magnitude \
        == pytest.approx(2 * np.hypot(0.5, 0.03))
    far = joint_edit.switch_type(MotionParams(PRISMATIC, [0, 0, 1], [0, -0.3, 0], 5.0), door)
    assert far.magnitude == pytest.approx(np.pi)


def _door_motion(hinge_x, direction):
    return MotionParams(REVOLUTE, [0, 0, direction], [hinge_x, -0.3, 0.0], 1.2)


def test_edge_lines_of_a_door_turn_the_way_out_of_the_body(cabinet):
    points, labels = cabinet
    door, body = points[labels == 1], points[labels != 1]
    # The network's hinge: on the door's edge, but the wrong way round (into the cabinet).
    wrong = _door_motion(LEFT_HINGE, 1.0)
    grid = BodyGrid(body, door)
    assert grid.penetration(door, wrong) > 0.08
    lines = joint_edit.edge_joints(door, body, wrong)
    assert lines and not any(c.blocked for c in lines)
    for c in lines:
        assert c.motion.type == REVOLUTE
        assert grid.penetration(door, c.motion.scaled(1.2 / c.motion.magnitude)) <= 0.08
    # On the right line the wrong way round: the press turns it round on the same line.
    fixed = joint_edit.snapped(lines[joint_edit.next_edge(lines, wrong)], wrong)
    assert joint_edit.on_line(lines[joint_edit.next_edge(lines, wrong)], wrong)
    np.testing.assert_allclose(fixed.axis, [0.0, 0.0, -1.0], atol=1e-9)
    assert fixed.magnitude == pytest.approx(1.2)
    assert grid.penetration(door, fixed) <= 0.08


def test_next_edge_starts_at_the_nearest_line_and_goes_round(cabinet):
    points, labels = cabinet
    door, body = points[labels == 1], points[labels != 1]
    near = MotionParams(REVOLUTE, [0.05, 0.0, 1.0], [LEFT_HINGE + 0.03, -0.31, 0.0], 1.2)
    lines = joint_edit.edge_joints(door, body, near)
    first = joint_edit.next_edge(lines, near)
    m = lines[first].motion
    assert abs(m.axis[2]) == pytest.approx(1.0) and abs(m.origin[0] - LEFT_HINGE) < 0.011
    assert m.axis[2] < 0  # outward for this door (the other way, the network's, is blocked)
    seen, motion = [first], joint_edit.snapped(lines[first], near)
    for _ in range(len(lines)):
        k = joint_edit.next_edge(lines, motion)
        assert k == (seen[-1] + 1) % len(lines)
        seen.append(k)
        motion = joint_edit.snapped(lines[k], motion)
    assert seen[-1] == first  # round and back


def test_a_slide_keeps_the_box_axis_that_leaves_the_body(cabinet):
    points, labels = cabinet
    door, body = points[labels == 1], points[labels != 1]
    inward = MotionParams(PRISMATIC, [0.1, 0.95, 0.0], [0, 0, 0], 0.2)
    lines = joint_edit.edge_joints(door, body, inward)
    assert all(c.motion.type == PRISMATIC for c in lines)
    k = joint_edit.next_edge(lines, inward)
    np.testing.assert_allclose(lines[k].motion.axis, [0.0, -1.0, 0.0], atol=1e-6)  # out of the front
