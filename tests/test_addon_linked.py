"""Objects from a library: Transfer refuses a linked object, one with a linked mesh and a library
override before any work, saying why and what to do, and leaves the scene as it was (a part
added beside a linked body doubled the door after reopening: the body is read again from the
library)."""
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("linked")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png"),
            "dir": d}


def _library(files):
    """A .blend holding the cabinet; returns its path."""
    path = files["dir"] / "library.blend"
    if not path.exists():
        S.fresh_blender()
        obj = S.mesh_object(bpy, S.cabinet().mesh())
        bpy.data.libraries.write(str(path), {obj}, fake_user=True)
    return path


def _scene(files, how):
    path = _library(files)
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    with bpy.data.libraries.load(str(path), link=how != "local mesh linked") as (src, dst):
        dst.objects = ["cabinet"] if how != "local mesh linked" else []
        dst.meshes = [] if how != "local mesh linked" else ["cabinet"]
    if how == "local mesh linked":
        with bpy.data.libraries.load(str(path), link=True) as (src, dst):
            dst.meshes = ["cabinet"]
        obj = bpy.data.objects.new("cabinet_local", bpy.data.meshes["cabinet", str(path)])
    else:
        obj = bpy.data.objects["cabinet", str(path)]
        if how == "override":
            obj = obj.override_create(remap_local_usages=True)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


@pytest.mark.parametrize("how,words", [("linked", "is linked from the library"),
                                       ("override", "is a library override"),
                                       ("local mesh linked", "comes from a library")])
def test_transfer_refuses_library_objects_before_any_work(files, how, words):
    obj = _scene(files, how)
    state = (sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes))
    assert not bpy.ops.object.ca2t_transfer.poll()
    with pytest.raises(RuntimeError, match=words) as error:
        bpy.ops.object.ca2t_transfer()
    assert "Make Local" in str(error.value)
    assert (sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes)) == state
    assert obj.ca2t.role == "NONE"


def test_the_check_runs_in_transfer_itself_as_well(files):
    """The UI's worker path does not go through poll: prepare refuses as well."""
    from blender_addon import operators
    from ca2t_core.errors import InputError
    _scene(files, "linked")
    run = S.operator_as_object(operators.OBJECT_OT_ca2t_transfer, image="")
    with pytest.raises(InputError, match="is linked from the library"):
        run.prepare(bpy.context)
