"""The prediction JSON has one codec (``ca2t_core.formats.prediction_json``): what the Predictor
returns, what the add-on stores on an object and what ``ca2t transfer --json`` writes are the
same dict, marked with its ``format``; a stored prediction from before the field is still read,
one of another kind or a newer version is refused with the reason. The refinement settings a
prediction ran with travel in it (``refine_settings``) and read back to the same settings, and
so does the answer's ``confidence`` (null without one; absent in older files, read as none)."""
import json

import numpy as np
import pytest

from ca2t_core.errors import InputError
from ca2t_core.formats import prediction_json as pj
from ca2t_core.geometry.camera import CameraPose
from ca2t_core.geometry.frame import Normalization
from ca2t_core.geometry.motion import REVOLUTE, MotionParams
from ca2t_core.model.predictor import Prediction
from ca2t_core.refinement.joint_candidates import CandidateSettings
from ca2t_core.refinement.refine import DEFAULT_SETTINGS, RefineSettings
from ca2t_core.refinement.snap import SnapSettings


def prediction(refine_settings=DEFAULT_SETTINGS, confidence=None) -> Prediction:
    """Three candidate parts over 7 faces, the middle one moving."""
    motion = MotionParams(REVOLUTE, [0, 0, 1], [0.1, -0.2, 0.0], 1.2)
    return Prediction(pose=CameraPose(20.0, 10.0, 0.0, 40.0, 2.0), motion=motion, motion_normalized=motion,
                      normalization=Normalization((0.0, 0.0, 0.0), 1.0),
                      part_probabilities=np.array([0.1, 0.9, 0.4]), part_movable_share=np.array([0.0, 1.0, 0.3]),
                      moving_parts=np.array([False, True, False]), face_parts=np.array([0, 0, 1, 2, 1, 0, 2]),
                      refine_settings=refine_settings, confidence=confidence)


def test_the_predictors_dict_is_marked_with_its_format_and_its_settings():
    d = json.loads(json.dumps(prediction().to_dict()))
    assert d["format"] == pj.FORMAT == "ca2t-prediction/1"
    assert [p["faces"] for p in d["parts"]] == [[0, 1, 5], [2, 4], [3, 6]]
    assert d["refine_settings"] == DEFAULT_SETTINGS.to_dict()
    assert prediction(refine_settings=None).to_dict()["refine_settings"] is None  # the network alone


def test_stored_text_unpacks_to_the_same_dict_as_the_file_holds():
    d = json.loads(json.dumps(prediction().to_dict()))
    text = pj.pack(d)
    assert '"faces"' not in text and "face_parts" in text
    assert pj.unpack(text) == d
    split = np.array([False, True, False])
    assert pj.packed(prediction(), np.array([0, 0, 1, 2, 1, 0, 2]), split) == pj.pack(
        {**d, "parts": [{**p, "split": bool(s)} for p, s in zip(d["parts"], split, strict=True)]})


def test_a_prediction_stored_before_the_format_field_is_still_read():
    d = json.loads(json.dumps(prediction().to_dict()))
    del d["format"], d["refine_settings"], d["confidence"]
    old = pj.unpack(pj.pack(d))
    assert [p["faces"] for p in old["parts"]] == [[0, 1, 5], [2, 4], [3, 6]]
    assert "format" not in old
    assert pj.confidence_of(old) is None, "a file from before the confidence reads as none"


@pytest.mark.parametrize("confidence", [0.734, 0.0, None])
def test_the_confidence_travels_through_the_file_and_the_stored_text(confidence):
    d = json.loads(pj.dumps(prediction(confidence=confidence).to_dict()))
    assert "confidence" in d and d["confidence"] == confidence
    assert pj.confidence_of(pj.check(d)) == confidence
    assert pj.confidence_of(pj.unpack(pj.pack(d))) == confidence
    stored = pj.packed(prediction(confidence=confidence), np.array([0, 0, 1, 2, 1, 0, 2]), np.zeros(3, bool))
    assert pj.confidence_of(pj.unpack(stored)) == confidence


@pytest.mark.parametrize("fmt, reason", [("ca2t-prediction/2", "newer than this version reads"),
                                         ("something-else/1", "not a CA2T prediction")])
def test_another_format_is_refused_with_the_reason(fmt, reason):
    d = {**json.loads(json.dumps(prediction().to_dict())), "format": fmt}
    with pytest.raises(InputError, match=reason):
        pj.unpack(pj.pack(d))
    with pytest.raises(InputError, match=reason):
        pj.check(d)
    with pytest.raises(InputError, match="not a CA2T prediction"):
        pj.check([1, 2])


def test_refine_settings_read_back_from_the_json_as_they_were():
    s = RefineSettings(joints_per_part=12, snap=SnapSettings(tolerance_deg=20.0),
                       candidates=CandidateSettings(penetration_fractions=(0.5, 1.0), grid_cells=20))
    back = RefineSettings.from_dict(json.loads(json.dumps(s.to_dict())))
    assert back == s and back != DEFAULT_SETTINGS
    with pytest.raises(ValueError, match="unknown refine settings: no_such"):
        RefineSettings.from_dict({"no_such": 1})
