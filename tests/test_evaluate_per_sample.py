"""``ca2t evaluate``'s failure analysis: ``--per-sample FILE.jsonl`` (one line per sample, the first
answer's failure reason) and the photo oracles ``--oracle box`` / ``--oracle object`` (the photo
greyed outside the true object box / mask)."""
import json
import shutil

import numpy as np
import pytest
from PIL import Image

from ca2t_core.data.dataset import RenderedDataset, load_split
from ca2t_core.geometry.motion import PRISMATIC, REVOLUTE, MotionParams
from ca2t_core.model import evaluate as ev
from ca2t_core.model.metrics import failure_reason, is_success
from ca2t_core.model.predictor import Predictor
from ca2t_core.refinement.refine import Hypothesis

from synthetic_data import make_dataset


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny pixel-aligned model with mask heads trained a few steps on the synthetic set."""
    from ca2t_core.cli import main
    root = tmp_path_factory.mktemp("per_sample")
    data = make_dataset(root / "data", n_objects=4, views=4, resolution=32)
    out = root / "m.pt"
    assert main(["train", "--data", str(data), "--out", str(out), "--preset", "tiny", "--max-steps", "2",
                 "--no-progress", "--threads", "1", "--set", "pixel_aligned=true",
                 "--set", "lambda_mask=1.0"]) == 0
    return data, out


def test_failure_reason_is_the_first_condition_that_fails():
    door = MotionParams(REVOLUTE, [0, 0, 1], [0.3, -0.2, 0.0], 1.0)
    parts, other = np.array([False, True]), np.array([True, False])
    assert failure_reason(parts, parts, door, door) is None and is_success(parts, parts, door, door)
    # wrong parts first, whatever else is wrong too
    slide = MotionParams(PRISMATIC, [0, -1, 0], [0, 0, 0], 0.2)
    assert failure_reason(other, parts, slide, door) == "part"
    assert failure_reason(parts, parts, slide, door) == "type"
    tilted = MotionParams(REVOLUTE, [np.sin(0.3), 0, np.cos(0.3)], [0.3, -0.2, 0.0], 1.0)   # 17 deg
    assert failure_reason(parts, parts, tilted, door) == "axis"
    # the opposite direction is another motion
    assert failure_reason(parts, parts, MotionParams(REVOLUTE, [0, 0, -1], [0.3, -0.2, 0], 1.0), door) == "axis"
    shifted = MotionParams(REVOLUTE, [0, 0, 1], [0.3, -0.26, 0.7], 1.0)   # 0.06 off the line, along it is free
    assert failure_reason(parts, parts, shifted, door) == "hinge_line"
    assert failure_reason(parts, parts, MotionParams(REVOLUTE, [0, 0, 1], [0.3, -0.24, 0.7], 1.0), door) is None
    assert not is_success(parts, parts, shifted, door)


def _truths(data_dir):
    """[(moving links (L,) bool, true motion)] of the samples ``--split all`` evaluates, in order."""
    out = []
    for sid in load_split(data_dir, "all", "val"):
        meta = json.loads((data_dir / "samples" / f"{sid}.json").read_text())
        moving = np.array([n in meta["moving_links"] for n in ("base", "link_0", "link_1")])
        out.append((sid, moving, MotionParams.from_dict(meta["motion"]).canonical()))
    return out


def _built_to_fail(k: int, moving, gt: MotionParams):
    """The answers given for the ``k``-th sample and the failure reason and success rank the
    per-sample line must report: a hinge 0.2 off the true line (the truth second), the wrong
    part, the wrong type, an axis 30 degrees off, the truth."""
    perpendicular = np.cross(gt.axis, [1.0, 0.0, 0.0] if abs(gt.axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    perpendicular /= np.linalg.norm(perpendicular)
    other_type = PRISMATIC if gt.type == REVOLUTE else REVOLUTE
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    tilted = c * gt.axis + s * perpendicular
    case = k % 5
    if case == 0 and gt.type == REVOLUTE:
        return [(moving, MotionParams(REVOLUTE, gt.axis, gt.origin + 0.2 * perpendicular, gt.magnitude)),
                (moving, gt)], "hinge_line", 2
    if case == 1:
        return [(~moving, gt)], "part", None
    if case == 2:
        return [(moving, MotionParams(other_type, gt.axis, gt.origin, 0.3))], "type", None
    if case in (0, 3):
        return [(moving, MotionParams(gt.type, tilted, gt.origin, gt.magnitude))], "axis", None
    return [(moving, gt)], None, 1


def test_per_sample_lines_report_the_failure_of_samples_built_to_fail(trained, tmp_path, monkeypatch):
    from ca2t_core.cli import main
    data_dir, ck = trained
    truths = _truths(data_dir)
    expected = []
    calls = []

    def answers(self, image, pp, *args, **kw):
        k = len(calls)
        calls.append(k)
        _sid, moving, gt = truths[k]
        given, reason, rank = _built_to_fail(k, moving, gt)
        expected.append((reason, rank))
        hyps = [Hypothesis(np.asarray(m, bool).copy(), motion, self.pose_of(pp.angles), 0.0) for m, motion in given]
        return pp, hyps[0].moving_parts.copy(), hyps

    monkeypatch.setattr(Predictor, "refine_points", answers)
    lines_file = tmp_path / "out" / "samples.jsonl"
    table_file = tmp_path / "out" / "t.json"
    assert main(["evaluate", "--data", str(data_dir), "--checkpoint", str(ck), "--split", "all", "--json",
                 str(table_file), "--per-sample", str(lines_file), "--no-progress", "--threads", "1"]) == 0
    assert len(calls) == len(truths)
    assert sorted(p.name for p in lines_file.parent.iterdir()) == ["samples.jsonl", "t.json"], "no temporary left"
    lines = [json.loads(line) for line in lines_file.read_text().splitlines()]
    assert len(lines) == len(truths)
    for line, (sid, _moving, gt), (reason, rank) in zip(lines, truths, expected, strict=True):
        assert tuple(line) == ev.PER_SAMPLE_KEYS
        assert {"id", "object", "link", "gt_type", "pred_type", "axis_deg", "origin_line", "rot_err", "part_right",
                "first_success", "failure", "part_mask_iou"} <= set(line)        # the conventions' form
        assert line["rot_err"] >= 0.0
        assert line["id"] == sid and line["gt_type"] == gt.type
        assert line["failure"] == reason, sid
        assert line["first_success"] == rank, sid
        assert line["part_right"] == (reason != "part")
        assert line["part_mask_iou"] is None          # the synthetic set has no label masks
        if reason == "hinge_line":
            assert line["origin_line"] == pytest.approx(0.2, abs=1e-3) and line["axis_deg"] < 1e-3
        if reason == "axis":
            assert line["axis_deg"] == pytest.approx(30.0, abs=0.01)
        if reason == "type":
            assert line["pred_type"] != line["gt_type"] and line["origin_line"] is None
    reasons = {r for r, _ in expected}
    assert {"hinge_line", "part", "type", "axis", None} <= reasons, "every reason is built at least once"
    row = json.loads(table_file.read_text())["ca2t"]
    assert row["success"] == pytest.approx(np.mean([line["failure"] is None for line in lines]))
    assert row["success_top3"] == pytest.approx(np.mean([line["first_success"] is not None for line in lines]))


def _with_label_masks(data_dir, tmp_path):
    """A copy of the synthetic set with an L-shaped object in every label mask (32 px): rows 8-23
    of columns 10-13 and rows 20-23 of columns 10-19 (the moving part: columns 10-11)."""
    data = tmp_path / "data"
    shutil.copytree(data_dir, data, ignore=shutil.ignore_patterns("cache"))
    labels = np.zeros((32, 32), np.uint8)
    labels[8:24, 10:14] = 1
    labels[20:24, 10:20] = 1
    labels[8:24, 10:12] = 2
    for sid in load_split(data, "all", "val"):
        Image.fromarray(labels).save(data / "samples" / f"{sid}_mask.png")
    return data, labels


def test_the_box_and_object_oracles_grey_the_photo_outside_the_object(trained, tmp_path, monkeypatch):
    from ca2t_core.data.dataset import load_image
    from ca2t_core.errors import InputError
    data_dir, ck = trained
    data_root, labels = _with_label_masks(data_dir, tmp_path)
    ids = load_split(data_root, "all", "val")[:3]
    # one sample names its own box (pixels, x0 y0 x1 y1): that one wins over the mask's for --oracle box
    meta_file = data_root / "samples" / f"{ids[1]}.json"
    meta = json.loads(meta_file.read_text())
    meta["object_box"] = [2, 4, 12, 20]
    meta_file.write_text(json.dumps(meta))
    predictor = Predictor(ck, refine="raw")
    data = RenderedDataset(data_root, predictor.config, ids, images=False)
    seen = []
    real = predictor.predict_points_batch

    def spy(images, *rest, **kw):
        seen.extend(np.asarray(im) for im in images)
        return real(images, *rest, **kw)
    monkeypatch.setattr(predictor, "predict_points_batch", spy)
    # each box grown by the margin `ca2t transfer --box` keeps (2 px at these sizes)
    mask_box = np.zeros((32, 32), bool)
    mask_box[6:26, 8:22] = True
    own_box = np.zeros((32, 32), bool)
    own_box[2:22, 0:14] = True
    by_oracle = {}
    for oracle, keeps in (("box", [mask_box, own_box, mask_box]), ("object", [labels > 0] * 3)):
        seen.clear()
        table, _ = ev.evaluate(data, predictor, progress=False, oracles=(oracle,))
        assert table["ca2t"]["n"] == 3 and len(seen) == 3
        for sid, image, keep in zip(ids, seen, keeps, strict=True):
            photo = load_image(data_root / "samples" / f"{sid}.png", predictor.config.resolution)
            assert (image[~keep] == ev.GREY).all(), (oracle, sid)
            assert np.array_equal(image[keep], photo[keep]), (oracle, sid)
            assert (photo[~keep] != ev.GREY).any(), "the photo is not grey there to begin with"
        by_oracle[oracle] = list(seen)
    # the box keeps the corner the L leaves out; the object mask greys it
    corner = (slice(8, 12), slice(16, 20))
    assert not (by_oracle["box"][0][corner] == ev.GREY).all()
    assert (by_oracle["object"][0][corner] == ev.GREY).all()
    # refinement and the critic see the greyed photo too
    got = []
    real_refine = predictor.refine_points

    def refine_spy(image, *args, **kw):
        got.append(np.asarray(image))
        return real_refine(image, *args, **kw)
    monkeypatch.setattr(predictor, "refine_points", refine_spy)
    lines = []
    ev.evaluate(data, predictor, progress=False, refine="full", oracles=("object",), per_sample=lines)
    assert len(got) == 3 and all((g[~(labels > 0)] == ev.GREY).all() for g in got)
    # with label masks each line carries its sample's moving-part mask IoU
    assert all(0.0 <= line["part_mask_iou"] <= 1.0 for line in lines)
    # no mask file: the error names it
    (data_root / "samples" / f"{ids[0]}_mask.png").unlink()
    with pytest.raises(InputError, match=f"{ids[0]}_mask.png"):
        ev.evaluate(data, predictor, progress=False, oracles=("object",))


def test_the_cli_takes_the_photo_oracles(trained, tmp_path):
    from ca2t_core.cli import main
    data_dir, ck = trained
    data_root, _ = _with_label_masks(data_dir, tmp_path)
    out = tmp_path / "o.json"
    assert main(["evaluate", "--data", str(data_root), "--checkpoint", str(ck), "--split", "all", "--json",
                 str(out), "--max-samples", "2", "--no-progress", "--threads", "1", "--no-refine",
                 "--oracle", "box", "--oracle", "object"]) == 0
    table = json.loads(out.read_text())
    assert table["settings"]["oracle"] == ["box", "object"] and table["ca2t"]["n"] == 2
    assert 0.0 <= table["ca2t"]["part_mask_iou"] <= 1.0


def test_per_sample_lines_carry_the_confidence_features_and_evaluate_reports_the_calibration(
        trained, tmp_path, monkeypatch, capsys):
    """Each line has the first answer's confidence features (what `ca2t calibrate` fits on) and,
    with a calibration given, its confidence; the table's calibration error and Brier score are
    those of the lines' confidences against success@1."""
    from ca2t_core.cli import main
    from ca2t_core.refinement import confidence as cf
    data_dir, ck = trained
    truths = _truths(data_dir)
    calls = []

    def answers(self, image, pp, *args, **kw):
        k = len(calls)
        calls.append(k)
        _sid, moving, gt = truths[k]
        given, _reason, _rank = _built_to_fail(k, moving, gt)
        given = given + [(moving, gt)]
        hyps = [Hypothesis(np.asarray(m, bool).copy(), motion, self.pose_of(pp.angles), 5.0 - j - 0.3 * k,
                           render_score=0.9 - 0.1 * j, prior=0.2 * j) for j, (m, motion) in enumerate(given)]
        for j, h in enumerate(hyps):
            h.extra["critic"] = 3.0 - j + 0.5 * (k % 3)
        return pp, hyps[0].moving_parts.copy(), hyps

    monkeypatch.setattr(Predictor, "refine_points", answers)
    cal = cf.Calibrator(("critic_score", "score_margin", "same_parts"), (3.0, 1.0, 0.5), (1.0, 0.5, 0.5),
                        (0.8, -0.4, 1.1), -0.3)
    cal_file = tmp_path / "confidence.json"
    cal_file.write_text(json.dumps(cal.to_dict()))
    lines_file, table_file = tmp_path / "s.jsonl", tmp_path / "t.json"
    assert main(["evaluate", "--data", str(data_dir), "--checkpoint", str(ck), "--split", "all", "--json",
                 str(table_file), "--per-sample", str(lines_file), "--no-progress", "--threads", "1",
                 "--confidence", str(cal_file)]) == 0
    printed = capsys.readouterr().out
    lines = [json.loads(line) for line in lines_file.read_text().splitlines()]
    assert len(lines) == len(truths)
    for k, line in enumerate(lines):
        f = line["confidence_features"]
        assert tuple(f) == cf.FEATURES
        assert f["critic_score"] == pytest.approx(3.0 + 0.5 * (k % 3)) and f["mask_score"] == pytest.approx(0.9)
        assert f["score_margin"] == pytest.approx(1.0) and f["critic_margin"] == pytest.approx(1.0)
        assert line["confidence"] == pytest.approx(cal.probability(f), abs=1e-4)
    p = [line["confidence"] for line in lines]
    y = [float(line["first_success"] == 1) for line in lines]
    assert len(set(y)) == 2, "right and wrong answers both"
    table = json.loads(table_file.read_text())
    row = table["ca2t"]
    assert row["confidence_ece"] == pytest.approx(cf.expected_calibration_error(p, y), abs=1e-3)
    assert row["confidence_brier"] == pytest.approx(cf.brier_score(p, y), abs=1e-3)
    assert row["confidence_report"]["n"] == len(lines)
    assert sum(w["n"] for w in row["confidence_report"]["words"].values()) == len(lines)
    assert table["settings"]["confidence"] == str(cal_file)
    assert f"ECE {row['confidence_ece']:.3f}" in printed and "'likely right'" in printed
    # without a calibration (none asked, or a checkpoint other than the shipped one): the
    # features still, no confidence, no calibration figures
    for extra in (["--confidence", "none"], []):
        calls.clear()
        assert main(["evaluate", "--data", str(data_dir), "--checkpoint", str(ck), "--split", "all", "--json",
                     str(table_file), "--per-sample", str(lines_file), "--no-progress", "--threads", "1"] + extra) == 0
        lines = [json.loads(line) for line in lines_file.read_text().splitlines()]
        assert all(line["confidence"] is None and line["confidence_features"] for line in lines)
        row = json.loads(table_file.read_text())["ca2t"]
        assert row["confidence_ece"] is None and row["confidence_brier"] is None
    assert "ECE" not in capsys.readouterr().out


