"""Exporting a transfer result: the File > Export and Export panel operators and what they write,
animated glTF binary, a URDF folder and an MJCF folder.

The operators (``export_scene.ca2t_gltf`` / ``_urdf`` / ``_mjcf``) act on the active object's
result (``result_poll.ResultOperator``) and report what they wrote or why not. glTF: Blender's own
exporter on the body and every joint's part (not the arrows or the camera), animation sampled
every frame so the file plays the same motion as the keys; each part has its own action, so the
file holds one named animation per joint. URDF and MJCF: the body and the parts at rest as an
``ArticulatedObject`` with one joint per part (``articulation_plan.articulated_joints``), limits
from rest to the predicted magnitude (not the animation's Amount), written by
``ca2t_core.formats.urdf_export`` (Blender's frame by default, or the PartNet-Mobility layout the
project's loader reads) and ``ca2t_core.formats.mjcf_export``.
"""
from __future__ import annotations

import os

import bpy
import numpy as np
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from ca2t_core.editing import articulation_plan as plan
from ca2t_core.errors import CA2TError, InputError
from ca2t_core.geometry.articulated import Material, Mesh

from . import joints
from .properties import PATH_OPTIONS
from .result_poll import ResultOperator


def export_gltf(context, body, path: str) -> str:
    """Write ``body`` and its animated part to ``path`` (.glb). Returns the path."""
    r = body.ca2t
    if r.part is None:
        raise InputError("nothing to export: run Transfer Articulation first")
    path = bpy.path.abspath(path)
    if not path.lower().endswith(".glb"):
        path += ".glb"
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    view_layer = context.view_layer
    selected = list(context.selected_objects)
    active = view_layer.objects.active
    frame = context.scene.frame_current
    parts = joints.parts(body)
    frames = _joint_frames(context, body, parts) if _sheared(body) else []
    exported = [body, *parts, *(f for f, _, _ in frames)]
    for o in selected:
        o.select_set(False)
    for o in exported:
        o.select_set(True)
    view_layer.objects.active = body
    try:
        context.scene.frame_set(context.scene.ca2t.frame_start)  # export the rest state as the mesh
        bpy.ops.export_scene.gltf(filepath=path, export_format="GLB", use_selection=True,
                                  export_animations=True, export_force_sampling=True,
                                  export_apply=False, export_cameras=False, export_lights=False)
    finally:
        for _empty, part, parent_inverse in frames:  # the parts back on the body, as they were
            part.parent = body
            part.matrix_parent_inverse = parent_inverse
        for o in exported:
            o.select_set(False)
        for o in selected:
            if o.name in view_layer.objects:
                o.select_set(True)
        view_layer.objects.active = active
        for empty, _, _ in frames:
            bpy.data.objects.remove(empty)
        context.scene.frame_set(frame)
    return path


def _sheared(body) -> bool:
    """True when ``body``'s world matrix scales unevenly (or shears): a part's parent space is
    then no translation / rotation / scale that a glTF node can hold."""
    m = np.array(body.matrix_world, dtype=np.float64)[:3, :3]
    gram = m.T @ m
    mean = float(np.trace(gram)) / 3.0
    return bool(np.abs(gram - mean * np.eye(3)).max() > 1e-6 * max(mean, 1e-12))


def _joint_frames(context, body, parts) -> list:
    """For the export of a body with a sheared world matrix: each part moved (for the export
    only) under an empty at the frame its keys are in (its parent space, the world when its
    joint was made), so the file holds the part's motion without the body's scale; returns
    [(empty, part, its matrix_parent_inverse)] to put back."""
    from mathutils import Matrix
    frames = []
    for part in parts:
        parent_inverse = part.matrix_parent_inverse.copy()
        empty = bpy.data.objects.new(part.name + "_frame", None)
        context.scene.collection.objects.link(empty)
        empty.matrix_world = body.matrix_world @ parent_inverse
        frames.append((empty, part, parent_inverse))
        part.parent = empty
        part.matrix_parent_inverse = Matrix.Identity(4)
    context.view_layer.update()
    return frames


