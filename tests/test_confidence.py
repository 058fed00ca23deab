"""The answers' confidence (``ca2t_core.refinement.confidence``): the features come from what
inference has, the logistic fit (numpy only) orders and calibrates, the calibration error and
Brier score are what their definitions say, the file reads back, ``ca2t calibrate`` fits the
lines of ``ca2t evaluate --per-sample`` and the panel's words split at 0.5."""
import json

import numpy as np
import pytest

from ca2t_core.cli import main
from ca2t_core.errors import WeightsError
from ca2t_core.geometry.camera import CameraPose
from ca2t_core.geometry.motion import PRISMATIC, REVOLUTE, MotionParams
from ca2t_core.refinement import confidence as cf
from ca2t_core.refinement.refine import Hypothesis


def _sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


def test_separable_data_gives_confident_well_ordered_probabilities():
    rng = np.random.default_rng(0)
    x = np.r_[rng.uniform(-3.0, -0.5, 100), rng.uniform(0.5, 3.0, 100)]
    y = (x > 0).astype(float)
    w, b = cf.fit_logistic(x[:, None], y)
    assert np.isfinite(w).all() and np.isfinite(b), "the penalty keeps a separable fit finite"
    grid = np.linspace(-3, 3, 61)
    p = _sigmoid(grid * w[0] + b)
    assert np.all(np.diff(p) > 0), "more of the feature, more confidence"
    p_data = _sigmoid(x * w[0] + b)
    assert p_data[y == 1].min() > p_data[y == 0].max()
    assert np.mean(p_data[y == 1] > 0.9) > 0.8 and np.mean(p_data[y == 0] < 0.1) > 0.8
    assert cf.expected_calibration_error(p_data, y) < 0.15


def test_a_known_logistic_model_is_recovered_and_calibrated():
    rng = np.random.default_rng(1)
    n = 20000
    x = rng.normal(size=(n, 3)) * [1.0, 2.0, 0.5] + [0.0, 1.0, -1.0]
    w_true, b_true = np.array([1.2, -0.8, 2.0]), 0.4
    y = (rng.random(n) < _sigmoid(x @ w_true + b_true)).astype(float)
    records = [{"confidence_features": dict(zip(("score_margin", "critic_score", "mask_score"), row, strict=True)),
                "first_success": 1 if t else None} for row, t in zip(x.tolist(), y, strict=True)]
    cal = cf.fit_calibrator(records, names=("score_margin", "critic_score", "mask_score"), l2=0.0)
    w, b = cal.raw_coefficients()
    assert w == pytest.approx(w_true, abs=0.1) and b == pytest.approx(b_true, abs=0.1)
    # on fresh draws of the same model its confidences are calibrated
    x2 = rng.normal(size=(n, 3)) * [1.0, 2.0, 0.5] + [0.0, 1.0, -1.0]
    y2 = (rng.random(n) < _sigmoid(x2 @ w_true + b_true)).astype(float)
    p = cal.probabilities(x2)
    assert cf.expected_calibration_error(p, y2) < 0.02
    assert cf.brier_score(p, y2) == pytest.approx(np.mean((_sigmoid(x2 @ w_true + b_true) - y2) ** 2), abs=0.003)
    assert cal.fit["n"] == n and cal.fit["successes"] == int(y.sum())


def test_cross_validation_penalizes_noise_and_spares_a_real_signal():
    rng = np.random.default_rng(3)

    def records(n, signal):
        x = rng.normal(size=(n, len(cf.FEATURES)))
        z = 3.0 * x[:, 0] - 2.0 * x[:, 1] if signal else np.zeros(n)
        y = rng.random(n) < _sigmoid(z)
        return [{"confidence_features": dict(zip(cf.FEATURES, row, strict=True)), "first_success": 1 if t else None}
                for row, t in zip(x.tolist(), y, strict=True)]
    strong, losses = cf.choose_l2(records(2000, True))
    assert strong <= 1.0 and set(losses) == set(cf.L2_GRID)
    noise, _ = cf.choose_l2(records(60, False))
    assert noise >= 30.0, "eight features of noise on 60 answers: shrink them"
    cal = cf.fit_calibrator(records(60, False), l2=None)
    assert cal.l2 == noise and cal.fit["l2_chosen_by"]["folds"] == cf.FOLDS
    assert max(map(abs, cal.coefficients)) < 0.3


def test_calibration_error_and_brier_follow_their_definitions():
    p = np.array([0.05, 0.15, 0.15, 0.95, 0.95, 0.95, 0.95, 1.0])
    y = np.array([0, 0, 1, 1, 1, 1, 0, 1])
    rows = cf.reliability(p, y)
    assert [r["n"] for r in rows] == [1, 2, 0, 0, 0, 0, 0, 0, 0, 5]      # 1.0 falls in the last bin
    assert rows[9]["confidence"] == pytest.approx(0.96) and rows[9]["accuracy"] == pytest.approx(0.8)
    assert rows[2]["confidence"] is None
    expected = (1 * 0.05 + 2 * abs(0.5 - 0.15) + 5 * abs(0.8 - 0.96)) / 8
    assert cf.expected_calibration_error(p, y) == pytest.approx(expected)
    assert cf.brier_score(p, y) == pytest.approx(np.mean((p - y) ** 2))
    report = cf.calibration_report(p, y)
    assert report["words"]["likely right"] == {"n": 5, "success": pytest.approx(0.8)}
    assert report["words"]["check the next hypotheses"] == {"n": 3, "success": pytest.approx(1 / 3)}


