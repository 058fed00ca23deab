"""Every tuning value of refinement is reachable from ``RefineSettings``: the snapping costs and
tolerance (``snap``) and the joint candidates' limits (``candidates``) change what ``refine``
and ``joint_candidates`` do when they are changed there."""
import numpy as np
from test_snap_and_verify import LEFT_HINGE, cabinet_points

from ca2t_core.geometry.camera import CameraPose
from ca2t_core.geometry.motion import REVOLUTE, MotionParams, rotation_matrix
from ca2t_core.refinement.joint_candidates import CandidateSettings, joint_candidates
from ca2t_core.refinement.refine import RefineSettings, refine
from ca2t_core.refinement.snap import SnapSettings


def _snap_answer(settings):
    points, labels = cabinet_points(3000)
    true = MotionParams(REVOLUTE, [0, 0, -1], [LEFT_HINGE, -0.31, 0.0], np.radians(70)).canonical()
    tilted = rotation_matrix([1, 0, 0], np.radians(30)) @ true.axis    # 30 degrees off the hinge
    pred = MotionParams(REVOLUTE, tilted, true.origin, np.radians(62)).canonical()
    moving = np.array([False, True, False])
    return refine(points, labels, np.array([0.1, 0.9, 0.2]), moving, pred, 0.9,
                  CameraPose(0.0, 10.0, 0.0, 40.0, 2.0), mode="snap", settings=settings)[0]


def test_the_snap_tolerance_of_the_settings_decides_whether_a_tilted_axis_snaps():
    assert _snap_answer(RefineSettings()).source.startswith("snap:")      # 30 < 35 degrees
    assert _snap_answer(RefineSettings(snap=SnapSettings(tolerance_deg=20.0))).source == "network"


def test_the_penetration_limit_of_the_settings_decides_what_is_blocked():
    points, labels = cabinet_points(3000)
    door, body = points[labels == 1], points[labels != 1]
    assert any(c.blocked for c in joint_candidates(door, body))          # an inward swing
    loose = joint_candidates(door, body, settings=CandidateSettings(penetration_limit=1.0,
                                                                    slide_penetration_limit=1.0))
    assert not any(c.blocked for c in loose)


def test_the_estimators_masks_have_tuning_values_of_their_own():
    from ca2t_core.refinement.refine import ByMasks
    unset = ByMasks(silhouette=1.0, model=2.0, given=3.0)
    assert unset.of("estimator") == 2.0           # until chosen, the model's value
    assert ByMasks(1.0, 2.0, 3.0, estimator=4.0).of("estimator") == 4.0
    chosen = RefineSettings(prior_weight=ByMasks(0.03, 0.03, 0.005, estimator=0.01))
    assert RefineSettings.from_dict(chosen.to_dict()) == chosen
    try:
        unset.of("other")
    except ValueError as exc:
        assert "estimator" in str(exc)
    else:
        raise AssertionError("an unknown kind of mask was accepted")


def test_evaluate_reads_refine_settings_from_a_file_and_refuses_a_bad_one(tmp_path):
    import json

    from ca2t_core.cli import main

    from synthetic_data import make_dataset
    data = make_dataset(tmp_path / "data", n_objects=3, views=2, resolution=48)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"no_such_value": 1}))
    assert main(["evaluate", "--data", str(data), "--json", str(tmp_path / "e.json"), "--refine-settings",
                 str(bad), "--no-progress"]) != 0
    assert not (tmp_path / "e.json").exists()
