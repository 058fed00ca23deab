"""The Blender add-on in real Blender (the ``bpy`` module): transfer, edits, rerun, undo, revert,
camera, exports, bad inputs, and the built extension zip installed into a fresh user folder.

The network is a real CA2T-Net with untrained weights, so its prediction is arbitrary; every test
computes the same prediction on the same evaluated world-space mesh and checks the scene against
it (faces, pivot, keys, moved geometry), whatever it says.
"""
import json
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.editing import articulation_plan as plan  # noqa: E402
from ca2t_core.geometry.motion import MotionParams, apply_motion  # noqa: E402

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("addon")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png"),
            "dir": d}


@pytest.fixture(scope="module")
def predictor(files):
    from ca2t_core.model.predictor import Predictor
    return Predictor(files["checkpoint"])


@pytest.fixture
def scene(files):
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    return bpy.context.scene


def _select(*objs, as_parts=True):
    """Select ``objs``, the first active; with several, "Selected Meshes as Parts" on unless
    ``as_parts`` is False."""
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    for o in objs:
        o.select_set(True)
    bpy.context.view_layer.objects.active = objs[0]
    bpy.context.scene.ca2t.use_selected = as_parts and len(objs) > 1


def _cabinet_object(location=(0.4, -1.0, 0.3), rotation=(0.1, 0.0, 0.7), scale=(1.0, 1.0, 1.0)):
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.location, obj.rotation_euler, obj.scale = location, rotation, scale
    bpy.context.view_layer.update()
    _select(obj)
    return obj


def _world_mesh(obj):
    """(world vertices (V, 3), triangles (T, 3), tri_polygon (T,)) of the evaluated mesh."""
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    me = ev.to_mesh()
    co = np.array([v.co for v in me.vertices], dtype=np.float64)
    tris = np.array([t.vertices for t in me.loop_triangles], dtype=np.int64)
    tri_poly = np.array([t.polygon_index for t in me.loop_triangles], dtype=np.int64)
    m = np.array(obj.matrix_world)
    ev.to_mesh_clear()
    return plan.transform_points(m, co), tris, tri_poly


def _expected(predictor, obj, photo, face_parts=None):
    """The prediction the operator must have applied, computed here on the same inputs."""
    from blender_addon import apply
    v, t, _ = _world_mesh(obj)
    return predictor.predict(apply.load_image_array(str(photo)), v, t, face_parts=face_parts, seed=0), v, t


def _part_world_vertices(part, frame):
    bpy.context.scene.frame_set(int(frame), subframe=frame - int(frame))
    m = np.array(part.matrix_world)
    return plan.transform_points(m, np.array([v.co for v in part.data.vertices]))


def _centroids(vertices, triangles):
    c = vertices[triangles].mean(1)
    return c[np.lexsort(c.T[::-1])]


def _transfer():
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}


def test_blender_reads_the_photo_as_pillow_does(files):
    from PIL import Image

    from blender_addon import apply
    S.fresh_blender()
    np.testing.assert_array_equal(apply.load_image_array(str(files["photo"])),
                                  np.asarray(Image.open(files["photo"]).convert("RGB")))


