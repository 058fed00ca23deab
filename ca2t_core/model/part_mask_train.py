"""``ca2t train-mask``: train the moving-part mask estimator (``part_mask``) on a rendered dataset.

    ca2t train-mask --data DIR [--data DIR ...] --out CHECKPOINT [--val DIR] [--resume] [--time-budget MINUTES]
                    [--max-steps N] [--threads N] [--lr LR] [--export-fp16 PATH]

Per training image: the rest-state points of its object drawn (``part_mask.draw_rest``) at a
camera as wrong as the one inference has (:func:`inference_like_pose`: the pose branch's error,
half the time its fixed fov and framing distance), the photo's window at that camera, and the
targets cropped to the same window from the renderer's label mask: the object (label > 0), the
moving part (label 2) and the vacated region (the moving part drawn at rest at the *true* camera,
visible, where the label mask no longer has it). Mirror images half the time (photo, drawing and
targets together). Loss: binary cross-entropy per channel (the moving part's pixels weighted
:data:`MOVING_POS_WEIGHT`) plus a soft Dice loss on the moving part and the vacated region.

Adam at ``--lr``; the checkpoint (model, optimizer, step, seconds, config; written atomically
every :data:`CHECKPOINT_MINUTES` and at the end) is what ``--resume`` continues from, across as
many runs as training needs. ``<stem>.log.jsonl`` beside it gets the settings, the losses and the
validation IoUs (thresholded at 0.5) on a fixed set of ``--val`` images (default: the O-split val
part of ``--data``) at fixed inference-like cameras: in the window and, for the moving part, on
the whole image at 64 px as ``ca2t evaluate`` scores masks.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry.camera import UNIT_BOX_RADIUS, CameraPose, fit_distance
from ..refinement.hypothesis_view import Window
from .part_mask import MASK_CHANNELS, MASK_FORMAT, MaskNetConfig, build_mask_net, estimator_inputs

__all__ = ["CHECKPOINT_FORMAT", "MaskSampler", "add_arguments", "inference_like_pose", "mask_losses", "run",
           "draw_mask_curve", "train_mask", "validate_masks"]

CHECKPOINT_FORMAT = "ca2t-part-mask-checkpoint/1"
BATCH = 32
LR = 1e-3
CHECKPOINT_MINUTES = 5.0
VALIDATE_EVERY = 500          # steps
VAL_IMAGES = 300
DRAW_POINTS = 4096            # rest-state points drawn per image (of the object's seg + shape points), as the critic
MOVING_POS_WEIGHT = 3.0
DICE_WEIGHT = 1.0
# The inference camera's error (the pose branch on held-out images: within 10 deg for 54-63% of
# them, within 30 deg for 80-87%): a mixture of Gaussian angle errors of these scales (degrees)
# with these shares; the predictor's fixed fov and framing distance half the time.
POSE_ERROR_SCALES = ((4.0, 0.5), (12.0, 0.35), (35.0, 0.15))
GUESS_FOV = 40.0
GUESS_SHARE = 0.5


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, action="append",
                   help="rendered dataset folder with label masks (ca2t render --out); repeat to train on several "
                   "(e.g. plain and --clutter sets), each image drawn alike")
    p.add_argument("--out", required=True, help="checkpoint to write (e.g. runs/part_mask.pt)")
    p.add_argument("--val", default=None, metavar="DIR",
                   help="dataset whose images validate (default: the O-split val part of --data)")
    p.add_argument("--resume", action="store_true", help="continue from --out if it exists")
    p.add_argument("--time-budget", type=float, default=None, metavar="MINUTES", help="stop after this wall time")
    p.add_argument("--max-steps", type=int, default=None, help="stop at this step count (all runs together)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--lr", type=float, default=LR, help=f"Adam learning rate (default {LR})")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--export-fp16", default=None, metavar="PATH", help="then write fp16 weights here")
    p.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    train_mask(args)
    return 0


def output_plan(args):
    """Every place ``ca2t train-mask`` writes, checked before any work (``ca2t_core.formats.outputs``):
    the checkpoint, its log and curve, the fp16 export; none may be a file a dataset reads."""
    from .checkpoints import trainer_outputs
    datasets = {f"--data {k + 1}": root for k, root in enumerate(args.data)}
    if args.val:
        datasets["--val"] = args.val
    return trainer_outputs(datasets, args.out, args.export_fp16)


def inference_like_pose(pose: CameraPose, rng: np.random.Generator) -> CameraPose:
    """``pose`` moved by an error like the inference camera's (:data:`POSE_ERROR_SCALES`); with
    :data:`GUESS_SHARE` the predictor's fov and framing distance, else the true ones jittered."""
    scales, shares = zip(*POSE_ERROR_SCALES, strict=True)
    s = float(scales[int(rng.choice(len(scales), p=np.asarray(shares) / sum(shares)))])
    az = pose.azimuth + rng.normal(0, s)
    el = float(np.clip(pose.elevation + rng.normal(0, 0.7 * s), -89.0, 89.0))
    ip = pose.inplane + rng.normal(0, min(0.5 * s, 8.0))
    if rng.random() < GUESS_SHARE:
        return CameraPose(az, el, ip, GUESS_FOV, fit_distance(UNIT_BOX_RADIUS, GUESS_FOV))
    fov = float(np.clip(pose.fov * math.exp(rng.normal(0, 0.1)), 12.0, 75.0))
    dist = pose.distance * math.tan(math.radians(pose.fov) / 2) / math.tan(math.radians(fov) / 2)
    return CameraPose(az, el, ip, fov, dist * math.exp(rng.normal(0, 0.05)))


