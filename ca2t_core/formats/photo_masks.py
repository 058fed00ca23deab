"""The masks refinement scored the hypotheses against, in the photo's pixels, and the picture
that shows them: the photo with the moving-part mask tinted and the object mask outlined.

    masks = prediction.masks               # PhotoMasks; None where refinement drew no render
    masks.part, masks.object               # (H, W) float32 in [0, 1], the photo's pixels
    rgb = draw_overlay(photo, masks.part, masks.object)

Where each mask came from (``object_source``, ``part_source``, :data:`SOURCES`): ``"model"``
(CA2T-Net's own 2D heads), ``"estimator"`` (the moving-part mask estimator,
``model.part_mask``), ``"given"`` (passed to ``Predictor.predict``), and for the object
``"photo"`` (``refinement.render_compare.foreground_estimate``, where no object mask is sure of
itself). A part mask that is nowhere sure is not scored (``render_compare.Targets``): ``part``
is then None. ``Predictor`` makes them (``model.predictor``); the add-on's Photo Masks panel and
``ca2t transfer --preview`` draw them.

The masks are kept at the network's resolution on its square input (a few KB whatever the
photo's size) and mapped onto the photo's pixels when asked for (``image_io.from_square``: the
square's padding and scaling undone). numpy only.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .image_io import from_square

__all__ = ["OUTLINE", "PART_TINT", "SOURCES", "TINT_ALPHA", "PhotoMasks", "caption", "draw_overlay"]

SOURCES = ("model", "estimator", "given", "photo")
PART_TINT = (40, 230, 90)      # green: far from the wood, paint and grey of the objects rendered
TINT_ALPHA = 0.55              # share of the tint in a moving-part pixel
OUTLINE = (255, 220, 0)        # the object mask's outline
THRESHOLD = 0.5                # a pixel is on a mask from this value up


@dataclass
class PhotoMasks:
    """The object and moving-part masks refinement scored against (``render_compare.Targets``'s
    choice: an unsure part mask dropped, an unsure object mask replaced by the photo's
    foreground estimate) and where they came from.

    ``square_object`` (R, R) / ``square_part`` (R, R) or None: float32 in [0, 1] on the
    network's square input at its resolution R; ``photo_size`` (H, W): the image as the
    predictor was given it (a file: its upright pixels), whose padded square that input is."""

    square_object: np.ndarray = field(repr=False)
    square_part: np.ndarray | None = field(repr=False)
    object_source: str
    part_source: str | None
    photo_size: tuple

    def __post_init__(self):
        for source in (self.object_source, self.part_source):
            if source is not None and source not in SOURCES:
                raise ValueError(f"a mask's source is one of {SOURCES}, not {source!r}")
        self.photo_size = (int(self.photo_size[0]), int(self.photo_size[1]))

    @cached_property
    def object(self) -> np.ndarray:
        """(H, W) float32: the object mask on the photo's pixels."""
        return from_square(self.square_object, self.photo_size)

    @cached_property
    def part(self) -> np.ndarray | None:
        """(H, W) float32: the moving-part mask on the photo's pixels, None where none was scored."""
        return None if self.square_part is None else from_square(self.square_part, self.photo_size)

    def in_photo(self, photo_size=None, size=None) -> tuple:
        """(object (h, w), part (h, w) or None) on the pixels of the photo of ``photo_size``
        (H, W; default :attr:`photo_size`) whose padded square the network read, ``size`` (h, w)
        for a scaled copy of that frame (default the photo's own). The add-on, which hands the
        predictor the padded square, gives the photo's size here."""
        photo_size = self.photo_size if photo_size is None else photo_size
        return (from_square(self.square_object, photo_size, size),
                None if self.square_part is None else from_square(self.square_part, photo_size, size))

    def with_photo_size(self, photo_size) -> PhotoMasks:
        return dataclasses.replace(self, photo_size=tuple(photo_size))

    def to_dict(self) -> dict:
        """The prediction JSON's ``masks``: where each came from (not the masks themselves)."""
        return {"object": self.object_source, "part": self.part_source}


def caption(sources) -> str:
    """A short line naming what the overlay shows: ``sources`` a :class:`PhotoMasks`, its
    :meth:`~PhotoMasks.to_dict` or None (no masks: refinement drew no render)."""
    if sources is None:
        return "no masks (refinement off)"
    if isinstance(sources, PhotoMasks):
        sources = sources.to_dict()
    obj = {"photo": "photo estimate"}.get(sources.get("object"), sources.get("object"))
    part = sources.get("part")
    return f"moving part: {part}, outline: {obj}" if part else f"no part mask sure enough, outline: {obj}"


def _outline(on: np.ndarray, width: int) -> np.ndarray:
    """(H, W) bool: the pixels of ``on`` within ``width`` pixels (4-neighbourhood) of its edge,
    the image border counting as off."""
    inner = on.copy()
    for _ in range(int(width)):
        p = np.pad(inner, 1)
        inner = inner & p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]
    return on & ~inner


def draw_overlay(photo: np.ndarray, part=None, object_mask=None, threshold: float = THRESHOLD,
                 tint=PART_TINT, alpha: float = TINT_ALPHA, outline=OUTLINE,
                 outline_width: int | None = None) -> np.ndarray:
    """(H, W, 3) uint8: ``photo`` (H, W, 3) uint8 with every pixel where ``part`` (H, W) is at
    least ``threshold`` blended towards ``tint`` (``alpha`` of it) and the edge of
    ``object_mask`` (H, W) drawn in ``outline``, ``outline_width`` pixels wide (default
    about 1/200 of the shorter side, at least 1) inside the mask. Either mask may be None."""
    rgb = np.asarray(photo)
    if rgb.ndim != 3 or rgb.shape[2] < 3:
        raise ValueError(f"the photo must be (H, W, 3), got {rgb.shape}")
    out = np.array(rgb[..., :3], dtype=np.uint8)
    h, w = out.shape[:2]
    for name, mask in (("part", part), ("object", object_mask)):
        if mask is not None and np.shape(mask) != (h, w):
            raise ValueError(f"the {name} mask is {np.shape(mask)}, the photo ({h}, {w})")
    if part is not None:
        on = np.asarray(part) >= threshold
        blend = (1.0 - alpha) * out[on].astype(np.float64) + alpha * np.asarray(tint, np.float64)
        out[on] = np.clip(np.round(blend), 0, 255).astype(np.uint8)
    if object_mask is not None:
        width = max(1, round(min(h, w) / 200)) if outline_width is None else int(outline_width)
        out[_outline(np.asarray(object_mask) >= threshold, width)] = np.asarray(outline, np.uint8)
    return out
