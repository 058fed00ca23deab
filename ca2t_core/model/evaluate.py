"""``ca2t evaluate``: the paper's Table 2 columns for CA2T-Net, RandMot and FreqMot on the same
samples.

    ca2t evaluate --data DIR [--checkpoint CKPT] [--split o_split|i_split|all] --json OUT.json
                  [--grid OUT.png] [--max-samples N] [--image-ablation grey] [--no-refine]
                  [--refine-mode raw|snap|full] [--batch-size N] [--per-sample FILE.jsonl]
                  [--oracle camera|masks|part|box|object ...]

Default split: the O-split's val samples (``all``: every sample in DIR). Without
``--checkpoint`` the shipped weights are used. Per sample, the candidate parts are the object's
links (its stored ``part_points``, 100 points each); CA2T-Net runs through the ``Predictor``'s
network path on the stored points; the baselines use the statistics stored in the checkpoint.
Seg is the per-point accuracy over 1000 of the object's segmentation points, with each point
called moving when its part is (the part-level decision the mesh gets); Chamfer / F1@0.1
compare those points articulated by the prediction (predicted parts moved by the predicted
motion) with the points articulated by the truth. Metric definitions: ``ca2t_core.model.metrics``.

``part_acc`` is the share of samples whose set of moving parts is exactly right (the per-point
Seg hides a wrong part: the body is most of the points). ``--image-ablation grey`` replaces
every photo by flat grey: a model that reads the image falls to about FreqMot there. The network
runs on ``--batch-size`` samples at once; refinement (``--refine-mode``, default the
Predictor's: snap + render-and-compare) runs per sample after it.

``--per-sample FILE.jsonl``: one JSON line per sample (:data:`PER_SAMPLE_KEYS`, the form of
``docs/conventions.md``): its id, object and moving link, the true and the predicted type, the
first answer's axis error (degrees) and hinge-line distance (null unless both are revolute), its
camera's rotation error (degrees), whether its moving parts are right, the rank (1-10) of the
first successful hypothesis or null, the first answer's failure reason (``metrics.failure_reason``: "part",
"type", "axis", "hinge_line" or null), the IoU of the model's moving-part mask with the label
mask (null without one), the first answer's ``confidence_features``
(``refinement.confidence.FEATURES``, what ``ca2t calibrate`` fits on; null with the network
alone) and its ``confidence`` (null without a calibration). Written once at the end, under a
temporary name renamed into place.

The confidence (``--confidence PATH|none``, default the shipped calibration where installed):
with one, the ``ca2t`` row has ``confidence_ece`` (expected calibration error, 10 equal-width
bins) and ``confidence_brier`` of the answers' confidence against success@1, and
``confidence_report`` (those, the reliability bins and how success@1 splits between the
answers the panel calls "likely right" and "check the next hypotheses"); all null without.

The oracle rungs (``--oracle``, repeatable) give refinement, or the photo, a true input: the
camera, the label masks, the moving parts; ``box``: the photo greyed outside the object's box
(the sample's ``object_box`` where its JSON has one, else the box of the label mask's object
pixels), ``object``: greyed outside the label mask's object pixels (what a user's box or cut-out
of the object is worth; the network, refinement and the critic all see the greyed photo).
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import numpy as np

__all__ = ["COLUMNS", "EVAL_SEG_POINTS", "GREY", "HIGHER_IS_BETTER", "METHODS", "ORACLES", "PAPER_ROWS",
           "PER_SAMPLE_KEYS", "SUCCESS_KEYS", "add_arguments", "draw_grid", "evaluate", "format_table",
           "run", "splat", "write_per_sample"]

METHODS = ("ca2t", "randmot", "freqmot")
EVAL_SEG_POINTS = 1000

# Table 2 of the paper (fractions; chamfer on the paper's own scale, not comparable here).
PAPER_ROWS = {
    "o_split": {"pose_acc30": 0.740, "type_acc": 0.915, "axis_err_deg": 58.7, "origin_l1": 0.605,
                "mag_r_err_deg": 51.9, "mag_p_err": 0.230, "seg_acc": 0.818, "chamfer": 1.54, "f1_01": 0.333},
    "i_split": {"pose_acc30": 0.890, "type_acc": 0.992, "axis_err_deg": 6.23, "origin_l1": 0.274,
                "mag_r_err_deg": 36.7, "mag_p_err": 0.166, "seg_acc": 0.922, "chamfer": 1.05, "f1_01": 0.425},
}
COLUMNS = [("pose_acc30", "Pose", "%"), ("type_acc", "Type", "%"), ("axis_err_deg", "Axis", "deg"),
           ("axis_median_deg", "Ax-med", "deg"), ("part_acc", "Part", "%"),
           ("origin_l1", "Origin", ""), ("mag_r_err_deg", "Mag-R", "deg"), ("mag_p_err", "Mag-P", ""),
           ("seg_acc", "Seg", "%"), ("chamfer", "Chamf", ""), ("f1_01", "F1@0.1", "%"), ("n", "n", "")]
HIGHER_IS_BETTER = {"pose_acc30", "type_acc", "seg_acc", "f1_01", "part_acc"}
GREY = 128  # the flat image of --image-ablation grey
ORACLES = ("camera", "masks", "part", "box", "object")
SUCCESS_KEYS = ("success", "success_top3", "success_top10", "candidate_recall")
# The keys of docs/conventions.md (the stable form other tools read).
PER_SAMPLE_KEYS = ("id", "object", "link", "gt_type", "pred_type", "axis_deg", "origin_line", "rot_err",
                   "part_right", "first_success", "failure", "part_mask_iou", "scored_part_mask_iou",
                   "part_mask_source", "confidence_features", "confidence")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, help="rendered dataset folder")
    p.add_argument("--checkpoint", default=None, help="checkpoint or weights (default: shipped weights)")
    p.add_argument("--split", default="o_split", choices=("o_split", "i_split", "all"),
                   help="o_split / i_split: that split's val samples; all: every sample (default o_split)")
    p.add_argument("--json", required=True, help="write the table here (method -> metrics)")
    p.add_argument("--grid", default=None, help="PNG grid of qualitative results")
    p.add_argument("--max-samples", type=int, default=None, help="evaluate at most N samples (evenly spaced)")
    p.add_argument("--seed", type=int, default=0, help="seed of point sampling and the baselines' draws")
    p.add_argument("--device", default="cpu")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--image-ablation", choices=("none", "grey"), default="none",
                   help="grey: replace every photo by flat grey (does the model read the image?)")
    p.add_argument("--refine-mode", choices=("raw", "snap", "full"), default=None,
                   help="raw: the network alone; snap: joints snapped to the part's geometry; full: "
                   "snap + render-and-compare against the photo (default: full, as the add-on)")
    p.add_argument("--no-refine", action="store_true", help="the same as --refine-mode raw")
    p.add_argument("--batch-size", type=int, default=32, help="samples per network pass (default 32)")
    p.add_argument("--camera-noise", type=float, default=None, metavar="DEG",
                   help="pixel-aligned models: read the photo with the true camera plus Gaussian angle "
                   "noise of DEG degrees instead of the predicted camera (how accuracy falls with the "
                   "camera error)")
    p.add_argument("--refine-masks", choices=("model", "labels"), default="model",
                   help="what render-and-compare scores against: the model's 2D masks (as in use) or "
                   "the renderer's label masks (samples/<id>_mask.png: what perfect mask heads would give)")
    p.add_argument("--oracle", action="append", default=[], choices=ORACLES,
                   help="give refinement a true input (repeatable): camera (the true camera, fov and "
                   "distance; no camera search), masks (the renderer's label masks, as --refine-masks "
                   "labels), part (the true moving parts, the only part set tried), box (the photo greyed "
                   "outside the object's box: the sample's object_box, else the label mask's), object "
                   "(the photo greyed outside the label mask's object pixels)")
    p.add_argument("--per-sample", default=None, metavar="FILE.jsonl",
                   help="also write one JSON line per sample: id, object, link, true / predicted type, axis "
                   "error, hinge-line distance, parts right, rank of the first success, failure reason, "
                   "part-mask IoU")
    p.add_argument("--mask-estimator", default=None, metavar="PATH|none",
                   help="moving-part mask estimator weights that refinement scores against (default: the "
                   "shipped ones where installed; none: the network's own mask head)")
    p.add_argument("--refine-settings", default=None, metavar="JSON",
                   help="refinement's tuning values from this file (RefineSettings.to_dict's keys; a key left "
                   "out keeps its default), e.g. a sweep's candidate")
    p.add_argument("--critic", default=None, metavar="PATH|none",
                   help="joint-critic weights that rank the hypotheses (default: the shipped ones; "
                   "none: the mask score ranks, as before the critic)")
    p.add_argument("--confidence", default=None, metavar="PATH|none",
                   help="confidence calibration of the answers (`ca2t calibrate`; default: the shipped "
                   "ca2t_core/weights/confidence.json where installed; none: no confidence)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads (default: the cores, at most 4)")


def run(args) -> int:
    from ..formats.outputs import OutputPlan, dataset_reads
    # Every output checked before any work, written under a temporary name, renamed at the end.
    reads, protected = dataset_reads("--data", args.data)
    plan = OutputPlan({"--data": args.data, "--checkpoint": args.checkpoint,
                       "--critic": None if (args.critic or "").lower() == "none" else args.critic,
                       "--mask-estimator": None if (args.mask_estimator or "").lower() == "none"
                       else args.mask_estimator, "--refine-settings": args.refine_settings,
                       "--confidence": None if (args.confidence or "").lower() == "none" else args.confidence},
                      reads, protected)
    with plan:
        json_tmp = plan.file("--json", args.json)
        grid_tmp = plan.file("--grid", args.grid) if args.grid else None
        per_sample_tmp = plan.file("--per-sample", args.per_sample) if args.per_sample else None
        status = _run(args, json_tmp, grid_tmp, per_sample_tmp)
        plan.commit()
    return status


def _run(args, json_tmp, grid_tmp, per_sample_tmp=None) -> int:
    import torch

    from ..data.dataset import RenderedDataset, present_samples
    from ..errors import InputError
    from ..refinement.refine import DEFAULT_SETTINGS, RefineSettings
    from .predictor import Predictor
    ids, missing = present_samples(args.data, args.split, "val", "ca2t evaluate")
    torch.set_num_threads(max(1, int(args.threads or min(4, os.cpu_count() or 1))))
    critic = False if (args.critic or "").lower() == "none" else args.critic
    estimator = False if (args.mask_estimator or "").lower() == "none" else args.mask_estimator
    settings = DEFAULT_SETTINGS
    if args.refine_settings:
        try:
            settings = RefineSettings.from_dict(json.loads(Path(args.refine_settings).read_text()))
        except (OSError, ValueError, TypeError) as exc:
            raise InputError(f"--refine-settings {args.refine_settings}: not refinement settings ({exc})") from None
    confidence = False if (args.confidence or "").lower() == "none" else args.confidence
    predictor = Predictor(args.checkpoint, device=args.device, critic=critic, mask_estimator=estimator,
                          refine_settings=settings, confidence=confidence)
    if args.max_samples and len(ids) > args.max_samples:
        ids = [ids[int(i)] for i in np.linspace(0, len(ids) - 1, args.max_samples).round().astype(int)]
    # Images go through the Predictor's own loading (the path a user's photo takes): no cache.
    data = RenderedDataset(args.data, predictor.config, ids, images=False)
    if args.batch_size < 1:
        raise InputError(f"--batch-size must be at least 1, not {args.batch_size}")
    if args.max_samples is not None and args.max_samples < 1:
        raise InputError(f"--max-samples must be at least 1, not {args.max_samples}")
    mode = "raw" if args.no_refine else (args.refine_mode or predictor.refine_mode)
    per_sample = [] if args.per_sample else None
    import time
    start = time.perf_counter()
    table, qualitative = evaluate(data, predictor, seed=args.seed, progress=not args.no_progress,
                                  keep=8 if args.grid else 0, grey=args.image_ablation == "grey",
                                  refine=mode, batch_size=args.batch_size, camera_noise=args.camera_noise,
                                  label_masks=args.refine_masks == "labels" or "masks" in args.oracle,
                                  oracles=tuple(args.oracle), per_sample=per_sample)
    seconds = time.perf_counter() - start
    table["settings"] = {"refine": mode, "image_ablation": args.image_ablation, "split": args.split,
                         "checkpoint": str(predictor.path), "camera_noise_deg": args.camera_noise,
                         "refine_masks": args.refine_masks, "oracle": sorted(set(args.oracle)),
                         "critic": None if mode != "full" or predictor.critic is None else str(predictor.critic.path),
                         "mask_estimator": None if mode != "full" or predictor.mask_estimator is None
                         else str(predictor.mask_estimator.path),
                         "confidence": None if mode == "raw" or predictor.calibrator is None
                         else predictor.calibrator.path,
                         "missing_samples": len(missing), "seconds": round(seconds, 2),
                         "samples_per_s": round(len(data) / max(seconds, 1e-9), 2),
                         "threads": torch.get_num_threads(),
                         "refine_settings": None if mode == "raw" else predictor.refine_settings.to_dict()}
    Path(json_tmp).write_text(json.dumps(table, indent=1) + "\n")
    if per_sample is not None:
        write_per_sample(per_sample, per_sample_tmp)
    print(format_table(table, args.split))
    if table["ca2t"].get("object_mask_iou") is not None:
        print(f"2D mask heads (IoU at 64 px with the label masks): object {table['ca2t']['object_mask_iou']:.3f}, "
              f"moving part {table['ca2t']['part_mask_iou']:.3f}")
    if table["ca2t"].get("scored_part_mask_iou") is not None:
        print(f"the moving-part mask refinement scored against (IoU at 64 px, {table['ca2t']['scored_part_masks']} "
              f"images that kept one): {table['ca2t']['scored_part_mask_iou']:.3f}")
    row = table["ca2t"]
    print("success@1 / @3 / @10: " + " / ".join(f"{100 * row[k]:.1f}%" for k in SUCCESS_KEYS[:3])
          + f"; candidate recall {100 * row['candidate_recall']:.1f}%"
          + "".join(f"; {m} success {100 * table[m]['success']:.1f}%" for m in METHODS[1:]))
    if row.get("confidence_ece") is not None:
        from ..refinement.confidence import format_report
        print(f"{format_report(row['confidence_report'])}\n  (calibration: {table['settings']['confidence']})")
    if args.grid:
        draw_grid(qualitative, grid_tmp)
        print(f"qualitative grid: {args.grid}")
    print(f"{len(data)} samples in {seconds:.1f} s ({len(data) / max(seconds, 1e-9):.1f} samples/s, "
          f"{torch.get_num_threads()} threads, refinement {mode})")
    print(f"metrics: {args.json}")
    if per_sample is not None:
        print(f"per sample: {args.per_sample}")
    return 0


def write_per_sample(records: list, path) -> None:
    """``records`` (dicts of :data:`PER_SAMPLE_KEYS`) as JSON lines at ``path``: written under a
    temporary name in the same folder and renamed into place, so a reader never sees half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w") as f:
            for rec in records:
                f.write(json.dumps(rec) + "\n")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def evaluate(data, predictor, seed: int = 0, progress: bool = True, keep: int = 0, grey: bool = False,
             refine: str = "raw", batch_size: int = 32, camera_noise: float | None = None,
             label_masks: bool = False, oracles: tuple = (), per_sample: list | None = None):
    """Score CA2T-Net (``predictor``) and the baselines on every sample of ``data``.

    ``grey``: every image replaced by flat grey; ``refine``: the Predictor's refinement mode
    (raw / snap / full); ``camera_noise`` (degrees): the pixel-aligned features read the photo
    with the true camera plus that much angle noise (None: the predicted camera, as in use);
    ``label_masks``: render-and-compare scores against the samples' label masks, not the model's;
    ``oracles``: "camera" / "part" give refinement the true camera / moving parts, "box" /
    "object" grey the photo outside the true object box / mask (:func:`grey_outside`);
    ``per_sample``: a list that gets one dict per sample (:data:`PER_SAMPLE_KEYS`).
    Returns ``{method: aggregate row}`` and up to ``keep`` qualitative
    records (evenly spaced samples) for :func:`draw_grid`.
    """
    from tqdm import tqdm

    from ..data.dataset import choose, read_label_mask
    from ..formats.image_io import load_image
    from ..geometry.camera import CameraPose, rotation_errors_deg
    from ..geometry.motion import MotionParams
    from .baselines import FreqMot, RandMot
    from .metrics import aggregate, axis_error_deg, failure_reason, is_success, joint_errors, score_sample
    if not predictor.baselines:
        from ..errors import WeightsError
        raise WeightsError(f"{predictor.path} holds no baseline statistics; use a checkpoint written by `ca2t train`")
    baselines = [RandMot(predictor.baselines), FreqMot(predictor.baselines)]
    cfg = predictor.config
    results = {m: [] for m in METHODS}
    parts_right = {m: [] for m in METHODS}
    successes = {m: [] for m in METHODS}       # per sample: success of the first 1, 3, 10 answers
    recall = []
    confidences = []                          # (confidence, success@1) of the answers that have one
    # the model's 2D heads against the label masks; "scored_part": the moving-part mask refinement
    # scored against (the estimator's, where it is on), where refinement kept one
    mask_ious = {"object": [], "part": [], "scored_part": []}
    keep_at = set(np.linspace(0, len(data) - 1, keep).round().astype(int).tolist()) if keep else set()
    qualitative = []
    k = predictor.points_per_part
    bar = tqdm(total=len(data), desc="evaluate", unit="sample", disable=not progress)
    for start in range(0, len(data), max(1, int(batch_size))):
        idx = list(range(start, min(len(data), start + int(batch_size))))
        rngs, inputs = {}, []
        for i in idx:
            obj = data.objects[data.object_index[i]]
            rng = np.random.default_rng([seed, i])
            sp = choose(rng, len(obj.shape_points), cfg.shape_points)
            parts = obj.part_points[:, :k] if obj.part_points.shape[1] >= k else \
                obj.part_points[:, choose(rng, obj.part_points.shape[1], k)]
            image = np.full((cfg.resolution, cfg.resolution, 3), GREY, np.uint8) if grey else \
                load_image(data.root / "samples" / f"{data.ids[i]}.png", cfg.resolution)
            if "box" in oracles or "object" in oracles:
                image = _oracle_photo(image, data.root, data.ids[i], data.meta[i], "object" in oracles)
            rngs[i] = rng
            inputs.append((image, obj.shape_points[sp], obj.shape_labels[sp], parts.reshape(-1, 3),
                           np.repeat(np.arange(len(obj.link_names)), parts.shape[1])))
        cams = None
        if camera_noise is not None:
            from ..data.dataset import camera_matrix_np
            cams = []
            for i in idx:
                pose = data.meta[i]["pose"]
                noise = np.random.default_rng([seed, i, 3]).normal(0, 1, 3) * [1, 1, 0.5] * float(camera_noise)
                cams.append(camera_matrix_np(np.array([pose["azimuth"], pose["elevation"], pose["inplane"]])
                                             + noise, pose["fov"], pose["distance"]))
        pps = predictor.predict_points_batch(*zip(*inputs, strict=True), cameras=cams)
        for i, pp, (image, *_rest) in zip(idx, pps, inputs, strict=True):
            obj = data.objects[data.object_index[i]]
            meta, rng = data.meta[i], rngs[i]
            gt = MotionParams.from_dict(meta["motion"]).canonical()
            n_links = len(obj.link_names)
            mean, _, moving = predictor.decide_parts(pp.point_probabilities.reshape(n_links, -1))
            labels = read_label_mask(data.root, data.ids[i]) if (pp.object_mask is not None or label_masks) else None
            part_iou = None
            if pp.object_mask is not None and labels is not None and not grey:
                part_iou = _score_masks(mask_ious, pp, labels)["part"]
            hyps = features = confidence = scored = scored_iou = None
            network, network_moving = pp, moving
            if refine != "raw":
                r = choose(rng, len(obj.seg_points), predictor.refine_settings.points)
                masks = _label_masks(labels, data.root, data.ids[i]) if label_masks else (None, None)
                pp, moving, hyps = predictor.refine_points(
                    image, pp, obj.seg_points[r], obj.seg_labels[r], mean, moving, refine, *masks,
                    true_pose=CameraPose.from_dict(meta["pose"]) if "camera" in oracles else None,
                    true_parts=data.moving_links[i] if "part" in oracles else None)
                features, confidence = predictor.confidence_of(hyps, network, network_moving, mean)
                scored = getattr(pp, "masks", None)
                if scored is not None and scored.square_part is not None and labels is not None and not grey:
                    scored_iou = _mask_iou(labels == 2, scored.square_part)
                    mask_ious["scored_part"].append(scored_iou)
            recall.append(_candidate_recalled(obj, data.moving_links[i], gt, np.random.default_rng([seed, i, 7]),
                                              predictor.refine_settings.points))
            seg = choose(rng, len(obj.seg_points), EVAL_SEG_POINTS)
            seg_pts, seg_lab = obj.seg_points[seg], obj.seg_labels[seg]
            gt_moving = data.moving_links[i][seg_lab]
            preds = {"ca2t": (pp.angles, pp.motion, moving)}
            shares = obj.area_shares()
            for b in baselines:
                bp = b.predict(shares, rng)
                preds[b.name] = (bp.angles, bp.motion.canonical(), bp.moving_parts)
            for name, (angles, motion, mov) in preds.items():
                err = float(rotation_errors_deg(angles, data.angles[i])[0])
                results[name].append(score_sample(err, motion, gt, seg_pts, mov[seg_lab], gt_moving))
                parts_right[name].append(bool(np.array_equal(np.asarray(mov, bool), data.moving_links[i])))
                answers = [(h.moving_parts, h.motion) for h in hyps] if (name == "ca2t" and hyps) else [(mov, motion)]
                hits = [is_success(a_mov, data.moving_links[i], a_mot, gt) for a_mov, a_mot in answers[:10]]
                successes[name].append([any(hits[:1]), any(hits[:3]), any(hits[:10])])
                if name == "ca2t" and confidence is not None:
                    confidences.append((confidence, float(hits[0])))
                if name == "ca2t" and per_sample is not None:
                    first_mov, first = answers[0]
                    axis_err, hinge = joint_errors(first, gt)
                    per_sample.append({
                        "id": data.ids[i], "object": meta.get("object"), "link": meta.get("link"),
                        "gt_type": gt.type, "pred_type": first.type, "axis_deg": round(axis_err, 3),
                        "origin_line": None if hinge is None else round(hinge, 4), "rot_err": round(err, 3),
                        "part_right": bool(np.array_equal(np.asarray(first_mov, bool), data.moving_links[i])),
                        "first_success": next((r + 1 for r, h in enumerate(hits) if h), None),
                        "failure": failure_reason(first_mov, data.moving_links[i], first, gt),
                        "part_mask_iou": None if part_iou is None else round(part_iou, 4),
                        "scored_part_mask_iou": None if scored_iou is None else round(scored_iou, 4),
                        "part_mask_source": None if scored is None else scored.part_source,
                        "confidence_features": None if features is None else
                        {k: None if v is None else round(v, 5) for k, v in features.items()},
                        "confidence": None if confidence is None else round(confidence, 4)})
            if i in keep_at:
                qualitative.append({"image": image, "pose": CameraPose.from_dict(meta["pose"]),
                                    "points": seg_pts, "gt_moving": gt_moving, "gt": gt,
                                    "pred_moving": moving[seg_lab], "pred": pp.motion, "id": data.ids[i]})
        bar.update(len(idx))
    bar.close()
    table = {}
    for m, r in results.items():
        row = aggregate(r)
        row["part_acc"] = float(np.mean(parts_right[m])) if parts_right[m] else float("nan")
        axes = axis_error_deg([x.pred.axis for x in r], [x.pred.magnitude for x in r],
                              [x.gt.axis for x in r], [x.gt.magnitude for x in r]) if r else []
        row["axis_median_deg"] = float(np.median(axes)) if len(axes) else float("nan")
        hits = np.asarray(successes[m], dtype=np.float64).reshape(-1, 3)
        for j, key in enumerate(SUCCESS_KEYS[:3]):
            row[key] = float(hits[:, j].mean()) if len(hits) else float("nan")
        row["candidate_recall"] = float(np.mean(recall)) if recall else float("nan")
        table[m] = row
    for k, v in mask_ious.items():   # mean IoU at 64 px of the heads' masks thresholded at 0.5
        table["ca2t"][f"{k}_mask_iou"] = float(np.mean(v)) if v else None
    table["ca2t"]["scored_part_masks"] = len(mask_ious["scored_part"])
    # How well the answers' confidence predicts success@1 (None without a calibration).
    from ..refinement.confidence import calibration_report
    report = calibration_report(*zip(*confidences, strict=True)) if confidences else None
    table["ca2t"]["confidence_ece"] = None if report is None else report["ece"]
    table["ca2t"]["confidence_brier"] = None if report is None else report["brier"]
    table["ca2t"]["confidence_report"] = report
    return table, qualitative


