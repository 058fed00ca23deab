"""A Blender camera that sees the photo the way the network did (Match Camera). No bpy in here.

The network reads the photo padded to a square around it (``ca2t_core.formats.image_io.to_square``),
so the predicted ``CameraPose`` has its field of view across the square's side, which is the
photo's longer side, and its optical axis through the photo's centre (half a pixel off where the
padding is odd). Match Camera shows the photo as the camera's background with ``frame_method =
'FIT'``: scaled to the largest size that fits the render frame, centred; the render size stays
the user's. :func:`sensor_and_lens` gives the camera's sensor fit and focal length that make the
pose's field of view span the photo's longer side as FIT draws it, for a photo of any shape in a
frame of any shape.
"""
from __future__ import annotations

import math

__all__ = ["exif_orientation", "photo_size", "sensor_and_lens"]


def sensor_and_lens(fov: float, photo: tuple, frame: tuple, sensor_width: float,
                    sensor_height: float) -> tuple:
    """``(sensor_fit, lens)`` of a Blender camera: ``fov`` (degrees) across the longer side of a
    ``photo`` (width, height) pixels that FIT places into a render ``frame`` (width, height; any
    unit, only its shape counts). The fit is the frame side the photo fills; the lens (mm, for
    the sensor ``sensor_width`` x ``sensor_height`` mm) makes that side show ``fov`` times its
    share of the photo's longer side."""
    w, h = (float(v) for v in photo)
    fw, fh = (float(v) for v in frame)
    longer = max(w, h)
    focal = 0.5 / math.tan(math.radians(fov) / 2.0)  # focal length in units of the longer side
    if w / h > fw / fh:  # the photo fills the frame's width
        return "HORIZONTAL", sensor_width * focal * longer / w
    return "VERTICAL", sensor_height * focal * longer / h


def photo_size(path: str):
    """(width, height) in pixels of the photo upright (its EXIF orientation applied, as the
    project's loader reads it), from the file's header; None when Pillow cannot read it."""
    try:
        from PIL import Image
        with Image.open(path) as im:
            w, h = im.size
            orientation = im.getexif().get(0x0112, 1)
    except Exception:  # noqa: BLE001 - not readable: the caller falls back to Blender's size
        return None
    return (h, w) if orientation in (5, 6, 7, 8) else (w, h)


def exif_orientation(path: str) -> int:
    """The photo's EXIF orientation (1: stored upright, also when unreadable). Blender draws a
    background image as stored, whatever its orientation says."""
    try:
        from PIL import Image
        with Image.open(path) as im:
            return int(im.getexif().get(0x0112, 1))
    except Exception:  # noqa: BLE001
        return 1