def test_transfer_splits_pivots_and_keys_the_predicted_part(scene, files, predictor):
    obj = _cabinet_object()
    pred, v, t = _expected(predictor, obj, files["photo"])
    _transfer()
    r = obj.ca2t
    part = r.part
    assert r.role == "BODY" and part is not None and part.parent == obj
    # Exactly the faces of the predicted part (a triangle mesh: one polygon per triangle).
    moving = plan.select_moving_parts(pred.moving_parts, pred.part_probabilities)
    tri_moving = plan.moving_triangles(pred.face_parts, moving)
    rest = _part_world_vertices(part, scene.ca2t.frame_start)
    part_tris = np.array([p.vertices for p in part.data.polygons])
    np.testing.assert_allclose(_centroids(rest, part_tris), _centroids(v, t[tri_moving]), atol=1e-5)
    body_v, body_t, _ = _world_mesh(obj)
    np.testing.assert_allclose(_centroids(body_v, body_t), _centroids(v, t[~tri_moving]), atol=1e-5)
    # Materials come along with the faces.
    assert [m.name for m in part.data.materials] == [m.name for m in obj.data.materials]
    # Origin at the predicted pivot, on the predicted axis.
    motion = pred.motion
    pivot = plan.pivot_point(motion, v[t[tri_moving].reshape(-1)])
    np.testing.assert_allclose(np.array(part.matrix_world.translation), pivot, atol=1e-5)
    np.testing.assert_allclose(np.array(r.axis), motion.axis, atol=1e-6)
    if motion.type == "revolute":
        off = pivot - motion.origin
        assert np.linalg.norm(off - motion.axis * (off @ motion.axis)) < 1e-5
    # F-curves: from rest (0) at the first frame to the magnitude at the last.
    from blender_addon import apply
    curves = {(fc.data_path, fc.array_index): fc for fc in apply.action_fcurves(part)}
    if motion.type == "revolute":
        keys = [tuple(k.co) for k in curves[("rotation_axis_angle", 0)].keyframe_points]
        assert keys == [(1.0, 0.0), (48.0, pytest.approx(motion.magnitude, rel=1e-6))]
    else:
        for i in range(3):
            keys = [tuple(k.co) for k in curves[("location", i)].keyframe_points]
            assert keys[0] == (1.0, pytest.approx(pivot[i], abs=1e-5))
            assert keys[1] == (48.0, pytest.approx(pivot[i] + motion.magnitude * motion.axis[i], abs=1e-5))
    # What the keys do: the part moves exactly by the predicted motion, halfway at mid-frame.
    np.testing.assert_allclose(_part_world_vertices(part, 48), apply_motion(rest, motion), atol=1e-4)
    np.testing.assert_allclose(_part_world_vertices(part, 24.5), apply_motion(rest, motion, 0.5), atol=1e-4)
    # The arrow sits at the pivot along the axis.
    arrow = r.arrow
    np.testing.assert_allclose(np.array(arrow.matrix_world.translation), pivot, atol=1e-5)
    from mathutils import Vector
    z = np.array(arrow.matrix_world.to_3x3() @ Vector((0.0, 0.0, 1.0)))
    np.testing.assert_allclose(z / np.linalg.norm(z), motion.axis, atol=1e-5)
    # The stored probabilities are the predictor's.
    np.testing.assert_allclose([p.probability for p in r.parts], pred.part_probabilities, atol=1e-6)


def _two_boxes(name="boxes"):
    """A quad mesh of two loose boxes (a body and a door), with UVs; ``polygon_box`` (P,) says
    which box each polygon is on."""
    import bmesh
    from mathutils import Matrix
    me = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0, matrix=Matrix.Translation((0, 0, 0.5)))
    door = Matrix.Translation((0.8, -0.6, 0.5)) @ Matrix.Diagonal((0.5, 0.05, 0.9, 1))
    bmesh.ops.create_cube(bm, size=1.0, matrix=door)
    bm.to_mesh(me)
    bm.free()
    me.uv_layers.new(name="UVMap")
    obj = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(obj)
    _select(obj)
    return obj


@pytest.mark.parametrize("extra", ["plain", "vertex_group", "custom_normals"])
def test_quad_meshes_keep_their_data(scene, files, predictor, extra):
    obj = _two_boxes()
    if extra == "vertex_group":
        group = obj.vertex_groups.new(name="weights")
        for v in obj.data.vertices:
            group.add([v.index], 0.25 + 0.5 * (v.co.x > 0.4), "REPLACE")
    elif extra == "custom_normals":
        obj.data.normals_split_custom_set_from_vertices([(0.0, 0.0, 1.0)] * len(obj.data.vertices))
    n_poly = len(obj.data.polygons)
    pred, v, t = _expected(predictor, obj, files["photo"])
    _, _, tri_poly = _world_mesh(obj)
    _transfer()
    part = obj.ca2t.part
    moving = plan.select_moving_parts(pred.moving_parts, pred.part_probabilities)
    selected = plan.polygon_selection(tri_poly, plan.moving_triangles(pred.face_parts, moving),
                                      plan.triangle_areas(v, t), n_poly)
    assert len(part.data.polygons) == selected.sum() and all(p.loop_total == 4 for p in part.data.polygons)
    assert len(obj.data.polygons) == n_poly - selected.sum()
    assert "UVMap" in part.data.uv_layers and "UVMap" in obj.data.uv_layers
    if extra == "vertex_group":
        weights = sorted({round(g.weight, 3) for pv in part.data.vertices for g in pv.groups})
        assert weights and set(weights) <= {0.25, 0.75}
        assert [g.name for g in part.vertex_groups] == ["weights"]
    if extra == "custom_normals":
        assert part.data.has_custom_normals
        normals = np.array([n.vector for n in part.data.corner_normals])
        np.testing.assert_allclose(normals, np.tile([0.0, 0.0, 1.0], (len(normals), 1)), atol=1e-3)


