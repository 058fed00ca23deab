"""The picture of the masks refinement scored the hypotheses against, as the add-on keeps it: the
photo with the moving part tinted and the object outlined (``ca2t_core.formats.photo_masks``),
one image datablock per joint, packed into the .blend (saved with it, nothing on disk beside
the user's files), on ``ca2t.mask_preview`` of the result and of its joint record. ``apply``
makes it at Transfer, the Photo Masks panel shows its preview, ``ca2t transfer --preview``
reads it back.
"""
from __future__ import annotations

import bpy
import numpy as np

CAPTION = "ca2t_mask_caption"        # custom property of the overlay image: what it shows (photo_masks.caption)
OVERLAY_SIDE = 512                   # pixels on the overlay's longer side: the panel shows a 256 px preview


def mask_overlay_image(name: str, prediction, image_path: str):
    """The photo at ``image_path`` with the masks ``prediction`` carries (``Prediction.masks``)
    drawn over it (``photo_masks.draw_overlay``: the moving part tinted, the object outlined), at
    most :data:`OVERLAY_SIDE` px a side, as a new image datablock packed into the .blend (saved
    with it; nothing is written next to the user's files) with its preview made. None when the
    prediction carries no masks (Refine off) or the photo cannot be read any more: the panel then
    shows none, the transfer stands."""
    masks = getattr(prediction, "masks", None)
    if masks is None:
        return None
    try:
        from PIL import Image

        from ca2t_core.formats.image_io import read_image
        from ca2t_core.formats.photo_masks import caption, draw_overlay
        photo = read_image(bpy.path.abspath(image_path))
        h, w = photo.shape[:2]
        k = min(1.0, OVERLAY_SIDE / max(h, w))
        size = (max(1, round(h * k)), max(1, round(w * k)))
        if size != (h, w):
            photo = np.asarray(Image.fromarray(photo).resize((size[1], size[0]), Image.BILINEAR))
        # The add-on hands the predictor the padded square: the photo's own size maps the masks back.
        obj, part = masks.in_photo(photo_size=(h, w), size=size)
        rgb = draw_overlay(photo, part, obj)
    except Exception:  # noqa: BLE001 - a picture for the panel: without it the result still stands
        return None
    image = bpy.data.images.new(name, size[1], size[0], alpha=False)
    rgba = np.concatenate([rgb[::-1].astype(np.float32) / 255.0, np.ones(size + (1,), np.float32)], axis=2)
    image.pixels.foreach_set(rgba.reshape(-1))
    image.pack()  # as PNG, inside the .blend
    image[CAPTION] = caption(masks)
    image.preview_ensure()
    return image


def pixels(image) -> np.ndarray:
    """(H, W, 3) uint8 RGB, top row first, of an overlay :func:`mask_overlay_image` made (what
    ``ca2t transfer --preview`` shows)."""
    w, h = image.size
    px = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(px)
    return (np.clip(px.reshape(h, w, 4)[::-1, :, :3], 0, 1) * 255 + 0.5).astype(np.uint8)
