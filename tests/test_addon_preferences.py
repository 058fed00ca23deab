"""Add-on preferences by Blender's rules: "Install PyTorch" respects Allow Online Access and
installs pinned versions, the status line checks every module the add-on needs (Pillow too), a
saved CUDA device choice does not come back empty, and the network runs on a bounded number of
torch threads."""
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("prefs")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


def test_install_refuses_without_online_access():
    S.fresh_blender()
    assert not bpy.app.online_access  # factory settings: Blender's default is offline
    with pytest.raises(RuntimeError, match="Allow Online Access"):
        bpy.ops.wm.ca2t_install_torch()
    from blender_addon import preferences
    assert preferences.PINNED == ("torch==2.13.0", "pillow==13.0.0")
    assert preferences.TORCH_INDEX.endswith("/whl/cpu")


def test_status_checks_every_dependency():
    from blender_addon import preferences
    S.fresh_blender()
    assert set(preferences.DEPENDENCIES) == {"torch", "PIL"}
    assert preferences.missing_dependencies() == []
    preferences._STATUS["time"] = -1e9
    assert "Pillow found" in preferences.torch_status()


def test_cuda_choice_is_kept_and_checked_when_the_model_loads(files):
    prefs = S.fresh_blender(files["checkpoint"])
    items = [i.identifier for i in prefs.bl_rna.properties["device"].enum_items]
    assert items == ["cpu", "cuda"]  # fixed: a saved "cuda" is valid before torch is loaded
    prefs.device = "cuda"
    assert prefs.device == "cuda"
    import torch
    if not torch.cuda.is_available():
        from blender_addon import background
        from ca2t_core.errors import InputError
        with pytest.raises(InputError, match="sees no CUDA GPU"):
            background.get_predictor(bpy.context)


def test_the_network_runs_on_the_preferred_number_of_threads(files):
    import torch
    prefs = S.fresh_blender(files["checkpoint"])
    assert 1 <= prefs.threads <= 4
    before = torch.get_num_threads()
    try:
        bpy.context.scene.ca2t.image_path = str(files["photo"])
        # Whatever torch was set to before (other test modules set 1 thread at import), the run
        # takes the preference: two settings, each different from torch's count before the run.
        for preferred, set_before in ((2, 3), (1, 2)):
            for other in bpy.context.view_layer.objects:
                other.select_set(False)
            obj = S.mesh_object(bpy, S.cabinet().mesh())
            obj.select_set(True)
            bpy.context.view_layer.objects.active = obj
            torch.set_num_threads(set_before)
            prefs.threads = preferred
            assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
            assert torch.get_num_threads() == preferred
    finally:
        torch.set_num_threads(before)
