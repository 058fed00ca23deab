"""CA2T-Net (paper Sec. 3.1 and appendix A).

Image I -> ResNet-18 -> h (256); shape cloud S -> PointNet (no input/feature transforms) -> s
(256); z = joint([h, s]) in R^512. Three branches read z:

- ``PoseBranch``: f_compress = FC(512,800)-BN-ReLU-FC(800,400)-BN-FC(400,200)-BN-ReLU, then six
  linear readouts: azimuth / elevation / in-plane bin logits (24/12/24) and one in-bin offset per
  bin (PoseFromShape; the offset of the true bin is trained, the predicted bin's is read).
- ``MotionBranch``: FC(512,2) type, FC(512,3) axis, FC(512,3) origin, FC(512,1) magnitude; the
  magnitude goes through softplus so it is non-negative (canonical sign) by construction.
- ``SegmentationBranch``: g_compress = FC(512+d,256)-BN-ReLU-FC(256,256)-BN-ReLU,
  g_seg = FC(512+d+256,256)-BN-ReLU-FC(256,256)-BN-ReLU-FC(256,2),
  p = g_seg([g_compress([z, x]), z, x]) per query point, d the size of the point input (3 for
  plain xyz as in the paper). A first layer on a concatenation with z is computed as a
  per-sample term W_z z plus a per-point term W_x x: the same function, far less work.

Sizes come from ``Config``. Batches may hold several views of one object: ``image_object`` maps
each image to its row of ``shape_points`` so each cloud is encoded once.
"""
from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ..geometry.motion import MOTION_TYPES
from ..geometry.pose_bins import decode_poses

__all__ = ["BasicBlock", "CA2TNet", "Encoding", "INFERENCE_MARGIN", "MASK_DECODER_WIDTH", "MotionBranch",
           "PixelAligned", "PointNetEncoder", "PoseBranch", "ResNet18", "SegmentationBranch", "SplitLinear",
           "camera_matrices", "decode", "fourier_features", "images_to_tensor", "part_pooled_features",
           "project_points", "sample_map"]

# Inference cameras stand back this factor beyond the tight fit of the rest state (the middle of
# the renderer's framing margins, ``render_plan.FIT_MARGIN``).
INFERENCE_MARGIN = 1.12


# ---- image encoder: ResNet-18 ----------------------------------------------------------------
class BasicBlock(nn.Module):
    """Two 3x3 convolutions with a residual connection (ResNet-18/34 block)."""

    def __init__(self, cin: int, cout: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        nn.init.zeros_(self.bn2.weight)  # each block starts as the identity: trains from scratch
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False),
                                            nn.BatchNorm2d(cout))

    def forward(self, x):
        identity = x if self.downsample is None else self.downsample(x)
        out = F.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return F.relu(out + identity)


class ResNet18(nn.Module):
    """ResNet-18 with stage widths (w, 2w, 4w, 8w), w = ``width`` (64 in the paper), trained
    from scratch. (B, 3, H, W) float in [0, 1] -> h (B, out_features)."""

    def __init__(self, width: int = 64, out_features: int = 256):
        super().__init__()
        w = int(width)
        self.stem = nn.Sequential(nn.Conv2d(3, w, 7, 2, 3, bias=False), nn.BatchNorm2d(w),
                                  nn.ReLU(inplace=True), nn.MaxPool2d(3, 2, 1))
        stages, cin = [], w
        for i, cout in enumerate((w, 2 * w, 4 * w, 8 * w)):
            stride = 1 if i == 0 else 2
            stages.append(nn.Sequential(BasicBlock(cin, cout, stride), BasicBlock(cout, cout)))
            cin = cout
        self.stages = nn.Sequential(*stages)
        self.fc = nn.Linear(cin, out_features)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, images, maps: bool = False):
        """h (B, out_features); with ``maps`` also the stage-1, stage-2 and stage-3 feature maps
        (strides 4, 8 and 16: the pixel-aligned features read the last two, the mask decoder the
        first)."""
        x = self.stem((images - 0.5) / 0.25)  # [0, 1] -> roughly zero mean, unit spread
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        h = self.fc(torch.flatten(F.adaptive_avg_pool2d(x, 1), 1))
        return (h, feats[0], feats[1], feats[2]) if maps else h


