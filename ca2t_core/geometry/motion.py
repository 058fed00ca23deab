"""Motion parameters of one moving part and their application to points.

Conventions (``docs/conventions.md``, Motion parameters): a rest-state point x moves to
``R(axis, magnitude) (x - origin) + origin`` (revolute, magnitude in radians, right-hand rule) or
``x + magnitude * axis`` (prismatic, magnitude in the units of the points). ``magnitude = 0`` is the
rest state; ``(axis, magnitude)`` and ``(-axis, -magnitude)`` are the same motion.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["MOTION_TYPES", "MotionParams", "PRISMATIC", "REVOLUTE", "apply_motion", "keyframe_magnitudes",
           "rotation_matrix"]

REVOLUTE = "revolute"
PRISMATIC = "prismatic"
MOTION_TYPES = (REVOLUTE, PRISMATIC)


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about unit ``axis`` (right-hand rule, Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    x, y, z = a
    c, s = np.cos(angle), np.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


@dataclass(frozen=True)
class MotionParams:
    """One rigid motion: type, unit axis (3,), origin (3,) on the axis, magnitude.

    ``magnitude``: radians for revolute, length units along ``axis`` for prismatic. ``origin`` is
    kept for prismatic motions but does not affect them.
    """

    type: str
    axis: np.ndarray = field(repr=False)
    origin: np.ndarray = field(repr=False)
    magnitude: float

    def __post_init__(self):
        if self.type not in MOTION_TYPES:
            raise ValueError(f"motion type must be one of {MOTION_TYPES}, not {self.type!r}")
        axis = np.asarray(self.axis, dtype=np.float64).reshape(3)
        n = np.linalg.norm(axis)
        if not np.isfinite(n) or n < 1e-12:
            raise ValueError(f"motion axis must be a finite non-zero vector, got {axis.tolist()}")
        origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(origin)) or not np.isfinite(self.magnitude):
            raise ValueError("motion origin and magnitude must be finite")
        object.__setattr__(self, "axis", axis / n)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "magnitude", float(self.magnitude))

    def __repr__(self) -> str:
        a, o = np.round(self.axis, 4).tolist(), np.round(self.origin, 4).tolist()
        return f"MotionParams({self.type}, axis={a}, origin={o}, magnitude={self.magnitude:.4f})"

    # ---- the motion itself -------------------------------------------------------------------
    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous transform taking rest-state points to the moved state."""
        m = np.eye(4)
        if self.type == REVOLUTE:
            r = rotation_matrix(self.axis, self.magnitude)
            m[:3, :3] = r
            m[:3, 3] = self.origin - r @ self.origin
        else:
            m[:3, 3] = self.magnitude * self.axis
        return m

    def canonical(self) -> MotionParams:
        """The same motion in its one stored form: non-negative magnitude (``(a, m) == (-a, -m)``)
        and ``origin`` the point of the axis closest to the frame origin (any point of the axis
        gives the same motion, but the Origin metric compares points, so data, network and
        baselines all use this one)."""
        origin = self.origin - np.dot(self.origin, self.axis) * self.axis
        if self.magnitude >= 0 and np.allclose(origin, self.origin, rtol=0, atol=1e-12):
            return self
        if self.magnitude >= 0:
            return MotionParams(self.type, self.axis, origin, self.magnitude)
        return MotionParams(self.type, -self.axis, origin, -self.magnitude)

    def scaled(self, t: float) -> MotionParams:
        """Magnitude times ``t``: 0 is rest, (0, 1) interpolates, > 1 extrapolates."""
        return MotionParams(self.type, self.axis, self.origin, self.magnitude * t)

    def transformed(self, scale: float, offset) -> MotionParams:
        """This motion expressed after the change of frame ``y = x * scale + offset``.

        Used for normalization and its inverse: axis is unchanged, origin maps like a point,
        prismatic magnitude scales with the length unit, revolute magnitude does not.
        """
        offset = np.asarray(offset, dtype=np.float64)
        mag = self.magnitude * scale if self.type == PRISMATIC else self.magnitude
        return MotionParams(self.type, self.axis, self.origin * scale + offset, mag)

    # ---- (de)serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "type": self.type,
            "axis": [float(v) for v in self.axis],
            "origin": [float(v) for v in self.origin],
            "magnitude": float(self.magnitude),
        }

    @classmethod
    def from_dict(cls, d: dict) -> MotionParams:
        return cls(d["type"], d["axis"], d["origin"], d["magnitude"])


def apply_motion(points, motion: MotionParams, t: float = 1.0) -> np.ndarray:
    """Move rest-state ``points`` (N, 3) by ``motion`` scaled by ``t``; returns (N, 3) float64."""
    p = np.asarray(points, dtype=np.float64)
    m = motion.scaled(t).matrix() if t != 1.0 else motion.matrix()
    out = p @ m[:3, :3].T
    if out.ndim == 2 and out.shape[-1] == 3:
        for k in range(3):      # per column: the same sums as adding the (3,) row, several times faster
            out[:, k] += m[k, 3]
        return out
    return out + m[:3, 3]


def keyframe_magnitudes(motion: MotionParams, frames: int, loop: bool = False,
                        extrapolate: float = 1.0) -> np.ndarray:
    """Magnitudes for an animation from rest (0) to ``extrapolate * magnitude`` over ``frames``.

    With ``loop`` the second half goes back to rest. Returns (frames,) float64.
    """
    if frames < 2:
        raise ValueError("an animation needs at least two frames")
    end = motion.magnitude * extrapolate
    if not loop:
        return np.linspace(0.0, end, frames)
    up = (frames + 1) // 2
    forward = np.linspace(0.0, end, up)
    back = np.linspace(end, 0.0, frames - up + 1)[1:]
    return np.concatenate([forward, back])
