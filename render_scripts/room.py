"""The room of one sample in the Blender scene (``ca2t render --clutter``): floor, walls and
distractors from ``ca2t_core.data.clutter.room_pieces``, built before the render and removed after.

Each piece is one mesh with a material per shade (the texture is geometry: a grid whose cells
take the shades, so Workbench shows it with its Material colour). Cycles also gets a procedural
Noise texture over each room surface's colour (``noise`` of the plan: 0 leaves it flat) and a
fine bump, as the object's materials have in ``--photo``.
"""
from __future__ import annotations

import bpy
import numpy as np

from ca2t_core.data.clutter import room_pieces


class Room:
    """The room pieces now in ``scene``; :meth:`build` replaces them, :meth:`remove` clears."""

    def __init__(self, scene):
        self.scene = scene
        self.objects, self.materials = [], []

    def build(self, clutter: dict) -> None:
        self.remove()
        cycles = self.scene.render.engine == "CYCLES"
        for piece in room_pieces(clutter):
            faces = np.asarray(piece["faces"], dtype=np.int64)
            mesh = bpy.data.meshes.new(f"ca2t_room_{piece['name']}")
            mesh.from_pydata(np.asarray(piece["vertices"], dtype=np.float64).tolist(), [], faces.tolist())
            for k, colour in enumerate(piece["colors"]):
                mat = bpy.data.materials.new(f"ca2t_room_{piece['name']}_{k}")
                rgba = (float(colour[0]), float(colour[1]), float(colour[2]), 1.0)
                mat.diffuse_color = rgba
                mat.roughness = float(piece["roughness"])
                mat.metallic = 0.0
                if cycles:
                    _cycles_material(mat, rgba, float(piece["roughness"]), float(piece["noise"]))
                mesh.materials.append(mat)
                self.materials.append(mat)
            mesh.polygons.foreach_set("material_index", np.asarray(piece["materials"], dtype=np.int64).tolist())
            mesh.update()
            ob = bpy.data.objects.new(f"ca2t_room_{piece['name']}", mesh)
            self.scene.collection.objects.link(ob)
            self.objects.append(ob)

    def remove(self) -> None:
        """Delete every datablock the room made (a long run's memory stays flat)."""
        for ob in self.objects:
            mesh = ob.data
            bpy.data.objects.remove(ob, do_unlink=True)
            bpy.data.meshes.remove(mesh, do_unlink=True)
        for mat in self.materials:
            bpy.data.materials.remove(mat, do_unlink=True)
        self.objects, self.materials = [], []


def _cycles_material(mat, rgba, roughness: float, noise: float) -> None:
    """Principled BSDF of colour ``rgba``; ``noise`` > 0: a Noise texture (object coordinates)
    darkens and lightens the colour by up to that share, through a colour ramp."""
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = rgba
    bsdf.inputs["Roughness"].default_value = roughness
    if noise > 0:
        coords = nodes.new("ShaderNodeTexCoord")
        tex = nodes.new("ShaderNodeTexNoise")
        tex.inputs["Scale"].default_value = 3.0
        tex.inputs["Detail"].default_value = 6.0
        links.new(coords.outputs["Object"], tex.inputs["Vector"])
        ramp = nodes.new("ShaderNodeValToRGB")
        lo, hi = ramp.color_ramp.elements[0], ramp.color_ramp.elements[1]
        lo.color = tuple(c * (1.0 - noise) for c in rgba[:3]) + (1.0,)
        hi.color = tuple(min(1.0, c * (1.0 + noise)) for c in rgba[:3]) + (1.0,)
        lo.position, hi.position = 0.3, 0.7
        links.new(tex.outputs["Fac"], ramp.inputs["Fac"])
        links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    fine = nodes.new("ShaderNodeTexNoise")
    fine.inputs["Scale"].default_value = 60.0
    bump = nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = 0.08
    links.new(fine.outputs["Fac"], bump.inputs["Height"])
    links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
