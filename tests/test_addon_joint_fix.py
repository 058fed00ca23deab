"""Fixing a wrong joint by hand in real Blender: Snap Axis (the object's X / Y / Z), Snap to Part
Edge, Pivot to Selected Vertex and Switch Joint Type. After each button the part's keys realise
the new joint (checked on the vertices Blender evaluates at the keyed frames), the arrow follows,
and one undo brings the previous joint back.

The network is untrained, so its joint is arbitrary; the door of the cabinet is made the moving
part (as Toggle Part does) and each test starts from a joint it sets itself."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.geometry.motion import MotionParams, apply_motion  # noqa: E402
from ca2t_core.refinement.snap import line_distance  # noqa: E402

import addon_support as S  # noqa: E402

DOOR_POLYGON = 12  # the cabinet mesh's triangles: body 0-11, door 12-23, drawer 24-35
BODY_BOX = (np.array([-0.5, -0.3, 0.0]), np.array([0.5, 0.3, 1.2]))  # the cabinet's box, object space


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("joint_fix")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


def _door(files, location=(0.4, -1.0, 0.3), rotation=(0.1, 0.0, 0.7), axis=(0.3, -0.2, -0.9),
          magnitude=1.2):
    """A transferred cabinet whose moving part is the door, turning ``magnitude`` rad about
    ``axis`` (world) through the predicted pivot."""
    from blender_addon import apply
    S.fresh_blender(files["checkpoint"])
    scene = bpy.context.scene
    scene.ca2t.image_path = str(files["photo"])
    scene.ca2t.refine = False  # the network's joint is replaced below anyway
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.location, obj.rotation_euler = location, rotation
    bpy.context.view_layer.update()
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    parts = apply.unpack_prediction(obj.ca2t.prediction_json)["parts"]
    moving = [DOOR_POLYGON in p["faces"] for p in parts]
    if moving != [item.moving for item in obj.ca2t.parts]:
        apply.resplit(bpy.context, obj, moving)
    r = obj.ca2t
    assert len(r.part.data.polygons) == 12
    r.motion_type, r.axis, r.magnitude = "revolute", axis, magnitude  # each re-keys
    bpy.context.view_layer.objects.active = obj
    return obj


def _motion(body) -> MotionParams:
    r = body.ca2t
    return MotionParams(r.motion_type, np.array(r.axis), np.array(r.pivot), r.magnitude)


def _state(body) -> dict:
    r = body.ca2t
    return {"type": r.motion_type, "axis": np.array(r.axis), "pivot": np.array(r.pivot),
            "magnitude": r.magnitude, "end": S.part_world_vertices(r.part, 48),
            "arrow": np.array(r.arrow.matrix_world)}


def _check_keys(body, motion: MotionParams):
    """The part's keys and arrow realise ``motion`` (world frame; the body unmoved since
    Transfer): at rest its origin is on the pivot, at the moved frame its vertices are the rest
    vertices moved by ``motion``."""
    part, arrow = body.ca2t.part, body.ca2t.arrow
    rest = S.part_world_vertices(part, 1)
    if motion.type == "revolute":
        np.testing.assert_allclose(np.array(part.matrix_world)[:3, 3], motion.origin, atol=1e-5)
    np.testing.assert_allclose(S.part_world_vertices(part, 48), apply_motion(rest, motion), atol=1e-4)
    if motion.type == "revolute":  # the hinge stays put: origin still on the pivot when moved
        np.testing.assert_allclose(np.array(part.matrix_world)[:3, 3], motion.origin, atol=1e-5)
    m = np.array(arrow.matrix_world)
    np.testing.assert_allclose(m[:3, 3], np.array(body.ca2t.pivot), atol=1e-5)
    assert float(m[:3, 2] @ motion.axis) / np.linalg.norm(m[:3, 2]) == pytest.approx(1.0, abs=1e-5)
    return rest


def _undo_restores(body_name, before):
    assert bpy.ops.ed.undo() == {"FINISHED"}
    body = bpy.data.objects[body_name]
    now = _state(body)
    assert now["type"] == before["type"]
    assert now["magnitude"] == pytest.approx(before["magnitude"])
    for key in ("axis", "pivot", "end", "arrow"):
        np.testing.assert_allclose(now[key], before[key], atol=1e-5)
    return body


@pytest.mark.parametrize("rotation", [(0.0, 0.0, 0.0), (0.1, 0.0, 0.7)], ids=["upright", "rotated"])
def test_snap_axis_to_z_turns_the_part_about_the_objects_z_through_the_pivot(files, rotation):
    body = _door(files, rotation=rotation)
    name, old = body.name, _motion(body)
    before = _state(body)
    bpy.ops.ed.undo_push(message="door")
    # As a button press does it: the second argument pushes the operator's undo step.
    assert bpy.ops.object.ca2t_snap_axis("EXEC_DEFAULT", True, axis="Z") == {"FINISHED"}
    body = bpy.data.objects[name]
    z = np.array(body.matrix_world)[:3, 2]
    z /= np.linalg.norm(z)
    if rotation == (0.0, 0.0, 0.0):
        np.testing.assert_allclose(z, [0.0, 0.0, 1.0], atol=1e-9)  # world Z, for an upright object
    new = _motion(body)
    # The part still turns the same way (the old axis pointed down: so does the new one) ...
    np.testing.assert_allclose(new.axis, -z, atol=1e-6)
    assert new.magnitude == pytest.approx(old.magnitude)
    # ... about a line through the old pivot.
    assert line_distance(old.origin, new.origin, new.axis) < 1e-5
    _check_keys(body, new)
    _undo_restores(name, before)


def _points_inside_body(body, frame: int) -> float:
    """Share of a grid of points on the door (its box, 6 x 6 x 2) that lie inside the cabinet's
    body box at ``frame``."""
    part = body.ca2t.part
    co = np.array([v.co for v in part.data.vertices])
    lo, hi = co.min(0), co.max(0)
    t = np.stack(np.meshgrid(np.linspace(0, 1, 6), np.linspace(0, 1, 6), np.linspace(0, 1, 2)),
                 -1).reshape(-1, 3)
    local = lo + t * (hi - lo)
    bpy.context.scene.frame_set(frame)
    world = local @ np.array(part.matrix_world)[:3, :3].T + np.array(part.matrix_world)[:3, 3]
    inv = np.linalg.inv(np.array(body.matrix_world))
    p = world @ inv[:3, :3].T + inv[:3, 3]
    inside = np.all((p > BODY_BOX[0] + 0.01) & (p < BODY_BOX[1] - 0.01), axis=1)
    return float(inside.mean())


def _line_of(body):
    m = _motion(body)
    return m.axis, m.origin


def _door_box_lines(body):
    """Every edge line and centre line of the door's box (world, the body upright): (point, axis)."""
    rest = S.part_world_vertices(body.ca2t.part, 1)
    lo, hi = rest.min(0), rest.max(0)
    out = []
    for k in range(3):
        i, j = [a for a in range(3) if a != k]
        for a in (lo[i], hi[i], (lo[i] + hi[i]) / 2):
            for b in (lo[j], hi[j], (lo[j] + hi[j]) / 2):
                p = (lo + hi) / 2
                p[i], p[j] = a, b
                out.append((p, np.eye(3)[k]))
    return out


