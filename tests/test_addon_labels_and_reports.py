"""The small things a user reads and touches: the field of view is an angle in the scene's unit,
no two fields share a label, labels are in Title Case, Esc is no error, the preference is named
the same everywhere, Transfer leaves the user's selection, a ValueError from inside the predictor
is reported as a bug, and path fields take paths relative to the .blend file."""
import math
import re
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("labels")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


def test_field_of_view_is_an_angle_and_distances_have_their_own_labels(files):
    from blender_addon import records
    body = S.transferred_cabinet(files["checkpoint"], files["photo"])
    r = body.ca2t
    props = r.bl_rna.properties
    assert props["field_of_view"].subtype == "ANGLE"
    assert r.field_of_view == pytest.approx(math.radians(r.fov))
    r.field_of_view = math.radians(50.0)
    assert r.fov == pytest.approx(50.0) and records.stored_pose(r).fov == pytest.approx(50.0)
    names = [p.name for p in props if p.name and p.identifier not in ("rna_type", "name")]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)
    assert props["inplane"].name == "In-Plane"
    assert {props["distance"].name, props["cam_distance"].name} == {"Slide Distance", "Camera Distance"}


def test_candidate_rows_are_in_title_case(files):
    from blender_addon import panels
    body = S.transferred_cabinet(files["checkpoint"], files["photo"])
    item = body.ca2t.parts[0]
    assert panels.part_row_text(item) == f"Part 1: {item.faces} Faces"


def test_the_preference_has_one_name():
    from blender_addon import preferences
    assert preferences.CA2T_AddonPreferences.__annotations__["site_packages"].keywords["name"] == \
        "Extra Site-Packages"
    for path in Path(preferences.__file__).parent.glob("*.py"):
        text = re.sub(r"\"\s*\n\s*\"", "", path.read_text())  # implicitly joined strings as one
        assert "Extra site-packages" not in text, path.name


def test_transfer_keeps_the_users_selection(files):
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    bpy.ops.mesh.primitive_cube_add(location=(3, 0, 0))
    other = bpy.context.active_object
    body = S.mesh_object(bpy, S.cabinet().mesh())
    body.select_set(True)
    bpy.context.view_layer.objects.active = body
    assert other.select_get() and not bpy.context.scene.ca2t.use_selected
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    assert other.select_get() and body.select_get() and bpy.context.view_layer.objects.active == body


def test_a_value_error_inside_the_predictor_is_reported_as_a_bug(files):
    from blender_addon import background

    class Broken:
        def predict(self, *args, **kwargs):
            raise ValueError("operands could not be broadcast together")

    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    background.set_predictor(bpy.context, Broken())
    body = S.mesh_object(bpy, S.cabinet().mesh())
    body.select_set(True)
    bpy.context.view_layer.objects.active = body
    try:
        with pytest.raises(RuntimeError, match=r"a bug in CA2T \(ValueError: operands could not"):
            bpy.ops.object.ca2t_transfer()
    finally:
        background._PREDICTORS.clear()


def test_path_fields_take_blend_relative_paths():
    if "is_path_supports_blend_relative" not in bpy.types.Property.bl_rna.properties:
        pytest.skip("this Blender has no PATH_SUPPORTS_BLEND_RELATIVE (before 4.5)")
    S.fresh_blender()
    structs = [bpy.types.Scene.bl_rna.properties["ca2t"].fixed_type,
               bpy.types.Object.bl_rna.properties["ca2t"].fixed_type,
               bpy.context.preferences.addons["blender_addon"].preferences.bl_rna,
               bpy.ops.object.ca2t_transfer.get_rna_type(), bpy.ops.object.ca2t_add_joint.get_rna_type(),
               bpy.ops.export_scene.ca2t_urdf.get_rna_type(), bpy.ops.export_scene.ca2t_mjcf.get_rna_type()]
    structs.append(structs[1].properties["joints"].fixed_type)
    paths = [(s.identifier, p.identifier, p.is_path_supports_blend_relative) for s in structs
             for p in s.properties if getattr(p, "subtype", "") in ("FILE_PATH", "DIR_PATH")]
    assert len(paths) == 9, paths
    assert all(ok for _, _, ok in paths), [p for p in paths if not p[2]]
