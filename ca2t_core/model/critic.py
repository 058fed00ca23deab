"""The joint critic: does this hypothesis, drawn at its camera, look like the photo?

Refinement lists a few joints the mesh allows (``joint_candidates``) for a few candidate parts;
the network's regressed joint is a proposal among them, not the answer. The critic scores one
hypothesis (moving parts x joint x magnitude x camera) against the photo: the photo
(3 x 64 x 64) stacked with the hypothesis's maps (``hypothesis_view``: moving part, static rest,
depth, the part where it was at rest; 4 x 64 x 64) goes through a small CNN to one logit. Early
fusion: the decision is pixel by pixel (does the photo show the part where the hypothesis puts
it, and the opening where it was?), so photo and drawing meet at the first layer.

Trained with a listwise ranking loss (``critic_train``): per training image, the true hypothesis
against the other candidates of its part, wrong magnitudes, the reversed direction, other parts
and a far camera; only the ranking within one photo is learnt, so scores compare hypotheses of
one photo, not photos.

    critic = Critic.load()                        # the shipped weights (or a path)
    photo = critic.photo(image, points, labels, pose, window)   # the photo's window (+ mask maps)
    scores = critic.score(photo, views)           # (K,) logits, higher = more like the photo

A critic may also read the part-mask estimator's maps of the photo (``CriticConfig.mask_channels``,
e.g. the moving part and the vacated region): they are estimated once per photo in the critic's
window at its camera and stacked below the photo's channels (:func:`critic_photo`); such a
critic is trained from a photo-only one by ``ca2t train-critic --init CRITIC --mask-estimator
MASKS --mask-channels moving vacated``, the new input weights starting at zero.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import WeightsError

__all__ = ["CriticConfig", "JointCritic", "Critic", "DEFAULT_CRITIC_WEIGHTS", "PHOTO_CRITIC_WEIGHTS", "CRITIC_FORMAT",
           "critic_photo",
           "widened_state"]

DEFAULT_CRITIC_WEIGHTS = Path(__file__).resolve().parent.parent / "weights" / "joint_critic.pt"
# The critic that reads the photo alone, for a predictor whose mask estimator is off (the shipped
# ``joint_critic.pt`` reads the estimator's maps too).
PHOTO_CRITIC_WEIGHTS = DEFAULT_CRITIC_WEIGHTS.with_name("joint_critic_photo.pt")
CRITIC_FORMAT = "ca2t-joint-critic/1"


@dataclass(frozen=True)
class CriticConfig:
    """Sizes of the critic. ``widths``: channels of the four stride-2 stages (64 -> 4 px); sized
    for these CPUs: about 1 ms a hypothesis at inference on one thread."""

    size: int = 64
    photo_channels: int = 3
    view_channels: int = 4
    # The part-mask estimator's maps (``part_mask.MASK_CHANNELS`` names) read beside the photo,
    # estimated once per photo in the critic's window at its camera (:meth:`Critic.photo`);
    # () for a critic that reads the photo alone (the first shipped one).
    mask_channels: tuple = ()
    widths: tuple = (24, 48, 64, 96)
    deep_from: int = 2        # stages from this one on get a second (stride-1) convolution
    hidden: int = 64

    def to_dict(self) -> dict:
        d = asdict(self)
        d["widths"] = list(self.widths)
        d["mask_channels"] = list(self.mask_channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> CriticConfig:
        d = dict(d)
        for k in ("widths", "mask_channels"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})


def critic_photo(image, points, labels, pose, window, config: CriticConfig, estimator=None) -> np.ndarray:
    """(3 + M, S, S) float32: ``window`` of ``image`` (the (R, R, 3) uint8 network input), with
    the ``config.mask_channels`` probabilities of ``estimator`` (``part_mask.PartMaskEstimator``)
    stacked below it. The estimator draws the rest state (``points`` (N, 3), ``labels`` (N,)) at
    ``pose`` in that same window, so its maps are the photo's pixel for pixel; training and
    refinement both call this."""
    from ..refinement.hypothesis_view import photo_view
    if not config.mask_channels:
        return photo_view(image, config.size, window)
    from .part_mask import MASK_CHANNELS, estimator_inputs
    if estimator.config.size != config.size:
        raise WeightsError(f"the part-mask estimator draws {estimator.config.size} px windows and the critic "
                           f"reads {config.size} px ones: use a pair trained together")
    _, photo, drawing = estimator_inputs(image, points, labels, pose, config.size, window)
    prob = 1.0 / (1.0 + np.exp(-estimator.logits(photo[None], drawing[None])[0]))
    maps = prob[[MASK_CHANNELS.index(c) for c in config.mask_channels]]
    return np.concatenate([photo, maps.astype(np.float32)])


def widened_state(state: dict, old: CriticConfig, new: CriticConfig) -> dict:
    """``state`` of a critic of config ``old`` for one of config ``new`` that reads more mask
    channels: the first convolution gets zero weights for them, so the widened critic scores
    exactly as the old one until it is trained (``ca2t train-critic --init``)."""
    import torch
    if (old.widths, old.deep_from, old.hidden, old.view_channels) != (new.widths, new.deep_from, new.hidden,
                                                                       new.view_channels):
        raise WeightsError("--init: the critic's sizes differ from the one being trained; only mask channels "
                           "may be added")
    if tuple(new.mask_channels[:len(old.mask_channels)]) != tuple(old.mask_channels):
        raise WeightsError(f"--init: the critic reads mask channels {list(old.mask_channels)}; the new one must "
                           "keep them first")
    state = dict(state)
    w = state["features.0.weight"]
    at = old.photo_channels + len(old.mask_channels)
    extra = torch.zeros(w.shape[0], len(new.mask_channels) - len(old.mask_channels), *w.shape[2:], dtype=w.dtype)
    state["features.0.weight"] = torch.cat([w[:, :at], extra, w[:, at:]], 1)
    return state


def _build(config: CriticConfig):
    import torch.nn as nn

    class JointCriticNet(nn.Module):
        """Photo with its mask maps (B, 3 + M, S, S) and hypothesis maps (B, 4, S, S) -> (B,) logits."""

        def __init__(self, cfg: CriticConfig):
            super().__init__()
            layers, c_in = [], cfg.photo_channels + len(cfg.mask_channels) + cfg.view_channels
            for i, c in enumerate(cfg.widths):
                layers += [nn.Conv2d(c_in, c, 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(c),
                           nn.ReLU(inplace=True)]
                if i >= cfg.deep_from:
                    layers += [nn.Conv2d(c, c, 3, padding=1, bias=False), nn.BatchNorm2d(c), nn.ReLU(inplace=True)]
                c_in = c
            self.features = nn.Sequential(*layers)
            self.head = nn.Sequential(nn.Linear(2 * c_in, cfg.hidden), nn.ReLU(inplace=True),
                                      nn.Linear(cfg.hidden, 1))

        def forward(self, photo, views):
            import torch
            x = self.features(torch.cat([photo, views], 1))
            x = torch.cat([x.mean((2, 3)), x.amax((2, 3))], 1)
            return self.head(x).squeeze(1)

    return JointCriticNet(config)


class JointCritic:
    """Namespace for building the network: ``JointCritic.build(config)`` -> ``nn.Module``."""

    build = staticmethod(_build)


class Critic:
    """The trained critic loaded once (default: ``ca2t_core/weights/joint_critic.pt``)."""

    def __init__(self, model, config: CriticConfig, path: Path | None = None, record: dict | None = None):
        self.model = model.eval()
        self.config = config
        self.path = path
        self.record = record or {}
        # the part-mask estimator whose maps a critic with ``config.mask_channels`` reads (the
        # Predictor attaches its own); None for a critic that reads the photo alone
        self.estimator = None

    def photo(self, image, points, labels, pose, window) -> np.ndarray:
        """(3 + M, S, S) float32: what the critic reads of ``image`` (R, R, 3) uint8 in ``window``,
        with the estimator's :attr:`CriticConfig.mask_channels` maps of the rest-state ``points`` /
        ``labels`` drawn at ``pose`` (:func:`critic_photo`)."""
        if self.config.mask_channels and self.estimator is None:
            raise WeightsError(f"the joint critic {self.path} reads the part-mask estimator's maps "
                               f"{list(self.config.mask_channels)}, and no estimator is loaded: install its "
                               "weights (ca2t_core/weights/part_mask.pt) or use a critic that reads the photo alone")
        return critic_photo(image, points, labels, pose, window, self.config, self.estimator)

    @classmethod
    def load(cls, path=None) -> Critic:
        path = Path(path) if path else DEFAULT_CRITIC_WEIGHTS
        if not path.is_file():
            raise WeightsError(f"no joint-critic weights at {path}: train them with `ca2t train-critic "
                               f"--data DIR --out {path.name}` (see the README) or turn the critic off")
        from .checkpoints import load_checkpoint, load_state
        ck = load_checkpoint(path, "a joint-critic file", "use a file written by `ca2t train-critic` "
                             "(or leave the critic out for the shipped one, or turn it off)")
        config = CriticConfig.from_dict(ck["config"])
        model = _build(config)
        state = {k: (v.float() if v.is_floating_point() else v) for k, v in ck["model"].items()}
        load_state(model, state, path, "the critic in the file", "retrain it or use weights of this version")
        return cls(model, config, path, ck.get("record"))

    def score(self, photo, views, batch: int = 256) -> np.ndarray:
        """(K,) float64 logits of ``views`` (K, 4, S, S) against one ``photo`` (3 + M, S, S,
        :meth:`photo`)."""
        import torch
        v = np.asarray(views, dtype=np.float32)
        if len(v) == 0:
            return np.zeros(0)
        p = torch.from_numpy(np.asarray(photo, dtype=np.float32))[None]
        out = []
        with torch.no_grad():
            for s in range(0, len(v), batch):
                chunk = torch.from_numpy(v[s:s + batch])
                out.append(self.model(p.expand(len(chunk), -1, -1, -1), chunk).double().numpy())
        return np.concatenate(out)