def test_snap_to_part_edge_hinges_the_door_on_its_box_and_never_into_the_body(files):
    body = _door(files, location=(0.3, -0.2, 0.1), rotation=(0.0, 0.0, 0.0), axis=(0.2, 0.1, 0.95))
    name = body.name
    lines = _door_box_lines(body)
    before = _state(body)
    bpy.ops.ed.undo_push(message="door")
    assert bpy.ops.object.ca2t_snap_edge("EXEC_DEFAULT", True) == {"FINISHED"}
    body = bpy.data.objects[name]
    first = _motion(body)
    # The nearest line to a near-vertical hinge is one of the door's vertical lines.
    assert abs(first.axis[2]) == pytest.approx(1.0, abs=1e-6)
    assert first.magnitude == pytest.approx(1.2)
    _check_keys(body, first)
    _undo_restores(name, before)
    # Pressing again goes round the lines of the door's box, each a line of its box (edge or
    # centre line) turning the way that keeps the door out of the body.
    body = bpy.data.objects[name]
    seen = []
    for _ in range(16):
        assert bpy.ops.object.ca2t_snap_edge() == {"FINISHED"}
        axis, origin = _line_of(body)
        assert any(abs(axis @ d) > 1 - 1e-6 and line_distance(p, origin, d) < 1e-5 for p, d in lines)
        _check_keys(body, _motion(body))
        for frame in (12, 24, 36, 48):  # a quarter, half, three quarters and all of the turn
            assert _points_inside_body(body, frame) <= 0.1
        seen.append((axis, origin))
    same = [i for i in range(1, len(seen))
            if np.allclose(seen[i][0], seen[0][0], atol=1e-6)
            and np.allclose(seen[i][1], seen[0][1], atol=1e-6)]
    assert same, "the presses never came back to the first line"
    period = same[0]
    assert period >= 4  # the door has more than a few usable hinge lines
    for i in range(period, len(seen)):
        np.testing.assert_allclose(seen[i][1], seen[i - period][1], atol=1e-6)