# ---- shape encoder: PointNet without transforms ---------------------------------------------
class PointNetEncoder(nn.Module):
    """Shared per-point MLP 3 -> hidden[0] -> ... -> hidden[-1] (1x1 convolutions, BN, ReLU),
    max pool over points, FC(hidden[-1], 512)-BN-ReLU-FC(512, out). No input or feature
    transforms (pose invariance, paper Sec. 3.1).

    (O, N, 3) -> s (O, out) and the per-point features of the second-last layer
    (O, N, hidden[-2]) (local features, kept small for part pooling)."""

    def __init__(self, hidden=(64, 128, 1024), out_features: int = 256):
        super().__init__()
        layers, cin = [], 3
        for c in hidden:
            layers.append(nn.Sequential(nn.Conv1d(cin, c, 1, bias=False), nn.BatchNorm1d(c),
                                        nn.ReLU(inplace=True)))
            cin = c
        self.local_mlp = nn.Sequential(*layers[:-1])
        self.global_mlp = layers[-1]
        self.point_features = hidden[-2] if len(hidden) > 1 else 3
        self.head = nn.Sequential(nn.Linear(cin, 512), nn.BatchNorm1d(512), nn.ReLU(inplace=True),
                                  nn.Linear(512, out_features))

    def forward(self, points):
        local = self.local_mlp(points.transpose(1, 2))     # (O, C_local, N)
        s = self.head(self.global_mlp(local).max(dim=2).values)
        return s, local.transpose(1, 2)


# ---- branches --------------------------------------------------------------------------------
def _bn_points(bn: nn.BatchNorm1d, x):
    """BatchNorm1d over every point of (B, M, C)."""
    b, m, c = x.shape
    return bn(x.reshape(b * m, c)).reshape(b, m, c)


class PoseBranch(nn.Module):
    """f_compress(z) then bin logits and per-bin offsets for azimuth, elevation, in-plane."""

    def __init__(self, z_dim: int, hidden=(800, 400, 200), bins=(24, 12, 24)):
        super().__init__()
        h1, h2, h3 = hidden
        self.f_compress = nn.Sequential(
            nn.Linear(z_dim, h1), nn.BatchNorm1d(h1), nn.ReLU(inplace=True),
            nn.Linear(h1, h2), nn.BatchNorm1d(h2),
            nn.Linear(h2, h3), nn.BatchNorm1d(h3), nn.ReLU(inplace=True))
        self.bin_readouts = nn.ModuleList(nn.Linear(h3, n) for n in bins)
        self.offset_readouts = nn.ModuleList(nn.Linear(h3, n) for n in bins)

    def forward(self, z):
        c = self.f_compress(z)
        return ([r(c) for r in self.bin_readouts], [r(c) for r in self.offset_readouts])


class MotionBranch(nn.Module):
    """Linear readouts of z: type logits (B, 2), axis (B, 3), origin (B, 3), magnitude (B,) >= 0
    (softplus; in the scaled units of the config's magnitude scales)."""

    def __init__(self, z_dim: int):
        super().__init__()
        self.motion_type = nn.Linear(z_dim, 2)
        self.axis = nn.Linear(z_dim, 3)
        self.origin = nn.Linear(z_dim, 3)
        self.magnitude = nn.Linear(z_dim, 1)

    def forward(self, z):
        return (self.motion_type(z), self.axis(z), self.origin(z),
                F.softplus(self.magnitude(z)).squeeze(1))


class SplitLinear(nn.Module):
    """Linear layer on [per-sample u (B, U), per-point v (B, M, V)] computed as W_u u + W_v v:
    the same as concatenating u to every point, without repeating u M times."""

    def __init__(self, u_dim: int, v_dim: int, out: int):
        super().__init__()
        self.u = nn.Linear(u_dim, out)
        self.v = nn.Linear(v_dim, out, bias=False)

    def forward(self, u, v):
        return self.u(u)[:, None, :] + self.v(v)


