"""Everything about a rendered sample that is not Blender.

The renderer (``render_scripts/``) only moves what this module decides into a Blender scene and
back: which part moves and how far, where the camera is, how the image looks, what the ground truth
says, which objects and samples a shard owns, and the train/val splits. numpy and the standard
library only, because Blender's own Python (Debian's Blender 3.4) runs it.

Determinism: every random draw of sample ``k`` of object ``o`` comes from
``sample_seed(seed, o, k)``, never from the order in which samples are rendered, so sharding,
restarts and resumes give byte-identical ground truth.

Layout written (``docs/ARCHITECTURE.md``, Rendered dataset)::

    DIR/samples/<object>_<k:04d>.png   RGB, and .json: the ground truth (``ground_truth_json``)
    DIR/objects/<object>/points.npz    rest-state points (``object_points``)
    DIR/objects/<object>/object.json   links and joints in the normalized frame (``object_record``)
    DIR/splits.json                    i_split / o_split (``make_splits``)
"""
from __future__ import annotations

import argparse
import colorsys
import hashlib
import io
import json
import math
import os
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import CA2TError, InputError
from ..geometry.camera import CameraPose, fit_distance, sample_camera_pose
from ..geometry.frame import Normalization
from ..geometry.motion import MotionParams
from ..geometry.raster import closed_and_outward, rasterize_labels
from ..geometry.sampling import sample_object, sample_per_part
from .clutter import occluder_triangles, plan_clutter
from .joint_options import allowed_joints

__all__ = ["AA_CHOICES", "BACKGROUND_KINDS", "ENGINES", "FIT_MARGIN", "JSON_DECIMALS", "MASK_BACKGROUND",
           "MASK_MOVING", "MASK_STATIC", "MASK_SUBSAMPLES", "MAX_LIGHTS", "NoMovablePartError",
           "ORIGINAL_MATERIAL_SHARE", "PART_POINTS", "PreparedObject", "SEG_POINTS", "SHAPE_POINTS",
           "SamplePlan", "VAL_SHARE", "add_render_arguments", "atomic_write", "background_image",
           "composite", "derive_seed", "dumps_json", "finished_samples", "ground_truth_json",
           "hiding_triangles", "joint_pairs",
           "label_mask", "list_object_folders", "make_splits", "npz_bytes", "object_box", "object_files_done",
           "object_of_sample", "object_points", "object_record", "parse_shard", "plan_look", "plan_sample",
           "sample_id", "sample_joint_value", "sample_seed", "shard_objects", "visible_share", "write_object_files",
           "write_splits"]

# Share of the images that keep the object's own (.mtl) materials untouched.
ORIGINAL_MATERIAL_SHARE = 0.15
# Share of the objects (O-split) and images (I-split) held out for validation.
VAL_SHARE = 0.1
# Points written once per object (ARCHITECTURE.md: 2500 shape points, 4096 seg points, 100 per link).
SHAPE_POINTS = 2500
SEG_POINTS = 4096
PART_POINTS = 100
# Decimal places of every float in the ground-truth JSON: fixed so equal seeds give equal bytes.
JSON_DECIMALS = 6
# The camera stands back by this factor range beyond the tight bounding-sphere fit, for scale variety.
FIT_MARGIN = (1.0, 1.25)
BACKGROUND_KINDS = ("solid", "gradient", "noise")
MAX_LIGHTS = 4  # Workbench studio lights hold at most four lights
ENGINES = ("workbench", "cycles")
AA_CHOICES = ("OFF", "FXAA", "5", "8", "11", "16")


class NoMovablePartError(CA2TError):
    """An object without any movable joint: nothing to render a motion of."""


def sample_id(object_name: str, index: int) -> str:
    """``<object>_<k:04d>``, the name of sample ``index`` of an object (png and json stem)."""
    return f"{object_name}_{index:04d}"


def object_of_sample(sid: str) -> str:
    """Inverse of :func:`sample_id` for the object part (object names may hold underscores)."""
    return sid.rsplit("_", 1)[0]


def derive_seed(seed: int, *parts) -> int:
    """A seed below 2**53 (exact in any JSON reader) from the run seed and any labels (object
    name, index, purpose)."""
    text = "/".join([str(int(seed))] + [str(p) for p in parts])
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "little") >> 11


def sample_seed(seed: int, object_name: str, index: int) -> int:
    """The seed of sample ``index`` of ``object_name``: independent of the processing order."""
    return derive_seed(seed, object_name, index)


