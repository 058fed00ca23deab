"""The one image loader: a user's photo (or a rendered sample) as the display RGB the network reads.

    from ca2t_core.formats.image_io import load_photo
    rgb = load_photo("photo.jpg")        # (S, S, 3) uint8, S = the longer side

What it does, and why (each is something a photo from a phone or an editor really holds):

- EXIF orientation is applied, so a portrait photo stored sideways is read upright.
- Transparency is composited on a neutral grey (``BACKGROUND``), not on black: a cut-out object
  on a transparent background must not become a silhouette on black.
- 16-bit files are read as display values (the same picture as their 8-bit version); Blender's
  own loader turns them into linear floats, which darkens them when read back as 8-bit.
- A non-square photo is padded to a square around it with the same grey, not centre-cropped, so
  an object near an edge of a wide photo stays in the picture (the network reads square images).
- Images under ``MIN_SIDE`` pixels a side are refused: there is nothing to read in them.
- Images of more than ``MAX_PIXELS`` pixels are refused from their header, before anything is
  decoded: a small file can claim 100000 x 100000 pixels (a "decompression bomb").
- The padded square is at most ``MAX_SQUARE_SIDE`` a side: a larger non-square photo is
  scaled down first (keeping its shape), so a thin one (20000 x 40) never becomes a gigabyte
  square; the network reads a few hundred pixels a side anyway.

Used by the add-on (and so ``ca2t transfer``); ``read_image`` / ``to_square`` are what evaluation and
dataset code call for files and arrays. numpy and Pillow only.
"""
from __future__ import annotations

import os
import struct

import numpy as np

from ..errors import InputError

__all__ = ["BACKGROUND", "MAX_PIXELS", "MAX_SQUARE_SIDE", "MIN_SIDE", "check_size", "composite",
           "load_photo", "read_image", "to_square"]

MIN_SIDE = 32
MAX_PIXELS = 80_000_000      # 80 megapixels (e.g. 10000 x 8000): about 240 MB decoded
MAX_SQUARE_SIDE = 4096       # the padded square: at most 4096 x 4096 x 3 bytes (50 MB)
BACKGROUND = (128, 128, 128)  # neutral grey: transparent pixels and padding


def _pillow():
    try:
        from PIL import Image, ImageOps
    except ImportError:
        raise InputError("reading images needs Pillow: install it next to torch (the add-on's "
                         "'Install dependencies' button, or `pip install pillow`)") from None
    return Image, ImageOps


def composite(rgba: np.ndarray, background=BACKGROUND) -> np.ndarray:
    """(H, W, 4) uint8 RGBA over ``background`` -> (H, W, 3) uint8 RGB."""
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    rgb = rgba[..., :3].astype(np.float32) * a + np.asarray(background, np.float32) * (1.0 - a)
    return np.clip(np.round(rgb), 0, 255).astype(np.uint8)


def read_image(path) -> np.ndarray:
    """(H, W, 3) uint8 display RGB of an image file, upright (EXIF), transparency on grey,
    16-bit read as display values. Raises ``InputError`` for a file that is not an image or is
    smaller than ``MIN_SIDE`` pixels a side."""
    Image, ImageOps = _pillow()
    path = os.fspath(path)
    if os.path.isdir(path):
        raise InputError(f"the reference image '{path}' is a folder; pick the photo file of the object "
                         "with its part moved")
    import warnings
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                w, h = im.size      # from the header: nothing decoded yet
                if w * h > MAX_PIXELS:
                    raise InputError(f"the reference image '{path}' claims {w} x {h} pixels, more than "
                                     f"{MAX_PIXELS // 1_000_000} megapixels; scale it down (the network "
                                     "reads a few hundred pixels a side)")
                im = ImageOps.exif_transpose(im)
                im.load()
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise InputError(f"the reference image '{path}' claims more than {MAX_PIXELS // 1_000_000} "
                         "megapixels; scale it down (the network reads a few hundred pixels a side)") from None
    except FileNotFoundError:
        raise InputError(f"cannot read the reference image '{path}': it does not exist; pick the "
                         "photo of the object with its part moved") from None
    except (OSError, ValueError, SyntaxError, EOFError, struct.error) as exc:
        raise InputError(f"cannot read the reference image '{path}' ({exc}): choose a PNG or JPEG "
                         "photo of the object with its part moved") from None
    if im.mode in ("I;16", "I;16B", "I;16L", "I;16N", "I"):
        # 16-bit grey: display values 0..65535 -> 0..255 (what the 8-bit file would hold)
        grey = np.asarray(im, dtype=np.float64)
        grey = np.clip(np.round(grey / 257.0), 0, 255).astype(np.uint8)
        rgb = np.repeat(grey[..., None], 3, axis=2)
    elif im.mode == "F":
        grey = np.asarray(im, dtype=np.float64)
        scale = 255.0 if np.nanmax(grey) <= 1.0 else 1.0
        grey = np.clip(np.round(np.nan_to_num(grey) * scale), 0, 255).astype(np.uint8)
        rgb = np.repeat(grey[..., None], 3, axis=2)
    elif im.mode in ("RGBA", "LA", "PA", "RGBa", "La") or (im.mode == "P" and "transparency" in im.info) \
            or (im.mode in ("L", "RGB") and "transparency" in im.info):
        rgb = composite(np.asarray(im.convert("RGBA")))
    else:
        rgb = np.asarray(im.convert("RGB"))  # 16-bit RGB PNGs arrive here as 8-bit display values
    check_size(rgb, path)
    return np.ascontiguousarray(rgb, dtype=np.uint8)


def check_size(rgb: np.ndarray, name="the image") -> None:
    h, w = rgb.shape[:2]
    if min(h, w) < MIN_SIDE:
        raise InputError(f"{name} is {w}x{h} pixels; the network needs at least {MIN_SIDE} pixels a "
                         "side to see the object: use a larger photo")


def to_square(rgb: np.ndarray, background=BACKGROUND) -> np.ndarray:
    """(H, W, 3) uint8 -> (S, S, 3), S = max(H, W) (at most ``MAX_SQUARE_SIDE``): the image
    centred, the rest ``background``. Padding (not cropping) keeps an object near an edge of a
    wide or tall photo; a larger non-square image is scaled down (its shape kept) before padding."""
    h, w = rgb.shape[:2]
    if h == w:
        return rgb
    if max(h, w) > MAX_SQUARE_SIDE:
        Image, _ = _pillow()
        k = MAX_SQUARE_SIDE / max(h, w)
        size = (max(1, round(w * k)), max(1, round(h * k)))
        rgb = np.asarray(Image.fromarray(np.ascontiguousarray(rgb[..., :3])).resize(size, Image.BILINEAR))
        h, w = rgb.shape[:2]
    s = max(h, w)
    out = np.empty((s, s, 3), np.uint8)
    out[:] = np.asarray(background, np.uint8)
    y, x = (s - h) // 2, (s - w) // 2
    out[y:y + h, x:x + w] = rgb[..., :3]
    return out


def load_photo(path) -> np.ndarray:
    """(S, S, 3) uint8: ``read_image`` padded to a square with ``to_square``."""
    return to_square(read_image(path))