class SegmentationBranch(nn.Module):
    """Movable / static logits (B, M, 2) per query point from z (B, Z) and the point input
    x (B, M, D) (xyz or its Fourier encoding). With ``part_dim`` > 0 each point also gets its
    part's feature (B, P, part_dim), indexed by the point's part label (B, M); that input is
    part of x in the concatenation, its product with the weights is computed once per part."""

    def __init__(self, z_dim: int, x_dim: int, hidden: int = 256, part_dim: int = 0):
        super().__init__()
        # g_compress = FC(z + x, 256)-BN-ReLU-FC(256, 256)-BN-ReLU
        self.compress1 = SplitLinear(z_dim, x_dim, hidden)
        self.compress_bn1 = nn.BatchNorm1d(hidden)
        self.compress2 = nn.Linear(hidden, hidden)
        self.compress_bn2 = nn.BatchNorm1d(hidden)
        # g_seg = FC(z + x + 256, 256)-BN-ReLU-FC(256, 256)-BN-ReLU-FC(256, 2)
        self.seg1 = SplitLinear(z_dim, x_dim + hidden, hidden)
        self.seg_bn1 = nn.BatchNorm1d(hidden)
        self.seg2 = nn.Linear(hidden, hidden)
        self.seg_bn2 = nn.BatchNorm1d(hidden)
        self.seg3 = nn.Linear(hidden, 2)
        self.part_dim = int(part_dim)
        if self.part_dim:
            self.compress1_part = nn.Linear(self.part_dim, hidden, bias=False)
            self.seg1_part = nn.Linear(self.part_dim, hidden, bias=False)

    def forward(self, z, x, part=None, labels=None, extra=None):
        """``extra`` (B, M, hidden): a further per-point term of the first layer (the
        pixel-aligned features), added before its batch norm."""
        a = self.compress1(z, x)
        if self.part_dim:
            idx = labels[..., None].expand(-1, -1, a.shape[2])
            a = a + torch.gather(self.compress1_part(part), 1, idx)
        if extra is not None:
            a = a + extra
        c = F.relu(_bn_points(self.compress_bn1, a))
        c = F.relu(_bn_points(self.compress_bn2, self.compress2(c)))
        a = self.seg1(z, torch.cat([c, x], dim=2))
        if self.part_dim:
            a = a + torch.gather(self.seg1_part(part), 1, idx)
        p = F.relu(_bn_points(self.seg_bn1, a))
        p = F.relu(_bn_points(self.seg_bn2, self.seg2(p)))
        return self.seg3(p)


def fourier_features(x, frequencies: int):
    """[x, sin(2^k pi x), cos(2^k pi x)] for k < frequencies: (..., 3) -> (..., 3 + 6 k).
    Normalized coordinates lie in [-0.5, 0.5], so k = 0 is one period over the object."""
    if frequencies <= 0:
        return x
    scales = (2.0 ** torch.arange(frequencies, device=x.device, dtype=x.dtype)) * math.pi
    a = x[..., None, :] * scales[:, None]                    # (..., K, 3)
    enc = torch.cat([torch.sin(a), torch.cos(a)], dim=-2).flatten(-2)
    return torch.cat([x, enc], dim=-1)


def part_pooled_features(point_features, labels, n_parts: int):
    """Max-pool per-point features (O, N, C) >= 0 over each part label (O, N) in [0, n_parts);
    returns (O, n_parts, C + 1): the pooled feature and the part's share of the points."""
    o, n, c = point_features.shape
    idx = labels.clamp(0, n_parts - 1)
    pooled = point_features.new_zeros(o, n_parts, c)
    pooled = pooled.scatter_reduce(1, idx[..., None].expand(o, n, c), point_features, "amax",
                                   include_self=True)
    share = F.one_hot(idx, n_parts).to(point_features.dtype).mean(dim=1)  # (O, P)
    return torch.cat([pooled, share[..., None]], dim=2)


