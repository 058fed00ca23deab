"""``ca2t train``: train CA2T-Net on a rendered dataset.

    ca2t train --data DIR --out CHECKPOINT [--preset cpu] [--resume] [--split o_split]
               [--time-budget MINUTES] [--epochs N] [--workers N] [--set key=value ...]
               [--export-fp16 PATH]
    python -m torch.distributed.run --nproc_per_node 2 -m ca2t_core train ...   (DDP)

Schedule: Adam at ``config.lr``, then ``config.lr_final`` for the last
``final_epochs / (epochs + final_epochs)`` of training (the paper's 50 + 10 epochs: the last
1/6). With ``--time-budget`` that fraction is of the elapsed time, so the final 1/6 of the
budget runs at the low rate and training stops when the budget is spent.

Files next to CHECKPOINT: ``<stem>.log.jsonl`` (the config first, then per-step and per-epoch
records: losses, samples/s, loader vs model time, validation metrics) and ``<stem>.loss.png``.
Checkpoints are written atomically (tmp + rename) every ``config.checkpoint_minutes`` and after
each epoch and hold the model, optimizer, position (epoch, batch, step), time used, RNG states,
the config and the RandMot/FreqMot statistics; ``--resume`` continues exactly where it stopped.
Batch size is per process.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["CHECKPOINT_FORMAT", "JsonlLog", "WEIGHTS_FORMAT", "add_arguments", "apply_overrides",
           "atomic_save", "draw_loss_curve", "export_weights", "forward", "init_weights", "lr_at", "run",
           "to_device", "train", "validate", "warm_start"]

CHECKPOINT_FORMAT = "ca2t-net-checkpoint/1"
WEIGHTS_FORMAT = "ca2t-net-weights/1"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, help="rendered dataset folder (ca2t render --out)")
    p.add_argument("--out", required=True, help="checkpoint path to write (e.g. runs/ca2t.pt)")
    p.add_argument("--preset", default="cpu", help="config preset: paper, cpu, cpu_xyz, tiny (default cpu)")
    p.add_argument("--resume", action="store_true", help="continue from --out if it exists")
    p.add_argument("--split", default="o_split", choices=("o_split", "i_split"), help="which split's train/val")
    p.add_argument("--time-budget", type=float, default=None, metavar="MINUTES",
                   help="train for this wall time; the last 1/6 at the final learning rate")
    p.add_argument("--epochs", type=int, default=None, help="total epochs (default: preset epochs + final epochs)")
    p.add_argument("--workers", type=int, default=0, help="data loader worker processes (default 0)")
    p.add_argument("--device", default=None, help="cpu or cuda (default: cuda when available)")
    p.add_argument("--cache-dir", default=None, help="image cache folder (default DIR/cache)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. --set seg_point_encoding=xyz (JSON values)")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps (tests, benchmarks)")
    p.add_argument("--export-fp16", default=None, metavar="PATH",
                   help="after training, write shippable fp16 weights (+ config, baseline statistics)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads per process (default: the cores, at most 4)")
    p.add_argument("--init", default=None, metavar="WEIGHTS",
                   help="start from these weights (checkpoint or shipped file): tensors whose names and "
                   "shapes match are loaded, new layers keep their (zero) initialisation")


def run(args) -> int:
    return train(args)


# ---- helpers ---------------------------------------------------------------------------------
def apply_overrides(config, pairs):
    """``key=value`` strings (value parsed as JSON, else kept as a string) onto ``config``."""
    import dataclasses

    from ..errors import InputError
    names = {f.name for f in dataclasses.fields(config)}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or key not in names:
            raise InputError(f"--set {pair!r}: expected KEY=VALUE with KEY one of the Config fields")
        try:
            v = json.loads(value)
        except ValueError:
            v = value
        setattr(config, key, tuple(v) if isinstance(v, list) else v)
    return config


def atomic_save(obj, path) -> None:
    """``checkpoints.save_checkpoint``: written beside ``path`` under a temporary name, renamed
    over it; a failed write leaves the earlier file and no temporary (one-line ``InputError``)."""
    from .checkpoints import save_checkpoint
    save_checkpoint(obj, path)


def _load(path, what: str, fix: str, keys=("model", "config")) -> dict:
    from .checkpoints import load_checkpoint
    return load_checkpoint(path, what, fix, keys)


def export_weights(checkpoint, out_path) -> int:
    """Write shippable weights: fp16 state dict + config + baseline statistics + training info.
    ``checkpoint`` is a path or a loaded checkpoint dict. Returns the file size in bytes."""
    ck = checkpoint if isinstance(checkpoint, dict) else _load(
        checkpoint, "a CA2T-Net checkpoint", "use the file `ca2t train --out` wrote",
        keys=("model", "config", "baselines"))
    state = {k: (v.half() if v.is_floating_point() else v) for k, v in ck["model"].items()}
    atomic_save({"format": WEIGHTS_FORMAT, "config": ck["config"], "baselines": ck["baselines"],
                 "model": state, "trained": ck.get("trained", {})}, out_path)
    return os.path.getsize(out_path)


def lr_at(fraction: float, config) -> float:
    """The learning rate at ``fraction`` (0..1) of training: lr, then lr_final for the last part."""
    total = config.epochs + config.final_epochs
    final = config.final_epochs / total if total > 0 else 0.0
    return config.lr_final if fraction >= 1.0 - final else config.lr


def draw_loss_curve(log_path, png_path, size=(900, 500)) -> None:
    """Loss curves (log scale) of the step records of a JSONL training log, drawn with PIL."""
    from PIL import Image, ImageDraw
    steps = []
    for line in Path(log_path).read_text().splitlines():
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if rec.get("event") == "step":
            steps.append(rec)
    w, h = size
    img = Image.new("RGB", size, "white")
    d = ImageDraw.Draw(img)
    keys = [("total", (0, 0, 0)), ("pose", (31, 119, 180)), ("type", (255, 127, 14)),
            ("motion", (44, 160, 44)), ("seg", (214, 39, 40))]
    left, right, top, bottom = 60, w - 110, 20, h - 40
    d.rectangle([left, top, right, bottom], outline=(160, 160, 160))
    if len(steps) >= 2:
        xs = [r["step"] for r in steps]
        vals = [r["loss"][k] for r in steps for k, _ in keys if r["loss"].get(k, 0) > 0]
        lo, hi = math.log10(max(min(vals), 1e-6)), math.log10(max(vals))
        hi = hi if hi > lo else lo + 1
        x0, x1 = xs[0], max(xs[-1], xs[0] + 1)
        def sx(x):
            return left + (x - x0) / (x1 - x0) * (right - left)
        def sy(v):
            return bottom - (math.log10(max(v, 1e-6)) - lo) / (hi - lo) * (bottom - top)
        for j, (k, color) in enumerate(keys):
            pts = [(sx(r["step"]), sy(r["loss"][k])) for r in steps if k in r["loss"]]
            if len(pts) >= 2:
                d.line(pts, fill=color, width=2)
            d.text((right + 10, top + 15 * j), k, fill=color)
        for e in range(int(math.floor(lo)), int(math.ceil(hi)) + 1):
            if lo <= e <= hi:
                d.text((5, sy(10 ** e) - 5), f"1e{e}", fill=(90, 90, 90))
        d.text((left, bottom + 10), f"step {x0}", fill=(90, 90, 90))
        d.text((right - 70, bottom + 10), f"step {x1}", fill=(90, 90, 90))
    d.text((left + 5, top + 5), "training loss (log scale)", fill=(90, 90, 90))
    import io

    from ..formats.outputs import atomic_write
    buf = io.BytesIO()
    img.save(buf, "PNG")
    atomic_write(png_path, buf.getvalue())


class JsonlLog:
    """Appends JSON records, one a line (rank 0 only)."""

    def __init__(self, path, enabled: bool = True):
        self.path = Path(path)
        self.enabled = enabled

    def write(self, **record) -> None:
        if self.enabled:
            with open(self.path, "a") as f:
                f.write(json.dumps(record) + "\n")


def to_device(batch: dict, device) -> dict:
    """numpy batch -> tensors on ``device`` (images as (B, 3, H, W) float in [0, 1])."""
    import torch

    from .network import images_to_tensor
    out = {}
    for k, v in batch.items():
        if k == "images":
            out[k] = images_to_tensor(v, device)
        elif k in ("angles", "index"):
            out[k] = v
        else:
            out[k] = torch.from_numpy(v).to(device)
    return out


def forward(model, b, cameras: bool = True):
    """The network on a batch; ``cameras``: the batch's training cameras for the pixel-aligned
    features (False: the network's own predicted cameras, as at inference)."""
    return model(b["images"], b["shape_points"], b["shape_labels"], b["image_object"],
                 b["query_points"], b["query_labels"], b.get("cameras") if cameras else None)


def init_weights(path) -> dict:
    """The state dict of a checkpoint or weights file for :func:`warm_start` (``--init``);
    a one-line ``WeightsError`` for any other file."""
    fix = "--init takes a file written by `ca2t train` (or the shipped weights)"
    ck = _load(path, "a CA2T-Net checkpoint or weights file", fix, keys=())
    src = ck["model"] if "model" in ck else ck
    if not isinstance(src, dict) or not src or not all(hasattr(v, "shape") for v in src.values()):
        from ..errors import WeightsError
        raise WeightsError(f"{path}: not a CA2T-Net checkpoint or weights file, it holds no model "
                           f"tensors; {fix}")
    return src


def warm_start(model, path) -> list:
    """Load the tensors of a checkpoint or weights file (a path, or the state dict
    :func:`init_weights` read) whose names and shapes match ``model`` (new layers keep their
    initialisation); returns the names left as initialised."""
    src = path if isinstance(path, dict) else init_weights(path)
    own = model.state_dict()
    take = {k: v.to(own[k].dtype) for k, v in src.items() if k in own and own[k].shape == v.shape}
    own.update(take)
    model.load_state_dict(own)
    return sorted(set(own) - set(take))


def validate(model, groups, config, device, max_samples: int) -> dict:
    """Validation losses and quick metrics over up to ``max_samples`` samples (point-level seg
    accuracy; ``ca2t evaluate`` gives the full part-level Table 2)."""
    import numpy as np
    import torch

    from ..data.dataset import collate_groups
    from ..geometry.camera import rotation_errors_deg
    from .losses import ca2t_loss
    from .network import decode
    n_groups = len(groups)
    per = max(1, int(config.views_per_object))
    take = np.unique(np.linspace(0, n_groups - 1, min(n_groups, max(1, max_samples // per))).astype(int))
    gpb = max(2, config.batch_size // per)
    sums, n, rows = {}, 0, []
    model.eval()
    with torch.no_grad():
        for s in range(0, len(take), gpb):
            batch = to_device(collate_groups([groups[int(g)] for g in take[s:s + gpb]]), device)
            out = forward(model, batch, cameras=False)
            _, parts = ca2t_loss(out, batch, config)
            bsz = len(batch["index"])
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v * bsz
            n += bsz
            p = decode(out, config)
            gt_axis = batch["axis"].cpu().numpy()
            cos = np.clip((p["axis"] * gt_axis).sum(1), -1, 1)
            rows.append(np.stack([
                rotation_errors_deg(p["angles"], batch["angles"]) < 30.0,
                p["type"] == batch["motion_type"].cpu().numpy(),
                np.degrees(np.arccos(cos)),
                ((p["seg_prob"] > 0.5) == (batch["seg"].cpu().numpy() == 1)).mean(1),
            ], axis=1))
    model.train()
    r = np.concatenate(rows)
    return {"loss": {k: v / max(n, 1) for k, v in sums.items()}, "pose_acc30": float(r[:, 0].mean()),
            "type_acc": float(r[:, 1].mean()), "axis_err_deg": float(r[:, 2].mean()),
            "seg_point_acc": float(r[:, 3].mean()), "n": int(n)}


# ---- training --------------------------------------------------------------------------------
def train(args) -> int:
    import torch
    import torch.distributed as dist

    torch.set_num_threads(max(1, int(args.threads or min(4, os.cpu_count() or 1))))
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    if args.device:
        device = torch.device(args.device)
    else:
        device = torch.device(f"cuda:{local_rank}" if torch.cuda.is_available() else "cpu")
    if world > 1:
        import datetime
        backend = "nccl" if device.type == "cuda" else "gloo"
        if device.type == "cuda":
            torch.cuda.set_device(device)
        dist.init_process_group(backend, timeout=datetime.timedelta(hours=2))
    main_process = rank == 0
    out = Path(args.out)
    log_path = out.with_name(out.stem + ".log.jsonl")
    png_path = out.with_name(out.stem + ".loss.png")
    plan = _output_plan(args, out, log_path, png_path) if main_process else None
    resumed = bool(args.resume and out.is_file())
    try:
        return _train(args, out, log_path, png_path, resumed, world, rank, local_rank, device, main_process)
    except BaseException:
        if plan is not None:
            if not resumed and not out.exists():
                # nothing was trained to keep: the log and curve of this run go with it
                from .checkpoints import remove_if_unused
                remove_if_unused(log_path, png_path)
            plan.discard()
        raise


def _output_plan(args, out: Path, log_path: Path, png_path: Path):
    """Every place ``ca2t train`` writes, checked before any work (``ca2t_core.formats.outputs``)."""
    from ..formats.outputs import OutputPlan, dataset_reads
    reads, protected = dataset_reads("--data", args.data)
    plan = OutputPlan({"--data": args.data, "--init": getattr(args, "init", None)}, reads, protected)
    plan.place("--out", out)
    plan.place("--out's log", log_path)
    plan.place("--out's loss curve", png_path)
    if args.export_fp16:
        plan.place("--export-fp16", args.export_fp16)
    return plan


@dataclass
class _Run:
    """What the steps of one ``ca2t train`` process share: made by :func:`_set_up`, advanced by
    :func:`_train_one_epoch`, written by :func:`_save` (the checkpoint) and :class:`JsonlLog`."""

    args: argparse.Namespace
    out: Path
    log_path: Path
    png_path: Path
    world: int
    rank: int
    device: object                    # torch.device
    main_process: bool
    progress: bool                    # draw the progress bar (rank 0, no --no-progress)
    config: object                    # ca2t_core.config.Config
    model: object                     # CA2TNet
    net: object                       # the model, or its DistributedDataParallel wrapper
    optimizer: object
    state: dict                       # epoch, batch, step, time_used (s): where a resume continues
    stats: dict                       # the RandMot / FreqMot baseline statistics
    train_data: object                # RenderedDataset
    groups: object                    # ViewGroups of train_data
    val_data: object | None
    val_groups: object | None
    log: JsonlLog
    budget_s: float | None            # --time-budget in seconds
    total_epochs: int | None          # None: until the budget is spent
    groups_per_batch: int
    n_batches: int = 1                # of the epoch under way (the checkpoint's fractional epoch)
    session_start: float = 0.0        # perf_counter at the start of this process's training
    time_before: float = 0.0          # time_used at that start (s, from the resumed checkpoint)
    last_ckpt: float = 0.0            # perf_counter of the last checkpoint write


def _train(args, out, log_path, png_path, resumed, world, rank, local_rank, device, main_process) -> int:
    """Set up, then per epoch: train it, validate (rank 0), log its record, checkpoint; stop at
    the last epoch, the time budget or ``--max-steps``; a last checkpoint and ``--export-fp16``."""
    import torch.distributed as dist

    run = _set_up(args, out, log_path, png_path, resumed, world, rank, device, main_process)
    while run.total_epochs is None or run.state["epoch"] < run.total_epochs:
        epoch = run.state["epoch"]
        stop, totals = _train_one_epoch(run, epoch)
        record = _epoch_record(run, epoch, totals)
        if run.val_groups is not None and main_process and totals["count"]:
            record["val"] = validate(run.model, run.val_groups, run.config, device, run.config.val_max_samples)
        if main_process and totals["count"]:
            _log_epoch(run, record)
        if world > 1:
            dist.barrier()
        _save(run, "epoch" if not stop else "stop")
        run.last_ckpt = time.perf_counter()
        if stop:
            break
    if main_process:
        _save(run, "end")
        if args.export_fp16:
            size = export_weights(out, args.export_fp16)
            print(f"fp16 weights: {args.export_fp16} ({size / 1e6:.1f} MB)")
        print(f"checkpoint: {out} (step {run.state['step']}, {run.state['time_used'] / 60:.1f} min); "
              f"log: {log_path}; loss curve: {png_path}")
    if world > 1:
        dist.barrier()
        dist.destroy_process_group()
    return 0


def _set_up(args, out, log_path, png_path, resumed, world, rank, device, main_process) -> _Run:
    """Everything the epochs need (:func:`_config`, :func:`_datasets`, :func:`_model`), and the
    log's first record (``config``, or ``resume``)."""
    import torch

    from ..data.dataset import ViewGroups
    checkpoint, config, init = _config(args, out, resumed)
    progress = main_process and not args.no_progress
    train_data, val_data, data_s = _datasets(args, config, world, main_process, progress)
    model, optimizer, state, stats = _model(args, out, log_path, config, device, checkpoint, init, train_data,
                                            main_process)
    net = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None)
    log = JsonlLog(log_path, main_process)
    n_params = sum(p.numel() for p in model.parameters())
    log.write(event="config" if checkpoint is None else "resume", config=config.to_dict(),
              data=str(args.data), split=args.split, train_samples=len(train_data),
              val_samples=len(val_data) if val_data else 0, objects=len(train_data.objects),
              parameters=n_params, world_size=world, device=str(device), state=state,
              data_load_s=round(data_s, 2))
    if main_process:
        print(f"ca2t train: preset {config.preset}, {len(train_data)} train / "
              f"{len(val_data) if val_data else 0} val samples, {len(train_data.objects)} objects, "
              f"{n_params / 1e6:.2f} M parameters, device {device}, {world} process(es)")
        print("config:", json.dumps(config.to_dict(), sort_keys=True))

    budget_s = args.time_budget * 60.0 if args.time_budget else None
    run = _Run(args=args, out=out, log_path=log_path, png_path=png_path, world=world, rank=rank, device=device,
               main_process=main_process, progress=progress, config=config, model=model, net=net,
               optimizer=optimizer, state=state, stats=stats, train_data=train_data,
               groups=ViewGroups(train_data, seed=config.seed, train=True), val_data=val_data,
               val_groups=ViewGroups(val_data, seed=config.seed, train=False) if val_data else None,
               log=log, budget_s=budget_s,
               total_epochs=args.epochs or (None if budget_s else config.epochs + config.final_epochs),
               groups_per_batch=max(2, config.batch_size // max(1, int(config.views_per_object))))
    run.session_start = time.perf_counter()
    run.time_before = state["time_used"]
    run.last_ckpt = time.perf_counter()
    return run


def _config(args, out, resumed):
    """(checkpoint, config, init): on ``--resume`` the checkpoint ``out`` and its config, else
    None, the preset with ``--set`` applied and the ``--init`` tensors (None without), read
    before any work so that a bad file fails at once."""
    from ..config import preset
    from ..errors import InputError
    checkpoint = init = None
    if resumed:
        checkpoint = _load(out, "a training checkpoint", "resume needs the file `ca2t train --out` "
                           "wrote; leave out --resume to start afresh", keys=("format",))
        if checkpoint.get("format") != CHECKPOINT_FORMAT:
            raise InputError(f"{out} is not a training checkpoint; resume needs the file `ca2t train --out` wrote")
        from ..config import Config
        config = Config.from_dict(checkpoint["config"])
    else:
        init = init_weights(args.init) if getattr(args, "init", None) else None
        try:
            config = preset(args.preset)
        except KeyError as exc:
            raise InputError(str(exc)) from exc
        apply_overrides(config, args.set)
    if config.batch_size // max(1, config.views_per_object) < 2:
        raise InputError("batch_size must hold at least two view groups (batch norm); raise batch_size")
    return checkpoint, config, init


def _datasets(args, config, world, main_process, progress):
    """(train RenderedDataset, val RenderedDataset or None, seconds they took to load)."""
    import torch.distributed as dist

    from ..data.dataset import RenderedDataset, present_samples

    # Rank 0 builds the image cache first, the others then read it.
    # Samples the split lists but samples/ lacks are named in a warning, not dropped silently.
    train_ids, _ = present_samples(args.data, args.split, "train", "ca2t train")
    val_ids, _ = present_samples(args.data, args.split, "val", "ca2t train")
    if world > 1 and not main_process:
        dist.barrier()
    t0 = time.perf_counter()
    train_data = RenderedDataset(args.data, config, train_ids, args.cache_dir, progress)
    val_data = RenderedDataset(args.data, config, val_ids, args.cache_dir, progress) if val_ids else None
    if world > 1 and main_process:
        dist.barrier()
    return train_data, val_data, time.perf_counter() - t0


def _model(args, out, log_path, config, device, checkpoint, init, train_data, main_process):
    """(model, optimizer, state, baseline statistics): restored from ``checkpoint`` on resume;
    else fresh (warm-started from ``init`` with ``--init``), with the statistics of
    ``train_data`` and an emptied log."""
    import torch

    from .baselines import baseline_statistics
    from .network import CA2TNet
    torch.manual_seed(config.seed)
    model = CA2TNet(config).to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    state = {"epoch": 0, "batch": 0, "step": 0, "time_used": 0.0}
    if checkpoint is not None:
        from .checkpoints import load_state
        fix = "resume needs the file `ca2t train --out` wrote; leave out --resume to start afresh"
        load_state(model, checkpoint["model"], out, "the model in the checkpoint", fix)
        load_state(optimizer, checkpoint["optimizer"], out, "the optimizer state in the checkpoint", fix)
        state.update(checkpoint["state"])
        torch.set_rng_state(checkpoint["rng"]["torch"])
        return model, optimizer, state, checkpoint["baselines"]
    if getattr(args, "init", None):
        fresh = warm_start(model, init)
        if main_process:
            print(f"warm start from {args.init}; {len(fresh)} tensors initialised fresh")
    stats = baseline_statistics(train_data, config, seed=config.seed)
    if main_process:
        log_path.parent.mkdir(parents=True, exist_ok=True)
        log_path.write_text("")
    return model, optimizer, state, stats


def _fraction(run: _Run, epoch_pos: float, elapsed: float) -> float:
    """How far training is (0..1, for :func:`lr_at`): of the time budget, else of the epochs."""
    if run.budget_s:
        return elapsed / run.budget_s
    return epoch_pos / run.total_epochs


def _epoch_batches(run: _Run, epoch: int) -> list:
    """This process's batches of view-group indices for ``epoch`` (the same on every resume)."""
    from torch.utils.data import DistributedSampler

    from ..errors import InputError
    run.groups.set_epoch(epoch)
    sampler = DistributedSampler(run.groups, num_replicas=run.world, rank=run.rank, shuffle=True,
                                 seed=run.config.seed, drop_last=True)
    sampler.set_epoch(epoch)
    order = list(sampler)
    per = run.groups_per_batch
    batches = [order[i:i + per] for i in range(0, len(order) - per + 1, per)]
    if not batches:
        raise InputError(f"too few training samples for one batch of {run.config.batch_size}; "
                         "render more or use a smaller preset")
    return batches


def _train_one_epoch(run: _Run, epoch: int):
    """Train ``epoch`` from ``run.state["batch"]`` on: step records every ``log_every`` steps,
    periodic checkpoints. Returns (stop, totals): ``stop`` when the time budget or
    ``--max-steps`` ran out (the same on every process), ``totals`` the epoch's loss sums, step
    count and loader / model seconds."""
    import torch
    import torch.distributed as dist
    from torch.utils.data import DataLoader
    from tqdm import tqdm

    from ..data.dataset import collate_groups
    from ..errors import InputError
    from .losses import ca2t_loss
    args, config, state, device = run.args, run.config, run.state, run.device
    batches = _epoch_batches(run, epoch)
    run.n_batches = n_batches = len(batches)
    loader = DataLoader(run.groups, batch_sampler=batches[state["batch"]:], collate_fn=collate_groups,
                        num_workers=args.workers)
    bar = tqdm(total=n_batches, initial=state["batch"], desc=f"epoch {epoch}", unit="batch",
               disable=not run.progress, dynamic_ncols=True)
    stop = False
    sums, count = {}, 0
    loader_s = model_s = 0.0
    window_samples, window_start = 0, time.perf_counter()
    t_wait = time.perf_counter()
    for batch in loader:
        t_got = time.perf_counter()
        elapsed = run.time_before + (t_got - run.session_start)
        lr = lr_at(_fraction(run, epoch + state["batch"] / n_batches, elapsed), config)
        for g in run.optimizer.param_groups:
            g["lr"] = lr
        b = to_device(batch, device)
        loss, parts = ca2t_loss(forward(run.net, b), b, config)
        run.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        run.optimizer.step()
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        t_done = time.perf_counter()
        loader_s += t_got - t_wait
        model_s += t_done - t_got
        window_samples += len(batch["index"]) * run.world
        state["batch"] += 1
        state["step"] += 1
        state["time_used"] = run.time_before + (t_done - run.session_start)
        for k, v in parts.items():
            sums[k] = sums.get(k, 0.0) + v
        count += 1
        bar.update(1)
        if not math.isfinite(parts["total"]):
            raise InputError(f"training diverged at step {state['step']} (loss {parts['total']}); "
                             "lower lr with --set lr=... or check the dataset")
        if state["step"] % config.log_every == 0:
            rate = window_samples / max(t_done - window_start, 1e-9)
            share = loader_s / max(loader_s + model_s, 1e-9)
            bar.set_postfix(loss=f"{parts['total']:.3f}", seg=f"{parts['seg']:.3f}", lr=lr,
                            sps=f"{rate:.1f}", loader=f"{100 * share:.0f}%")
            run.log.write(event="step", step=state["step"], epoch=epoch, lr=lr, loss=parts,
                          samples_per_s=round(rate, 2), loader_s=round(loader_s, 3),
                          model_s=round(model_s, 3), time_used_s=round(state["time_used"], 1))
            window_samples, window_start = 0, time.perf_counter()
        # Stop and checkpoint decisions must agree across processes.
        flags = torch.tensor([float(run.budget_s is not None and state["time_used"] >= run.budget_s),
                              float(args.max_steps is not None and state["step"] >= args.max_steps),
                              float(time.perf_counter() - run.last_ckpt >= config.checkpoint_minutes * 60)])
        if run.world > 1:
            dist.all_reduce(flags, op=dist.ReduceOp.MAX)
        if flags[0] or flags[1]:
            stop = True
            break
        if flags[2]:
            _save(run, "periodic")
            run.last_ckpt = time.perf_counter()
        t_wait = time.perf_counter()
    bar.close()
    if not stop or state["batch"] >= n_batches:
        state["epoch"] += 1
        state["batch"] = 0
    return stop, {"sums": sums, "count": count, "loader_s": loader_s, "model_s": model_s}


def _epoch_record(run: _Run, epoch: int, totals: dict) -> dict:
    """The log's ``epoch`` record of :func:`_train_one_epoch`'s ``totals`` (without ``val``)."""
    loader_s, model_s = totals["loader_s"], totals["model_s"]
    return {"event": "epoch", "epoch": epoch, "steps": run.state["step"],
            "train_loss": {k: v / max(totals["count"], 1) for k, v in totals["sums"].items()},
            "loader_s": round(loader_s, 2), "model_s": round(model_s, 2),
            "loader_share": round(loader_s / max(loader_s + model_s, 1e-9), 4),
            "time_used_s": round(run.state["time_used"], 1)}


def _log_epoch(run: _Run, record: dict) -> None:
    """Write the epoch ``record`` to the log and its one-line summary to stdout."""
    run.log.write(**record)
    v = record.get("val", {})
    print(f"epoch {record['epoch']}: loss {record['train_loss'].get('total', float('nan')):.4f}, "
          f"loader {record['loader_s']:.1f}s vs model {record['model_s']:.1f}s"
          + (f"; val pose@30 {v['pose_acc30']:.3f} type {v['type_acc']:.3f} "
             f"axis {v['axis_err_deg']:.1f} deg seg(point) {v['seg_point_acc']:.3f}" if v else ""))


def _save(run: _Run, reason: str) -> None:
    """The checkpoint (rank 0, atomically), the loss curve and the log's ``checkpoint`` record."""
    import torch
    if not run.main_process:
        return
    state, train_data = run.state, run.train_data
    ck = {"format": CHECKPOINT_FORMAT, "config": run.config.to_dict(), "baselines": run.stats,
          "model": run.model.state_dict(), "optimizer": run.optimizer.state_dict(), "state": dict(state),
          "rng": {"torch": torch.get_rng_state()},
          "trained": {"steps": state["step"], "epochs": state["epoch"] + state["batch"] / max(1, run.n_batches),
                      "time_used_s": state["time_used"], "samples": len(train_data),
                      "objects": len(train_data.objects), "data": str(run.args.data), "split": run.args.split,
                      "device": str(run.device), "world_size": run.world}}
    atomic_save(ck, run.out)
    try:
        draw_loss_curve(run.log_path, run.png_path)
    except (OSError, ValueError) as exc:  # a plot must never stop training
        print(f"loss curve not drawn: {exc}", file=sys.stderr)
    run.log.write(event="checkpoint", reason=reason, step=state["step"], time_used_s=round(state["time_used"], 1))
