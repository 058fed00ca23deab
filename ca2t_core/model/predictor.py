"""``Predictor``: CA2T-Net loaded once; (image, mesh with candidate parts) -> pose, moving part,
motion in the caller's frame. The add-on, ``ca2t transfer`` and ``ca2t evaluate`` all use it.

Inference as in the paper (Sec. 3.2): ``points_per_part`` (100) points are sampled on each
candidate part; a part moves when more than ``threshold`` (50%) of its points are called movable.
When no part passes, the part with the highest mean movable probability moves: the paper leaves
that case open (it lists "no part segmented" as a failure mode). A mesh with a single candidate
part is split per face instead: each face's centroid is classified and the movable faces form
the moving part (``Prediction.face_parts`` then holds 0 = static, 1 = moving).

The network predicts no field of view or distance; the returned ``CameraPose`` carries the middle
of the training fov range and the distance that frames the unit box at that fov.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, WeightsError
from ..formats.photo_masks import PhotoMasks
from ..geometry.camera import UNIT_BOX_RADIUS, CameraPose, fit_distance
from ..geometry.frame import Normalization
from ..geometry.motion import MotionParams
from ..refinement.refine import DEFAULT_SETTINGS, RefineSettings

__all__ = ["DEFAULT_WEIGHTS", "PointPrediction", "Prediction", "Predictor", "load_checkpoint", "photo_in_box",
           "refine_mode_of"]

DEFAULT_WEIGHTS = Path(__file__).resolve().parent.parent / "weights" / "ca2t_net.pt"
SEG_CHUNK = 8192  # query points per segmentation pass (per-point work is independent in eval)


@dataclass
class Prediction:
    """What the predictor says about one (image, mesh) pair.

    ``pose``: camera pose relative to the normalized object; ``motion``: in the caller's frame
    (the frame of the vertices given), canonical sign (magnitude >= 0); ``motion_normalized``:
    the same in the normalized frame; ``part_probabilities`` (P,) mean P(movable) of each
    candidate's points; ``part_movable_share`` (P,) share of its points called movable;
    ``moving_parts`` (P,) bool; ``face_parts`` (F,) int64 candidate id per face (ids 0..P-1);
    ``masks``: the object and moving-part masks refinement scored against, on the photo's pixels,
    and where they came from (``formats.photo_masks.PhotoMasks``; None where refinement drew
    no render: modes "raw" and "snap").
    ``confidence``: the chance that the first hypothesis is right (``refinement.confidence``, in
    [0, 1]; None without a calibration or with refinement off); ``confidence_features`` what it
    was computed from.
    """

    pose: CameraPose
    motion: MotionParams
    motion_normalized: MotionParams
    normalization: Normalization
    part_probabilities: np.ndarray
    part_movable_share: np.ndarray
    moving_parts: np.ndarray
    face_parts: np.ndarray
    point_probabilities: np.ndarray = field(default=None, repr=False)  # (P, K) or (F,) per face
    hypotheses: list = field(default_factory=list, repr=False)  # refine.Hypothesis, best first ([] unrefined)
    refine_settings: RefineSettings = field(default=None, repr=False)  # what refinement ran with (None unrefined)
    masks: PhotoMasks = field(default=None, repr=False)
    confidence: float = None
    confidence_features: dict = field(default=None, repr=False)

    def moving_faces(self) -> np.ndarray:
        """(F,) bool: faces of the moving parts."""
        return self.moving_parts[self.face_parts]

    def to_dict(self, faces: bool = True) -> dict:
        """The prediction JSON (``formats.prediction_json``, docs/conventions.md): ``format``,
        ``motion``, ``motion_normalized``, ``pose``, ``parts`` [{``faces``, ``probability``,
        ``movable_share``, ``moving``}], ``normalization``, ``hypotheses``, ``refine_settings``,
        ``confidence``.
        ``faces=False`` leaves out each part's face list (the add-on stores them packed)."""
        from ..formats import prediction_json
        return prediction_json.encode(self, faces)


