"""Latency of one CA2T-Net prediction on this CPU: image + mesh with 20 candidate parts.

    .venv/bin/python benchmarks/predict.py [--checkpoint PATH] [--repeats 20] [--threads N]
    .venv/bin/python benchmarks/predict.py --untrained-preset cpu    (no weights needed)

Prints the cold time (importing the predictor and loading the weights) and the warm latency
(median of ``--repeats`` calls of ``Predictor.predict`` after two warm-up calls). The goal is
under 100 ms warm.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

T_START = time.perf_counter()
sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))


def boxes_mesh(n_parts: int = 20):
    """A cabinet-like mesh: one body and n_parts - 1 separate front panels (12 triangles each)."""
    import numpy as np
    def box(lo, hi):
        v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
        return v, f
    parts = [box([-0.5, -0.3, -0.5], [0.5, 0.3, 0.5])]
    for i in range(n_parts - 1):
        r, c = divmod(i, 4)
        parts.append(box([-0.5 + c * 0.25, -0.34, -0.5 + r * 0.2], [-0.27 + c * 0.25, -0.3, -0.32 + r * 0.2]))
    v, f, labels, off = [], [], [], 0
    for j, (pv, pf) in enumerate(parts):
        v.append(pv)
        f.append(pf + off)
        labels.append(np.full(len(pf), j))
        off += len(pv)
    return np.concatenate(v), np.concatenate(f), np.concatenate(labels)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=None, help="weights (default: the shipped weights)")
    ap.add_argument("--untrained-preset", default=None, help="time a freshly initialised model of this preset")
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--pseudo-parts", action="store_true",
                    help="let the predictor find the parts (connected components)")
    args = ap.parse_args()
    import numpy as np
    import torch
    if args.threads:
        torch.set_num_threads(args.threads)
    checkpoint = args.checkpoint
    tmp = tempfile.TemporaryDirectory()
    made = 0.0
    if args.untrained_preset:
        t = time.perf_counter()
        from ca2t_core.config import preset
        from ca2t_core.model.network import CA2TNet
        cfg = preset(args.untrained_preset)
        checkpoint = os.path.join(tmp.name, "untrained.pt")
        state = {k: (v.half() if v.is_floating_point() else v) for k, v in CA2TNet(cfg).state_dict().items()}
        torch.save({"config": cfg.to_dict(), "model": state, "baselines": None}, checkpoint)
        made = time.perf_counter() - t
    from ca2t_core.model.predictor import Predictor
    predictor = Predictor(checkpoint)
    cold = time.perf_counter() - T_START - made   # python start excluded; imports + load included
    v, f, labels = boxes_mesh(20)
    image = np.random.default_rng(0).integers(0, 255, (224, 224, 3), dtype=np.uint8)
    parts = None if args.pseudo_parts else labels
    for _ in range(2):
        predictor.predict(image, v, f, face_parts=parts)
    times = []
    for i in range(args.repeats):
        t = time.perf_counter()
        predictor.predict(image, v, f, face_parts=parts, seed=i)
        times.append(time.perf_counter() - t)
    cfg = predictor.config
    print(f"weights: {predictor.path} (preset {cfg.preset}, {cfg.resolution} px, width {cfg.resnet_width}); "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"cold (import + load weights): {cold * 1000:.0f} ms")
    tmp.cleanup()
    print(f"warm, 20 candidate parts x {predictor.points_per_part} points: median {np.median(times) * 1000:.1f} ms, "
          f"min {np.min(times) * 1000:.1f} ms over {args.repeats} calls (goal < 100 ms)")
    print(f"warm / goal: {np.median(times) * 1000 / 100.0:.2f}")


if __name__ == "__main__":
    main()
