"""Snapping: the network's free-number joint replaced by the geometric candidate it meant.

The network regresses axis, origin and magnitude; ``joint_candidates`` lists the joints the
part's geometry allows. Each unblocked candidate gets a cost against the network's output
(:func:`candidate_cost`): the angle between the axes (signed: a flipped axis is another motion),
the distance from the predicted origin to the candidate's line (revolute), the type probability,
and for hinge edges how little of the edge lies along the body. :func:`snap_motion` takes the
cheapest candidate within ``tolerance`` degrees of the predicted axis and keeps the raw
prediction where there is none, so odd parts keep the network's answer. The snapped joint keeps
the predicted magnitude (and, should the type change, the candidate's tested one).

The costs' scales and the tolerance are the fields of :class:`SnapSettings` (defaults: the
constants below), which ``RefineSettings.snap`` carries.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.motion import REVOLUTE, MotionParams
from .joint_candidates import EDGE_KINDS, JointCandidate

__all__ = ["ANGLE_SCALE_DEG", "CENTRE_COST", "CONTACT_WEIGHT", "DEFAULT_SNAP", "FLIP_COST", "ORIGIN_SCALE",
           "SNAP_TOLERANCE_DEG", "SnapResult", "SnapSettings", "axis_angle_deg", "candidate_cost", "line_distance",
           "ranked_candidates", "snap_motion", "snapped_motion"]

SNAP_TOLERANCE_DEG = 35.0     # a 30-degree tilt still snaps; the frame diagonal (54.7) does not
ANGLE_SCALE_DEG = 25.0       # cost 1 per this many degrees between the axes
ORIGIN_SCALE = 0.25          # cost 1 per this distance (normalized units) from the predicted origin
CONTACT_WEIGHT = 0.3         # cost of a hinge edge that touches the body nowhere
FLIP_COST = 1.5             # the opposite direction of a line the network found (a sign error)
CENTRE_COST = 0.3            # a line through the part's centre (knob, dial): a little less likely than an edge


@dataclass(frozen=True)
class SnapSettings:
    """The tuning values of snapping (:func:`candidate_cost`, :func:`ranked_candidates`):
    ``tolerance_deg`` (snap within this angle of the predicted axis), cost 1 per
    ``angle_scale_deg`` degrees and per ``origin_scale`` (normalized units) from the predicted
    origin, ``contact_weight`` (a hinge edge touching the body nowhere), ``flip_cost`` (the
    opposite direction of a line), ``centre_cost`` (a line through the part's centre)."""

    tolerance_deg: float = SNAP_TOLERANCE_DEG
    angle_scale_deg: float = ANGLE_SCALE_DEG
    origin_scale: float = ORIGIN_SCALE
    contact_weight: float = CONTACT_WEIGHT
    flip_cost: float = FLIP_COST
    centre_cost: float = CENTRE_COST


DEFAULT_SNAP = SnapSettings()


@dataclass(frozen=True)
class SnapResult:
    """The joint chosen for one part: ``motion`` (canonical, normalized frame), the ``candidate``
    it came from (None: the raw prediction kept), its ``cost`` and ``angle_deg`` to the
    predicted axis."""

    motion: MotionParams
    candidate: JointCandidate | None
    cost: float
    angle_deg: float

    @property
    def snapped(self) -> bool:
        return self.candidate is not None


def axis_angle_deg(a, b) -> float:
    """Angle in degrees (0..180) between two 3-vectors."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return float(np.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), float(a @ b))))


def line_distance(point, origin, axis) -> float:
    """Distance from ``point`` (3,) to the line through ``origin`` along unit ``axis``."""
    d = np.asarray(point, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    return float(np.linalg.norm(d - (d @ axis) * axis))


def candidate_cost(candidate: JointCandidate, predicted: MotionParams, type_probability: float,
                   origin_weight: float = 1.0, flip_cost: float | None = None,
                   settings: SnapSettings = DEFAULT_SNAP) -> float:
    """Disagreement of ``candidate`` with the network's ``predicted`` motion (canonical sign),
    whose type has probability ``type_probability``; lower is better. ``origin_weight`` scales
    the origin term (an alternative part was not what the network located). ``flip_cost``: None
    scores the signed angle between the axes; a number scores the angle between the lines plus
    that cost when the direction is the opposite one. ``settings``: the scales (:class:`SnapSettings`)."""
    m = candidate.motion
    angle = axis_angle_deg(m.axis, predicted.axis)
    if flip_cost is None:
        cost = angle / settings.angle_scale_deg
    else:
        cost = min(angle, 180.0 - angle) / settings.angle_scale_deg + (flip_cost if angle > 90.0 else 0.0)
    p_type = type_probability if m.type == predicted.type else 1.0 - type_probability
    cost += -math.log(max(p_type, 1e-4))
    if m.type == REVOLUTE:
        if predicted.type == REVOLUTE:
            cost += origin_weight * line_distance(predicted.origin, m.origin, m.axis) / settings.origin_scale
        cost += (settings.contact_weight * (1.0 - candidate.contact) if candidate.kind in EDGE_KINDS
                 else settings.centre_cost)
    return cost


def ranked_candidates(candidates, predicted: MotionParams, type_probability: float,
                      tolerance: float | None = None, signed: bool = True,
                      origin_weight: float = 1.0, settings: SnapSettings = DEFAULT_SNAP) -> list:
    """[(cost, candidate)] of the unblocked candidates within ``tolerance`` degrees (None:
    ``settings.tolerance_deg``) of the predicted axis, cheapest first. ``signed=False`` also
    admits the opposite direction of a line (the network's sign wrong), measured as the angle
    between the lines, at ``settings.flip_cost``."""
    tolerance = settings.tolerance_deg if tolerance is None else tolerance
    out = []
    for c in candidates:
        if c.blocked:
            continue
        angle = axis_angle_deg(c.motion.axis, predicted.axis)
        if (angle if signed else min(angle, 180.0 - angle)) > tolerance:
            continue
        out.append((candidate_cost(c, predicted, type_probability, origin_weight,
                                   None if signed else settings.flip_cost, settings), c))
    out.sort(key=lambda t: t[0])
    return out


def snapped_motion(candidate: JointCandidate, predicted: MotionParams) -> MotionParams:
    """The candidate's joint with the predicted magnitude (its own tested one for another type)."""
    m = candidate.motion
    mag = predicted.magnitude if m.type == predicted.type else m.magnitude
    return MotionParams(m.type, m.axis, m.origin, abs(mag)).canonical()


def snap_motion(predicted: MotionParams, type_probability: float, candidates,
                tolerance: float | None = None, settings: SnapSettings = DEFAULT_SNAP) -> SnapResult:
    """The cheapest unblocked candidate within ``tolerance`` degrees (signed; None:
    ``settings.tolerance_deg``) of the predicted axis, or the raw ``predicted`` motion when none is."""
    ranked = ranked_candidates(candidates, predicted, type_probability, tolerance, settings=settings)
    if not ranked:
        return SnapResult(predicted.canonical(), None, math.inf, math.nan)
    cost, best = ranked[0]
    return SnapResult(snapped_motion(best, predicted), best, cost,
                      axis_angle_deg(best.motion.axis, predicted.axis))