def _candidate_recalled(obj, gt_moving, gt, rng, n_points: int) -> bool:
    """With the true moving links ``gt_moving`` (L,) bool given, is the true joint ``gt`` among
    the unblocked geometric candidates of the part (``metrics.joint_matches`` at the recall
    tolerances)? On ``n_points`` of the object's points (``RefineSettings.points``), as refinement sees it."""
    from ..data.dataset import choose
    from ..refinement.joint_candidates import joint_candidates
    from .metrics import RECALL_AXIS_DEG, RECALL_ORIGIN, joint_matches
    r = choose(rng, len(obj.seg_points), n_points)
    pts, on = obj.seg_points[r].astype(np.float64), np.asarray(gt_moving, bool)[obj.seg_labels[r]]
    if not on.any() or on.all():
        return False
    return any(not c.blocked and joint_matches(c.motion, gt, RECALL_AXIS_DEG, RECALL_ORIGIN)
               for c in joint_candidates(pts[on], pts[~on]))


def _label_masks(labels, root, sid: str):
    """(object, moving part) float maps of a sample's label mask ``labels`` (0 / 1 / 2; None:
    the sample has none, an error naming its file)."""
    from ..data.dataset import label_mask_path
    from ..errors import InputError
    if labels is None:
        raise InputError(f"--refine-masks labels: {label_mask_path(root, sid)} is missing (render with --masks)")
    return (labels > 0).astype(np.float32), (labels == 2).astype(np.float32)


