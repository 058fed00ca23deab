"""The paper's evaluation metrics (Sec. 4.3, ``docs/conventions.md``, Metrics), one small function each.

Per sample: the camera rotation error, the predicted and true motion, the segmentation of the
sampled points, and the articulated point sets. :func:`aggregate` turns a list of
:class:`SampleResult` into the table row (keys ``pose_acc30``, ``type_acc``, ``axis_err_deg``,
``origin_l1``, ``mag_r_err_deg``, ``mag_p_err``, ``seg_acc``, ``chamfer``, ``f1_01``, ``n``).

Choices where the paper is silent:
- Motions are canonicalized to a non-negative magnitude first (``(a, m) == (-a, -m)``); the axis
  error is then the unsigned angle between the axes, 0 to 180 degrees, so a flipped axis with the
  same-signed magnitude counts as wrong.
- Origin: L1 distance (sum of absolute coordinate differences) between the predicted and the true
  origin point, over samples whose *predicted* type is revolute (as the paper says).
- Mag-R / Mag-P: over samples whose *true* type is revolute / prismatic, whatever the predicted
  type: ``| |pred magnitude| - |true magnitude| |``, the predicted number read in the true type's
  unit (degrees for Mag-R, normalized units for Mag-P). A wrong type is thus not excused, and the
  network's single magnitude output is scored as it is.
- Chamfer: the mean nearest-neighbour Euclidean distance (not squared) from A to B plus that
  from B to A, in normalized units. The paper's absolute scale (values about 1 to 5) is not
  reproduced; compare methods within this project only.
- F1@0.1: precision = share of predicted points closer than 0.1 (normalized units) to the true
  points, recall the converse, F1 = their harmonic mean (0 when both are 0); a fraction in [0, 1].
Empty subsets (no revolute sample, say) give None in :func:`aggregate`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.motion import PRISMATIC, REVOLUTE, MotionParams, apply_motion

__all__ = ["F1_THRESHOLD", "FAILURE_REASONS", "METRIC_KEYS", "POSE_THRESHOLD_DEG", "RECALL_AXIS_DEG", "RECALL_ORIGIN",
           "SUCCESS_AXIS_DEG", "SUCCESS_ORIGIN", "SampleResult", "aggregate", "articulate", "axis_error_deg",
           "canonical_axes", "chamfer_distance", "f1_score", "failure_reason", "is_success", "joint_errors",
           "joint_matches", "line_distance",
           "mag_p_error", "mag_r_error_deg", "nearest_both_ways", "origin_l1", "pose_accuracy",
           "score_sample", "seg_accuracy", "type_accuracy"]

POSE_THRESHOLD_DEG = 30.0
F1_THRESHOLD = 0.1
METRIC_KEYS = ("pose_acc30", "type_acc", "axis_err_deg", "origin_l1", "mag_r_err_deg", "mag_p_err",
               "seg_acc", "chamfer", "f1_01", "n")


# ---- pose and type --------------------------------------------------------------------------
def pose_accuracy(errors_deg, threshold: float = POSE_THRESHOLD_DEG) -> float:
    """Share of (N,) rotation errors in degrees below ``threshold``; NaN for N = 0."""
    e = np.asarray(errors_deg, dtype=np.float64).reshape(-1)
    return float(np.mean(e < threshold)) if len(e) else math.nan


def type_accuracy(pred_types, gt_types) -> float:
    """Share of (N,) predicted motion types equal to the true ones; NaN for N = 0."""
    p, g = np.asarray(pred_types).reshape(-1), np.asarray(gt_types).reshape(-1)
    if len(p) != len(g):
        raise ValueError(f"{len(p)} predicted types for {len(g)} true ones")
    return float(np.mean(p == g)) if len(p) else math.nan


# ---- motion ---------------------------------------------------------------------------------
def canonical_axes(axes, magnitudes):
    """(N, 3) unit axes and (N,) magnitudes flipped to non-negative magnitude."""
    a = np.asarray(axes, dtype=np.float64).reshape(-1, 3)
    m = np.asarray(magnitudes, dtype=np.float64).reshape(-1)
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    sign = np.where(m < 0, -1.0, 1.0)
    return a * sign[:, None], m * sign


def axis_error_deg(pred_axis, pred_mag, gt_axis, gt_mag) -> np.ndarray:
    """(N,) angle in degrees (0..180) between canonicalized axes; inputs (N, 3), (N,) each."""
    pa, _ = canonical_axes(pred_axis, pred_mag)
    ga, _ = canonical_axes(gt_axis, gt_mag)
    cross = np.linalg.norm(np.cross(pa, ga), axis=1)
    dot = np.einsum("ij,ij->i", pa, ga)
    return np.degrees(np.arctan2(cross, dot))  # atan2: exact near 0 and 180 where arccos is not


def origin_l1(pred_origin, gt_origin) -> np.ndarray:
    """(N,) L1 distance (sum of absolute coordinate differences) between (N, 3) origins."""
    p = np.asarray(pred_origin, dtype=np.float64).reshape(-1, 3)
    g = np.asarray(gt_origin, dtype=np.float64).reshape(-1, 3)
    return np.abs(p - g).sum(1)


def mag_r_error_deg(pred_mag, gt_mag) -> np.ndarray:
    """(N,) revolute magnitude error in degrees from magnitudes in radians (canonicalized)."""
    return np.degrees(mag_p_error(pred_mag, gt_mag))


def mag_p_error(pred_mag, gt_mag) -> np.ndarray:
    """(N,) absolute difference of canonicalized (non-negative) magnitudes, in their unit."""
    p = np.abs(np.asarray(pred_mag, dtype=np.float64).reshape(-1))
    g = np.abs(np.asarray(gt_mag, dtype=np.float64).reshape(-1))
    return np.abs(p - g)


# ---- segmentation and 3D reconstruction -----------------------------------------------------
def seg_accuracy(pred_labels, gt_labels) -> float:
    """Per-point accuracy: share of (N,) predicted labels (e.g. moving or not) equal to the truth."""
    p, g = np.asarray(pred_labels).reshape(-1), np.asarray(gt_labels).reshape(-1)
    if len(p) != len(g):
        raise ValueError(f"{len(p)} predicted labels for {len(g)} true ones")
    return float(np.mean(p == g)) if len(p) else math.nan


def nearest_both_ways(a, b, chunk: int = 1024):
    """``(a -> b, b -> a)``: the Euclidean distance (N,) from each point of ``a`` (N, 3) to its
    nearest point of ``b`` (M, 3), and (M,) the converse, from one distance matrix per chunk of
    ``chunk`` rows of ``a`` (what Chamfer and F1 both need; a few thousand points take
    milliseconds)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    if len(a) == 0 or len(b) == 0:
        raise ValueError("nearest_both_ways needs two non-empty point sets")
    bb = np.einsum("ij,ij->i", b, b)
    ab = np.empty(len(a))
    ba = np.full(len(b), np.inf)
    for s in range(0, len(a), chunk):
        x = a[s:s + chunk]
        d2 = np.einsum("ij,ij->i", x, x)[:, None] + bb[None] - 2.0 * (x @ b.T)
        ab[s:s + chunk] = d2.min(1)
        np.minimum(ba, d2.min(0), out=ba)
    return np.sqrt(np.maximum(ab, 0.0)), np.sqrt(np.maximum(ba, 0.0))


