"""The "Articulation" tab of the 3D viewport's sidebar. Drawing only reads properties."""
from __future__ import annotations

import bpy

from . import apply, joint_fix, mask_overlay, preferences


class _Panel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Articulation"


class _ResultPanel(_Panel):
    """A sub-panel of the transfer panel, shown once the active object holds a result."""

    bl_parent_id = "VIEW3D_PT_ca2t_transfer"

    @classmethod
    def poll(cls, context):
        return apply.result_body(context.active_object) is not None


class VIEW3D_PT_ca2t_transfer(_Panel, bpy.types.Panel):
    """The inputs of a transfer and its button (the title is not the button's text)."""

    bl_label = "Photo Transfer"

    def draw(self, context):
        layout = self.layout
        s = context.scene.ca2t
        obj = context.active_object
        body = apply.result_body(obj)
        col = layout.column()
        if obj is None or (obj.type != "MESH" and body is None):
            col.label(text="Select the mesh object at rest", icon="ERROR")
        else:
            col.label(text=f"Object: {(body or obj).name}", icon="MESH_DATA")
            extra = [o for o in context.selected_objects if o.type == "MESH" and o != obj
                     and apply.result_body(o) is None]
            if extra:
                names = ", ".join(o.name for o in extra[:3]) + (" ..." if len(extra) > 3 else "")
                if s.use_selected:
                    col.label(text=f"Also parts: {names}", icon="INFO")
                else:
                    col.label(text=f"Not used: {names} (see Selected Meshes as Parts)", icon="INFO")
            col.prop(s, "use_selected")
        col.prop(s, "image_path")
        image = _image(s.image_path)
        if image is not None and image.preview is not None:
            col.template_icon(icon_value=image.preview.icon_id, scale=8.0)
        col.prop(s, "use_object_box")
        row = col.row(align=True)
        row.active = s.use_object_box
        row.prop(s, "object_box", text="")
        row = col.row(align=True)
        row.prop(s, "frame_start")
        row.prop(s, "frame_end")
        row = col.row(align=True)
        row.prop(s, "extrapolate")
        row.prop(s, "loop", toggle=True)
        col.prop(s, "refine")
        col.separator()
        label = "Transfer Again" if body is not None else "Transfer Articulation"
        col.operator("object.ca2t_transfer", text=label, icon="CON_PIVOT")
        if "not found" in preferences.torch_status():
            col.label(text="PyTorch missing: see the add-on preferences", icon="ERROR")


class VIEW3D_PT_ca2t_advanced(_Panel, bpy.types.Panel):
    """What few people change: the seed of the point sampling and the network's settings (these
    are add-on preferences, kept with them)."""

    bl_label = "Advanced"
    bl_parent_id = "VIEW3D_PT_ca2t_transfer"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        col = layout.column()
        col.prop(context.scene.ca2t, "seed")
        prefs = preferences.get(context)
        if isinstance(prefs, bpy.types.AddonPreferences):  # not when registered without enabling
            col.prop(prefs, "threshold")
            col.prop(prefs, "points_per_part")


def _image(path):
    if not path:
        return None
    abspath = bpy.path.abspath(path)
    for image in bpy.data.images:
        if bpy.path.abspath(image.filepath) == abspath:
            return image
    return None


class VIEW3D_PT_ca2t_result(_ResultPanel, bpy.types.Panel):
    bl_label = "Prediction"

    def draw(self, context):
        layout = self.layout
        body = apply.result_body(context.active_object)
        r = body.ca2t
        col = layout.column()
        col.prop(r, "motion_type")
        col.prop(r, "axis")
        col.prop(r, "pivot")
        col.prop(r, "angle" if r.motion_type == "revolute" else "distance", text="Magnitude")
        row = col.row(align=True)
        row.operator("object.ca2t_flip", icon="ARROW_LEFTRIGHT")
        row.operator("object.ca2t_reset", icon="LOOP_BACK")
        joint_fix.draw_buttons(col, r)
        col.operator("object.ca2t_revert", icon="UNLINKED")


