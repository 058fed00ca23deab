"""The Predictor: mesh + image in, pose / moving part / motion in the caller's frame out."""
import json

import numpy as np
import pytest
import torch
from PIL import Image

from ca2t_core.cli import main
from ca2t_core.errors import InputError, WeightsError
from ca2t_core.model.predictor import Predictor
from ca2t_core.model.train import export_weights

from synthetic_data import make_dataset

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    d = tmp_path_factory.mktemp("pred")
    data = make_dataset(d / "data", n_objects=4, views=4, resolution=32)
    out = d / "ca2t.pt"
    assert main(["train", "--data", str(data), "--out", str(out), "--preset", "tiny", "--epochs", "2",
                 "--no-progress", "--cache-dir", str(d / "cache")]) == 0
    export_weights(out, d / "w.pt")
    return d / "w.pt"


def box(lo, hi):
    """(8, 3) vertices and (12, 3) faces of an axis-aligned box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def cabinet():
    parts = [box([-0.5, -0.3, -0.5], [0.5, 0.3, 0.5]), box([-0.45, -0.34, 0.0], [0.0, -0.3, 0.45]),
             box([0.05, -0.34, -0.45], [0.45, -0.3, -0.05])]
    v, f, off = [], [], 0
    for pv, pf in parts:
        v.append(pv)
        f.append(pf + off)
        off += len(pv)
    return np.concatenate(v), np.concatenate(f)


@pytest.fixture(scope="module")
def image():
    return np.random.default_rng(0).integers(0, 255, (90, 120, 3), dtype=np.uint8)


def test_missing_weights_say_what_to_do(tmp_path):
    with pytest.raises(WeightsError, match="ca2t train"):
        Predictor(tmp_path / "none.pt")


def steer(predictor, rule):
    """Make ``predictor``'s network say ``rule(query_points, query_labels)`` (Q,) for P(movable)
    of its query points (everything else, pose and motion, stays the network's): the branches of
    the part decision run with probabilities the test chose."""
    real = predictor.predict_points
    seen = []

    def steered(image, shape_points, shape_labels, query_points, query_labels):
        pp = real(image, shape_points, shape_labels, query_points, query_labels)
        pp.point_probabilities = np.asarray(rule(np.asarray(query_points), np.asarray(query_labels)), float)
        seen.append((np.asarray(query_points), np.asarray(query_labels)))
        return pp

    predictor.predict_points = steered
    return seen


def test_predict_parts_pose_and_transfer_json(weights, image):
    p = Predictor(weights)
    v, f = cabinet()
    pred = p.predict(image, v, f)
    assert pred.face_parts.shape == (len(f),) and set(pred.face_parts.tolist()) == {0, 1, 2}
    assert pred.part_probabilities.shape == pred.part_movable_share.shape == pred.moving_parts.shape == (3,)
    assert pred.moving_parts.any()
    assert np.all((pred.part_probabilities >= 0) & (pred.part_probabilities <= 1))
    assert pred.motion.magnitude >= 0
    assert -90 <= pred.pose.elevation <= 90
    d = json.loads(json.dumps(pred.to_dict()))
    assert set(d) >= {"motion", "motion_normalized", "pose", "parts"}
    faces = sorted(i for part in d["parts"] for i in part["faces"])
    assert faces == list(range(len(f)))                     # every face in exactly one part
    assert [part["moving"] for part in d["parts"]] == pred.moving_parts.tolist()
    assert set(d["motion"]) == {"type", "axis", "origin", "magnitude"}


@pytest.mark.parametrize("threshold, moving", [(0.5, [False, True, False]), (0.4, [False, True, True])])
def test_a_part_moves_when_more_than_threshold_of_its_points_are_movable(weights, image, threshold, moving):
    """The paper's rule on probabilities the test chose (the network alone, no refinement): the
    body's points all static, the door's all movable, the drawer's exactly half: at 0.5 "more
    than half" leaves the drawer, at 0.4 it moves too."""
    p = Predictor(weights, threshold=threshold, refine="raw", points_per_part=10)
    v, f = cabinet()
    # part 0 (the body, the largest component) 0.2; part 1 0.9; part 2 alternately 0.9 and 0.1
    seen = steer(p, lambda q, labels: np.select(
        [labels == 0, labels == 1, np.arange(len(labels)) % 2 == 0], [0.2, 0.9, 0.9], 0.1))
    pred = p.predict(image, v, f)
    assert len(seen) == 1 and np.array_equal(seen[0][1], np.repeat([0, 1, 2], 10))  # 10 points per part
    np.testing.assert_allclose(pred.part_movable_share, [0.0, 1.0, 0.5])
    np.testing.assert_allclose(pred.part_probabilities, [0.2, 0.9, 0.5])
    assert pred.moving_parts.tolist() == moving
    assert np.array_equal(pred.moving_faces(), np.isin(pred.face_parts, np.flatnonzero(moving)))
    assert [part["moving"] for part in pred.to_dict()["parts"]] == moving


def test_motion_comes_back_in_the_callers_frame(weights, image):
    p = Predictor(weights)
    v, f = cabinet()
    a = p.predict(image, v, f, seed=3)
    scale, offset = 2.5, np.array([1.0, -4.0, 7.0])
    b = p.predict(image, v * scale + offset, f, seed=3)
    # the network sees the same normalized object either way
    assert np.allclose(a.motion_normalized.axis, b.motion_normalized.axis, atol=1e-4)
    assert np.allclose(a.motion_normalized.origin, b.motion_normalized.origin, atol=1e-4)
    assert np.array_equal(a.moving_parts, b.moving_parts)
    # and the caller's motion follows the caller's frame
    # (the origin may be any point of the axis line: canonical() picks the one nearest the
    # frame's origin, which differs between the two frames)
    expected = a.motion.origin * scale + offset
    off_line = np.cross(b.motion.origin - expected, b.motion.axis)
    assert np.linalg.norm(off_line) < 1e-3
    assert np.allclose(b.motion.axis, a.motion.axis, atol=1e-6)
    unit = scale if a.motion.type == "prismatic" else 1.0
    assert b.motion.magnitude == pytest.approx(a.motion.magnitude * unit, rel=1e-3)
    moved = b.normalization.invert(b.normalization.apply(v * scale + offset))
    assert np.allclose(moved, v * scale + offset)


def test_no_part_passing_falls_back_to_the_most_probable(weights, image):
    p = Predictor(weights, threshold=1.0, refine="raw")  # "more than 100%" never passes; the network alone
    v, f = cabinet()
    pred = p.predict(image, v, f)
    assert pred.moving_parts.sum() == 1
    assert pred.moving_parts[np.argmax(pred.part_probabilities)]


def test_single_piece_mesh_is_split_per_face(weights, image):
    """One candidate part: each face's centroid is classified and the movable faces become the
    moving part (face_parts 1), the rest the static one (0). Steered: the faces on the +X side."""
    p = Predictor(weights, refine="raw")
    v, f = box([-0.5, -0.3, -0.5], [0.5, 0.3, 0.5])
    seen = steer(p, lambda q, labels: np.where(q[:, 0] > 0, 0.9, 0.1))
    pred = p.predict(image, v, f)
    plus_x = v[f].mean(1)[:, 0] > 0                  # the box is centred: +X here is +X normalized
    assert 0 < plus_x.sum() < len(f)
    assert len(seen) == 1 and len(seen[0][0]) == len(f)   # one query point per face
    np.testing.assert_allclose(seen[0][0], pred.normalization.apply(v)[f].mean(1))  # its centroid
    assert np.array_equal(pred.face_parts, plus_x.astype(int))
    assert pred.moving_parts.tolist() == [False, True]
    assert np.array_equal(pred.moving_faces(), plus_x)
    np.testing.assert_allclose(pred.part_probabilities, [0.1, 0.9])
    np.testing.assert_allclose(pred.part_movable_share, [0.0, 1.0])
    parts = pred.to_dict()["parts"]
    assert parts[1]["faces"] == np.flatnonzero(plus_x).tolist() and parts[1]["moving"]


def test_single_piece_mesh_with_no_face_passing_moves_as_a_whole(weights, image):
    """README: "when no face passes there, the whole mesh is marked moving"."""
    p = Predictor(weights, refine="raw")
    v, f = box([-0.5, -0.3, -0.5], [0.5, 0.3, 0.5])
    steer(p, lambda q, labels: np.full(len(q), 0.3))
    pred = p.predict(image, v, f)
    assert pred.moving_parts.tolist() == [True] and not pred.face_parts.any()
    np.testing.assert_allclose(pred.part_probabilities, [0.3])
    assert pred.moving_faces().all()


def test_given_face_parts_and_image_path(weights, image, tmp_path):
    p = Predictor(weights)
    v, f = cabinet()
    labels = np.repeat([10, 20, 30], 12)            # any integer ids, renumbered 0..P-1
    a = p.predict(image, v, f, face_parts=labels)
    assert np.array_equal(a.face_parts, np.repeat([0, 1, 2], 12))
    path = tmp_path / "photo.png"
    Image.fromarray(image).save(path)
    b = p.predict(str(path), v, f, face_parts=labels)
    assert np.allclose(a.part_probabilities, b.part_probabilities)


def test_bad_input_raises_input_errors(weights, image, tmp_path):
    p = Predictor(weights)
    v, f = cabinet()
    with pytest.raises(InputError, match="faces"):
        p.predict(image, v, f + 100)
    with pytest.raises(InputError, match="faces"):
        p.predict(image, v, np.zeros((0, 3), int))
    with pytest.raises(InputError, match="image"):
        p.predict(np.zeros((10, 10)), v, f)
    with pytest.raises(InputError, match="face_parts"):
        p.predict(image, v, f, face_parts=np.zeros(3, int))
    (tmp_path / "bad.png").write_text("not an image")
    with pytest.raises(InputError, match="image"):
        p.predict(str(tmp_path / "bad.png"), v, f)
    with pytest.raises(InputError, match="non-finite"):
        p.predict(image, np.full_like(v, np.nan), f)


def test_the_answer_carries_the_confidence_of_the_calibration_given(weights, image, tmp_path):
    """``Prediction.confidence`` is the calibration's probability of the first answer's features
    (no ground truth involved), in [0, 1], and the prediction JSON carries it; none without a
    calibration (the shipped one belongs to the shipped network) or with refinement off."""
    from ca2t_core.refinement.confidence import FEATURES, Calibrator
    cal = Calibrator(("type_probability", "same_parts", "prior"), (0.5, 0.5, 1.0), (0.2, 0.5, 1.0),
                     (1.0, 0.5, -0.7), 0.1)
    path = tmp_path / "confidence.json"
    path.write_text(json.dumps(cal.to_dict()))
    v, f = cabinet()
    pred = Predictor(weights, critic=False, confidence=path).predict(image, v, f)
    assert tuple(pred.confidence_features) == FEATURES
    assert 0.0 <= pred.confidence <= 1.0
    assert pred.confidence == pytest.approx(cal.probability(pred.confidence_features))
    assert json.loads(json.dumps(pred.to_dict()))["confidence"] == pytest.approx(pred.confidence)
    assert Predictor(weights, critic=False).predict(image, v, f).confidence is None
    raw = Predictor(weights, critic=False, confidence=path, refine="raw").predict(image, v, f)
    assert raw.confidence is None and raw.to_dict()["confidence"] is None
    with pytest.raises(WeightsError, match="no confidence calibration"):
        Predictor(weights, critic=False, confidence=tmp_path / "none.json").predict(image, v, f)


def test_the_shipped_calibration_goes_with_the_shipped_network_and_critic(weights):
    from ca2t_core.refinement.confidence import DEFAULT_CONFIDENCE, FEATURES, Calibrator
    assert DEFAULT_CONFIDENCE.is_file(), "ca2t_core/weights/confidence.json ships"
    shipped = Calibrator.load()
    assert shipped.features == FEATURES and shipped.fit["n"] >= 50
    assert Predictor().calibrator == shipped
    assert Predictor(critic=False).calibrator is None          # fitted with the critic's scores
    assert Predictor(weights).calibrator is None               # another network: not its calibration
    assert Predictor(weights, confidence=DEFAULT_CONFIDENCE).calibrator == shipped   # unless asked
