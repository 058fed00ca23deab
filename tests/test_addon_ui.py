"""The add-on speaks Blender's language: the predicted camera's angles are angle properties
(radians, shown in the scene's unit) that still give the predicted pose; every operator that can
be greyed out says why; Seed and the network's settings sit in a closed Advanced subpanel; the
candidate parts show percentages; the panel title is not the button's text and the buttons do
not share icons. And Match Camera lines the predicted pose up with wide and tall photos: the
network saw them padded to a square, the camera sees them as the background's FIT shows them."""
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.editing import articulation_plan as plan  # noqa: E402
from ca2t_core.geometry.camera import CameraPose  # noqa: E402
from ca2t_core.geometry.frame import Normalization  # noqa: E402

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("ui")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


@pytest.fixture
def transferred(files):
    return S.transferred_cabinet(files["checkpoint"], files["photo"])


# ---- angles ------------------------------------------------------------------------------------

def test_camera_angles_are_angle_properties_that_give_the_predicted_pose(transferred):
    from blender_addon import apply, properties, records
    for group in (properties.CA2T_Result, properties.CA2T_Joint):
        for name in ("azimuth", "elevation", "inplane"):
            assert group.bl_rna.properties[name].subtype == "ANGLE", (group, name)
    r = transferred.ca2t
    d = json.loads(r.prediction_json)
    predicted = CameraPose.from_dict(d["pose"])
    # Stored in radians, as Blender keeps angles; in degrees again they are the prediction's.
    for name in ("azimuth", "elevation", "inplane"):
        assert math.degrees(getattr(r, name)) == pytest.approx(getattr(predicted, name), abs=1e-4)
        assert getattr(r.joints[0], name) == getattr(r, name)  # the joint record holds the same
    pose = records.stored_pose(r)
    np.testing.assert_allclose(pose.angles(), predicted.angles(), atol=1e-4)
    norm = Normalization.from_dict(d["normalization"])
    np.testing.assert_allclose(apply.predicted_camera_matrix(transferred),
                               plan.camera_matrix_world(predicted, norm), atol=1e-5)


# ---- poll messages -----------------------------------------------------------------------------

def _operators():
    from blender_addon import export, joint_fix, joint_operators, operators, preferences
    classes = (*operators.classes, *export.classes, *joint_operators.classes, *joint_fix.classes,
               *preferences.classes)
    return [c for c in classes if issubclass(c, bpy.types.Operator)]


def _op(cls):
    module, name = cls.bl_idname.split(".")
    return getattr(getattr(bpy.ops, module), name)


def _greyed_out(reasons: dict, situation: str) -> None:
    """Every add-on operator that cannot run here must say why: Blender puts the poll message
    into the error (without one it says 'failed, context is incorrect')."""
    for cls in _operators():
        op = _op(cls)
        if op.poll():
            continue
        with pytest.raises(RuntimeError) as error:
            op()
        message = str(error.value)
        assert "context is incorrect" not in message, f"{cls.bl_idname} ({situation}) gives no reason"
        reasons.setdefault(cls.bl_idname, set()).add(message.split("poll() ", 1)[1])


def test_every_operator_that_can_be_greyed_out_says_why(files):
    from blender_addon import background, preferences
    reasons = {}
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    _greyed_out(reasons, "nothing selected")
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    _greyed_out(reasons, "a mesh without a result")
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    bpy.ops.object.mode_set(mode="EDIT")
    _greyed_out(reasons, "a result in Edit Mode")
    bpy.ops.object.mode_set(mode="OBJECT")
    background._RUNNING.append("a run")
    preferences._INSTALL["runner"] = SimpleNamespace(running=True)
    try:
        _greyed_out(reasons, "a prediction and an install running")
    finally:
        background._RUNNING.remove("a run")
        preferences._INSTALL["runner"] = None
    assert set(reasons) == {c.bl_idname for c in _operators()}, "each one was greyed out somewhere"
    assert any("Object Mode" in m for m in reasons["object.ca2t_add_joint"])
    assert any("prediction is running" in m for m in reasons["object.ca2t_add_joint"])
    assert reasons["wm.ca2t_install_cancel"] == {"No install is running"}
    assert any("run Transfer Articulation first" in m for m in reasons["object.ca2t_match_camera"])


# ---- panels ------------------------------------------------------------------------------------

class _Layout:
    """Records what a panel's draw() asks of a UILayout: ("prop", data, name), ("operator",
    idname, text, icon), ("label", text)."""

    def __init__(self, rows):
        self.rows = rows

    def column(self, **_):
        return self

    row = box = column

    def prop(self, data, name, **_):
        self.rows.append(("prop", data, name))

    def operator(self, idname, text=None, icon="NONE", **_):
        self.rows.append(("operator", idname, text, icon))
        return SimpleNamespace()

    def label(self, text="", **_):
        self.rows.append(("label", text))

    def __getattr__(self, name):
        return lambda *a, **k: self


def _draw(panel, context=None):
    rows = []
    panel.draw(SimpleNamespace(layout=_Layout(rows)), context or bpy.context)
    return rows


def test_seed_and_the_network_settings_are_in_a_closed_advanced_subpanel(transferred):
    from blender_addon import panels
    advanced = bpy.types.VIEW3D_PT_ca2t_advanced
    assert advanced.bl_parent_id == "VIEW3D_PT_ca2t_transfer" and advanced.bl_label == "Advanced"
    assert "DEFAULT_CLOSED" in advanced.bl_options
    shown = [(type(r[1]).__name__, r[2]) for r in _draw(panels.VIEW3D_PT_ca2t_advanced) if r[0] == "prop"]
    assert ("CA2T_SceneSettings", "seed") in shown
    assert ("CA2T_AddonPreferences", "threshold") in shown and ("CA2T_AddonPreferences", "points_per_part") in shown
    main = [r[2] for r in _draw(panels.VIEW3D_PT_ca2t_transfer) if r[0] == "prop"]
    assert "seed" not in main and "image_path" in main and "refine" in main