def _crop_labels(labels, window: Window, size: int) -> np.ndarray:
    """(size, size) uint8: the (R, R) label mask sampled (nearest) at the window's pixel centres;
    255 (unknown) outside the image."""
    r = labels.shape[0]
    c = (np.arange(size) + 0.5) / size * window.side
    x = np.floor((window.u0 + c) * r).astype(np.int64)
    y = np.floor((window.v0 + c) * r).astype(np.int64)
    out = labels[np.clip(y, 0, r - 1)][:, np.clip(x, 0, r - 1)].copy()
    out[(y < 0) | (y >= r)] = 255
    out[:, (x < 0) | (x >= r)] = 255
    return out


class MaskSampler:
    """Inputs and targets of the images of a :class:`RenderedDataset` (128 px images and masks)."""

    def __init__(self, data, size: int, seed: int = 0):
        self.data = data
        self.size = size
        rng = np.random.default_rng(seed)
        self.points = []
        for obj in data.objects:
            pts = np.concatenate([obj.seg_points, obj.shape_points]).astype(np.float64)
            lab = np.concatenate([obj.seg_labels, obj.shape_labels])
            sel = rng.choice(len(pts), size=min(DRAW_POINTS, len(pts)), replace=False)
            self.points.append((pts[sel], lab[sel]))

    def sample(self, i: int, rng: np.random.Generator, flip: bool | None = None):
        """(photo (3, S, S), drawing (3, S, S), targets (3, S, S) float32, known (S, S) bool, window)."""
        d = self.data
        pts, lab = self.points[int(d.object_index[i])]
        true_pose = CameraPose.from_dict(d.meta[i]["pose"])
        pose = inference_like_pose(true_pose, rng)
        window, photo, drawing = estimator_inputs(d.image(i), pts, lab, pose, self.size)
        labels = _crop_labels(d.mask(i), window, self.size)
        moving_links = d.moving_links[i]
        # where the moving part shows at rest, at the true camera: its own points win the pixel
        rest_moving = _visible_part(pts, moving_links[lab], true_pose, self.size, window)
        known = labels != 255
        vacated = rest_moving & (labels != 2) & known
        targets = np.stack([(labels > 0) & known, labels == 2, vacated]).astype(np.float32)
        if flip is None:
            flip = bool(rng.random() < 0.5)
        if flip:
            photo, drawing, targets, known = photo[..., ::-1], drawing[..., ::-1], targets[..., ::-1], known[:, ::-1]
        return (np.ascontiguousarray(photo), np.ascontiguousarray(drawing), np.ascontiguousarray(targets),
                np.ascontiguousarray(known), window)


def _visible_part(points, moving, pose: CameraPose, size: int, window: Window) -> np.ndarray:
    """(size, size) bool: pixels whose nearest rest-state point is one of ``moving`` (N,) bool."""
    from .part_mask import rest_winners
    winner, _ = rest_winners(points, pose, size, window)
    return (winner >= 0) & np.asarray(moving, bool)[np.where(winner >= 0, winner, 0)]


