"""Contact sheet of articulated objects: each object from a 3/4 front view with one part opened.

Run with the bpy module or inside Blender:

    .venv/bin/python render_scripts/object_sheet.py --objects DIR --out docs/objects_contact_sheet.png
    blender -b -P render_scripts/object_sheet.py -- --objects DIR --out sheet.png
    .venv/bin/python render_scripts/object_sheet.py --generate 24 --seed 1 --out sheet.png

Objects come from object folders (``ca2t_core.formats.partnet.load_object``) or, with ``--generate``,
straight from the procedural generator. In every tile the largest moving part is opened to
``--open`` of its joint range (and the second largest a little, when there is one, so double
doors show which door moves); the category and the moved link's label are written under it.
Tiles are rendered with Workbench (flat studio light, object outlines) and tiled with numpy;
labels are drawn with Pillow when it is importable.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ca2t_core.geometry.frame import Normalization  # noqa: E402


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--objects", help="folder of object folders (PartNet-Mobility layout)")
    src.add_argument("--generate", type=int, help="generate this many procedural objects instead")
    p.add_argument("--seed", type=int, default=1, help="seed for --generate")
    p.add_argument("--category", help="with --generate: only these categories (comma-separated), "
                                      "one row each")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--columns", type=int, default=6)
    p.add_argument("--rows", type=int, default=4)
    p.add_argument("--tile", type=int, default=256, help="tile size in pixels")
    p.add_argument("--open", type=float, default=0.7, help="share of the joint range to open")
    p.add_argument("--azimuth", type=float, default=35.0, help="degrees; 0 = front view")
    p.add_argument("--elevation", type=float, default=25.0)
    return p.parse_args(argv)


def load_objects(args) -> list:
    n = args.columns * args.rows
    if args.generate:
        from ca2t_core.data.procedural import CATEGORIES, generate
        if args.category:
            # one row per category, from the seed's stream (every len(CATEGORIES)-th object)
            out = []
            for name in args.category.split(","):
                first = list(CATEGORIES).index(name)
                out += [next(generate(1, args.seed, start=first + k * len(CATEGORIES)))
                        for k in range(min(args.columns, args.generate))]
            return out[:n]
        return list(generate(min(n, args.generate), args.seed))
    from ca2t_core.formats.partnet import load_object
    folders = sorted(d for d in os.listdir(args.objects) if os.path.isdir(os.path.join(args.objects, d)))
    return [load_object(os.path.join(args.objects, d)) for d in folders[:n]]


def opened_pose(obj, share: float) -> tuple:
    """(motions by link, label of the main moved link): the largest movable part opened to
    ``share`` of its range, the second largest (if any) to a quarter of that."""
    areas = {link.name: link.mesh.area() for link in obj.links}
    movable = sorted(obj.movable_links(), key=lambda n: -areas[n])
    motions, label = {}, ""
    for k, name in enumerate(movable[:2]):
        j = obj.joints_of(name)[0]
        s = share if k == 0 else 0.25 * share
        value = j.upper * s if j.upper > 0 else j.lower * s
        motions[name] = j.motion(value)
        if k == 0:
            label = obj.link(name).label
    return motions, label


def build_scene(obj, motions: dict, args) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    # each link's mesh goes in as one Blender object, moved by its motion (children follow)
    matrices = {link.name: np.eye(4) for link in obj.links}
    for name, motion in motions.items():
        m = motion.matrix()
        for n in obj.subtree(name):
            matrices[n] = m @ matrices[n]
    norm = Normalization.from_points(np.concatenate([link.mesh.vertices for link in obj.links]))
    materials = {}
    for link in obj.links:
        mesh = link.mesh.transformed(matrices[link.name])
        if len(mesh.faces) == 0:
            continue
        v = norm.apply(mesh.vertices)
        me = bpy.data.meshes.new(link.name)
        me.from_pydata(v.tolist(), [], mesh.faces.tolist())
        for mat in mesh.materials:
            key = mat.name
            if key not in materials:
                bm = bpy.data.materials.new(f"{obj.name}_{mat.name}")
                bm.diffuse_color = (*mat.diffuse, max(0.25, mat.opacity))
                bm.roughness = mat.roughness
                materials[key] = bm
            me.materials.append(materials[key])
        me.polygons.foreach_set("material_index", mesh.material_ids.astype(np.int32))
        me.update()
        ob = bpy.data.objects.new(link.name, me)
        scene.collection.objects.link(ob)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    az, el = math.radians(args.azimuth), math.radians(args.elevation)
    d = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    cam.data.angle = math.radians(35.0)
    cam.location = (3.4 * d).tolist()
    look = -d
    # a camera looks down its -Z with +Y up: build the rotation from the view direction
    z = -look / np.linalg.norm(look)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    import mathutils
    cam.matrix_world = mathutils.Matrix([[x[0], y[0], z[0], cam.location[0]], [x[1], y[1], z[1], cam.location[1]],
                                         [x[2], y[2], z[2], cam.location[2]], [0, 0, 0, 1]])
    r = scene.render
    r.engine = "BLENDER_WORKBENCH"
    r.resolution_x = r.resolution_y = args.tile
    r.film_transparent = False
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "MATERIAL"
    shading.show_object_outline = True
    shading.show_cavity = True
    shading.show_shadows = False
    scene.world = bpy.data.worlds.new("world") if scene.world is None else scene.world
    scene.display_settings.display_device = "sRGB"


def render_tile(path: str) -> np.ndarray:
    bpy.context.scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)[::-1, :, :3]
    bpy.data.images.remove(img)
    return (np.clip(px, 0, 1) * 255).astype(np.uint8)


def main():
    args = parse_args()
    objects = load_objects(args)
    tiles, captions = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k, obj in enumerate(objects):
            motions, label = opened_pose(obj, args.open)
            build_scene(obj, motions, args)
            tiles.append(render_tile(os.path.join(tmp, f"tile_{k}.png")))
            captions.append(f"{obj.category}: {label}")
    t = args.tile
    sheet = np.full((args.rows * t, args.columns * t, 3), 255, np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, args.columns)
        sheet[r * t:(r + 1) * t, c * t:(c + 1) * t] = tile
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    try:
        from PIL import Image, ImageDraw
    except ImportError:  # Blender's own Python: no labels, write through Blender's image API
        img = bpy.data.images.new("sheet", sheet.shape[1], sheet.shape[0])
        rgba = np.concatenate([sheet[::-1] / 255.0, np.ones(sheet.shape[:2] + (1,))], axis=2)
        img.pixels[:] = rgba.astype(np.float32).ravel()
        img.filepath_raw = args.out
        img.file_format = "PNG"
        img.save()
    else:
        im = Image.fromarray(sheet)
        draw = ImageDraw.Draw(im)
        for k, text in enumerate(captions):
            r, c = divmod(k, args.columns)
            x, y = c * t + 4, (r + 1) * t - 16
            draw.rectangle([x - 2, y - 1, x + 7 * len(text), y + 13], fill=(255, 255, 255))
            draw.text((x, y), text, fill=(0, 0, 0))
        im.save(args.out)
    print(f"wrote {args.out} ({len(tiles)} objects)")


if __name__ == "__main__":
    main()