def _score_masks(ious: dict, pp, labels) -> dict:
    """Append the IoU of the predicted object / moving-part masks with a sample's label mask
    ``labels`` (0 background, 1 static, 2 moving); returns this sample's {"object", "part"} IoUs."""
    out = {}
    for key, truth, pred in (("object", labels > 0, pp.object_mask), ("part", labels == 2, pp.part_mask)):
        out[key] = _mask_iou(truth, pred)
        ious[key].append(out[key])
    return out


def _mask_iou(truth, pred) -> float:
    """IoU at 64 px of the bool label mask ``truth`` with the [0, 1] map ``pred`` thresholded at 0.5."""
    from ..refinement.render_compare import downsample
    t, q = downsample(np.asarray(truth, np.float32), 64) >= 0.5, downsample(pred, 64) >= 0.5
    union = np.logical_or(t, q).sum()
    return float(np.logical_and(t, q).sum() / union) if union else 1.0


# ---- the photo oracles: the photo greyed outside the true object box or mask ----------------
def _oracle_photo(image, root, sid: str, meta: dict, object_mask: bool) -> np.ndarray:
    """The network input ``image`` (R, R, 3) of sample ``sid`` greyed outside its object's
    mask (``object_mask``) or box (the JSON's ``object_box``, else the label mask's box), as
    ``ca2t transfer --box`` greys a photo (``image_io.grey_outside_box`` / ``grey_outside_mask``)."""
    from ..data.dataset import label_mask_path, read_label_mask
    from ..data.render_plan import object_box
    from ..errors import InputError
    from ..formats.image_io import grey_outside_box, grey_outside_mask
    r = image.shape[0]
    box = None if object_mask else meta.get("object_box")
    if box is not None:
        scale = r / float(meta.get("resolution") or r)
        x0, y0, x1, y1 = (float(v) * scale for v in box)
        return grey_outside_box(image, (x0, y0, min(x1, r), min(y1, r)))
    labels = read_label_mask(root, sid, r)
    if labels is None:
        raise InputError(f"--oracle {'object' if object_mask else 'box'}: {label_mask_path(root, sid)} is missing "
                         "(render with --masks)")
    if not (labels > 0).any():
        return np.full_like(image, GREY)
    if object_mask:
        return grey_outside_mask(image, labels > 0, margin=0)
    return grey_outside_box(image, object_box(labels))