def test_object_transform_and_modifiers_are_respected(scene, files, predictor):
    # Non-uniform scale, rotation and an Array modifier (the second copy only exists evaluated).
    obj = _cabinet_object(location=(2.0, 1.0, -0.5), rotation=(0.0, 0.2, -1.1), scale=(1.5, 0.8, 1.2))
    mod = obj.modifiers.new("Array", "ARRAY")
    mod.count = 2
    bpy.context.view_layer.update()
    pred, v, t = _expected(predictor, obj, files["photo"])
    assert len(t) == 2 * len(obj.data.polygons)
    _transfer()
    r = obj.ca2t
    tri_moving = plan.moving_triangles(pred.face_parts, plan.select_moving_parts(
        pred.moving_parts, pred.part_probabilities))
    rest = _part_world_vertices(r.part, 1)
    part_tris = np.array([p.vertices for p in r.part.data.polygons])
    np.testing.assert_allclose(_centroids(rest, part_tris), _centroids(v, t[tri_moving]), atol=1e-5)
    # The body shows the baked rest without double-applying the modifier.
    assert not mod.show_viewport
    body_v, body_t, _ = _world_mesh(obj)
    np.testing.assert_allclose(_centroids(body_v, body_t), _centroids(v, t[~tri_moving]), atol=1e-5)
    np.testing.assert_allclose(_part_world_vertices(r.part, 48), apply_motion(rest, pred.motion), atol=1e-4)
    # Revert gives the original mesh and the modifier back.
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert mod.show_viewport and len(obj.data.polygons) == len(t) // 2
    assert obj.ca2t.role == "NONE" and not [o for o in bpy.data.objects if o.name.endswith("_part")]


@pytest.mark.parametrize("edit", ["type", "flip", "pivot", "magnitude", "amount", "loop"])
def test_edits_rekey_the_animation(scene, files, edit):
    obj = _cabinet_object()
    _transfer()
    r = obj.ca2t
    part = r.part
    rest = _part_world_vertices(part, 1)
    if edit == "type":
        r.motion_type = "prismatic" if r.motion_type == "revolute" else "revolute"
    elif edit == "flip":
        old = np.array(r.axis)
        assert bpy.ops.object.ca2t_flip() == {"FINISHED"}
        np.testing.assert_allclose(np.array(r.axis), -old, atol=1e-6)
    elif edit == "pivot":
        r.motion_type = "revolute"
        r.pivot = np.array(r.pivot) + np.array([0.05, -0.02, 0.1])
    elif edit == "magnitude":
        r.magnitude = 0.3
    elif edit == "amount":
        scene.ca2t.extrapolate = 1.5
    elif edit == "loop":
        scene.ca2t.loop = True
    motion = MotionParams(r.motion_type, np.array(r.axis), np.array(r.pivot), r.magnitude)
    # The rest state never changes; the moved state follows the edited motion.
    np.testing.assert_allclose(_part_world_vertices(part, 1), rest, atol=1e-5)
    np.testing.assert_allclose(np.array(part.matrix_world.translation), np.array(r.pivot), atol=1e-5)
    amount = scene.ca2t.extrapolate
    np.testing.assert_allclose(_part_world_vertices(part, 48), apply_motion(rest, motion, amount), atol=1e-4)
    from blender_addon import apply
    curves = {(fc.data_path, fc.array_index): fc for fc in apply.action_fcurves(part)}
    angle = [tuple(k.co) for k in curves[("rotation_axis_angle", 0)].keyframe_points]
    turned = motion.magnitude * amount if motion.type == "revolute" else 0.0
    assert angle[:2] == [(1.0, 0.0), (48.0, pytest.approx(turned, rel=1e-6, abs=1e-9))]
    if edit == "loop":
        assert angle[2] == (95.0, 0.0)
        assert (scene.frame_start, scene.frame_end) == (1, 250)  # the user's range stays
        np.testing.assert_allclose(_part_world_vertices(part, 95), rest, atol=1e-5)


