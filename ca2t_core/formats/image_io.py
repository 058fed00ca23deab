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
dataset code call for files and arrays, ``load_image`` the network's input at its resolution. numpy and
Pillow only.

Back from the network's square to the photo: ``square_window`` says where a photo lies in its
padded square (the inverse of ``to_square``'s padding and scaling), ``from_square`` resamples a
map of the square (a mask at the network's resolution) onto the photo's pixels.

Where the object is, when the photo is busy (``ca2t transfer --box X0 Y0 X1 Y1``): everything
outside the object's box (plus :data:`BOX_MARGIN`) becomes the same flat grey before the photo
goes to the network. The photo keeps its size, so its camera geometry is exactly the photo's
(a crop would change the field of view and the centre the network sees). A box is
``[x0, y0, x1, y1]`` pixels of the upright photo, ``x1`` / ``y1`` one past the last column /
row (the ``object_box`` of a rendered sample). ``grey_outside_box`` / ``grey_outside_mask`` are
also the oracle inputs of evaluation: the true object box, the true object mask.
"""
from __future__ import annotations

import os
import struct

import numpy as np

from ..errors import InputError

__all__ = ["BACKGROUND", "BOX_MARGIN", "MAX_PIXELS", "MAX_SQUARE_SIDE", "MIN_BOX_SIDE", "MIN_SIDE", "check_box",
           "check_size", "composite", "from_square", "grey_outside_box", "grey_outside_mask", "load_image",
           "load_photo", "read_image", "square_window", "to_square"]

MIN_SIDE = 32
MAX_PIXELS = 80_000_000      # 80 megapixels (e.g. 10000 x 8000): about 240 MB decoded
MAX_SQUARE_SIDE = 4096       # the padded square: at most 4096 x 4096 x 3 bytes (50 MB)
BACKGROUND = (128, 128, 128)  # neutral grey: transparent pixels, padding, outside an object box
BOX_MARGIN = 0.05   # kept around an object box: this share of its longer side (at least 2 px)
MIN_BOX_SIDE = 4    # pixels: a smaller box holds nothing the network could read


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


def square_window(height: int, width: int) -> tuple:
    """``(u0, v0, u1, v1)``: where a ``height`` x ``width`` photo lies in the square
    :func:`to_square` pads it to, as fractions of the square's side (x right, y down; the whole
    square is (0, 0, 1, 1)), the same offsets and scaling ``to_square`` applies, pixel for pixel."""
    h, w = int(height), int(width)
    if h == w:
        return 0.0, 0.0, 1.0, 1.0
    if max(h, w) > MAX_SQUARE_SIDE:
        k = MAX_SQUARE_SIDE / max(h, w)
        h, w = max(1, round(h * k)), max(1, round(w * k))
    s = max(h, w)
    y, x = (s - h) // 2, (s - w) // 2
    return x / s, y / s, (x + w) / s, (y + h) / s


def from_square(square_map: np.ndarray, photo_size, size=None) -> np.ndarray:
    """(h, w) float32: ``square_map`` (R, R), a map over the padded square of a photo of
    ``photo_size`` (H, W) (the network's input at any resolution R), resampled (bilinear, pixel
    centres) onto the photo's pixels; ``size`` (h, w): a scaled copy of the photo's frame
    (default ``photo_size``). The inverse of :func:`load_image`'s padding and resizing."""
    m = np.asarray(square_map, dtype=np.float32)
    if m.ndim != 2 or m.shape[0] != m.shape[1]:
        raise ValueError(f"a map of the square network input must be (R, R), got {m.shape}")
    r = m.shape[0]
    h, w = (int(v) for v in (photo_size if size is None else size))
    u0, v0, u1, v1 = square_window(*photo_size)
    x = (u0 + (np.arange(w) + 0.5) / w * (u1 - u0)) * r - 0.5   # map pixel coordinates
    y = (v0 + (np.arange(h) + 0.5) / h * (v1 - v0)) * r - 0.5
    x0 = np.clip(np.floor(x).astype(np.int64), 0, r - 1)
    y0 = np.clip(np.floor(y).astype(np.int64), 0, r - 1)
    x1, y1 = np.minimum(x0 + 1, r - 1), np.minimum(y0 + 1, r - 1)
    fx = np.clip(x - x0, 0.0, 1.0).astype(np.float32)[None, :]
    fy = np.clip(y - y0, 0.0, 1.0).astype(np.float32)[:, None]
    top = m[y0][:, x0] * (1 - fx) + m[y0][:, x1] * fx
    bottom = m[y1][:, x0] * (1 - fx) + m[y1][:, x1] * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float32)