# ---- pixel-aligned features: where each rest-state point is in the photo ----------------------
def camera_matrices(angles, fov, distance):
    """(B, 3, 4) projections of normalized object points to grid_sample coordinates.

    ``angles`` (B, 3) degrees az/el/in-plane, ``fov`` (B,) vertical degrees, ``distance`` (B,)
    normalized units, as in ``ca2t_core.geometry.camera.CameraPose`` (same rotation, same in-plane sign).
    ``P @ [x, 1]`` = (gx w, gy w, w): gx, gy in [-1, 1] (x right, y down, the image corners at
    +-1: ``align_corners=False``), w the depth in front of the camera.
    """
    a = torch.deg2rad(angles.double())
    az, el, ip = a[:, 0], a[:, 1], a[:, 2]
    ca, sa, ce, se = torch.cos(az), torch.sin(az), torch.cos(el), torch.sin(el)
    zc = torch.stack([sa * ce, -ca * ce, se], 1)
    xc = torch.stack([ca, sa, torch.zeros_like(az)], 1)
    yc = torch.cross(zc, xc, dim=1)
    c, s_ = torch.cos(ip)[:, None], torch.sin(ip)[:, None]
    xr, yr = c * xc - s_ * yc, s_ * xc + c * yc
    loc = distance.double()[:, None] * zc
    rot_t = torch.stack([xr, yr, zc], 1)                       # rows: camera axes in world
    trans = -(rot_t @ loc[:, :, None])                         # (B, 3, 1)
    view = torch.cat([rot_t, trans], 2)                        # (B, 3, 4) world -> camera
    f = 1.0 / torch.tan(torch.deg2rad(fov.double()) / 2.0)
    scale = torch.stack([f, -f, -torch.ones_like(f)], 1)[:, :, None]
    return (view * scale).float()


def project_points(cameras, points):
    """(B, 3, 4) cameras, (B, N, 3) points -> grid coordinates (B, N, 2) and depth (B, N)."""
    p = points @ cameras[:, :, :3].transpose(1, 2) + cameras[:, None, :, 3]
    w = p[..., 2]
    g = p[..., :2] / w.clamp(min=1e-3)[..., None]
    return g.clamp(-2.0, 2.0), w


def sample_map(feature_map, grid):
    """(B, C, H, W) map sampled bilinearly at (B, N, 2) grid coordinates -> (B, N, C); zero
    outside the image."""
    out = F.grid_sample(feature_map, grid[:, :, None, :], mode="bilinear", padding_mode="zeros",
                        align_corners=False)
    return out[..., 0].transpose(1, 2)


MASK_DECODER_WIDTH = 32   # hidden channels of the stride-4 mask decoder