def test_choosing_other_parts_splits_again_and_keeps_the_motion(scene, files, predictor):
    obj = _cabinet_object()
    pred, v, t = _expected(predictor, obj, files["photo"])
    _transfer()
    r = obj.ca2t
    r.magnitude = 0.4  # a user edit that must survive
    axis, stored = np.array(r.axis), r.prediction_json
    moving = [p.moving for p in r.parts]
    # Move one more part along, or leave one of several moving parts on the body.
    flip = moving.index(True) if sum(moving) >= 2 else moving.index(False)
    assert bpy.ops.object.ca2t_toggle_part(index=flip) == {"FINISHED"}
    moving[flip] = not moving[flip]
    tri_moving = np.asarray(moving)[pred.face_parts]
    rest = _part_world_vertices(r.part, 1)
    part_tris = np.array([p.vertices for p in r.part.data.polygons])
    np.testing.assert_allclose(_centroids(rest, part_tris), _centroids(v, t[tri_moving]), atol=1e-5)
    assert [p.moving for p in r.parts] == moving
    assert r.magnitude == pytest.approx(0.4) and np.allclose(r.axis, axis, atol=1e-6)
    assert json.loads(r.prediction_json)["motion"] == json.loads(stored)["motion"]
    assert [p["split"] for p in json.loads(r.prediction_json)["parts"]] == moving
    motion = MotionParams(r.motion_type, np.array(r.axis), np.array(r.pivot), r.magnitude)
    np.testing.assert_allclose(_part_world_vertices(r.part, 48), apply_motion(rest, motion), atol=1e-4)
    # No part moving, or every part moving, is refused with a message (3 candidates here).
    last = moving.index(True) if sum(moving) == 1 else moving.index(False)
    with pytest.raises(RuntimeError, match="one must stay"):
        bpy.ops.object.ca2t_toggle_part(index=last)


def test_second_run_replaces_the_first(scene, files):
    obj = _cabinet_object()
    n = len(obj.data.polygons)
    _transfer()
    first_part = obj.ca2t.part.name
    meshes = len(bpy.data.meshes)
    _select(obj.ca2t.part)  # running with the part selected means its body
    _transfer()
    assert len([o for o in bpy.data.objects if o.ca2t.role == "PART"]) == 1
    assert len([o for o in bpy.data.objects if o.ca2t.role == "ARROW"]) == 1
    assert obj.ca2t.part.name == first_part
    assert len(bpy.data.meshes) == meshes  # nothing leaked
    assert len(obj.data.polygons) + len(obj.ca2t.part.data.polygons) == n
    assert obj.ca2t.original_mesh is not None and len(obj.ca2t.original_mesh.polygons) == n


def test_undo_restores_the_original_mesh(scene, files):
    obj = _cabinet_object()
    name, n = obj.name, len(obj.data.polygons)
    co = np.array([v.co for v in obj.data.vertices])
    bpy.ops.ed.undo_push(message="before transfer")
    # As a button press does it: the second argument asks Blender to push the operator's undo step.
    assert bpy.ops.object.ca2t_transfer("EXEC_DEFAULT", True) == {"FINISHED"}
    assert len(bpy.data.objects[name].data.polygons) < n
    assert bpy.ops.ed.undo() == {"FINISHED"}
    obj = bpy.data.objects[name]
    assert len(obj.data.polygons) == n and obj.ca2t.role == "NONE"
    np.testing.assert_allclose(np.array([v.co for v in obj.data.vertices]), co)
    assert [o.name for o in bpy.data.objects] == [name]


