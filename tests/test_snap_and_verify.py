"""Snap and verify: joint candidates from the part's geometry, snapping the network's joint to
them, and render-and-compare against the photo's masks (ca2t_core.refinement.joint_candidates, snap,
render_compare, refine)."""
import numpy as np
import pytest

from ca2t_core.geometry.camera import CameraPose, fit_distance
from ca2t_core.geometry.motion import PRISMATIC, REVOLUTE, MotionParams, apply_motion, rotation_matrix
from ca2t_core.geometry.sampling import sample_labeled
from ca2t_core.refinement.joint_candidates import BodyGrid, _outside, joint_candidates, oriented_box
from ca2t_core.refinement.refine import refine
from ca2t_core.refinement.render_compare import foreground_estimate, render_masks, soft_iou
from ca2t_core.refinement.snap import snap_motion

# A cabinet in the normalized frame, front at y = -0.3 facing -Y: a hollow body open at the front
# and two similar doors side by side, the left one hinged at x = -0.4, the right one at x = +0.4.
LEFT_HINGE, RIGHT_HINGE = -0.4, 0.4


def _box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def cabinet_points(n=6000, seed=0):
    """(N, 3) points and (N,) part ids: 0 body, 1 left door, 2 right door."""
    t = 0.02
    boxes = [([-0.4, 0.28, -0.45], [0.4, 0.3, 0.45], 0),       # back
             ([-0.4, -0.3, -0.45], [-0.38, 0.3, 0.45], 0),     # left side
             ([0.38, -0.3, -0.45], [0.4, 0.3, 0.45], 0),       # right side
             ([-0.4, -0.3, 0.43], [0.4, 0.3, 0.45], 0),        # top
             ([-0.4, -0.3, -0.45], [0.4, 0.3, -0.43], 0),      # bottom
             ([-0.38, -0.05, -0.43], [0.38, 0.28, -0.41], 0),  # shelf at the back half
             ([LEFT_HINGE, -0.3 - t, -0.45], [-0.005, -0.3, 0.45], 1),
             ([0.005, -0.3 - t, -0.45], [RIGHT_HINGE, -0.3, 0.45], 2)]
    vs, fs, labels, off = [], [], [], 0
    for lo, hi, part in boxes:
        v, f = _box(lo, hi)
        vs.append(v)
        fs.append(f + off)
        labels.append(np.full(len(f), part))
        off += len(v)
    return sample_labeled(np.concatenate(vs), np.concatenate(fs), np.concatenate(labels), n,
                          np.random.default_rng(seed))


@pytest.fixture(scope="module")
def cabinet():
    return cabinet_points()


def tilted(axis, degrees, about):
    return rotation_matrix(about, np.radians(degrees)) @ np.asarray(axis, float)


def on_line(motion, x):
    """Whether ``motion``'s axis is the vertical line through (x, -0.3 - ..., *) of a door edge."""
    return abs(abs(motion.axis[2]) - 1.0) < 1e-9 and abs(motion.origin[0] - x) < 0.011


# ---- candidates and penetration --------------------------------------------------------------
def test_frame_aligned_box_of_a_door(cabinet):
    points, labels = cabinet
    box = oriented_box(points[labels == 2])
    assert np.allclose(box.axes, np.eye(3))
    assert np.allclose(box.center, [0.2025, -0.31, 0.0], atol=0.01)


def test_an_inward_swing_penetrates_and_the_outward_one_does_not(cabinet):
    points, labels = cabinet
    door, body = points[labels == 1], points[labels != 1]
    grid = BodyGrid(body, door)
    outward = MotionParams(REVOLUTE, [0, 0, -1], [LEFT_HINGE, -0.32, 0], np.radians(80))
    inward = MotionParams(REVOLUTE, [0, 0, 1], [LEFT_HINGE, -0.32, 0], np.radians(80))
    assert grid.penetration(door, outward) < 0.02
    assert grid.penetration(door, inward) > 0.3
    pushed_in = MotionParams(PRISMATIC, [0, 1, 0], [0, 0, 0], 0.3)
    assert grid.penetration(door, pushed_in) > 0.3


