"""Hand edits of a joint: the fixes a person makes to a wrong answer, one click each.

The add-on's fix buttons (``blender_addon/joint_fix.py``) move data in and out of Blender; what
the new joint is comes from here:

- :func:`snap_axis`: the axis put on a given direction (one of the object's X / Y / Z), the sign
  of the current axis kept, the line still through the pivot.
- :func:`edge_joints` and :func:`next_edge`: the lines of the part's box that a joint of the
  current type can use (``joint_candidates``: revolute about the box's edges and centre lines,
  prismatic along its axes), each in the direction that does not drive the part into the body;
  a press goes to the line nearest the current joint, the next press to the line after it.
- :func:`move_pivot`: the same joint through another point (the selected vertex).
- :func:`switch_type`: revolute <-> prismatic about / along the same axis, the magnitude
  converted so the part's farthest point moves as far (a turn by ``t`` moves a point at distance
  ``r`` from the axis by ``2 r sin(t / 2)``).

numpy only. Any frame and length unit for :func:`snap_axis`, :func:`move_pivot` and
:func:`switch_type`; the normalized frame for :func:`edge_joints` (its grid and thresholds are in
normalized units).
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry.motion import PRISMATIC, REVOLUTE, MotionParams
from ..refinement.joint_candidates import DEFAULT_MAGNITUDE, JointCandidate, joint_candidates
from ..refinement.snap import candidate_cost, line_distance

__all__ = ["BOX_KINDS", "SAME_LINE_DEG", "SAME_LINE_DISTANCE", "edge_joints", "move_pivot", "next_edge",
           "on_line", "snap_axis", "snapped", "switch_type"]

SAME_LINE_DEG = 1.0      # a joint this close in angle to a line (and on it) lies on that line
SAME_LINE_DISTANCE = 2e-3  # normalized units


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"a direction must be a finite non-zero vector, got {v.tolist()}")
    return v / n


def snap_axis(motion: MotionParams, direction) -> MotionParams:
    """``motion`` with its axis on ``direction`` (3,), signed to agree with the current axis (so
    the part keeps turning / sliding the same way; ``+direction`` when they are perpendicular),
    through the same origin, with the same magnitude."""
    d = _unit(direction)
    if float(d @ motion.axis) < -1e-9:
        d = -d  # (a negative magnitude stays negative: the same way again)
    return MotionParams(motion.type, d, motion.origin, motion.magnitude)


def move_pivot(motion: MotionParams, point) -> MotionParams:
    """The same joint about / along the same axis through ``point`` (3,)."""
    return MotionParams(motion.type, motion.axis, np.asarray(point, dtype=np.float64), motion.magnitude)


def _direction(motion: MotionParams) -> np.ndarray:
    """The way the part moves: the axis, reversed for a negative magnitude."""
    return motion.axis if motion.magnitude >= 0 else -motion.axis


def _reach(part_points, motion: MotionParams) -> float:
    """Largest distance of a part point (N, 3) from the line of ``motion``."""
    p = np.asarray(part_points, dtype=np.float64).reshape(-1, 3) - motion.origin
    if len(p) == 0:
        raise ValueError("the moving part has no points")
    return float(np.linalg.norm(p - np.outer(p @ motion.axis, motion.axis), axis=1).max())


def switch_type(motion: MotionParams, part_points) -> MotionParams:
    """The other joint type with the same axis and origin, the magnitude converted.

    Revolute ``t`` radians -> prismatic ``2 r sin(|t| / 2)`` (``2 r`` past a half turn) with the
    sign of ``t``, ``r`` the largest distance of a part point (N, 3) from the axis: the slide
    moves the part's farthest point as far as the turn did. Prismatic ``d`` -> revolute
    ``2 asin(|d| / 2 r)``, at most a half turn: the inverse for turns up to a half turn. A part
    on its axis (``r`` = 0) has no distance to match and gets a quarter turn."""
    r = _reach(part_points, motion)
    sign = 1.0 if motion.magnitude >= 0 else -1.0
    t = abs(motion.magnitude)
    if motion.type == REVOLUTE:
        distance = 2.0 * r * (math.sin(t / 2.0) if t < math.pi else 1.0)
        return MotionParams(PRISMATIC, motion.axis, motion.origin, sign * distance)
    if r < 1e-12:
        angle = math.pi / 2.0 if t > 0 else 0.0
    else:
        angle = 2.0 * math.asin(min(1.0, t / (2.0 * r)))
    return MotionParams(REVOLUTE, motion.axis, motion.origin, sign * angle)


BOX_KINDS = ("edge", "centre", "slide")


def edge_joints(part_points, body_points, motion: MotionParams) -> list:
    """The lines of the part's box a joint of ``motion.type`` can use, one :class:`JointCandidate`
    each, in ``joint_candidates``' order (revolute: box edges, then centre lines; prismatic: the
    box axes).

    ``part_points`` (M, 3), ``body_points`` (B, 3): rest-state surface samples, normalized frame;
    ``motion``: the current joint (normalized frame), whose magnitude is the one tested
    (``DEFAULT_MAGNITUDE`` when it is zero). Of a line's two directions the one that drives the
    part into the body less is kept, the way the part moves now when both pass; a line blocked both
    ways is left out, unless every line is (then each keeps its less blocked direction)."""
    magnitude = abs(motion.magnitude) or DEFAULT_MAGNITUDE[motion.type]
    # The box's own lines only (the add-on's Snap to Part Edge walks them); the slab and
    # attachment lines of joint_candidates are refinement's.
    cands = [c for c in joint_candidates(part_points, body_points, {motion.type: magnitude})
             if c.motion.type == motion.type and c.kind in BOX_KINDS]
    lines = []
    for a, b in zip(cands[::2], cands[1::2], strict=True):  # joint_candidates lists each line + then -
        assert np.allclose(a.motion.axis, -b.motion.axis), "candidates come in direction pairs"
        passing = [c for c in (a, b) if not c.blocked]
        if len(passing) == 2:
            pick = a if float(a.motion.axis @ _direction(motion)) >= 0 else b
        else:
            pick = passing[0] if passing else min((a, b), key=lambda c: c.penetration)
        lines.append(pick)
    open_lines = [c for c in lines if not c.blocked]
    return open_lines or lines


def on_line(candidate: JointCandidate, motion: MotionParams) -> bool:
    """Whether ``motion`` lies on ``candidate``'s line (parallel, either sign; a revolute joint
    also through it); normalized frame."""
    cos = abs(float(candidate.motion.axis @ motion.axis))
    if cos < math.cos(math.radians(SAME_LINE_DEG)):
        return False
    if motion.type == PRISMATIC:
        return True
    return line_distance(motion.origin, candidate.motion.origin, candidate.motion.axis) < SAME_LINE_DISTANCE


def next_edge(lines: list, motion: MotionParams) -> int:
    """Index into ``lines`` (from :func:`edge_joints`) of the line to snap ``motion`` to: the one
    after the line it lies on in that line's direction (wrapping round); the line itself when
    ``motion`` lies on it the other way (the blocked way, so the press turns it round); else the
    nearest line (``snap.candidate_cost``: the angle between the lines whichever their
    directions, the distance from its origin, a hinge edge's contact)."""
    if not lines:
        raise ValueError("the part's box gives no line for this joint type")
    for i, c in enumerate(lines):
        if on_line(c, motion):
            same_way = float(c.motion.axis @ _direction(motion)) > 0
            return (i + 1) % len(lines) if same_way else i
    # The line is what the user sees; the direction was chosen by the body, not by them.
    costs = [candidate_cost(c, motion, 1.0, flip_cost=0.0) for c in lines]
    return int(np.argmin(costs))


def snapped(candidate: JointCandidate, motion: MotionParams) -> MotionParams:
    """``candidate``'s line and direction with ``motion``'s magnitude (its size, the sign the
    candidate's direction was tested with)."""
    return MotionParams(motion.type, candidate.motion.axis, candidate.motion.origin, abs(motion.magnitude))
