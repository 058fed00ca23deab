"""The runners-up of a transfer: the ranked hypotheses refinement kept, one click away.

The stored prediction (``ca2t.prediction_json``) holds ``hypotheses`` (best first, each with its
moving parts, its joint and camera in the normalized frame and its score: ``refine.Hypothesis``)
and ``active_hypothesis``, the one the scene shows (0 after Transfer). :func:`use_hypothesis`
puts another one on the joint being edited: the part split (again, when the hypothesis moves
other candidate parts), the pivot, the keys, the axis arrow and the camera fields follow, and
``motion`` / ``pose`` of the stored prediction become the hypothesis's, so Reset to Prediction
goes back to it. With several joints a hypothesis that moves other parts than the joint's is
skipped: the other joints' parts stay as they are.
"""
from __future__ import annotations

import json

import numpy as np

from ca2t_core.errors import InputError

from .hypothesis_words import hypothesis_labels, motion_words, part_words  # noqa: F401  (the rows' words)


def stored(body) -> tuple:
    """(hypotheses, active index) of the joint ``body``'s fields hold; ([], 0) when it has none
    (refinement off, or a result from before hypotheses were stored)."""
    try:
        d = json.loads(body.ca2t.prediction_json or "{}")
    except ValueError:
        return [], 0
    hyps = d.get("hypotheses") or []
    return hyps, int(d.get("active_hypothesis", 0)) if hyps else 0


def confidence_text(body):
    """What the Hypotheses panel says of the first answer's chance of being right, from the
    stored prediction's ``confidence``: "Answer 1: 72%, likely right" or "Answer 1: 31%, check
    the next hypotheses"; None without one (no calibration, Refine off, an older result)."""
    from ca2t_core.formats.prediction_json import confidence_of
    from ca2t_core.refinement.confidence import confidence_words
    try:
        p = confidence_of(json.loads(body.ca2t.prediction_json or "{}"))
    except (TypeError, ValueError):
        return None
    return None if p is None else f"Answer 1: {100 * p:.0f}%, {confidence_words(p)}"


# ---- what a row says: which part moves and how, and the score that ranks it --------------------


def row_label(h) -> str:
    """What the hypothesis's row says (stored at transfer; older results: the kind of joint)."""
    from ca2t_core.refinement.refine import hypothesis_label
    return h.get("label") or hypothesis_label(h)


def score_text(h) -> str:
    """The score that ranks the hypotheses, as its row and the report show it: "score 26.70"."""
    score = float(h.get("score", float("nan")))
    return f"score {score:.2f}" if np.isfinite(score) else "not scored"


def ranked(hyps) -> list:
    """Indices of ``hyps`` best first by their ``score`` (the order rows are listed and numbered
    in, and Next Hypothesis walks)."""
    def key(i):
        score = float(hyps[i].get("score", float("-inf")))
        return -score if np.isfinite(score) else float("inf")
    return sorted(range(len(hyps)), key=key)


def _split(body) -> np.ndarray:
    return np.array([item.moving for item in body.ca2t.parts], bool)


def _parts_of(hyp, n: int):
    """(n,) bool of the hypothesis's moving parts, or None when it names a part outside 0..n-1
    (an earlier joint's part, for a joint added from a photo)."""
    ids = np.asarray(hyp["moving_parts"], dtype=np.int64)
    if len(ids) == 0 or ids.max() >= n or ids.min() < 0:
        return None
    out = np.zeros(n, bool)
    out[ids] = True
    return out


def usable(body) -> list:
    """Indices of the stored hypotheses that can be put on the joint being edited."""
    hyps, _ = stored(body)
    current, several = _split(body), len(body.ca2t.joints) > 1
    out = []
    for i, h in enumerate(hyps):
        parts = _parts_of(h, len(current))
        if parts is None or not parts.any() or parts.all():
            continue
        if several and not np.array_equal(parts, current):
            continue
        out.append(i)
    return out


def next_index(body) -> int:
    """The usable hypothesis after the active one (wrapping round)."""
    hyps, active = stored(body)
    ok = usable(body)
    if len(hyps) < 2 or not ok or ok == [active]:
        raise InputError("this result has no other hypothesis: transfer again with Refine on "
                         "(it keeps the runners-up)" if len(hyps) < 2 else
                         "the other hypotheses move other parts, which would take another "
                         "joint's part: Revert, then transfer again with one joint")
    order = ranked(hyps)
    rank = {i: k for k, i in enumerate(order)}
    ok = sorted(ok, key=rank.get)
    later = [i for i in ok if rank[i] > rank.get(active, -1)]
    return later[0] if later else ok[0]


def use_hypothesis(context, body, index: int) -> dict:
    """Put stored hypothesis ``index`` on the joint ``body``'s fields hold; returns it."""
    from ca2t_core.editing import articulation_plan as plan
    from ca2t_core.geometry.camera import CameraPose
    from ca2t_core.geometry.frame import Normalization
    from ca2t_core.geometry.motion import MotionParams

    from . import apply, records
    r = body.ca2t
    if r.part is None:
        raise InputError(f"the part of '{body.name}' was deleted: Revert, then run Transfer again")
    hyps, _ = stored(body)
    if not 0 <= index < len(hyps):
        raise InputError(f"there is no hypothesis {index + 1}; this result has {len(hyps)}")
    if index not in usable(body):
        raise InputError(f"hypothesis {index + 1} moves other parts than this joint's; with "
                         "several joints each keeps its part")
    d = json.loads(r.prediction_json)
    h = hyps[index]
    normalized = MotionParams.from_dict(h["motion"]).canonical()
    motion = Normalization.from_dict(d["normalization"]).motion_from_normalized(normalized).canonical()
    pose = CameraPose.from_dict(h["pose"])
    d.update(motion=motion.to_dict(), motion_normalized=normalized.to_dict(), pose=pose.to_dict(),
             active_hypothesis=int(index))
    parts = _parts_of(h, len(r.parts))
    with records.suspended_updates():
        r.prediction_json = json.dumps(d)
        r.motion_type, r.axis, r.magnitude, r.pivot = motion.type, motion.axis, motion.magnitude, motion.origin
        r.azimuth, r.elevation, r.inplane = records.pose_angles(pose)
        r.fov, r.cam_distance = pose.fov, pose.distance
    if not np.array_equal(parts, _split(body)):
        apply.resplit(context, body, parts)  # splits again with this motion and pivot rule
    else:
        part = r.part
        local = np.array([v.co for v in part.data.vertices]) + np.array(r.mesh_pivot)
        with records.suspended_updates():
            r.pivot = plan.pivot_point(motion, local)
        apply.rekey(body, context.scene)
    records.store_active(body)
    return h
