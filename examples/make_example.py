"""Make the bundled example: a procedural cabinet's rest-state mesh and a photo-like render of it
with its door opened.

    .venv/bin/python examples/make_example.py [--category StorageFurniture --seed 0 --open 0.6]

Writes, next to this script:
- ``cabinet.obj`` + ``cabinet.mtl``: the rest state (Y-up, front +Z, as OBJ files usually are;
  Blender's importer turns it +Z up, front -Y),
- ``photo.png``: Cycles render (modest samples) of the object with its largest hinged part
  (else its largest movable part) opened to ``--open`` of its range, on a floor, from a 3/4 front view,
- ``example.json``: what was rendered: category, moved link, the true motion in the canonical
  frame of the mesh (raw units), the camera pose (normalized frame) and the normalization.
Uses the project's generator and Blender through the ``bpy`` module; deterministic for a seed.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from ca2t_core.data.procedural import generate_object  # noqa: E402
from ca2t_core.editing.articulation_plan import camera_matrix_world  # noqa: E402
from ca2t_core.formats.objfile import write_mtl, write_obj  # noqa: E402
from ca2t_core.geometry.articulated import Mesh  # noqa: E402
from ca2t_core.geometry.camera import CameraPose, fit_distance  # noqa: E402
from ca2t_core.geometry.frame import Normalization, canonical_to_partnet  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--category", default="StorageFurniture")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--open", type=float, default=0.6, help="share of the joint range")
    p.add_argument("--azimuth", type=float, default=30.0)
    p.add_argument("--elevation", type=float, default=18.0)
    p.add_argument("--fov", type=float, default=40.0)
    p.add_argument("--resolution", type=int, default=320)
    p.add_argument("--samples", type=int, default=48)
    p.add_argument("--out", default=str(HERE))
    args = p.parse_args(argv)
    out = Path(args.out)

    obj = generate_object(args.category, np.random.default_rng(args.seed), "cabinet")
    rest = obj.mesh()
    areas = {link.name: link.mesh.area() for link in obj.links}
    # The largest hinged part (a door shows the pivot best), else the largest movable one.
    movable = obj.movable_links()
    hinged = [n for n in movable if obj.joints_of(n)[0].type != "prismatic"]
    link = max(hinged or movable, key=lambda n: areas[n])
    joint = obj.joints_of(link)[0]
    value = joint.upper * args.open if joint.upper > 0 else joint.lower * args.open
    motion = joint.motion(value)
    moved = obj.mesh({link: motion})

    # The rest-state mesh, Y-up like most OBJ files.
    write_obj(out / "cabinet.obj", Mesh(canonical_to_partnet(rest.vertices), rest.faces,
                                        rest.material_ids, rest.materials), "cabinet.mtl")
    write_mtl(out / "cabinet.mtl", rest.materials)

    norm = Normalization.from_points(rest.vertices)
    moved_normalized = norm.apply(moved.vertices)
    fov = args.fov
    pose = CameraPose(args.azimuth, args.elevation, 0.0, fov, fit_distance(moved_normalized, fov, margin=1.15))
    render_photo(moved, camera_matrix_world(pose, norm), pose, args, out / "photo.png")
    record = {"mesh": "cabinet.obj", "photo": "photo.png", "category": obj.category, "link": link,
              "label": obj.link(link).label, "joint_value": value, "motion": motion.to_dict(),
              "motion_normalized": norm.motion_to_normalized(motion).to_dict(), "pose": pose.to_dict(),
              "normalization": norm.to_dict(), "seed": args.seed}
    (out / "example.json").write_text(json.dumps(record, indent=1))
    print(f"wrote {out / 'cabinet.obj'} ({len(rest.faces)} faces), {out / 'photo.png'}: "
          f"{obj.category} {obj.link(link).label} {motion}")
    return 0


def render_photo(mesh: Mesh, camera_matrix, pose: CameraPose, args, path: Path) -> None:
    """Cycles render of ``mesh`` (canonical frame, raw units) on a floor, from ``camera_matrix``."""
    import bpy
    from mathutils import Matrix
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    me = bpy.data.meshes.new("object")
    me.from_pydata(mesh.vertices.tolist(), [], mesh.faces.tolist())
    for mat in mesh.materials:
        m = bpy.data.materials.new(mat.name)
        if m.node_tree is None:  # Blender < 5: materials start without nodes
            m.use_nodes = True
        bsdf = m.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Base Color"].default_value = (*mat.diffuse, 1.0)
        bsdf.inputs["Roughness"].default_value = mat.roughness
        if mat.opacity < 1.0:
            bsdf.inputs["Alpha"].default_value = mat.opacity
        me.materials.append(m)
    me.polygons.foreach_set("material_index", mesh.material_ids.astype(np.int32))
    me.update()
    ob = bpy.data.objects.new("object", me)
    scene.collection.objects.link(ob)
    # Floor: a large plane under the object, light warm grey.
    lo, hi = mesh.vertices.min(0), mesh.vertices.max(0)
    size = float((hi - lo).max()) * 8
    floor = bpy.data.meshes.new("floor")
    floor.from_pydata([(-size, -size, lo[2]), (size, -size, lo[2]), (size, size, lo[2]), (-size, size, lo[2])],
                      [], [(0, 1, 2, 3)])
    fm = bpy.data.materials.new("floor")
    if fm.node_tree is None:
        fm.use_nodes = True
    fm.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.55, 0.5, 0.45, 1.0)
    fm.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 0.8
    floor.materials.append(fm)
    scene.collection.objects.link(bpy.data.objects.new("floor", floor))
    # Light: a warm key sun, a sky-ish world.
    sun = bpy.data.lights.new("sun", "SUN")
    sun.energy = 3.0
    sun.angle = math.radians(8)
    sun_ob = bpy.data.objects.new("sun", sun)
    sun_ob.rotation_euler = (math.radians(50), 0.0, math.radians(35))
    scene.collection.objects.link(sun_ob)
    world = bpy.data.worlds.new("world")
    if world.node_tree is None:  # Blender < 5: worlds start without nodes
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.75, 0.8, 0.9, 1.0)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.7
    scene.world = world
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.sensor_fit = "VERTICAL"
    cam.data.lens = pose.lens_mm(cam.data.sensor_height)
    cam.data.clip_start, cam.data.clip_end = 0.01, 100.0
    cam.matrix_world = Matrix([list(map(float, r)) for r in camera_matrix])
    scene.collection.objects.link(cam)
    scene.camera = cam
    r = scene.render
    r.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = args.samples
    scene.cycles.use_denoising = True
    r.resolution_x = r.resolution_y = args.resolution
    r.resolution_percentage = 100
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGB"
    try:
        scene.view_settings.view_transform = "AgX"  # Blender 4+
    except TypeError:
        scene.view_settings.view_transform = "Filmic"
    with tempfile.TemporaryDirectory() as tmp:
        r.filepath = str(Path(tmp) / "photo.png")
        bpy.ops.render.render(write_still=True)
        # Re-save through Pillow with full compression: the file ships in the repository.
        from PIL import Image
        Image.open(r.filepath).convert("RGB").save(path, optimize=True)


if __name__ == "__main__":
    sys.exit(main())
