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


def stored(body) -> tuple:
    """(hypotheses, active index) of the joint ``body``'s fields hold; ([], 0) when it has none
    (refinement off, or a result from before hypotheses were stored)."""
    try:
        d = json.loads(body.ca2t.prediction_json or "{}")
    except ValueError:
        return [], 0
    hyps = d.get("hypotheses") or []
    return hyps, int(d.get("active_hypothesis", 0)) if hyps else 0


# ---- what a row says: which part moves and how, and the score that ranks it --------------------


def part_words(ids, names=()) -> str:
    """The moving candidate parts as the Candidate Parts panel numbers them (from 1): "Part 2",
    "Door (part 2)" when the part came from an object of that name, "Parts 1, 3"."""
    ids = [int(i) for i in ids]
    if len(ids) == 1:
        i = ids[0]
        name = names[i] if i < len(names) else ""
        return f"{name} (part {i + 1})" if name else f"Part {i + 1}"
    return "Parts " + ", ".join(str(i + 1) for i in ids)


BOX_TRIANGLES = 65536  # about this many of the mesh's triangles give the parts' boxes for the words
CENTRE_SHARE = 0.35  # a hinge this near the part's centre (share of its half size) turns it about it


def motion_words(points, motion, camera) -> str:
    """How a part moves as the photo shows it: "hinge on its left edge", "turns about its
    centre", "slide out", "slide left" ... ``points`` (N, 3) the part at rest, ``motion`` a
    ``MotionParams`` and ``camera`` the (4, 4) camera matrix_world, both in the points' frame
    (the camera's X is the picture's right, Y its up, Z towards the viewer)."""
    right, up, back = (np.asarray(camera, dtype=np.float64)[:3, k] for k in range(3))
    right, up, back = (v / max(np.linalg.norm(v), 1e-12) for v in (right, up, back))
    axis = np.asarray(motion.axis, dtype=np.float64)
    axis = axis / max(np.linalg.norm(axis), 1e-12)
    if motion.type == "prismatic":
        d = axis * (1.0 if motion.magnitude >= 0 else -1.0)
        k = int(np.argmax(np.abs([d @ right, d @ up, d @ back])))
        positive = [d @ right, d @ up, d @ back][k] > 0
        return "slide " + [("left", "right"), ("down", "up"), ("in", "out")][k][int(positive)]
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return "hinge"
    centre = (points.min(0) + points.max(0)) / 2
    origin = np.asarray(motion.origin, dtype=np.float64)
    foot = origin + ((centre - origin) @ axis) * axis
    offset = centre - foot  # from the hinge to the part's centre
    size = [max(np.abs((points - centre) @ v).max(), 1e-9) for v in (right, up, back)]
    if all(abs(offset @ v) < CENTRE_SHARE * s for v, s in zip((right, up, back), size)):
        return "turns about its centre"
    k = int(np.argmax(np.abs([axis @ right, axis @ up, axis @ back])))
    # A thick part has a front and a back edge on each side (the hinge is on one of them).
    depth = "" if abs(offset @ back) < CENTRE_SHARE * size[2] else (" front" if offset @ back < 0 else " back")
    if k == 1:  # an upright hinge: on the part's left or right
        return "hinge on its " + ("left" if offset @ right > 0 else "right") + depth + " edge"
    if k == 0:  # a level hinge across the picture: at the part's top or bottom
        return "hinge on its " + ("bottom" if offset @ up > 0 else "top") + depth + " edge"
    return "turns facing the camera"


def hypothesis_labels(vertices, triangles, face_parts, hypotheses, normalization, names=()) -> list:
    """One row text per stored hypothesis dict (``Hypothesis.to_dict``): "Door (part 2): hinge
    on its left edge", "Part 3: slide out". ``vertices`` (V, 3) / ``triangles`` (T, 3) the mesh
    the prediction was made on (world), ``face_parts`` (T,) its candidate part per triangle,
    ``normalization`` the prediction's; each hypothesis's motion and camera are in its
    normalized frame. Rows that would read the same get the refinement's kind in brackets."""
    from ca2t_core.editing import articulation_plan as plan
    from ca2t_core.geometry.camera import CameraPose
    from ca2t_core.geometry.motion import MotionParams
    from ca2t_core.refinement.refine import hypothesis_label
    face_parts = np.asarray(face_parts, dtype=np.int64)
    vertices, triangles = np.asarray(vertices), np.asarray(triangles)
    boxes = {}
    # A strided sample of the triangles places a part well enough for the words (a million-face
    # mesh is not scanned once per part); a part too small to be in it is looked up in full.
    sample = np.arange(0, len(face_parts), max(1, len(face_parts) // BOX_TRIANGLES))
    sample_parts = face_parts[sample]

    def box(p):  # (2, 3) min / max corner of candidate part p, or None; once per part
        if p not in boxes:
            index = sample[sample_parts == p]
            if len(index) < 64:
                index = np.flatnonzero(face_parts == p)
            tris = triangles[index]
            pts = vertices[tris.reshape(-1)] if len(tris) else None
            boxes[p] = None if pts is None else np.stack([pts.min(0), pts.max(0)])
        return boxes[p]

    texts = []
    for h in hypotheses:
        ids = sorted(int(i) for i in h.get("moving_parts", []))
        found = [b for b in (box(p) for p in ids) if b is not None]
        if found:  # the corners of the moving parts' box: all the words need of them
            lo, hi = np.min([b[0] for b in found], 0), np.max([b[1] for b in found], 0)
            points = np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]]
                               for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        else:
            points = np.zeros((0, 3))
        motion = normalization.motion_from_normalized(MotionParams.from_dict(h["motion"])).canonical()
        camera = plan.camera_matrix_world(CameraPose.from_dict(h["pose"]), normalization)
        how = motion_words(points, motion, camera)
        if h.get("source") == "network":
            how += " (network's axis)"
        texts.append(f"{part_words(ids, names)}: {how}")
    plain = list(texts)
    for i, text in enumerate(plain):
        same = [j for j, t in enumerate(plain) if t == text]
        if len({hypothesis_label(hypotheses[j]) for j in same}) > 1:  # the kinds tell them apart
            texts[i] = f"{text} ({hypothesis_label(hypotheses[i]).lower()})"
    seen = {}
    for i, text in enumerate(texts):
        seen[text] = seen.get(text, 0) + 1
        if seen[text] > 1:
            texts[i] = f"{text}, alternative {seen[text]}"
    return texts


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
