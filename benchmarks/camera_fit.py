"""The camera before the joint: the pose branch's guess against the multi-start silhouette fit
(``ca2t_core.refinement.camera_fit``), on a rendered set.

    .venv/bin/python benchmarks/camera_fit.py --data DIR [--images 200] [--threads 1] [--json OUT]

Per image (evenly spaced): CA2T-Net's pose branch and object-mask head (shipped weights); the fit
against that head's mask and against the true object mask (the label mask). Printed: the share
of images whose camera is within 10 / 30 degrees of the truth (``rotation_error_deg``) for the
guess, the fit's best camera, and the best of the cameras it keeps (what a critic choosing among
them could reach), and the fit's time per image.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))


def main() -> int:
    import numpy as np
    import torch

    from ca2t_core.config import Config
    from ca2t_core.data.dataset import RenderedDataset, choose, list_sample_ids, read_label_mask
    from ca2t_core.geometry.camera import CameraPose, rotation_error_deg
    from ca2t_core.model.predictor import Predictor
    from ca2t_core.refinement.camera_fit import fit_cameras
    from ca2t_core.refinement.render_compare import Targets

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True)
    p.add_argument("--images", type=int, default=200)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", default=None)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    ids = list_sample_ids(a.data)
    ids = [ids[int(k)] for k in np.linspace(0, len(ids) - 1, min(a.images, len(ids)))]
    data = RenderedDataset(a.data, Config(resolution=128), ids, progress=False)
    predictor = Predictor(refine="raw")
    cfg = predictor.config
    errors = {k: [] for k in ("guess", "fit (head mask)", "best kept (head mask)", "fit (true mask)",
                              "best kept (true mask)")}
    seconds = []
    for i in range(len(ids)):
        obj = data.objects[data.object_index[i]]
        rng = np.random.default_rng([0, i])
        sp = choose(rng, len(obj.shape_points), cfg.shape_points)
        pp = predictor.predict_points(data.image(i), obj.shape_points[sp], obj.shape_labels[sp],
                                      obj.part_points[:, :8].reshape(-1, 3),
                                      np.repeat(np.arange(len(obj.link_names)), 8))
        truth = CameraPose.from_dict(data.meta[i]["pose"])
        guess = predictor.pose_of(pp.angles)
        errors["guess"].append(rotation_error_deg(guess, truth))
        r = choose(rng, len(obj.seg_points), 4096)
        pts = obj.seg_points[r]
        labels = read_label_mask(data.root, data.ids[i])
        for name, mask in (("head mask", pp.object_mask), ("true mask", (labels > 0).astype(np.float32))):
            t = time.perf_counter()
            cams = fit_cameras(pts, Targets.from_inputs(data.image(i), mask), guess)
            if name == "head mask":
                seconds.append(time.perf_counter() - t)
            errs = [rotation_error_deg(c, truth) for c, _ in cams]
            errors[f"fit ({name})"].append(errs[0])
            errors[f"best kept ({name})"].append(min(errs))
    result = {"images": len(ids), "data": str(a.data), "seconds_per_image": float(np.median(seconds))}
    print(f"{len(ids)} images of {a.data}; the fit takes {np.median(seconds) * 1000:.0f} ms an image (median)")
    print(f"{'camera':28s} {'within 10 deg':>14s} {'within 30 deg':>14s} {'median deg':>11s}")
    for name, e in errors.items():
        e = np.asarray(e)
        print(f"{name:28s} {np.mean(e <= 10):14.1%} {np.mean(e <= 30):14.1%} {np.median(e):11.1f}")
        result[name] = {"within_10": float(np.mean(e <= 10)), "within_30": float(np.mean(e <= 30)),
                        "median_deg": float(np.median(e))}
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