@dataclass
class PointPrediction:
    """Network output for one image and a normalized point representation of its object."""

    angles: np.ndarray           # (3,) az, el, in-plane degrees
    motion: MotionParams         # normalized frame, canonical sign
    point_probabilities: np.ndarray  # (Q,) P(movable) per query point
    type_probability: float      # P(predicted type)
    # (R, R) float32 in [0, 1] at the network's input resolution: the object and moving-part
    # masks of the pixel-aligned model's 2D heads (None for a model without them)
    object_mask: np.ndarray = field(default=None, repr=False)
    part_mask: np.ndarray = field(default=None, repr=False)
    # after refinement (mode "full"): the masks it scored against, on the square input
    masks: PhotoMasks = field(default=None, repr=False)


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    """``a`` (k, ...) padded to n rows by repeating its first row (zeros when empty)."""
    if len(a) >= n:
        return a[:n]
    fill = np.repeat(a[:1], n - len(a), axis=0) if len(a) else np.zeros((n,) + a.shape[1:], a.dtype)
    return np.concatenate([a, fill])


def load_checkpoint(path):
    """A checkpoint or shipped-weights dict (config, baselines, float32 state dict); a one-line
    ``WeightsError`` for anything else (``checkpoints.load_checkpoint``: no code from the file)."""
    from .checkpoints import load_checkpoint as load
    path = Path(path)
    if not path.exists():
        raise WeightsError(f"no CA2T-Net weights at {path}: train them with `ca2t train --data DIR "
                           f"--out {path.name}` (see the README) and pass the file as the checkpoint"
                           + (", or install the shipped weights at ca2t_core/weights/ca2t_net.pt"
                              if path == DEFAULT_WEIGHTS else ""))
    return load(path, "a CA2T-Net checkpoint", "use a file written by `ca2t train` (or leave the "
                "checkpoint out for the shipped weights)")