def test_each_line_names_the_moving_part_mask_refinement_scored_against_and_its_iou(trained, tmp_path):
    """With the label masks given (``--oracle masks``), the mask refinement scores against is the
    truth itself: IoU 1 against it, source "given"; without them it is the model's (or none, where
    the model's was not sure enough), and the table's mean is over the lines that kept one."""
    data_dir, ck = trained
    data_root, _ = _with_label_masks(data_dir, tmp_path)
    ids = load_split(data_root, "all", "val")[:3]
    predictor = Predictor(ck, critic=False, mask_estimator=False)
    data = RenderedDataset(data_root, predictor.config, ids, images=False)
    lines = []
    table, _ = ev.evaluate(data, predictor, progress=False, refine="full", label_masks=True, per_sample=lines)
    assert [line["part_mask_source"] for line in lines] == ["given"] * 3
    assert all(line["scored_part_mask_iou"] == pytest.approx(1.0) for line in lines)
    assert table["ca2t"]["scored_part_mask_iou"] == pytest.approx(1.0) and table["ca2t"]["scored_part_masks"] == 3
    lines = []
    table, _ = ev.evaluate(data, predictor, progress=False, refine="full", per_sample=lines)
    for line in lines:
        assert line["part_mask_source"] in ("model", None)
        assert (line["scored_part_mask_iou"] is None) == (line["part_mask_source"] is None)
    kept = [line["scored_part_mask_iou"] for line in lines if line["scored_part_mask_iou"] is not None]
    assert table["ca2t"]["scored_part_masks"] == len(kept)
