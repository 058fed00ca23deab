"""The add-on's dependency promises that hold on any machine: the status line names each of torch
and Pillow that is missing, the device CUDA without a CUDA GPU is refused when the model loads
(here a GPU is hidden, so the check runs on a machine that has one too), and torch's threads
default to half the cores, at most 4."""
import sys

import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("deps")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


@pytest.mark.parametrize("gone, named", [
    (("PIL",), "Pillow not found"),
    (("torch",), "PyTorch not found"),
    (("torch", "PIL"), "PyTorch, Pillow not found"),
])
def test_status_line_names_each_missing_dependency(monkeypatch, gone, named):
    import importlib.util
    S.fresh_blender()
    from blender_addon import preferences
    assert preferences.missing_dependencies() == []
    find_spec = importlib.util.find_spec
    for name in gone:   # as in a Blender without them: not imported, not on the path
        monkeypatch.delitem(sys.modules, name, raising=False)
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in gone else find_spec(name, *a))
    assert preferences.missing_dependencies() == [m for m in preferences.DEPENDENCIES if m in gone]
    preferences._STATUS["time"] = -1e9   # no cached line
    status = preferences.torch_status()
    assert status.startswith(named) and "install below" in status
    monkeypatch.undo()
    preferences._STATUS["time"] = -1e9
    assert "not found" not in preferences.torch_status()


def test_cuda_without_a_cuda_gpu_is_refused_when_the_model_loads(files, monkeypatch):
    import torch

    from blender_addon import background
    from ca2t_core.errors import InputError
    prefs = S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    background._PREDICTORS.clear()
    prefs.device = "cuda"
    assert prefs.device == "cuda"   # the choice is kept; it is checked when the model loads
    with pytest.raises(InputError, match="the device preference is CUDA, but this torch sees no CUDA GPU: "
                                         "choose CPU"):
        background.get_predictor(bpy.context)
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    with pytest.raises(RuntimeError, match="sees no CUDA GPU: choose CPU") as err:
        bpy.ops.object.ca2t_transfer()   # the operator reports it, no traceback
    assert "Traceback" not in str(err.value) and obj.ca2t.role == "NONE"
    assert not background._PREDICTORS, "no model was loaded"


@pytest.mark.parametrize("cores, threads", [(1, 1), (2, 1), (3, 1), (4, 2), (6, 3), (8, 4), (64, 4), (None, 1)])
def test_threads_default_to_half_the_cores_at_most_4(monkeypatch, cores, threads):
    from blender_addon import preferences
    monkeypatch.setattr(preferences.os, "cpu_count", lambda: cores)
    assert preferences.default_threads() == threads


def test_the_threads_preference_starts_at_the_default():
    import os
    prefs = S.fresh_blender()
    from blender_addon import preferences
    assert prefs.threads == preferences.default_threads() == max(1, min(4, (os.cpu_count() or 2) // 2))
