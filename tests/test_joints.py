"""Several joints on one object in the add-on: Add Joint from Photo, the joint list, and exports
that hold every joint (glTF named animations, URDF read by two parsers, MJCF stepped by MuJoCo).

The network is untrained, so which part each photo moves is arbitrary; the checks are that the
second joint takes another part, that the files agree with each other and with the scene."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.geometry.motion import MotionParams, apply_motion  # noqa: E402

import addon_support as S  # noqa: E402
import sim_support as sim  # noqa: E402


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """A cabinet (body, door, drawer) with two joints from two photos, and its three exports."""
    d = tmp_path_factory.mktemp("joints")
    S.fresh_blender(S.tiny_checkpoint(d / "tiny.pt", seed=2))
    scene = bpy.context.scene
    scene.ca2t.image_path = str(S.write_photo(d / "a.png", seed=1))
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.location = (0.3, -0.2, 0.1)
    bpy.context.view_layer.update()
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    n = len(obj.data.polygons)
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="one joint")
    assert bpy.ops.object.ca2t_add_joint("EXEC_DEFAULT", True,
                                         image=str(S.write_photo(d / "b.png", seed=2))) == {"FINISHED"}
    r = obj.ca2t
    parts = [j.part for j in r.joints]
    out = {"n": n, "body": obj, "parts": parts, "names": [p.name for p in parts],
           "faces": [len(p.data.polygons) for p in parts], "body_faces": len(obj.data.polygons),
           "motions": [MotionParams(j.motion_type, np.array(j.axis), np.array(j.pivot), j.magnitude)
                       for j in r.joints],
           "rest": [S.part_world_vertices(p, 1) for p in parts],
           "end": [S.part_world_vertices(p, 48) for p in parts],
           "actions": [p.animation_data.action.name for p in parts]}
    assert bpy.ops.export_scene.ca2t_gltf(filepath=str(d / "r.glb")) == {"FINISHED"}
    assert bpy.ops.export_scene.ca2t_urdf(directory=str(d)) == {"FINISHED"}
    assert bpy.ops.export_scene.ca2t_mjcf(directory=str(d)) == {"FINISHED"}
    out.update(glb=d / "r.glb", urdf=d / "cabinet_urdf" / "model.urdf", mjcf=d / "cabinet_mjcf" / "model.xml")
    return out


def test_add_joint_splits_another_part_with_its_own_action(result):
    assert len(result["parts"]) == 2
    assert result["body_faces"] + sum(result["faces"]) == result["n"]  # no face lost or shared
    assert len(set(result["actions"])) == 2
    for rest, end, motion in zip(result["rest"], result["end"], result["motions"], strict=True):
        np.testing.assert_allclose(end, apply_motion(rest, motion), atol=1e-4)


def test_the_panel_edits_any_joint_and_the_others_keep_their_keys(result):
    body = result["body"]
    r = body.ca2t
    assert bpy.ops.object.ca2t_select_joint(index=0) == {"FINISHED"}
    assert r.part == result["parts"][0] and r.loaded_joint == 0
    r.magnitude = 0.25  # edits the first joint only; its keys follow, the second's stay
    np.testing.assert_allclose(S.part_world_vertices(r.part, 48),
                               apply_motion(result["rest"][0], MotionParams(
                                   r.motion_type, np.array(r.axis), np.array(r.pivot), 0.25)), atol=1e-4)
    np.testing.assert_allclose(S.part_world_vertices(result["parts"][1], 48), result["end"][1], atol=1e-6)
    assert bpy.ops.object.ca2t_select_joint(index=1) == {"FINISHED"}
    assert r.part == result["parts"][1] and r.joints[0].magnitude == pytest.approx(0.25)
    r.magnitude = result["motions"][1].magnitude
    assert bpy.ops.object.ca2t_select_joint(index=0) == {"FINISHED"}
    r.magnitude = result["motions"][0].magnitude


def test_gltf_holds_one_named_animation_per_joint(result):
    gltf, _ = S.read_glb(result["glb"])
    assert sorted(a["name"] for a in gltf["animations"]) == sorted(result["actions"])
    for name, end in zip(result["names"], result["end"], strict=True):
        assert S.same_point_sets(S.glb_node_vertices_at_end(result["glb"], name), end, atol=1e-4)


def test_urdf_has_every_joint_and_both_parsers_take_it(result):
    robot, ros = sim.parse_urdf(result["urdf"])
    assert sorted(robot.actuated_joint_names) == ["joint_1", "joint_2"]
    for k, (rest, motion) in enumerate(zip(result["rest"], result["motions"], strict=True), start=1):
        (j,) = [x for x in ros.joints if x.name == f"joint_{k}"]
        assert j.type == motion.type
        assert (j.limit.lower, j.limit.upper) == pytest.approx((0.0, motion.magnitude), abs=1e-7)
        got = sim.urdf_link_vertices(robot, f"link_{k}", {f"joint_{k}": motion.magnitude})
        assert S.same_point_sets(got, apply_motion(rest, motion), atol=1e-4)


def test_mjcf_steps_every_joint_to_the_gltf_last_frame(result):
    import mujoco
    model = mujoco.MjModel.from_xml_path(str(result["mjcf"]))
    data = mujoco.MjData(model)
    assert model.njnt == 2
    for k, (rest, motion) in enumerate(zip(result["rest"], result["motions"], strict=True), start=1):
        for share in (0.0, 0.5, 1.0):  # through the range, from rest to the predicted motion
            sim.set_joint(model, data, f"joint_{k}", share * motion.magnitude)
            mujoco.mj_forward(model, data)
            got = sim.mujoco_body_vertices(model, data, f"link_{k}")
            partial = MotionParams(motion.type, motion.axis, motion.origin, share * motion.magnitude)
            assert S.same_point_sets(got, apply_motion(rest, partial), atol=1e-4)
        at_end = S.glb_node_vertices_at_end(result["glb"], result["names"][k - 1])
        assert S.same_point_sets(got, at_end, atol=1e-4)
    mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))


def test_revert_rejoins_every_part(result):
    body = result["body"]
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert len(body.data.polygons) == result["n"] and not len(body.ca2t.joints)
    assert [o.name for o in bpy.data.objects] == [body.name]


def test_undo_takes_back_the_added_joint_in_one_step(tmp_path):
    S.fresh_blender(S.tiny_checkpoint(tmp_path / "tiny.pt", seed=2))
    bpy.context.scene.ca2t.image_path = str(S.write_photo(tmp_path / "a.png", seed=1))
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    name, faces, first = obj.name, len(obj.data.polygons), obj.ca2t.part.name
    bpy.ops.ed.undo_push(message="one joint")
    assert bpy.ops.object.ca2t_add_joint("EXEC_DEFAULT", True) == {"FINISHED"}
    assert len(bpy.data.objects[name].ca2t.joints) == 2
    assert bpy.ops.ed.undo() == {"FINISHED"}
    body = bpy.data.objects[name]
    assert len(body.ca2t.joints) == 1 and body.ca2t.part.name == first
    assert len(body.data.polygons) == faces
    assert sorted(o.name for o in bpy.data.objects) == sorted([name, first, f"{name}_axis"])
