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
