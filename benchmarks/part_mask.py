"""Moving-part masks read from the photo: the estimator (``ca2t train-mask``) against CA2T-Net's
own mask heads, on a rendered set with label masks.

    .venv/bin/python benchmarks/part_mask.py --data DIR --estimator CHECKPOINT [--images 300]
                                             [--poses CACHE.json] [--json OUT.json]

For each image (evenly spaced over the set): CA2T-Net (the shipped weights) gives its pose and
its heads' masks; the estimator draws the rest state at (a) the pose branch's camera, the one
inference has, and (b) the true camera. Printed: the mean IoU (threshold 0.5, whole image at
64 px, as ``ca2t evaluate`` scores masks) of the object and the moving part, the share of images
whose moving-part IoU is at least 0.5, and the pose branch's camera error (within 10 / 30 deg).
``--poses`` caches the network's poses and head IoUs (they do not change while the estimator
trains). ``CHECKPOINT`` may be a training checkpoint or exported weights.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))


def iou(truth, pred) -> float:
    import numpy as np
    union = np.logical_or(truth, pred).sum()
    return float(np.logical_and(truth, pred).sum() / union) if union else 1.0


def network_outputs(data, idx, threads: int) -> list:
    """Per image: the pose branch's angles and the heads' object / part IoU at 64 px."""
    import numpy as np
    import torch

    from ca2t_core.data.dataset import choose, read_label_mask
    from ca2t_core.model.predictor import Predictor
    from ca2t_core.refinement.render_compare import downsample
    torch.set_num_threads(threads)
    predictor = Predictor(refine="raw")
    cfg = predictor.config
    out = []
    for i in idx:
        obj = data.objects[data.object_index[i]]
        rng = np.random.default_rng([0, i])
        sp = choose(rng, len(obj.shape_points), cfg.shape_points)
        pp = predictor.predict_points(data.image(i), obj.shape_points[sp], obj.shape_labels[sp],
                                      obj.part_points[:, :8].reshape(-1, 3),
                                      np.repeat(np.arange(len(obj.link_names)), 8))
        labels = read_label_mask(data.root, data.ids[i])
        row = {"id": data.ids[i], "angles": [float(a) for a in pp.angles]}
        if pp.part_mask is not None:
            for key, truth, pred in (("object", labels > 0, pp.object_mask), ("moving", labels == 2, pp.part_mask)):
                row[f"head_{key}_iou"] = iou(downsample(truth.astype(np.float32), 64) >= 0.5,
                                             downsample(pred, 64) >= 0.5)
        out.append(row)
    return out


def main() -> int:
    import numpy as np
    import torch

    from ca2t_core.config import Config
    from ca2t_core.data.dataset import RenderedDataset, list_sample_ids, read_label_mask
    from ca2t_core.geometry.camera import UNIT_BOX_RADIUS, CameraPose, fit_distance, rotation_error_deg
    from ca2t_core.model.part_mask import MaskNetConfig, PartMaskEstimator, build_mask_net
    from ca2t_core.model.part_mask_train import MaskSampler
    from ca2t_core.refinement.render_compare import downsample

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True)
    p.add_argument("--estimator", required=True)
    p.add_argument("--images", type=int, default=300)
    p.add_argument("--poses", default=None, help="cache of the network's poses and head IoUs (JSON)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", default=None)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    ids = list_sample_ids(a.data)
    ids = [ids[int(k)] for k in np.linspace(0, len(ids) - 1, min(a.images, len(ids)))]
    data = RenderedDataset(a.data, Config(resolution=128, mask_resolution=128, lambda_mask=1.0), ids, progress=False)
    cache = Path(a.poses) if a.poses else None
    net = json.loads(cache.read_text()) if cache and cache.is_file() else None
    if net is None or [r["id"] for r in net] != ids:
        t = time.perf_counter()
        net = network_outputs(data, range(len(ids)), a.threads)
        print(f"network poses of {len(ids)} images in {time.perf_counter() - t:.0f} s")
        if cache:
            cache.write_text(json.dumps(net))
    ck = torch.load(a.estimator, map_location="cpu", weights_only=True)
    if "optimizer" in ck:          # a training checkpoint
        model = build_mask_net(MaskNetConfig.from_dict(ck["config"]))
        model.load_state_dict(ck["model"])
        estimator = PartMaskEstimator(model, MaskNetConfig.from_dict(ck["config"]))
    else:
        estimator = PartMaskEstimator.load(a.estimator)
    sampler = MaskSampler(data, estimator.config.size)
    fov = 40.0
    rows = {"predicted camera": [], "true camera": []}
    cam_err = []
    for i, r in enumerate(net):
        truth_pose = CameraPose.from_dict(data.meta[i]["pose"])
        guess = CameraPose(*r["angles"], fov, fit_distance(UNIT_BOX_RADIUS, fov))
        cam_err.append(rotation_error_deg(guess, truth_pose))
        labels = read_label_mask(data.root, data.ids[i])
        truth = {"object": downsample((labels > 0).astype(np.float32), 64) >= 0.5,
                 "moving": downsample((labels == 2).astype(np.float32), 64) >= 0.5}
        pts, lab = sampler.points[int(data.object_index[i])]
        for name, pose in (("predicted camera", guess), ("true camera", truth_pose)):
            maps = estimator.estimate(data.image(i), pts, lab, pose, size=128)
            rows[name].append({k: iou(truth[k], downsample(maps.channel(k), 64) >= 0.5) for k in truth})
    cam_err = np.asarray(cam_err)
    print(f"{len(ids)} images of {a.data}; pose branch within 10 deg: {np.mean(cam_err <= 10):.1%}, "
          f"within 30 deg: {np.mean(cam_err <= 30):.1%}")
    print(f"{'masks':40s} {'object IoU':>10s} {'moving IoU':>10s} {'moving >= 0.5':>14s}")
    result = {"images": len(ids), "data": str(a.data), "estimator": str(a.estimator),
              "camera_within_10": float(np.mean(cam_err <= 10)), "camera_within_30": float(np.mean(cam_err <= 30))}
    if "head_moving_iou" in net[0]:
        o = np.array([r["head_object_iou"] for r in net])
        m = np.array([r["head_moving_iou"] for r in net])
        print(f"{'CA2T-Net mask heads':40s} {o.mean():10.3f} {m.mean():10.3f} {np.mean(m >= 0.5):14.1%}")
        result["heads"] = {"object_iou": float(o.mean()), "moving_iou": float(m.mean())}
    for name, rs in rows.items():
        o = np.array([r["object"] for r in rs])
        m = np.array([r["moving"] for r in rs])
        print(f"{'estimator at the ' + name:40s} {o.mean():10.3f} {m.mean():10.3f} {np.mean(m >= 0.5):14.1%}")
        result[name.replace(" ", "_")] = {"object_iou": float(o.mean()), "moving_iou": float(m.mean())}
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
