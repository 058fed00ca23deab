"""The RandMot and FreqMot baselines (paper Sec. 4.2), from training-set statistics.

- RandMot: the labels (pose, type, axis, origin, magnitude) of a random training sample, and a
  random candidate part as the moving part.
- FreqMot: the most frequent motion type; for axis, origin and magnitude the training values are
  clustered (k-means, k = ``config.freqmot_clusters``, k-means++ seeding with a fixed seed, Lloyd
  iterations) and the mean of the most populated cluster is used; axis and magnitude over the
  samples of the most frequent type (their units differ per type), origin over revolute
  samples. The pose is random (a random training sample's pose). The moving part: the candidate
  whose surface-area share is closest to the "most frequently moved part size", the mean of the
  most populated k-means cluster of the moving parts' area shares (the training data has no part
  identities shared across objects, so size is what "the most frequent part" can mean).

Statistics are a JSON-able dict (lists and floats) built by :func:`baseline_statistics` and stored
in every checkpoint, so ``ca2t evaluate`` runs the baselines on any data. Values are in the
normalized frame with canonical sign (magnitude >= 0).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.motion import MOTION_TYPES, MotionParams

__all__ = ["BaselinePrediction", "FreqMot", "RANDMOT_MAX_SAMPLES", "RandMot", "baseline_statistics",
           "kmeans", "most_frequent_cluster_mean", "moving_area_shares"]

RANDMOT_MAX_SAMPLES = 5000   # training labels kept for RandMot (a uniform subsample)


def kmeans(x, k: int, seed: int = 0, iterations: int = 50):
    """Lloyd's k-means with k-means++ seeding. ``x`` (N, D). Returns ``centers`` (k', D) and
    ``labels`` (N,), k' = min(k, number of distinct rows)."""
    x = np.asarray(x, dtype=np.float64).reshape(len(x), -1)
    k = int(min(k, len(np.unique(x, axis=0))))
    rng = np.random.default_rng(seed)
    centers = [x[rng.integers(len(x))]]
    for _ in range(1, k):
        d = np.min(((x[:, None, :] - np.array(centers)[None]) ** 2).sum(2), axis=1)
        centers.append(x[rng.choice(len(x), p=d / d.sum())] if d.sum() > 0 else x[rng.integers(len(x))])
    centers = np.array(centers)
    labels = np.zeros(len(x), dtype=np.int64)
    for _ in range(iterations):
        labels = ((x[:, None, :] - centers[None]) ** 2).sum(2).argmin(1)
        new = np.array([x[labels == j].mean(0) if np.any(labels == j) else centers[j] for j in range(k)])
        if np.allclose(new, centers):
            break
        centers = new
    return centers, labels


def most_frequent_cluster_mean(x, k: int, seed: int = 0) -> np.ndarray:
    """Mean of the most populated k-means cluster of ``x`` (N, D) -> (D,)."""
    centers, labels = kmeans(x, k, seed)
    counts = np.bincount(labels, minlength=len(centers))
    j = int(counts.argmax())
    return np.asarray(x, dtype=np.float64).reshape(len(x), -1)[labels == j].mean(0)


def moving_area_shares(data) -> np.ndarray:
    """(N,) per sample of a :class:`~ca2t_core.data.dataset.RenderedDataset`: the moving links' share
    of the object's surface area."""
    return np.array([float(data.objects[o].area_shares()[m].sum())
                     for o, m in zip(data.object_index, data.moving_links, strict=True)])


def baseline_statistics(data, config, seed: int = 0) -> dict:
    """RandMot / FreqMot statistics of a training :class:`~ca2t_core.data.dataset.RenderedDataset`."""
    k = int(config.freqmot_clusters)
    rng = np.random.default_rng(seed)
    n = len(data)
    keep = np.sort(rng.choice(n, size=min(n, RANDMOT_MAX_SAMPLES), replace=False))
    shares = moving_area_shares(data)
    types = data.motion_type
    top = int(np.bincount(types, minlength=2).argmax())
    of_top = types == top
    revolute = types == 0
    origin_src = data.origin[revolute] if revolute.any() else data.origin
    freq = {
        "type": MOTION_TYPES[top],
        "axis": most_frequent_cluster_mean(data.axis[of_top], k, seed).tolist(),
        "origin": most_frequent_cluster_mean(origin_src, k, seed).tolist(),
        "magnitude": float(most_frequent_cluster_mean(data.magnitude[of_top], k, seed)[0]),
        "part_share": float(most_frequent_cluster_mean(shares, k, seed)[0]),
    }
    axis = np.asarray(freq["axis"])
    freq["axis"] = (axis / max(np.linalg.norm(axis), 1e-12)).tolist()
    rand = {
        "angles": data.angles[keep].round(4).tolist(),
        "type": [MOTION_TYPES[t] for t in types[keep]],
        "axis": data.axis[keep].round(5).tolist(),
        "origin": data.origin[keep].round(5).tolist(),
        "magnitude": data.magnitude[keep].round(5).tolist(),
    }
    return {"randmot": rand, "freqmot": freq, "train_samples": int(n)}


@dataclass
class BaselinePrediction:
    """What a baseline predicts for one sample, normalized frame."""

    angles: np.ndarray          # (3,) az, el, in-plane degrees
    motion: MotionParams        # canonical sign
    moving_parts: np.ndarray    # (P,) bool


class RandMot:
    """Labels of a random training sample and a random candidate part."""

    name = "randmot"

    def __init__(self, statistics: dict):
        self.s = statistics["randmot"]

    def predict(self, part_shares, rng: np.random.Generator) -> BaselinePrediction:
        """``part_shares`` (P,) candidate parts' area shares (only their count is used)."""
        i = int(rng.integers(len(self.s["type"])))
        motion = MotionParams(self.s["type"][i], self.s["axis"][i], self.s["origin"][i],
                              self.s["magnitude"][i])
        moving = np.zeros(len(part_shares), dtype=bool)
        moving[int(rng.integers(len(part_shares)))] = True
        return BaselinePrediction(np.asarray(self.s["angles"][i], dtype=np.float64), motion, moving)


class FreqMot:
    """The most frequent type and cluster means; a random pose; the part of the usual size."""

    name = "freqmot"

    def __init__(self, statistics: dict):
        self.f = statistics["freqmot"]
        self.poses = np.asarray(statistics["randmot"]["angles"], dtype=np.float64)

    def predict(self, part_shares, rng: np.random.Generator) -> BaselinePrediction:
        """``part_shares`` (P,) candidate parts' surface-area shares."""
        f = self.f
        motion = MotionParams(f["type"], f["axis"], f["origin"], f["magnitude"])
        moving = np.zeros(len(part_shares), dtype=bool)
        moving[int(np.argmin(np.abs(np.asarray(part_shares) - f["part_share"])))] = True
        angles = self.poses[int(rng.integers(len(self.poses)))]
        return BaselinePrediction(angles.copy(), motion, moving)
