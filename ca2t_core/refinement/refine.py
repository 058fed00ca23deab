"""Refinement after the network: snap the joint to the part's geometry, then check the
hypotheses (part x joint x magnitude) against the photo and rank them.

    hypotheses = refine(points, labels, part_probabilities, moving, motion, type_probability,
                        pose, image=..., object_mask=None, part_mask=None, mode="full")

``mode``: "snap" (the network's parts, its joint snapped by ``snap``; the raw prediction is the
runner-up) or "full" (also render-and-compare: alternative parts, each part's nearest joints in
either direction, the camera and the magnitude refined by ``render_compare``; ranked by how well
they explain the photo plus a small prior for agreeing with the network). The first hypothesis
is the answer, the rest are runners-up. Everything is in the normalized frame.

Every tuning value (how many lines and parts are tried, the weights of the prior, the magnitude
gain, the render budgets, the critic's share, and through ``snap`` and ``candidates`` the
snapping costs and the joint candidates' grid and limits) is a field of :class:`RefineSettings`,
passed through ``refine()`` and the ``Predictor``; the defaults are what the shipped weights were
tuned with, and a benchmark can sweep them. ``RefineSettings.to_dict()`` is what the prediction
JSON and the ``ca2t evaluate`` JSON record as ``refine_settings``.

Where the photo does not decide, the network's answer stands: each hypothesis keeps the
network's magnitude unless another raises the render score by ``RefineSettings.magnitude_gain`` (a
silhouette barely says how far a door is open; a moving-part mask, the model's own or given, does,
and then the render decides). About 1,000 renders of 64 px at 2048 points per image (0.3-0.6 s
on one core).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..geometry.camera import CameraPose
from ..geometry.motion import REVOLUTE, MotionParams
from .joint_candidates import DEFAULT_CANDIDATES, BodyGrid, CandidateSettings, joint_candidates
from .render_compare import (
    PART_WEIGHT,
    SCENE_POINTS,
    ArticulatedScene,
    Targets,
    View,
    default_magnitudes,
    initial_margins,
    magnitude_sweeps,
    refine_views,
    score_views,
)
from .snap import DEFAULT_SNAP, SnapSettings, ranked_candidates, snap_motion, snapped_motion

__all__ = ["MODES", "ByMasks", "Hypothesis", "RefineSettings", "critic_rank", "hypothesis_label",
           "hypothesis_score_text", "refine"]

MODES = ("raw", "snap", "full")
MASK_KINDS = ("silhouette", "model", "given", "estimator")
# The figures quoted below are success@1 of `ca2t evaluate --data DIR --split all` with the
# shipped network weights (ca2t_core/weights/ca2t_net.pt), on the rendered sets the README's
# "Choosing the joint" names (held-out objects of generator seed 424242; O-split val images of
# seed 7), with `--oracle camera --oracle masks` where the masks are "given".


@dataclass(frozen=True)
class ByMasks:
    """One tuning value per kind of target mask: the photo's silhouette estimate alone, the
    model's own mask heads, masks given from outside (a user's, or the truth on an oracle rung),
    or the moving-part mask estimator's (``model.part_mask``; None: the model's value, until
    values of its own are chosen)."""

    silhouette: float
    model: float
    given: float
    estimator: float = None

    def of(self, masks: str) -> float:
        if masks not in MASK_KINDS:
            raise ValueError(f"masks must be one of {MASK_KINDS}, not {masks!r}")
        if masks == "estimator" and self.estimator is None:
            return self.model
        return getattr(self, masks)


@dataclass(frozen=True)
class RefineSettings:
    """Every tuning value of refinement, with the values the shipped weights were tuned with."""

    # Single parts tried besides the network's moving set.
    alternative_parts: int = 6
    # A part holding more of the points than this is the body, not a candidate.
    max_body_share: float = 0.5
    # Candidate lines per part set (both directions each), cheapest first. Oracle camera and masks,
    # 60 held-out images: 12 lines gave 73%, 30 lines 85% (prior weight 0.005): the true line was
    # often past the twelfth.
    joints_per_part: int = 30
    # Lines this far (degrees, between the lines) from the network's axis are hypotheses of
    # render-and-compare: 90 admits every line of the part, since the network's axis is often the
    # wrong one of a part's allowed joints (a bottom hinge for a side hinge). Snapping alone (mode
    # "snap") keeps the snap tolerance.
    search_tolerance_deg: float = 90.0
    finalists: int = 5              # hypotheses that get the full camera + magnitude search ...
    finalist_margin: float = 0.3    # ... of those screened at most this far below the best
    hypotheses_kept: int = 10       # the answer and its runners-up returned (the add-on stores them) ...
    hypotheses_per_part_set: int = 3  # ... at most this many of one set of moving parts
    # Render score units per unit of network disagreement (snap cost, part), by what the masks
    # are: the model's own or the photo's estimate (0.03), or given from outside, where the render
    # decides (0.005; oracle camera and masks, 60 held-out images: 0.0 gave 77%, 0.005 85%, 0.01
    # 83%, 0.03 77%).
    prior_weight: ByMasks = ByMasks(silhouette=0.03, model=0.03, given=0.005)
    polish_evals: int = 60          # extra renders for the finalist the screening ranked first
    final_evals: int = 40           # renders of each finalist's camera + magnitude search
    magnitude_evals: int = 10       # then of its magnitude alone at that camera
    # A magnitude other than the network's must raise the render score by this much, else the
    # network's magnitude stays: with the silhouette alone (it barely changes with how far a door
    # is open) and with the model's own part mask (IoU 0.32 with the true one: with no gain
    # refinement raised Mag-R of `ca2t evaluate` on 200 held-out images from 15.8 to 23.7 deg,
    # with this one and the part IoU at half weight to 16.4); a part mask given from outside (a
    # true one) pins it and decides.
    magnitude_gain: ByMasks = ByMasks(silhouette=0.12, model=0.12, given=0.0)
    # Rest-state samples the refinement tests for penetration, and at most how many of them a
    # render-and-compare view splats (an even stride).
    points: int = 4096
    scene_points: int = SCENE_POINTS
    # The moving-part IoU's weight next to the silhouette's in the mask score: the model's part
    # masks are coarse (IoU 0.32 with the true ones); at 1.0, 200 held-out images scored Type 79.0
    # / part 70.5% (`ca2t evaluate`, the network weights of that time), at 0.5 80.5 / 72.0%.
    part_weight: float = PART_WEIGHT
    # The critic checks render-and-compare's best this many (about 80 hypotheses an image; the
    # true one is among the best 40 by mask score in 85-90% of O-split val images, all: 93%).
    critic_hypotheses: int = 40
    # Magnitudes the critic tries per hypothesis besides the one render-and-compare found and the
    # network's: degrees for hinges, normalized units for slides.
    critic_revolute_deg: tuple = (20.0, 45.0, 80.0, 115.0)
    critic_prismatic: tuple = (0.06, 0.15, 0.3, 0.5)
    # The critic's ranking score: critic logit + a weight times the mask score, less a weight
    # times the disagreement with the network, by what the masks are. Chosen on O-split val
    # images off the ladder's (the shipped critic, ca2t_core/weights/joint_critic.pt). The
    # model's masks (60 images, the critic's last checkpoint but one): critic alone 41.7%, mask
    # score alone 36.7%, (render, prior) = (7, 0.5) 50.0% (top-3 60%); (3, 0.3) 43%, (5, 0.5)
    # 48%, (10, 1.0) 38%. Masks given from outside (50 images, oracle camera and masks): mask
    # score alone 76%, (7, 0.5) 68%, (60, 0.1) 80%, (30, 0.1) 78%, (100, 0.1) 78%: a true mask
    # says more than the critic.
    critic_render_weight: ByMasks = ByMasks(silhouette=7.0, model=7.0, given=60.0)
    critic_prior_weight: ByMasks = ByMasks(silhouette=0.5, model=0.5, given=0.1)
    # The origin term of a snap cost for the single parts tried besides the network's set (the
    # network did not locate them), next to 1.0 for the network's own set.
    alternative_origin_weight: float = 0.3
    # Lines closer than this (normalized units) count as one in ``joints_per_part`` (a thick
    # part's front and back edges).
    line_merge: float = 0.05
    # Snapping's costs and tolerance, and the joint candidates' grid and limits.
    snap: SnapSettings = DEFAULT_SNAP
    candidates: CandidateSettings = DEFAULT_CANDIDATES

    def __post_init__(self):
        for name in ("alternative_parts", "joints_per_part", "finalists", "hypotheses_kept",
                     "hypotheses_per_part_set", "points", "scene_points", "critic_hypotheses"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"RefineSettings.{name} must be at least 1, not {getattr(self, name)!r}")

    def to_dict(self) -> dict:
        """Every value as plain JSON types (nested settings and ``ByMasks`` as objects)."""
        def plain(v):
            if isinstance(v, dict):
                return {k: plain(x) for k, x in v.items()}
            return [plain(x) for x in v] if isinstance(v, (list, tuple)) else v
        return plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, d: dict) -> RefineSettings:
        """The settings :meth:`to_dict` wrote (a key left out keeps its default; an unknown key
        raises ``ValueError``)."""
        nested = {"snap": SnapSettings, "candidates": CandidateSettings}
        kw = {}
        for f in dataclasses.fields(cls):
            if f.name not in d:
                continue
            v = d[f.name]
            if f.name in nested:
                v = nested[f.name](**{k: tuple(x) if isinstance(x, list) else x for k, x in v.items()})
            elif isinstance(f.default, ByMasks):
                v = ByMasks(**v)
            elif isinstance(v, list):
                v = tuple(v)
            kw[f.name] = v
        unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown refine settings: {', '.join(sorted(unknown))}")
        return cls(**kw)

    def critic_magnitudes(self, motion_type: str) -> np.ndarray:
        """The critic's extra magnitudes for a joint of ``motion_type`` (radians or normalized units)."""
        if motion_type == REVOLUTE:
            return np.radians(np.asarray(self.critic_revolute_deg, np.float64))
        return np.asarray(self.critic_prismatic, np.float64)


