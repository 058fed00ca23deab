"""Modifiers that render differently from the viewport survive Transfer: a Subsurf with a higher
render level and a render-only Bevel stay live on the body and are copied onto the part, so F12
renders what it rendered before (they used to be baked at the viewport's level and switched off
for render too). Modifiers that render as they show are baked into the split, as before."""
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("render_modifiers")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


def _settings(obj):
    out = []
    for m in obj.modifiers:
        row = [m.name, m.type, m.show_viewport, m.show_render]
        if m.type == "SUBSURF":
            row += [m.levels, m.render_levels]
        if m.type == "BEVEL":
            row += [round(m.width, 6), m.segments]
        out.append(row)
    return out


def test_render_levels_and_render_only_modifiers_are_kept(files):
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    mesh = S.cabinet().mesh()
    obj = S.mesh_object(bpy, mesh)
    weld = obj.modifiers.new("Weld", "WELD")  # renders as it shows: baked
    sub = obj.modifiers.new("Subdivision", "SUBSURF")
    sub.levels, sub.render_levels = 1, 2
    bevel = obj.modifiers.new("Bevel", "BEVEL")
    bevel.width, bevel.segments = 0.01, 3
    bevel.show_viewport = False  # render only
    assert weld.show_render
    before = _settings(obj)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    part = obj.ca2t.part
    after = _settings(obj)
    assert after[0][:2] == ["Weld", "WELD"] and after[0][2:4] == [False, False]  # baked, hidden
    assert after[1:] == before[1:]  # the Subsurf and the Bevel as they were
    assert _settings(part) == before[1:]  # and copied onto the part
    # The split holds the mesh before subdivision, each face once.
    assert len(obj.data.polygons) + len(part.data.polygons) == len(mesh.faces)
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert _settings(obj) == before and len(obj.data.polygons) == len(mesh.faces)


def test_a_modifier_that_cannot_be_copied_bakes_the_stack_as_before(files):
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    sub = obj.modifiers.new("Subdivision", "SUBSURF")
    sub.levels, sub.render_levels = 1, 2
    obj.modifiers.new("Displace", "DISPLACE")  # may read a texture in object space: not copied
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    assert [(m.show_viewport, m.show_render) for m in obj.modifiers] == [(False, False)] * 2
    assert len(obj.ca2t.part.modifiers) == 0