class Predictor:
    """CA2T-Net loaded once from ``checkpoint`` (default: the shipped weights
    ``ca2t_core/weights/ca2t_net.pt``). ``points_per_part`` (default config.part_points = 100)
    and ``threshold`` (default config.movable_threshold, 0.5) as in the paper's inference.
    ``refine``: the refinement mode; ``refine_settings``: its tuning values (``RefineSettings``,
    default the shipped ones); ``critic``: see :attr:`critic`; ``confidence``: see :attr:`calibrator`."""

    def __init__(self, checkpoint=None, device: str = "cpu", points_per_part: int | None = None,
                 threshold: float | None = None, refine="full", critic=None,
                 refine_settings: RefineSettings = DEFAULT_SETTINGS, mask_estimator=None, confidence=None):
        import torch

        from ..config import Config
        from .network import CA2TNet
        self.path = Path(checkpoint) if checkpoint else DEFAULT_WEIGHTS
        ck = load_checkpoint(self.path)
        self.config = Config.from_dict(ck["config"])
        self.baselines = ck.get("baselines")
        self.trained = ck.get("trained", {})
        self.device = torch.device(device)
        self.model = CA2TNet(self.config)
        state = {k: (v.float() if v.is_floating_point() else v) for k, v in ck["model"].items()}
        from .checkpoints import load_state
        load_state(self.model, state, self.path, "the CA2T-Net in the file",
                   "retrain it or use weights of this version")
        self.model.to(self.device).eval()
        self.points_per_part = int(points_per_part or self.config.part_points)
        self.threshold = float(self.config.movable_threshold if threshold is None else threshold)
        self.refine_mode = refine_mode_of(refine)
        if not isinstance(refine_settings, RefineSettings):
            raise TypeError(f"refine_settings must be a RefineSettings, not {type(refine_settings).__name__}")
        self.refine_settings = refine_settings
        self._critic_spec = critic
        self._critic = None
        self._mask_spec = mask_estimator
        self._mask_estimator = None
        self._confidence_spec = confidence
        self._calibrator = None

    @property
    def critic(self):
        """The joint critic that ranks render-and-compare's hypotheses (``model.critic``), loaded
        on first use: ``critic`` None (the shipped weights where they are installed, else none),
        False (none: the mask score ranks), or a path. A critic that reads the mask estimator's
        maps gets this predictor's :attr:`mask_estimator`; with the estimator off, the default is
        the shipped critic that reads the photo alone (``joint_critic_photo.pt``)."""
        if self._critic is None and self._critic_spec is not False:
            from .critic import DEFAULT_CRITIC_WEIGHTS, PHOTO_CRITIC_WEIGHTS, Critic
            if self._critic_spec is None and not DEFAULT_CRITIC_WEIGHTS.is_file():
                self._critic_spec = False
                return None
            self._critic = Critic.load(self._critic_spec)
            if self._critic.config.mask_channels:     # it reads the estimator's maps beside the photo
                if self.mask_estimator is None and self._critic_spec is None and PHOTO_CRITIC_WEIGHTS.is_file():
                    self._critic = Critic.load(PHOTO_CRITIC_WEIGHTS)   # the estimator is off
                else:
                    self._critic.estimator = self.mask_estimator
        return self._critic

    @property
    def mask_estimator(self):
        """The moving-part mask estimator (``model.part_mask``) whose mask refinement scores
        against instead of the network's own head, loaded on first use: ``mask_estimator`` None
        (the shipped weights where they are installed, else none), False (none), or a path."""
        if self._mask_estimator is None and self._mask_spec is not False:
            from .part_mask import DEFAULT_MASK_WEIGHTS, PartMaskEstimator
            if self._mask_spec is None and not DEFAULT_MASK_WEIGHTS.is_file():
                self._mask_spec = False
                return None
            self._mask_estimator = PartMaskEstimator.load(self._mask_spec)
        return self._mask_estimator

    @property
    def calibrator(self):
        """The confidence calibration (``refinement.confidence.Calibrator``) that gives each
        refined answer its ``confidence``, loaded on first use: ``confidence`` None (the shipped
        ``ca2t_core/weights/confidence.json`` where it is installed and the network and the
        critic and mask estimator are the shipped ones it was fitted with, else none), False
        (none), or a path."""
        if self._calibrator is None and self._confidence_spec is not False:
            from ..refinement.confidence import DEFAULT_CONFIDENCE, Calibrator
            shipped = (self.path.resolve() == DEFAULT_WEIGHTS.resolve() and self._critic_spec is None
                       and self._mask_spec is None)
            if self._confidence_spec is None and not (shipped and DEFAULT_CONFIDENCE.is_file()):
                self._confidence_spec = False
                return None
            self._calibrator = Calibrator.load(self._confidence_spec)
        return self._calibrator

    def confidence_of(self, hypotheses, pp: PointPrediction, moving, part_probabilities) -> tuple:
        """(features, confidence) of the first of the ranked ``hypotheses`` given the network's own
        answer ``pp`` / ``moving`` (P,) bool / ``part_probabilities`` (P,) before refinement
        (``refinement.confidence.answer_features``); confidence None without a calibrator or a
        feature it needs, features None without hypotheses."""
        from ..refinement.confidence import answer_features
        features = answer_features(hypotheses, moving, pp.motion.type, pp.type_probability, part_probabilities)
        calibrator = self.calibrator if features else None
        return features, None if calibrator is None else calibrator.probability(features)

    # ---- the network on normalized points ----------------------------------------------------
    def predict_points(self, image, shape_points, shape_labels, query_points, query_labels) -> PointPrediction:
        """Run the network on one image and the normalized object.

        ``image``: path or (H, W, 3) uint8; ``shape_points`` (N, 3) normalized rest state with
        part ids ``shape_labels`` (N,); ``query_points`` (Q, 3) to classify, part ids
        ``query_labels`` (Q,) in the same id space.
        """
        return self.predict_points_batch([image], [shape_points], [shape_labels], [query_points],
                                         [query_labels])[0]

    def predict_points_batch(self, images, shape_points, shape_labels, query_points, query_labels,
                             cameras=None) -> list:
        """:meth:`predict_points` for several samples in one network pass (evaluation): lists
        of the same arguments, one entry per sample; every sample must have the same number of
        shape points, query point counts may differ. ``cameras`` (B, 3, 4)
        (``network.camera_matrices``): the cameras of the pixel-aligned features instead of the
        pose branch's (the camera-error study of ``ca2t evaluate --camera-noise``). Returns a
        list of PointPrediction."""
        import torch
        import torch.nn.functional as F

        from ..formats.image_io import load_image
        from .network import decode, images_to_tensor
        batch = len(images)
        image_array = np.stack([load_image(image, self.config.resolution) for image in images])
        shape_xyz = np.stack([np.asarray(p, dtype=np.float32).reshape(-1, 3) for p in shape_points])
        shape_ids = np.stack([np.asarray(p, dtype=np.int64).reshape(-1) for p in shape_labels])
        query_xyz = [np.asarray(p, dtype=np.float32).reshape(-1, 3) for p in query_points]
        query_ids = [np.asarray(p, dtype=np.int64).reshape(-1) for p in query_labels]
        n_parts = int(max(shape_ids.max(), max(int(q.max()) if len(q) else 0 for q in query_ids))) + 1
        device = self.device
        with torch.no_grad():
            encoding, part_features = self.model.encode(
                images_to_tensor(image_array, device), torch.from_numpy(shape_xyz).to(device),
                torch.from_numpy(shape_ids).to(device), torch.arange(batch, dtype=torch.long, device=device),
                n_parts, None if cameras is None else torch.as_tensor(np.asarray(cameras, np.float32)).to(device))
            heads = self.model.heads(encoding)
            # queries padded to the longest (padding repeats the first point; its result is dropped)
            longest = max(len(q) for q in query_xyz)
            chunk = SEG_CHUNK if longest > SEG_CHUNK else longest
            probabilities = [[] for _ in range(batch)]
            for start in range(0, longest, SEG_CHUNK):
                chunk_xyz = np.stack([_pad(q[start:start + SEG_CHUNK], chunk) for q in query_xyz])
                chunk_ids = np.stack([_pad(q[start:start + SEG_CHUNK], chunk) for q in query_ids])
                logits = self.model.segment(encoding, part_features, torch.from_numpy(chunk_xyz).to(device),
                                            torch.from_numpy(chunk_ids).to(device))
                movable = torch.softmax(logits.float(), dim=2)[..., 1].cpu().numpy()
                for i in range(batch):
                    probabilities[i].append(movable[i, :max(0, min(SEG_CHUNK, len(query_xyz[i]) - start))])
            heads["seg"] = torch.zeros(batch, 0, 2)
            decoded = decode(heads, self.config)
            type_probability = torch.softmax(heads["type"], 1).cpu().numpy()
            masks = None
            if encoding.masks is not None:
                size = self.config.resolution
                masks = torch.sigmoid(F.interpolate(encoding.masks.float(), size=(size, size), mode="bilinear",
                                                    align_corners=False)).cpu().numpy()
        result = []
        for i in range(batch):
            motion = MotionParams(decoded["type_names"][i], decoded["axis"][i], decoded["origin"][i],
                                  decoded["magnitude"][i]).canonical()
            result.append(PointPrediction(
                decoded["angles"][i], motion, np.concatenate(probabilities[i]) if probabilities[i] else np.zeros(0),
                float(type_probability[i, int(decoded["type"][i])]),
                None if masks is None else masks[i, 0].astype(np.float32),
                None if masks is None else masks[i, 1].astype(np.float32)))
        return result

    def decide_parts(self, point_probabilities):
        """Per-part decision from (P, K) point probabilities: mean probability (P,), movable
        share (P,) and the moving mask (P,) with the highest-mean fallback."""
        p = np.asarray(point_probabilities, dtype=np.float64)
        mean = p.mean(1)
        share = (p > 0.5).mean(1)
        moving = share > self.threshold
        if not moving.any():
            moving[int(np.argmax(mean))] = True
        return mean, share, moving

    def pose_of(self, angles) -> CameraPose:
        fov = float(np.mean(self.config.fov_range))
        return CameraPose(float(angles[0]), float(angles[1]), float(angles[2]), fov,
                          fit_distance(UNIT_BOX_RADIUS, fov))

    # ---- the mesh path -----------------------------------------------------------------------
    def predict(self, image, vertices, faces, face_parts=None, seed: int = 0, refine=None,
                object_mask=None, part_mask=None, face_areas=None, box=None) -> Prediction:
        """Predict the articulation of a rest-state mesh from one image.

        ``image``: path or (H, W, 3) uint8 RGB. ``vertices`` (V, 3) in the caller's frame (+Z up,
        front towards -Y; any unit and offset), ``faces`` (F, 3) int. ``face_parts`` (F,) int
        candidate part id per face, or None for ``pseudo_parts`` (connected components). Ids are
        renumbered 0..P-1 in sorted order in the result. ``seed`` fixes the point sampling.
        ``refine``: None (the predictor's mode), True/"full", "snap", False/"raw" (see
        :meth:`refine_points`); ``object_mask``/``part_mask``: optional (H, W) [0, 1] target maps.
        ``face_areas`` (F,): the faces' areas over ``vertices`` when the caller has them (the
        add-on does), so that a million-face mesh is not measured twice. ``box``: where the
        object is in a busy photo, ``[x0, y0, x1, y1]`` pixels of ``image`` as given (the upright
        file, or the array): everything outside it turns grey first (:func:`photo_in_box`).
        ``Prediction.masks`` are on the pixels of ``image`` as given, the same frame as ``box``.
        """
        from ..formats.image_io import read_image
        from ..geometry.pseudo_parts import pseudo_parts
        from ..geometry.sampling import face_areas as areas_of
        from ..geometry.sampling import sample_labeled, sample_per_part
        v, f, used_vertices = _check_mesh(vertices, faces)
        if isinstance(image, (str, os.PathLike)):
            image = read_image(image)  # read once; its (upright) pixels are the masks' frame
        photo_size = np.shape(image)[:2]
        if box is not None:
            image = photo_in_box(image, box)
        if face_parts is None:
            parts = pseudo_parts(v, f, areas=face_areas)
        else:
            fp = np.asarray(face_parts).reshape(-1)
            if len(fp) != len(f) or not np.issubdtype(fp.dtype, np.integer):
                raise InputError(f"face_parts must be (F,) integers, one per face ({len(f)} faces), "
                                 f"got {fp.dtype} of length {len(fp)}")
            parts = np.unique(fp, return_inverse=True)[1].reshape(-1).astype(np.int64)
        norm = Normalization.from_points(used_vertices)
        nv = norm.apply(v)
        rng = np.random.default_rng(seed)
        # Once: the three samplings below all weigh the faces by area. The normalization is one
        # scale and a shift, so the caller's areas weigh them the same.
        areas = areas_of(nv, f) if face_areas is None else np.asarray(face_areas, dtype=np.float64).reshape(-1)
        shape, shape_labels = sample_labeled(nv, f, parts, self.config.shape_points, rng, areas)
        n_parts = int(parts.max()) + 1
        if n_parts == 1:
            # One candidate: classify each face by its centroid and split the mesh there.
            query = nv[f].mean(1)
            pp = self.predict_points(image, shape, shape_labels, query, np.zeros(len(f), np.int64))
            movable = pp.point_probabilities > 0.5
            face_parts_out = movable.astype(np.int64) if movable.any() else np.zeros(len(f), np.int64)
            groups = [pp.point_probabilities[face_parts_out == j] for j in range(int(face_parts_out.max()) + 1)]
            mean = np.array([g.mean() if len(g) else 0.0 for g in groups])
            share = np.array([(g > 0.5).mean() if len(g) else 0.0 for g in groups])
            moving = np.array([False, True]) if movable.any() else np.array([True])
            point_probs = pp.point_probabilities
        else:
            k = self.points_per_part
            query = sample_per_part(nv, f, parts, k, rng, areas)            # (P, K, 3)
            labels = np.repeat(np.arange(n_parts), k)
            pp = self.predict_points(image, shape, shape_labels, query.reshape(-1, 3), labels)
            point_probs = pp.point_probabilities.reshape(n_parts, k)
            mean, share, moving = self.decide_parts(point_probs)
            face_parts_out = parts
        hypotheses, pose = [], self.pose_of(pp.angles)
        mode = self.refine_mode if refine is None else refine_mode_of(refine)
        features = confidence = None
        if mode != "raw":
            pts, lab = sample_labeled(nv, f, face_parts_out, self.refine_settings.points, rng, areas)
            network, network_moving = pp, moving
            pp, moving, hypotheses = self.refine_points(image, pp, pts, lab, mean, moving, mode,
                                                        object_mask, part_mask)
            pose = hypotheses[0].pose
            features, confidence = self.confidence_of(hypotheses, network, network_moving, mean)
        masks = None if pp.masks is None else pp.masks.with_photo_size(photo_size)
        motion = norm.motion_from_normalized(pp.motion).canonical()
        return Prediction(pose=pose, motion=motion, motion_normalized=pp.motion,
                          normalization=norm, part_probabilities=mean, part_movable_share=share,
                          moving_parts=moving, face_parts=face_parts_out, point_probabilities=point_probs,
                          hypotheses=hypotheses, refine_settings=None if mode == "raw" else self.refine_settings,
                          masks=masks, confidence=confidence, confidence_features=features)

    # ---- refinement: snap to the part's geometry, render and compare (ca2t_core.refinement.refine) ------
    def refine_points(self, image, pp: PointPrediction, points, labels, part_probabilities, moving,
                      mode=None, object_mask=None, part_mask=None, true_pose=None, true_parts=None):
        """The network's answer ``pp`` / ``moving`` (P,) refined on the rest-state ``points``
        (N, 3, normalized) with part ids ``labels`` (N,): returns (PointPrediction of the best
        hypothesis, its moving parts (P,) bool, the ranked hypotheses). ``mode`` "raw" returns
        the input unchanged (one hypothesis). Masks: (H, W) [0, 1] maps of the network input
        image, else the network's own (``pp.object_mask`` / ``pp.part_mask``) where it has
        them, the moving part's from the :attr:`mask_estimator` (drawn at the pose branch's
        camera) where there is one, else a foreground estimate from the photo; the returned
        PointPrediction's ``masks`` (mode "full") are those refinement scored against, on the
        square input (``photo_size`` that of ``image``). ``true_pose`` / ``true_parts``: the
        oracle camera and moving parts of ``ca2t evaluate --oracle`` (see ``refine.refine``)."""
        from ..formats.image_io import load_image
        from ..refinement.refine import refine as refine_hypotheses
        mode = self.refine_mode if mode is None else refine_mode_of(mode)
        masks_from = "given" if part_mask is not None else "model"
        object_from = "given" if object_mask is not None else "model"
        object_mask = getattr(pp, "object_mask", None) if object_mask is None else object_mask
        part_mask = getattr(pp, "part_mask", None) if part_mask is None else part_mask
        img = load_image(image, self.config.resolution) if mode == "full" else None
        if mode == "full" and masks_from == "model" and self.mask_estimator is not None:
            maps = self.mask_estimator.estimate(img, points, labels, self.pose_of(pp.angles))
            part_mask, masks_from = maps.channel("moving"), "estimator"
        hyps = refine_hypotheses(points, labels, part_probabilities, moving, pp.motion, pp.type_probability,
                                 self.pose_of(pp.angles), img, object_mask, part_mask, mode, masks_from,
                                 critic=self.critic if mode == "full" else None, true_pose=true_pose,
                                 true_parts=true_parts, settings=self.refine_settings)
        best = hyps[0]
        masks = _scored_masks(img, object_mask, part_mask, object_from, masks_from) if mode == "full" else None
        out = PointPrediction(best.pose.angles(), best.motion, pp.point_probabilities, pp.type_probability,
                              masks=masks)
        return out, best.moving_parts.copy(), hyps