DEFAULT_SETTINGS = RefineSettings()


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


def _part_sets(labels, part_probabilities, moving, settings: RefineSettings = DEFAULT_SETTINGS):
    """[(moving (P,) bool, part prior)]: the network's set first, then the most probable single
    parts that are not the body."""
    prob = np.asarray(part_probabilities, dtype=np.float64)
    n = len(prob)
    share = np.bincount(np.asarray(labels), minlength=n) / max(len(labels), 1)
    sets = [(np.asarray(moving, bool).copy(), 0.0)]
    for p in np.argsort(-prob):
        if len(sets) > settings.alternative_parts:
            break
        single = np.zeros(n, bool)
        single[p] = True
        if share[p] > settings.max_body_share or any(np.array_equal(single, t) for t, _ in sets):
            continue
        sets.append((single, -math.log(max(prob[p], 1e-3)) + math.log(max(prob[moving].max(), 1e-3))))
    return sets


def _nearest_lines(ranked, n_lines: int, merge: float = DEFAULT_SETTINGS.line_merge) -> list:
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
           masks_from: str = "given", critic=None, true_pose: CameraPose | None = None,
           true_parts=None, settings: RefineSettings = DEFAULT_SETTINGS) -> list:
    """Ranked hypotheses for one prediction (see the module docstring).

    ``points`` (N, 3) rest-state samples, normalized frame, with candidate part ids ``labels``
    (N,); ``part_probabilities`` (P,), ``moving`` (P,) bool: the network's part decision;
    ``motion`` its joint (canonical), ``type_probability`` P(its type); ``pose`` its camera;
    ``image`` (H, W, 3) uint8 the network input, ``object_mask`` / ``part_mask`` (H, W) float
    maps where the model predicts them; ``masks_from``: "estimator" when the part mask is the mask
    estimator's, "model" when they are the model's own
    heads' (then a magnitude needs ``settings.magnitude_gain.model``), "given" otherwise.
    ``critic``: a ``model.critic.Critic`` that ranks the hypotheses of mode "full" against the
    photo (None: the mask score ranks them). The oracle rungs of ``ca2t evaluate``:
    ``true_pose`` fixes the camera (no camera search), ``true_parts`` (P,) bool is the only
    part set tried. ``settings``: the tuning values (:class:`RefineSettings`).
    """
    if mode not in MODES:
        raise ValueError(f"refine mode must be one of {MODES}, not {mode!r}")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    labels = np.asarray(labels, dtype=np.int64).reshape(-1)
    moving = np.asarray(moving, bool)
    raw = Hypothesis(moving.copy(), motion.canonical(), pose, 0.0, source="network")
    if mode == "raw":
        return [raw]
    sets = _part_sets(labels, part_probabilities, moving, settings) if mode == "full" else [(moving, 0.0)]
    if true_parts is not None:
        sets = [(np.asarray(true_parts, bool).copy(), 0.0)]
    hyps = []
    for k, (parts, part_prior) in enumerate(sets):
        on = parts[labels]
        if not on.any() or on.all():
            continue
        part_pts, body_pts = points[on], points[~on]
        grid = BodyGrid(body_pts, part_pts, settings.candidates.grid_cells, settings.candidates.grid_pad)
        cands = joint_candidates(part_pts, body_pts, {motion.type: motion.magnitude}, grid=grid,
                                 settings=settings.candidates)
        if mode == "snap":
            snap = snap_motion(motion, type_probability, cands, settings=settings.snap)
            if snap.snapped:
                hyps.append(Hypothesis(parts.copy(), snap.motion, pose, -snap.cost, prior=snap.cost,
                                       source=f"snap:{snap.candidate.kind}"))
            continue
        ranked = ranked_candidates(cands, motion, type_probability, settings.search_tolerance_deg, signed=False,
                                   origin_weight=1.0 if k == 0 else settings.alternative_origin_weight,
                                   settings=settings.snap)
        for cost, c in _nearest_lines(ranked, settings.joints_per_part, settings.line_merge):
            hyps.append(Hypothesis(parts.copy(), snapped_motion(c, motion), pose, 0.0,
                                   prior=cost + part_prior, source=f"snap:{c.kind}"))
        # The network's own joint stays in the running where no candidate of its type is near
        # it (a line of the other type may be: a slide along a door's edge direction).
        if k == 0 and true_parts is None and not any(c.motion.type == motion.type for _, c in
                              ranked_candidates(cands, motion, type_probability, settings=settings.snap)):
            hyps.append(Hypothesis(parts.copy(), motion.canonical(), pose, 0.0, prior=1.0, source="network"))
    if mode == "snap":
        return hyps + [raw] if hyps else [raw]
    if not hyps:
        hyps = [raw]
    targets = Targets.from_inputs(image, object_mask, part_mask)
    masks = "silhouette" if targets.part is None else masks_from
    hyps = _render_and_compare(points, labels, hyps, true_pose or pose, targets, settings.magnitude_gain.of(masks),
                               fixed_camera=true_pose is not None, prior_weight=settings.prior_weight.of(masks),
                               settings=settings)
    if critic is not None and image is not None:
        hyps = critic_rank(critic, image, points, labels, hyps, settings.critic_render_weight.of(masks),
                           settings.critic_prior_weight.of(masks), settings=settings)
    return _kept(hyps, settings)


