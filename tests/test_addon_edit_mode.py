"""Results and Edit Mode: the operators that swap or split meshes refuse to run while the body or
one of its parts is in Edit Mode (Edit Mode writes its copy of the mesh back on leaving, so a
Revert there lost the part's faces), and a background Transfer whose prediction arrives while
the body is in Edit Mode waits for Object Mode and applies only to the mesh it read."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

RESULT_OPERATORS = ("ca2t_revert", "ca2t_flip", "ca2t_reset", "ca2t_next_hypothesis", "ca2t_toggle_part",
                    "ca2t_match_camera", "ca2t_select_joint", "ca2t_snap_axis", "ca2t_snap_edge",
                    "ca2t_switch_type")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("edit_mode")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


def _faces(obj):
    return len(obj.data.polygons)


@pytest.mark.parametrize("which", ["body", "part"])
def test_result_operators_refuse_edit_mode_and_the_result_stays(files, which):
    body = S.transferred_cabinet(files["checkpoint"], files["photo"])
    part = body.ca2t.part
    before = (_faces(body), _faces(part), sorted(o.name for o in bpy.data.objects))
    target = body if which == "body" else part
    for o in bpy.context.view_layer.objects:
        o.select_set(o == target)
    bpy.context.view_layer.objects.active = target
    assert bpy.ops.object.mode_set(mode="EDIT") == {"FINISHED"}
    assert bpy.context.mode == "EDIT_MESH"
    for name in RESULT_OPERATORS:
        op = getattr(bpy.ops.object, name)
        assert not op.poll(), name
        with pytest.raises(RuntimeError, match="Object Mode"):
            op()
    assert not bpy.ops.export_scene.ca2t_gltf.poll()
    assert bpy.ops.object.mode_set(mode="OBJECT") == {"FINISHED"}
    assert body.ca2t.role == "BODY" and body.ca2t.part == part
    assert (_faces(body), _faces(part), sorted(o.name for o in bpy.data.objects)) == before
    # Back in Object Mode, Revert gives the whole cabinet back.
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert _faces(body) == len(S.cabinet().mesh().faces)


# ---- a background Transfer whose prediction arrives in Edit Mode ------------------------------



@pytest.fixture
def gated(files):
    """The tiny checkpoint's predictor held in ``predict`` until ``release`` is set."""
    import threading
    from types import SimpleNamespace

    from blender_addon import background
    from ca2t_core.model.predictor import Predictor
    real = Predictor(files["checkpoint"])
    gate = SimpleNamespace(entered=threading.Event(), release=threading.Event())

    class Held:
        def predict(self, *args, **kw):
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


def _tick(run, context):
    from types import SimpleNamespace
    return run.modal(context, SimpleNamespace(type="TIMER"))


def _start_in_edit_mode(gated, again=False):
    """A cabinet (transferred once when ``again``) whose background Transfer is started, then the
    body taken into Edit Mode and the prediction let through; returns (body, run, context)."""
    from blender_addon import operators
    body = S.mesh_object(bpy, S.cabinet().mesh())
    body.select_set(True)
    bpy.context.view_layer.objects.active = body
    if again:
        gated.release.set()
        assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
        gated.release.clear()
    run, context = S.operator_as_object(operators.OBJECT_OT_ca2t_transfer, image=""), S.UiContext()
    assert run.invoke(context, None) == {"RUNNING_MODAL"}
    assert gated.entered.wait(60)
    assert bpy.ops.object.mode_set(mode="EDIT") == {"FINISHED"}
    gated.release.set()
    run._thread.join(120)
    for _ in range(3):  # the prediction is there, the body is in Edit Mode: it waits
        assert _tick(run, context) == {"RUNNING_MODAL"}
    assert "leave Edit Mode" in context.workspace.status
    return body, run, context


@pytest.mark.parametrize("again", [False, True], ids=["transfer", "transfer again"])
def test_a_prediction_ready_in_edit_mode_waits_for_object_mode(gated, again):
    n = len(S.cabinet().mesh().faces)
    body, run, context = _start_in_edit_mode(gated, again)
    assert bpy.ops.object.mode_set(mode="OBJECT") == {"FINISHED"}
    assert _tick(run, context) == {"FINISHED"}, run.reports
    part = body.ca2t.part
    # The faces are split once: the body keeps what the part does not take.
    assert len(body.data.polygons) + len(part.data.polygons) == n
    assert len([o for o in bpy.data.objects if o.ca2t.role == "PART"]) == 1
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert len(body.data.polygons) == n
    assert [m.name for m in bpy.data.meshes if m.users == 0] == []  # no orphaned original


def test_a_mesh_edited_during_the_run_gets_no_result(gated):
    import bmesh
    body, run, context = _start_in_edit_mode(gated)
    bm = bmesh.from_edit_mesh(body.data)
    bm.faces.ensure_lookup_table()
    bmesh.ops.delete(bm, geom=[bm.faces[0]], context="FACES_ONLY")
    bmesh.update_edit_mesh(body.data)
    assert bpy.ops.object.mode_set(mode="OBJECT") == {"FINISHED"}
    assert _tick(run, context) == {"CANCELLED"}
    assert "changed while the transfer ran" in run.reports[-1][1]
    assert body.ca2t.role == "NONE" and len(bpy.data.objects) == 1
    assert not [m.name for m in bpy.data.meshes if "ca2t" in m.name]


def test_a_pivot_edited_in_the_panel_while_the_part_is_in_edit_mode_keeps_its_shape(files):
    """The panel's fields are no operators: a pivot typed in while the part is in Edit Mode moves
    the part's edit copy, so leaving Edit Mode keeps the part where it was at rest."""
    body = S.transferred_cabinet(files["checkpoint"], files["photo"])
    part = body.ca2t.part
    rest = S.part_world_vertices(part, 1)
    for o in bpy.context.view_layer.objects:
        o.select_set(o == part)
    bpy.context.view_layer.objects.active = part
    assert bpy.ops.object.mode_set(mode="EDIT") == {"FINISHED"}
    pivot = list(body.ca2t.pivot)
    body.ca2t.pivot = (pivot[0] + 0.1, pivot[1], pivot[2] - 0.05)
    assert bpy.ops.object.mode_set(mode="OBJECT") == {"FINISHED"}
    np.testing.assert_allclose(S.part_world_vertices(part, 1), rest, atol=1e-5)