def test_revert_rejoins_the_part(scene, files):
    obj = _cabinet_object()
    co = np.array([v.co for v in obj.data.vertices])
    polys = [tuple(p.vertices) for p in obj.data.polygons]
    _transfer()
    _select(obj.ca2t.arrow)
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    np.testing.assert_allclose(np.array([v.co for v in obj.data.vertices]), co)
    assert [tuple(p.vertices) for p in obj.data.polygons] == polys
    assert [o.name for o in bpy.data.objects] == [obj.name]
    assert not obj.data.use_fake_user


def test_several_selected_objects_are_the_candidate_parts(scene, files, predictor):
    cab = S.cabinet()
    objs = [S.mesh_object(bpy, link.mesh, link.name) for link in cab.links]
    objs[0].location = (0.0, 0.0, 0.1)
    bpy.context.view_layer.update()
    parts = [_world_mesh(o) for o in objs]
    world = np.concatenate([p[0] for p in parts])
    offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    t = np.concatenate([p[1] + k for p, k in zip(parts, offsets, strict=True)])
    candidates = np.concatenate([np.full(len(p[1]), i) for i, p in enumerate(parts)])
    _select(*objs)
    _transfer()
    body = objs[0]
    # The other objects are not joined away: they are kept, hidden, as they were.
    assert all(o.name in bpy.data.objects for o in objs[1:])
    assert all(o.hide_get() and o.hide_render for o in objs[1:])
    assert [m.obj for m in body.ca2t.merged] == objs[1:]
    # The body and the part together hold every object's faces, in world space.
    body_world = plan.transform_points(np.array(body.matrix_world), np.array([p.co for p in body.data.vertices]))
    rest = _part_world_vertices(body.ca2t.part, 1)
    assert S.same_point_sets(np.concatenate([body_world, rest]), world, atol=1e-6)
    pred = predictor.predict(_expected_image(files), world, t, face_parts=candidates)
    moving = plan.select_moving_parts(pred.moving_parts, pred.part_probabilities)
    if moving[0]:  # the active object is the body: its (one) loose part never moves
        moving[0] = False
        moving[int(np.argmax(np.where(np.arange(len(moving)) == 0, -np.inf, pred.part_probabilities)))] |= \
            not moving.any()
    assert [p.moving for p in body.ca2t.parts] == moving.tolist()
    tri_moving = plan.moving_triangles(pred.face_parts, moving)
    part_tris = np.array([p.vertices for p in body.ca2t.part.data.polygons])
    np.testing.assert_allclose(_centroids(rest, part_tris), _centroids(world, t[tri_moving]), atol=1e-5)


def _expected_image(files):
    from blender_addon import apply
    return apply.load_image_array(str(files["photo"]))


def test_match_camera_sees_the_mesh_as_the_predicted_pose_does(scene, files, predictor):
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector
    obj = _cabinet_object()
    pred, v, t = _expected(predictor, obj, files["photo"])
    _transfer()
    assert bpy.ops.object.ca2t_match_camera() == {"FINISHED"}
    cam = obj.ca2t.camera
    assert scene.camera == cam and cam.data.sensor_fit == "VERTICAL"
    assert cam.data.background_images[0].image.filepath == str(files["photo"])
    w, h = scene.render.resolution_x, scene.render.resolution_y
    assert (w, h) == (1920, 1080)  # the user's render size stays
    assert cam.data.background_images[0].frame_method == "FIT"
    # The (square) photo fills the frame's height, centred: the predicted view projects into it.
    uv, _ = pred.pose.project(pred.normalization.apply(v), h, h)
    for p, expected in zip(v[:20], uv[:20], strict=True):
        ndc = world_to_camera_view(scene, cam, Vector(p))
        np.testing.assert_allclose([ndc.x * w - (w - h) / 2, (1 - ndc.y) * h], expected, atol=1e-3)