def add_render_arguments(p: argparse.ArgumentParser, required: bool = True) -> None:
    """The options of ``render_scripts/render_dataset.py``, shared with ``ca2t render``
    (``required=False`` there: ``--splits-only`` needs only ``--out`` and ``--seed``)."""
    from ..config import Config
    cfg = Config()
    p.add_argument("--objects", required=required, help="folder of object folders (PartNet-Mobility layout)")
    p.add_argument("--out", required=True, help="dataset folder to write (samples/, objects/, splits.json)")
    p.add_argument("--per-object", type=int, required=required, metavar="K", help="images per object")
    p.add_argument("--seed", type=int, required=True, help="run seed: same seed, same ground truth")
    p.add_argument("--resolution", type=int, default=cfg.resolution, metavar="PX", help="square image side")
    p.add_argument("--shard", default="0/1", metavar="I/N",
                   help="render shard I of N (0 <= I < N): every N-th object of the sorted folder names")
    p.add_argument("--engine", choices=ENGINES, default="workbench", help="render engine (default workbench)")
    p.add_argument("--samples", type=int, default=32, help="Cycles samples per pixel")
    p.add_argument("--magnitude-range", type=float, nargs=2, default=cfg.magnitude_range,
                   metavar=("LO", "HI"), help="share of each joint's range sampled (default skips "
                   "the near-closed tenth)")
    p.add_argument("--aa", default="OFF", choices=AA_CHOICES, help="Workbench anti-aliasing (default OFF: "
                   "2-3x faster here; every image gets a slight blur instead)")
    p.add_argument("--masks", action=argparse.BooleanOptionalAction, default=True,
                   help="write samples/<id>_mask.png: 0 background, 1 static object, 2 moving part "
                   "(default on)")
    p.add_argument("--photo", action="store_true",
                   help="Cycles only: photo-like images, a ground plane that catches shadows, brighter "
                   "environment light and bump-textured materials")
    p.add_argument("--clutter", type=float, nargs="?", const=1.0, default=cfg.clutter_share, metavar="P",
                   help="share of the images set in a room: floor and walls of varied paint and texture, "
                   "1-5 distractor objects beside and behind the object, in about one in eight one partly in "
                   "front (default 0; --clutter alone: every image). The label masks count all of it "
                   "as background; Workbench and Cycles --photo")
    p.add_argument("--joint-swap", type=float, default=cfg.joint_swap_share, metavar="P",
                   help="share of the images whose moving part gets another joint its geometry allows "
                   f"(default {cfg.joint_swap_share}: each object's own joints; the training recipe "
                   "uses 0.5, so the same mesh is seen with different joints)")
    p.add_argument("--all-joints", action="store_true",
                   help="the swap set: image k of an object shows its k-th (part, allowed joint) pair; "
                   "--per-object caps the count")


# ---- which objects a process renders -------------------------------------------------------------

def parse_shard(text: str) -> tuple:
    """``"I/N"`` (0 <= I < N) to ``(I, N)``; raises InputError for anything else."""
    try:
        i, n = (int(t) for t in str(text).split("/"))
    except ValueError:
        raise InputError(f"--shard must look like I/N with integers, e.g. 0/4, not {text!r}") from None
    if n < 1 or not 0 <= i < n:
        raise InputError(f"--shard {text}: need 0 <= I < N (shards are numbered from 0)")
    return i, n


def list_object_folders(objects_dir) -> list:
    """Sorted names of the sub-folders of ``objects_dir`` (hidden ones skipped)."""
    root = Path(objects_dir)
    if not root.is_dir():
        raise InputError(f"--objects {root}: not a folder; give the folder `ca2t generate --out` wrote")
    return sorted(p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))


def shard_objects(names: list, shard_index: int, shard_count: int) -> list:
    """The objects shard ``shard_index`` of ``shard_count`` renders: every N-th of the sorted names,
    so the shards are disjoint and together cover ``names``."""
    return sorted(names)[shard_index::shard_count]


# ---- per object: what does not change between its samples --------------------------------------