def test_snap_to_part_edge_slides_a_prismatic_part_along_its_box_axes(files):
    body = _door(files, location=(0.3, -0.2, 0.1), rotation=(0.0, 0.0, 0.0))
    r = body.ca2t
    r.motion_type, r.axis, r.magnitude = "prismatic", (0.1, -0.9, 0.2), 0.2
    assert bpy.ops.object.ca2t_snap_edge() == {"FINISHED"}
    m = _motion(body)
    # The nearest box axis is the door's normal, out of the front (into the body is blocked).
    np.testing.assert_allclose(m.axis, [0.0, -1.0, 0.0], atol=1e-6)
    assert m.magnitude == pytest.approx(0.2)
    _check_keys(body, m)
    for _ in range(3):
        assert bpy.ops.object.ca2t_snap_edge() == {"FINISHED"}
        assert max(abs(_motion(body).axis)) == pytest.approx(1.0, abs=1e-6)
        assert _points_inside_body(body, 48) <= 0.1


def test_pivot_to_a_selected_vertex_of_the_body_puts_the_hinge_through_it(files):
    body = _door(files)
    name = body.name
    body.location = (1.0, 2.0, -0.5)  # moved since Transfer: the part follows, the pivot too
    bpy.context.view_layer.update()
    co = np.array([v.co for v in body.data.vertices])
    target = int(np.argmin(np.linalg.norm(co - [-0.5, -0.3, 0.4], axis=1)))
    for v in body.data.vertices:
        v.select = v.index == target
    world = np.array(body.matrix_world) @ np.append(co[target], 1.0)
    old = _motion(body)
    before = _state(body)
    bpy.ops.ed.undo_push(message="door")
    assert bpy.ops.object.ca2t_pivot_to_vertex("EXEC_DEFAULT", True) == {"FINISHED"}
    body = bpy.data.objects[name]
    part = body.ca2t.part
    rest = S.part_world_vertices(part, 1)
    np.testing.assert_allclose(np.array(part.matrix_world)[:3, 3], world[:3], atol=1e-5)
    to_world = np.array(body.matrix_world) @ np.array(part.matrix_parent_inverse)  # the joint's frame
    moved = MotionParams("revolute", to_world[:3, :3] @ old.axis, world[:3], old.magnitude)
    np.testing.assert_allclose(S.part_world_vertices(part, 48), apply_motion(rest, moved), atol=1e-4)
    np.testing.assert_allclose(np.array(part.matrix_world)[:3, 3], world[:3], atol=1e-5)  # origin on it
    np.testing.assert_allclose(np.array(body.ca2t.arrow.matrix_world)[:3, 3], world[:3], atol=1e-5)
    _undo_restores(name, before)


