"""Camera angles as bins plus in-bin offsets (paper Sec. 3.1, after PoseFromShape).

Layout (bin counts from ``Config``): azimuth ``azimuth_bins`` (24) over the full circle
[-180, 180), elevation ``elevation_bins`` (12) over the half circle [-90, 90], in-plane
``inplane_bins`` (24) over the full circle [-180, 180). Bin ``k`` of an axis covers
``[low + k * width, low + (k + 1) * width)``.

Offsets are relative to the bin centre, in bin widths, in [-0.5, 0.5): the angle is
``low + (bin + 0.5 + offset) * width``. Azimuth and in-plane wrap around (190 degrees is bin 0
again); elevation is clipped to [-90, 90], and +90 exactly is the last bin with offset 0.5 (the
one value that reaches the closed end).

Arrays are (N, 3) in the order azimuth, elevation, in-plane (``AXES``).
"""
from __future__ import annotations

import numpy as np

__all__ = ["AXES", "bin_centers", "bin_layout", "bin_widths", "decode_pose", "decode_poses", "encode_pose",
           "encode_poses"]

AXES = ("azimuth", "elevation", "inplane")


def bin_layout(config) -> list:
    """Per axis (``AXES`` order): ``(count, low, high, periodic)``, angles in degrees."""
    return [
        (int(config.azimuth_bins), -180.0, 180.0, True),
        (int(config.elevation_bins), -90.0, 90.0, False),
        (int(config.inplane_bins), -180.0, 180.0, True),
    ]


def bin_widths(config) -> np.ndarray:
    """(3,) bin width of each axis in degrees."""
    return np.array([(hi - lo) / n for n, lo, hi, _ in bin_layout(config)])


def bin_centers(config) -> list:
    """Per axis, (count,) float64 bin-centre angles in degrees."""
    return [lo + (np.arange(n) + 0.5) * (hi - lo) / n for n, lo, hi, _ in bin_layout(config)]


def _encode_axis(values: np.ndarray, count: int, low: float, high: float, periodic: bool):
    width = (high - low) / count
    if periodic:
        u = np.mod(values - low, high - low) / width
        bins = np.floor(u).astype(np.int64)
        # mod can return exactly (high - low) for tiny negative inputs through rounding.
        wrap = bins >= count
        bins[wrap] -= count
        u[wrap] -= count
    else:
        u = (np.clip(values, low, high) - low) / width
        bins = np.minimum(np.floor(u).astype(np.int64), count - 1)
    return bins, u - bins - 0.5


def encode_poses(azimuth, elevation, inplane, config):
    """Bins and offsets of (N,) angle arrays in degrees.

    Returns ``bins`` (N, 3) int64 and ``offsets`` (N, 3) float64 in [-0.5, 0.5) bin widths.
    """
    values = [np.asarray(v, dtype=np.float64).reshape(-1) for v in (azimuth, elevation, inplane)]
    values = np.broadcast_arrays(*values)
    per_axis = [_encode_axis(v, *layout) for v, layout in zip(values, bin_layout(config), strict=True)]
    bins, offsets = zip(*per_axis, strict=True)
    return np.stack(bins, axis=1), np.stack(offsets, axis=1)


def encode_pose(azimuth: float, elevation: float, inplane: float, config):
    """Bins (3,) int64 and offsets (3,) float64 of one pose in degrees (see :func:`encode_poses`)."""
    bins, offsets = encode_poses(azimuth, elevation, inplane, config)
    return bins[0], offsets[0]


def decode_poses(bins, offsets, config) -> np.ndarray:
    """(N, 3) angles in degrees from ``bins`` (N, 3) and ``offsets`` (N, 3) in bin widths.

    Azimuth and in-plane come back wrapped to [-180, 180); elevation is clipped to [-90, 90].
    Offsets outside [-0.5, 0.5) (a network's regression) are accepted as they are.
    """
    b = np.asarray(bins, dtype=np.float64).reshape(-1, 3)
    o = np.asarray(offsets, dtype=np.float64).reshape(-1, 3)
    out = np.empty((len(b), 3))
    for i, (count, low, high, periodic) in enumerate(bin_layout(config)):
        width = (high - low) / count
        a = low + (b[:, i] + 0.5 + o[:, i]) * width
        out[:, i] = np.mod(a - low, high - low) + low if periodic else np.clip(a, low, high)
    return out


def decode_pose(bins, offsets, config):
    """``(azimuth, elevation, inplane)`` floats in degrees from (3,) bins and (3,) offsets."""
    az, el, ip = decode_poses(bins, offsets, config)[0]
    return float(az), float(el), float(ip)