@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_gltf_export_plays_the_predicted_motion(scene, files, tmp_path, kind):
    obj = _cabinet_object(scale=(1.3, 1.3, 1.3))
    _transfer()
    r = obj.ca2t
    r.motion_type = kind  # both channels (rotation, translation), whatever the network said
    r.magnitude = 3.6 if kind == "revolute" else r.magnitude  # past 180 degrees: sampled, not slerped
    motion = MotionParams(r.motion_type, np.array(r.axis), np.array(r.pivot), r.magnitude)
    rest = _part_world_vertices(r.part, 1)
    path = tmp_path / "result.glb"
    assert bpy.ops.export_scene.ca2t_gltf(filepath=str(path)) == {"FINISHED"}
    gltf, _ = S.read_glb(path)
    assert gltf["animations"] and gltf["animations"][0]["channels"]
    at_end = S.glb_node_vertices_at_end(path, r.part.name)
    assert S.same_point_sets(at_end, apply_motion(rest, motion), atol=1e-4)
    # Readable back: trimesh and Blender's own importer (which finds the animation).
    import trimesh
    loaded = trimesh.load(path)  # one geometry per glTF primitive (per material)
    n_faces = len(obj.data.polygons) + len(r.part.data.polygons)
    assert sum(len(g.faces) for g in loaded.geometry.values()) == n_faces
    part_name = r.part.name
    S.fresh_blender()
    bpy.ops.import_scene.gltf(filepath=str(path))
    part = bpy.data.objects[part_name]
    assert part.animation_data is not None and part.animation_data.action is not None


def test_urdf_export_reads_back_with_the_same_joint(scene, files, tmp_path):
    from ca2t_core.formats.partnet import load_object
    obj = _cabinet_object()
    _transfer()
    r = obj.ca2t
    scene.ca2t.extrapolate = 1.2  # the animation's Amount: the limits stay the predicted range
    assert bpy.ops.export_scene.ca2t_urdf(directory=str(tmp_path), frame="partnet") == {"FINISHED"}
    assert bpy.ops.export_scene.ca2t_urdf(directory=str(tmp_path), frame="partnet") == {"FINISHED"}  # replaces it
    back = load_object(tmp_path / "cabinet_urdf")
    (joint,) = back.joints
    assert joint.type == r.motion_type
    np.testing.assert_allclose(joint.axis, np.array(r.axis) / np.linalg.norm(r.axis), atol=1e-6)
    assert (joint.lower, joint.upper) == (pytest.approx(0.0), pytest.approx(r.magnitude, rel=1e-6))
    rest = _part_world_vertices(r.part, 1)
    part_mesh = back.link(joint.child).mesh
    assert S.same_point_sets(part_mesh.vertices, rest, atol=1e-5)
    moved = apply_motion(part_mesh.vertices, joint.motion(joint.upper))
    scene.ca2t.extrapolate = 1.0  # at Amount 1 the moved frame is the predicted motion
    assert S.same_point_sets(moved, _part_world_vertices(r.part, 48), atol=1e-4)


def test_bad_inputs_give_their_message(scene, files, tmp_path, monkeypatch):
    with pytest.raises(RuntimeError, match="Select the mesh object"):
        bpy.ops.object.ca2t_transfer()
    obj = _cabinet_object()
    scene.ca2t.image_path = str(tmp_path / "missing.png")
    with pytest.raises(RuntimeError, match="cannot read the reference image"):
        bpy.ops.object.ca2t_transfer()
    bad = tmp_path / "bad.png"
    bad.write_text("not an image")
    scene.ca2t.image_path = str(bad)
    with pytest.raises(RuntimeError, match="cannot read the reference image"):
        bpy.ops.object.ca2t_transfer()
    scene.ca2t.image_path = ""
    with pytest.raises(RuntimeError, match="no reference image"):
        bpy.ops.object.ca2t_transfer()
    scene.ca2t.image_path = str(files["photo"])
    empty = bpy.data.objects.new("points", bpy.data.meshes.new("points"))
    empty.data.from_pydata([(0, 0, 0), (1, 0, 0)], [], [])
    scene.collection.objects.link(empty)
    _select(empty)
    with pytest.raises(RuntimeError, match="has no faces"):
        bpy.ops.object.ca2t_transfer()
    _select(obj)
    prefs = bpy.context.preferences.addons["blender_addon"].preferences
    prefs.checkpoint = str(tmp_path / "nowhere.pt")
    with pytest.raises(RuntimeError, match="no CA2T-Net weights"):
        bpy.ops.object.ca2t_transfer()
    prefs.checkpoint = str(files["checkpoint"])
    from blender_addon import background
    background._PREDICTORS.clear()
    monkeypatch.setitem(sys.modules, "torch", None)  # what Python does when torch is absent
    with pytest.raises(RuntimeError, match="PyTorch is not available"):
        bpy.ops.object.ca2t_transfer()
    monkeypatch.undo()
    # None of the failures touched the object.
    assert obj.ca2t.role == "NONE" and len(obj.data.polygons) == len(S.cabinet().mesh().faces)


