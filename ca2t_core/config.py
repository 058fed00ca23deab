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

__all__ = ["Config", "PRESETS", "preset"]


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
    # Share of rendered images whose moving part gets another joint its geometry allows
    # (``joint_options``): the same mesh is seen with different joints, so only the image tells.
    # 0 by default, so a real PartNet-Mobility download or any object folder is rendered with
    # its own authored joints; the training recipe (README) passes ``--joint-swap 0.5``.
    joint_swap_share: float = 0.0
    # Share of rendered images set in a room (floor, walls, distractors; ``data/clutter.py``).
    clutter_share: float = 0.0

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
    pointnet_hidden: tuple = (64, 128, 1024)   # per-point MLP widths of the shape encoder
    joint_layers: int = 1               # FC(512, 512)-BN-ReLU layers after [h, s] (z stays 512)
    # Per-point input x of the segmentation branch. "xyz" is the paper; "fourier" adds
    # sin/cos(2^k pi x), k < fourier_frequencies (plain xyz stalled near 75% per-point accuracy).
    seg_point_encoding: str = "xyz"
    fourier_frequencies: int = 6
    # Also feed each query point the max-pooled PointNet feature of its part (the link in
    # training, the candidate part at inference) and the part's share of the shape points.
    seg_part_feature: bool = False
    # Pixel-aligned features (not in the paper): every rest-state point is projected into the
    # image encoder's feature map with the camera and read there, so the network sees where each
    # part is in the photo; auxiliary object / moving-part mask heads on that map.
    pixel_aligned: bool = False
    pixel_channels: int = 64            # channels of the aligned feature map (stride 8)
    pixel_feature: int = 128            # per-point aligned feature, max-pooled per object and part
    lambda_mask: float = 0.0            # weight of the auxiliary 2D mask losses (0 = off)
    mask_resolution: int = 32           # side of the cached ground-truth masks
    # Weight of the moving-part mask's positive pixels (a part is a small share of the image: with
    # 1 the head hedges below 0.5 everywhere).
    mask_part_pos_weight: float = 1.0
    # A stride-4 decoder on the mask heads (masks at a quarter of the input size, not an eighth:
    # render-and-compare scores hypotheses against them; with true masks it picks the moving
    # part in 95% of images, with the stride-8 heads' in 78%).
    mask_decoder: bool = False
    # Training cameras of the pixel-aligned features: the true pose plus Gaussian noise of this
    # many degrees (azimuth, elevation; half of it in-plane), and for ``camera_guess_share`` of
    # the samples the inference camera's fov (the middle of the range) and framing distance.
    camera_noise_deg: float = 8.0
    camera_guess_share: float = 0.5

    # ---- losses and optimisation (paper Sec. 3.2) --------------------------------------------
    lambda_pose: float = 2.0
    lambda_type: float = 1.0
    lambda_motion: float = 8.0
    lambda_seg: float = 1.0
    huber_delta: float = 1.0
    # Not in the paper (0 = off): a part-level term, cross-entropy over each sample's parts of
    # the mean movable logit of the part's query points, target the moving part(s). It trains
    # the decision inference makes (which part moves) rather than each point on its own.
    lambda_part_seg: float = 0.0
    # The magnitude head predicts magnitude * scale: revolute radians (~0.2-2) keep scale 1,
    # prismatic normalized units (~0.05-0.5) are scaled by 4 so their Huber loss is not tiny.
    revolute_magnitude_scale: float = 1.0
    prismatic_magnitude_scale: float = 4.0
    lr: float = 1e-3
    lr_final: float = 1e-4
    batch_size: int = 128
    epochs: int = 50
    final_epochs: int = 10              # extra epochs at lr_final
    views_per_object: int = 1           # images of one object per batch (shape encoded once)
    seed: int = 0
    log_every: int = 50                 # steps between JSONL step records
    checkpoint_minutes: float = 5.0     # atomic checkpoint at least this often (and per epoch)
    val_max_samples: int = 512          # validation samples scored after each epoch
    freqmot_clusters: int = 8           # k of the k-means behind FreqMot's "most frequent cluster"

    # ---- inference ---------------------------------------------------------------------------
    movable_threshold: float = 0.5      # a part moves when > this share of its points are movable

    preset: str = "paper"
    extra: dict = field(default_factory=dict)  # free-form knobs of experiments, logged too

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Config:
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in names}
        return cls(**kw)

    def dumps(self) -> str:
        return json.dumps(self.to_dict(), indent=1, sort_keys=True)


