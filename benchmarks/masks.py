"""Label masks: do the rasterized masks agree with the masks a rendered set already holds, and
what does one cost?

    .venv/bin/python benchmarks/masks.py --data DIR --objects OBJECTS [--images 200]

``DIR`` is a set rendered by ``ca2t render`` with masks (its ``samples/*_mask.png``), ``OBJECTS``
the object folders it was rendered from. Each sample's mask is made again from its ground truth
(camera, motion, moving links) with the current ``render_plan.label_mask``, its outline from the
stored mask (the stored mask is non-zero exactly where the render's alpha was above half, so the
outline is the render's), and compared label by label: IoU of the static and of the moving
labels over all images, and the share of images whose moving-part IoU is at least 0.97. Prints
the time per mask too (the writer thread of ``ca2t render`` makes one per image).

The masks of sets rendered before the rasterizer came from z-buffered surface samples, 3 per
pixel: where a part lies flush on the body (a closed door on its frame), pixels that drew no
sample of the part took the body's label, a speckle the rasterizer does not have. So the
comparison is made twice: with the stored masks, and with that sampling method run here at
``--reference-points`` samples per pixel (default 24), where its speckle has all but gone:
:func:`sampled_label_mask` is the previous ``label_mask``, kept here as the reference. It is run
at ``--old-points`` (default 3, the previous default) as well, and that output compared both with
the rasterized masks and with the method at the reference's samples: how far the previous masks
were from their own method is the floor any exact mask can reach against them.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
TARGET_IOU = 0.97


def sampled_label_mask(prepared, plan, alpha, points_per_pixel: float, rng):
    """The previous ``render_plan.label_mask``: the articulated surface sampled (area-weighted,
    ``points_per_pixel`` times the pixel count), projected, z-buffered; the outline from ``alpha``."""
    import numpy as np

    from ca2t_core.data import render_plan as rp
    res = int(plan.resolution)
    moving, matrix = set(plan.moving_links), plan.motion_matrix()
    tris, labels = [], []
    for link, v in zip(prepared.obj.links, prepared.vertices, strict=True):
        f = np.asarray(link.mesh.faces, dtype=np.int64).reshape(-1, 3)
        if not len(f):
            continue
        t = v[f]
        if link.name in moving:
            t = t @ matrix[:3, :3].T + matrix[:3, 3]
        tris.append(t)
        labels.append(np.full(len(f), rp.MASK_MOVING if link.name in moving else rp.MASK_STATIC, np.uint8))
    t, lab = np.concatenate(tris), np.concatenate(labels)
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    n = int(points_per_pixel * res * res)
    face = rng.choice(len(t), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s1 = np.sqrt(r1)
    pts = (t[face, 0] * (1 - s1)[:, None] + t[face, 1] * (s1 * (1 - r2))[:, None]
           + t[face, 2] * (s1 * r2)[:, None])
    uv, depth = plan.pose.project(pts, res, res)
    ok = np.isfinite(uv).all(1) & (uv[:, 0] >= 0) & (uv[:, 0] < res) & (uv[:, 1] >= 0) & (uv[:, 1] < res)
    px = uv[ok].astype(np.int64)
    pix = px[:, 1] * res + px[:, 0]
    order = np.lexsort((depth[ok], pix))
    first = np.unique(pix[order], return_index=True)[1]
    out = np.zeros(res * res, np.uint8)
    out[pix[order][first]] = lab[face[ok]][order][first]
    out = out.reshape(res, res)
    inside = np.asarray(alpha) > 127
    out[~inside] = rp.MASK_BACKGROUND
    for _ in range(4):
        hole = inside & (out == rp.MASK_BACKGROUND)
        if not hole.any():
            break
        p = np.pad(out, 1)
        nb = np.maximum.reduce([p[:-2, 1:-1], p[2:, 1:-1], p[1:-1, :-2], p[1:-1, 2:]])
        out[hole] = nb[hole]
    out[inside & (out == rp.MASK_BACKGROUND)] = rp.MASK_STATIC
    return out


def main() -> int:
    import numpy as np
    from PIL import Image

    from ca2t_core.data import render_plan as rp
    from ca2t_core.formats.partnet import load_object
    from ca2t_core.geometry.camera import CameraPose
    from ca2t_core.geometry.frame import Normalization
    from ca2t_core.geometry.motion import MotionParams

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True)
    p.add_argument("--objects", required=True)
    p.add_argument("--images", type=int, default=200)
    p.add_argument("--reference-points", type=float, default=24.0,
                   help="samples per pixel of the sampled reference masks")
    p.add_argument("--old-points", type=float, default=3.0,
                   help="samples per pixel of the previous masks' method, as it was run")
    args = p.parse_args()
    rng = np.random.default_rng(0)
    samples = sorted(Path(args.data, "samples").glob("*_mask.png"))
    step = max(1, len(samples) // args.images)
    samples = samples[::step][:args.images]
    prepared, times = {}, []
    # (name, what): the masks compared (the first of each pair against the second).
    pairs = (("stored", "rasterized vs the stored masks"),
             ("reference", f"rasterized vs the sampled masks at {args.reference_points:g} samples a pixel"),
             ("old", f"rasterized vs the sampled masks at {args.old_points:g} samples a pixel"),
             ("old_self", f"the sampled masks at {args.old_points:g} vs at {args.reference_points:g} samples a pixel"))
    stats = {name: (np.zeros(3), np.zeros(3), []) for name, _ in pairs}
    for mask_path in samples:
        meta = json.loads(mask_path.with_name(mask_path.name.replace("_mask.png", ".json")).read_text())
        if meta["object"] not in prepared:
            prepared[meta["object"]] = rp.PreparedObject.from_object(load_object(Path(args.objects, meta["object"])))
        plan = rp.SamplePlan(
            id=meta["id"], object=meta["object"], category=meta["category"], index=meta["index"],
            seed=meta["seed"], link=meta["link"], moving_links=meta["moving_links"], joint=meta["joint"],
            joint_value=meta["joint_value"], magnitude_share=meta["magnitude_share"],
            motion=MotionParams.from_dict(meta["motion"]), pose=CameraPose.from_dict(meta["pose"]),
            look=meta["look"], resolution=meta["resolution"],
            normalization=Normalization.from_dict(meta["normalization"]))
        stored = np.asarray(Image.open(mask_path))
        alpha = np.where(stored > 0, 255, 0).astype(np.uint8)
        start = time.perf_counter()
        new = rp.label_mask(prepared[meta["object"]], plan, alpha)
        times.append(time.perf_counter() - start)
        reference = sampled_label_mask(prepared[meta["object"]], plan, alpha, args.reference_points, rng)
        old = sampled_label_mask(prepared[meta["object"]], plan, alpha, args.old_points, rng)
        compared = {"stored": (new, stored), "reference": (new, reference), "old": (new, old),
                    "old_self": (old, reference)}
        for name, (first, second) in compared.items():
            inter, union, per_image = stats[name]
            ious = []
            for label in (1, 2):
                a, b = second == label, first == label
                both, either = (a & b).sum(), (a | b).sum()
                inter[label] += both
                union[label] += either
                ious.append(both / either if either else 1.0)  # both empty: they agree
            per_image.append(ious)
    print(f"images: {len(samples)} of {args.data} ({len(prepared)} objects)")
    for name, what in pairs:
        inter, union, per_image = stats[name]
        per_image = np.array(per_image)
        print(f"{what}:")
        for label, label_name in ((1, "static"), (2, "moving part")):
            iou = inter[label] / max(union[label], 1)
            print(f"  IoU {label_name}: {iou:.4f} (target >= {TARGET_IOU}, ratio {iou / TARGET_IOU:.3f}); "
                  f"images at >= {TARGET_IOU}: {np.mean(per_image[:, label - 1] >= TARGET_IOU):.1%}, "
                  f"median {np.median(per_image[:, label - 1]):.4f}")
    print(f"ms per mask: median {1000 * np.median(times):.1f}, mean {1000 * np.mean(times):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
