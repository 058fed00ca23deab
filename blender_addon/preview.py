"""Still renders of a transfer result: the view from the predicted camera (the demo's preview)
and a viewport-like overview (the docs figure). Workbench, so they take a fraction of a second.

Empties are not rendered, so the overview swaps the axis arrow for a small arrow mesh while it
renders and removes it afterwards.
"""
from __future__ import annotations

import os
import tempfile

import bmesh
import bpy
import numpy as np
from mathutils import Matrix, Vector

from . import apply


def _workbench(scene, width: int, height: int, outline: bool = True) -> None:
    r = scene.render
    r.engine = "BLENDER_WORKBENCH"
    r.resolution_x, r.resolution_y, r.resolution_percentage = int(width), int(height), 100
    r.film_transparent = False
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGB"
    s = scene.display.shading
    s.light = "STUDIO"
    s.color_type = "MATERIAL"
    s.show_object_outline = outline
    s.show_cavity = True
    s.show_shadows = False
    scene.display.render_aa = "8"
    scene.view_settings.view_transform = "Standard"
    if scene.world is None:
        scene.world = bpy.data.worlds.new("ca2t_preview")
    scene.world.color = (0.23, 0.23, 0.23)


def render_to_array(scene) -> np.ndarray:
    """Render the scene camera's view; (H, W, 3) uint8 RGB, top row first."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "render.png")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        image = bpy.data.images.load(path)
        try:
            w, h = image.size
            px = np.empty(w * h * 4, np.float32)
            image.pixels.foreach_get(px)
        finally:
            bpy.data.images.remove(image)
    return (np.clip(px.reshape(h, w, 4)[::-1, :, :3], 0, 1) * 255 + 0.5).astype(np.uint8)


def render_predicted_view(context, body, frame: int | None = None, size=None) -> np.ndarray:
    """The result seen from the predicted camera (Match Camera) at ``frame`` (default: the moved
    frame); ``size`` (w, h) defaults to the render size. Returns (H, W, 3) uint8."""
    scene = context.scene
    w, h = size or (scene.render.resolution_x, scene.render.resolution_y)
    _workbench(scene, w, h)
    apply.match_camera(context, body)  # after the size: the camera fits the photo into this frame
    scene.frame_set(scene.ca2t.frame_end if frame is None else int(frame))
    return render_to_array(scene)


def _arrow_mesh(length: float, radius: float) -> bpy.types.Mesh:
    """An arrow along +Z from the origin: a shaft and a cone head."""
    me = bpy.data.meshes.new("ca2t_arrow")
    bm = bmesh.new()
    shaft = 0.8 * length
    bmesh.ops.create_cone(bm, cap_ends=True, segments=16, radius1=radius, radius2=radius, depth=shaft,
                          matrix=Matrix.Translation((0, 0, shaft / 2)))
    bmesh.ops.create_cone(bm, cap_ends=True, segments=16, radius1=2.5 * radius, radius2=0.0,
                          depth=length - shaft, matrix=Matrix.Translation((0, 0, shaft + (length - shaft) / 2)))
    bm.to_mesh(me)
    bm.free()
    return me


def _material(name: str, rgb) -> bpy.types.Material:
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = (*rgb, 1.0)
    return mat


def render_overview(context, body, path: str, size=(960, 640), azimuth: float = 35.0,
                    elevation: float = 22.0, frame: int | None = None) -> str:
    """A viewport-like figure: the body, the split part (highlighted) in its moved state, a ghost
    of the part at rest and the axis arrow at the pivot, from a 3/4 view. Writes ``path``."""
    from ca2t_core.geometry.camera import CameraPose, fit_distance
    scene = context.scene
    r = body.ca2t
    part, arrow = r.part, r.arrow
    made = []
    try:
        # Part highlighted (object colour), a translucent ghost of it at rest.
        part.color = (1.0, 0.55, 0.15, 1.0)
        ghost = bpy.data.objects.new("ca2t_ghost", part.data)
        # At rest the part's world matrix is parent space @ T(pivot) (see apply.py).
        ghost.matrix_world = body.matrix_world @ part.matrix_parent_inverse @ Matrix.Translation(r.pivot)
        ghost.color = (1.0, 0.85, 0.6, 0.35)
        ghost.display_type = "SOLID"
        scene.collection.objects.link(ghost)
        made.append(ghost)
        # The arrow as a mesh where the Empty is.
        size_a = arrow.empty_display_size
        arrow_ob = bpy.data.objects.new("ca2t_arrow_mesh", _arrow_mesh(size_a, 0.03 * size_a))
        arrow_ob.matrix_world = arrow.matrix_world
        arrow_ob.color = (0.2, 0.85, 0.3, 1.0)
        scene.collection.objects.link(arrow_ob)
        made.append(arrow_ob)
        # A 3/4 camera that frames everything, in the stored normalization.
        scene.frame_set(scene.ca2t.frame_end if frame is None else int(frame))
        pts = [body.matrix_world @ Vector(c) for c in body.bound_box]
        pts += [part.matrix_world @ Vector(c) for c in part.bound_box]
        pts = np.array(pts)
        center, scale = (pts.min(0) + pts.max(0)) / 2, 1.0 / float((pts.max(0) - pts.min(0)).max())
        fov = 35.0
        aspect = size[0] / size[1]
        pose = CameraPose(azimuth, elevation, 0.0, fov, fit_distance((pts - center) * scale, fov, 1.15, aspect))
        cam = bpy.data.objects.new("ca2t_overview_camera", bpy.data.cameras.new("ca2t_overview_camera"))
        m = pose.camera_to_world()
        m[:3, 3] = m[:3, 3] / scale + center
        cam.matrix_world = Matrix([list(map(float, row)) for row in m])
        cam.data.sensor_fit = "VERTICAL"
        cam.data.lens = pose.lens_mm(cam.data.sensor_height)
        scene.collection.objects.link(cam)
        made.append(cam)
        previous_camera = scene.camera
        scene.camera = cam
        _workbench(scene, *size)
        scene.display.shading.color_type = "OBJECT"
        scene.display.shading.show_xray = False
        body.color = (0.75, 0.75, 0.78, 1.0)
        rgb = render_to_array(scene)
        scene.camera = previous_camera
    finally:
        for ob in made:
            data = ob.data
            bpy.data.objects.remove(ob)
            if data is not None and data.users == 0 and isinstance(data, bpy.types.Mesh):
                bpy.data.meshes.remove(data)
    from PIL import Image
    Image.fromarray(rgb).save(path, optimize=True)
    return path


def side_by_side(images, labels=()) -> np.ndarray:
    """(H, W, 3) uint8 images next to each other at the same height (the first one's sizes
    kept, the others scaled to it), each captioned with its entry of ``labels``. Returns
    (H', W', 3) uint8: an 8 px margin around and between them, 22 px of caption under them."""
    from PIL import Image, ImageDraw
    h = max(a.shape[0] for a in images)
    ims = []
    for a in images:
        im = Image.fromarray(a)
        if im.height != h:
            im = im.resize((round(im.width * h / im.height), h), Image.BILINEAR)
        ims.append(im)
    pad, cap = 8, 22
    out = Image.new("RGB", (sum(im.width for im in ims) + (len(ims) + 1) * pad, h + 2 * pad + cap), (30, 30, 30))
    x = pad
    draw = ImageDraw.Draw(out)
    for im, label in zip(ims, (list(labels) + [""] * len(ims))[:len(ims)], strict=True):
        out.paste(im, (x, pad))
        draw.text((x + 4, h + pad + 4), label, fill=(230, 230, 230))
        x += im.width + pad
    return np.asarray(out)
