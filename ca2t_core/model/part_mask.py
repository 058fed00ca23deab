"""The moving-part mask estimator: where, in the photo, the part went and where it was.

CA2T-Net's own mask heads (1x1 convolutions on a stride-4/8 map of the image encoder) segment the
photo from scratch and find the moving part at IoU 0.3. This estimator is a *change detector
conditioned on the mesh*: the rest-state mesh is known, so it is drawn at the estimated camera in
the critic's object window (:func:`draw_rest`: silhouette, depth, the edges between candidate
parts; no Blender) and a small U-Net reads the photo's window beside that drawing. Where the photo
departs from the object at rest is where the part went and where the opening is; the drawing
tells the network where to look and which pixels belong to one part, the photo's appearance (the
door's face, the dark opening, a drawer's sides) what moved.

    estimator = PartMaskEstimator.load()              # shipped weights (or a path)
    maps = estimator.estimate(image128, points, labels, pose)   # MaskMaps: window and (R, R) maps

Inputs, all at :data:`MASK_SIZE` px in one :class:`~ca2t_core.refinement.hypothesis_view.Window`
of the square network input image: the photo (3 channels, [0, 1]) and the drawing
(:data:`DRAWING_CHANNELS`). Outputs (:data:`MASK_CHANNELS`), logits at the same size: the
object, the moving part where it is now, and the vacated region (the moving part at rest,
visible, where the photo no longer shows it). Trained by ``ca2t train-mask``
(``part_mask_train``) on the renderer's label masks with the drawing at a camera as wrong as the
pose branch's; :meth:`PartMaskEstimator.estimate` pastes the window back into the photo's
coordinates, where refinement and ``ca2t evaluate`` read masks.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..geometry.camera import CameraPose
from ..refinement.hypothesis_view import Window, object_window, photo_view
from ..refinement.render_compare import splat_winners

__all__ = ["DEFAULT_MASK_WEIGHTS", "DRAWING_CHANNELS", "MASK_CHANNELS", "MASK_FORMAT", "MASK_SIZE",
           "MaskMaps", "MaskNetConfig", "PartMaskEstimator", "build_mask_net", "draw_rest", "estimator_inputs",
           "from_window", "rest_winners"]

DEFAULT_MASK_WEIGHTS = Path(__file__).resolve().parent.parent / "weights" / "part_mask.pt"
MASK_FORMAT = "ca2t-part-mask/1"
MASK_SIZE = 64
DRAWING_CHANNELS = ("silhouette", "depth", "part_edges")
MASK_CHANNELS = ("object", "moving", "vacated")
DRAW_SPLAT = 1     # a 2 x 2 pixel square per point at MASK_SIZE (as the critic's drawings)


def rest_winners(points, pose: CameraPose, size: int = MASK_SIZE, window: Window = Window()):
    """((size, size) int64 index of the rest-state point (N, 3) nearest the camera at each pixel,
    -1 off the object; (N,) depths) of ``points`` seen by ``pose`` in ``window``."""
    uv, depth = pose.project(np.asarray(points, dtype=np.float64).reshape(-1, 3), 1, 1)
    uv = (uv - np.array([window.u0, window.v0])) * (size / window.side)
    return splat_winners(uv, depth.astype(np.float32), size, DRAW_SPLAT), depth


def draw_rest(points, labels, pose: CameraPose, size: int = MASK_SIZE, window: Window = Window()) -> np.ndarray:
    """(3, size, size) float32 :data:`DRAWING_CHANNELS` of rest-state ``points`` (N, 3,
    normalized) with candidate-part ids ``labels`` (N,) int seen by ``pose`` in ``window``:
    1 on the object; nearness 1 + (camera distance - depth) on it, 0 off it; 1 where a pixel's
    part differs from a neighbour's (4-neighbourhood, both on the object)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lab = np.asarray(labels).reshape(-1)
    winner, depth = rest_winners(pts, pose, size, window)
    on = winner >= 0
    at = np.where(on, winner, 0)
    out = np.zeros((3, size, size), np.float32)
    out[0] = on
    out[1] = np.where(on, 1.0 + (pose.distance - depth[at]), 0.0)
    part = np.where(on, lab[at], -1)
    edge = np.zeros((size, size), bool)
    down = (part[1:] != part[:-1]) & (part[1:] >= 0) & (part[:-1] >= 0)       # vertical neighbours
    edge[1:] |= down
    edge[:-1] |= down
    across = (part[:, 1:] != part[:, :-1]) & (part[:, 1:] >= 0) & (part[:, :-1] >= 0)
    edge[:, 1:] |= across
    edge[:, :-1] |= across
    out[2] = edge
    return out