def test_the_panels_words():
    assert cf.confidence_words(0.5) == cf.confidence_words(0.93) == "likely right"
    assert cf.confidence_words(0.49) == cf.confidence_words(0.0) == "check the next hypotheses"
    assert cf.confidence_words(None) is None


def _hyp(parts, motion, score, render=None, prior=0.0, critic=None):
    h = Hypothesis(np.asarray(parts, bool), motion, CameraPose(0, 0, 0, 40, 2), score, render, prior)
    if critic is not None:
        h.extra["critic"] = critic
    return h


def test_features_come_from_the_ranked_hypotheses_and_the_networks_answer():
    door = MotionParams(REVOLUTE, [0, 0, 1], [0.3, -0.2, 0.0], 1.0)
    slide = MotionParams(PRISMATIC, [0, -1, 0], [0, 0, 0], 0.2)
    net_parts = np.array([False, True, False])
    hyps = [_hyp([False, False, True], slide, 12.0, render=0.9, prior=1.5, critic=5.0),
            _hyp([False, True, False], door, 9.5, render=0.8, prior=0.2, critic=6.0),
            _hyp([False, True, False], door, 7.0, render=0.7, prior=0.3, critic=2.0)]
    f = cf.answer_features(hyps, net_parts, REVOLUTE, 0.8, [0.1, 0.7, 0.4])
    assert tuple(f) == cf.FEATURES
    assert f["score_margin"] == pytest.approx(2.5)
    assert f["critic_score"] == 5.0 and f["critic_margin"] == pytest.approx(-1.0)
    assert f["mask_score"] == 0.9 and f["prior"] == 1.5
    assert f["type_probability"] == pytest.approx(0.2), "the network's probability of the answer's type"
    assert f["part_probability"] == pytest.approx(0.4) and f["same_parts"] == 0.0
    f = cf.answer_features(hyps[1:], net_parts, REVOLUTE, 0.8, [0.1, 0.7, 0.4])
    assert f["type_probability"] == pytest.approx(0.8) and f["same_parts"] == 1.0
    # no critic, no render-and-compare (snapping alone): those features are missing, no confidence
    f = cf.answer_features([_hyp(net_parts, door, -0.1, prior=0.1)], net_parts, REVOLUTE, 0.8, [0.1, 0.7, 0.4])
    assert f["critic_score"] is None and f["mask_score"] is None and f["score_margin"] == cf.MARGIN_CAP
    cal = cf.Calibrator(cf.FEATURES, (0.0,) * 8, (1.0,) * 8, (0.1,) * 8, 0.0)
    assert cal.probability(f) is None
    assert cf.answer_features([], net_parts, REVOLUTE, 0.8, [0.1, 0.7, 0.4]) is None


def test_the_calibration_file_reads_back_and_a_bad_one_is_one_error(tmp_path):
    cal = cf.Calibrator(("critic_score", "same_parts"), (1.0, 0.5), (2.0, 0.5), (0.7, -0.3), -0.2,
                        fit={"set": "synthetic", "n": 3})
    path = tmp_path / "c.json"
    path.write_text(json.dumps(cal.to_dict()))
    back = cf.Calibrator.load(path)
    assert back == cal and back.fit == {"set": "synthetic", "n": 3}
    f = {"critic_score": 3.0, "same_parts": 1.0, "mask_score": None}
    assert back.probability(f) == pytest.approx(_sigmoid(0.7 * 1.0 - 0.3 * 1.0 - 0.2))
    assert back.probability({"critic_score": 3.0}) is None
    with pytest.raises(WeightsError, match="no confidence calibration"):
        cf.Calibrator.load(tmp_path / "none.json")
    (tmp_path / "x.json").write_text(json.dumps({**cal.to_dict(), "features": ["no_such", "same_parts"]}))
    with pytest.raises(WeightsError, match="unknown features no_such"):
        cf.Calibrator.load(tmp_path / "x.json")
    (tmp_path / "y.json").write_text("{}")
    with pytest.raises(WeightsError, match="not a CA2T confidence calibration"):
        cf.Calibrator.load(tmp_path / "y.json")


def test_ca2t_calibrate_fits_the_per_sample_lines(tmp_path, capsys):
    rng = np.random.default_rng(2)
    lines = []
    for k in range(300):
        margin = float(rng.normal(1.0, 2.0))
        right = rng.random() < _sigmoid(1.5 * margin - 1.0)
        f = {name: float(rng.normal()) for name in cf.FEATURES}
        f["score_margin"] = margin
        lines.append({"id": f"s{k}", "first_success": 1 if right else (None if k % 2 else 3),
                      "confidence_features": f, "confidence": None})
    lines.append({"id": "raw", "first_success": 1, "confidence_features": None, "confidence": None})
    src = tmp_path / "val.jsonl"
    src.write_text("".join(json.dumps(line) + "\n" for line in lines))
    out = tmp_path / "w" / "confidence.json"
    out.parent.mkdir()
    assert main(["calibrate", "--per-sample", str(src), "--out", str(out), "--fit-set", "O-split val, 300"]) == 0
    d = json.loads(out.read_text())
    assert d["features"] == list(cf.FEATURES) and d["fit"]["set"] == "O-split val, 300"
    assert d["fit"]["n"] == 300 and d["fit"]["left_out"] == 1
    cal = cf.Calibrator.load(out)
    assert max(cal.coefficients, key=abs) == cal.coefficients[0] > 0, "the margin is what decides"
    assert "ECE" in capsys.readouterr().out
    # the input is never the output
    assert main(["calibrate", "--per-sample", str(src), "--out", str(src)]) == 1
    assert len(src.read_text().splitlines()) == 301
