"""Render settings and one render to an RGBA array.

The film is transparent: the background is composited later in numpy (``render_plan.composite``),
which also gives the object mask from alpha for free. The render is read back from an uncompressed
TGA (``writer.read_tga``): ``Render Result`` holds no pixels in background mode, and the Viewer node
route differs between Blender 3.x and 5.x compositors.
"""
from __future__ import annotations

import os

import bpy
import numpy as np
from writer import read_tga

ENGINES = {"workbench": "BLENDER_WORKBENCH", "cycles": "CYCLES"}


def configure(scene, engine: str, resolution: int, samples: int, aa: str) -> None:
    """Engine, square ``resolution``, ``samples`` (Cycles), ``aa`` (Workbench anti-aliasing:
    OFF, FXAA, 5, 8, ...), display-referred colour (``Standard``: material colours as given)."""
    r = scene.render
    r.engine = ENGINES[engine]
    r.resolution_x = r.resolution_y = int(resolution)
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.film_transparent = True
    r.dither_intensity = 0.0  # sensor noise is the look's, drawn from the sample seed
    r.use_compositing = False
    r.use_sequencer = False
    r.image_settings.file_format = "TARGA_RAW"
    r.image_settings.color_mode = "RGBA"
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    if engine == "workbench":
        d = scene.display
        d.render_aa = aa
        s = d.shading
        s.color_type = "MATERIAL"
        s.show_shadows = False
        s.show_cavity = False
        s.show_object_outline = False
        s.show_xray = False
    else:
        c = scene.cycles
        c.device = "CPU"
        c.samples = int(samples)
        c.use_denoising = False
        if hasattr(c, "use_adaptive_sampling"):
            c.use_adaptive_sampling = False


def render_rgba(scene, tmp_dir: str) -> np.ndarray:
    """Render the scene's camera view; (H, W, 4) uint8 RGBA, straight alpha, top row first."""
    path = os.path.join(tmp_dir, "render.tga")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)  # the one operator per image: there is no other API
    return read_tga(path)