def mask_losses(logits, targets, known):
    """(total, {name: float}) of (B, 3, S, S) logits against targets, pixels ``known`` (B, S, S)."""
    import torch
    import torch.nn.functional as F
    k = known[:, None].float()
    weight = torch.ones_like(targets)
    weight[:, 1] = 1.0 + (MOVING_POS_WEIGHT - 1.0) * targets[:, 1]
    bce = (F.binary_cross_entropy_with_logits(logits, targets, reduction="none") * weight * k).sum() / \
        (k.sum() * logits.shape[1]).clamp(min=1.0)
    p = torch.sigmoid(logits[:, 1:]) * k
    t = targets[:, 1:] * k
    inter = (p * t).sum((2, 3))
    dice = 1.0 - (2 * inter + 1.0) / (p.sum((2, 3)) + t.sum((2, 3)) + 1.0)
    dice = dice.mean()
    total = bce + DICE_WEIGHT * dice
    return total, {"bce": float(bce.detach()), "dice": float(dice.detach())}


def validation_set(sampler: MaskSampler, indices, seed: int) -> list:
    """Fixed (index, inputs) of validation images: each at one inference-like camera of its own seed."""
    return [(i, sampler.sample(i, np.random.default_rng([seed, 11, i]), flip=False)) for i in indices]


def validate_masks(model, sampler: MaskSampler, val: list) -> dict:
    """Mean IoU (threshold 0.5) of each channel in the window, and of the moving part on the whole
    image at 64 px (``ca2t evaluate``'s mask score) and the share of images whose IoU >= 0.5."""
    import torch

    from ..refinement.render_compare import downsample
    from .part_mask import from_window
    was = model.training
    model.eval()
    ious = {name: [] for name in MASK_CHANNELS}
    image_iou = []
    with torch.no_grad():
        for s in range(0, len(val), 64):
            chunk = val[s:s + 64]
            photos = torch.from_numpy(np.stack([v[1][0] for v in chunk]))
            drawings = torch.from_numpy(np.stack([v[1][1] for v in chunk]))
            prob = torch.sigmoid(model(photos, drawings)).numpy()
            for (i, (_, _, targets, known, window)), p in zip(chunk, prob, strict=True):
                for c, name in enumerate(MASK_CHANNELS):
                    t, q = (targets[c] > 0.5) & known, (p[c] >= 0.5) & known
                    union = np.logical_or(t, q).sum()
                    ious[name].append(float(np.logical_and(t, q).sum() / union) if union else 1.0)
                labels = sampler.data.mask(i)
                truth = downsample((labels == 2).astype(np.float32), 64) >= 0.5
                full = from_window(p[1:2], window, 128)[0]
                pred = downsample(full, 64) >= 0.5
                union = np.logical_or(truth, pred).sum()
                image_iou.append(float(np.logical_and(truth, pred).sum() / union) if union else 1.0)
    model.train(was)
    out = {f"val_{k}_iou": round(float(np.mean(v)), 4) for k, v in ious.items()}
    out["val_moving_iou_image64"] = round(float(np.mean(image_iou)), 4)
    out["val_moving_iou_ge_0.5"] = round(float(np.mean(np.asarray(image_iou) >= 0.5)), 4)
    return out


def _dataset(root, ids):
    from ..config import Config
    from ..data.dataset import RenderedDataset
    cfg = Config(resolution=128, mask_resolution=128, lambda_mask=1.0)
    return RenderedDataset(root, cfg, ids, progress=True)


def export_fp16(checkpoint: dict, path) -> int:
    """Shippable fp16 weights of a training checkpoint; returns the file size in bytes."""
    from .checkpoints import save_checkpoint
    state = {k: (v.half() if v.is_floating_point() else v) for k, v in checkpoint["model"].items()}
    return save_checkpoint({"format": MASK_FORMAT, "config": checkpoint["config"], "model": state,
                            "record": checkpoint.get("record", {})}, path)


def train_mask(args) -> None:
    """The whole ``ca2t train-mask`` run; on any failure before the first checkpoint of a new
    run, nothing of it is left (no log, no curve)."""
    from .checkpoints import run_leaving_nothing
    run_leaving_nothing(lambda resumed: _train_mask(args, resumed), args.out, args.resume, output_plan(args))