@dataclass
class PreparedObject:
    """An articulated object with what every sample of it needs, computed once.

    ``vertices``: per link (V_l, 3) float64 rest-state vertices in the normalized frame;
    ``candidates``: ``(link name, joint)`` pairs a sample may move (links with a joint whose
    moving subtree holds at least ``min_part_area`` of the surface, as the paper filters; all
    movable links when none passes).
    """

    name: str
    obj: object
    normalization: Normalization
    vertices: list
    candidates: list
    # joint_pairs per seed: deterministic, and the swap-set renderer asks once per sample
    pairs_by_seed: dict = field(default_factory=dict, repr=False, compare=False)
    mask_cache: tuple = field(default=None, repr=False, compare=False)  # mask_triangles()

    @classmethod
    def from_object(cls, obj, name: str | None = None, min_part_area: float = 0.0) -> PreparedObject:
        name = name or obj.name
        if not obj.joints:
            raise NoMovablePartError(f"object {name!r} has no movable joint; nothing to render")
        norm = Normalization.from_points(obj.bounds())
        vertices = [norm.apply(link.mesh.vertices) for link in obj.links]
        areas = {link.name: link.mesh.area() for link in obj.links}
        total = sum(areas.values()) or 1.0
        pairs = [(link, j) for link in obj.movable_links() for j in obj.joints_of(link)]
        big = [(link, j) for link, j in pairs
               if sum(areas[n] for n in obj.subtree(link)) >= min_part_area * total]
        return cls(name, obj, norm, vertices, big or pairs)

    def mask_triangles(self):
        """Every link's rest-state triangles, once per object: ((T, 3, 3) normalized frame,
        (T,) int link index of each, (T,) bool back faces culled: the link's mesh is closed and
        wound outward, ``raster.closed_and_outward``)."""
        if self.mask_cache is None:
            tris, links, cull = [], [], []
            for i, (link, v) in enumerate(zip(self.obj.links, self.vertices, strict=True)):
                f = np.asarray(link.mesh.faces, dtype=np.int64).reshape(-1, 3)
                if len(f):
                    tris.append(v[f])
                    links.append(np.full(len(f), i))
                    cull.append(np.full(len(f), closed_and_outward(link.mesh.vertices, f)))
            self.mask_cache = (np.concatenate(tris), np.concatenate(links), np.concatenate(cull))
        return self.mask_cache

    def link_index(self, name: str) -> int:
        return [link.name for link in self.obj.links].index(name)

    def material_counts(self) -> list:
        """Per link, the number of Blender materials it gets (at least one)."""
        return [max(1, len(link.mesh.materials)) for link in self.obj.links]

    def articulated_vertices(self, moving_links, matrix: np.ndarray) -> np.ndarray:
        """(V, 3) all vertices, normalized frame, with ``moving_links`` moved by (4, 4) ``matrix``."""
        out = []
        for link, v in zip(self.obj.links, self.vertices, strict=True):
            if len(v):
                out.append(v @ matrix[:3, :3].T + matrix[:3, 3] if link.name in moving_links else v)
        return np.concatenate(out)


def sample_joint_value(joint, rng: np.random.Generator, share_range=(0.1, 1.0)) -> tuple:
    """A joint value away from rest: ``(value, share)`` with ``share`` uniform in ``share_range``.

    Rest is 0 (the meshes as stored). When the limits hold 0, a side (towards ``lower`` or
    ``upper``) is drawn with probability proportional to its length and the value is ``share`` times
    that side's limit, so ``share`` near 0 is near-closed; otherwise the value is
    ``lower + share * (upper - lower)``. Radians (revolute) or raw units (prismatic).
    """
    lo, hi = float(joint.lower), float(joint.upper)
    if joint.type == "continuous" or not (math.isfinite(lo) and math.isfinite(hi)):
        lo, hi = -math.pi, math.pi
    if lo > hi:
        lo, hi = hi, lo
    share = float(rng.uniform(*share_range))
    if lo <= 0.0 <= hi and hi - lo > 0:
        side = hi if rng.random() < hi / (hi - lo) else lo
        return share * side, share
    return lo + share * (hi - lo), share


# ---- the look ------------------------------------------------------------------------------------

def _srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _random_colour(rng: np.random.Generator) -> list:
    """A linear RGB colour drawn in HSV display space (greys, pastels, darks and saturated)."""
    h, s, v = rng.random(), rng.uniform(0.0, 0.85) * (rng.random() > 0.2), rng.uniform(0.18, 0.95)
    return [float(x) for x in _srgb_to_linear(colorsys.hsv_to_rgb(h, s, v))]


def _unit(v) -> list:
    v = np.asarray(v, dtype=np.float64)
    return [float(x) for x in v / np.linalg.norm(v)]