def _chamfer(ab, ba) -> float:
    return float(ab.mean() + ba.mean())


def _f1(pred_to_gt, gt_to_pred, threshold: float) -> float:
    precision = float(np.mean(pred_to_gt < threshold))
    recall = float(np.mean(gt_to_pred < threshold))
    if precision + recall == 0:
        return 0.0
    return 2.0 * precision * recall / (precision + recall)


def chamfer_distance(a, b) -> float:
    """Mean nearest-neighbour distance a->b plus b->a; (N, 3), (M, 3); normalized units."""
    return _chamfer(*nearest_both_ways(a, b))


def f1_score(pred, gt, threshold: float = F1_THRESHOLD) -> float:
    """F1 of point sets at ``threshold`` (normalized units): precision = share of ``pred`` points
    closer than ``threshold`` to ``gt``, recall the converse. A fraction in [0, 1]."""
    return _f1(*nearest_both_ways(pred, gt), threshold)


def articulate(points, moving, motion: MotionParams) -> np.ndarray:
    """(N, 3) ``points`` with the ``moving`` (N,) bool ones moved by ``motion``."""
    p = np.array(points, dtype=np.float64).reshape(-1, 3)
    m = np.asarray(moving, dtype=bool).reshape(-1)
    p[m] = apply_motion(p[m], motion)
    return p


