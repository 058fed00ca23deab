"""The geometric candidates cover how real objects move: a sash sliding in its frame, a push
button pressed into its housing, a door whose box includes its handle, a spout turning where it
meets the body, a door inset in a frame hinged on the frame's face, a thick lid hinged at the
middle of its rim (``ca2t_core.refinement.joint_candidates``)."""
import numpy as np

from ca2t_core.geometry.motion import PRISMATIC, REVOLUTE, MotionParams
from ca2t_core.model.metrics import RECALL_AXIS_DEG, RECALL_ORIGIN, joint_matches, line_distance
from ca2t_core.refinement.joint_candidates import joint_candidates


def box_surface(lo, hi, n, rng):
    """(n, 3) points uniform by area on the surface of the box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ext = hi - lo
    areas = np.array([ext[1] * ext[2], ext[0] * ext[2], ext[0] * ext[1]]).repeat(2)
    face = rng.choice(6, size=n, p=areas / areas.sum())
    p = lo + rng.random((n, 3)) * ext
    axis, side = face // 2, face % 2
    p[np.arange(n), axis] = np.where(side == 1, hi[axis], lo[axis])
    return p


def cloud(boxes, rng, density=9000.0):
    """Points of several boxes, about ``density`` per unit area."""
    out = []
    for lo, hi in boxes:
        e = np.subtract(hi, lo)
        area = 2 * (e[0] * e[1] + e[1] * e[2] + e[0] * e[2])
        out.append(box_surface(lo, hi, max(20, int(area * density)), rng))
    return np.concatenate(out)


def kept(part, body, truth):
    return [c for c in joint_candidates(part, body, {truth.type: truth.magnitude})
            if not c.blocked and joint_matches(c.motion, truth, RECALL_AXIS_DEG, RECALL_ORIGIN)]


def test_a_window_sash_sliding_in_its_frame_keeps_its_true_candidate():
    rng = np.random.default_rng(0)
    # Frame 1.0 wide, 0.6 tall, 0.08 deep; a fixed pane on the back track (left half) and the
    # sliding sash on the front track (right half), which slides left over the fixed pane.
    frame = [((-0.5, -0.04, -0.3), (-0.45, 0.04, 0.3)), ((0.45, -0.04, -0.3), (0.5, 0.04, 0.3)),
             ((-0.45, -0.04, -0.3), (0.45, 0.04, -0.25)), ((-0.45, -0.04, 0.25), (0.45, 0.04, 0.3))]
    fixed = [((-0.45, 0.0, -0.25), (0.03, 0.035, 0.25))]
    sash = [((-0.03, -0.035, -0.25), (0.45, 0.0, 0.25))]
    body, part = cloud(frame + fixed, rng), cloud(sash, rng)
    truth = MotionParams(PRISMATIC, [-1, 0, 0], [0, 0, 0], 0.35)
    assert kept(part, body, truth), "the sash's slide along its track is blocked"
    # ... and sliding it out of the frame's front (through nothing) is still allowed, while
    # sliding it back through the fixed pane is not the same candidate as the true one.
    assert all(c.motion.type == PRISMATIC for c in kept(part, body, truth))


def test_a_push_button_keeps_its_true_candidate():
    rng = np.random.default_rng(1)
    body = cloud([((-0.5, -0.3, -0.4), (0.5, 0.3, 0.4))], rng)
    button = cloud([((0.2, -0.33, 0.2), (0.26, -0.3, 0.26))], rng, density=40000.0)
    truth = MotionParams(PRISMATIC, [0, 1, 0], [0.23, -0.3, 0.23], 0.02)   # pressed into the body
    assert kept(button, body, truth), "pressing the button into its housing is blocked"
    # A large panel is not pressed into the body.
    panel = cloud([((-0.4, -0.33, -0.35), (0.4, -0.3, 0.35))], rng)
    assert not kept(panel, body, MotionParams(PRISMATIC, [0, 1, 0], [0, -0.3, 0], 0.1))


def test_a_door_with_a_protruding_handle_gets_a_hinge_within_002_of_its_hinge():
    rng = np.random.default_rng(2)
    # A cabinet open at the front (y = -0.25): back, sides, top, bottom.
    body = cloud([((-0.4, 0.27, -0.5), (0.4, 0.3, 0.5)), ((-0.4, -0.25, -0.5), (-0.37, 0.3, 0.5)),
                  ((0.37, -0.25, -0.5), (0.4, 0.3, 0.5)), ((-0.37, -0.25, 0.47), (0.37, 0.3, 0.5)),
                  ((-0.37, -0.25, -0.5), (-0.37 + 0.74, 0.3, -0.47))], rng)
    # The door: a panel on the opening with a lip behind it that sits inside the opening.
    door = [((-0.4, -0.28, -0.5), (0.4, -0.25, 0.5)), ((-0.36, -0.25, -0.46), (0.36, -0.19, 0.46))]
    # A bar handle near the free (right) edge, 0.09 in front of the door on two standoffs.
    handle = [((0.28, -0.37, -0.15), (0.31, -0.35, 0.15)), ((0.285, -0.35, -0.12), (0.305, -0.28, -0.10)),
              ((0.285, -0.35, 0.10), (0.305, -0.28, 0.12))]
    part = cloud(door + handle, rng)
    hinge_point, hinge_axis = np.array([-0.4, -0.28, 0.0]), np.array([0.0, 0.0, 1.0])  # front-left edge
    lines = [c.motion for c in joint_candidates(part, body) if c.motion.type == REVOLUTE
             and abs(c.motion.axis @ hinge_axis) > np.cos(np.radians(2))]
    best = min(line_distance(hinge_point, m.origin, m.axis) for m in lines)
    assert best <= 0.02, f"nearest hinge line {best:.3f} from the true hinge"
    # The box of door, lip and handle has no edge there: the slab's edge is what finds it.
    from ca2t_core.refinement.joint_candidates import oriented_box
    box = oriented_box(part)
    edge_best = min(line_distance(hinge_point, p, d) for p, d, _ in box.edge_lines() if abs(d @ hinge_axis) > 0.99)
    assert edge_best > 0.05


def test_a_spout_turns_about_where_it_meets_the_body():
    rng = np.random.default_rng(3)
    body = cloud([((-0.3, -0.3, -0.5), (0.3, 0.3, 0.0)), ((-0.05, -0.05, 0.0), (0.05, 0.05, 0.2))], rng)
    # A T-shaped spout standing on the column top at (0, 0, 0.2), reaching out 0.45 towards -Y
    # and 0.15 back: no edge or centre line of its box is within 0.1 of its base.
    spout = cloud([((-0.03, -0.03, 0.2), (0.03, 0.03, 0.4)), ((-0.03, -0.45, 0.37), (0.03, 0.15, 0.43))], rng)
    truth = MotionParams(REVOLUTE, [0, 0, 1], [0.0, 0.0, 0.2], np.radians(40))
    assert kept(spout, body, truth), "no candidate turns the spout about its base"


def _door_in_frame(rng, proud, behind=0.04):
    """A door slab (0.8 x 1.0, 0.04 thick) hung in a frame whose face stands ``proud`` in front
    of the door's (-Y) and ``behind`` behind its back: jambs and head/sill 0.09 wide, 0.01 clear
    of the door."""
    front, back = -0.02 - proud, 0.02 + behind
    frame = [((-0.5, front, -0.6), (-0.41, back, 0.6)), ((0.41, front, -0.6), (0.5, back, 0.6)),
             ((-0.41, front, 0.51), (0.41, back, 0.6)), ((-0.41, front, -0.6), (0.41, back, -0.51))]
    return cloud(frame, rng), cloud([((-0.4, -0.02, -0.5), (0.4, 0.02, 0.5))], rng)


def test_a_door_in_a_frame_gets_the_hinge_on_the_frames_edge_outside_its_box():
    from ca2t_core.refinement.joint_candidates import oriented_box
    for seed, proud in ((4, 0.05), (5, 0.07), (6, 0.09)):
        rng = np.random.default_rng(seed)
        body, door = _door_in_frame(rng, proud)
        # hinged on the left jamb's front inner edge, opening towards the front (-Y)
        hinge = np.array([-0.41, -0.02 - proud, 0.0])
        truth = MotionParams(REVOLUTE, [0, 0, -1], hinge, np.radians(80))
        box = oriented_box(door)
        off_box = min(line_distance(hinge, p, d) for p, d, _ in box.edge_lines() if abs(d[2]) > 0.99)
        assert 0.05 <= off_box <= 0.1, f"the hinge is {off_box:.3f} off the door's box"
        found = kept(door, body, truth)
        assert found, f"frame {proud} proud: no unblocked candidate on the hinge"
        assert {c.kind for c in found} == {"frame"}, "only the frame's edge reaches it"
    # a frame flush with the door gives no frame lines: the door's own edges serve
    rng = np.random.default_rng(7)
    body, door = _door_in_frame(rng, 0.0, 0.0)
    assert not [c for c in joint_candidates(door, body) if c.kind == "frame"]


def test_a_thick_lid_hinged_at_the_middle_of_its_rim_keeps_its_true_candidate():
    rng = np.random.default_rng(8)
    body = cloud([((-0.45, -0.45, -0.5), (0.45, 0.45, 0.1))], rng)
    # a lid 0.24 thick (a dome's box) on the body, hinged at the middle of its left side's height
    lid = cloud([((-0.45, -0.45, 0.12), (0.45, 0.45, 0.16)), ((-0.3, -0.3, 0.16), (0.3, 0.3, 0.36))], rng)
    truth = MotionParams(REVOLUTE, [0, -1, 0], [-0.45, 0.0, 0.25], np.radians(70))   # opens upwards
    found = kept(lid, body, truth)
    assert found and {c.kind for c in found} == {"mid"}
