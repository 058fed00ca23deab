"""``ca2t train-critic``: train the joint critic on a rendered dataset.

    ca2t train-critic --data DIR --out CRITIC.pt [--resume] [--time-budget MINUTES]
                      [--max-steps N] [--threads N] [--export-fp16 PATH]
                      [--init CRITIC --mask-estimator MASKS --mask-channels NAME [NAME ...]]

Per training image, one group of :data:`GROUP` hypotheses drawn without Blender
(``hypothesis_view``): the true one first (at the true magnitude give or take a little, at the
true camera jittered as the estimated camera is; half the time snapped to the matching geometric
candidate, the line refinement will offer), then hard negatives: other unblocked candidates of
the true part (``joint_candidates``), the true joint at a clearly wrong magnitude, the true
joint turning or sliding the other way, another part with one of its candidates, and the true
hypothesis from a far camera. Loss: cross-entropy of the group's softmax at the true one (a
listwise ranking loss). Adam; checkpoints (model, optimizer, step, time, RNG) written atomically
every few minutes and at the end, ``--resume`` goes on from there; ``<stem>.log.jsonl`` beside
the checkpoint records the settings, the loss and the validation ranking accuracy (share of the
fixed validation groups of the O-split val images whose true hypothesis scores highest, and
per kind of negative the share it beats), drawn at the end in ``<stem>.curve.png``.

With ``--mask-estimator`` the critic also reads that part-mask estimator's maps of each photo
(``--mask-channels``, default the moving part and the vacated region), estimated at the camera
the group is drawn at, as refinement estimates them (``critic.critic_photo``); ``--init`` starts
from a trained critic's weights, the new input channels at zero (``critic.widened_state``), and
``--lr`` sets Adam's rate for such a fine-tuning.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry.camera import CameraPose
from ..geometry.motion import REVOLUTE, MotionParams
from ..refinement.hypothesis_view import VIEW_SIZE, draw_hypotheses, object_window, photo_view
from ..refinement.joint_candidates import BodyGrid, joint_candidates
from ..refinement.refine import DEFAULT_SETTINGS
from .metrics import RECALL_AXIS_DEG, RECALL_ORIGIN, joint_matches

CHECKPOINT_FORMAT = "ca2t-joint-critic-checkpoint/1"
GROUP = 12                   # hypotheses per image: the true one and 11 negatives
IMAGES_PER_STEP = 6          # groups per optimizer step (72 drawings)
VIEW_POINTS = 4096           # rest-state points drawn per hypothesis (as refinement draws)
LR = 1e-3                    # a tenth of it for the last sixth of a time budget
CHECKPOINT_MINUTES = 4.0
VAL_GROUPS = 240             # fixed validation groups (O-split val images)
# Jitter of the camera the true hypothesis is drawn at (degrees; fov as a factor): the critic
# sees the camera that refinement estimated, not the true one.
CAMERA_JITTER = {"azimuth": 6.0, "elevation": 5.0, "inplane": 3.0, "log_fov": 0.12, "log_distance": 0.05}
FAR_CAMERA_DEG = (30.0, 70.0)    # the far-camera negative: azimuth or elevation off by this much
NEGATIVE_KINDS = ("candidate", "magnitude", "reversed", "other_part", "far_camera")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, help="rendered dataset folder (ca2t render --out)")
    p.add_argument("--out", required=True, help="checkpoint to write (e.g. runs/critic.pt)")
    p.add_argument("--resume", action="store_true", help="continue from --out if it exists")
    p.add_argument("--time-budget", type=float, default=None, metavar="MINUTES",
                   help="train for this wall time; the last 1/6 at the final learning rate")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--export-fp16", default=None, metavar="PATH", help="then write fp16 weights here")
    p.add_argument("--init", default=None, metavar="CRITIC",
                   help="start from these critic weights (a new run; extra mask channels start at zero)")
    p.add_argument("--mask-estimator", default=None, metavar="MASKS",
                   help="part-mask estimator weights whose maps the critic reads beside the photo")
    p.add_argument("--mask-channels", nargs="+", default=None, metavar="NAME",
                   help="the estimator's maps read (object, moving, vacated; default moving vacated)")
    p.add_argument("--lr", type=float, default=None, help=f"Adam's learning rate (default {LR})")
    p.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    train_critic(args)
    return 0


def output_plan(args):
    """Every place ``ca2t train-critic`` writes, checked before any work (``ca2t_core.formats.outputs``):
    the checkpoint, its log and curve, the fp16 export; none may be a file the dataset reads."""
    from .checkpoints import trainer_outputs
    return trainer_outputs({"--data": args.data}, args.out, args.export_fp16)


# ---- hypotheses of one training image --------------------------------------------------------
def jittered_pose(pose: CameraPose, rng: np.random.Generator, scale: float = 1.0) -> CameraPose:
    """``pose`` with the :data:`CAMERA_JITTER` noise (times ``scale``); the distance follows the
    fov so the object keeps about its size in the image."""
    j = CAMERA_JITTER
    fov = float(np.clip(pose.fov * math.exp(rng.normal(0, j["log_fov"] * scale)), 12.0, 75.0))
    dist = pose.distance * math.tan(math.radians(pose.fov) / 2) / math.tan(math.radians(fov) / 2)
    dist *= math.exp(rng.normal(0, j["log_distance"] * scale))
    return CameraPose(pose.azimuth + rng.normal(0, j["azimuth"] * scale),
                      float(np.clip(pose.elevation + rng.normal(0, j["elevation"] * scale), -89, 89)),
                      pose.inplane + rng.normal(0, j["inplane"] * scale), fov, dist)


def random_magnitude(motion_type: str, rng: np.random.Generator) -> float:
    """A magnitude from the range refinement sweeps (radians; normalized units)."""
    if motion_type == REVOLUTE:
        return float(np.radians(rng.uniform(10.0, 130.0)))
    return float(rng.uniform(0.05, 0.6))


def wrong_magnitude(gt: MotionParams, rng: np.random.Generator) -> float:
    """A magnitude clearly off the true one (at least 30 deg or 40% and 0.1 away)."""
    if gt.type == REVOLUTE:
        options = [m for m in np.radians(np.arange(10.0, 135.0, 5.0)) if abs(m - gt.magnitude) >= np.radians(30)]
    else:
        options = [m for m in np.arange(0.04, 0.7, 0.02)
                   if abs(m - gt.magnitude) >= max(0.1, 0.4 * gt.magnitude)]
    return float(rng.choice(options)) if options else random_magnitude(gt.type, rng)


class HypothesisSampler:
    """Groups of drawn hypotheses for the images of a :class:`RenderedDataset` (images=False).

    Per object and part set, the geometric candidates are computed once (the same code and
    points refinement uses)."""

    def __init__(self, data, points: int = VIEW_POINTS, size: int = VIEW_SIZE, seed: int = 0,
                 config=None, estimator=None):
        from .critic import CriticConfig
        self.data = data
        self.size = size
        self.config = config or CriticConfig(size=size)
        self.estimator = estimator
        self.points = {}
        rng = np.random.default_rng(seed)
        for k, obj in enumerate(data.objects):
            sel = rng.choice(len(obj.seg_points), size=min(points, len(obj.seg_points)), replace=False)
            self.points[k] = (obj.seg_points[sel].astype(np.float64), obj.seg_labels[sel])
        self._candidates = {}
        self._photos = {}

    def photo(self, i: int, window, pose: CameraPose = None) -> np.ndarray:
        """(3 + M, S, S) ``window`` of image ``i`` (the 128 px network input, kept in memory), with
        the estimator's mask maps at ``pose`` where the critic reads them (``critic_photo``)."""
        if i not in self._photos:
            from ..formats.image_io import load_image
            self._photos[i] = load_image(self.data.root / "samples" / f"{self.data.ids[i]}.png", 128)
        if not self.config.mask_channels:
            return photo_view(self._photos[i], self.size, window)
        from .critic import critic_photo
        pts, lab = self.points[int(self.data.object_index[i])]
        return critic_photo(self._photos[i], pts, lab, pose, window, self.config, self.estimator)

    def candidates(self, obj: int, parts: np.ndarray) -> list:
        """Unblocked candidates of the part set ``parts`` (L,) bool of object ``obj``."""
        key = (obj, parts.tobytes())
        if key not in self._candidates:
            pts, lab = self.points[obj]
            on = parts[lab]
            cands = []
            if on.any() and not on.all():
                grid = BodyGrid(pts[~on], pts[on])
                cands = [c for c in joint_candidates(pts[on], pts[~on], grid=grid) if not c.blocked]
            self._candidates[key] = cands
        return self._candidates[key]

    def other_parts(self, obj: int, moving: np.ndarray) -> list:
        pts, lab = self.points[obj]
        share = np.bincount(lab, minlength=len(moving)) / len(lab)
        return [p for p in range(len(moving)) if not moving[p] and 0 < share[p] <= DEFAULT_SETTINGS.max_body_share]

    def group(self, i: int, rng: np.random.Generator, k: int = GROUP):
        """(photo (3, S, S), views (k, 4, S, S), kinds [str]) of image ``i``; views[0] is true."""
        d = self.data
        obj = int(d.object_index[i])
        pts, lab = self.points[obj]
        moving = d.moving_links[i]
        gt = MotionParams.from_dict(d.meta[i]["motion"]).canonical()
        pose = jittered_pose(CameraPose.from_dict(d.meta[i]["pose"]), rng)
        cands = self.candidates(obj, moving)
        same = [c for c in cands if joint_matches(c.motion, gt, RECALL_AXIS_DEG, RECALL_ORIGIN)]
        others = [c for c in cands if not joint_matches(c.motion, gt, 20.0, 0.08)]
        # The true hypothesis: the true joint, or the candidate line refinement would offer.
        true_joint = gt
        if same and rng.random() < 0.5:
            c = same[int(rng.integers(len(same)))].motion
            true_joint = MotionParams(c.type, c.axis, c.origin, gt.magnitude)
        jitter = np.radians(4.0) if gt.type == REVOLUTE else 0.015
        true_mag = max(1e-3, gt.magnitude + rng.normal(0, jitter))
        plan = [(moving, true_joint, true_mag, pose, "true")]
        plan.append((moving, gt, wrong_magnitude(gt, rng), pose, "magnitude"))
        plan.append((moving, MotionParams(gt.type, -gt.axis, gt.origin, 1.0), true_mag, pose, "reversed"))
        if rng.random() < 0.5:
            far = pose
            off = rng.uniform(*FAR_CAMERA_DEG) * rng.choice([-1.0, 1.0])
            if rng.random() < 0.6:
                far = CameraPose(pose.azimuth + off, pose.elevation, pose.inplane, pose.fov, pose.distance)
            else:
                far = CameraPose(pose.azimuth, float(np.clip(pose.elevation + off, -89, 89)), pose.inplane,
                                 pose.fov, pose.distance)
            plan.append((moving, true_joint, true_mag, far, "far_camera"))
        parts = self.other_parts(obj, moving)
        n_other = min(len(parts), 2)
        for p in rng.permutation(parts)[:n_other]:
            s = np.zeros(len(moving), bool)
            s[p] = True
            pc = self.candidates(obj, s)
            if pc:
                c = pc[int(rng.integers(len(pc)))].motion
                plan.append((s, c, random_magnitude(c.type, rng), pose, "other_part"))
        order = rng.permutation(len(others)) if others else []
        j = 0
        while len(plan) < k and j < len(order):
            c = others[int(order[j])].motion
            plan.append((moving, c, random_magnitude(c.type, rng), pose, "candidate"))
            j += 1
        while len(plan) < k:   # few candidates: more wrong magnitudes and reversed ones
            kind = "magnitude" if rng.random() < 0.5 else "reversed"
            joint = gt if kind == "magnitude" else MotionParams(gt.type, -gt.axis, gt.origin, 1.0)
            mag = wrong_magnitude(gt, rng) if kind == "magnitude" else random_magnitude(gt.type, rng)
            plan.append((moving, joint, mag, pose, kind))
        window = object_window(pts, pose)      # the photo's crop, shared by its hypotheses
        drawn, kinds = [], []
        for parts_on, joint, mag, cam, kind in plan[:k]:
            drawn.append((parts_on[lab], MotionParams(joint.type, joint.axis, joint.origin, mag), cam))
            kinds.append(kind)
        views = draw_hypotheses(pts, drawn, self.size, window)
        return self.photo(i, window, pose), views, kinds


