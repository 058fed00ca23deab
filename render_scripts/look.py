"""Applies a sample's randomized look (``render_plan.plan_look``) to the Blender scene.

Materials: Workbench draws ``Material.diffuse_color`` / ``roughness`` / ``metallic`` (the viewport
display values); Cycles reads the Principled BSDF node, so both are set.

Lights: the look gives 1-4 lights in the camera frame. Workbench's studio lighting is exactly that
(up to four view-space lights plus ambient), but only for a studio light file, so the lights are
written into the preferences' solid lights and saved as a new studio light per image (a tenth of a
millisecond). Cycles gets one sun lamp per light, turned into the world through the camera
rotation, and the ambient as the world colour.
"""
from __future__ import annotations

import os

import bpy
import mathutils
import numpy as np

SUN_STRENGTH = 4.0  # W/m^2 of a sun lamp for a light of colour 1: a normally exposed render


def _principled(mat):
    if mat.node_tree is None:
        mat.use_nodes = True
    for node in mat.node_tree.nodes:
        if node.type == "BSDF_PRINCIPLED":
            return node
    return None


def apply_materials(object_scene, materials: dict) -> None:
    """``materials``: the look's ``{"mode", "values"}``; ``original`` restores the .mtl values."""
    links = object_scene.prepared.obj.links
    object_scene.set_textures(materials["mode"] == "original")
    for i, (link, mats) in enumerate(zip(links, object_scene.materials, strict=True)):
        for k, mat in enumerate(mats):
            if materials["mode"] == "original":
                src = link.mesh.materials[k] if k < len(link.mesh.materials) else None
                rgb = tuple(src.diffuse) if src is not None else (0.8, 0.8, 0.8)
                rough = float(src.roughness) if src is not None else 0.5
                metal = 0.0
            else:
                r, g, b, rough, metal = materials["values"][i][k]
                rgb = (r, g, b)
            mat.diffuse_color = (rgb[0], rgb[1], rgb[2], 1.0)
            mat.roughness = rough
            mat.metallic = metal
            if object_scene.scene.render.engine == "CYCLES":
                node = _principled(mat)
                if node is not None:
                    node.inputs["Base Color"].default_value = (rgb[0], rgb[1], rgb[2], 1.0)
                    node.inputs["Roughness"].default_value = rough
                    node.inputs["Metallic"].default_value = metal


class WorkbenchLights:
    """Studio lights made per image from the look's lights, in a private folder ``tmp_dir``."""

    def __init__(self, scene, tmp_dir: str):
        self.scene = scene
        self.tmp_dir = tmp_dir
        self.current = None
        self.count = 0
        shading = scene.display.shading
        shading.light = "STUDIO"
        shading.use_world_space_lighting = False  # lights stay in the camera frame, as the look says

    def apply(self, lights: dict, specular: bool) -> None:
        prefs = bpy.context.preferences
        solid = prefs.system.solid_lights
        given = lights["lights"]
        for i, sl in enumerate(solid):
            if i < len(given):
                sl.use = True
                sl.direction = tuple(given[i]["direction"])
                sl.diffuse_color = tuple(given[i]["color"])
                sl.specular_color = tuple(0.5 * c for c in given[i]["color"])
                sl.smooth = given[i]["smooth"]
            else:
                sl.use = False
        a = lights["ambient"]
        prefs.system.light_ambient = (a, a, a)
        self.count += 1
        new = prefs.studio_lights.new(os.path.join(self.tmp_dir, f"look{self.count}.sl"))
        self.scene.display.shading.studio_light = new.name
        self.scene.display.shading.show_specular_highlight = bool(specular)
        if self.current is not None:
            path = self.current.path
            prefs.studio_lights.remove(self.current)
            if path and os.path.isfile(path):
                os.remove(path)
        self.current = new


class CyclesLights:
    """Sun lamps (as many as a look can ask for) and a world colour for the ambient light."""

    def __init__(self, scene, max_lights: int):
        self.scene = scene
        self.suns = []
        for i in range(max_lights):
            data = bpy.data.lights.new(f"ca2t_sun_{i}", type="SUN")
            ob = bpy.data.objects.new(f"ca2t_sun_{i}", data)
            scene.collection.objects.link(ob)
            self.suns.append(ob)
        world = bpy.data.worlds.new("ca2t_world")
        if world.node_tree is None:
            world.use_nodes = True
        scene.world = world
        self.background = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")

    def apply(self, lights: dict, camera_rotation: np.ndarray) -> None:
        given = lights["lights"]
        for i, ob in enumerate(self.suns):
            if i >= len(given):
                ob.hide_render = True
                continue
            ob.hide_render = False
            to_light = camera_rotation @ np.asarray(given[i]["direction"])
            # A sun shines along its local -Z: its +Z points to the light.
            rot = mathutils.Vector(tuple(to_light)).to_track_quat("Z", "Y").to_matrix().to_4x4()
            ob.matrix_world = rot
            colour = np.asarray(given[i]["color"])
            strength = float(colour.max())
            ob.data.energy = SUN_STRENGTH * strength
            ob.data.color = tuple(colour / max(strength, 1e-6))
            ob.data.angle = 0.05 + 0.5 * given[i]["smooth"]
        a = lights["ambient"]
        self.background.inputs["Color"].default_value = (a, a, a, 1.0)
        self.background.inputs["Strength"].default_value = 1.0


# ---- photo-like Cycles renders (``--photo``) --------------------------------------------------
def ground_plane(scene):
    """A large plane that only catches shadows (Cycles' shadow catcher): the shadows land in the
    film's alpha and so on the composited background."""
    mesh = bpy.data.meshes.new("ca2t_ground")
    s = 50.0
    mesh.from_pydata([(-s, -s, 0.0), (s, -s, 0.0), (s, s, 0.0), (-s, s, 0.0)], [], [(0, 1, 2, 3)])
    ob = bpy.data.objects.new("ca2t_ground", mesh)
    scene.collection.objects.link(ob)
    ob.is_shadow_catcher = True
    return ob


def photo_light(lights: CyclesLights, given: dict) -> None:
    """Environment-like light: a brighter, slightly tinted world on top of the suns."""
    a = float(given["ambient"])
    lights.background.inputs["Color"].default_value = (0.35 + a, 0.37 + a, 0.42 + a, 1.0)
    lights.background.inputs["Strength"].default_value = 0.8


def bump_materials(object_scene) -> None:
    """A noise bump on every material (once per material): surfaces that are not perfectly flat."""
    for mat in (m for mats in object_scene.materials for m in mats):
        node = _principled(mat)
        if node is None or node.inputs["Normal"].is_linked:
            continue
        nodes, links = mat.node_tree.nodes, mat.node_tree.links
        noise = nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = 40.0
        bump = nodes.new("ShaderNodeBump")
        bump.inputs["Strength"].default_value = 0.15
        links.new(noise.outputs["Fac"], bump.inputs["Height"])
        links.new(bump.outputs["Normal"], node.inputs["Normal"])
