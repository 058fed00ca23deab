"""Refinement after the network: snap the joint to the part's geometry, then check the
hypotheses (part x joint x magnitude) against the photo and rank them.

    hypotheses = refine(points, labels, part_probabilities, moving, motion, type_probability,
                        pose, image=..., object_mask=None, part_mask=None, mode="full")

``mode``: "snap" (the network's parts, its joint snapped by ``snap``; the raw prediction is the
runner-up) or "full" (also render-and-compare: alternative parts, each part's nearest joints in
either direction, the camera and the magnitude refined by ``render_compare``; ranked by how well
they explain the photo plus a small prior for agreeing with the network). The first hypothesis
is the answer, the rest are runners-up. Everything is in the normalized frame.

Where the photo does not decide, the network's answer stands: each hypothesis keeps the
network's magnitude unless another raises the render score by :data:`MAGNITUDE_GAIN` (a
silhouette barely says how far a door is open; a moving-part mask, the model's own or given, does,
and then the render decides). About 1,000 renders of 64 px at 2048 points per image (0.3-0.6 s
on one core).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry.camera import CameraPose
from ..geometry.motion import REVOLUTE, MotionParams
from .joint_candidates import BodyGrid, joint_candidates
from .render_compare import ArticulatedScene, Targets, View, default_magnitudes, magnitude_sweep, refine_view
from .snap import SNAP_TOLERANCE_DEG, ranked_candidates, snap_motion, snapped_motion

MODES = ("raw", "snap", "full")
ALTERNATIVE_PARTS = 6         # single parts tried besides the network's moving set
# Candidate lines per part set (both directions each), cheapest first. With the true camera and
# true masks (60 held-out images, generator seed 424242) 12 lines gave success 73%, 30 lines 85%
# (with the prior at 0.005): the true line was often past the twelfth.
JOINTS_PER_PART = 30
# Lines this far (degrees, between the lines) from the network's axis are hypotheses of
# render-and-compare: 90 admits every line of the part, since the network's axis is often the
# wrong one of a part's allowed joints (a bottom hinge for a side hinge). Snapping alone (mode
# "snap") keeps the snap tolerance.
SEARCH_TOLERANCE_DEG = 90.0
FINALISTS = 5                 # hypotheses that get the full camera + magnitude search ...
FINALIST_MARGIN = 0.3         # ... of those screened at most this far below the best
HYPOTHESES_KEPT = 10          # the answer and its runners-up returned (the add-on stores them) ...
HYPOTHESES_PER_PART_SET = 3   # ... at most this many of one set of moving parts
# Render score units per unit of network disagreement (snap cost, part), by what the masks are:
# the model's own or the photo's estimate (0.03), or given from outside, where the render
# decides (0.005; on the oracle rung above 0.0 gave 77%, 0.005 85%, 0.01 83%, 0.03 77%).
PRIOR_WEIGHT = {"silhouette": 0.03, "model": 0.03, "given": 0.005}
POLISH_EVALS = 60             # extra renders for the finalist the screening ranked first
FINAL_EVALS = 40              # renders of each finalist's camera + magnitude search
MAGNITUDE_EVALS = 10          # then of its magnitude alone at that camera
# A magnitude other than the network's must raise the render score by this much, else the
# network's magnitude stays: with the silhouette alone (it barely changes with how far a door is
# open) and with the model's own part mask (IoU 0.32 with the true one: with no gain refinement
# raised Mag-R on 200 held-out images from 15.8 to 23.7 deg, with this one and the part IoU at
# half weight to 16.4); a part mask given from outside (a true one) pins it and decides.
MAGNITUDE_GAIN = {"silhouette": 0.12, "model": 0.12, "given": 0.0}
MAX_BODY_SHARE = 0.5          # a part holding more of the points than this is the body, not a candidate


@dataclass
class Hypothesis:
    """One answer: ``moving_parts`` (P,) bool, ``motion`` (normalized frame, canonical), ``pose``;
    ``score`` (ranking score, higher better), ``render_score`` (mask IoU sum or None),
    ``prior`` (disagreement with the network, lower better), ``source``: "network" (raw),
    "snap:<kind>"."""

    moving_parts: np.ndarray
    motion: MotionParams
    pose: CameraPose
    score: float
    render_score: float = None
    prior: float = 0.0
    source: str = "network"
    extra: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        return {"moving_parts": np.flatnonzero(self.moving_parts).tolist(), "motion": self.motion.to_dict(),
                "pose": self.pose.to_dict(), "score": float(self.score),
                "render_score": None if self.render_score is None else float(self.render_score),
                "prior": float(self.prior), "source": self.source,
                "critic_score": None if "critic" not in self.extra else float(self.extra["critic"])}


def _part_sets(labels, part_probabilities, moving):
    """[(moving (P,) bool, part prior)]: the network's set first, then the most probable single
    parts that are not the body."""
    prob = np.asarray(part_probabilities, dtype=np.float64)
    n = len(prob)
    share = np.bincount(np.asarray(labels), minlength=n) / max(len(labels), 1)
    sets = [(np.asarray(moving, bool).copy(), 0.0)]
    for p in np.argsort(-prob):
        if len(sets) > ALTERNATIVE_PARTS:
            break
        s = np.zeros(n, bool)
        s[p] = True
        if share[p] > MAX_BODY_SHARE or any(np.array_equal(s, t) for t, _ in sets):
            continue
        sets.append((s, -math.log(max(prob[p], 1e-3)) + math.log(max(prob[moving].max(), 1e-3))))
    return sets


def _nearest_lines(ranked, n_lines: int, merge: float = 0.05) -> list:
    """The ranked (cost, candidate) pairs of the ``n_lines`` cheapest distinct lines (lines
    closer than ``merge``, a thick part's front and back edges, count as one), both directions
    of each: the photo, not the network's sign, decides which way the part turns."""
    lines, out = [], []
    for cost, c in ranked:
        m = c.motion
        same = [k for k, (t, a, o) in enumerate(lines) if t == m.type and abs(abs(a @ m.axis) - 1.0) < 1e-6
                and (t != REVOLUTE or np.linalg.norm(np.cross(o - m.origin, a)) < merge)]
        if not same:
            if len(lines) == n_lines:
                continue
            lines.append((m.type, m.axis, m.origin))
        out.append((cost, c))
    return out


def refine(points, labels, part_probabilities, moving, motion: MotionParams, type_probability: float,
           pose: CameraPose, image=None, object_mask=None, part_mask=None, mode: str = "full",
           masks_from: str = "given", critic=None, true_pose: CameraPose = None,
           true_parts=None) -> list:
    """Ranked hypotheses for one prediction (see the module docstring).

    ``points`` (N, 3) rest-state samples, normalized frame, with candidate part ids ``labels``
    (N,); ``part_probabilities`` (P,), ``moving`` (P,) bool: the network's part decision;
    ``motion`` its joint (canonical), ``type_probability`` P(its type); ``pose`` its camera;
    ``image`` (H, W, 3) uint8 the network input, ``object_mask`` / ``part_mask`` (H, W) float
    maps where the model predicts them; ``masks_from``: "model" when they are the model's own
    heads' (then a magnitude needs :data:`MAGNITUDE_GAIN` ["model"]), "given" otherwise.
    ``critic``: a ``model.critic.Critic`` that ranks the hypotheses of mode "full" against the
    photo (None: the mask score ranks them). The oracle rungs of ``ca2t evaluate``:
    ``true_pose`` fixes the camera (no camera search), ``true_parts`` (P,) bool is the only
    part set tried.
    """
    if mode not in MODES:
        raise ValueError(f"refine mode must be one of {MODES}, not {mode!r}")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    labels = np.asarray(labels, dtype=np.int64).reshape(-1)
    moving = np.asarray(moving, bool)
    raw = Hypothesis(moving.copy(), motion.canonical(), pose, 0.0, source="network")
    if mode == "raw":
        return [raw]
    sets = _part_sets(labels, part_probabilities, moving) if mode == "full" else [(moving, 0.0)]
    if true_parts is not None:
        sets = [(np.asarray(true_parts, bool).copy(), 0.0)]
    hyps = []
    for k, (parts, part_prior) in enumerate(sets):
        on = parts[labels]
        if not on.any() or on.all():
            continue
        part_pts, body_pts = points[on], points[~on]
        grid = BodyGrid(body_pts, part_pts)
        cands = joint_candidates(part_pts, body_pts, {motion.type: motion.magnitude}, grid=grid)
        if mode == "snap":
            snap = snap_motion(motion, type_probability, cands)
            if snap.snapped:
                hyps.append(Hypothesis(parts.copy(), snap.motion, pose, -snap.cost, prior=snap.cost,
                                       source=f"snap:{snap.candidate.kind}"))
            continue
        ranked = ranked_candidates(cands, motion, type_probability, SEARCH_TOLERANCE_DEG, signed=False,
                                   origin_weight=1.0 if k == 0 else 0.3)
        for cost, c in _nearest_lines(ranked, JOINTS_PER_PART):
            hyps.append(Hypothesis(parts.copy(), snapped_motion(c, motion), pose, 0.0,
                                   prior=cost + part_prior, source=f"snap:{c.kind}"))
        # The network's own joint stays in the running where no candidate of its type is near
        # it (a line of the other type may be: a slide along a door's edge direction).
        if k == 0 and true_parts is None and not any(c.motion.type == motion.type for _, c in
                              ranked_candidates(cands, motion, type_probability, SNAP_TOLERANCE_DEG)):
            hyps.append(Hypothesis(parts.copy(), motion.canonical(), pose, 0.0, prior=1.0, source="network"))
    if mode == "snap":
        return hyps + [raw] if hyps else [raw]
    if not hyps:
        hyps = [raw]
    targets = Targets.from_inputs(image, object_mask, part_mask)
    masks = "silhouette" if targets.part is None else masks_from
    hyps = _render_and_compare(points, labels, hyps, true_pose or pose, targets, MAGNITUDE_GAIN[masks],
                               fixed_camera=true_pose is not None, prior_weight=PRIOR_WEIGHT[masks])
    if critic is not None and image is not None:
        hyps = critic_rank(critic, image, points, labels, hyps, CRITIC_RENDER_WEIGHT[masks],
                           CRITIC_PRIOR_WEIGHT[masks])
    return _kept(hyps)


def _render_and_compare(points, labels, hyps, pose: CameraPose, targets: Targets, gain: float,
                        fixed_camera: bool = False, prior_weight: float = PRIOR_WEIGHT["model"]) -> list:
    """Every hypothesis screened by a magnitude sweep at the network's camera (framed to the
    target's size), the finalists searched over camera and magnitude from there, the best
    polished; ranked by render score minus the weighted prior. Each search starts from the
    network's camera: a camera fitted to one hypothesis is biased against the others."""
    scenes = {}
    distance = pose.distance if fixed_camera else None

    def scene_of(h):
        if id(h) not in scenes:
            scenes[id(h)] = ArticulatedScene(points, h.moving_parts[labels], h.motion, targets,
                                             distance=distance)
        return scenes[id(h)]
    for h in hyps:
        sc = scene_of(h)
        start = View(pose.azimuth, pose.elevation, pose.inplane, pose.fov,
                     sc.initial_margin(pose, h.motion.magnitude), h.motion.magnitude)
        h.extra["network_magnitude"] = h.motion.magnitude
        v, s, _ = magnitude_sweep(sc, start, default_magnitudes(h.motion.type, h.motion.magnitude),
                                  keep=h.motion.magnitude, gain=gain)
        h.extra["view"], h.render_score = v, s
        h.score = s - prior_weight * h.prior
    hyps.sort(key=lambda h: -h.score)
    finalists = [h for h in hyps[:FINALISTS] if h.score >= hyps[0].score - FINALIST_MARGIN]
    for rank, h in enumerate(finalists):
        evals = FINAL_EVALS + (POLISH_EVALS if rank == 0 else 0)
        sc = scene_of(h)
        v, s = refine_view(sc, h.extra["view"], camera=not fixed_camera, max_evals=evals)
        # The magnitude again at that camera: a sweep (the search only steps locally), then steps.
        values = np.append(default_magnitudes(h.motion.type, h.extra["network_magnitude"]), v.magnitude)
        v, s, _ = magnitude_sweep(sc, v, values)
        v, s = refine_view(sc, v, camera=False, max_evals=MAGNITUDE_EVALS)
        net = h.extra["network_magnitude"]
        if abs(v.magnitude - net) > 1e-9:
            # The camera found here, at the network's magnitude: the other magnitude stays only
            # when it explains the photo clearly better.
            at_net = View(v.azimuth, v.elevation, v.inplane, v.fov, v.margin, net)
            s_net = sc.score(at_net)
            if s - s_net < gain:
                v, s = at_net, s_net
        h.extra["view"], h.render_score = v, s
        h.score = h.render_score - prior_weight * h.prior
    hyps.sort(key=lambda h: -h.score)
    for h in hyps:
        v = h.extra["view"]
        h.motion = MotionParams(h.motion.type, h.motion.axis, h.motion.origin, v.magnitude).canonical()
        h.pose = scene_of(h).pose(v)
    return hyps


def _kept(hyps: list) -> list:
    """The best :data:`HYPOTHESES_KEPT` of the ranked ``hyps``, at most
    :data:`HYPOTHESES_PER_PART_SET` of each set of moving parts: the runners-up a user cycles
    through offer the other parts too, not ten lines of one door."""
    out, per_set = [], {}
    for h in hyps:
        key = h.moving_parts.tobytes()
        if per_set.get(key, 0) < HYPOTHESES_PER_PART_SET:
            per_set[key] = per_set.get(key, 0) + 1
            out.append(h)
        if len(out) == HYPOTHESES_KEPT:
            break
    return out


# ---- the critic's ranking ------------------------------------------------------------------
# Magnitudes the critic tries per hypothesis besides the one render-and-compare found and the
# network's (radians; normalized units).
CRITIC_MAGNITUDES = {REVOLUTE: np.radians([20.0, 45.0, 80.0, 115.0]),
                     "prismatic": np.array([0.06, 0.15, 0.3, 0.5])}
# The critic checks render-and-compare's best this many (about 80 hypotheses an image; the true
# one is among the best 40 by mask score in 85-90% of O-split val images, all of them: 93%).
CRITIC_HYPOTHESES = 40
# The ranking score: critic logit + a weight times the mask score, less a weight times the
# disagreement with the network, by what the masks are. Chosen on O-split val images off the
# ladder's (`ca2t evaluate`'s success@1). The model's masks (60 images, the shipped critic's last
# checkpoint but one): critic alone 41.7%, mask score alone 36.7%, (render, prior) = (7, 0.5)
# 50.0% (top-3 60%); (3, 0.3) 43%, (5, 0.5) 48%, (10, 1.0) 38%. Masks given from outside (50
# images, true masks and camera, the shipped critic): mask score alone 76%, (7, 0.5) 68%,
# (60, 0.1) 80%, (30, 0.1) 78%, (100, 0.1) 78%: a true mask says more than the critic.
CRITIC_RENDER_WEIGHT = {"silhouette": 7.0, "model": 7.0, "given": 60.0}
CRITIC_PRIOR_WEIGHT = {"silhouette": 0.5, "model": 0.5, "given": 0.1}


def critic_rank(critic, image, points, labels, hyps: list, render_weight: float = CRITIC_RENDER_WEIGHT["model"],
                prior_weight: float = CRITIC_PRIOR_WEIGHT["model"]) -> list:
    """``hyps`` (render-and-compare's, each with its ``pose``) re-ranked by the joint critic.

    The best :data:`CRITIC_HYPOTHESES` are drawn at the camera of the best render-and-compare
    hypothesis (the camera belongs to the photo, not to a hypothesis) at a few magnitudes; a
    hypothesis' score is the critic's best logit over them (that magnitude is kept, in
    ``extra["critic"]``) plus the weighted mask score less the weighted prior. The rest follow,
    in render-and-compare's order."""
    from .hypothesis_view import draw_hypothesis, object_window, photo_view, rest_buffers
    if not hyps:
        return hyps
    camera = hyps[0].pose
    window = object_window(points, camera)
    photo = photo_view(image, critic.config.size, window)
    views, owner, mags = [], [], []
    checked, rest_of = hyps[:CRITIC_HYPOTHESES], hyps[CRITIC_HYPOTHESES:]
    hyps = checked
    for k, h in enumerate(hyps):
        mov = h.moving_parts[labels]
        if not mov.any():
            continue
        rest = rest_buffers(points, mov, camera, critic.config.size, window)
        values = np.unique(np.concatenate([[h.motion.magnitude, h.extra.get("network_magnitude", h.motion.magnitude)],
                                           CRITIC_MAGNITUDES[h.motion.type]]))
        for m in values:
            mm = abs(float(m))
            motion = MotionParams(h.motion.type, h.motion.axis, h.motion.origin, mm)
            views.append(draw_hypothesis(points, mov, motion, camera, critic.config.size, rest=rest, window=window))
            owner.append(k)
            mags.append(mm)
    scores = critic.score(photo, np.stack(views))
    owner, mags = np.asarray(owner), np.asarray(mags)
    for k, h in enumerate(hyps):
        sel = np.flatnonzero(owner == k)
        if not len(sel):
            h.score = -np.inf
            continue
        best = sel[int(np.argmax(scores[sel]))]
        h.extra["critic"] = float(scores[best])
        h.motion = MotionParams(h.motion.type, h.motion.axis, h.motion.origin, float(mags[best])).canonical()
        h.pose = camera
        h.score = h.extra["critic"] + render_weight * (h.render_score or 0.0) - prior_weight * h.prior
    hyps.sort(key=lambda h: -h.score)
    return hyps + rest_of


# ---- what the add-on shows ---------------------------------------------------------------------
_KIND_LABELS = {"edge": "Hinge at an edge", "slab": "Hinge at the panel's edge", "centre": "Turn about its centre",
                "attach": "Turn where it meets the body", "slide": "Slide"}


def hypothesis_label(hypothesis: dict) -> str:
    """A person's words for a stored hypothesis (``Hypothesis.to_dict``): "Hinge at an edge",
    "Slide", "Turn about its centre", "Network's joint" ...; the critic's score, when it
    ranked the hypotheses, is shown beside it by the panel."""
    source = str(hypothesis.get("source", ""))
    kind = source.split(":", 1)[1] if source.startswith("snap:") else None
    motion_type = (hypothesis.get("motion") or {}).get("type")
    if kind == "slide" or (kind is None and motion_type == "prismatic"):
        return "Slide" if kind else "Slide (network's axis)"
    if kind in _KIND_LABELS:
        return _KIND_LABELS[kind]
    return "Hinge (network's axis)" if motion_type == "revolute" else "Network's joint"


def hypothesis_score_text(hypothesis: dict) -> str:
    """"critic 2.31" when the critic ranked it, else "match 1.21" (the mask score)."""
    c = hypothesis.get("critic_score")
    return f"critic {c:.2f}" if c is not None else f"match {hypothesis.get('score', 0.0):.2f}"
