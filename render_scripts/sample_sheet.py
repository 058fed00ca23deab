"""A contact sheet of rendered samples with their ground truth drawn on top.

    .venv/bin/python render_scripts/sample_sheet.py --data DIR --out docs/samples_contact_sheet.png

Per tile: the image; the outline (2D convex hull) of the moving links' points moved by the
ground-truth motion and projected with the ground-truth camera (green); an arrow from where the
part's centre is at rest to where it is in the image (yellow: the motion's sign); category,
motion type and magnitude. If the frames or signs were wrong, outlines would miss the parts.

Runs in the project's Python (numpy + PIL), not in Blender. ``docs/samples_contact_sheet.png`` is
32 procedural objects (``generate(32, seed=0)``), one image each:
``ca2t render --objects OBJ --out DATA --per-object 1 --seed 0``, then this script on ``DATA``.

``docs/samples_clutter_sheet.png`` (``--masks``: the label masks outlined instead, object cyan,
moving part magenta, the object box white, the visible share in the label): 16 objects
(``ca2t generate --count 16 --seed 0``) in rooms, ``ca2t render --per-object 1 --seed 2
--resolution 160 --clutter`` in Workbench (top two rows) and with ``--engine cycles --samples 16
--photo`` (the same rooms, bottom two rows); ``--data WB --data CYCLES --count 16 --cols 8 --masks``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ca2t_core.geometry.camera import CameraPose  # noqa: E402
from ca2t_core.geometry.motion import MotionParams, apply_motion  # noqa: E402


def convex_hull(points: np.ndarray) -> np.ndarray:
    """(H, 2) hull of (N, 2) points, counter-clockwise (Andrew's monotone chain)."""
    p = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(p) < 3:
        return p
    p = p[np.lexsort((p[:, 1], p[:, 0]))]

    def half(seq):
        out = []
        for q in seq:
            while len(out) >= 2 and np.cross(out[-1] - out[-2], q - out[-2]) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(p), half(p[::-1])
    return np.array(lower[:-1] + upper[:-1])


def mask_outline(img, mask: np.ndarray, scale: int = 1) -> None:
    """Draw the edges of a label mask (R, R) onto ``img`` (PIL RGB, ``scale`` times the mask):
    the object's outline cyan, the moving part's magenta."""
    m = np.asarray(mask)
    if scale != 1:
        m = np.repeat(np.repeat(m, scale, 0), scale, 1)
    px = np.asarray(img).copy()
    for label, colour in ((1, (0, 230, 255)), (2, (255, 40, 220))):
        on = m >= label if label == 1 else m == label
        p = np.pad(on, 1, mode="edge")
        edge = on & ~(p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:])
        px[edge] = colour
    img.paste(_from_array(px))


def _from_array(px):
    from PIL import Image
    return Image.fromarray(px)


def annotate(data: Path, gt: dict, scale: int = 1, masks: bool = False):
    """The sample's image (PIL, RGB) with its ground truth drawn on it; ``masks``: the label
    mask's outlines (:func:`mask_outline`) and the ``object_box`` (white) instead of the hull."""
    from PIL import Image, ImageDraw
    img = Image.open(data / "samples" / f"{gt['id']}.png").convert("RGB")
    if scale != 1:
        img = img.resize((img.width * scale, img.height * scale), Image.BICUBIC)
    mask_file = data / "samples" / f"{gt['id']}_mask.png"
    if masks and mask_file.is_file():
        mask_outline(img, np.asarray(Image.open(mask_file)), scale)
        box = gt.get("object_box")
        if box:
            ImageDraw.Draw(img).rectangle([box[0] * scale, box[1] * scale, box[2] * scale - 1,
                                           box[3] * scale - 1], outline=(255, 255, 255))
    pts = np.load(data / "objects" / gt["object"] / "points.npz")
    names = [str(n) for n in pts["link_names"]]
    rest = pts["seg_points"][np.isin(pts["seg_labels"], [names.index(n) for n in gt["moving_links"]])]
    motion = MotionParams.from_dict(gt["motion"])
    moved = apply_motion(rest, motion)
    pose = CameraPose.from_dict(gt["pose"])
    uv, _ = pose.project(moved, img.width, img.height)
    draw = ImageDraw.Draw(img)
    hull = convex_hull(uv[np.all(np.isfinite(uv), axis=1)])
    if len(hull) >= 3 and not masks:
        draw.line([tuple(q) for q in hull] + [tuple(hull[0])], fill=(40, 255, 40), width=2)
    (a, b), _ = pose.project(np.stack([rest.mean(0), moved.mean(0)]), img.width, img.height)
    if np.linalg.norm(b - a) > 3:
        draw.line([tuple(a), tuple(b)], fill=(255, 230, 0), width=2)
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([-d[1], d[0]])
        draw.polygon([tuple(b), tuple(b - 8 * d + 4 * n), tuple(b - 8 * d - 4 * n)], fill=(255, 230, 0))
    mag = motion.magnitude
    amount = f"{np.degrees(mag):.0f} deg" if motion.type == "revolute" else f"{mag:.2f}"
    label = f"{gt['category']}  {motion.type} {amount}"
    if masks and "visible_share" in gt:
        label += f"  vis {gt['visible_share']:.2f}"
    draw.rectangle([0, 0, img.width, 13], fill=(0, 0, 0))
    draw.text((3, 1), label, fill=(255, 255, 255))
    return img


