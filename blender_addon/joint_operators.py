"""Operators for bodies with several joints, and the MJCF export.

``object.ca2t_add_joint`` (Add Joint from Photo) predicts one more joint from another photo of
the same object and splits its part off the body (``joints.add_joint``); ``object.ca2t_select_joint``
makes a listed joint the one the panel edits; ``export_scene.ca2t_mjcf`` writes every joint as an
MJCF folder. Each is one undo step; errors are reported, never raised into the UI.
"""
import bpy
from bpy.props import IntProperty, StringProperty

from ca2t_core.errors import CA2TError, InputError

from . import apply, export, joints
from .operators import _ResultOperator, get_predictor


class OBJECT_OT_ca2t_add_joint(_ResultOperator, bpy.types.Operator):
    """Predict another moving part of this object from another photo (one part moved in it) and
    split it off the body; the parts found so far are left out of the candidates"""

    bl_idname = "object.ca2t_add_joint"
    bl_label = "Add Joint from Photo"
    bl_options = {"REGISTER", "UNDO"}

    image: StringProperty(name="Image", subtype="FILE_PATH",
                          description="Photo with the new part moved; empty uses the panel's image")

    def execute(self, context):
        if context.mode != "OBJECT":
            self.report({"ERROR"}, "switch to Object Mode first")
            return {"CANCELLED"}
        body = self.body(context)
        path = self.image or context.scene.ca2t.image_path
        try:
            image = apply.load_image_array(path)
            predictor = get_predictor(context)
            part = joints.add_joint(context, body, image, path, predictor, context.scene.ca2t.seed)
        except (CA2TError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for obj in context.selected_objects:
            obj.select_set(False)
        part.select_set(True)
        body.select_set(True)
        context.view_layer.objects.active = body
        r = body.ca2t
        self.report({"INFO"}, f"joint {len(r.joints)}: {r.motion_type} part '{part.name}' "
                              f"({len(part.data.polygons)} faces)")
        return {"FINISHED"}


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

    directory: StringProperty(name="Folder", subtype="DIR_PATH")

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