def _scored_masks(img, object_mask, part_mask, object_from: str, part_from: str) -> PhotoMasks:
    """The masks render-and-compare scored ``img`` (R, R, 3), the network input, against, as
    ``render_compare.Targets`` chooses them, at R: ``PhotoMasks`` of the square."""
    from ..refinement.render_compare import Targets
    size = img.shape[0]
    targets = Targets.from_inputs(img, object_mask, part_mask, size=size)
    return PhotoMasks(targets.object.astype(np.float32),
                      None if targets.part is None else targets.part.astype(np.float32),
                      "photo" if targets.estimated else object_from,
                      None if targets.part is None else part_from, (size, size))


def photo_in_box(image, box) -> np.ndarray:
    """(S, S, 3) uint8: the photo ``image`` (path or (H, W, 3|4) array) grey outside the object
    ``box`` ([x0, y0, x1, y1] pixels of it, ``formats.image_io.grey_outside_box``), padded to a
    square. Raises ``InputError`` for a box that does not fit the photo."""
    from ..formats.image_io import composite, grey_outside_box, read_image, to_square
    if isinstance(image, (str, os.PathLike)):
        rgb = read_image(image)
    else:
        rgb = np.asarray(image)
        if rgb.ndim != 3 or rgb.shape[2] not in (3, 4) or rgb.dtype != np.uint8:
            raise InputError(f"an image with a box must be an (H, W, 3) uint8 array or a file, got "
                             f"{rgb.dtype} {rgb.shape}")
        rgb = composite(rgb) if rgb.shape[2] == 4 else rgb
    return to_square(grey_outside_box(rgb, box))