def _fmt(key: str, v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if key == "n":
        return str(int(v))
    if key in HIGHER_IS_BETTER:
        return f"{100 * v:.1f}%"
    return f"{v:.3f}" if abs(v) < 10 else f"{v:.1f}"


def format_table(table: dict, split: str) -> str:
    """The Table 2 columns, one row per method, plus the paper's row of the split."""
    header = f"{'method':16s}" + "".join(f"{title:>9s}" for _, title, _ in COLUMNS)
    lines = [header, "-" * len(header)]
    for m in METHODS:
        lines.append(f"{m:16s}" + "".join(f"{_fmt(k, table[m].get(k)):>9s}" for k, _, _ in COLUMNS))
    paper = PAPER_ROWS.get(split)
    if paper:
        lines.append(f"{'paper ' + split:16s}" + "".join(f"{_fmt(k, paper.get(k)):>9s}" for k, _, _ in COLUMNS))
        lines.append("(paper Chamfer is on its own scale; this project's Chamfer is the mean "
                     "nearest-neighbour distance sum in normalized units)")
    return "\n".join(lines)


# ---- qualitative grid ------------------------------------------------------------------------
def splat(points, colors, pose, size: int) -> np.ndarray:
    """(size, size, 3) uint8 point-splat rendering of (N, 3) points with (N, 3) uint8 colours
    seen by ``pose`` (a CameraPose): far points first, each a 3x3 pixel square."""
    img = np.full((size, size, 3), 255, np.uint8)
    uv, depth = pose.project(points, size, size)
    ok = np.isfinite(uv).all(1) & (depth > 0)
    order = np.argsort(-depth[ok])
    uv, col = uv[ok][order], np.asarray(colors)[ok][order]
    x = np.floor(uv[:, 0]).astype(int)
    y = np.floor(uv[:, 1]).astype(int)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            xx, yy = x + dx, y + dy
            inside = (xx >= 0) & (xx < size) & (yy >= 0) & (yy < size)
            img[yy[inside], xx[inside]] = col[inside]
    return img


def draw_grid(records: list, path, size: int = 192) -> None:
    """Rows: input image | ground-truth articulated shape | predicted articulated shape, both
    rendered from the input image's camera (moving points red, static grey)."""
    from PIL import Image, ImageDraw

    from .metrics import articulate
    rows = max(1, len(records))
    grid = Image.new("RGB", (3 * size, rows * size + 20), "white")
    d = ImageDraw.Draw(grid)
    for j, title in enumerate(("input", "ground truth", "prediction")):
        d.text((j * size + 5, 4), title, fill=(0, 0, 0))
    for r, rec in enumerate(records):
        y0 = 20 + r * size
        grid.paste(Image.fromarray(np.asarray(rec["image"])).resize((size, size)), (0, y0))
        for j, (mov, motion) in enumerate(((rec["gt_moving"], rec["gt"]), (rec["pred_moving"], rec["pred"]))):
            pts = articulate(rec["points"], mov, motion)
            col = np.where(np.asarray(mov)[:, None], [[220, 40, 40]], [[140, 140, 140]]).astype(np.uint8)
            grid.paste(Image.fromarray(splat(pts, col, rec["pose"], size)), ((j + 1) * size, y0))
        d.text((5, y0 + 4), rec["id"], fill=(255, 255, 0))
    import io

    from ..formats.outputs import atomic_write
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    grid.save(buf, "PNG")
    atomic_write(path, buf.getvalue())