PRESETS = {
    # The paper's configuration (Sec. 3.2, 4.1, appendix A).
    "paper": Config(),
    # What fits 2 CPU cores (throughput in benchmarks/train_throughput.py and the README):
    # ResNet width 32 at 128 px, 1024 shape points, 4 views of an object per batch (its cloud
    # encoded once), 500 segmentation points, Fourier features + part feature for segmentation.
    "cpu": Config(resolution=128, resnet_width=32, shape_points=1024, seg_points=500,
                  pointnet_hidden=(64, 128, 512), batch_size=32, views_per_object=4,
                  seg_point_encoding="fourier", seg_part_feature=True, epochs=25,
                  final_epochs=5, preset="cpu"),
    # "cpu" with pixel-aligned features (cameras from the pose branch at inference).
    "cpu_pix": Config(resolution=128, resnet_width=32, shape_points=1024, seg_points=500,
                      pointnet_hidden=(64, 128, 512), batch_size=32, views_per_object=4,
                      seg_point_encoding="fourier", seg_part_feature=True, epochs=25,
                      final_epochs=5, pixel_aligned=True, preset="cpu_pix"),
    # "cpu_pix" with the auxiliary object / moving-part mask heads (stages 1 and 2 of the shipped model).
    "cpu_pix_mask": Config(resolution=128, resnet_width=32, shape_points=1024, seg_points=500,
                           pointnet_hidden=(64, 128, 512), batch_size=32, views_per_object=4,
                           seg_point_encoding="fourier", seg_part_feature=True, epochs=25,
                           final_epochs=5, pixel_aligned=True, lambda_mask=1.0, preset="cpu_pix_mask"),
    # "cpu_pix_mask" with the stride-4 mask decoder and the stronger mask loss (the shipped model, stage 3).
    "cpu_pix_mask4": Config(resolution=128, resnet_width=32, shape_points=1024, seg_points=500,
                            pointnet_hidden=(64, 128, 512), batch_size=32, views_per_object=4,
                            seg_point_encoding="fourier", seg_part_feature=True, epochs=25,
                            final_epochs=5, pixel_aligned=True, lambda_mask=2.0, mask_part_pos_weight=4.0,
                            mask_decoder=True, preset="cpu_pix_mask4"),
    # The same model as "cpu" but the paper's plain-xyz segmentation input (for comparison).
    "cpu_xyz": Config(resolution=128, resnet_width=32, shape_points=1024, seg_points=500,
                      pointnet_hidden=(64, 128, 512), batch_size=32, views_per_object=4,
                      epochs=25, final_epochs=5, preset="cpu_xyz"),
    # Tests: seconds per step.
    "tiny": Config(resolution=32, resnet_width=8, shape_points=128, seg_points=64, part_points=16,
                   pointnet_hidden=(16, 32, 64), pose_hidden=(64, 32, 32), seg_hidden=32,
                   image_feature=32, shape_feature=32, batch_size=8, views_per_object=2,
                   seg_point_encoding="fourier", fourier_frequencies=3, seg_part_feature=True,
                   epochs=2, final_epochs=1, log_every=2, val_max_samples=16, preset="tiny"),
}


def preset(name: str) -> Config:
    """A fresh copy of a named preset."""
    if name not in PRESETS:
        raise KeyError(f"unknown preset {name!r}; known: {', '.join(sorted(PRESETS))}")
    return Config.from_dict(PRESETS[name].to_dict())
