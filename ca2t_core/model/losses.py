"""The training objective (paper Sec. 3.2):
L = lambda_p L_p + lambda_mc L_mc + lambda_m L_m + lambda_s L_s, weights from ``Config``.

- L_p: per angle (az, el, in-plane) cross-entropy over bins + Huber on the true bin's offset.
- L_mc: cross-entropy over the motion type.
- L_m: Huber on axis, on origin (revolute samples only: a prismatic origin is not defined), and
  on magnitude. Targets are in canonical sign (magnitude >= 0); the magnitude target is scaled
  per type (``revolute_magnitude_scale``, ``prismatic_magnitude_scale``).
- L_s: per-point cross-entropy, movable vs static.
- optional (``lambda_part_seg`` > 0, not in the paper): :func:`part_choice_loss`.

Each term is a mean over samples (and points); vector Huber terms sum their components.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["ca2t_loss", "mask_loss", "part_choice_loss"]


def _huber(pred, target, delta):
    """(B, ...) -> (B,) Huber summed over non-batch dimensions."""
    per = F.huber_loss(pred, target, reduction="none", delta=delta)
    return per.reshape(per.shape[0], -1).sum(1)


def ca2t_loss(out: dict, batch: dict, config):
    """Total loss (scalar tensor) and a dict of float parts (``pose``, ``type``, ``motion``,
    ``seg``, ``total``, unweighted except ``total``).

    ``batch`` tensors: ``pose_bins`` (B, 3) int64, ``pose_offsets`` (B, 3) bin widths,
    ``motion_type`` (B,) int64, ``axis`` (B, 3), ``origin`` (B, 3), ``magnitude`` (B,) scaled,
    ``seg`` (B, M) int64.
    """
    d = config.huber_delta
    bins, offsets = batch["pose_bins"], batch["pose_offsets"]
    l_pose = 0.0
    for j in range(3):
        l_pose = l_pose + F.cross_entropy(out["bins"][j], bins[:, j])
        own = out["offsets"][j].gather(1, bins[:, j:j + 1]).squeeze(1)
        l_pose = l_pose + F.huber_loss(own, offsets[:, j], delta=d)
    l_type = F.cross_entropy(out["type"], batch["motion_type"])
    revolute = (batch["motion_type"] == 0).float()
    l_axis = _huber(out["axis"], batch["axis"], d).mean()
    l_origin = (_huber(out["origin"], batch["origin"], d) * revolute).sum() / revolute.sum().clamp(min=1.0)
    l_mag = F.huber_loss(out["magnitude"], batch["magnitude"], delta=d)
    l_motion = l_axis + l_origin + l_mag
    seg = out["seg"]
    l_seg = F.cross_entropy(seg.reshape(-1, 2), batch["seg"].reshape(-1))
    l_part = part_choice_loss(seg, batch["query_labels"], batch["seg"]) if config.lambda_part_seg > 0 \
        else seg.new_zeros(())
    l_mask = mask_loss(out["masks"], batch["masks"], float(getattr(config, "mask_part_pos_weight", 1.0))) \
        if "masks" in out and "masks" in batch \
        and float(getattr(config, "lambda_mask", 0.0)) > 0 else seg.new_zeros(())
    total = (config.lambda_part_seg * l_part + config.lambda_pose * l_pose + config.lambda_type * l_type
             + config.lambda_motion * l_motion + config.lambda_seg * l_seg
             + float(getattr(config, "lambda_mask", 0.0)) * l_mask)
    parts = {"total": total.detach(), "pose": l_pose.detach(), "type": l_type.detach(),
             "motion": l_motion.detach(), "axis": l_axis.detach(), "origin": l_origin.detach(),
             "magnitude": l_mag.detach(), "seg": l_seg.detach(), "part": l_part.detach(), "mask": l_mask.detach()}
    return total, {k: float(v) for k, v in parts.items()}


def part_choice_loss(seg_logits, labels, seg_target):
    """Cross-entropy over the parts present in each sample's query points.

    ``seg_logits`` (B, M, 2), ``labels`` (B, M) part per point, ``seg_target`` (B, M) 1 = moving.
    A part's score is the mean of (movable - static) logits of its points; the target spreads
    evenly over the moving parts (a link and the links it carries).
    """
    b, m, _ = seg_logits.shape
    n_parts = int(labels.max()) + 1
    score = seg_logits[..., 1] - seg_logits[..., 0]
    sums = score.new_zeros(b, n_parts).scatter_add(1, labels, score)
    counts = score.new_zeros(b, n_parts).scatter_add(1, labels, torch.ones_like(score))
    moving = score.new_zeros(b, n_parts).scatter_reduce(1, labels, seg_target.to(score.dtype), "amax",
                                                        include_self=True)
    present = counts > 0
    mean = torch.where(present, sums / counts.clamp(min=1.0), torch.full_like(sums, -1e4))
    target = moving * present
    has = target.sum(1) > 0
    if not has.any():
        return score.new_zeros(())
    target = target[has] / target[has].sum(1, keepdim=True)
    return -(target * torch.log_softmax(mean[has], dim=1)).sum(1).mean()


def mask_loss(logits, labels, part_pos_weight: float = 1.0):
    """Binary cross-entropy of the object and moving-part mask logits (B, 2, h, w) against label
    masks (B, r, r) (0 background, 1 static, 2 moving, 255 unknown), the labels area-averaged to
    (h, w) soft targets; samples without a mask do not count. ``part_pos_weight`` weighs the
    moving part's positive pixels."""
    known = (labels != 255).flatten(1).all(1)
    if not known.any():
        return logits.new_zeros(())
    lab = labels[known].long()
    target = torch.stack([(lab > 0).float(), (lab == 2).float()], 1)
    target = F.adaptive_avg_pool2d(target, logits.shape[-2:])
    pos = torch.tensor([1.0, float(part_pos_weight)], device=logits.device).view(1, 2, 1, 1)
    return F.binary_cross_entropy_with_logits(logits[known], target, pos_weight=pos)