# ---- per sample and aggregate ---------------------------------------------------------------
@dataclass
class SampleResult:
    """What one evaluated sample contributes to the table.

    ``rotation_error_deg``: camera rotation error (``camera.rotation_error_deg``); ``pred`` and
    ``gt``: motions in the normalized frame; ``seg_acc``, ``chamfer``, ``f1``: per-sample values
    (None when not computed; :func:`score_sample` fills them).
    """

    rotation_error_deg: float
    pred: MotionParams
    gt: MotionParams
    seg_acc: float | None = None
    chamfer: float | None = None
    f1: float | None = None


def score_sample(rotation_error_deg: float, pred: MotionParams, gt: MotionParams, points,
                 pred_moving, gt_moving, threshold: float = F1_THRESHOLD) -> SampleResult:
    """A :class:`SampleResult` from the rest-state ``points`` (N, 3) (e.g. the 1000 sampled
    segmentation points, normalized frame) and the predicted and true moving masks (N,) bool.

    Seg = per-point accuracy of the masks; Chamfer and F1 compare the points articulated by the
    prediction (predicted part moved by the predicted motion) with those articulated by the truth.
    """
    pred_pts = articulate(points, pred_moving, pred)
    gt_pts = articulate(points, gt_moving, gt)
    ab, ba = nearest_both_ways(pred_pts, gt_pts)  # one distance matrix for Chamfer and F1
    return SampleResult(float(rotation_error_deg), pred, gt,
                        seg_acc=seg_accuracy(np.asarray(pred_moving, bool), np.asarray(gt_moving, bool)),
                        chamfer=_chamfer(ab, ba), f1=_f1(ab, ba, threshold))