def _render_and_compare(points, labels, hyps, pose: CameraPose, targets: Targets, gain: float,
                        fixed_camera: bool = False, prior_weight: float = DEFAULT_SETTINGS.prior_weight.model,
                        settings: RefineSettings = DEFAULT_SETTINGS) -> list:
    """Every hypothesis screened by a magnitude sweep at the network's camera (framed to the
    target's size), the finalists searched over camera and magnitude from there, the best
    polished; ranked by render score minus the weighted prior. Each search starts from the
    network's camera: a camera fitted to one hypothesis is biased against the others."""
    scenes = {}
    distance = pose.distance if fixed_camera else None

    def scene_of(hyp):
        if id(hyp) not in scenes:
            scenes[id(hyp)] = ArticulatedScene(points, hyp.moving_parts[labels], hyp.motion, targets,
                                               max_points=settings.scene_points, distance=distance,
                                               part_weight=settings.part_weight)
        return scenes[id(hyp)]
    # The screening: every hypothesis' magnitude sweep, all rendered in one batch.
    margins = initial_margins([(scene_of(hyp), pose, hyp.motion.magnitude) for hyp in hyps])
    for hyp in hyps:
        hyp.extra["network_magnitude"] = hyp.motion.magnitude
    swept = magnitude_sweeps([(scene_of(hyp), View(pose.azimuth, pose.elevation, pose.inplane, pose.fov,
                                                   float(margin), hyp.motion.magnitude),
                               default_magnitudes(hyp.motion.type, hyp.motion.magnitude), hyp.motion.magnitude, gain)
                              for hyp, margin in zip(hyps, margins, strict=True)])
    for hyp, (view, score, _) in zip(hyps, swept, strict=True):
        hyp.extra["view"], hyp.render_score = view, score
        hyp.score = score - prior_weight * hyp.prior
    hyps.sort(key=lambda hyp: -hyp.score)
    finalists = [hyp for hyp in hyps[:settings.finalists] if hyp.score >= hyps[0].score - settings.finalist_margin]
    # The finalists' searches, stage by stage, each stage's renders batched across them.
    searched = refine_views([(scene_of(hyp), hyp.extra["view"],
                              settings.final_evals + (settings.polish_evals if rank == 0 else 0))
                             for rank, hyp in enumerate(finalists)], camera=not fixed_camera)
    # The magnitude again at that camera: a sweep (the search only steps locally), then steps.
    swept = magnitude_sweeps([(scene_of(hyp), view, np.append(default_magnitudes(hyp.motion.type,
                                                                                 hyp.extra["network_magnitude"]),
                                                              view.magnitude), None, 0.0)
                              for hyp, (view, _) in zip(finalists, searched, strict=True)])
    polished = refine_views([(scene_of(hyp), view, settings.magnitude_evals)
                             for hyp, (view, _, _) in zip(finalists, swept, strict=True)], camera=False)
    # The camera found, at the network's magnitude: another magnitude stays only when it
    # explains the photo clearly better.
    moved = [k for k, (hyp, (view, _)) in enumerate(zip(finalists, polished, strict=True))
             if abs(view.magnitude - hyp.extra["network_magnitude"]) > 1e-9]
    at_network = {k: replace(polished[k][0], magnitude=finalists[k].extra["network_magnitude"]) for k in moved}
    network_scores = score_views([(scene_of(finalists[k]), at_network[k]) for k in moved])
    for k, score_at_network in zip(moved, network_scores, strict=True):
        if polished[k][1] - score_at_network < gain:
            polished[k] = (at_network[k], float(score_at_network))
    for hyp, (view, score) in zip(finalists, polished, strict=True):
        hyp.extra["view"], hyp.render_score = view, score
        hyp.score = hyp.render_score - prior_weight * hyp.prior
    hyps.sort(key=lambda hyp: -hyp.score)
    for hyp in hyps:
        view = hyp.extra["view"]
        hyp.motion = MotionParams(hyp.motion.type, hyp.motion.axis, hyp.motion.origin, view.magnitude).canonical()
        hyp.pose = scene_of(hyp).pose(view)
    return hyps