# ---- training --------------------------------------------------------------------------------
def _atomic_save(obj, path: Path) -> None:
    from .checkpoints import save_checkpoint
    save_checkpoint(obj, path)


def export_fp16(ck: dict, path) -> None:
    """Shippable weights: the fp16 state dict, the config and the training record."""
    from .critic import CRITIC_FORMAT
    state = {k: (v.half() if v.is_floating_point() else v) for k, v in ck["model"].items()}
    _atomic_save({"format": CRITIC_FORMAT, "config": ck["config"], "model": state, "record": ck["record"]},
                 Path(path))


def validation_groups(sampler: HypothesisSampler, ids: list, seed: int) -> list:
    """The fixed validation groups: (photo, views, kinds) of up to :data:`VAL_GROUPS` images."""
    out = []
    for n, i in enumerate(ids[:VAL_GROUPS]):
        out.append(sampler.group(i, np.random.default_rng([seed, 99, n])))
    return out


def validate(model, groups: list) -> dict:
    """Share of ``groups`` whose true hypothesis scores highest, and per negative kind the
    share of such negatives the true one beats."""
    import torch
    model.eval()
    top1, beats = [], {k: [] for k in NEGATIVE_KINDS}
    with torch.no_grad():
        for photo, views, kinds in groups:
            p = torch.from_numpy(photo)[None].expand(len(views), -1, -1, -1)
            s = model(p, torch.from_numpy(views)).numpy()
            top1.append(bool(s[0] > s[1:].max()))
            for kind, v in zip(kinds[1:], s[1:], strict=True):
                beats[kind].append(bool(s[0] > v))
    model.train()
    out = {"val_top1": float(np.mean(top1)) if top1 else None}
    out.update({f"val_beats_{k}": float(np.mean(v)) for k, v in beats.items() if v})
    return out