def _train_mask(args, resumed: bool) -> None:
    import torch
    from tqdm import tqdm

    from ..data.dataset import list_sample_ids, present_samples
    from .checkpoints import load_checkpoint, load_state, save_checkpoint
    torch.set_num_threads(max(1, int(args.threads)))
    out = Path(args.out)
    roots = list(args.data)
    train_ids = {root: present_samples(root, "o_split", "train", "ca2t train-mask")[0] for root in roots}
    if args.val:
        val_root, val_ids = args.val, list_sample_ids(args.val)
    else:
        val_root, val_ids = roots[0], present_samples(roots[0], "o_split", "val", "ca2t train-mask")[0]
    val_ids = [val_ids[int(k)] for k in np.linspace(0, len(val_ids) - 1, min(VAL_IMAGES, len(val_ids)))]
    config = MaskNetConfig()
    model = build_mask_net(config)
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    state = {"step": 0, "seconds": 0.0, "runs": 0}
    if resumed:
        fix = "--resume needs the file `ca2t train-mask --out` wrote; leave out --resume to start afresh"
        ck = load_checkpoint(out, "a part-mask training checkpoint", fix, keys=("format",))
        if ck.get("format") != CHECKPOINT_FORMAT:
            raise InputError(f"{out} is not a part-mask training checkpoint; {fix}")
        config = MaskNetConfig.from_dict(ck["config"])
        model = build_mask_net(config)
        load_state(model, ck["model"], out, "the estimator in the checkpoint", fix)
        opt = torch.optim.Adam(model.parameters(), lr=args.lr)
        load_state(opt, ck["optimizer"], out, "the optimizer state in the checkpoint", fix)
        state = dict(ck["state"])
    for g in opt.param_groups:
        g["lr"] = args.lr
    state["runs"] = int(state.get("runs", 0)) + 1
    train = [MaskSampler(_dataset(root, ids), config.size, args.seed) for root, ids in train_ids.items()]
    n_train = sum(len(ids) for ids in train_ids.values())
    owner = np.repeat(np.arange(len(train)), [len(ids) for ids in train_ids.values()])
    first = np.concatenate([[0], np.cumsum([len(ids) for ids in train_ids.values()])])
    val_sampler = MaskSampler(_dataset(val_root, val_ids), config.size, args.seed + 1)
    val = validation_set(val_sampler, range(len(val_ids)), args.seed)
    rng = np.random.default_rng([args.seed, state["step"], state["runs"]])
    log_path = out.with_name(out.stem + ".log.jsonl")

    def write(**rec):
        with open(log_path, "a") as f:
            f.write(json.dumps(rec) + "\n")
    write(event="resume" if state["step"] else "config", run=state["runs"], config=config.to_dict(),
          batch=BATCH, lr=args.lr, draw_points=DRAW_POINTS, moving_pos_weight=MOVING_POS_WEIGHT,
          dice_weight=DICE_WEIGHT, pose_error_scales=POSE_ERROR_SCALES, guess_share=GUESS_SHARE,
          train_images=n_train, val_images=len(val_ids), data=[str(r) for r in roots], val=str(val_root),
          threads=torch.get_num_threads(), step=state["step"], seconds=round(state["seconds"], 1))
    budget = args.time_budget * 60.0 if args.time_budget else None
    run_start = time.perf_counter()
    base_seconds = state["seconds"]
    last_ck = time.perf_counter()

    def checkpoint():
        state["seconds"] = base_seconds + time.perf_counter() - run_start
        record = {"step": state["step"], "seconds": round(state["seconds"], 1), "data": [str(r) for r in roots],
                  "train_images": n_train, **state.get("val", {})}
        ck = {"format": CHECKPOINT_FORMAT, "model": model.state_dict(), "optimizer": opt.state_dict(),
              "state": state, "config": config.to_dict(), "record": record}
        save_checkpoint(ck, out)
        return ck

    def validate():
        state["val"] = validate_masks(model, val_sampler, val)
        write(event="val", step=state["step"], seconds=round(base_seconds + time.perf_counter() - run_start, 1),
              **state["val"])
    if state["step"] == 0:
        validate()
    bar = tqdm(desc="train-mask", unit="step", disable=args.no_progress, initial=state["step"])
    model.train()
    data_s = model_s = 0.0
    sums = {}
    while True:
        if (budget and time.perf_counter() - run_start >= budget) or \
                (args.max_steps and state["step"] >= args.max_steps):
            break
        t0 = time.perf_counter()
        items = [train[owner[i]].sample(int(i - first[owner[i]]), rng) for i in rng.integers(n_train, size=BATCH)]
        photos, drawings, targets, known, _ = zip(*items, strict=True)
        t1 = time.perf_counter()
        logits = model(torch.from_numpy(np.stack(photos)), torch.from_numpy(np.stack(drawings)))
        loss, parts = mask_losses(logits, torch.from_numpy(np.stack(targets)), torch.from_numpy(np.stack(known)))
        opt.zero_grad()
        loss.backward()
        opt.step()
        data_s += t1 - t0
        model_s += time.perf_counter() - t1
        state["step"] += 1
        bar.update(1)
        for k, v in {"loss": float(loss.detach()), **parts}.items():
            sums[k] = sums.get(k, 0.0) + v
        if state["step"] % 50 == 0:
            write(event="step", step=state["step"], **{k: round(v / 50, 5) for k, v in sums.items()},
                  lr=args.lr, samples_per_s=round(50 * BATCH / max(data_s + model_s, 1e-9), 1),
                  data_share=round(data_s / max(data_s + model_s, 1e-9), 3),
                  seconds=round(base_seconds + time.perf_counter() - run_start, 1))
            sums, data_s, model_s = {}, 0.0, 0.0
        if state["step"] % VALIDATE_EVERY == 0:
            validate()
        if time.perf_counter() - last_ck >= CHECKPOINT_MINUTES * 60:
            checkpoint()
            last_ck = time.perf_counter()
    bar.close()
    validate()
    ck = checkpoint()
    draw_mask_curve(log_path, out.with_name(out.stem + ".curve.png"), {"target": 0.70})
    print(f"part-mask: {state['step']} steps, validation moving-part IoU {state['val']['val_moving_iou']:.3f} "
          f"(whole image {state['val']['val_moving_iou_image64']:.3f}) -> {out}")
    if args.export_fp16:
        size = export_fp16(ck, args.export_fp16)
        print(f"fp16 weights: {args.export_fp16} ({size / 1e6:.1f} MB)")