def _material(mat) -> Material:
    if mat is None:
        return Material("default")
    color = tuple(mat.diffuse_color[:3])
    roughness = float(mat.roughness)
    texture = None
    if mat.node_tree is not None:
        bsdf = next((n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
        if bsdf is not None:
            base = bsdf.inputs["Base Color"]
            color = tuple(base.default_value[:3])
            roughness = float(bsdf.inputs["Roughness"].default_value)
            # An image texture feeding the base colour goes along (the writer copies it).
            linked = base.links[0].from_node if base.is_linked else None
            if linked is not None and linked.type == "TEX_IMAGE" and linked.image is not None:
                path = bpy.path.abspath(linked.image.filepath)
                texture = path if os.path.isfile(path) else None
    return Material(mat.name, tuple(float(c) for c in color), roughness, texture=texture)


def core_mesh(obj, matrix: np.ndarray) -> Mesh:
    """``obj``'s mesh (as displayed, modifiers applied) as a ``ca2t_core`` Mesh, triangulated,
    vertices moved by the (4, 4) ``matrix`` from object space, UVs of the active layer per
    corner, materials from the Principled BSDF base colour."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    me = evaluated.to_mesh()
    try:
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        lt = me.loop_triangles
        tris = np.empty(len(lt) * 3, np.int32)
        lt.foreach_get("vertices", tris)
        mids = np.empty(len(lt), np.int32)
        lt.foreach_get("material_index", mids)
        uvs = None
        if me.uv_layers.active is not None:
            loops = np.empty(len(lt) * 3, np.int32)
            lt.foreach_get("loops", loops)
            uv = np.empty(len(me.loops) * 2, np.float32)
            me.uv_layers.active.data.foreach_get("uv", uv)
            uvs = uv.reshape(-1, 2)[loops].reshape(-1, 3, 2)
        materials = [_material(m) for m in me.materials] or [Material("default")]
        mids = np.clip(mids, 0, len(materials) - 1)
        vertices = plan.transform_points(matrix, co.reshape(-1, 3))
        return Mesh(vertices, tris.reshape(-1, 3).astype(np.int64), mids, materials, uvs)
    finally:
        evaluated.to_mesh_clear()


def result_object(body):
    """The transfer result of ``body`` as an ``ArticulatedObject`` at rest, one joint per part, in
    the frame the first joint is stored in (the world when Transfer ran), joint limits from rest to
    each predicted (or edited) magnitude."""
    from ca2t_core.geometry.motion import MotionParams
    r = body.ca2t
    if r.part is None:
        raise InputError("nothing to export: run Transfer Articulation first")
    records = joints.joint_records(body)
    # A joint's parent space = the world when it was added; the body's mesh in the first one's is
    # parent_space @ body local, i.e. inverse(matrix_parent_inverse) @ local.
    first = np.linalg.inv(np.array(records[0].part.matrix_parent_inverse, dtype=np.float64))
    parts = []
    for j in records:
        to_first = np.linalg.inv(first) @ np.linalg.inv(np.array(j.part.matrix_parent_inverse))
        rest = np.eye(4)
        rest[:3, 3] = np.array(j.pivot)  # the part at rest: its mesh is relative to the pivot
        axis = np.array(j.axis, dtype=np.float64)
        if np.linalg.norm(axis) < 1e-9:
            axis = np.array([0.0, 0.0, 1.0])
        motion = plan.motion_in_frame(MotionParams(j.motion_type, axis, np.array(j.pivot),
                                                   j.magnitude), to_first)
        parts.append((core_mesh(j.part, to_first @ rest), motion,
                      *plan.predicted_limits(motion.magnitude)))
    return plan.articulated_joints(body.name, core_mesh(body, first), parts)


def export_urdf(context, body, folder: str, overwrite: bool = False, frame: str = "blender") -> str:
    """Write the result as a URDF folder at ``folder`` (``frame``: ``"blender"``, model.urdf in
    Blender's frame, or ``"partnet"``, the PartNet-Mobility layout); ``overwrite`` replaces an
    existing folder. Returns the folder."""
    from ca2t_core.formats.urdf_export import write_urdf
    folder = bpy.path.abspath(folder)
    write_urdf(result_object(body), folder, frame=frame, overwrite=overwrite)
    return folder


def export_mjcf(context, body, folder: str, overwrite: bool = False) -> str:
    """Write the result as an MJCF folder (``model.xml``, ``meshes/``) at ``folder``."""
    from ca2t_core.formats.mjcf_export import write_mjcf
    folder = bpy.path.abspath(folder)
    write_mjcf(result_object(body), folder, overwrite=overwrite)
    return folder


EXPORT_FILES = {"urdf": ("model.urdf", "mobility.urdf"), "mjcf": ("model.xml",)}


def urdf_folder_in(directory: str, body, kind: str = "urdf") -> tuple:
    """``(folder, overwrite)`` for an export picked in a file browser: a sub-folder named after
    the object (``<object>_urdf``, ``<object>_mjcf``), replaced only when it holds an earlier
    export (never a folder of other files)."""
    folder = os.path.join(bpy.path.abspath(directory), bpy.path.clean_name(body.name) + f"_{kind}")
    return folder, any(os.path.isfile(os.path.join(folder, f)) for f in EXPORT_FILES[kind])


# ---- the operators -----------------------------------------------------------------------------


class EXPORT_SCENE_OT_ca2t_gltf(ResultOperator, bpy.types.Operator, ExportHelper):
    """Export the body and its animated part as glTF binary (.glb)"""

    bl_idname = "export_scene.ca2t_gltf"
    bl_label = "Export Animated glTF"
    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb", options={"HIDDEN"})

    def execute(self, context):
        try:
            export_gltf(context, self.body(context), self.filepath)
        except (CA2TError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {self.filepath}")
        return {"FINISHED"}


class _FolderExport:
    """A result export into a folder ``<object>_<kind>`` picked in the file browser: the URDF and
    MJCF operators give their ``kind`` and ``write(context, body, folder, overwrite)``."""

    kind = ""

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        if not self.directory:
            self.report({"ERROR"}, f"choose a folder to write the {self.kind.upper()} into")
            return {"CANCELLED"}
        try:
            body = self.body(context)
            folder, overwrite = urdf_folder_in(self.directory, body, self.kind)
            folder = self.write(context, body, folder, overwrite)
        except (CA2TError, OSError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {folder}")
        return {"FINISHED"}


class EXPORT_SCENE_OT_ca2t_urdf(_FolderExport, ResultOperator, bpy.types.Operator):
    """Export the result as a URDF folder <object>_urdf in the chosen folder with every joint,
    limits from rest to the predicted magnitude, inertials and effort/velocity limits"""

    bl_idname = "export_scene.ca2t_urdf"
    bl_label = "Export URDF"

    directory: StringProperty(name="Folder", subtype="DIR_PATH", options=PATH_OPTIONS)
    frame: EnumProperty(
        name="Frame", default="blender",
        items=[("blender", "Blender", "model.urdf in Blender's frame: +Z up, front -Y"),
               ("partnet", "PartNet-Mobility", "mobility.urdf in the PartNet-Mobility layout "
                                              "(Y-up meshes; the URDF world is turned 90 degrees)")])

    kind = "urdf"

    def write(self, context, body, folder, overwrite):
        return export_urdf(context, body, folder, overwrite=overwrite, frame=self.frame)


class EXPORT_SCENE_OT_ca2t_mjcf(_FolderExport, ResultOperator, bpy.types.Operator):
    """Export the result as an MJCF folder <object>_mjcf (model.xml and one mesh per link) with
    every joint, limits from rest to the predicted magnitude, for MuJoCo"""

    bl_idname = "export_scene.ca2t_mjcf"
    bl_label = "Export MJCF"

    directory: StringProperty(name="Folder", subtype="DIR_PATH", options=PATH_OPTIONS)

    kind = "mjcf"

    def write(self, context, body, folder, overwrite):
        return export_mjcf(context, body, folder, overwrite=overwrite)


classes = (EXPORT_SCENE_OT_ca2t_gltf, EXPORT_SCENE_OT_ca2t_urdf, EXPORT_SCENE_OT_ca2t_mjcf)