def estimator_inputs(image, points, labels, pose: CameraPose, size: int = MASK_SIZE, window: Window = None):
    """(window, photo (3, S, S), drawing (3, S, S)) of one sample: ``image`` the (R, R, 3) uint8
    network input, ``points`` / ``labels`` the rest state, ``pose`` the camera it is drawn at;
    ``window`` defaults to the object's window at ``pose`` (``object_window``)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    window = object_window(pts, pose) if window is None else window
    return window, photo_view(image, size, window), draw_rest(pts, labels, pose, size, window)


def from_window(maps, window: Window, size: int) -> np.ndarray:
    """(C, size, size) float32: (C, S, S) ``maps`` of ``window`` resampled (bilinear) onto the
    whole square image at ``size``; 0 outside the window."""
    m = np.asarray(maps, dtype=np.float32)
    c, s, _ = m.shape
    centres = (np.arange(size) + 0.5) / size                       # image coordinates, 0..1
    x = (centres - window.u0) / window.side * s - 0.5              # window pixel coordinates
    y = (centres - window.v0) / window.side * s - 0.5
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0).astype(np.float32), (y - y0).astype(np.float32)
    out = np.zeros((c, size, size), np.float32)
    for dy, wy in ((0, 1 - fy), (1, fy)):
        yy = y0 + dy
        oky = (yy >= 0) & (yy < s)
        for dx, wx in ((0, 1 - fx), (1, fx)):
            xx = x0 + dx
            okx = (xx >= 0) & (xx < s)
            w = (wy * oky)[:, None] * (wx * okx)[None, :]
            out += m[:, np.clip(yy, 0, s - 1)][:, :, np.clip(xx, 0, s - 1)] * w[None]
    return out


@dataclass(frozen=True)
class MaskNetConfig:
    """Sizes of the estimator's U-Net: ``widths`` of the four scales (64, 32, 16, 8 px at
    :data:`MASK_SIZE`), two 3x3 convolutions each on the way down, one on the way up."""

    size: int = MASK_SIZE
    photo_channels: int = 3
    drawing_channels: int = len(DRAWING_CHANNELS)
    out_channels: int = len(MASK_CHANNELS)
    widths: tuple = (16, 32, 64, 128)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["widths"] = list(self.widths)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> MaskNetConfig:
        d = {k: v for k, v in dict(d).items() if k in cls.__dataclass_fields__}
        if "widths" in d:
            d["widths"] = tuple(d["widths"])
        return cls(**d)


def build_mask_net(config: MaskNetConfig):
    """The U-Net: photo (B, 3, S, S) and drawing (B, 3, S, S) -> (B, 3, S, S) logits."""
    import torch
    import torch.nn as nn
    import torch.nn.functional as F

    def block(c_in, c_out, n, stride=1):
        layers = []
        for k in range(n):
            layers += [nn.Conv2d(c_in if k == 0 else c_out, c_out, 3, stride=stride if k == 0 else 1, padding=1,
                                 bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)]
        return nn.Sequential(*layers)

    class PartMaskNet(nn.Module):
        def __init__(self, cfg: MaskNetConfig):
            super().__init__()
            w = cfg.widths
            self.down = nn.ModuleList([block(cfg.photo_channels + cfg.drawing_channels, w[0], 2)]
                                      + [block(w[i - 1], w[i], 2, stride=2) for i in range(1, len(w))])
            self.up = nn.ModuleList([block(w[i + 1] + w[i], w[i], 1) for i in reversed(range(len(w) - 1))])
            self.head = nn.Conv2d(w[0], cfg.out_channels, 1)

        def forward(self, photo, drawing):
            x = torch.cat([photo, drawing], 1)
            skips = []
            for stage in self.down:
                x = stage(x)
                skips.append(x)
            for stage, skip in zip(self.up, reversed(skips[:-1]), strict=True):
                x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
                x = stage(torch.cat([x, skip], 1))
            return self.head(x)

    return PartMaskNet(config)


@dataclass
class MaskMaps:
    """The estimator's answer for one photo: probabilities in the window (C, S, S) and on the
    whole square image (C, R, R), channels :data:`MASK_CHANNELS`."""

    window: Window
    in_window: np.ndarray = field(repr=False)
    image: np.ndarray = field(repr=False)

    def channel(self, name: str) -> np.ndarray:
        """(R, R) float32 map ``name`` on the whole image."""
        return self.image[MASK_CHANNELS.index(name)]


class PartMaskEstimator:
    """The trained estimator loaded once (default ``ca2t_core/weights/part_mask.pt``)."""

    def __init__(self, model, config: MaskNetConfig, path: Path | None = None, record: dict | None = None):
        self.model = model.eval()
        self.config = config
        self.path = path
        self.record = record or {}

    @classmethod
    def load(cls, path=None) -> PartMaskEstimator:
        from .checkpoints import load_checkpoint, load_state
        path = Path(path) if path else DEFAULT_MASK_WEIGHTS
        fix = "train one with `ca2t train-mask --data DIR --out FILE` (a training checkpoint or its --export-fp16)"
        ck = load_checkpoint(path, "a part-mask estimator file", fix)
        config = MaskNetConfig.from_dict(ck["config"])
        model = build_mask_net(config)
        state = {k: (v.float() if v.is_floating_point() else v) for k, v in ck["model"].items()}
        load_state(model, state, path, "the part-mask estimator", fix)
        return cls(model, config, path, ck.get("record"))

    def logits(self, photos, drawings) -> np.ndarray:
        """(B, C, S, S) float32 logits of (B, 3, S, S) photos and drawings."""
        import torch
        with torch.no_grad():
            return self.model(torch.from_numpy(np.asarray(photos, np.float32)),
                              torch.from_numpy(np.asarray(drawings, np.float32))).float().numpy()

    def estimate(self, image, points, labels, pose: CameraPose, size: int | None = None) -> MaskMaps:
        """:class:`MaskMaps` of ``image`` (R, R, 3) uint8 (the network input) for the rest-state
        ``points`` (N, 3) / ``labels`` (N,) drawn at ``pose``; ``size`` the image side of
        :attr:`MaskMaps.image` (default R)."""
        s = self.config.size
        window, photo, drawing = estimator_inputs(image, points, labels, pose, s)
        prob = 1.0 / (1.0 + np.exp(-self.logits(photo[None], drawing[None])[0]))
        return MaskMaps(window, prob, from_window(prob, window, int(size or np.asarray(image).shape[0])))