CURVE_SERIES = (("val_moving_iou_image64", "moving part, whole image", (214, 39, 40), 3),
                ("val_moving_iou", "moving part, window", (255, 127, 14), 1),
                ("val_vacated_iou", "vacated region", (44, 160, 44), 1),
                ("val_object_iou", "object", (31, 119, 180), 1))


def draw_mask_curve(log_path, png_path, reference: dict | None = None, size=(900, 420)) -> None:
    """The validation IoUs of a ``train-mask`` log over training hours (all runs of it: grey
    lines where a run resumed), with ``reference`` {label: IoU} drawn as dotted levels (PIL)."""
    from PIL import Image, ImageDraw
    vals, resumes = [], []
    for line in Path(log_path).read_text().splitlines():
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if rec.get("event") == "val":
            vals.append(rec)
        elif rec.get("event") == "resume":
            resumes.append(rec.get("seconds", 0.0))
    w, h = size
    img = Image.new("RGB", size, "white")
    d = ImageDraw.Draw(img)
    left, right, top, bottom = 50, w - 220, 20, h - 40
    d.rectangle([left, top, right, bottom], outline=(160, 160, 160))
    hours = max([v["seconds"] for v in vals] + [1.0]) / 3600.0
    def sx(s):
        return left + s / 3600.0 / hours * (right - left)
    def sy(v):
        return bottom - v * (bottom - top)
    for g in (0.25, 0.5, 0.75):
        d.line([(left, sy(g)), (right, sy(g))], fill=(225, 225, 225))
        d.text((10, sy(g) - 6), f"{g:.2f}", fill=(90, 90, 90))
    for s in resumes:
        d.line([(sx(s), top), (sx(s), bottom)], fill=(200, 200, 200))
    for j, (label, level) in enumerate((reference or {}).items()):
        for x in range(left, right, 8):
            d.line([(x, sy(level)), (x + 3, sy(level))], fill=(120, 120, 120))
        d.text((right + 10, top + 15 * (len(CURVE_SERIES) + j)), f"{label} {level:.2f}", fill=(120, 120, 120))
    for j, (key, name, colour, width) in enumerate(CURVE_SERIES):
        pts = [(sx(r["seconds"]), sy(r[key])) for r in vals if r.get(key) is not None]
        if len(pts) >= 2:
            d.line(pts, fill=colour, width=width)
        d.text((right + 10, top + 15 * j), name, fill=colour)
    d.text((left, bottom + 10), "0 h", fill=(90, 90, 90))
    d.text((right - 60, bottom + 10), f"{hours:.1f} h", fill=(90, 90, 90))
    d.text((left + 5, top + 5), "part-mask estimator: validation IoU (held-out objects)", fill=(90, 90, 90))
    tmp = Path(png_path).with_name(Path(png_path).name + ".tmp.png")
    img.save(tmp)
    os.replace(tmp, png_path)