def _kept(hyps: list, settings: RefineSettings = DEFAULT_SETTINGS) -> list:
    """The best ``settings.hypotheses_kept`` of the ranked ``hyps``, at most
    ``settings.hypotheses_per_part_set`` of each set of moving parts: the runners-up a user cycles
    through offer the other parts too, not ten lines of one door."""
    out, per_set = [], {}
    for hyp in hyps:
        key = hyp.moving_parts.tobytes()
        if per_set.get(key, 0) < settings.hypotheses_per_part_set:
            per_set[key] = per_set.get(key, 0) + 1
            out.append(hyp)
        if len(out) == settings.hypotheses_kept:
            break
    return out


# ---- the critic's ranking ------------------------------------------------------------------
def critic_rank(critic, image, points, labels, hyps: list,
                render_weight: float = DEFAULT_SETTINGS.critic_render_weight.model,
                prior_weight: float = DEFAULT_SETTINGS.critic_prior_weight.model,
                settings: RefineSettings = DEFAULT_SETTINGS) -> list:
    """``hyps`` (render-and-compare's, each with its ``pose``) re-ranked by the joint critic.

    The best ``settings.critic_hypotheses`` are drawn at the camera of the best render-and-compare
    hypothesis (the camera belongs to the photo, not to a hypothesis) at a few magnitudes; a
    hypothesis' score is the critic's best logit over them (that magnitude is kept, in
    ``extra["critic"]``) plus the weighted mask score less the weighted prior. The rest follow,
    in render-and-compare's order."""
    from .hypothesis_view import draw_hypotheses, object_window
    if not hyps:
        return hyps
    camera = hyps[0].pose
    window = object_window(points, camera)
    photo = critic.photo(image, points, labels, camera, window)
    drawn, owner, mags = [], [], []
    checked, rest_of = hyps[:settings.critic_hypotheses], hyps[settings.critic_hypotheses:]
    hyps = checked
    for k, h in enumerate(hyps):
        mov = h.moving_parts[labels]
        if not mov.any():
            continue
        values = np.unique(np.concatenate([[h.motion.magnitude, h.extra.get("network_magnitude", h.motion.magnitude)],
                                           settings.critic_magnitudes(h.motion.type)]))
        for m in values:
            mm = abs(float(m))
            drawn.append((mov, MotionParams(h.motion.type, h.motion.axis, h.motion.origin, mm), camera))
            owner.append(k)
            mags.append(mm)
    views = draw_hypotheses(points, drawn, critic.config.size, window)
    scores = critic.score(photo, views)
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
                "attach": "Turn where it meets the body", "slide": "Slide", "frame": "Hinge at its frame's edge",
                "mid": "Hinge at the middle of its side"}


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
