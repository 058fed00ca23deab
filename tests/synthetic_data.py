"""A tiny synthetic rendered dataset in the exact layout of ``ca2t render`` (docs/ARCHITECTURE.md,
Rendered dataset), for testing the model pipeline without Blender.

Objects: a box base with a door (revolute about its vertical left edge) and a drawer (prismatic
along -Y) in front. Images are not renders: a flat background whose colour encodes the azimuth
and a bright square whose size encodes the motion magnitude, so a network can learn something
from them in a few steps.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image


def box_surface(rng, lo, hi, n):
    """(n, 3) points uniform on the surface of the axis-aligned box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ext = hi - lo
    areas = np.array([ext[1] * ext[2], ext[0] * ext[2], ext[0] * ext[1]] * 2)
    face = rng.choice(6, size=n, p=areas / areas.sum())
    p = lo + rng.random((n, 3)) * ext
    axis = face % 3
    side = face >= 3
    p[np.arange(n), axis] = np.where(side, hi[axis], lo[axis])
    return p, float(areas.sum())


def object_boxes(rng):
    """Boxes (lo, hi) of base, door, drawer in the normalized frame (fits [-0.5, 0.5]^3)."""
    w = rng.uniform(0.6, 1.0)
    base = ([-w / 2, -0.3, -0.5], [w / 2, 0.3, 0.5])
    door = ([-w / 2, -0.34, 0.0], [0.0, -0.3, 0.45])
    drawer = ([0.02, -0.34, -0.45], [w / 2 - 0.02, -0.3, -0.1])
    return [base, door, drawer]


def write_object(root: Path, name: str, rng) -> dict:
    boxes = object_boxes(rng)
    names = ["base", "link_0", "link_1"]
    counts = {"shape": 2500, "seg": 4096}
    areas = [box_surface(rng, lo, hi, 1)[1] for lo, hi in boxes]
    share = np.array(areas) / sum(areas)
    arrays = {}
    for key, n in counts.items():
        per = rng.multinomial(n, share)
        pts, labels = [], []
        for li, ((lo, hi), k) in enumerate(zip(boxes, per, strict=True)):
            pts.append(box_surface(rng, lo, hi, k)[0])
            labels.append(np.full(k, li))
        arrays[f"{key}_points"] = np.concatenate(pts).astype(np.float32)
        arrays[f"{key}_labels"] = np.concatenate(labels).astype(np.int16)
    arrays["part_points"] = np.stack([box_surface(rng, lo, hi, 100)[0] for lo, hi in boxes]).astype(np.float32)
    arrays["link_names"] = np.array(names)
    arrays["link_parents"] = np.array([-1, 0, 0], dtype=np.int16)
    arrays["normalization"] = np.array([0.0, 0.0, 0.0, 1.0])
    arrays["link_areas"] = np.array(areas)
    d = root / "objects" / name
    d.mkdir(parents=True, exist_ok=True)
    np.savez(d / "points.npz", **arrays)
    (d / "object.json").write_text(json.dumps({"object": name, "category": "Box", "links": names}))
    return {"boxes": boxes}