def test_built_extension_installs_and_transfers(files, tmp_path):
    """Build the zip, install it into an empty Blender user folder with Blender's extension
    installer, enable it and run the transfer with it, in a fresh process."""
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, str(S.ROOT / "blender_addon" / "package.py"), "--out", str(dist)],
                   check=True, cwd=S.ROOT)
    (zip_path,) = dist.glob("ca2t_articulation-*.zip")
    S.validate_extension(zip_path)
    names = zipfile.ZipFile(zip_path).namelist()
    # One top folder: Blender 4.2+ finds the manifest there, an older one sees one add-on.
    assert {n.split("/", 1)[0] for n in names} == {"ca2t_articulation"}
    assert {"ca2t_articulation/blender_manifest.toml", "ca2t_articulation/__init__.py"} <= set(names)
    (core,) = [n for n in names if n.startswith("ca2t_articulation/wheels/ca2t_core-")]  # the library, as a wheel
    with zipfile.ZipFile(zipfile.ZipFile(zip_path).open(core)) as wheel:
        assert {"ca2t_core/model/predictor.py", "ca2t_core/editing/articulation_plan.py"} <= set(wheel.namelist())
    assert not [n for n in names if "__pycache__" in n or n.startswith("tests/")]
    script = tmp_path / "install.py"
    script.write_text(INSTALL_SCRIPT)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    env.pop("PYTHONPATH", None)
    out = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, str(script), str(zip_path), str(files["checkpoint"]),
                           str(files["photo"]), str(out)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads(out.read_text())
    assert report["module"] == "bl_ext.user_default.ca2t_articulation"
    assert report["ca2t_core"].startswith(str(tmp_path / "user"))  # the vendored copy
    assert report["result"] == ["FINISHED"] and report["part_faces"] > 0
    assert report["animated"]


INSTALL_SCRIPT = r'''
import json, sys
import bpy
zip_path, checkpoint, photo, out = sys.argv[1:5]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
module = "bl_ext.user_default.ca2t_articulation"
prefs = bpy.context.preferences.addons[module].preferences
prefs.checkpoint = checkpoint
import ca2t_core
bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0.5))
body = bpy.context.active_object
bpy.ops.mesh.primitive_cube_add(size=0.5, location=(0.9, -0.2, 0.5))
door = bpy.context.active_object
body.select_set(True)
bpy.context.view_layer.objects.active = body
bpy.context.scene.ca2t.use_selected = True
bpy.context.scene.ca2t.image_path = photo
result = bpy.ops.object.ca2t_transfer()
part = body.ca2t.part
json.dump({"module": module, "ca2t_core": ca2t_core.__file__, "result": sorted(result),
           "part_faces": len(part.data.polygons),
           "animated": part.animation_data is not None and part.animation_data.action is not None},
          open(out, "w"))
'''