def _mean(values) -> float | None:
    v = np.asarray([x for x in values if x is not None], dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else None


def aggregate(results) -> dict:
    """The table row of a list of :class:`SampleResult`: a dict with exactly ``METRIC_KEYS``.

    Accuracies and F1 are fractions in [0, 1]; errors are means (degrees, normalized units);
    a metric without samples (empty subset) is None; ``n`` = number of samples.
    """
    results = list(results)
    out = dict.fromkeys(METRIC_KEYS)
    out["n"] = len(results)
    if not results:
        return out
    pred_types = [r.pred.type for r in results]
    gt_types = [r.gt.type for r in results]
    out["pose_acc30"] = _mean([pose_accuracy([r.rotation_error_deg for r in results])])
    out["type_acc"] = _mean([type_accuracy(pred_types, gt_types)])
    out["axis_err_deg"] = _mean(axis_error_deg([r.pred.axis for r in results], [r.pred.magnitude for r in results],
                                               [r.gt.axis for r in results], [r.gt.magnitude for r in results]))
    rev_pred = [r for r in results if r.pred.type == REVOLUTE]
    if rev_pred:
        out["origin_l1"] = _mean(origin_l1([r.pred.origin for r in rev_pred], [r.gt.origin for r in rev_pred]))
    rev_gt = [r for r in results if r.gt.type == REVOLUTE]
    if rev_gt:
        out["mag_r_err_deg"] = _mean(mag_r_error_deg([r.pred.magnitude for r in rev_gt],
                                                     [r.gt.magnitude for r in rev_gt]))
    pri_gt = [r for r in results if r.gt.type == PRISMATIC]
    if pri_gt:
        out["mag_p_err"] = _mean(mag_p_error([r.pred.magnitude for r in pri_gt], [r.gt.magnitude for r in pri_gt]))
    out["seg_acc"] = _mean([r.seg_acc for r in results])
    out["chamfer"] = _mean([r.chamfer for r in results])
    out["f1_01"] = _mean([r.f1 for r in results])
    return out


# ---- success: what a user needs with no hand fix (docs/conventions.md, Metrics) -----------------
SUCCESS_AXIS_DEG = math.degrees(0.25)   # 14.3 degrees, direction included
SUCCESS_ORIGIN = 0.05                   # normalized units, true origin to the predicted hinge line
RECALL_AXIS_DEG = 10.0                  # candidate recall: a candidate this close is the true joint
RECALL_ORIGIN = 0.05


def line_distance(point, origin, axis) -> float:
    """Distance from ``point`` (3,) to the line through ``origin`` (3,) along ``axis`` (3,)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    d = np.asarray(point, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    return float(np.linalg.norm(d - (d @ a) * a))


def joint_errors(pred: MotionParams, gt: MotionParams) -> tuple:
    """(axis error in degrees, hinge-line distance) of a predicted joint against the true one:
    the angle between the canonical axes, signed as :func:`joint_matches` reads it (0..180; a
    magnitude of 0 counts as positive), and the distance (normalized units) from the true origin
    to the predicted line, None unless both joints are revolute."""
    pm = pred.magnitude if pred.magnitude != 0 else 1.0
    gm = gt.magnitude if gt.magnitude != 0 else 1.0
    axis = float(axis_error_deg([pred.axis], [pm], [gt.axis], [gm])[0])
    both_revolute = pred.type == REVOLUTE and gt.type == REVOLUTE
    return axis, (line_distance(gt.origin, pred.origin, pred.axis) if both_revolute else None)


def joint_matches(pred: MotionParams, gt: MotionParams, axis_deg: float = SUCCESS_AXIS_DEG,
                  origin: float = SUCCESS_ORIGIN) -> bool:
    """The predicted joint is the true one: same type, canonical axes within ``axis_deg``
    (signed: the opposite direction is another motion) and, for a revolute joint, the true
    origin within ``origin`` of the predicted line. A magnitude of 0 counts as positive (a
    candidate tested at rest keeps its direction)."""
    if pred.type != gt.type:
        return False
    axis, hinge = joint_errors(pred, gt)
    return axis <= axis_deg and (hinge is None or hinge <= origin)


# The conditions of success in the order they are checked: the first that fails is the reason.
FAILURE_REASONS = ("part", "type", "axis", "hinge_line")


def failure_reason(pred_moving, gt_moving, pred: MotionParams, gt: MotionParams) -> str | None:
    """Why one answer is not a success, or None when it is: "part" (the set of moving parts,
    (P,) bool each, is not exactly right), "type", "axis" (over :data:`SUCCESS_AXIS_DEG`) or
    "hinge_line" (the true origin over :data:`SUCCESS_ORIGIN` from the predicted hinge line),
    the first of :data:`FAILURE_REASONS` that fails."""
    if not np.array_equal(np.asarray(pred_moving, bool), np.asarray(gt_moving, bool)):
        return "part"
    if pred.type != gt.type:
        return "type"
    axis, hinge = joint_errors(pred, gt)
    if axis > SUCCESS_AXIS_DEG:
        return "axis"
    if hinge is not None and hinge > SUCCESS_ORIGIN:
        return "hinge_line"
    return None


def is_success(pred_moving, gt_moving, pred: MotionParams, gt: MotionParams) -> bool:
    """Success of one answer: the set of moving parts ((P,) bool each) exactly right and
    :func:`joint_matches` at the success tolerances (:func:`failure_reason` is None)."""
    return failure_reason(pred_moving, gt_moving, pred, gt) is None
