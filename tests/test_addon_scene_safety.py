"""The add-on changes only what the user asked it to change: other selected meshes are candidate
parts without being joined away (a failed transfer leaves the scene exactly as it was, Revert
restores every object with its modifiers and parents), and the scene's frame range and render
size stay the user's."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.errors import InputError  # noqa: E402

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene_safety")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


@pytest.fixture
def scene(files):
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    return bpy.context.scene


def _three_objects():
    """Body, door and drawer as separate objects; the door has a modifier and a child."""
    cab = S.cabinet()
    objs = [S.mesh_object(bpy, link.mesh, link.name) for link in cab.links]
    objs[1].modifiers.new("bevel", "BEVEL").width = 0.005
    handle = S.mesh_object(bpy, S.cabinet().links[2].mesh, "handle")
    handle.parent = objs[1]
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    for o in objs:
        o.select_set(True)
    bpy.context.view_layer.objects.active = objs[0]
    bpy.context.scene.ca2t.use_selected = True
    bpy.context.view_layer.update()
    return objs, handle


def _snapshot():
    """Every object and mesh as the user sees them: names, meshes, vertex positions, modifiers,
    parents, visibility, and any attribute the add-on could have left."""
    objects = {}
    for o in bpy.data.objects:
        objects[o.name] = (o.type, o.data.name if o.data else None, o.parent.name if o.parent else None,
                           [(m.name, m.type, m.show_viewport) for m in o.modifiers],
                           o.hide_get(), o.hide_render, tuple(map(tuple, o.matrix_world)))
    meshes = {m.name: (np.array([v.co for v in m.vertices]).round(7).tolist(), len(m.polygons),
                       sorted(a.name for a in m.attributes)) for m in bpy.data.meshes}
    return objects, meshes


class _FailingPredictor:
    """A predictor that fails as a broken checkpoint would, after the inputs were read."""

    def predict(self, *args, **kw):
        raise InputError("the network failed on purpose")


def test_a_failed_transfer_leaves_the_scene_as_it_was(scene):
    _three_objects()
    from blender_addon import background
    before = _snapshot()
    background.set_predictor(bpy.context, _FailingPredictor())
    with pytest.raises(RuntimeError, match="failed on purpose"):
        bpy.ops.object.ca2t_transfer()
    assert _snapshot() == before


def test_revert_restores_every_selected_object_with_its_modifiers_and_parents(scene):
    objs, handle = _three_objects()
    before = _snapshot()
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    assert handle.parent == objs[1] and objs[1].modifiers.get("bevel") is not None
    bpy.context.view_layer.objects.active = objs[0]
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert _snapshot() == before
    # and a second transfer works (no leftover candidate attribute breaks it)
    for o in objs:
        o.select_set(True)
    bpy.context.view_layer.objects.active = objs[0]
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}


def test_scene_frame_range_and_render_size_stay_the_users(scene, files):
    scene.frame_start, scene.frame_end = 10, 300
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    scene.ca2t.frame_start, scene.ca2t.frame_end = 20, 60
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    from blender_addon import apply
    frames = sorted({k.co[0] for fc in apply.action_fcurves(obj.ca2t.part) for k in fc.keyframe_points})
    assert frames == [20.0, 60.0]  # where the panel says
    assert bpy.ops.object.ca2t_match_camera() == {"FINISHED"}
    assert (scene.frame_start, scene.frame_end) == (10, 300)
    assert (scene.render.resolution_x, scene.render.resolution_y) == (1920, 1080)
    cam = obj.ca2t.camera.data
    assert cam.background_images[0].image is not None and cam.background_images[0].frame_method == "FIT"


class _BuggyPredictor:
    """A predictor with a bug (not a user error)."""

    def predict(self, *args, **kw):
        return {}["no such key"]


def test_a_bug_is_reported_as_a_bug_with_its_traceback(scene, capsys):
    _three_objects()
    from blender_addon import background
    before = _snapshot()
    background.set_predictor(bpy.context, _BuggyPredictor())
    with pytest.raises(RuntimeError, match="a bug in CA2T .KeyError"):
        bpy.ops.object.ca2t_transfer()
    err = capsys.readouterr().err
    assert "Traceback" in err and "KeyError: 'no such key'" in err
    assert _snapshot() == before


def _full_snapshot():
    """:func:`_snapshot` plus what a result adds: actions and their keys, each object's role
    and result fields (part, joint, candidate parts, joint records) and the datablock counts."""
    objects, meshes = _snapshot()
    from blender_addon.apply import action_fcurves
    actions = {a.name: a.users for a in bpy.data.actions}
    keys = {o.name: sorted((fc.data_path, fc.array_index, [tuple(round(c, 6) for c in k.co)
                                                          for k in fc.keyframe_points])
                           for fc in action_fcurves(o)) for o in bpy.data.objects}
    roles = {}
    for o in bpy.data.objects:
        r = o.ca2t
        roles[o.name] = (r.role, r.part.name if r.part else None, r.arrow.name if r.arrow else None,
                         r.original_mesh.name if r.original_mesh else None, r.motion_type,
                         tuple(round(x, 6) for x in r.axis), tuple(round(x, 6) for x in r.pivot),
                         round(r.magnitude, 6), len(r.parts), len(r.joints), len(r.merged),
                         r.prediction_json, o.animation_data.action.name if o.animation_data and
                         o.animation_data.action else None)
    counts = (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.actions))
    return objects, meshes, actions, keys, roles, counts


class _RaisingPredictor:
    """A predictor whose run fails the way a bug in it would (not a user error)."""

    def predict(self, *args, **kw):
        raise RuntimeError("a fault inside the predictor, on purpose")


class _MismatchedPredictor:
    """A prediction for another mesh (one face fewer): refused by the split before the scene
    changes."""

    def __init__(self, real):
        self.real = real

    def predict(self, *args, **kw):
        prediction = self.real.predict(*args, **kw)
        prediction.face_parts = prediction.face_parts[:-1]
        return prediction


@pytest.mark.parametrize("failure", ["user error", "bug", "refused split"])
def test_a_failed_transfer_again_keeps_the_earlier_result(scene, failure):
    from blender_addon import background
    cab = S.mesh_object(bpy, S.cabinet().mesh(), "cabinet")
    bpy.context.view_layer.objects.active = cab
    cab.select_set(True)
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    part = cab.ca2t.part
    assert part is not None and part.animation_data.action is not None
    before = _full_snapshot()
    real = background.get_predictor(bpy.context)
    failing = {"user error": _FailingPredictor(), "bug": _RaisingPredictor(),
               "refused split": _MismatchedPredictor(real)}[failure]
    background.set_predictor(bpy.context, failing)
    with pytest.raises(RuntimeError):
        bpy.ops.object.ca2t_transfer()
    assert _full_snapshot() == before
    assert cab.ca2t.part == part and cab.data.name.endswith(".ca2t_body")  # the result is still there
    # and it still works: Transfer Again with a working predictor replaces it cleanly
    background.set_predictor(bpy.context, real)
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    assert len([o for o in bpy.data.objects if o.ca2t.role == "PART"]) == 1


STEPS = ["split_meshes", "swap_body_mesh", "make_part_objects", "store_result", "rekey", "add_record"]


@pytest.mark.parametrize("step", STEPS)
def test_a_failure_at_any_step_of_applying_takes_back_the_steps_done(scene, step, monkeypatch):
    """The failure is injected after the step has changed the scene: everything it and the
    steps before it did is taken back, and the transfer reports a bug."""
    from blender_addon import apply, records
    cab = S.mesh_object(bpy, S.cabinet().mesh(), "cabinet")
    cab.modifiers.new("bevel", "BEVEL").width = 0.004
    bpy.context.view_layer.objects.active = cab
    cab.select_set(True)
    bpy.context.view_layer.update()
    before = _full_snapshot()
    owner = records if step == "add_record" else apply
    real = getattr(owner, step)
    ran = []

    def then_fail(*args, **kw):
        real(*args, **kw)
        ran.append(step)
        raise RuntimeError(f"injected after {step}")
    monkeypatch.setattr(owner, step, then_fail)
    with pytest.raises(RuntimeError, match="a bug in CA2T"):
        bpy.ops.object.ca2t_transfer()
    assert ran == [step]
    assert _full_snapshot() == before
    monkeypatch.undo()
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}  # nothing left behind that blocks a new run