def train_critic(args) -> None:
    """The whole ``ca2t train-critic`` run; on any failure before the first checkpoint of a new
    run, nothing of it is left (no log, no folder made for it)."""
    from .checkpoints import run_leaving_nothing
    run_leaving_nothing(lambda resumed: _train_critic(args, resumed), args.out, args.resume, output_plan(args))


def _critic_config(args):
    """(CriticConfig, part-mask estimator or None) of a run's ``--mask-estimator`` /
    ``--mask-channels``."""
    from .critic import CriticConfig
    path = getattr(args, "mask_estimator", None)
    channels = getattr(args, "mask_channels", None)
    if not path:
        if channels:
            raise InputError("--mask-channels needs --mask-estimator: the maps come from that estimator")
        return CriticConfig(), None
    from .part_mask import MASK_CHANNELS, PartMaskEstimator
    channels = tuple(channels or ("moving", "vacated"))
    unknown = [c for c in channels if c not in MASK_CHANNELS]
    if unknown:
        raise InputError(f"--mask-channels {' '.join(unknown)}: the estimator's maps are {', '.join(MASK_CHANNELS)}")
    return CriticConfig(mask_channels=channels), PartMaskEstimator.load(path)


def _train_critic(args, resumed: bool) -> None:
    import torch
    import torch.nn.functional as F
    from tqdm import tqdm

    from ..config import Config
    from ..data.dataset import RenderedDataset, present_samples
    from .critic import Critic, CriticConfig, _build, widened_state
    torch.set_num_threads(max(1, int(args.threads)))
    out = Path(args.out)
    train_ids, _ = present_samples(args.data, "o_split", "train", "ca2t train-critic")
    val_ids, _ = present_samples(args.data, "o_split", "val", "ca2t train-critic")
    cfg = Config()
    data = RenderedDataset(args.data, cfg, train_ids + val_ids, images=False)
    config, estimator = _critic_config(args)
    model = _build(config)
    lr_base = getattr(args, "lr", None) or LR
    opt = torch.optim.Adam(model.parameters(), lr=lr_base)
    state = {"step": 0, "seconds": 0.0}
    if getattr(args, "init", None) and not resumed:
        from .checkpoints import load_state
        init = Critic.load(args.init)
        fix = "--init takes joint-critic weights of the same sizes (ca2t train-critic's --out or --export-fp16)"
        load_state(model, widened_state(init.model.state_dict(), init.config, config), args.init,
                   "the critic to start from", fix)
    if resumed:
        from .checkpoints import load_checkpoint
        ck = load_checkpoint(out, "a critic training checkpoint", "resume needs the file "
                             "`ca2t train-critic --out` wrote; leave out --resume to start afresh",
                             keys=("format",))
        if ck.get("format") != CHECKPOINT_FORMAT:
            raise InputError(f"{out} is not a critic training checkpoint; resume needs the file "
                             "`ca2t train-critic --out` wrote")
        if CriticConfig.from_dict(ck["config"]) != config:
            raise InputError(f"{out} was trained with mask channels {ck['config'].get('mask_channels', [])}; "
                             "resume it with the same --mask-estimator / --mask-channels")
        from .checkpoints import load_state
        fix = "resume needs the file `ca2t train-critic --out` wrote; leave out --resume to start afresh"
        load_state(model, ck["model"], out, "the critic in the checkpoint", fix)
        load_state(opt, ck["optimizer"], out, "the optimizer state in the checkpoint", fix)
        state = ck["state"]
    sampler = HypothesisSampler(data, seed=args.seed, config=config, estimator=estimator)
    rng = np.random.default_rng([args.seed, state["step"]])
    log_path = out.with_name(out.stem + ".log.jsonl")
    log = open(log_path, "a")

    def write(**rec):
        log.write(json.dumps(rec) + "\n")
        log.flush()
    write(event="resume" if state["step"] else "config", config=config.to_dict(), group=GROUP,
          images_per_step=IMAGES_PER_STEP, view_points=VIEW_POINTS, lr=lr_base, lr_final=lr_base / 10,
          init=getattr(args, "init", None), mask_estimator=getattr(args, "mask_estimator", None),
          camera_jitter=CAMERA_JITTER, train_images=len(train_ids), val_images=len(val_ids),
          data=str(args.data), threads=torch.get_num_threads())
    n_train = len(train_ids)
    val = validation_groups(sampler, list(range(n_train, n_train + len(val_ids))), args.seed)
    budget = args.time_budget * 60.0 if args.time_budget else None
    started, last_ck = time.perf_counter() - state["seconds"], time.perf_counter()
    bar = tqdm(desc="train-critic", unit="step", disable=args.no_progress, initial=state["step"])

    def checkpoint(final=False):
        state["seconds"] = time.perf_counter() - started
        record = {"step": state["step"], "seconds": round(state["seconds"], 1), "data": str(args.data),
                  "train_images": n_train, **state.get("val", {})}
        ck = {"format": CHECKPOINT_FORMAT, "model": model.state_dict(), "optimizer": opt.state_dict(),
              "state": state, "config": config.to_dict(), "record": record}
        _atomic_save(ck, out)
        return ck
    model.train()
    draw_s = model_s = 0.0
    while True:
        elapsed = time.perf_counter() - started
        if (budget and elapsed >= budget) or (args.max_steps and state["step"] >= args.max_steps):
            break
        lr = lr_base / 10 if budget and elapsed >= budget * 5 / 6 else lr_base
        for g in opt.param_groups:
            g["lr"] = lr
        t0 = time.perf_counter()
        photos, views = [], []
        for i in rng.integers(n_train, size=IMAGES_PER_STEP):
            photo, v, _ = sampler.group(int(i), rng)
            photos.append(np.repeat(photo[None], len(v), 0))
            views.append(v)
        t1 = time.perf_counter()
        logits = model(torch.from_numpy(np.concatenate(photos)), torch.from_numpy(np.concatenate(views)))
        logits = logits.view(IMAGES_PER_STEP, GROUP)
        loss = F.cross_entropy(logits, torch.zeros(IMAGES_PER_STEP, dtype=torch.long))
        opt.zero_grad()
        loss.backward()
        opt.step()
        t2 = time.perf_counter()
        draw_s += t1 - t0
        model_s += t2 - t1
        state["step"] += 1
        bar.update(1)
        if state["step"] % 25 == 0:
            write(event="step", step=state["step"], loss=float(loss.detach()), lr=lr,
                  seconds=round(time.perf_counter() - started, 1),
                  hypotheses_per_s=round(25 * IMAGES_PER_STEP * GROUP / max(draw_s + model_s, 1e-9), 1),
                  draw_share=round(draw_s / max(draw_s + model_s, 1e-9), 3))
            draw_s = model_s = 0.0
        if time.perf_counter() - last_ck >= CHECKPOINT_MINUTES * 60:
            state["val"] = validate(model, val)
            write(event="val", step=state["step"], **state["val"])
            checkpoint()
            last_ck = time.perf_counter()
    bar.close()
    state["val"] = validate(model, val)
    write(event="val", step=state["step"], **state["val"])
    ck = checkpoint(final=True)
    draw_critic_curve(log_path, out.with_name(out.stem + ".curve.png"))
    print(f"critic: {state['step']} steps, validation top-1 {state['val']['val_top1']:.3f} -> {out}")
    if args.export_fp16:
        export_fp16(ck, args.export_fp16)
        print(f"fp16 weights: {args.export_fp16}")


