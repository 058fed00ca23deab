"""The words of a hypothesis row: which part moves and how, as the photo shows it ("Door (part
2): hinge on its left edge", "Part 3: slide out"), computed once at Transfer from the mesh the
prediction was made on. Pure numpy over the mesh's arrays, so that ``apply`` (which stores the
rows with the prediction) and ``hypotheses`` (which lists them) both use it without importing
each other.
"""
from __future__ import annotations

import numpy as np

__all__ = ["BOX_TRIANGLES", "CENTRE_SHARE", "hypothesis_labels", "motion_words", "part_words"]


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
    if all(abs(offset @ v) < CENTRE_SHARE * s for v, s in zip((right, up, back), size, strict=True)):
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