def _hollow_box(shape, lo, hi):
    """A bool grid of ``shape`` holding the walls (one cell thick) of the box of cells [lo, hi)."""
    g = np.zeros(shape, bool)
    g[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = True
    g[lo[0] + 1:hi[0] - 1, lo[1] + 1:hi[1] - 1, lo[2] + 1:hi[2] - 1] = False
    return g


def test_a_closed_shell_encloses_its_inside_and_one_open_cell_lets_the_outside_in():
    shell = _hollow_box((12, 10, 9), (2, 2, 2), (10, 8, 7))
    inside = ~_outside(shell) & ~shell
    assert inside.sum() == 6 * 4 * 3 and inside[3:9, 3:7, 3:6].all()
    shell[5, 2, 4] = False                      # a hole in the front wall
    assert not (~_outside(shell) & ~shell).any()
    diagonal = _hollow_box((12, 10, 9), (2, 2, 2), (10, 8, 7))
    diagonal[5, 2, 4] = False
    diagonal[5, 3, 4] = True                   # the hole's inner side closed: corners do not connect
    assert (~_outside(diagonal) & ~diagonal).sum() == 6 * 4 * 3 - 1
    # a winding inside, reached from the border only through a long corridor, is all outside
    maze = np.ones((15, 15, 3), bool)
    maze[1:14:2, 1:14, 1] = False
    for k, row in enumerate(range(2, 13, 2)):
        maze[row, 13 if k % 2 == 0 else 1, 1] = False
    maze[0, 1, 1] = False                       # the entrance
    assert not (~_outside(maze) & ~maze).any()
    maze[0, 1, 1] = True
    assert (~_outside(maze) & ~maze).sum() == (~maze).sum()


def test_the_enclosed_cells_are_those_binary_fill_holes_fills():
    ndimage = pytest.importorskip("scipy.ndimage")
    rng = np.random.default_rng(0)
    for k in range(60):
        shape = tuple(int(s) for s in rng.integers(1, 30, 3))
        if k % 2:
            grid = rng.random(shape) < rng.uniform(0.05, 0.7)
        else:
            grid = np.zeros(shape, bool)
            for _ in range(3):
                lo = rng.integers(0, np.maximum(np.array(shape) - 2, 1))
                grid |= _hollow_box(shape, lo, lo + rng.integers(3, 15, 3))
            grid &= rng.random(shape) > 0.01
        assert np.array_equal(~_outside(grid), ndimage.binary_fill_holes(grid)), k


# ---- snapping --------------------------------------------------------------------------------
@pytest.mark.parametrize("about", [[1, 0, 0], [0, 1, 0], [1, 1, 0]])
def test_a_prediction_tilted_by_30_degrees_snaps_back_to_the_exact_hinge(cabinet, about):
    points, labels = cabinet
    door, body = points[labels == 1], points[labels != 1]
    true = MotionParams(REVOLUTE, [0, 0, -1], [LEFT_HINGE, -0.31, 0.0], np.radians(70)).canonical()
    pred = MotionParams(REVOLUTE, tilted(true.axis, 30, about), true.origin + [0.05, -0.03, 0.1],
                        np.radians(62)).canonical()
    snap = snap_motion(pred, 0.9, joint_candidates(door, body, {REVOLUTE: pred.magnitude}))
    assert snap.snapped
    assert np.allclose(snap.motion.axis, true.axis, atol=1e-9)
    assert on_line(snap.motion, LEFT_HINGE)
    assert abs(snap.motion.origin[1] - true.origin[1]) < 0.011
    assert snap.motion.magnitude == pytest.approx(pred.magnitude)


@pytest.mark.parametrize("degrees", [30, 60, 90, 120])
def test_the_hinge_edge_that_would_pass_through_the_body_is_never_chosen(cabinet, degrees):
    # The prediction's axis (+Z) swings the left door into the cabinet about its outer edge
    # (where the predicted origin is); about its inner edge the same axis swings it out.
    points, labels = cabinet
    door, body = points[labels == 1], points[labels != 1]
    pred = MotionParams(REVOLUTE, [0, 0, 1], [LEFT_HINGE, -0.31, 0.0], np.radians(degrees))
    cands = joint_candidates(door, body, {REVOLUTE: pred.magnitude})
    through = [c for c in cands if c.motion.type == REVOLUTE and c.motion.axis[2] > 0.99
               and on_line(c.motion, LEFT_HINGE)]
    assert through and all(c.blocked for c in through)
    snap = snap_motion(pred, 0.95, cands)
    assert snap.snapped and not snap.candidate.blocked
    assert not on_line(snap.motion, LEFT_HINGE)
    assert snap.motion.axis[2] > 0.99


def test_a_part_with_no_candidate_near_the_prediction_keeps_the_raw_prediction(cabinet):
    points, labels = cabinet
    door, body = points[labels == 2], points[labels != 2]
    pred = MotionParams(REVOLUTE, [1, 1, 1], [0.3, -0.4, 0.1], 0.7).canonical()   # 54.7 deg off every box axis
    snap = snap_motion(pred, 0.9, joint_candidates(door, body))
    assert not snap.snapped
    assert np.array_equal(snap.motion.axis, pred.axis) and np.array_equal(snap.motion.origin, pred.origin)
    assert snap.motion.magnitude == pred.magnitude


# ---- render and compare ----------------------------------------------------------------------
def true_view(points, labels, part, motion, size=128):
    moving = labels == part
    articulated = points.copy()
    articulated[moving] = apply_motion(points[moving], motion)
    pose = CameraPose(25.0, 20.0, 5.0, 38.0, fit_distance(articulated, 38.0, 1.1))
    sil, mask = render_masks(articulated, moving, pose, size, radius=2)
    return pose, sil.astype(np.float32), mask.astype(np.float32)


def test_the_renderer_draws_the_opened_door_where_the_camera_sees_it(cabinet):
    points, labels = cabinet
    open_right = MotionParams(REVOLUTE, [0, 0, 1], [RIGHT_HINGE, -0.31, 0], np.radians(90))
    pose = CameraPose(0.0, 0.0, 0.0, 40.0, 3.0)  # front view: image right is +X
    sil, part = render_masks(apply_motion(points, open_right) * (labels == 2)[:, None]
                             + points * (labels != 2)[:, None], labels == 2, pose, 64)
    cols = np.flatnonzero(part.any(0))
    assert cols.min() > 32                          # the right door stays on the image's right
    assert sil.sum() > part.sum() > 0


def test_given_the_true_masks_render_and_compare_picks_the_right_door_and_its_magnitude(cabinet):
    points, labels = cabinet
    truth = MotionParams(REVOLUTE, [0, 0, 1], [RIGHT_HINGE, -0.31, 0.0], np.radians(50)).canonical()
    pose, obj_mask, part_mask = true_view(points, labels, 2, truth)
    # The network's guess: the other, similar door, mirrored joint, magnitude 15 deg short,
    # camera a few degrees off.
    guess = MotionParams(REVOLUTE, [0, 0, -1], [LEFT_HINGE, -0.31, 0.0], np.radians(35)).canonical()
    net_pose = CameraPose(pose.azimuth + 6, pose.elevation - 5, pose.inplane + 3, 40.0, 2.2)
    hyps = refine(points, labels, np.array([0.05, 0.6, 0.5]), np.array([False, True, False]), guess, 0.95,
                  net_pose, object_mask=obj_mask, part_mask=part_mask, mode="full")
    best = hyps[0]
    assert np.array_equal(best.moving_parts, [False, False, True])
    assert np.allclose(best.motion.axis, truth.axis, atol=1e-9) and on_line(best.motion, RIGHT_HINGE)
    assert abs(np.degrees(best.motion.magnitude - truth.magnitude)) < 5.0
    assert len(hyps) > 1 and all(h.score <= best.score for h in hyps[1:])
    assert any(np.array_equal(h.moving_parts, [False, True, False]) for h in hyps[1:])  # runner-up kept


def test_a_photo_that_does_not_decide_keeps_the_network_magnitude(cabinet):
    points, labels = cabinet
    # The network's door joint, 10 degrees off the hinge, on a photo of flat grey: nothing in
    # the photo says how far the door is open, so the magnitude stays the network's.
    guess = MotionParams(REVOLUTE, tilted([0, 0, 1], 10, [1, 0, 0]), [RIGHT_HINGE, -0.31, 0.0],
                         np.radians(35)).canonical()
    grey = np.full((128, 128, 3), 128, np.uint8)
    hyps = refine(points, labels, np.array([0.05, 0.2, 0.9]), np.array([False, False, True]), guess, 0.95,
                  CameraPose(20, 15, 0, 40, 2.2), image=grey, mode="full")
    # (a slide's magnitude is another unit: those hypotheses keep the candidate's tested one)
    same_type = [h for h in hyps if h.motion.type == guess.type]
    assert same_type and all(h.motion.magnitude == pytest.approx(guess.magnitude, abs=1e-12) for h in same_type)
    assert hyps[0].motion.type == guess.type
    assert abs(hyps[0].motion.axis[2]) == pytest.approx(1.0)  # the joint still snaps to the hinge


def test_without_a_part_mask_another_magnitude_needs_a_gain_in_the_render_score(cabinet):
    from dataclasses import replace

    from ca2t_core.refinement.refine import DEFAULT_SETTINGS, ByMasks
    points, labels = cabinet
    truth = MotionParams(REVOLUTE, [0, 0, 1], [RIGHT_HINGE, -0.31, 0.0], np.radians(70)).canonical()
    pose, obj_mask, _ = true_view(points, labels, 2, truth)
    guess = MotionParams(REVOLUTE, [0, 0, 1], [RIGHT_HINGE, -0.31, 0.0], np.radians(40)).canonical()
    args = (points, labels, np.array([0.05, 0.2, 0.9]), np.array([False, False, True]), guess, 0.95, pose)
    def gain(silhouette):
        return replace(DEFAULT_SETTINGS, magnitude_gain=ByMasks(silhouette, 0.12, 0.0))
    free = refine(*args, object_mask=obj_mask, mode="full", settings=gain(0.0))[0]
    kept = refine(*args, object_mask=obj_mask, mode="full", settings=gain(np.inf))[0]
    assert kept.motion.magnitude == pytest.approx(guess.magnitude)
    assert abs(np.degrees(free.motion.magnitude - truth.magnitude)) < abs(np.degrees(guess.magnitude - truth.magnitude))


def test_refinement_renders_a_bounded_number_of_views(cabinet, monkeypatch):
    from ca2t_core.refinement import render_compare
    points, labels = cabinet
    truth = MotionParams(REVOLUTE, [0, 0, 1], [RIGHT_HINGE, -0.31, 0.0], np.radians(50)).canonical()
    pose, obj_mask, part_mask = true_view(points, labels, 2, truth)
    count, render = [0], render_compare.render_views

    def counted(pairs, with_part=True):
        count[0] += len(pairs)
        return render(pairs, with_part)
    monkeypatch.setattr(render_compare, "render_views", counted)
    guess = MotionParams(REVOLUTE, [0, 0, -1], [LEFT_HINGE, -0.31, 0.0], np.radians(35)).canonical()
    refine(points, labels, np.array([0.05, 0.6, 0.5]), np.array([False, True, False]), guess, 0.95,
           pose, object_mask=obj_mask, part_mask=part_mask, mode="full")
    # every line of three part sets, each screened by a magnitude sweep, five finalists searched
    # (a step's - trial rendered with its + one): ~0.3 ms each at 64 px and 2048 points, batched
    print("views rendered:", count[0])
    assert 0 < count[0] <= 1200


def test_splats_off_the_image_draw_only_their_visible_pixels():
    pose = CameraPose(0.0, 0.0, 0.0, 40.0, 3.0)
    f = pose.focal_px(16) / 16  # a point at x = k * 3 / (f * 16) lands k pixels right of centre
    pts = np.array([[x * 3.0 / (f * 16), 0.0, 0.0] for x in (-100.0, -8.2, 7.6, 100.0)])
    sil, part = render_masks(pts, np.array([True, False, True, False]), pose, 16)
    cols = np.flatnonzero(sil.any(0)).tolist()
    assert cols == [0, 15] and part[:, 15].any() and not part[:, 0].any()


def test_the_foreground_estimate_finds_the_object_on_a_gradient(cabinet):
    points, labels = cabinet
    pose = CameraPose(30.0, 15.0, 0.0, 40.0, fit_distance(points, 40.0, 1.1))
    sil, _ = render_masks(points, labels == 1, pose, 128, radius=2)
    y = np.linspace(0, 1, 128)[:, None, None]
    image = (40 + 120 * y + np.zeros((128, 128, 3))).astype(np.float64)
    image[sil] = [200, 60, 40]
    image += np.random.default_rng(0).normal(0, 4, image.shape)
    fg = foreground_estimate(np.clip(image, 0, 255).astype(np.uint8))
    assert soft_iou(render_masks(points, labels == 1, pose, 64)[0], fg) > 0.8


def test_the_predictor_scores_against_the_models_own_masks(cabinet, tmp_path, monkeypatch):
    import ca2t_core.refinement.refine as R
    from ca2t_core.model.predictor import PointPrediction, Predictor

    import addon_support as S
    points, labels = cabinet
    truth = MotionParams(REVOLUTE, [0, 0, 1], [RIGHT_HINGE, -0.31, 0.0], np.radians(50)).canonical()
    pose, obj_mask, part_mask = true_view(points, labels, 2, truth)
    seen = []

    def recording(points, labels, hyps, pose, targets, gain, fixed_camera=False, prior_weight=0.0, settings=None):
        seen.append((targets, gain))
        return hyps
    monkeypatch.setattr(R, "_render_and_compare", recording)
    predictor = Predictor(S.tiny_checkpoint(tmp_path / "tiny.pt"), mask_estimator=False)   # the head's masks
    pp = PointPrediction(np.array([pose.azimuth, pose.elevation, pose.inplane]), truth, np.zeros(3), 0.9,
                         object_mask=obj_mask, part_mask=part_mask)
    predictor.refine_points(np.full((128, 128, 3), 128, np.uint8), pp, points, labels,
                            np.array([0.05, 0.2, 0.9]), np.array([False, False, True]), "full")
    ((targets, gain),) = seen
    assert not targets.estimated and targets.part is not None  # the masks, not the photo's estimate
    # the model's own part mask does not decide the magnitude alone
    assert gain == R.DEFAULT_SETTINGS.magnitude_gain.model
    np.testing.assert_allclose(targets.part.mean(), part_mask.mean(), rtol=1e-5)


def test_a_network_joint_with_no_candidate_of_its_type_near_stays_in_the_running(cabinet):
    points, labels = cabinet
    # A slide of the right door into the body: the only slide near it is blocked, revolute lines
    # along the door's thickness are near; the network's prismatic joint must stay a hypothesis.
    pred = MotionParams(PRISMATIC, [0, 1, 0], [0.2, -0.31, 0.0], 0.5).canonical()
    grey = np.full((64, 64, 3), 128, np.uint8)
    hyps = refine(points, labels, np.array([0.05, 0.2, 0.9]), np.array([False, False, True]), pred, 0.99,
                  CameraPose(20, 15, 0, 40, 2.2), image=grey, mode="full")
    raw = [h for h in hyps if h.source == "network"]
    assert raw and raw[0].motion.type == PRISMATIC and np.allclose(raw[0].motion.axis, pred.axis)
    assert hyps[0].motion.type == PRISMATIC  # a photo that says nothing leaves the network's type


def test_a_mask_that_is_nowhere_sure_gives_way_to_the_photo(cabinet):
    from ca2t_core.refinement.render_compare import MASK_CONFIDENCE, Targets
    points, labels = cabinet
    pose = CameraPose(30.0, 15.0, 0.0, 40.0, fit_distance(points, 40.0, 1.1))
    sil, part = render_masks(points, labels == 2, pose, 128, radius=2)
    photo = np.where(sil[..., None], np.uint8(40), np.uint8(200)).repeat(3, axis=2)
    sure = Targets.from_inputs(photo, sil.astype(np.float32), part.astype(np.float32))
    assert not sure.estimated and sure.part is not None
    # A head that has not learnt to say "here": a faint blur over the object, a fainter one over
    # the part. The object's target becomes the photo's foreground, the part's is dropped.
    unsure = Targets.from_inputs(photo, 0.7 * sil, 0.3 * part)
    assert unsure.estimated and unsure.part is None
    assert soft_iou(sil[::2, ::2], unsure.object) > 0.8 and 0.7 < MASK_CONFIDENCE


def test_the_runners_up_kept_offer_other_parts_not_only_lines_of_one():
    from ca2t_core.refinement.refine import DEFAULT_SETTINGS, Hypothesis, _kept
    motion = MotionParams(REVOLUTE, [0, 0, 1], [0.3, -0.3, 0.0], 0.5)
    pose = CameraPose(20, 15, 0, 40, 2.2)
    ranked = [Hypothesis(np.array([False, True, False]), motion, pose, 1.0 - 0.01 * k) for k in range(12)]
    ranked += [Hypothesis(np.array([False, False, True]), motion, pose, 0.5 - 0.01 * k) for k in range(12)]
    ranked += [Hypothesis(np.array([True, False, False]), motion, pose, 0.1)]
    kept = _kept(ranked)
    assert kept[0] is ranked[0] and [h.score for h in kept] == sorted((h.score for h in kept), reverse=True)
    sets = [tuple(h.moving_parts) for h in kept]
    assert len(kept) <= DEFAULT_SETTINGS.hypotheses_kept and len(set(sets)) == 3
    assert all(sets.count(s) <= DEFAULT_SETTINGS.hypotheses_per_part_set for s in set(sets))


def test_hypotheses_have_a_persons_label_and_the_critics_score():
    from ca2t_core.refinement.refine import hypothesis_label, hypothesis_score_text
    base = {"motion": {"type": "revolute"}, "score": 1.234}
    assert hypothesis_label({**base, "source": "snap:edge"}) == "Hinge at an edge"
    assert hypothesis_label({**base, "source": "snap:centre"}) == "Turn about its centre"
    assert hypothesis_label({**base, "source": "snap:attach"}) == "Turn where it meets the body"
    assert hypothesis_label({"motion": {"type": "prismatic"}, "source": "snap:slide"}) == "Slide"
    assert hypothesis_label({**base, "source": "network"}) == "Hinge (network's axis)"
    assert hypothesis_score_text({**base, "critic_score": 2.5}) == "critic 2.50"
    assert hypothesis_score_text({**base, "critic_score": None}) == "match 1.23"


def test_refinement_settings_come_through_the_predictor(cabinet, tmp_path):
    """A benchmark sweeps refinement through the Predictor: the settings it is given reach
    ``refine()`` (fewer hypotheses kept, a narrower line budget) without touching module state."""
    from dataclasses import replace

    from ca2t_core.model.predictor import Predictor
    from ca2t_core.refinement.refine import DEFAULT_SETTINGS, RefineSettings

    import addon_support as S
    mesh = S.cabinet().mesh()
    parts = None  # its connected components: the body and two doors
    narrow = replace(DEFAULT_SETTINGS, hypotheses_kept=2, joints_per_part=1, critic_hypotheses=1)
    image = np.full((96, 96, 3), 128, np.uint8)
    wide = Predictor(S.tiny_checkpoint(tmp_path / "tiny.pt"), critic=False).predict(
        image, mesh.vertices, mesh.faces, face_parts=parts)
    few = Predictor(S.tiny_checkpoint(tmp_path / "tiny.pt"), critic=False, refine_settings=narrow).predict(
        image, mesh.vertices, mesh.faces, face_parts=parts)
    assert len(few.hypotheses) <= 2 < len(wide.hypotheses)
    assert DEFAULT_SETTINGS == RefineSettings()  # the shipped values were not changed by the run
    with pytest.raises(ValueError, match="joints_per_part"):
        RefineSettings(joints_per_part=0)
    with pytest.raises(TypeError, match="RefineSettings"):
        Predictor(S.tiny_checkpoint(tmp_path / "tiny.pt"), refine_settings={"joints_per_part": 3})