def draw_critic_curve(log_path, png_path, size=(900, 420)) -> None:
    """The validation ranking accuracy (top-1 of 12, and the share of each kind of negative the
    true hypothesis beats) and the smoothed loss over the steps of a critic training log (PIL)."""
    from PIL import Image, ImageDraw
    vals, losses = [], []
    for line in Path(log_path).read_text().splitlines():
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if rec.get("event") == "val":
            vals.append(rec)
        elif rec.get("event") == "step":
            losses.append((rec["step"], rec["loss"]))
    w, h = size
    img = Image.new("RGB", size, "white")
    d = ImageDraw.Draw(img)
    left, right, top, bottom = 50, w - 170, 20, h - 40
    d.rectangle([left, top, right, bottom], outline=(160, 160, 160))
    if len(vals) >= 2:
        x1 = max(vals[-1]["step"], 1)
        def sx(x):
            return left + x / x1 * (right - left)
        def sy(v):
            return bottom - v * (bottom - top)
        for g in (0.25, 0.5, 0.75):
            d.line([(left, sy(g)), (right, sy(g))], fill=(225, 225, 225))
            d.text((10, sy(g) - 6), f"{g:.2f}", fill=(90, 90, 90))
        colours = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189)]
        series = [("val_top1", "top-1 of 12", (0, 0, 0))] + [
            (f"val_beats_{k}", f"beats {k}", c) for k, c in zip(NEGATIVE_KINDS, colours, strict=True)]
        for j, (key, name, colour) in enumerate(series):
            pts = [(sx(r["step"]), sy(r[key])) for r in vals if r.get(key) is not None]
            if len(pts) >= 2:
                d.line(pts, fill=colour, width=3 if key == "val_top1" else 1)
            d.text((right + 10, top + 15 * j), name, fill=colour)
        if losses:
            k = max(1, len(losses) // 60)
            smooth = [(losses[i][0], float(np.mean([v for _, v in losses[i:i + k]]))) for i in range(0, len(losses), k)]
            top_loss = math.log(GROUP)
            d.line([(sx(s), sy(min(1.0, v / top_loss))) for s, v in smooth], fill=(170, 170, 170), width=1)
            d.text((right + 10, top + 15 * len(series)), "loss / ln 12", fill=(150, 150, 150))
        d.text((left, bottom + 10), "step 0", fill=(90, 90, 90))
        d.text((right - 60, bottom + 10), f"step {x1}", fill=(90, 90, 90))
    d.text((left + 5, top + 5), "joint critic: validation ranking", fill=(90, 90, 90))
    import io

    from ..formats.outputs import atomic_write
    buf = io.BytesIO()
    img.save(buf, "PNG")
    atomic_write(png_path, buf.getvalue())
