"""A running transfer is safe and the result operators say what they did: the model loads off
the UI thread (the loader touches no bpy), Transfer is greyed out while a run is going, and
Reset / Flip / Revert report their effect, or refuse with a message when the part was deleted
by hand (no AttributeError)."""
import threading

import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("op_safety")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


@pytest.fixture
def body(files):
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    return obj


def test_model_loads_in_a_worker_thread(files):
    from blender_addon import operators
    S.fresh_blender(files["checkpoint"])
    operators._PREDICTORS.clear()
    key = operators.predictor_key(bpy.context)  # main thread: reads the preferences
    got, errors = {}, []

    def work():
        try:
            got["predictor"] = operators.load_predictor(*key)
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert not errors and got["predictor"] is operators.get_predictor(bpy.context)


def test_transfer_is_disabled_while_a_run_is_going(body):
    from blender_addon import operators
    assert bpy.ops.object.ca2t_transfer.poll()
    operators._RUNNING.append("a run")
    try:
        assert not bpy.ops.object.ca2t_transfer.poll()
    finally:
        operators._RUNNING.remove("a run")


def test_reset_flip_revert_report_what_they_did(body, capfd):
    r = body.ca2t
    assert bpy.ops.object.ca2t_reset() == {"FINISHED"}
    assert "(it was not edited)" in capfd.readouterr().out
    r.magnitude = r.magnitude + 0.2
    assert bpy.ops.object.ca2t_reset() == {"FINISHED"}
    assert "(your edits are undone)" in capfd.readouterr().out
    assert bpy.ops.object.ca2t_flip() == {"FINISHED"}
    assert "now moves the other way" in capfd.readouterr().out
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert "back as it was before Transfer" in capfd.readouterr().out


def test_reset_and_flip_after_deleting_the_part_refuse_with_a_message(body):
    bpy.data.objects.remove(body.ca2t.part)
    bpy.context.view_layer.objects.active = body
    for op in (bpy.ops.object.ca2t_reset, bpy.ops.object.ca2t_flip):
        with pytest.raises(RuntimeError, match="was deleted: Revert, then run Transfer again"):
            op()
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}  # and Revert still cleans up
    assert body.ca2t.role == "NONE"