class PixelAligned(nn.Module):
    """Reads the photo where each rest-state point projects (not in the paper).

    The image encoder's stride-8 map and the upsampled stride-16 map become a ``channels`` map;
    every shape point is projected with the camera (at training the true one with noise, at
    inference the pose branch's), the map is sampled there, and together with the point's local
    PointNet feature and its relative depth goes through a shared MLP. Max pooling gives one
    vector for the object (``a``) and one per part (what the photo shows where the part is at
    rest: the open door's empty opening, the slid drawer's front). ``mask_head`` predicts the
    object and moving-part masks on the map (auxiliary losses; used by render-and-compare); with
    ``c1`` (the stride-4 stage's width) a decoder adds stride-4 detail to them (:meth:`masks`).
    """

    def __init__(self, c2: int, c3: int, point_dim: int, channels: int, out_features: int, c1: int = 0):
        super().__init__()
        self.reduce = nn.Sequential(nn.Conv2d(c2 + c3, channels, 1, bias=False), nn.BatchNorm2d(channels),
                                    nn.ReLU(inplace=True))
        self.mlp = nn.Sequential(nn.Conv1d(channels + point_dim + 1, out_features, 1, bias=False),
                                 nn.BatchNorm1d(out_features), nn.ReLU(inplace=True),
                                 nn.Conv1d(out_features, out_features, 1, bias=False),
                                 nn.BatchNorm1d(out_features), nn.ReLU(inplace=True))
        self.mask_head = nn.Conv2d(channels, 2, 1)
        self.channels = channels
        self.mask_decoder = None
        if c1:
            # The stride-8 masks upsampled plus a correction read from the stride-4 map: the last
            # layer starts at zero, so weights without the decoder start as they were.
            self.mask_decoder = nn.Sequential(nn.Conv2d(channels + c1, MASK_DECODER_WIDTH, 3, padding=1, bias=False),
                                              nn.BatchNorm2d(MASK_DECODER_WIDTH), nn.ReLU(inplace=True),
                                              nn.Conv2d(MASK_DECODER_WIDTH, 2, 1))
            nn.init.zeros_(self.mask_decoder[-1].weight)
            nn.init.zeros_(self.mask_decoder[-1].bias)

    def masks(self, fmap, f1=None):
        """(B, 2, h, w) object / moving-part mask logits: on the stride-8 map, or with the decoder
        at the stride-4 map's size."""
        coarse = self.mask_head(fmap)
        if self.mask_decoder is None or f1 is None:
            return coarse
        size = f1.shape[-2:]
        up = F.interpolate(fmap, size=size, mode="bilinear", align_corners=False)
        return (F.interpolate(coarse, size=size, mode="bilinear", align_corners=False)
                + self.mask_decoder(torch.cat([up, f1], 1)))

    def feature_map(self, f2, f3):
        f3 = F.interpolate(f3, size=f2.shape[-2:], mode="bilinear", align_corners=False)
        return self.reduce(torch.cat([f2, f3], 1))

    def forward(self, fmap, cameras, points, point_features):
        """fmap (B, C, h, w); cameras (B, 3, 4); points (B, N, 3); point_features (B, N, D)
        -> per-point aligned features (B, N, out)."""
        grid, depth = project_points(cameras, points)
        pix = sample_map(fmap, grid)
        rel = (depth - depth.mean(1, keepdim=True))[..., None]
        x = torch.cat([pix, point_features, rel], 2).transpose(1, 2)
        return self.mlp(x).transpose(1, 2)


class Encoding:
    """What :meth:`CA2TNet.encode` gives the branches: ``z`` (B, Z) for motion and segmentation,
    ``z_pose`` (B, Z) for the pose branch (the same tensor without pixel alignment), and with
    pixel alignment the feature map, the cameras used and the mask logits (B, 2, h, w)."""

    def __init__(self, z, z_pose=None, fmap=None, cameras=None, masks=None, pose=None):
        self.z, self.z_pose = z, (z if z_pose is None else z_pose)
        self.fmap, self.cameras, self.masks = fmap, cameras, masks
        self.pose = pose   # the pose branch's (bins, offsets) where the cameras came from it