def plan_look(rng: np.random.Generator, prepared: PreparedObject) -> dict:
    """The randomized appearance of one image, as plain data (stored in the sample JSON).

    - ``background``: ``kind`` (solid, gradient, noise), two linear colours, a noise ``cells``
      count and ``grain`` (per-pixel noise amplitude) and ``seed``;
    - ``lights``: 1-4 lights, each ``direction`` (unit, camera frame: +X right, +Y up, +Z towards
      the viewer, pointing to the light) and ``color`` (linear RGB, its strength), plus ``ambient``;
    - ``materials``: ``mode`` (``original``: the .mtl untouched; ``uniform``: one colour for the
      whole object; ``per_material``) and, per link, per material ``[r, g, b, roughness, metallic]``
      (null for ``original``);
    - ``specular`` (bool), ``exposure`` (gain on the object's pixels), ``blur`` (Gaussian sigma,
      px, 0.5-1: optics-like softness that also hides the aliasing of a render without AA) and
      ``noise`` (sensor noise sigma, 0-1 scale) applied to the final image.
    """
    kind = BACKGROUND_KINDS[int(rng.integers(len(BACKGROUND_KINDS)))]
    background = {"kind": kind, "colors": [_random_colour(rng), _random_colour(rng)],
                  "cells": int(rng.integers(2, 24)), "grain": float(rng.uniform(0.0, 0.05)),
                  "seed": int(rng.integers(2 ** 31))}
    lights = []
    for _ in range(int(rng.integers(1, MAX_LIGHTS + 1))):
        # Mostly from the viewer's side and above, as photos are lit; a few rim/back lights.
        d = rng.normal(size=3) + np.array([0.0, 0.6, 1.0])
        strength = rng.uniform(0.35, 1.1) / math.sqrt(len(lights) + 1)
        tint = 1.0 + rng.uniform(-0.1, 0.1, size=3)
        lights.append({"direction": _unit(d), "color": [float(x) for x in strength * tint],
                       "smooth": float(rng.uniform(0.0, 0.8))})
    ambient = float(rng.uniform(0.0, 0.25))

    r = rng.random()
    counts = prepared.material_counts()
    if r < ORIGINAL_MATERIAL_SHARE:
        materials = {"mode": "original", "values": None}
    else:
        def one():
            return _random_colour(rng) + [float(rng.uniform(0.1, 1.0)),
                                          float(rng.uniform(0.0, 0.6)) * (rng.random() < 0.2)]
        if r < ORIGINAL_MATERIAL_SHARE + 0.3:
            shared = one()
            values = [[list(shared) for _ in range(c)] for c in counts]
            materials = {"mode": "uniform", "values": values}
        else:
            values = [[one() for _ in range(c)] for c in counts]
            materials = {"mode": "per_material", "values": values}
    return {
        "background": background,
        "lights": {"lights": lights, "ambient": ambient},
        "materials": materials,
        "specular": bool(rng.random() < 0.7),
        "exposure": float(rng.uniform(0.7, 1.3)),
        "blur": float(rng.uniform(0.5, 1.0)),  # optics-like softness; also hides aliasing
        "noise": float(rng.choice([0.0, 0.01, 0.03])),
    }


def background_image(background: dict, height: int, width: int) -> np.ndarray:
    """(H, W, 3) float32 display-space RGB in [0, 1] for a ``look["background"]``."""
    c0, c1 = (np.asarray(_linear_to_srgb(c), dtype=np.float32) for c in background["colors"])
    rng = np.random.default_rng(int(background["seed"]))
    kind = background["kind"]
    if kind == "solid":
        img = np.broadcast_to(c0, (height, width, 3)).astype(np.float32)
    elif kind == "gradient":
        t = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None, None]
        img = np.broadcast_to(c0 * (1 - t) + c1 * t, (height, width, 3)).astype(np.float32)
    elif kind == "noise":
        cells = int(background["cells"])
        grid = rng.random((cells + 1, cells + 1, 1)).astype(np.float32)
        t = _upsample(grid, height, width)
        img = c0 * (1 - t) + c1 * t
    else:
        raise ValueError(f"unknown background kind {kind!r}")
    grain = float(background["grain"])
    if grain > 0:
        img = img + rng.standard_normal((height, width, 1), dtype=np.float32) * np.float32(grain)
    return np.clip(img, 0.0, 1.0)


def _linear_to_srgb(c):
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


def _upsample(grid: np.ndarray, height: int, width: int) -> np.ndarray:
    """Bilinear upsampling of a (gh, gw, C) grid to (height, width, C)."""
    gh, gw = grid.shape[:2]
    y = np.linspace(0.0, gh - 1.0, height)
    x = np.linspace(0.0, gw - 1.0, width)
    y0 = np.minimum(y.astype(int), gh - 2)
    x0 = np.minimum(x.astype(int), gw - 2)
    fy = (y - y0)[:, None, None].astype(np.float32)
    fx = (x - x0)[None, :, None].astype(np.float32)
    a = grid[y0][:, x0]
    b = grid[y0][:, x0 + 1]
    c = grid[y0 + 1][:, x0]
    d = grid[y0 + 1][:, x0 + 1]
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


