"""Training throughput (samples/s: forward + backward + Adam step) of CA2T-Net per preset.

    .venv/bin/python benchmarks/train_throughput.py [--presets cpu,cpu_xyz,paper] [--steps 5]
        [--set key=value ...] [--threads N]

Random inputs of each preset's sizes (batch, resolution, shape/segmentation points, views per
object); the data loader is not included (``ca2t train`` prints its share separately).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np
import torch

from ca2t_core.config import preset
from ca2t_core.model.losses import ca2t_loss
from ca2t_core.model.network import CA2TNet
from ca2t_core.model.train import apply_overrides


def random_batch(cfg, rng):
    k = max(1, cfg.views_per_object)
    groups = max(2, cfg.batch_size // k)
    b = groups * k
    n_parts = 4
    def t(a):
        return torch.from_numpy(np.asarray(a))
    return {
        "images": torch.rand(b, 3, cfg.resolution, cfg.resolution),
        "shape_points": t(rng.uniform(-0.5, 0.5, (groups, cfg.shape_points, 3)).astype(np.float32)),
        "shape_labels": t(rng.integers(0, n_parts, (groups, cfg.shape_points))),
        "image_object": t(np.repeat(np.arange(groups), k)),
        "query_points": t(rng.uniform(-0.5, 0.5, (b, cfg.seg_points, 3)).astype(np.float32)),
        "query_labels": t(rng.integers(0, n_parts, (b, cfg.seg_points))),
        "seg": t(rng.integers(0, 2, (b, cfg.seg_points))),
        "pose_bins": t(np.stack([rng.integers(0, n, b) for n in (cfg.azimuth_bins, cfg.elevation_bins,
                                                                 cfg.inplane_bins)], 1)),
        "pose_offsets": t(rng.uniform(-0.5, 0.5, (b, 3)).astype(np.float32)),
        "motion_type": t(rng.integers(0, 2, b)),
        "axis": t(rng.normal(size=(b, 3)).astype(np.float32)),
        "origin": t(rng.uniform(-0.5, 0.5, (b, 3)).astype(np.float32)),
        "magnitude": t(rng.uniform(0, 1.5, b).astype(np.float32)),
    }


def throughput(cfg, steps: int) -> float:
    torch.manual_seed(0)
    model = CA2TNet(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    batch = random_batch(cfg, np.random.default_rng(0))
    n = len(batch["images"])

    def step():
        out = model(batch["images"], batch["shape_points"], batch["shape_labels"], batch["image_object"],
                    batch["query_points"], batch["query_labels"])
        loss, _ = ca2t_loss(out, batch, cfg)
        opt.zero_grad()
        loss.backward()
        opt.step()

    step()  # warm-up
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return steps * n / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="cpu,cpu_xyz")
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    for name in args.presets.split(","):
        cfg = apply_overrides(preset(name), args.set)
        sps = throughput(cfg, args.steps)
        n_params = sum(p.numel() for p in CA2TNet(cfg).parameters()) / 1e6
        print(f"{name:10s} {cfg.resolution:4d} px  width {cfg.resnet_width:3d}  batch {cfg.batch_size:4d}  "
              f"shape {cfg.shape_points:5d}  seg {cfg.seg_points:5d}  views/object {cfg.views_per_object}  "
              f"{n_params:6.2f} M params  {sps:7.1f} samples/s")


if __name__ == "__main__":
    main()
