"""Add Joint from Photo runs the network as Transfer does: its steps are prepare (bpy), predict
(arrays only, run in a worker thread from the UI) and finish (bpy); from the UI a modal timer
follows the worker, Esc cancels, a deleted body ends the run with a message, and a failure in
the worker is reported as Transfer reports it (a user error with its message, anything else as
a bug). In background mode (no window) invoke runs execute, as Transfer does.

As in ``test_addon_operator_safety``, the interactive run uses the operator's own methods on a
plain object with ``bpy.context`` plus a stand-in window manager and workspace (background mode
has no window); the worker thread, the predictor and the scene are real."""
import dataclasses
import threading
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.errors import InputError  # noqa: E402

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("joint_background")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt", seed=2), "a": S.write_photo(d / "a.png", seed=1),
            "b": S.write_photo(d / "b.png", seed=2)}


@pytest.fixture
def body(files):
    """A cabinet with one joint (Transfer ran), the panel's photo the second one."""
    from blender_addon import background
    S.fresh_blender(files["checkpoint"])
    background._PREDICTORS.clear()
    scene = bpy.context.scene
    scene.ca2t.image_path = str(files["a"])
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    scene.ca2t.image_path = str(files["b"])
    yield obj
    background._RUNNING.clear()
    background._PREDICTORS.clear()


def _state():
    """What the user sees of the file: objects, meshes, and the body's joints."""
    return (sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes))


def test_prepare_hands_the_worker_arrays_only_and_finish_makes_the_joint(body, files):
    from blender_addon import apply, background, joints
    inputs = joints.prepare_joint(bpy.context, body)
    fields = {f.name: getattr(inputs.arrays, f.name) for f in dataclasses.fields(inputs.arrays)}
    assert all(isinstance(v, (np.ndarray, int)) for v in fields.values()), fields
    assert not any(isinstance(v, bpy.types.bpy_struct) for v in fields.values())
    image = apply.load_image_array(str(files["b"]))
    predictor = background.get_predictor(bpy.context)
    got = {}
    worker = threading.Thread(target=lambda: got.update(p=joints.predict_joint(predictor, image, inputs.arrays)))
    worker.start()
    worker.join(120)
    prediction = got["p"]
    assert len(prediction.face_parts) == inputs.arrays.n_body_triangles == len(inputs.source.triangles)
    assert len(prediction.moving_parts) == inputs.arrays.n_body   # earlier parts never move again
    part = joints.finish_joint(bpy.context, body, inputs, prediction, str(files["b"]))
    assert len(body.ca2t.joints) == 2 and body.ca2t.joints[1].part == part
    assert part.name == f"{body.name}_part_2"


def test_finish_refuses_a_body_changed_meanwhile_and_discard_leaves_nothing(body, files):
    from blender_addon import apply, background, joints
    meshes = sorted(m.name for m in bpy.data.meshes)
    inputs = joints.prepare_joint(bpy.context, body)
    assert len(bpy.data.meshes) == len(meshes) + 1  # the baked copy the split will use
    prediction = joints.predict_joint(background.get_predictor(bpy.context),
                                      apply.load_image_array(str(files["b"])), inputs.arrays)
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    with pytest.raises(InputError, match="changed while Add Joint ran"):
        joints.finish_joint(bpy.context, body, inputs, prediction, str(files["b"]))
    joints.discard(inputs)
    assert body.ca2t.role == "NONE" and len(bpy.data.meshes) == len(meshes) - 2  # part's and baked body's gone


def _ui_run():
    """``OBJECT_OT_ca2t_add_joint`` as a plain object (``addon_support.operator_as_object``)."""
    from blender_addon import joint_operators
    return S.operator_as_object(joint_operators.OBJECT_OT_ca2t_add_joint, image="", _thread=None, _timer=None,
                                _inputs=None)


TIMER, ESC = SimpleNamespace(type="TIMER"), SimpleNamespace(type="ESC")


class _Predictor:
    """Raises ``error`` from the worker thread, or predicts with the real weights; records the
    thread it ran in."""

    def __init__(self, real, error=None):
        self.real, self.error, self.threads = real, error, []

    def predict(self, *args, **kw):
        self.threads.append(threading.current_thread())
        if self.error is not None:
            raise self.error
        return self.real.predict(*args, **kw)


def _use(error=None):
    from blender_addon import background
    predictor = _Predictor(background.get_predictor(bpy.context), error)
    background.set_predictor(bpy.context, predictor)
    return predictor


def _start():
    from blender_addon import background
    run, context = _ui_run(), S.UiContext()
    assert run.invoke(context, None) == {"RUNNING_MODAL"}
    assert context.window_manager.handlers == [run] and len(context.window_manager.timers) == 1
    assert "Esc to cancel" in context.workspace.status and run in background._RUNNING
    return run, context


def _ended(run, context):
    from blender_addon import background
    assert run not in background._RUNNING
    assert context.window_manager.timers == [] and context.window_manager.progress[-1] == ("end",)
    assert context.workspace.status is None


def test_from_the_ui_the_network_runs_in_a_worker_thread(body):
    predictor = _use()
    run, context = _start()
    with pytest.raises(RuntimeError, match="A prediction is running"):
        bpy.ops.object.ca2t_transfer()          # both are greyed out, saying why
    with pytest.raises(RuntimeError, match="A prediction is running"):
        bpy.ops.object.ca2t_add_joint()
    run._thread.join(120)
    assert run.modal(context, TIMER) == {"FINISHED"}
    _ended(run, context)
    assert predictor.threads and predictor.threads[0] is not threading.main_thread()
    assert len(body.ca2t.joints) == 2 and run.reports[-1][0] == {"INFO"}
    assert bpy.ops.object.ca2t_add_joint.poll()


@pytest.mark.parametrize("error, message", [
    (InputError("the network refused on purpose"), "^the network refused on purpose$"),
    (KeyError("pose"), r"^Add Joint failed, a bug in CA2T \(KeyError: 'pose'\); the console has the details$"),
])
def test_a_failure_in_the_worker_is_reported_as_transfer_reports_it(body, error, message):
    import re
    _use(error)
    before = _state()
    run, context = _start()
    run._thread.join(120)
    assert run.modal(context, TIMER) == {"CANCELLED"}
    _ended(run, context)
    assert len(run.reports) == 1 and run.reports[0][0] == {"ERROR"}
    assert re.search(message, run.reports[0][1]), run.reports
    assert _state() == before and len(body.ca2t.joints) == 1  # the baked copy is gone too


def test_escape_cancels_and_a_deleted_body_ends_the_run(body):
    _use()
    before = _state()
    run, context = _start()
    assert run.modal(context, ESC) == {"CANCELLED"}
    _ended(run, context)
    assert run.reports == [({"INFO"}, "joint prediction cancelled")]  # the user's choice, not an error
    run._thread.join(120)
    assert _state() == before
    run, context = _start()
    bpy.data.objects.remove(body)
    assert run.modal(context, TIMER) == {"CANCELLED"}
    _ended(run, context)
    assert "went away while the joint prediction ran" in run.reports[-1][1]
    run._thread.join(120)


def test_without_a_window_invoke_runs_execute(body):
    run, context = _ui_run(), S.UiContext(window=None)
    assert run.invoke(context, None) == {"FINISHED"}
    assert run._thread is None and len(body.ca2t.joints) == 2   # done at once, no worker
    assert run.reports[-1][0] == {"INFO"}