def composite(rgba: np.ndarray, look: dict, noise_seed: int) -> np.ndarray:
    """The final (H, W, 3) uint8 image from a transparent-film render (H, W, 4) uint8.

    The object (straight alpha) is brightened by ``exposure`` and laid over the background; then
    the whole image is blurred by ``blur`` px and gets Gaussian sensor noise ``noise``.
    """
    h, w = rgba.shape[:2]
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    fg = np.clip(rgba[..., :3].astype(np.float32) * (float(look["exposure"]) / 255.0), 0.0, 1.0)
    img = fg * a + background_image(look["background"], h, w) * (1.0 - a)
    if look["blur"] > 0:
        img = _blur(img, float(look["blur"]))
    if look["noise"] > 0:
        rng = np.random.default_rng(int(noise_seed))
        img = img + rng.standard_normal(img.shape, dtype=np.float32) * np.float32(look["noise"])
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def _blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """Separable 3-tap Gaussian of ``sigma`` px (edge-padded)."""
    w = math.exp(-0.5 / (sigma * sigma))
    k = np.array([w, 1.0, w], dtype=np.float32) / (1.0 + 2.0 * w)
    p = np.pad(img, ((1, 1), (0, 0), (0, 0)), mode="edge")
    img = k[0] * p[:-2] + k[1] * p[1:-1] + k[2] * p[2:]
    p = np.pad(img, ((0, 0), (1, 1), (0, 0)), mode="edge")
    return k[0] * p[:, :-2] + k[1] * p[:, 1:-1] + k[2] * p[:, 2:]


# ---- masks ---------------------------------------------------------------------------------------

MASK_BACKGROUND, MASK_STATIC, MASK_MOVING = 0, 1, 2
# Samples per pixel side of the rasterized masks: a pixel shows the nearest surface of its 2 x 2
# samples, the meaning of the sampled masks before (nearest surface point in the pixel). On 200
# held-out images (`benchmarks/masks.py`) 2 x 2 agrees with those at IoU 0.996 (static) / 0.986
# (moving), the pixel centre alone at 0.991 / 0.968.
MASK_SUBSAMPLES = 2


def label_mask(prepared: PreparedObject, plan: SamplePlan, alpha: np.ndarray | None = None,
               subsamples: int = MASK_SUBSAMPLES) -> np.ndarray:
    """(R, R) uint8 labels of a sample's image: 0 background, 1 static object, 2 moving part.

    The articulated triangles are rasterized with the sample's camera and z-buffered
    (``geometry.raster``, ``subsamples`` squared samples a pixel, the nearest wins), so
    a part hidden behind the body is not labelled, nor the pixels where a distractor of the
    sample's room (``plan.clutter``) stands in front of the object. ``alpha`` (R, R)
    uint8, the render's coverage, makes the object's outline the render's: labels outside it
    are dropped and pixels inside it that no triangle centre covers (slivers thinner than a
    pixel) take the label of their neighbours.
    """
    res = int(plan.resolution)
    moving, matrix = set(plan.moving_links), plan.motion_matrix()
    rest, links, cull = prepared.mask_triangles()
    is_moving = np.isin(links, [prepared.link_index(name) for name in moving])
    tris = rest.copy()
    tris[is_moving] = rest[is_moving] @ matrix[:3, :3].T + matrix[:3, 3]
    labels = np.where(is_moving, MASK_MOVING, MASK_STATIC).astype(np.uint8)
    hiding = hiding_triangles(prepared, plan)
    if len(hiding):  # distractors in front hide the object: background in the z-buffer
        tris = np.concatenate([tris, hiding])
        labels = np.concatenate([labels, np.full(len(hiding), MASK_BACKGROUND, np.uint8)])
        cull = np.concatenate([cull, np.zeros(len(hiding), bool)])
    out, _ = rasterize_labels(tris, labels, plan.pose, res, background=MASK_BACKGROUND,
                              subsamples=subsamples, cull=cull)
    if alpha is not None:
        inside = np.asarray(alpha) > 127
        out[~inside] = MASK_BACKGROUND
        for _ in range(4):  # fill pinholes from the 4-neighbours (moving wins ties)
            hole = inside & (out == MASK_BACKGROUND)
            if not hole.any():
                break
            p = np.pad(out, 1)
            nb = np.maximum.reduce([p[:-2, 1:-1], p[2:, 1:-1], p[1:-1, :-2], p[1:-1, 2:]])
            out[hole] = nb[hole]
        out[inside & (out == MASK_BACKGROUND)] = MASK_STATIC
    return out