def refine_mode_of(refine) -> str:
    """"raw", "snap" or "full" from a mode name or a bool (True: "full", False: "raw")."""
    if refine is True or refine is None:
        return "full"
    if refine is False:
        return "raw"
    if refine not in ("raw", "snap", "full"):
        raise ValueError(f"refine must be True, False, 'raw', 'snap' or 'full', not {refine!r}")
    return refine


def _check_mesh(vertices, faces):
    try:
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces)
    except (TypeError, ValueError) as exc:
        raise InputError(f"vertices must be (V, 3) numbers and faces (F, 3) integers ({exc})") from exc
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise InputError(f"vertices must be (V, 3) with V >= 3, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError("the mesh has non-finite vertex coordinates (NaN or inf); clean it up first")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise InputError(f"faces must be (F, 3) triangle indices with F >= 1, got shape {f.shape}; "
                         "triangulate the mesh first")
    if not np.issubdtype(f.dtype, np.integer):
        raise InputError(f"faces must be integer vertex indices, got {f.dtype}")
    f = f.astype(np.int64, copy=False)
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(f"faces index vertices up to {f.max()} but there are only {len(v)} vertices")
    used = np.zeros(len(v), bool)  # the vertices the faces use, in index order (np.unique without the sort)
    used[f.reshape(-1)] = True
    corners = v[used]
    ext = max(float(np.ptp(corners[:, k])) for k in range(3))  # per column: faster, the same value
    if not ext > 0:
        raise InputError("the mesh has zero size (all vertices at one point)")
    return v, f, corners