def check_box(box, width: int, height: int, name: str = "--box") -> tuple:
    """``(x0, y0, x1, y1)`` ints of an object box in a ``width`` x ``height`` image (floats are
    rounded outwards); raises ``InputError`` naming what is wrong: not four numbers, x0 >= x1 or
    y0 >= y1, outside the image, under :data:`MIN_BOX_SIDE` pixels a side."""
    try:
        x0, y0, x1, y1 = (float(v) for v in box)
    except (TypeError, ValueError):
        raise InputError(f"{name} needs four numbers X0 Y0 X1 Y1 (pixels), got {box!r}") from None
    if not all(np.isfinite([x0, y0, x1, y1])):
        raise InputError(f"{name} {x0:g} {y0:g} {x1:g} {y1:g}: the corners must be finite pixel numbers")
    if x0 >= x1 or y0 >= y1:
        raise InputError(f"{name} {x0:g} {y0:g} {x1:g} {y1:g}: give the top-left corner first (X0 < X1, "
                         "Y0 < Y1)")
    if x0 < 0 or y0 < 0 or x1 > width or y1 > height:
        raise InputError(f"{name} {x0:g} {y0:g} {x1:g} {y1:g} reaches outside the {width}x{height} photo; "
                         f"keep 0 <= X0 < X1 <= {width} and 0 <= Y0 < Y1 <= {height}")
    box = (int(np.floor(x0)), int(np.floor(y0)), int(np.ceil(x1)), int(np.ceil(y1)))
    if box[2] - box[0] < MIN_BOX_SIDE or box[3] - box[1] < MIN_BOX_SIDE:
        raise InputError(f"{name} {x0:g} {y0:g} {x1:g} {y1:g} is under {MIN_BOX_SIDE} pixels a side; draw "
                         "the box around the whole object")
    return box


def grey_outside_box(rgb: np.ndarray, box, margin: float = BOX_MARGIN, background=BACKGROUND) -> np.ndarray:
    """(H, W, 3) uint8: ``rgb`` with every pixel outside ``box`` ([x0, y0, x1, y1] pixels, checked
    by :func:`check_box`) widened by ``margin`` times its longer side (at least 2 px) set to
    ``background``. The image keeps its size: the camera geometry of the photo is unchanged."""
    h, w = rgb.shape[:2]
    x0, y0, x1, y1 = check_box(box, w, h)
    grow = max(2, int(round(margin * max(x1 - x0, y1 - y0))))
    out = np.empty_like(rgb[..., :3])
    out[:] = np.asarray(background, np.uint8)
    ya, yb, xa, xb = max(0, y0 - grow), min(h, y1 + grow), max(0, x0 - grow), min(w, x1 + grow)
    out[ya:yb, xa:xb] = rgb[ya:yb, xa:xb, :3]
    return out


def grey_outside_mask(rgb: np.ndarray, mask: np.ndarray, margin: int = 2, background=BACKGROUND) -> np.ndarray:
    """(H, W, 3) uint8: ``rgb`` kept where ``mask`` (H, W; nonzero: the object) is, grown by
    ``margin`` pixels (the 8-neighbourhood, so the object's edge pixels stay), ``background``
    elsewhere. Raises ``InputError`` for a mask of another size or with no object pixel."""
    on = np.asarray(mask) > 0
    if on.shape != rgb.shape[:2]:
        raise InputError(f"the object mask is {on.shape[1]}x{on.shape[0]} pixels, the image "
                         f"{rgb.shape[1]}x{rgb.shape[0]}; give the mask of this image")
    if not on.any():
        raise InputError("the object mask has no object pixel; nothing would be left of the photo")
    for _ in range(int(margin)):
        p = np.pad(on, 1)
        on = on | p[:-2, 1:-1] | p[2:, 1:-1] | p[1:-1, :-2] | p[1:-1, 2:] \
            | p[:-2, :-2] | p[:-2, 2:] | p[2:, :-2] | p[2:, 2:]
    out = np.empty_like(rgb[..., :3])
    out[:] = np.asarray(background, np.uint8)
    out[on] = rgb[..., :3][on]
    return out


def load_photo(path, box=None) -> np.ndarray:
    """(S, S, 3) uint8: ``read_image`` padded to a square with ``to_square``; ``box``: the
    object's box in the photo's pixels (``[x0, y0, x1, y1]``, upright), grey outside it
    (:func:`grey_outside_box`) before the padding."""
    rgb = read_image(path)
    if box is not None:
        rgb = grey_outside_box(rgb, box)
    return to_square(rgb)


def load_image(image, resolution: int) -> np.ndarray:
    """(res, res, 3) uint8 RGB from a path or an (H, W, 3|4) uint8 array, resized (bilinear,
    antialiased) to ``resolution`` square. Files go through :func:`read_image`; non-square images
    are padded to a square around the photo (not cropped), as :func:`load_photo` does. The network's input."""
    Image, _ = _pillow()
    if isinstance(image, (str, os.PathLike)):
        a = read_image(image)
    else:
        a = np.asarray(image)
        if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 2 or a.shape[1] < 2:
            raise InputError(f"image array must be (H, W, 3) RGB, got shape {a.shape}")
        if a.dtype != np.uint8:
            if np.issubdtype(a.dtype, np.floating) and np.nanmax(a) <= 1.0:
                a = np.clip(a * 255.0 + 0.5, 0, 255)
            a = np.clip(a, 0, 255).astype(np.uint8)
        a = composite(a) if a.shape[2] == 4 else a
    if a.shape[0] != a.shape[1]:
        a = to_square(a)
    im = Image.fromarray(np.ascontiguousarray(a[..., :3]))
    if im.size != (resolution, resolution):
        im = im.resize((resolution, resolution), Image.BILINEAR, reducing_gap=None)
    return np.asarray(im, dtype=np.uint8)
