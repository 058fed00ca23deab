"""Operators for bodies with several joints, and the MJCF export.

``object.ca2t_add_joint`` (Add Joint from Photo) predicts one more joint from another photo of
the same object and splits its part off the body (``joints``: prepare, predict, finish); from the
UI the network runs in a worker thread as for Transfer (``operators.PredictionInBackground``:
progress, Esc cancels), from scripts and in background mode synchronously. ``object.ca2t_select_joint``
makes a listed joint the one the panel edits; ``export_scene.ca2t_mjcf`` writes every joint as an
MJCF folder. Each is one undo step; errors are reported, never raised into the UI.
"""
import bpy
from bpy.props import IntProperty, StringProperty

from ca2t_core.errors import CA2TError, InputError

from . import apply, export, joints
from .operators import (
    RESULT_NEEDED,
    _ResultOperator,
    background_modal,
    end_in_background,
    get_predictor,
    load_predictor,
    predictor_key,
    report_failure,
    running_poll,
    start_in_background,
)
from .properties import PATH_OPTIONS


class OBJECT_OT_ca2t_add_joint(_ResultOperator, bpy.types.Operator):
    """Predict another moving part of this object from another photo (one part moved in it) and
    split it off the body; the parts found so far are left out of the candidates"""

    bl_idname = "object.ca2t_add_joint"
    bl_label = "Add Joint from Photo"
    bl_options = {"REGISTER", "UNDO"}

    image: StringProperty(name="Image", subtype="FILE_PATH", options=PATH_OPTIONS,
                          description="Photo with the new part moved; empty uses the panel's image")

    _thread = None
    _timer = None
    _inputs = None

    @classmethod
    def poll(cls, context):
        if not running_poll(cls):
            return False
        if apply.result_body(context.active_object) is None:
            cls.poll_message_set(RESULT_NEEDED)
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode first")
            return False
        return True

    # -- shared steps: prepare (bpy), predict (no bpy), finish (bpy) ---------------------------
    def _prepare(self, context):
        """(body, photo array, photo path); the body read for the network in ``self._inputs``
        (``joints.prepare_joint``: its ``arrays`` are all the worker gets)."""
        if context.mode != "OBJECT":
            raise InputError("switch to Object Mode first")
        body = self.body(context)
        path = self.image or context.scene.ca2t.image_path
        image = apply.load_image_array(path)
        self._inputs = joints.prepare_joint(context, body)
        return body, image, path

    def _discard(self):
        inputs, self._inputs = self._inputs, None
        if inputs is not None:
            joints.discard(inputs)

    def _fail(self, exc):
        self._discard()
        return report_failure(self, exc, "Add Joint")

    def _finish(self, context, body, prediction, path):
        part = joints.finish_joint(context, body, self._inputs, prediction, path)
        self._inputs = None  # the split used the baked mesh
        part.select_set(True)  # the user's selection stays
        body.select_set(True)
        context.view_layer.objects.active = body
        r = body.ca2t
        self.report({"INFO"}, f"joint {len(r.joints)}: {r.motion_type} part '{part.name}' "
                              f"({len(part.data.polygons)} faces)")

    # -- synchronous path (scripts, headless) ---------------------------------------------------
    def execute(self, context):
        try:
            body, image, path = self._prepare(context)
            predictor = get_predictor(context)
            prediction = joints.predict_joint(predictor, image, self._inputs.arrays, context.scene.ca2t.seed)
            self._finish(context, body, prediction, path)
        except Exception as exc:  # noqa: BLE001 - every failure is reported, never a traceback
            return self._fail(exc)
        return {"FINISHED"}

    # -- interactive path: the network in a worker thread, as for Transfer ---------------------
    def invoke(self, context, event):
        if context.window is None:  # no event loop (background mode): nothing to keep responsive
            return self.execute(context)
        try:
            key = predictor_key(context)
            body, image, path = self._prepare(context)
        except Exception as exc:  # noqa: BLE001 - reported: a user error, or a bug as a bug
            return self._fail(exc)
        self._state = body, path
        arrays, seed = self._inputs.arrays, context.scene.ca2t.seed

        def work():  # no bpy in here: the arrays, the photo and the preferences' key only
            return joints.predict_joint(load_predictor(*key), image, arrays, seed)

        return start_in_background(self, context, body, work)

    def modal(self, context, event):
        body, path = self._state
        return background_modal(self, context, event, "joint prediction",
                                complete=lambda prediction: self._finish(context, body, prediction, path),
                                fail=self._fail, discard=self._discard)

    def cancel(self, context):
        """Blender ends the run (another file loaded, the window closed)."""
        if self._timer is not None:
            end_in_background(self, context)
            self._discard()


class OBJECT_OT_ca2t_select_joint(_ResultOperator, bpy.types.Operator):
    """Show and edit this joint in the panel"""

    bl_idname = "object.ca2t_select_joint"
    bl_label = "Select Joint"
    bl_options = {"REGISTER", "UNDO"}

    index: IntProperty(name="Joint", min=0)

    def execute(self, context):
        body = self.body(context)
        try:
            joints.load_joint(body, self.index, context.scene)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}


class EXPORT_SCENE_OT_ca2t_mjcf(_ResultOperator, bpy.types.Operator):
    """Export the result as an MJCF folder <object>_mjcf (model.xml and one mesh per link) with
    every joint, limits from rest to the predicted magnitude, for MuJoCo"""

    bl_idname = "export_scene.ca2t_mjcf"
    bl_label = "Export MJCF"

    directory: StringProperty(name="Folder", subtype="DIR_PATH", options=PATH_OPTIONS)

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        if not self.directory:
            self.report({"ERROR"}, "choose a folder to write the MJCF into")
            return {"CANCELLED"}
        try:
            body = self.body(context)
            folder, overwrite = export.urdf_folder_in(self.directory, body, "mjcf")
            folder = export.export_mjcf(context, body, folder, overwrite=overwrite)
        except (CA2TError, OSError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {folder}")
        return {"FINISHED"}


class VIEW3D_PT_ca2t_joints(bpy.types.Panel):
    """The joints of the active result: pick one to edit it, add one from another photo."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Articulation"
    bl_parent_id = "VIEW3D_PT_ca2t_transfer"
    bl_label = "Joints"

    @classmethod
    def poll(cls, context):
        return apply.result_body(context.active_object) is not None

    def draw(self, context):
        r = apply.result_body(context.active_object).ca2t
        col = self.layout.column(align=True)
        for i, j in enumerate(r.joints):
            name = j.part.name if j.part is not None else f"joint {i + 1}"
            kind = r.motion_type if i == r.loaded_joint else j.motion_type
            op = col.operator("object.ca2t_select_joint", text=f"{i + 1}. {name} ({kind})",
                              icon="RADIOBUT_ON" if i == r.loaded_joint else "RADIOBUT_OFF",
                              depress=i == r.loaded_joint)
            op.index = i
        self.layout.operator("object.ca2t_add_joint", icon="ADD")


classes = (OBJECT_OT_ca2t_add_joint, OBJECT_OT_ca2t_select_joint, EXPORT_SCENE_OT_ca2t_mjcf)
panel_classes = (VIEW3D_PT_ca2t_joints,)