def make_dataset(root, n_objects: int = 6, views: int = 4, resolution: int = 48, seed: int = 0,
                 val_objects: int = 2) -> Path:
    """Write a synthetic dataset to ``root``; returns ``root``."""
    root = Path(root)
    (root / "samples").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    ids_by_object = {}
    for o in range(n_objects):
        name = f"obj{o:03d}"
        info = write_object(root, name, rng)
        ids_by_object[name] = []
        for k in range(views):
            sid = f"{name}_{k:04d}"
            az, el, ip = rng.uniform(-90, 90), rng.uniform(-45, 45), rng.uniform(-20, 20)
            link = 1 + int(rng.integers(2))
            frac = rng.uniform(0.1, 1.0)
            if link == 1:
                lo, hi = info["boxes"][1]
                motion = {"type": "revolute", "axis": [0.0, 0.0, -1.0], "origin": [lo[0], -0.32, 0.0],
                          "magnitude": float(frac * np.pi / 2)}
            else:
                motion = {"type": "prismatic", "axis": [0.0, -1.0, 0.0], "origin": [0.0, 0.0, 0.0],
                          "magnitude": float(frac * 0.4)}
            img = np.zeros((resolution, resolution, 3), np.uint8)
            img[:] = (int(128 + az * 1.4), int(128 + el * 2.5), 80)
            s = int(resolution * (0.1 + 0.3 * frac))
            c = resolution // 2 if link == 1 else resolution // 4
            img[c - s // 2:c + s // 2, c - s // 2:c + s // 2] = 255
            img = np.clip(img.astype(int) + rng.integers(-10, 10, img.shape), 0, 255).astype(np.uint8)
            Image.fromarray(img).save(root / "samples" / f"{sid}.png")
            meta = {"id": sid, "object": name, "category": "Box", "link": f"link_{link - 1}",
                    "moving_links": [f"link_{link - 1}"], "joint": f"joint_{link - 1}",
                    "pose": {"azimuth": az, "elevation": el, "inplane": ip, "fov": 40.0, "distance": 2.5},
                    "motion": motion, "normalization": {"center": [0.0, 0.0, 0.0], "scale": 1.0},
                    "resolution": resolution, "seed": int(seed)}
            (root / "samples" / f"{sid}.json").write_text(json.dumps(meta))
            ids_by_object[name].append(sid)
    names = sorted(ids_by_object)
    all_ids = [i for n in names for i in ids_by_object[n]]
    o_val = [i for n in names[-val_objects:] for i in ids_by_object[n]]
    o_train = [i for i in all_ids if i not in o_val]
    i_val = all_ids[::5]
    i_train = [i for i in all_ids if i not in i_val]
    (root / "splits.json").write_text(json.dumps({"i_split": {"train": i_train, "val": i_val},
                                                  "o_split": {"train": o_train, "val": o_val}}))
    return root


# ---- a harder variant: varied cabinets, images splatted from the articulated points -----------
def _cabinet(rng):
    """Boxes and joints of a random cabinet: a base and 1-3 fronts (doors or drawers) stacked on
    its front face. Returns (boxes [(lo, hi)], joints [dict or None per box])."""
    w, d, h = rng.uniform(0.5, 1.0), rng.uniform(0.35, 0.8), 1.0
    boxes = [([-w / 2, -d / 2, -h / 2], [w / 2, d / 2, h / 2])]
    joints = [None]
    n = int(rng.integers(1, 4))
    edges = np.linspace(-h / 2 + 0.03, h / 2 - 0.03, n + 1)
    edges[1:-1] += rng.uniform(-0.3, 0.3, n - 1) * (h / n)  # uneven fronts, never overlapping
    y0 = -d / 2
    for k in range(n):
        z0, z1 = edges[k] + 0.01, edges[k + 1] - 0.01
        if rng.random() < 0.5:  # door: a thin panel hinged at its left or right edge
            boxes.append(([-w / 2 + 0.02, y0 - 0.03, z0], [w / 2 - 0.02, y0, z1]))
            if rng.random() < 0.5:
                joints.append({"type": "revolute", "axis": [0, 0, -1.0], "origin": [-w / 2 + 0.02, y0 - 0.015, 0],
                               "max": np.pi / 2})
            else:
                joints.append({"type": "revolute", "axis": [0, 0, 1.0], "origin": [w / 2 - 0.02, y0 - 0.015, 0],
                               "max": np.pi / 2})
        else:  # drawer: front panel + body inside the base, pulled along -Y
            boxes.append(([-w / 2 + 0.04, y0 - 0.03, z0], [w / 2 - 0.04, y0 + 0.7 * d, z1]))
            joints.append({"type": "prismatic", "axis": [0, -1.0, 0], "origin": [0, 0, 0], "max": 0.6 * d})
    return boxes, joints


def make_articulated_dataset(root, n_objects: int = 60, views: int = 10, resolution: int = 128,
                             seed: int = 0, val_share: float = 0.2) -> Path:
    """Like :func:`make_dataset` but the objects vary (1-3 doors/drawers on a box) and each image
    is a point-splat rendering of the articulated object (per-link colours, random background)
    from the sample's camera, so the moving part is visible in the image."""
    from ca2t_core.geometry.camera import CameraPose, fit_distance
    from ca2t_core.geometry.frame import Normalization
    from ca2t_core.geometry.motion import MotionParams, apply_motion
    root = Path(root)
    (root / "samples").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    ids_by_object = {}
    for o in range(n_objects):
        name = f"cab{o:04d}"
        boxes, joints = _cabinet(rng)
        areas = np.array([box_surface(rng, lo, hi, 1)[1] for lo, hi in boxes])

        def sample(n, boxes=boxes, areas=areas):
            per = rng.multinomial(n, areas / areas.sum())
            pts = [box_surface(rng, lo, hi, k)[0] for (lo, hi), k in zip(boxes, per, strict=True)]
            return np.concatenate(pts), np.concatenate([np.full(k, i) for i, k in enumerate(per)])

        raw_shape, shape_lab = sample(2500)
        norm = Normalization.from_points(raw_shape)
        raw_seg, seg_lab = sample(4096)
        raw_dense, dense_lab = sample(12000)
        names = ["base"] + [f"link_{i}" for i in range(len(boxes) - 1)]
        d = root / "objects" / name
        d.mkdir(parents=True, exist_ok=True)
        np.savez(d / "points.npz", shape_points=norm.apply(raw_shape).astype(np.float32),
                 shape_labels=shape_lab.astype(np.int16), seg_points=norm.apply(raw_seg).astype(np.float32),
                 seg_labels=seg_lab.astype(np.int16),
                 part_points=np.stack([norm.apply(box_surface(rng, lo, hi, 100)[0]) for lo,
                                       hi in boxes]).astype(np.float32),
                 link_names=np.array(names), link_parents=np.array([-1] + [0] * (len(boxes) - 1), dtype=np.int16),
                 normalization=np.array(list(norm.center) + [norm.scale]), link_areas=areas * norm.scale ** 2)
        dense = norm.apply(raw_dense)
        colors = rng.integers(40, 230, (len(boxes), 3))
        ids_by_object[name] = []
        for k in range(views):
            sid = f"{name}_{k:04d}"
            link = 1 + int(rng.integers(len(boxes) - 1))
            j = joints[link]
            raw_motion = MotionParams(j["type"], j["axis"], j["origin"], rng.uniform(0.1, 1.0) * j["max"])
            motion = norm.motion_to_normalized(raw_motion)
            moved = dense.copy()
            m = dense_lab == link
            moved[m] = apply_motion(dense[m], motion)
            fov = rng.uniform(20, 60)
            pose = CameraPose(rng.uniform(-90, 90), rng.uniform(-45, 45), rng.uniform(-20, 20), fov,
                              fit_distance(moved, fov))
            img = np.empty((resolution, resolution, 3), np.uint8)
            img[:] = rng.integers(0, 255, 3)
            uv, depth = pose.project(moved, resolution, resolution)
            shade = np.clip(1.2 - 0.4 * (depth - depth.min()) / max(np.ptp(depth), 1e-9), 0, 1)
            col = (colors[dense_lab] * shade[:, None]).astype(np.uint8)
            order = np.argsort(-depth)
            x, y = np.floor(uv[order, 0]).astype(int), np.floor(uv[order, 1]).astype(int)
            for dx in (0, 1):
                for dy in (0, 1):
                    ok = (x + dx >= 0) & (x + dx < resolution) & (y + dy >= 0) & (y + dy < resolution)
                    img[(y + dy)[ok], (x + dx)[ok]] = col[order][ok]
            Image.fromarray(img).save(root / "samples" / f"{sid}.png")
            meta = {"id": sid, "object": name, "category": "Cabinet", "link": names[link],
                    "moving_links": [names[link]], "joint": f"joint_{link - 1}", "pose": pose.to_dict(),
                    "motion": motion.to_dict(), "normalization": norm.to_dict(), "resolution": resolution}
            (root / "samples" / f"{sid}.json").write_text(json.dumps(meta))
            ids_by_object[name].append(sid)
    names = sorted(ids_by_object)
    n_val = max(1, int(round(val_share * len(names))))
    o_val = {i for n in names[-n_val:] for i in ids_by_object[n]}
    all_ids = [i for n in names for i in ids_by_object[n]]
    i_val = set(all_ids[::5])
    (root / "splits.json").write_text(json.dumps({
        "i_split": {"train": [i for i in all_ids if i not in i_val], "val": sorted(i_val)},
        "o_split": {"train": [i for i in all_ids if i not in o_val], "val": sorted(o_val)}}))
    return root
