"""The Blender scene of one object: built once, then posed per sample.

Everything is in the normalized object frame (the rest state fits the unit box), so the
ground-truth motion (normalized) is applied as it is: the moving links' ``matrix_world`` is set to
``MotionParams.matrix()``, every other link keeps the identity. Meshes carry the rest-state vertices
already in world coordinates, so no parenting is needed; the moving subtree gets one matrix.
"""
from __future__ import annotations

import os

import bpy
import mathutils
import numpy as np

IDENTITY = mathutils.Matrix.Identity(4)
SENSOR_MM = 36.0


def reset_blender() -> None:
    """An empty factory scene; preferences are never saved (lights are edited in them)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.use_preferences_save = False


def _matrix(m: np.ndarray) -> mathutils.Matrix:
    return mathutils.Matrix([[float(x) for x in row] for row in np.asarray(m)])


class Camera:
    """The scene camera; ``set_pose`` takes a ``ca2t_core.geometry.camera.CameraPose``."""

    def __init__(self, scene):
        data = bpy.data.cameras.new("ca2t_camera")
        data.sensor_fit = "VERTICAL"  # CameraPose.fov is the vertical field of view
        data.sensor_height = SENSOR_MM
        data.sensor_width = SENSOR_MM
        data.clip_start = 0.01
        data.clip_end = 100.0
        self.object = bpy.data.objects.new("ca2t_camera", data)
        scene.collection.objects.link(self.object)
        scene.camera = self.object

    def set_pose(self, pose) -> None:
        self.object.matrix_world = _matrix(pose.camera_to_world())
        self.object.data.lens = pose.lens_mm(SENSOR_MM)

    def rotation(self) -> np.ndarray:
        """(3, 3) camera-to-world rotation now set (lights given in the camera frame use it)."""
        return np.array(self.object.matrix_world.to_3x3())


class ObjectScene:
    """One Blender object per link (its mesh in the normalized frame, one material per .mtl
    material), linked into ``scene``; ``materials[l]`` lists link l's Blender materials.

    ``folder``: the object folder, where the .mtl textures (``map_Kd``, relative paths) are; a
    textured material gets an Image Texture node (``textures[material name]``) and its link's
    UVs, shown by the looks that keep the object's own materials.
    """

    def __init__(self, scene, prepared, folder=None):
        self.scene = scene
        self.prepared = prepared
        self.objects, self.materials, self.images = [], [], []
        self.textures = {}
        for i, (link, verts) in enumerate(zip(prepared.obj.links, prepared.vertices, strict=True)):
            mesh = bpy.data.meshes.new(f"ca2t_{i}")
            faces = np.asarray(link.mesh.faces, dtype=np.int64).reshape(-1, 3)
            mesh.from_pydata(np.asarray(verts, dtype=np.float64).tolist(), [], faces.tolist())
            mats = []
            for k in range(max(1, len(link.mesh.materials))):
                mat = bpy.data.materials.new(f"ca2t_{i}_{k}")
                mesh.materials.append(mat)
                mats.append(mat)
                src = link.mesh.materials[k] if k < len(link.mesh.materials) else None
                if folder is not None and src is not None and src.texture and link.mesh.uvs is not None:
                    self._add_texture(mat, os.path.join(str(folder), src.texture))
            if link.mesh.uvs is not None and len(faces) and any(m.name in self.textures for m in mats):
                uv = mesh.uv_layers.new(name="UVMap")
                # from_pydata makes loops face by face, corner by corner: the order of Mesh.uvs
                uv.data.foreach_set("uv", np.asarray(link.mesh.uvs, dtype=np.float32).reshape(-1).tolist())
            if len(faces) and len(link.mesh.materials) > 1:
                ids = np.asarray(link.mesh.material_ids, dtype=np.int64)
                mesh.polygons.foreach_set("material_index", np.clip(ids, 0, len(mats) - 1).tolist())
            mesh.update()
            ob = bpy.data.objects.new(f"ca2t_{i}", mesh)
            scene.collection.objects.link(ob)
            self.objects.append(ob)
            self.materials.append(mats)

    def _add_texture(self, mat, path: str) -> None:
        if not os.path.isfile(path):
            return  # a missing texture leaves the .mtl colour, as Blender's importer does
        image = bpy.data.images.load(path, check_existing=True)
        if image not in self.images:
            self.images.append(image)
        if mat.node_tree is None:
            mat.use_nodes = True
        nodes = mat.node_tree.nodes
        tex = nodes.new("ShaderNodeTexImage")
        tex.image = image
        nodes.active = tex  # Workbench's Texture colour shows the active image node
        bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
        self.textures[mat.name] = (tex, bsdf)

    def set_textures(self, on: bool) -> None:
        """Show the .mtl textures (Cycles: link them into the BSDF; Workbench: colour by texture)."""
        if not self.textures:
            return
        if self.scene.render.engine == "BLENDER_WORKBENCH":
            self.scene.display.shading.color_type = "TEXTURE" if on else "MATERIAL"
            return
        for mat in (m for mats in self.materials for m in mats):
            if mat.name not in self.textures:
                continue
            tex, bsdf = self.textures[mat.name]
            links = mat.node_tree.links
            for link in list(bsdf.inputs["Base Color"].links):
                links.remove(link)
            if on:
                links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])

    def set_motion(self, moving_links, matrix: np.ndarray) -> None:
        """Moving links get the (4, 4) normalized-frame motion ``matrix``, the others rest."""
        moved = _matrix(matrix)
        for link, ob in zip(self.prepared.obj.links, self.objects, strict=True):
            ob.matrix_world = moved if link.name in moving_links else IDENTITY

    def lowest(self, plan) -> list:
        """Per link, the lowest z of its vertices in the sample's articulated state."""
        m = np.asarray(plan.motion_matrix())
        moving = set(plan.moving_links)
        out = []
        for link, v in zip(self.prepared.obj.links, self.prepared.vertices, strict=True):
            if len(v):
                z = (v @ m[:3, :3].T + m[:3, 3])[:, 2] if link.name in moving else v[:, 2]
                out.append(float(z.min()))
        return out

    def remove(self) -> None:
        """Delete every datablock this object made (keeps a long-running process's memory flat)."""
        for ob, mats in zip(self.objects, self.materials, strict=True):
            mesh = ob.data
            bpy.data.objects.remove(ob, do_unlink=True)
            bpy.data.meshes.remove(mesh, do_unlink=True)
            for mat in mats:
                bpy.data.materials.remove(mat, do_unlink=True)
        for image in self.images:
            bpy.data.images.remove(image, do_unlink=True)
        if self.textures and self.scene.render.engine == "BLENDER_WORKBENCH":
            self.scene.display.shading.color_type = "MATERIAL"
        self.objects, self.materials, self.images, self.textures = [], [], [], {}