def test_pivot_to_the_active_vertex_in_edit_mode_on_the_part(files):
    import bmesh
    body = _door(files, location=(0.3, -0.2, 0.1), rotation=(0.0, 0.0, 0.0))
    name = body.name
    part = body.ca2t.part
    rest = S.part_world_vertices(part, 1)
    target = int(np.argmin(np.linalg.norm(rest - (np.array([0.0, -0.33, 1.2]) + [0.3, -0.2, 0.1]), axis=1)))
    bpy.context.view_layer.objects.active = part
    part.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    bm = bmesh.from_edit_mesh(part.data)
    bm.verts.ensure_lookup_table()
    for v in bm.verts:
        v.select_set(True)  # everything selected; the active vertex decides
    bm.select_history.add(bm.verts[target])
    bmesh.update_edit_mesh(part.data)
    old = _motion(body)
    before = _state(body)
    bpy.ops.ed.undo_push(message="vertex picked")
    assert bpy.ops.object.ca2t_pivot_to_vertex("EXEC_DEFAULT", True) == {"FINISHED"}
    assert bpy.context.mode == "OBJECT"  # the edit is an Object Mode undo step: keys and all
    body = bpy.data.objects[name]
    part = body.ca2t.part
    new = MotionParams("revolute", old.axis, rest[target], old.magnitude)
    np.testing.assert_allclose(np.array(body.ca2t.pivot), rest[target], atol=1e-5)
    _check_keys(body, new)
    np.testing.assert_allclose(S.part_world_vertices(part, 1), rest, atol=1e-5)  # the part stays put
    _undo_restores(name, before)
    assert bpy.context.mode == "EDIT_MESH"  # back where the vertex was picked


def test_pivot_to_vertex_without_a_selection_says_so_and_changes_nothing(files):
    body = _door(files)
    for v in body.data.vertices:
        v.select = False
    before = _state(body)
    with pytest.raises(RuntimeError, match="no vertex of 'cabinet' is selected: select one in Edit Mode"):
        bpy.ops.object.ca2t_pivot_to_vertex()
    now = _state(body)
    for key in ("axis", "pivot", "end"):
        np.testing.assert_allclose(now[key], before[key], atol=1e-9)


def test_switch_type_makes_the_hinge_a_slide_along_its_axis_and_back(files):
    body = _door(files, location=(0.3, -0.2, 0.1), rotation=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0))
    name = body.name
    r = body.ca2t
    old = _motion(body)
    rest = S.part_world_vertices(r.part, 1)
    reach = np.linalg.norm(np.cross(rest - old.origin, old.axis), axis=1).max()
    before = _state(body)
    bpy.ops.ed.undo_push(message="door")
    assert bpy.ops.object.ca2t_switch_type("EXEC_DEFAULT", True) == {"FINISHED"}
    body = bpy.data.objects[name]
    r = body.ca2t
    slide = _motion(body)
    assert slide.type == "prismatic"
    np.testing.assert_allclose(slide.axis, old.axis, atol=1e-9)
    # The slide moves the door as far as the turn moved its farthest point.
    assert slide.magnitude == pytest.approx(2 * reach * np.sin(old.magnitude / 2), rel=1e-5)
    np.testing.assert_allclose(S.part_world_vertices(r.part, 48), rest + slide.magnitude * slide.axis,
                               atol=1e-4)
    _check_keys(body, slide)
    after = _state(body)  # the operator's own undo step holds this state
    assert bpy.ops.object.ca2t_switch_type("EXEC_DEFAULT", True) == {"FINISHED"}  # and back
    body = bpy.data.objects[name]
    back = _motion(body)
    assert back.type == "revolute" and back.magnitude == pytest.approx(old.magnitude, rel=1e-5)
    np.testing.assert_allclose(back.axis, old.axis, atol=1e-9)
    np.testing.assert_allclose(back.origin, old.origin, atol=1e-5)  # the same hinge
    _check_keys(body, back)
    _undo_restores(name, after)  # one undo: the slide again
    _undo_restores(name, before)  # another: the hinge as it was


def test_with_several_joints_a_fix_acts_on_the_edited_joint_only(files, tmp_path):
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    bpy.context.scene.ca2t.refine = False
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    assert bpy.ops.object.ca2t_add_joint(image=str(S.write_photo(tmp_path / "b.png", seed=2))) == {"FINISHED"}
    r = obj.ca2t
    first, second = r.joints[0].part, r.joints[1].part
    first_end = S.part_world_vertices(first, 48)
    assert r.part == second
    for op in (bpy.ops.object.ca2t_snap_edge, bpy.ops.object.ca2t_switch_type):
        assert op() == {"FINISHED"}
        _check_keys(obj, _motion(obj))
        np.testing.assert_allclose(S.part_world_vertices(first, 48), first_end, atol=1e-6)
    assert r.joints[1].motion_type == r.motion_type  # the record holds the fix
    assert bpy.ops.object.ca2t_select_joint(index=0) == {"FINISHED"}
    assert r.part == first
    np.testing.assert_allclose(S.part_world_vertices(first, 48), first_end, atol=1e-6)