def test_bundled_wheels_are_listed_in_the_manifest(tmp_path):
    import tomllib
    wheels = tmp_path / "wheels"
    wheels.mkdir()
    names = ["pillow-11.0.0-cp311-cp311-manylinux_2_28_x86_64.whl", "tqdm-4.70.1-py3-none-any.whl"]
    for name in names:
        with zipfile.ZipFile(wheels / name, "w") as z:
            z.writestr("placeholder.txt", "")
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, str(S.ROOT / "blender_addon" / "package.py"), "--out", str(dist),
                    "--wheels", str(wheels)], check=True, cwd=S.ROOT, capture_output=True)
    (zip_path,) = dist.glob("*.zip")
    S.validate_extension(zip_path)
    z = zipfile.ZipFile(zip_path)
    manifest = tomllib.loads(z.read("ca2t_articulation/blender_manifest.toml").decode())
    assert manifest["id"] == "ca2t_articulation" and manifest["schema_version"] == "1.0.0"
    core = [w for w in manifest["wheels"] if w.startswith("./wheels/ca2t_core-")]
    assert len(core) == 1  # the library's own wheel, then the bundled ones
    assert manifest["wheels"] == core + [f"./wheels/{n}" for n in sorted(names)]
    assert manifest["platforms"] == ["linux-x64"]
    assert {f"ca2t_articulation/wheels/{n}" for n in names} <= set(z.namelist())


def test_preferences_find_torch_and_take_an_extra_site_packages(files, tmp_path):
    import torch

    from blender_addon import preferences
    prefs = S.fresh_blender(files["checkpoint"])
    preferences._STATUS["time"] = -1e9
    assert preferences.torch_status() == f"PyTorch {torch.__version__} loaded (CPU), Pillow found"
    extra = tmp_path / "site-packages"
    extra.mkdir()
    prefs.site_packages = str(extra)
    try:
        assert str(extra) in sys.path
    finally:
        sys.path.remove(str(extra))
    devices = [item.identifier for item in prefs.bl_rna.properties["device"].enum_items]
    assert devices == ["cpu", "cuda"]  # fixed, so a saved choice survives; checked at load time


def test_a_stray_selection_does_not_take_over_the_result(scene, files, predictor):
    """With "Selected Meshes as Parts" off (the default), a Select All before Transfer uses the
    active mesh alone: the other mesh is neither a part nor hidden, and the panel names it."""
    cab = _cabinet_object()
    bpy.ops.mesh.primitive_cube_add(size=0.3, location=(3.0, 0.0, 0.0))
    cube = bpy.context.active_object
    cube_faces = len(cube.data.polygons)
    _select(cab, cube, as_parts=False)
    assert bpy.context.scene.ca2t.use_selected is False
    rows = []

    class _Layout:
        def column(self, **_):
            return self

        def row(self, **_):
            return self

        def label(self, text="", **_):
            rows.append(text)

        def __getattr__(self, name):
            return lambda *a, **k: self
    from blender_addon import panels
    panels.VIEW3D_PT_ca2t_transfer.draw(type("P", (), {"layout": _Layout()})(), bpy.context)
    assert any(t.startswith("Not used: Cube") for t in rows), rows
    _transfer()
    assert cab.ca2t.role == "BODY" and cube.ca2t.role == "NONE" and not cube.hide_get()
    assert len(cube.data.polygons) == cube_faces and len(cab.ca2t.merged) == 0
    part = cab.ca2t.part
    n = len(part.data.polygons) + len(cab.data.polygons)
    assert n == len(S.cabinet().mesh().faces)   # the cabinet's faces only, no cube face


def test_the_photo_is_kept_with_the_blend_and_a_broken_one_leaves_nothing(files, tmp_path):
    S.fresh_blender(files["checkpoint"])
    s = bpy.context.scene.ca2t
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    before = set(bpy.data.images.keys())
    s.image_path = str(empty)
    assert set(bpy.data.images.keys()) == before          # no datablock for a broken file
    s.image_path = str(files["photo"])
    (photo,) = [i for i in bpy.data.images if i.get("ca2t_photo")]
    assert photo.use_fake_user and bpy.path.abspath(photo.filepath) == str(files["photo"])
    other = S.write_photo(tmp_path / "other.png")
    s.image_path = str(other)
    tagged = [i for i in bpy.data.images if i.get("ca2t_photo")]
    assert [bpy.path.abspath(i.filepath) for i in tagged] == [str(other)]   # the earlier one went
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    kept = [i for i in bpy.data.images if i.get("ca2t_photo")]
    assert [bpy.path.abspath(i.filepath) for i in kept] == [str(other)]
    assert bpy.context.scene.ca2t.image_path == str(other)
