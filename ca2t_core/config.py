"""The one source of truth for every size, bin count, range and loss weight.

`Config` is printed at the start of the training log and stored in each checkpoint; the renderer,
the pose-bin code, the model, training, baselines and evaluation all read it. Presets are named
configurations: ``paper`` is the paper's own (224 px, full ResNet-18 width, batch 128, 50 + 10
epochs); the others fit a 2-core CPU machine.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field


@dataclass
class Config:
    # ---- data (paper Sec. 4.1) ---------------------------------------------------------------
    resolution: int = 224               # image side in pixels fed to the network
    shape_points: int = 2500            # points of the rest-state cloud for the shape encoder
    seg_points: int = 1000              # points per sample for the segmentation loss (M)
    part_points: int = 100              # points per candidate part at inference
    azimuth_range: tuple = (-90.0, 90.0)     # degrees
    elevation_range: tuple = (-45.0, 45.0)   # degrees
    inplane_range: tuple = (-20.0, 20.0)     # degrees
    fov_range: tuple = (20.0, 60.0)          # vertical field of view, degrees
    magnitude_range: tuple = (0.1, 1.0)      # share of a joint's range sampled (skip near-closed)
    min_part_area: float = 0.05              # moving part >= 5% of the surface area (paper filter)

    # ---- pose bins (paper Sec. 3.1, after PoseFromShape) -------------------------------------
    azimuth_bins: int = 24              # over the full circle
    elevation_bins: int = 12            # over the half circle [-90, 90]
    inplane_bins: int = 24              # over the full circle

    # ---- architecture (paper appendix A) -----------------------------------------------------
    resnet_width: int = 64              # channels of ResNet-18's first stage (64 in the paper)
    image_feature: int = 256            # h
    shape_feature: int = 256            # s
    pose_hidden: tuple = (800, 400, 200)
    seg_hidden: int = 256

    # ---- losses and optimisation (paper Sec. 3.2) --------------------------------------------
    lambda_pose: float = 2.0
    lambda_type: float = 1.0
    lambda_motion: float = 8.0
    lambda_seg: float = 1.0
    lr: float = 1e-3
    lr_final: float = 1e-4
    batch_size: int = 128
    epochs: int = 50
    final_epochs: int = 10              # extra epochs at lr_final
    views_per_object: int = 1           # images of one object per batch (shape encoded once)

    # ---- inference ---------------------------------------------------------------------------
    movable_threshold: float = 0.5      # a part moves when > this share of its points are movable

    preset: str = "paper"
    extra: dict = field(default_factory=dict)  # free-form knobs of experiments, logged too

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Config":
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in names}
        return cls(**kw)

    def dumps(self) -> str:
        return json.dumps(self.to_dict(), indent=1, sort_keys=True)


PRESETS = {
    "paper": Config(),
}


def preset(name: str) -> Config:
    """A fresh copy of a named preset."""
    if name not in PRESETS:
        raise KeyError(f"unknown preset {name!r}; known: {', '.join(sorted(PRESETS))}")
    return Config.from_dict(PRESETS[name].to_dict())