def hiding_triangles(prepared: PreparedObject, plan: SamplePlan) -> np.ndarray:
    """(T, 3, 3) the triangles of the sample's room that may hide some of the object (its
    distractors nearer than the object's far side and in its image box; ``clutter.occluder_triangles``)."""
    clutter = getattr(plan, "clutter", None)
    if clutter is None or not clutter.get("distractors"):
        return np.zeros((0, 3, 3))
    moved = prepared.articulated_vertices(set(plan.moving_links), plan.motion_matrix())
    return occluder_triangles(clutter, plan.pose, moved, int(plan.resolution))


def visible_share(prepared: PreparedObject, plan: SamplePlan) -> float:
    """The share of the object's pixels that its room's distractors leave visible: 1 where
    nothing stands in front, 0 for an object hidden or out of the picture. Counted at the pixel
    centres (a quarter of a mask's samples: a statistic, not a label)."""
    if not len(hiding_triangles(prepared, plan)):
        return 1.0  # nothing stands in front (the camera frames the object)
    alone = label_mask(prepared, replace(plan, clutter=None), subsamples=1)
    total = int((alone > MASK_BACKGROUND).sum())
    if not total:
        return 0.0
    return float((label_mask(prepared, plan, subsamples=1) > MASK_BACKGROUND).sum() / total)


def object_box(mask: np.ndarray):
    """``[x0, y0, x1, y1]`` pixels of the visible object in a label mask (R, R): the box of its
    labels > 0, ``x1`` / ``y1`` one past the last column / row (the ``--box`` convention of
    ``ca2t transfer``); None when no pixel shows the object."""
    on = np.asarray(mask) > MASK_BACKGROUND
    rows, cols = np.flatnonzero(on.any(1)), np.flatnonzero(on.any(0))
    if not len(rows):
        return None
    return [int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1]


# ---- one sample ----------------------------------------------------------------------------------

@dataclass
class SamplePlan:
    """Everything one image needs. ``motion`` is in the normalized frame (what the renderer applies
    to ``moving_links`` and what the ground truth says); ``joint_value`` in the joint's raw units."""

    id: str
    object: str
    category: str
    index: int
    seed: int
    link: str
    moving_links: list
    joint: str
    joint_value: float
    magnitude_share: float
    motion: MotionParams
    pose: CameraPose
    look: dict
    resolution: int
    normalization: Normalization
    clutter: dict = None  # the room (``clutter.plan_clutter``), None for the plain backgrounds

    def motion_matrix(self) -> np.ndarray:
        """(4, 4) normalized-frame transform of the moving links."""
        return self.motion.matrix()

    def ground_truth(self, render: dict) -> dict:
        """The sample JSON as a dict; ``render`` says how it was rendered (engine, samples)."""
        out = {
            "id": self.id,
            "object": self.object,
            "category": self.category,
            "index": self.index,
            "link": self.link,
            "moving_links": list(self.moving_links),
            "joint": self.joint,
            "joint_value": self.joint_value,
            "magnitude_share": self.magnitude_share,
            "pose": self.pose.to_dict(),
            "motion": self.motion.to_dict(),
            "normalization": self.normalization.to_dict(),
            "resolution": self.resolution,
            "look": self.look,
            "render": dict(render),
            "seed": self.seed,
        }
        if self.clutter is not None:
            out["clutter"] = self.clutter
        return out


def joint_pairs(prepared: PreparedObject, seed: int) -> list:
    """Every (link, joint) a sample of the swap set may show: each candidate part with every
    joint its geometry allows (``joint_options.allowed_joints``), limits drawn once per object."""
    if seed not in prepared.pairs_by_seed:
        rng = np.random.default_rng(derive_seed(seed, prepared.name, "joint_pairs"))
        prepared.pairs_by_seed[seed] = [(link, j) for link, j0 in prepared.candidates
                                        for j in allowed_joints(prepared.obj, j0, rng)]
    return list(prepared.pairs_by_seed[seed])


