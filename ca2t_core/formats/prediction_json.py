"""The prediction JSON: one codec for what ``ca2t transfer --json`` writes, what the add-on stores
on a transferred object (``ca2t.prediction_json``), and what ``Predictor`` results turn into.

    d = encode(prediction)                  # Predictor's Prediction -> the JSON dict
    text = pack(d)                          # as stored on a Blender object: face lists packed
    text = packed(prediction, poly_parts, split)   # the same text, without the face lists between
    d = unpack(text)                        # back, every part's ``faces`` in place; checks ``format``
    check(d)                                # a dict read from a file: refused with the reason

The layout (docs/conventions.md, "The prediction JSON"): ``format`` (:data:`FORMAT`), ``motion``
(the caller's frame: Blender world coordinates of the mesh for the add-on and ``ca2t transfer``),
``motion_normalized`` (the same in the normalized object frame), ``pose`` (camera, degrees),
``parts`` [{``faces``, ``probability``, ``movable_share``, ``moving``[, ``split``]}],
``normalization`` (``center``, ``scale``), ``hypotheses`` (ranked, best first; absent
unrefined), ``refine_settings`` (every tuning value refinement ran with, null unrefined) and
``masks`` (where the object and moving-part masks refinement scored against came from,
``{"object": ..., "part": ...}``; not the masks themselves; absent where refinement drew no
render, and in predictions written before the field, which read the same).
``confidence`` (the chance that the first hypothesis is right, ``refinement.confidence``; null
without a calibration or unrefined; a file written before the key reads as null:
:func:`confidence_of`).

A dict without ``format`` was written before the field existed (a .blend saved by an earlier
version, an older ``--json``): its fields are the same, so it is read as it is. A ``format`` of
another kind or a newer version is refused with what to do. Standard library and numpy only
(Blender's Python imports this).
"""
from __future__ import annotations

import base64
import json
import zlib

import numpy as np

from ..errors import InputError

__all__ = ["FORMAT", "FORMAT_NAME", "FORMAT_VERSION", "check", "confidence_of", "dumps", "encode", "pack", "packed",
           "unpack"]

FORMAT_NAME = "ca2t-prediction"
FORMAT_VERSION = 1
FORMAT = f"{FORMAT_NAME}/{FORMAT_VERSION}"
_PACKED = "int32-zlib-base64"   # ``face_parts``: the part of every polygon, int32, zlib, base64


def encode(prediction, faces: bool = True) -> dict:
    """The JSON dict of a ``model.predictor.Prediction`` (plain JSON types). ``faces=False``
    leaves out each part's face list (:func:`packed` stores them as one array)."""
    parts = []
    for p in range(len(prediction.moving_parts)):
        part = {"faces": np.flatnonzero(prediction.face_parts == p).tolist()} if faces else {}
        part.update({"probability": float(prediction.part_probabilities[p]),
                     "movable_share": float(prediction.part_movable_share[p]),
                     "moving": bool(prediction.moving_parts[p])})
        parts.append(part)
    out = {"format": FORMAT, "motion": prediction.motion.to_dict(),
           "motion_normalized": prediction.motion_normalized.to_dict(), "pose": prediction.pose.to_dict(),
           "parts": parts, "normalization": prediction.normalization.to_dict()}
    if prediction.hypotheses:
        out["hypotheses"] = [h.to_dict() for h in prediction.hypotheses]
    settings = getattr(prediction, "refine_settings", None)
    out["refine_settings"] = None if settings is None else settings.to_dict()
    masks = getattr(prediction, "masks", None)
    if masks is not None:
        out["masks"] = masks.to_dict()
    confidence = getattr(prediction, "confidence", None)
    out["confidence"] = None if confidence is None else float(confidence)
    return out


def confidence_of(d: dict):
    """The prediction's ``confidence`` (float in [0, 1]) or None: null, or a prediction written
    before the key (an older ``--json``, a .blend saved by an earlier version)."""
    value = d.get("confidence") if isinstance(d, dict) else None
    return None if value is None else float(value)


def check(d) -> dict:
    """``d`` when it is a prediction this version reads (see the module docstring), else an
    ``InputError`` that says why."""
    if not isinstance(d, dict):
        raise InputError(f"not a CA2T prediction (a JSON {type(d).__name__}, not an object)")
    fmt = d.get("format")
    if fmt is None:
        return d  # written before the field: the same layout
    name, _, version = str(fmt).partition("/")
    if name != FORMAT_NAME or not version.isdigit():
        raise InputError(f"not a CA2T prediction: its format is {fmt!r}, not {FORMAT!r}")
    if int(version) > FORMAT_VERSION:
        raise InputError(f"the prediction is of format {fmt}, newer than this version reads ({FORMAT}); "
                         "update CA2T, or run Transfer again to predict anew")
    return d


def pack(d: dict) -> str:
    """The prediction dict as stored on the object: each part's ``faces`` list is replaced by
    one ``face_parts`` array (the part of every polygon, int32, zlib, base64), a few KB where
    the lists took 652 KB at 95k faces. :func:`unpack` gives the dict back."""
    d = json.loads(json.dumps(d))  # a copy
    parts = d.get("parts", [])
    if parts and all("faces" in p for p in parts):
        n = sum(len(p["faces"]) for p in parts)
        ids = np.full(n, -1, np.int32)
        for i, p in enumerate(parts):
            ids[np.asarray(p.pop("faces"), dtype=np.int64)] = i
        d["face_parts"] = _packed_ids(ids)
    return json.dumps(d)


def packed(prediction, poly_parts, split, labels=None) -> str:
    """``pack`` of the prediction with each part's ``faces`` the polygons ``poly_parts``
    (n_polygons,) assigns it and ``split`` (P,) bool (whether the add-on split it off), without
    the per-part face lists in between (a million faces: the lists and their JSON copy took a
    second). The same text, character for character. ``labels``: one row text per hypothesis,
    stored as its ``label``."""
    d = json.loads(json.dumps(encode(prediction, faces=False)))  # the JSON types, as pack's copy
    for i, part in enumerate(d.get("parts", [])):
        part["split"] = bool(split[i])
    for h, label in zip(d.get("hypotheses", []) if labels is not None else [], labels or [], strict=True):
        h["label"] = label
    if d.get("parts"):
        d["face_parts"] = _packed_ids(np.asarray(poly_parts, dtype=np.int32))
    return json.dumps(d)


def unpack(text: str) -> dict:
    """The stored prediction (:func:`pack`'s text) with every part's ``faces`` (polygon indices)
    back in place; refused (``InputError``) when :func:`check` refuses it. Empty text: ``{}``."""
    d = check(json.loads(text or "{}"))
    stored = d.pop("face_parts", None)
    if stored is not None:
        if stored.get("encoding") != _PACKED:
            raise InputError(f"the stored prediction's faces are packed as {stored.get('encoding')!r}, "
                             f"which this version does not read; run Transfer again")
        ids = np.frombuffer(zlib.decompress(base64.b64decode(stored["data"])), np.int32)
        for i, p in enumerate(d.get("parts", [])):
            p["faces"] = np.flatnonzero(ids == i).tolist()
    return d


def dumps(d: dict) -> str:
    """The text of a prediction file (``ca2t transfer --json``)."""
    return json.dumps(d, indent=1)


def _packed_ids(ids: np.ndarray) -> dict:
    return {"encoding": _PACKED, "data": base64.b64encode(zlib.compress(ids.tobytes(), 6)).decode()}
