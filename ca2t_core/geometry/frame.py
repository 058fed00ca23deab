"""The canonical object frame and the normalization to the unit box.

Canonical frame = Blender's world frame: +Z up, the object's front faces -Y. PartNet-Mobility mesh
files are Y-up with the front facing +Z; mesh coordinates (x, y, z) become (x, -z, y).

Normalization: the rest-state bounding box is centred at the origin and scaled uniformly so its
largest extent is 1: ``normalized = (raw - center) * scale``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .motion import MotionParams

__all__ = ["CANONICAL_TO_PARTNET", "Normalization", "PARTNET_TO_CANONICAL", "canonical_to_partnet",
           "partnet_to_canonical"]

# (4, 4) from PartNet-Mobility mesh coordinates to the canonical frame: (x, y, z) -> (x, -z, y).
PARTNET_TO_CANONICAL = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
CANONICAL_TO_PARTNET = PARTNET_TO_CANONICAL.T.copy()


def partnet_to_canonical(points) -> np.ndarray:
    """(N, 3) PartNet-Mobility mesh coordinates (Y up, front +Z) to the canonical frame."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[:, 0], -p[:, 2], p[:, 1]], axis=1)


def canonical_to_partnet(points) -> np.ndarray:
    """Inverse of :func:`partnet_to_canonical`."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1)


@dataclass(frozen=True)
class Normalization:
    """``normalized = (raw - center) * scale``; ``center`` (3,), ``scale`` > 0."""

    center: tuple
    scale: float

    @classmethod
    def from_points(cls, points) -> Normalization:
        """The normalization that puts the bounding box of (N, 3) ``points`` in [-0.5, 0.5]^3."""
        p = np.asarray(points, dtype=np.float64)
        if len(p) == 0:
            raise ValueError("cannot normalize an empty point set")
        # per column: several times faster than p.min(0) on (N, 3) arrays, the same values
        lo = np.array([p[:, k].min() for k in range(p.shape[1])])
        hi = np.array([p[:, k].max() for k in range(p.shape[1])])
        extent = float((hi - lo).max())
        if not np.isfinite(extent) or extent <= 0:
            raise ValueError("cannot normalize a degenerate (zero-size) shape")
        return cls(tuple(float(c) for c in (lo + hi) / 2), 1.0 / extent)

    def apply(self, points) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64) - np.asarray(self.center)) * self.scale

    def invert(self, points) -> np.ndarray:
        return np.asarray(points, dtype=np.float64) / self.scale + np.asarray(self.center)

    def motion_to_normalized(self, motion: MotionParams) -> MotionParams:
        return motion.transformed(self.scale, -np.asarray(self.center) * self.scale)

    def motion_from_normalized(self, motion: MotionParams) -> MotionParams:
        return motion.transformed(1.0 / self.scale, np.asarray(self.center))

    def matrix(self) -> np.ndarray:
        """(4, 4) raw -> normalized."""
        m = np.eye(4) * self.scale
        m[3, 3] = 1.0
        m[:3, 3] = -np.asarray(self.center) * self.scale
        return m

    def to_dict(self) -> dict:
        return {"center": [float(c) for c in self.center], "scale": float(self.scale)}

    @classmethod
    def from_dict(cls, d: dict) -> Normalization:
        return cls(tuple(float(c) for c in d["center"]), float(d["scale"]))