def plan_sample(prepared: PreparedObject, index: int, seed: int, config, resolution: int | None = None,
                all_joints: bool = False) -> SamplePlan:
    """Sample ``index`` of an object: moving part, joint value, camera and look, from
    ``sample_seed(seed, object, index)`` alone. ``config``: magnitude, camera ranges, resolution,
    ``joint_swap_share`` (the share of samples whose part gets another joint its geometry
    allows), ``clutter_share`` (the share set in a room, ``clutter.plan_clutter``, drawn from
    a seed of its own). ``all_joints``: sample ``index`` shows the ``index``-th of :func:`joint_pairs`."""
    s = sample_seed(seed, prepared.name, index)
    rng = np.random.default_rng(s)
    if all_joints:
        pairs = joint_pairs(prepared, seed)
        link, joint = pairs[index % len(pairs)]
    else:
        link, joint = prepared.candidates[int(rng.integers(len(prepared.candidates)))]
        if rng.random() < float(getattr(config, "joint_swap_share", 0.0)):
            options = allowed_joints(prepared.obj, joint, rng)
            joint = options[int(rng.integers(len(options)))]
    value, share = sample_joint_value(joint, rng, config.magnitude_range)
    norm = prepared.normalization
    motion = norm.motion_to_normalized(joint.motion(value))
    moving = prepared.obj.subtree(link)
    articulated = prepared.articulated_vertices(set(moving), motion.matrix())
    margin = float(rng.uniform(*FIT_MARGIN))
    pose = sample_camera_pose(rng, config, distance=lambda fov: fit_distance(articulated, fov, margin))
    look = plan_look(rng, prepared)
    # the room draws from its own seed: samples without one stay as they were
    room_rng = np.random.default_rng(derive_seed(s, "clutter"))
    clutter = None
    if room_rng.random() < float(getattr(config, "clutter_share", 0.0)):
        clutter = plan_clutter(room_rng, articulated, pose)
    return SamplePlan(
        id=sample_id(prepared.name, index), object=prepared.name, category=prepared.obj.category,
        index=int(index), seed=s, link=link, moving_links=moving, joint=joint.name,
        joint_value=float(value), magnitude_share=share, motion=motion, pose=pose, look=look,
        resolution=int(resolution or config.resolution), normalization=norm, clutter=clutter)