def test_candidate_parts_show_percentages(transferred):
    from blender_addon import panels
    assert panels.part_probability_text(0.92) == "92%" and panels.part_probability_text(0.0) == "0%"
    labels = [r[1] for r in _draw(panels.VIEW3D_PT_ca2t_parts) if r[0] == "label"][1:]
    parts = transferred.ca2t.parts
    assert labels == [f"{100 * p.probability:.0f}%" for p in parts] and len(labels) == len(parts)


def test_the_title_is_not_the_button_and_buttons_do_not_share_icons(transferred):
    from blender_addon import panels
    title = panels.VIEW3D_PT_ca2t_transfer.bl_label
    buttons = {}
    for panel in panels.classes:
        for row in _draw(panel):
            # the radio buttons of a list mark the shown item, they do not stand for the button
            if row[0] == "operator" and row[3] not in ("NONE", "RADIOBUT_ON", "RADIOBUT_OFF"):
                buttons.setdefault(row[3], set()).add(row[1])
    shared = {icon: ops for icon, ops in buttons.items() if len(ops) > 1}
    assert shared == {}, f"one icon for several buttons: {shared}"
    transfer = [r for r in _draw(panels.VIEW3D_PT_ca2t_transfer) if r[0] == "operator"][0]
    assert transfer[2] != title and bpy.types.OBJECT_OT_ca2t_transfer.bl_label != title
    transferred.ca2t.motion_type = "prismatic"   # the button says Make Revolute now: its own icon too
    icons = {r[3] for r in _draw(panels.VIEW3D_PT_ca2t_result) if r[0] == "operator" and
             r[1] == "object.ca2t_switch_type"}
    assert icons and transfer[3] not in icons


# ---- Match Camera on wide and tall photos ------------------------------------------------------

def _photo(path, width, height):
    from PIL import Image
    Image.new("RGB", (width, height), (90, 120, 150)).save(path)
    return str(path)


@pytest.mark.parametrize("photo_size", [(130, 65), (64, 128), (96, 96)], ids=["2:1", "1:2", "square"])
@pytest.mark.parametrize("render_size", [(1920, 1080), (600, 900), None], ids=["wide frame", "tall frame",
                                                                                "the photo's size"])
def test_match_camera_puts_the_predicted_view_on_the_photo(files, tmp_path, photo_size, render_size):
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    from blender_addon import apply, records
    w, h = photo_size
    S.fresh_blender(files["checkpoint"])
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = render_size or photo_size
    scene.render.resolution_percentage = 50   # the frame's shape counts, not its scale
    body = S.mesh_object(bpy, S.cabinet().mesh())
    # A stored result: the pose the network predicted on the photo padded to a square.
    pose = CameraPose(azimuth=28.0, elevation=17.0, inplane=-9.0, fov=38.0, distance=2.4)
    norm = Normalization((0.1, -0.2, 0.6), 0.8)
    r = body.ca2t
    r.role = "BODY"
    r.azimuth, r.elevation, r.inplane = records.pose_angles(pose)
    r.fov, r.cam_distance = pose.fov, pose.distance
    r.norm_center, r.norm_scale = norm.center, norm.scale
    r.image_path = _photo(tmp_path / "photo.png", w, h)
    cam = apply.match_camera(bpy.context, body)
    assert scene.camera == cam
    assert (scene.render.resolution_x, scene.render.resolution_y) == (render_size or photo_size)  # the user's
    bg = cam.data.background_images[0]
    assert tuple(bg.image.size) == (w, h) and bg.frame_method == "FIT"
    # Where the network's view puts known points: on the padded square, then on the photo.
    points = np.random.default_rng(0).uniform(-0.6, 0.6, (40, 3)) / norm.scale + np.array(norm.center)
    s = max(w, h)
    uv, depth = pose.project(norm.apply(points), s, s)
    assert (depth > 0).all()
    photo_uv = uv - [(s - w) // 2, (s - h) // 2]
    # Where the Blender camera puts them, on the photo as FIT draws it in the frame.
    fw, fh = scene.render.resolution_x, scene.render.resolution_y
    fit = min(fw / w, fh / h)
    got = []
    for p in points:
        ndc = world_to_camera_view(scene, cam, Vector(p))
        x, y = ndc.x * fw, (1.0 - ndc.y) * fh
        got.append([(x - fw / 2) / fit + w / 2, (y - fh / 2) / fit + h / 2])
    # Odd padding puts the photo half a pixel off the square's centre (to_square rounds down).
    slack = 0.5 * (((s - w) % 2) + ((s - h) % 2))
    np.testing.assert_allclose(np.array(got), photo_uv, atol=1e-3 + slack)


def test_match_camera_warns_that_blender_ignores_the_photo_s_exif_orientation(transferred, tmp_path, capfd):
    from PIL import Image
    path = tmp_path / "sideways.jpg"
    exif = Image.Exif()
    exif[0x0112] = 6  # stored sideways: viewers turn it 90 degrees clockwise
    Image.new("RGB", (80, 40), (90, 120, 150)).save(path, exif=exif)
    from blender_addon import photo_camera
    assert photo_camera.photo_size(str(path)) == (40, 80)   # upright, as the network read it
    capfd.readouterr()
    assert bpy.ops.object.ca2t_match_camera() == {"FINISHED"}
    assert "EXIF" not in capfd.readouterr().out
    transferred.ca2t.image_path = str(path)
    assert bpy.ops.object.ca2t_match_camera() == {"FINISHED"}
    assert "EXIF orientation ignored" in capfd.readouterr().out