# ---- the whole network -----------------------------------------------------------------------
class CA2TNet(nn.Module):
    """CA2T-Net; every size from ``config`` (see :class:`ca2t_core.config.Config`)."""

    def __init__(self, config):
        super().__init__()
        self.config = config
        self.image_encoder = ResNet18(config.resnet_width, config.image_feature)
        self.shape_encoder = PointNetEncoder(tuple(config.pointnet_hidden), config.shape_feature)
        z_dim = config.image_feature + config.shape_feature
        joint = []
        for _ in range(int(config.joint_layers)):
            joint += [nn.Linear(z_dim, z_dim), nn.BatchNorm1d(z_dim), nn.ReLU(inplace=True)]
        self.joint = nn.Sequential(*joint)
        self.pose = PoseBranch(z_dim, tuple(config.pose_hidden),
                               (config.azimuth_bins, config.elevation_bins, config.inplane_bins))
        self.motion = MotionBranch(z_dim)
        if config.seg_point_encoding not in ("xyz", "fourier"):
            raise ValueError(f"seg_point_encoding must be 'xyz' or 'fourier', not {config.seg_point_encoding!r}")
        self.frequencies = int(config.fourier_frequencies) if config.seg_point_encoding == "fourier" else 0
        x_dim = 3 + 6 * self.frequencies
        part_dim = self.shape_encoder.point_features + 1 if config.seg_part_feature else 0
        self.segmentation = SegmentationBranch(z_dim, x_dim, config.seg_hidden, part_dim)
        self.pixel = None
        if getattr(config, "pixel_aligned", False):
            w = int(config.resnet_width)
            c, a = int(config.pixel_channels), int(config.pixel_feature)
            self.pixel = PixelAligned(2 * w, 4 * w, self.shape_encoder.point_features, c, a,
                                      c1=w if getattr(config, "mask_decoder", False) else 0)
            # New inputs enter through zero-initialised layers: a network warm-started from
            # weights without them starts as exactly that network.
            self.fuse = nn.Linear(a, z_dim)
            hid = int(config.seg_hidden)
            self.seg_part_pixel = nn.Linear(a, hid, bias=False)
            self.seg_query_pixel = nn.Linear(c + 1, hid, bias=False)
            for m in (self.fuse, self.seg_part_pixel, self.seg_query_pixel):
                nn.init.zeros_(m.weight)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    def forward(self, images, shape_points, shape_labels, image_object, query_points, query_labels,
                cameras=None):
        """
        images (B, 3, H, W) float in [0, 1]; shape_points (O, N, 3) normalized rest state;
        shape_labels (O, N) int64 part per shape point; image_object (B,) int64 row of the shape
        each image shows; query_points (B, M, 3); query_labels (B, M) int64 part per query point;
        cameras (B, 3, 4) (:func:`camera_matrices`) for the pixel-aligned features, None for
        the cameras of the network's own pose prediction.

        Returns a dict: ``bins`` / ``offsets`` lists of three (B, n_bins) tensors (az, el, ip),
        ``type`` (B, 2) logits, ``axis`` (B, 3), ``origin`` (B, 3), ``magnitude`` (B,) >= 0 in
        scaled units, ``seg`` (B, M, 2) logits (class 1 = movable), and with pixel alignment
        ``masks`` (B, 2, h, w) logits of the object and the moving-part masks.
        """
        n_parts = int(max(int(shape_labels.max()), int(query_labels.max()))) + 1
        enc, parts = self.encode(images, shape_points, shape_labels, image_object, n_parts, cameras)
        out = self.heads(enc)
        out["seg"] = self.segment(enc, parts, query_points, query_labels)
        if enc.masks is not None:
            out["masks"] = enc.masks
        return out

    def encode(self, images, shape_points, shape_labels, image_object, n_parts: int, cameras=None):
        """The :class:`Encoding` and, with ``seg_part_feature``, each image's part features
        (B, n_parts, C) (else None)."""
        if self.pixel is None:
            h = self.image_encoder(images)
        else:
            h, f1, f2, f3 = self.image_encoder(images, maps=True)
        s, point_features = self.shape_encoder(shape_points)
        z = self.joint(torch.cat([h, s[image_object]], dim=1))
        parts = None
        if self.config.seg_part_feature:
            parts = part_pooled_features(point_features, shape_labels, n_parts)[image_object]
        if self.pixel is None:
            return Encoding(z), parts
        pose = None
        if cameras is None:
            pose = self.pose(z)
            cameras = self.predicted_cameras(pose, shape_points[image_object])
        fmap = self.pixel.feature_map(f2, f3)
        aligned = self.pixel(fmap, cameras, shape_points[image_object], point_features[image_object])
        enc = Encoding(z + self.fuse(aligned.max(dim=1).values), z, fmap, cameras, self.pixel.masks(fmap, f1), pose)
        part_pixel = part_pooled_features(aligned, shape_labels[image_object], n_parts)[..., :-1]
        parts = (parts, part_pixel)
        return enc, parts

    @torch.no_grad()
    def predicted_cameras(self, pose, points):
        """Cameras of the pose branch's angles (its ``(bins, offsets)`` output), the middle of the
        training fov range and the distance that frames ``points`` (B, N, 3) at that fov
        (``INFERENCE_MARGIN``)."""
        bins, offsets = pose
        device = bins[0].device
        b = np.stack([x.argmax(1).cpu().numpy() for x in bins], axis=1)
        o = np.stack([oo.gather(1, x.argmax(1, keepdim=True)).squeeze(1).cpu().numpy()
                      for oo, x in zip(offsets, bins, strict=True)], axis=1)
        angles = torch.from_numpy(decode_poses(b, o, self.config)).to(device)
        fov = float(np.mean(self.config.fov_range))
        radius = points.norm(dim=2).max(dim=1).values.double()
        distance = radius / math.sin(math.radians(fov) / 2.0) * INFERENCE_MARGIN
        return camera_matrices(angles, torch.full_like(distance, fov), distance).to(device)

    def heads(self, enc) -> dict:
        """Pose and motion branches of an :class:`Encoding` (or a bare z; see :meth:`forward`)."""
        if not isinstance(enc, Encoding):
            enc = Encoding(enc)
        bins, offsets = enc.pose if enc.pose is not None else self.pose(enc.z_pose)
        motion_type, axis, origin, magnitude = self.motion(enc.z)
        return {"bins": bins, "offsets": offsets, "type": motion_type, "axis": axis,
                "origin": origin, "magnitude": magnitude}

    def segment(self, enc, parts, query_points, query_labels):
        """Segmentation logits (B, M, 2) of query points (B, M, 3) with part labels (B, M)."""
        if not isinstance(enc, Encoding):
            enc = Encoding(enc)
        z = enc.z
        x = fourier_features(query_points, self.frequencies)
        if parts is None:
            return self.segmentation(z, x)
        labels = query_labels
        if self.pixel is None:
            return self.segmentation(z, x, parts, labels.clamp(0, parts.shape[1] - 1))
        parts, part_pixel = parts
        labels = labels.clamp(0, parts.shape[1] - 1)
        grid, depth = project_points(enc.cameras, query_points)
        pix = torch.cat([sample_map(enc.fmap, grid), (depth - depth.mean(1, keepdim=True))[..., None]], 2)
        idx = labels[..., None].expand(-1, -1, self.seg_part_pixel.out_features)
        extra = self.seg_query_pixel(pix) + torch.gather(self.seg_part_pixel(part_pixel), 1, idx)
        return self.segmentation(z, x, parts, labels, extra)