class VIEW3D_PT_ca2t_hypotheses(_ResultPanel, bpy.types.Panel):
    """The hypotheses refinement ranked, best first by the score that ranks them (the joint
    critic's, the mask match and the prior together), each saying which part moves and how; the
    shown one is marked, Next Hypothesis walks them in this order."""

    bl_label = "Hypotheses"

    def draw(self, context):
        from . import hypotheses
        body = apply.result_body(context.active_object)
        hyps, active = hypotheses.stored(body)
        col = self.layout.column(align=True)
        if not hyps:
            col.label(text="None kept (Refine was off)")
            return
        confidence = hypotheses.confidence_text(body)
        if confidence:
            col.label(text=confidence, icon="CHECKMARK" if "likely right" in confidence else "INFO")
        ok = set(hypotheses.usable(body))
        for number, i in enumerate(hypotheses.ranked(hyps), 1):
            h = hyps[i]
            row = col.row(align=True)
            row.enabled = i in ok
            op = row.operator("object.ca2t_next_hypothesis",
                              text=f"{number}. {hypotheses.row_label(h)}",
                              icon="RADIOBUT_ON" if i == active else "RADIOBUT_OFF",
                              depress=i == active, emboss=False)
            op.index = i
            row.label(text=hypotheses.score_text(h))
        self.layout.operator("object.ca2t_next_hypothesis", icon="FORWARD").index = -1


class VIEW3D_PT_ca2t_masks(_ResultPanel, bpy.types.Panel):
    """Why the hypotheses rank as they do: the photo with the masks they were scored against (the
    moving part tinted, the object outlined; ``mask_overlay.mask_overlay_image``) and where each came
    from."""

    bl_label = "Photo Masks"

    def draw(self, context):
        overlay = apply.result_body(context.active_object).ca2t.mask_preview
        col = self.layout.column(align=True)
        if overlay is None or overlay.preview is None:
            col.label(text="None (Refine was off)")
            return
        col.template_icon(icon_value=overlay.preview.icon_id, scale=8.0)
        col.label(text=overlay.get(mask_overlay.CAPTION, ""))


class VIEW3D_PT_ca2t_parts(_ResultPanel, bpy.types.Panel):
    bl_label = "Candidate Parts"

    def draw(self, context):
        r = apply.result_body(context.active_object).ca2t
        col = self.layout.column(align=True)
        col.label(text="Ticked parts move (click to change)")
        for item in r.parts:
            row = col.row()
            op = row.operator("object.ca2t_toggle_part", text=part_row_text(item),
                              icon="CHECKBOX_HLT" if item.moving else "CHECKBOX_DEHLT", emboss=False)
            op.index = item.index
            row.label(text=part_probability_text(item.probability))


class VIEW3D_PT_ca2t_camera(_ResultPanel, bpy.types.Panel):
    bl_label = "Camera"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        r = apply.result_body(context.active_object).ca2t
        col = self.layout.column(align=True)
        for name in ("azimuth", "elevation", "inplane", "field_of_view", "cam_distance"):
            col.prop(r, name)
        self.layout.operator("object.ca2t_match_camera", icon="CAMERA_DATA")


class VIEW3D_PT_ca2t_export(_ResultPanel, bpy.types.Panel):
    bl_label = "Export"

    def draw(self, context):
        row = self.layout.row(align=True)  # the panel says Export: the buttons name the format
        row.operator("export_scene.ca2t_gltf", text="glTF (.glb)")
        row.operator("export_scene.ca2t_urdf", text="URDF")
        row.operator("export_scene.ca2t_mjcf", text="MJCF")


class VIEW3D_PT_ca2t_joints(_ResultPanel, bpy.types.Panel):
    """The joints of the active result: pick one to edit it, add one from another photo."""

    bl_label = "Joints"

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


def part_row_text(item) -> str:
    """A candidate part's row, numbered from 1 as the hypotheses name the parts: "Part 1: 408
    Faces", "Door (Part 2): 12 Faces" for a part from another selected object."""
    number = f"Part {item.index + 1}"
    return f"{item.name} ({number}): {item.faces} Faces" if item.name else f"{number}: {item.faces} Faces"


def part_probability_text(probability: float) -> str:
    """How a candidate part's row shows its probability of moving: "92%"."""
    return f"{probability:.0%}"


classes = (VIEW3D_PT_ca2t_transfer, VIEW3D_PT_ca2t_advanced, VIEW3D_PT_ca2t_result, VIEW3D_PT_ca2t_hypotheses,
           VIEW3D_PT_ca2t_masks, VIEW3D_PT_ca2t_parts,
           VIEW3D_PT_ca2t_camera, VIEW3D_PT_ca2t_export, VIEW3D_PT_ca2t_joints)
