"""Exports of a transfer result: animated glTF binary and a URDF folder.

glTF: Blender's own exporter on the body and its part (not the arrow or the camera), animation
sampled every frame so the file plays the same motion as the keys. URDF: the body and the part at
rest as an ``ArticulatedObject`` with the predicted joint (``articulation_plan.articulated_result``),
written by the project's PartNet-Mobility writer so the project's loader reads it back.
"""
from __future__ import annotations

import os

import bpy
import numpy as np

from ca2t_core import articulation_plan as plan
from ca2t_core.articulated import Material, Mesh
from ca2t_core.errors import InputError

from . import apply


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
    selected = [o for o in context.selected_objects]
    active = view_layer.objects.active
    frame = context.scene.frame_current
    for o in selected:
        o.select_set(False)
    for o in (body, r.part):
        o.select_set(True)
    view_layer.objects.active = body
    try:
        context.scene.frame_set(context.scene.frame_start)  # export the rest state as the mesh
        bpy.ops.export_scene.gltf(filepath=path, export_format="GLB", use_selection=True,
                                  export_animations=True, export_force_sampling=True,
                                  export_apply=False, export_cameras=False, export_lights=False)
    finally:
        for o in (body, r.part):
            o.select_set(False)
        for o in selected:
            if o.name in view_layer.objects:
                o.select_set(True)
        view_layer.objects.active = active
        context.scene.frame_set(frame)
    return path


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
    """The transfer result of ``body`` as an ``ArticulatedObject`` at rest, in the frame the motion
    is stored in (the world at transfer time), joint limits from the keyed range."""
    r = body.ca2t
    if r.part is None:
        raise InputError("nothing to export: run Transfer Articulation first")
    part = r.part
    # Parent space of the part = world at transfer time; the body's mesh in that frame is
    # parent_space @ body local, i.e. inverse(matrix_parent_inverse) @ local.
    parent_space = np.linalg.inv(np.array(part.matrix_parent_inverse, dtype=np.float64))
    rest = np.eye(4)
    rest[:3, 3] = np.array(r.pivot)  # the part at rest: its mesh is relative to the pivot
    motion = apply.current_motion(body)
    lower, upper = plan.joint_limits(motion.magnitude, apply.keyframe_settings(bpy.context.scene))
    return plan.articulated_result(body.name, core_mesh(body, parent_space), core_mesh(part, rest),
                                   motion, lower, upper)


def export_urdf(context, body, folder: str, overwrite: bool = False) -> str:
    """Write the result as a PartNet-Mobility folder (``mobility.urdf``, one mesh per link) at
    ``folder``; ``overwrite`` replaces an existing folder. Returns the folder."""
    from ca2t_core.partnet import write_object
    folder = bpy.path.abspath(folder)
    write_object(result_object(body), folder, overwrite=overwrite)
    return folder


def urdf_folder_in(directory: str, body) -> tuple:
    """``(folder, overwrite)`` for an export picked in a file browser: a sub-folder named after
    the object, replaced only when it holds an earlier export (never a folder of other files)."""
    folder = os.path.join(bpy.path.abspath(directory), bpy.path.clean_name(body.name) + "_urdf")
    return folder, os.path.isfile(os.path.join(folder, "mobility.urdf"))
