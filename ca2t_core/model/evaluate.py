"""``ca2t evaluate``: the paper's Table 2 columns for CA2T-Net, RandMot and FreqMot on the same
samples.

    ca2t evaluate --data DIR [--checkpoint CKPT] [--split o_split|i_split|all] --json OUT.json
                  [--grid OUT.png] [--max-samples N]

Default split: the O-split's val samples (``all``: every sample in DIR). Without
``--checkpoint`` the shipped weights are used. Per sample, the candidate parts are the object's
links (its stored ``part_points``, 100 points each); CA2T-Net runs through the ``Predictor``'s
network path on the stored points; the baselines use the statistics stored in the checkpoint.
Seg is the per-point accuracy over 1000 of the object's segmentation points, with each point
called moving when its part is (the part-level decision the mesh gets); Chamfer / F1@0.1
compare those points articulated by the prediction (predicted parts moved by the predicted
motion) with the points articulated by the truth. Metric definitions: ``ca2t_core.metrics``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import numpy as np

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
           ("origin_l1", "Origin", ""), ("mag_r_err_deg", "Mag-R", "deg"), ("mag_p_err", "Mag-P", ""),
           ("seg_acc", "Seg", "%"), ("chamfer", "Chamf", ""), ("f1_01", "F1@0.1", "%"), ("n", "n", "")]
HIGHER_IS_BETTER = {"pose_acc30", "type_acc", "seg_acc", "f1_01"}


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


def run(args) -> int:
    from ..dataset import RenderedDataset, load_split
    from .predictor import Predictor
    predictor = Predictor(args.checkpoint, device=args.device)
    ids = load_split(args.data, args.split, "val")
    if args.max_samples and len(ids) > args.max_samples:
        ids = [ids[int(i)] for i in np.linspace(0, len(ids) - 1, args.max_samples).round().astype(int)]
    # Images go through the Predictor's own loading (the path a user's photo takes): no cache.
    data = RenderedDataset(args.data, predictor.config, ids, images=False)
    table, qualitative = evaluate(data, predictor, seed=args.seed, progress=not args.no_progress,
                                  keep=8 if args.grid else 0)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(table, indent=1) + "\n")
    print(format_table(table, args.split))
    if args.grid:
        draw_grid(qualitative, args.grid)
        print(f"qualitative grid: {args.grid}")
    print(f"metrics: {args.json}")
    return 0


def evaluate(data, predictor, seed: int = 0, progress: bool = True, keep: int = 0):
    """Score CA2T-Net (``predictor``) and the baselines on every sample of ``data``.

    Returns ``{method: aggregate row}`` and up to ``keep`` qualitative records (evenly spaced
    samples) for :func:`draw_grid`.
    """
    from tqdm import tqdm
    from ..camera import CameraPose, rotation_errors_deg
    from ..dataset import choose, load_image
    from ..metrics import aggregate, score_sample
    from ..motion import MotionParams
    from .baselines import FreqMot, RandMot
    if not predictor.baselines:
        from ..errors import WeightsError
        raise WeightsError(f"{predictor.path} holds no baseline statistics; use a checkpoint written by `ca2t train`")
    baselines = [RandMot(predictor.baselines), FreqMot(predictor.baselines)]
    cfg = predictor.config
    results = {m: [] for m in METHODS}
    keep_at = set(np.linspace(0, len(data) - 1, keep).round().astype(int).tolist()) if keep else set()
    qualitative = []
    k = predictor.points_per_part
    for i in tqdm(range(len(data)), desc="evaluate", unit="sample", disable=not progress):
        obj = data.objects[data.object_index[i]]
        meta = data.meta[i]
        gt = MotionParams.from_dict(meta["motion"]).canonical()
        rng = np.random.default_rng([seed, i])
        sp = choose(rng, len(obj.shape_points), cfg.shape_points)
        n_links = len(obj.link_names)
        parts = obj.part_points[:, :k] if obj.part_points.shape[1] >= k else \
            obj.part_points[:, choose(rng, obj.part_points.shape[1], k)]
        q_labels = np.repeat(np.arange(n_links), parts.shape[1])
        image = load_image(data.root / "samples" / f"{data.ids[i]}.png", cfg.resolution)
        pp = predictor.predict_points(image, obj.shape_points[sp], obj.shape_labels[sp],
                                      parts.reshape(-1, 3), q_labels)
        _, _, moving = predictor.decide_parts(pp.point_probabilities.reshape(n_links, -1))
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
        if i in keep_at:
            qualitative.append({"image": image, "pose": CameraPose.from_dict(meta["pose"]),
                                "points": seg_pts, "gt_moving": gt_moving, "gt": gt,
                                "pred_moving": moving[seg_lab], "pred": pp.motion, "id": data.ids[i]})
    return {m: aggregate(r) for m, r in results.items()}, qualitative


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
    from ..metrics import articulate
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
    tmp = Path(path).with_name(Path(path).name + ".tmp.png")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    grid.save(tmp)
    os.replace(tmp, path)