def contact_sheet(data, out, count: int = 32, cols: int = 8, ids=None, palette: bool = True,
                  masks: bool = False, scale: int = 1) -> list:
    """Write a ``cols``-wide sheet of ``count`` samples of dataset ``data`` to ``out``: one sample
    per object first (round robin), so the sheet shows as many objects as it can. Returns ids.
    ``masks``: outline the label masks (see :func:`annotate`); ``scale``: tiles enlarged.
    ``data`` may be a list of datasets: their sheets one below the other (``count`` each)."""
    from PIL import Image
    if isinstance(data, (list, tuple)):
        parts, all_ids = [], []
        for k, d in enumerate(data):
            part = Path(out).with_name(f".{Path(out).stem}.part{k}.png")
            all_ids += contact_sheet(d, part, count, cols, None, False, masks, scale)
            with Image.open(part) as im:
                parts.append(im.convert("RGB"))
            part.unlink()
        sheet = Image.new("RGB", (max(p.width for p in parts), sum(p.height for p in parts)), (255, 255, 255))
        y = 0
        for p in parts:
            sheet.paste(p, (0, y))
            y += p.height
        if palette:
            sheet = sheet.quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        sheet.save(out, optimize=True)
        return all_ids
    data = Path(data)
    if ids is None:
        by_object = {}
        for p in sorted((data / "samples").glob("*.json")):
            by_object.setdefault(p.stem.rsplit("_", 1)[0], []).append(p.stem)
        ids, k = [], 0
        while len(ids) < count and any(k < len(v) for v in by_object.values()):
            ids += [v[k] for v in by_object.values() if k < len(v)]
            k += 1
        ids = ids[:count]
    tiles = [annotate(data, json.loads((data / "samples" / f"{i}.json").read_text()), scale, masks) for i in ids]
    w, h = tiles[0].size
    rows = (len(tiles) + cols - 1) // cols
    sheet = Image.new("RGB", (cols * w, rows * h), (255, 255, 255))
    for n, t in enumerate(tiles):
        sheet.paste(t, ((n % cols) * w, (n // cols) * h))
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    if palette:  # a 256-colour PNG is a quarter of the size: rendered noise does not compress
        sheet = sheet.quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    sheet.save(out, optimize=True)
    return ids


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True, action="append", help="a dataset folder written by `ca2t "
                   "render`; several: their sheets one below the other")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--count", type=int, default=32)
    p.add_argument("--cols", type=int, default=8)
    p.add_argument("--full-colour", action="store_true", help="save 24-bit (default: 256 colours)")
    p.add_argument("--masks", action="store_true", help="outline the label masks (object cyan, moving "
                   "part magenta) and the object box (white) instead of the projected part")
    p.add_argument("--scale", type=int, default=1, help="enlarge each tile this many times")
    args = p.parse_args(argv)
    data = args.data if len(args.data) > 1 else args.data[0]
    ids = contact_sheet(data, args.out, args.count, args.cols, palette=not args.full_colour,
                        masks=args.masks, scale=args.scale)
    print(f"wrote {args.out} with {len(ids)} samples")
    return 0


if __name__ == "__main__":
    sys.exit(main())
