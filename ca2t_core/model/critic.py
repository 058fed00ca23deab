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
    scores = critic.score(photo_view(image), views)   # (K,) logits, higher = more like the photo
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import WeightsError

__all__ = ["CriticConfig", "JointCritic", "Critic", "DEFAULT_CRITIC_WEIGHTS", "CRITIC_FORMAT"]

DEFAULT_CRITIC_WEIGHTS = Path(__file__).resolve().parent.parent / "weights" / "joint_critic.pt"
CRITIC_FORMAT = "ca2t-joint-critic/1"


@dataclass(frozen=True)
class CriticConfig:
    """Sizes of the critic. ``widths``: channels of the four stride-2 stages (64 -> 4 px); sized
    for these CPUs: about 1 ms a hypothesis at inference on one thread."""

    size: int = 64
    photo_channels: int = 3
    view_channels: int = 4
    widths: tuple = (24, 48, 64, 96)
    deep_from: int = 2        # stages from this one on get a second (stride-1) convolution
    hidden: int = 64

    def to_dict(self) -> dict:
        d = asdict(self)
        d["widths"] = list(self.widths)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> CriticConfig:
        d = dict(d)
        if "widths" in d:
            d["widths"] = tuple(d["widths"])
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})


def _build(config: CriticConfig):
    import torch.nn as nn

    class JointCriticNet(nn.Module):
        """Photo (B, 3, S, S) and hypothesis maps (B, 4, S, S) -> (B,) logits."""

        def __init__(self, cfg: CriticConfig):
            super().__init__()
            layers, c_in = [], cfg.photo_channels + cfg.view_channels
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
        """(K,) float64 logits of ``views`` (K, 4, S, S) against one ``photo`` (3, S, S)."""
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