def _rounded(x):
    """Floats rounded to JSON_DECIMALS (and -0.0 to 0.0), recursively, for byte-stable JSON."""
    if isinstance(x, dict):
        return {str(k): _rounded(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_rounded(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return round(float(x), JSON_DECIMALS) + 0.0
    return x


def dumps_json(d: dict) -> str:
    """Sorted keys, fixed float rounding, one trailing newline: equal input, equal bytes."""
    return json.dumps(_rounded(d), sort_keys=True, indent=1) + "\n"


def ground_truth_json(plan: SamplePlan, render: dict, extra: dict | None = None) -> str:
    """The sample JSON; ``extra``: what only the rendered image tells (``object_box``)."""
    return dumps_json({**plan.ground_truth(render), **(extra or {})})


# ---- once per object -----------------------------------------------------------------------------

def object_points(prepared: PreparedObject, seed: int) -> dict:
    """The arrays of ``objects/<object>/points.npz`` (ARCHITECTURE.md), normalized rest state.

    ``shape_points`` (2500, 3) float32 + ``shape_labels`` (2500,) int16 link index; ``seg_points``
    (4096, 3) float32 + ``seg_labels`` (4096,) int16; ``part_points`` (L, 100, 3) float32;
    ``link_names`` (L,) str; ``link_parents`` (L,) int16, -1 for the root; ``normalization`` (4,)
    float64 center xyz, scale; ``link_areas`` (L,) float64 in normalized units squared.
    """
    obj, norm = prepared.obj, prepared.normalization
    rng = np.random.default_rng(derive_seed(seed, prepared.name, "points"))
    shape, shape_lab = sample_object(obj, SHAPE_POINTS, rng)
    seg, seg_lab = sample_object(obj, SEG_POINTS, rng)
    names = [link.name for link in obj.links]
    verts, faces, labels, off = [], [], [], 0
    for i, (link, v) in enumerate(zip(obj.links, prepared.vertices, strict=True)):
        verts.append(v)
        faces.append(np.asarray(link.mesh.faces, dtype=np.int64).reshape(-1, 3) + off)
        labels.append(np.full(len(faces[-1]), i, np.int64))
        off += len(v)
    v, f, lab = np.concatenate(verts), np.concatenate(faces), np.concatenate(labels)
    parts = sample_per_part(v, f, lab, PART_POINTS, rng)
    if len(parts) < len(names):  # trailing links without faces: the object's centroid, as for gaps
        parts = np.concatenate([parts, np.broadcast_to(v[f].reshape(-1, 3).mean(0),
                                                       (len(names) - len(parts), PART_POINTS, 3))])
    parents = [names.index(link.parent) if link.parent in names else -1 for link in obj.links]
    return {
        "shape_points": norm.apply(shape).astype(np.float32),
        "shape_labels": shape_lab.astype(np.int16),
        "seg_points": norm.apply(seg).astype(np.float32),
        "seg_labels": seg_lab.astype(np.int16),
        "part_points": np.asarray(parts, dtype=np.float32),
        "link_names": np.array(names, dtype=str),
        "link_parents": np.array(parents, dtype=np.int16),
        "normalization": np.array(list(norm.center) + [norm.scale], dtype=np.float64),
        "link_areas": np.array([link.mesh.area() * norm.scale ** 2 for link in obj.links]),
    }


def object_record(prepared: PreparedObject) -> dict:
    """``objects/<object>/object.json``: links and joints, joints in the normalized frame
    (prismatic limits in normalized units, revolute in radians)."""
    obj, norm = prepared.obj, prepared.normalization
    joints = []
    for j in obj.joints:
        m = norm.motion_to_normalized(j.motion(0.0))
        unit = norm.scale if j.type == "prismatic" else 1.0
        joints.append({"name": j.name, "type": j.type, "parent": j.parent, "child": j.child,
                       "axis": m.axis.tolist(), "origin": m.origin.tolist(),
                       "lower": float(j.lower) * unit, "upper": float(j.upper) * unit})
    return {
        "object": prepared.name,
        "category": obj.category,
        "links": [{"name": link.name, "parent": link.parent, "label": link.label} for link in obj.links],
        "joints": joints,
        "normalization": norm.to_dict(),
        "candidates": [link for link, _ in prepared.candidates],
    }


def write_object_files(out_dir, prepared: PreparedObject, seed: int) -> None:
    """Write ``objects/<object>/points.npz`` then ``object.json`` (the commit marker), atomically."""
    folder = Path(out_dir) / "objects" / prepared.name
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write(folder / "points.npz", npz_bytes(object_points(prepared, seed)))
    atomic_write(folder / "object.json", dumps_json(object_record(prepared)).encode("utf-8"))


def npz_bytes(arrays: dict) -> bytes:
    """What ``np.savez`` writes, but byte-stable: ``np.savez`` stamps each member with the current
    time, so the same arrays saved twice would differ."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        for name, value in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
            z.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)), member.getvalue())
    return buf.getvalue()


def object_files_done(out_dir, name: str) -> bool:
    folder = Path(out_dir) / "objects" / name
    return (folder / "object.json").is_file() and (folder / "points.npz").is_file()


def atomic_write(path, data: bytes) -> None:
    """Write ``data`` to a hidden temporary name next to ``path``, then rename it into place; a
    failed write (a full disk) removes the temporary (``ca2t_core.formats.outputs.atomic_write``)."""
    from ..formats.outputs import atomic_write as write
    write(path, data)


# ---- splits --------------------------------------------------------------------------------------

def finished_samples(out_dir) -> list:
    """Sorted ids whose PNG and JSON both exist in ``out_dir/samples``."""
    folder = Path(out_dir) / "samples"
    if not folder.is_dir():
        return []
    names = set(os.listdir(folder))
    return sorted(n[:-5] for n in names if n.endswith(".json") and not n.startswith(".")
                  and n[:-5] + ".png" in names)


def _held_out(items: list, seed: int, purpose: str, share: float) -> set:
    """About ``share`` of ``items`` (at least one when there are two or more), chosen by a hash of
    (seed, purpose, item): the same items for the same seed, whatever else is in the list."""
    items = sorted(set(items))
    if len(items) < 2:
        return set()
    n = max(1, int(round(share * len(items))))
    return set(sorted(items, key=lambda x: derive_seed(seed, purpose, x))[:n])


def make_splits(ids: list, seed: int, val_share: float = VAL_SHARE) -> dict:
    """``{"i_split": {"train", "val"}, "o_split": {"train", "val"}}`` over sample ``ids``.

    I-split: about ``val_share`` of the images at random. O-split: about ``val_share`` of the
    objects held out whole, so none of their images is in its train list.
    """
    ids = sorted(ids)
    i_val = _held_out(ids, seed, "i_split", val_share)
    o_val = _held_out([object_of_sample(i) for i in ids], seed, "o_split", val_share)
    return {
        "i_split": {"train": [i for i in ids if i not in i_val], "val": [i for i in ids if i in i_val]},
        "o_split": {"train": [i for i in ids if object_of_sample(i) not in o_val],
                    "val": [i for i in ids if object_of_sample(i) in o_val]},
    }


def write_splits(out_dir, seed: int) -> dict:
    """Write ``out_dir/splits.json`` from every finished sample; returns the splits."""
    splits = make_splits(finished_samples(out_dir), seed)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    atomic_write(Path(out_dir) / "splits.json", (json.dumps(splits, indent=1, sort_keys=True) + "\n").encode())
    return splits