def images_to_tensor(images: np.ndarray, device="cpu"):
    """(B, H, W, 3) uint8 -> (B, 3, H, W) float32 in [0, 1] on ``device``."""
    a = np.asarray(images)
    if not (a.flags.writeable and a.flags.c_contiguous):
        a = np.array(a)  # torch wants a writable, contiguous buffer (PIL / memmap give read-only)
    t = torch.from_numpy(a).to(device)
    return t.permute(0, 3, 1, 2).float().div_(255.0)


@torch.no_grad()
def decode(out: dict, config) -> dict:
    """Network outputs -> numpy predictions in the normalized frame.

    Returns ``angles`` (B, 3) degrees az/el/in-plane, ``type`` (B,) int64 (index into
    ``MOTION_TYPES``), ``type_names`` list, ``axis`` (B, 3) unit, ``origin`` (B, 3),
    ``magnitude`` (B,) >= 0 (radians or normalized units), ``seg_prob`` (B, M) P(movable).
    """
    bins = np.stack([b.argmax(1).cpu().numpy() for b in out["bins"]], axis=1)
    offsets = np.stack([o.gather(1, b.argmax(1, keepdim=True)).squeeze(1).cpu().numpy()
                        for o, b in zip(out["offsets"], out["bins"], strict=True)], axis=1)
    angles = decode_poses(bins, offsets, config)
    mtype = out["type"].argmax(1).cpu().numpy()
    axis = out["axis"].double().cpu().numpy()
    norm = np.linalg.norm(axis, axis=1, keepdims=True)
    # A zero axis cannot be normalized; any unit axis is then as good as another.
    axis = np.where(norm > 1e-12, axis / np.maximum(norm, 1e-12), np.array([0.0, 0.0, 1.0]))
    scale = np.where(mtype == 0, config.revolute_magnitude_scale, config.prismatic_magnitude_scale)
    magnitude = out["magnitude"].double().cpu().numpy() / scale
    seg_prob = torch.softmax(out["seg"].float(), dim=2)[..., 1].cpu().numpy()
    return {"angles": angles, "type": mtype, "type_names": [MOTION_TYPES[t] for t in mtype],
            "axis": axis, "origin": out["origin"].double().cpu().numpy(), "magnitude": magnitude,
            "seg_prob": seg_prob}
