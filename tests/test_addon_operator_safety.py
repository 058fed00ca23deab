"""A running transfer is safe and the result operators say what they did: the model loads off
the UI thread (the loader touches no bpy), Transfer is greyed out while a run is going, a body
deleted or undone during a run ends it with a message, and Reset / Flip / Revert report their
effect, or refuse with a message when the part was deleted by hand (no AttributeError).

The interactive run (``invoke`` -> worker thread -> ``modal`` timer ticks) needs a window: in
background mode ``bpy.ops`` never calls ``invoke`` (``INVOKE_DEFAULT`` runs ``execute``) and an
operator instance cannot be made from Python. So ``UiRun`` runs the operator's own methods
(``invoke``, ``modal`` and what they call, taken from the class) on a plain object, with
``bpy.context`` plus a stand-in window, window manager (timer, progress, modal handler) and
workspace (status text); the test delivers the timer ticks. The worker thread, the predictor,
the scene and ``poll`` (through ``bpy.ops``) are the real ones."""
import threading
from types import SimpleNamespace

import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("op_safety")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


@pytest.fixture
def body(files):
    return S.transferred_cabinet(files["checkpoint"], files["photo"])


def test_model_loads_in_a_worker_thread(files):
    from blender_addon import background
    S.fresh_blender(files["checkpoint"])
    background._PREDICTORS.clear()
    key = background.predictor_key(bpy.context)  # main thread: reads the preferences
    got, errors = {}, []

    def work():
        try:
            got["predictor"] = background.load_predictor(*key)
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert not errors and got["predictor"] is background.get_predictor(bpy.context)


def ui_run():
    """``OBJECT_OT_ca2t_transfer`` as a plain object (``addon_support.operator_as_object``)."""
    from blender_addon import operators
    return S.operator_as_object(operators.OBJECT_OT_ca2t_transfer, image="")


TIMER, ESC = SimpleNamespace(type="TIMER"), SimpleNamespace(type="ESC")


@pytest.fixture
def gated(files):
    """The add-on's predictor (the tiny checkpoint) held at the start of ``predict`` until
    ``release`` is set; ``entered`` is set once the worker thread is in there."""
    from blender_addon import background
    from ca2t_core.model.predictor import Predictor
    real = Predictor(files["checkpoint"])
    gate = SimpleNamespace(entered=threading.Event(), release=threading.Event(), calls=0)

    class Held:
        def predict(self, *args, **kw):
            gate.calls += 1
            gate.entered.set()
            assert gate.release.wait(120), "the test never released the prediction"
            return real.predict(*args, **kw)

    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    background.set_predictor(bpy.context, Held())
    yield gate
    gate.release.set()
    background._RUNNING.clear()
    background._PREDICTORS.clear()


def _body():
    return S.active_cabinet()


def _start(gate):
    """Start an interactive transfer of the active object; returns (run, its context) once the
    worker thread is inside ``predict``."""
    run, context = ui_run(), S.UiContext()
    assert run.invoke(context, None) == {"RUNNING_MODAL"}
    assert gate.entered.wait(60), "the worker thread never reached the predictor"
    assert context.window_manager.handlers == [run] and len(context.window_manager.timers) == 1
    assert "Esc to cancel" in context.workspace.status
    return run, context


def _ended(run, context):
    """The run left nothing behind: not running, timer removed, progress and status ended."""
    from blender_addon import background
    assert run not in background._RUNNING
    assert context.window_manager.timers == [] and context.window_manager.progress[-1] == ("end",)
    assert context.workspace.status is None


def test_transfer_is_disabled_while_a_run_is_going(gated):
    body = _body()
    assert bpy.ops.object.ca2t_transfer.poll()
    run, context = _start(gated)
    assert run._thread.is_alive()
    assert not bpy.ops.object.ca2t_transfer.poll(), "Transfer must be greyed out during a run"
    assert run.modal(context, TIMER) == {"RUNNING_MODAL"}   # a tick while the network runs
    assert not bpy.ops.object.ca2t_transfer.poll()
    assert body.ca2t.role == "NONE"                          # nothing applied yet
    gated.release.set()
    run._thread.join(120)
    assert not run._thread.is_alive()
    assert run.modal(context, TIMER) == {"FINISHED"}
    _ended(run, context)
    assert bpy.ops.object.ca2t_transfer.poll(), "Transfer is available again after the run"
    assert body.ca2t.role == "BODY" and body.ca2t.part is not None and gated.calls == 1
    assert run.reports and run.reports[-1][0] == {"INFO"}


def test_escape_cancels_a_run_and_changes_nothing(gated):
    body = _body()
    objects = sorted(o.name for o in bpy.data.objects)
    run, context = _start(gated)
    assert run.modal(context, ESC) == {"CANCELLED"}
    _ended(run, context)
    assert run.reports == [({"INFO"}, "transfer cancelled")]  # the user's choice, not an error
    assert bpy.ops.object.ca2t_transfer.poll()
    gated.release.set()
    run._thread.join(120)
    assert sorted(o.name for o in bpy.data.objects) == objects and body.ca2t.role == "NONE"


@pytest.mark.parametrize("how", ["deleted", "removed from the scene", "undone"])
def test_body_gone_during_a_run_ends_it_with_a_message(gated, how):
    if how == "undone":
        bpy.ops.ed.undo_push(message="empty scene")
    body = _body()
    name = body.name
    if how == "undone":
        bpy.ops.ed.undo_push(message="body added")
    run, context = _start(gated)
    if how == "deleted":
        bpy.data.objects.remove(body)
    elif how == "removed from the scene":
        bpy.context.scene.collection.objects.unlink(body)   # the object stays in bpy.data
    else:
        assert bpy.ops.ed.undo() == {"FINISHED"}            # back before the body was added
        assert name not in bpy.data.objects
    assert run._thread.is_alive()                            # the network is still running
    assert run.modal(context, TIMER) == {"CANCELLED"}       # the next tick ends the run
    _ended(run, context)
    assert len(run.reports) == 1
    level, message = run.reports[0]
    assert level == {"ERROR"} and "the object went away while" in message
    assert "(deleted or undone); nothing was changed" in message
    gated.release.set()
    run._thread.join(120)
    # the prediction that arrives afterwards is dropped: no part, no arrow appears
    assert not [o.name for o in bpy.data.objects if o.name != name and o.name.startswith(name)]
    assert not [m.name for m in bpy.data.meshes if "ca2t" in m.name]   # nor the baked copy
    _body()
    assert bpy.ops.object.ca2t_transfer.poll(), "Transfer is available again for the next object"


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
