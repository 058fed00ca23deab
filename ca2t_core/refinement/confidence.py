"""How likely the first answer is right: a calibrated confidence from what inference has.

    features = answer_features(hypotheses, network_parts, network_type, type_probability,
                               part_probabilities)     # no ground truth: refinement's own figures
    calibrator = Calibrator.load()                      # ca2t_core/weights/confidence.json
    p = calibrator.probability(features)                # P(success@1), or None
    confidence_words(p)                                 # "likely right" / "check the next hypotheses"

    ca2t calibrate --per-sample VAL.jsonl --out confidence.json    # model.calibrate: the fit

The target is success@1 (docs/conventions.md, Metrics: parts exactly right, type right, axis
within 0.25 rad, direction included, a revolute joint's true origin within 0.05 of the hinge
line). The model is a logistic regression on the standardized :data:`FEATURES`, fitted by
Newton's method with an L2 penalty (the coefficients stay finite on separable data; its weight
chosen by cross-validation on the fit set, :func:`choose_l2`, unless given), from
the ``confidence_features`` of ``ca2t evaluate --per-sample`` lines and their ``first_success``.
Fit it on images whose objects the network never trained on (the O-split's val images), and
measure it elsewhere (:func:`expected_calibration_error`, :func:`brier_score`,
:func:`reliability`; ``ca2t evaluate`` reports them when a calibrator is loaded).

The features need a full refinement with the critic (its scores and the mask scores): without
them :meth:`Calibrator.probability` is None, as it is for the network alone. numpy only (the
add-on imports :func:`confidence_words` without torch).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["BINS", "DEFAULT_CONFIDENCE", "FEATURES", "FORMAT", "L2", "LIKELY_RIGHT", "Calibrator", "answer_features",
           "brier_score", "calibration_report", "choose_l2", "confidence_words", "expected_calibration_error",
           "fit_calibrator", "fit_logistic", "format_report", "reliability"]

DEFAULT_CONFIDENCE = Path(__file__).resolve().parent.parent / "weights" / "confidence.json"
FORMAT = "ca2t-confidence/1"
# The answer is "likely right" from this confidence on; below it the panel says to look further.
LIKELY_RIGHT = 0.5
BINS = 10          # equal-width confidence bins of the calibration error and the reliability table
L2 = 1.0           # penalty on the standardized coefficients (about one sample's worth of evidence) ...
L2_GRID = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0)   # ... or the one of these cross-validation prefers
FOLDS = 5
MARGIN_CAP = 20.0  # a runner-up ranked -inf (nothing of it drawn) is a large margin, not an infinite one
# What :func:`answer_features` returns, in the calibrator's order.
FEATURES = (
    "score_margin",      # ranking score of the first answer less the second's (critic + mask - prior)
    "critic_score",      # the joint critic's logit of the first answer
    "critic_margin",     # its critic logit less the best critic logit of the runners-up
    "mask_score",        # its render-and-compare mask score (soft IoUs against the masks refinement used)
    "type_probability",  # the network's probability of the first answer's joint type
    "part_probability",  # the network's mean P(movable) of the first answer's moving parts
    "same_parts",        # 1 when the first answer moves the network's own parts, else 0
    "prior",             # its disagreement with the network (snap cost + part prior; lower agrees)
)


def answer_features(hypotheses, network_parts, network_type: str, type_probability: float,
                    part_probabilities) -> dict | None:
    """The :data:`FEATURES` of the first of the ranked ``hypotheses`` (``refine.Hypothesis``,
    best first), from refinement's figures and the network's own answer: ``network_parts`` (P,)
    bool, ``network_type`` ("revolute" / "prismatic") with its probability ``type_probability``,
    ``part_probabilities`` (P,) mean P(movable) per part. A feature refinement did not compute
    (no critic, no render-and-compare) is None. None without hypotheses."""
    if not hypotheses:
        return None
    first, rest = hypotheses[0], list(hypotheses[1:])
    critic = first.extra.get("critic")
    rest_critic = [h.extra["critic"] for h in rest if h.extra.get("critic") is not None]
    parts = np.asarray(first.moving_parts, bool)
    probs = np.asarray(part_probabilities, np.float64).reshape(-1)
    tp = float(type_probability)

    def capped(v):
        return float(np.clip(v, -MARGIN_CAP, MARGIN_CAP)) if not math.isnan(v) else None
    return {
        "score_margin": capped(float(first.score) - float(rest[0].score)) if rest else MARGIN_CAP,
        "critic_score": None if critic is None else float(critic),
        "critic_margin": None if critic is None else (capped(float(critic) - max(rest_critic))
                                                      if rest_critic else MARGIN_CAP),
        "mask_score": None if first.render_score is None else float(first.render_score),
        "type_probability": tp if first.motion.type == network_type else 1.0 - tp,
        "part_probability": float(probs[parts].mean()) if parts.any() and len(probs) == len(parts) else None,
        "same_parts": float(np.array_equal(parts, np.asarray(network_parts, bool))),
        "prior": float(first.prior),
    }


def confidence_words(p) -> str | None:
    """What the panel says of an answer of confidence ``p``: "likely right" from
    :data:`LIKELY_RIGHT` on, else "check the next hypotheses"; None without a confidence."""
    if p is None:
        return None
    return "likely right" if float(p) >= LIKELY_RIGHT else "check the next hypotheses"


# ---- the logistic model ----------------------------------------------------------------------
def _sigmoid(z):
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(z, np.float64)))  # no overflow warning at large |z|


def fit_logistic(x, y, l2: float = L2, iterations: int = 100) -> tuple:
    """(coefficients (D,), intercept) of P(y = 1 | x) = sigmoid(x @ w + b) maximizing the
    log-likelihood less ``l2 / 2 * |w|^2`` (the intercept unpenalized), by Newton's method with
    step halving. ``x`` (N, D) float, ``y`` (N,) 0 / 1."""
    x = np.asarray(x, np.float64).reshape(len(y), -1)
    y = np.asarray(y, np.float64).reshape(-1)
    a = np.hstack([x, np.ones((len(x), 1))])
    penalty = np.full(a.shape[1], float(l2))
    penalty[-1] = 0.0

    def objective(w):
        z = a @ w
        return float(np.sum(np.logaddexp(0.0, z) - y * z) + 0.5 * np.sum(penalty * w * w))
    w = np.zeros(a.shape[1])
    if 0.0 < y.mean() < 1.0:
        w[-1] = math.log(y.mean() / (1.0 - y.mean()))
    loss = objective(w)
    for _ in range(iterations):
        p = _sigmoid(a @ w)
        grad = a.T @ (p - y) + penalty * w
        hess = (a * (p * (1.0 - p))[:, None]).T @ a + np.diag(penalty) + 1e-9 * np.eye(a.shape[1])
        step = np.linalg.solve(hess, grad)
        t = 1.0
        while t > 1e-6 and objective(w - t * step) > loss + 1e-12:
            t *= 0.5
        w, new = w - t * step, objective(w - t * step)
        if loss - new < 1e-10 * max(1.0, abs(loss)):
            loss = new
            break
        loss = new
    return w[:-1], float(w[-1])


@dataclass(frozen=True)
class Calibrator:
    """P(success@1) = sigmoid(sum_k coefficients[k] * (x_k - mean[k]) / scale[k] + intercept)
    over the named ``features``; ``fit``: what it was fitted on (``set``, ``n``, ``successes``,
    ``files``, and what refinement ran with)."""

    features: tuple
    mean: tuple
    scale: tuple
    coefficients: tuple
    intercept: float
    l2: float = L2
    fit: dict = field(default_factory=dict, compare=False)
    path: str = field(default=None, compare=False)

    def probability(self, features) -> float | None:
        """The confidence of an answer with these ``features`` (a dict of :data:`FEATURES`), in
        [0, 1]; None when one it needs is missing or None."""
        if not features:
            return None
        values = [features.get(name) for name in self.features]
        if any(v is None or not math.isfinite(float(v)) for v in values):
            return None
        return float(self.probabilities(np.asarray([values], np.float64))[0])

    def probabilities(self, x) -> np.ndarray:
        """(N,) confidences of (N, D) feature rows in :attr:`features` order."""
        z = (np.asarray(x, np.float64) - np.asarray(self.mean)) / np.asarray(self.scale)
        return _sigmoid(z @ np.asarray(self.coefficients) + self.intercept)

    def raw_coefficients(self) -> tuple:
        """(coefficients per unit of each raw feature, intercept at raw zero): the same model."""
        w = np.asarray(self.coefficients) / np.asarray(self.scale)
        return w, float(self.intercept - w @ np.asarray(self.mean))

    def to_dict(self) -> dict:
        w, b = self.raw_coefficients()
        return {"format": FORMAT, "model": "logistic", "target": "success@1", "features": list(self.features),
                "mean": list(self.mean), "scale": list(self.scale), "coefficients": list(self.coefficients),
                "intercept": self.intercept, "l2": self.l2,
                "raw_coefficients": dict(zip(self.features, map(float, w), strict=True)), "raw_intercept": b,
                "fit": self.fit}

    @classmethod
    def from_dict(cls, d: dict, path=None) -> Calibrator:
        from ..errors import WeightsError
        where = f" {path}" if path else ""
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise WeightsError(f"not a CA2T confidence calibration{where} (its format is "
                               f"{d.get('format') if isinstance(d, dict) else type(d).__name__!r}, not "
                               f"{FORMAT!r}): fit one with `ca2t calibrate`")
        try:
            names = tuple(str(n) for n in d["features"])
            arrays = [tuple(float(v) for v in d[k]) for k in ("mean", "scale", "coefficients")]
            intercept = float(d["intercept"])
        except (KeyError, TypeError, ValueError) as exc:
            raise WeightsError(f"the confidence calibration{where} is incomplete ({exc!r}): fit it again "
                               "with `ca2t calibrate`") from None
        unknown = set(names) - set(FEATURES)
        if unknown or any(len(a) != len(names) for a in arrays) or not all(s > 0 for s in arrays[1]):
            raise WeightsError(f"the confidence calibration{where} does not fit this version "
                               f"({'unknown features ' + ', '.join(sorted(unknown)) if unknown else 'sizes differ'}):"
                               " fit it again with `ca2t calibrate`")
        return cls(names, *arrays, intercept, float(d.get("l2", L2)), dict(d.get("fit") or {}),
                   None if path is None else str(path))

    @classmethod
    def load(cls, path=None) -> Calibrator:
        """The calibration at ``path`` (default the shipped ``ca2t_core/weights/confidence.json``);
        a one-line ``WeightsError`` when it is missing or not one."""
        from ..errors import WeightsError
        path = Path(path) if path else DEFAULT_CONFIDENCE
        try:
            d = json.loads(path.read_text())
        except OSError as exc:
            raise WeightsError(f"no confidence calibration at {path} ({exc.strerror or exc}): fit one with "
                               "`ca2t calibrate --per-sample VAL.jsonl --out FILE`") from None
        except ValueError as exc:
            raise WeightsError(f"{path} is not a confidence calibration (not JSON: {exc})") from None
        return cls.from_dict(d, path)


def _rows(records, names) -> tuple:
    """(x (N, D), y (N,), left out): the features and success@1 of the records that have them all."""
    rows, ys, skipped = [], [], 0
    for r in records:
        f = r.get("confidence_features") or {}
        values = [f.get(n) for n in names]
        if any(v is None for v in values):
            skipped += 1
            continue
        rows.append([float(v) for v in values])
        ys.append(1.0 if r.get("first_success") == 1 else 0.0)
    return np.asarray(rows, np.float64).reshape(len(rows), len(names)), np.asarray(ys, np.float64), skipped


def _standardized_fit(x, y, l2: float) -> tuple:
    mean, scale = x.mean(0), x.std(0)
    scale = np.where(scale > 1e-12, scale, 1.0)
    w, b = fit_logistic((x - mean) / scale, y, l2)
    return mean, scale, w, b


def choose_l2(records, names=FEATURES, grid=L2_GRID, folds: int = FOLDS) -> tuple:
    """(the penalty of ``grid`` with the least mean log loss over ``folds``-fold
    cross-validation on ``records``, {penalty: that log loss}). Folds by a fixed permutation, so
    the choice is the same every run; ties go to the larger penalty."""
    x, y, _ = _rows(records, names)
    order = np.random.default_rng(0).permutation(len(y))
    losses = {}
    for l2 in grid:
        total = 0.0
        for k in range(folds):
            test = order[k::folds]
            train = np.setdiff1d(order, test)
            if len(set(y[train])) < 2:
                continue
            mean, scale, w, b = _standardized_fit(x[train], y[train], l2)
            p = np.clip(_sigmoid(((x[test] - mean) / scale) @ w + b), 1e-9, 1 - 1e-9)
            total -= float(np.sum(y[test] * np.log(p) + (1 - y[test]) * np.log(1 - p)))
        losses[float(l2)] = total / max(1, len(y))
    best = min(sorted(losses, reverse=True), key=lambda l2: losses[l2])
    return best, losses


def fit_calibrator(records, names=FEATURES, l2: float | None = L2, fit: dict | None = None) -> Calibrator:
    """The calibrator fitted on ``records``: dicts with ``confidence_features`` and
    ``first_success`` (the ``ca2t evaluate --per-sample`` lines), success@1 being
    ``first_success == 1``. Records missing a feature are left out (counted in ``fit``).
    ``l2`` None: the penalty :func:`choose_l2` picks (recorded in ``fit``)."""
    from ..errors import InputError
    x, y, skipped = _rows(records, names)
    if len(y) < 2 or len(set(y.tolist())) < 2:
        raise InputError(f"{len(y)} samples with confidence features ({skipped} without), "
                         f"{int(y.sum())} of them right at the first answer: a fit needs both right and wrong "
                         "answers (evaluate with refinement on and the critic: `ca2t evaluate --per-sample`)")
    info = dict(fit or {})
    if l2 is None:
        l2, losses = choose_l2(records, names)
        info["l2_chosen_by"] = {"folds": FOLDS, "cv_log_loss": {str(k): round(v, 5) for k, v in losses.items()}}
    mean, scale, w, b = _standardized_fit(x, y, l2)
    cal = Calibrator(tuple(names), tuple(map(float, mean)), tuple(map(float, scale)), tuple(map(float, w)), b,
                     float(l2))
    p = cal.probabilities(x)
    info.update({"n": len(y), "successes": int(y.sum()), "left_out": skipped,
                 "ece": expected_calibration_error(p, y), "brier": brier_score(p, y)})
    return Calibrator(cal.features, cal.mean, cal.scale, cal.coefficients, cal.intercept, cal.l2, info)


# ---- how well calibrated: ECE, Brier, the reliability table ------------------------------------
def _bin_of(p, bins: int) -> np.ndarray:
    return np.minimum((np.asarray(p, np.float64) * bins).astype(int), bins - 1)


def reliability(p, y, bins: int = BINS) -> list:
    """One dict per equal-width confidence bin: ``lo``, ``hi``, ``n``, ``confidence`` (mean) and
    ``accuracy`` (share right; both None in an empty bin)."""
    p, y = np.asarray(p, np.float64).reshape(-1), np.asarray(y, np.float64).reshape(-1)
    b = _bin_of(p, bins)
    out = []
    for k in range(bins):
        sel = b == k
        n = int(sel.sum())
        out.append({"lo": k / bins, "hi": (k + 1) / bins, "n": n,
                    "confidence": float(p[sel].mean()) if n else None, "accuracy": float(y[sel].mean()) if n else None})
    return out


def expected_calibration_error(p, y, bins: int = BINS) -> float:
    """Sum over equal-width bins of (share of answers in the bin) x |accuracy - mean confidence|."""
    rows = reliability(p, y, bins)
    n = max(1, sum(r["n"] for r in rows))
    return float(sum(r["n"] / n * abs(r["accuracy"] - r["confidence"]) for r in rows if r["n"]))


def brier_score(p, y) -> float:
    """Mean squared difference between the confidence and the outcome (0 / 1)."""
    p, y = np.asarray(p, np.float64).reshape(-1), np.asarray(y, np.float64).reshape(-1)
    return float(np.mean((p - y) ** 2)) if len(p) else float("nan")


def calibration_report(p, y, bins: int = BINS) -> dict:
    """What ``ca2t evaluate`` records of confidences ``p`` against success@1 ``y``: ``ece``,
    ``brier``, ``n``, ``bins`` (:func:`reliability`) and, per panel wording, how many answers
    and what share of them was right."""
    p, y = np.asarray(p, np.float64).reshape(-1), np.asarray(y, np.float64).reshape(-1)
    words = {}
    for text in ("likely right", "check the next hypotheses"):
        sel = np.array([confidence_words(v) == text for v in p], bool)
        words[text] = {"n": int(sel.sum()), "success": float(y[sel].mean()) if sel.any() else None}
    return {"ece": expected_calibration_error(p, y, bins), "brier": brier_score(p, y), "n": int(len(p)),
            "bins": reliability(p, y, bins), "words": words}


def format_report(report: dict) -> str:
    """The lines ``ca2t evaluate`` and ``ca2t calibrate`` print of :func:`calibration_report`."""
    lines = [f"confidence vs success@1 over {report['n']} answers: ECE {report['ece']:.3f} ({len(report['bins'])} "
             f"bins), Brier {report['brier']:.3f}"]
    for text, w in report["words"].items():
        lines.append(f"  {text!r}: {w['n']} answers, success@1 "
                     + ("-" if w["success"] is None else f"{100 * w['success']:.1f}%"))
    lines.append("  bin        n   confidence   accuracy")
    for r in report["bins"]:
        if r["n"]:
            lines.append(f"  {r['lo']:.1f}-{r['hi']:.1f} {r['n']:5d}   {r['confidence']:10.3f} {r['accuracy']:10.3f}")
    return "\n".join(lines)
