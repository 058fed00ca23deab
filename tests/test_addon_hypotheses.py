"""Next Hypothesis in real Blender: the runners-up refinement kept are one click (and one undo
step) away, and the part split, pivot, keys and axis arrow follow the hypothesis shown.

The network is untrained, so its hypotheses are arbitrary; each check computes what the shown
hypothesis says in world space and compares the scene with it."""
import json
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.editing import articulation_plan as plan  # noqa: E402
from ca2t_core.geometry.frame import Normalization  # noqa: E402
from ca2t_core.geometry.motion import MotionParams, apply_motion  # noqa: E402

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("hypotheses")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


@pytest.fixture(scope="module")
def steered(files):
    """The untrained network with its joint replaced by a hinge near the door's (tilted by 10
    degrees), so refinement finds candidate joints near it and keeps runners-up."""
    import dataclasses

    from ca2t_core.model.predictor import Predictor

    class Steered(Predictor):
        def predict_points_batch(self, *args, **kwargs):
            t = np.radians(10.0)
            motion = MotionParams("revolute", np.array([np.sin(t), 0.0, np.cos(t)]),
                                  np.array([-0.42, -0.26, 0.0]), 0.8)
            return [dataclasses.replace(pp, motion=motion, type_probability=0.9)
                    for pp in super().predict_points_batch(*args, **kwargs)]
    return Steered(files["checkpoint"])


def _transferred(files, predictor):
    from blender_addon import background
    S.fresh_blender(files["checkpoint"])
    background.set_predictor(bpy.context, predictor)
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.location, obj.rotation_euler = (0.4, -1.0, 0.3), (0.1, 0.0, 0.7)
    bpy.context.view_layer.update()
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    return obj


def _world_motion(body, hyp) -> MotionParams:
    d = json.loads(body.ca2t.prediction_json)
    m = MotionParams.from_dict(hyp["motion"]).canonical()
    return Normalization.from_dict(d["normalization"]).motion_from_normalized(m).canonical()


def _state(body) -> dict:
    r = body.ca2t
    return {"type": r.motion_type, "axis": np.array(r.axis), "pivot": np.array(r.pivot),
            "magnitude": r.magnitude, "split": [p.moving for p in r.parts],
            "faces": len(r.part.data.polygons), "end": S.part_world_vertices(r.part, 48),
            "azimuth": r.azimuth}


def _check_shows(body, hyp):
    """The scene shows ``hyp``: its parts split off, its joint keyed, pivot and arrow on its axis."""
    r = body.ca2t
    motion = _world_motion(body, hyp)
    ids = np.flatnonzero([p.moving for p in r.parts]).tolist()
    assert ids == sorted(hyp["moving_parts"])
    assert r.motion_type == motion.type
    np.testing.assert_allclose(np.array(r.axis), motion.axis, atol=1e-5)
    assert r.magnitude == pytest.approx(motion.magnitude, rel=1e-5, abs=1e-7)
    assert math.degrees(r.azimuth) == pytest.approx(hyp["pose"]["azimuth"], abs=1e-4)  # stored in radians
    rest = S.part_world_vertices(r.part, 1)
    np.testing.assert_allclose(np.array(r.pivot), plan.pivot_point(motion, rest), atol=1e-5)
    np.testing.assert_allclose(S.part_world_vertices(r.part, 48), apply_motion(rest, motion), atol=1e-4)
    arrow = np.array(r.arrow.matrix_world)
    np.testing.assert_allclose(arrow[:3, 3], np.array(r.pivot), atol=1e-5)
    z = arrow[:3, 2] / np.linalg.norm(arrow[:3, 2])
    assert abs(float(z @ motion.axis)) == pytest.approx(1.0, abs=1e-5)


def test_next_hypothesis_shows_the_runner_up_and_one_undo_goes_back(files, steered):
    from blender_addon import hypotheses
    obj = _transferred(files, steered)
    name = obj.name
    hyps, active = hypotheses.stored(obj)
    assert len(hyps) >= 2 and active == 0
    assert all(isinstance(h["score"], float) for h in hyps)
    assert hyps[0]["score"] >= max(h["score"] for h in hyps[1:])  # ranked best first
    _check_shows(obj, hyps[0])
    first = _state(obj)
    second = hypotheses.usable(obj)[1]

    bpy.ops.ed.undo_push(message="transfer")
    assert bpy.ops.object.ca2t_next_hypothesis("EXEC_DEFAULT", True) == {"FINISHED"}
    obj = bpy.data.objects[name]
    assert hypotheses.stored(obj)[1] == second
    _check_shows(obj, hyps[second])

    assert bpy.ops.ed.undo() == {"FINISHED"}
    obj = bpy.data.objects[name]
    assert hypotheses.stored(obj)[1] == 0
    now = _state(obj)
    for key in ("type", "magnitude", "split", "faces", "azimuth"):
        assert now[key] == pytest.approx(first[key]) if isinstance(first[key], float) else now[key] == first[key]
    for key in ("axis", "pivot", "end"):
        np.testing.assert_allclose(now[key], first[key], atol=1e-5)


def test_a_hypothesis_with_other_parts_splits_again_and_cycling_wraps(files, steered):
    from blender_addon import hypotheses
    obj = _transferred(files, steered)
    r = obj.ca2t
    n_parts = len(r.parts)
    d = json.loads(r.prediction_json)
    # Make sure one runner-up moves another part than the answer (as when the photo suggests it).
    other = next((i for i, h in enumerate(d["hypotheses"])
                  if sorted(h["moving_parts"]) != sorted(d["hypotheses"][0]["moving_parts"])), None)
    if other is None:
        h = json.loads(json.dumps(d["hypotheses"][-1]))
        h["moving_parts"] = [next(p for p in range(n_parts) if p not in d["hypotheses"][0]["moving_parts"])]
        d["hypotheses"].append(h)
        r.prediction_json = json.dumps(d)
        other = len(d["hypotheses"]) - 1
    faces = len(r.part.data.polygons) + len(obj.data.polygons)
    assert bpy.ops.object.ca2t_next_hypothesis(index=other) == {"FINISHED"}
    assert hypotheses.stored(obj)[1] == other
    _check_shows(obj, d["hypotheses"][other])
    # Reset to Prediction goes back to the hypothesis shown, not to the first.
    r.magnitude = 0.123
    assert bpy.ops.object.ca2t_reset() == {"FINISHED"}
    _check_shows(obj, d["hypotheses"][other])
    assert len(r.part.data.polygons) + len(obj.data.polygons) == faces  # no face lost
    assert len([o for o in bpy.data.objects if o.ca2t.role == "PART"]) == 1
    # Cycling goes through every hypothesis and comes back to the first.
    seen = []
    for _ in range(len(d["hypotheses"])):
        assert bpy.ops.object.ca2t_next_hypothesis() == {"FINISHED"}
        seen.append(hypotheses.stored(obj)[1])
    assert sorted(seen) == list(range(len(d["hypotheses"])))
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert len(obj.data.polygons) == faces and [o.name for o in bpy.data.objects] == [obj.name]


def test_without_runners_up_it_says_so(files):
    S.fresh_blender(files["checkpoint"])
    scene = bpy.context.scene
    scene.ca2t.image_path, scene.ca2t.refine = str(files["photo"]), False
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    with pytest.raises(RuntimeError, match="no other hypothesis"):
        bpy.ops.object.ca2t_next_hypothesis()


def test_with_two_joints_it_changes_the_edited_joint_only(files, steered, tmp_path):
    from blender_addon import hypotheses
    obj = _transferred(files, steered)
    assert bpy.ops.object.ca2t_add_joint(image=str(S.write_photo(tmp_path / "b.png", seed=2))) == {"FINISHED"}
    r = obj.ca2t
    assert len(r.joints) == 2 and r.loaded_joint == 1
    first = r.joints[0].part
    first_end = S.part_world_vertices(first, 48)
    hyps, _ = hypotheses.stored(obj)
    ok = hypotheses.usable(obj)
    split = np.flatnonzero([p.moving for p in r.parts]).tolist()
    assert all(sorted(hyps[i]["moving_parts"]) == split for i in ok)
    if not set(ok) - {hypotheses.stored(obj)[1]}:
        with pytest.raises(RuntimeError, match="hypothes"):
            bpy.ops.object.ca2t_next_hypothesis()
        return
    assert bpy.ops.object.ca2t_next_hypothesis() == {"FINISHED"}
    _check_shows(obj, hyps[hypotheses.stored(obj)[1]])
    assert r.joints[0].part == first and len(r.joints) == 2
    np.testing.assert_allclose(S.part_world_vertices(first, 48), first_end, atol=1e-6)


class _Layout:
    """Records what a panel's draw() puts in the layout (no UI in the bpy module)."""

    def __init__(self, rows):
        self.rows, self.enabled = rows, True

    def column(self, **_):
        return self

    row = column

    def label(self, text="", **_):
        self.rows.append(("label", text, None))

    def operator(self, idname, text="", icon="", **_):
        self.rows.append((idname, text, icon))
        return type("Props", (), {})()


def test_the_panel_lists_every_hypothesis_with_its_score_and_marks_the_shown_one(files, steered):
    from blender_addon import hypotheses, panels
    obj = _transferred(files, steered)
    assert bpy.ops.object.ca2t_next_hypothesis() == {"FINISHED"}
    hyps, active = hypotheses.stored(obj)
    rows = []
    panel = type("Panel", (), {"layout": _Layout(rows)})()
    panels.VIEW3D_PT_ca2t_hypotheses.draw(panel, bpy.context)
    buttons = [r for r in rows if r[0] == "object.ca2t_next_hypothesis"]
    scores = [r[1] for r in rows if r[0] == "label"]
    assert len(buttons) == len(hyps) + 1 and buttons[-1][1] == ""  # one per hypothesis, then Next
    assert [b[2] for b in buttons[:-1]] == ["RADIOBUT_ON" if i == active else "RADIOBUT_OFF"
                                            for i in hypotheses.ranked(hyps)]
    # listed and numbered by the score that ranks them, which each row shows; a label that says
    # which part moves and how
    order = hypotheses.ranked(hyps)
    assert scores == [f"score {hyps[i]['score']:.2f}" for i in order]
    assert [hyps[i]["score"] for i in order] == sorted((h["score"] for h in hyps), reverse=True)
    assert [b[1] for b in buttons[:-1]] == [f"{k + 1}. {hyps[i]['label']}" for k, i in enumerate(order)]
    assert not any("snap:" in b[1] for b in buttons)


def test_each_row_says_which_part_moves_and_how_and_the_report_matches_it(files, steered, capfd):
    from blender_addon import hypotheses
    obj = _transferred(files, steered)
    hyps, _ = hypotheses.stored(obj)
    labels = [h["label"] for h in hyps]
    assert len(set(labels)) == len(labels), labels  # no two rows read the same
    for h in hyps:
        ids = sorted(h["moving_parts"])
        who = f"Part {ids[0] + 1}" if len(ids) == 1 else "Parts " + ", ".join(str(i + 1) for i in ids)
        assert h["label"].startswith(who + ": "), h["label"]
        assert any(w in h["label"] for w in ("hinge on its", "slide ", "turns ")), h["label"]
    capfd.readouterr()
    assert bpy.ops.object.ca2t_next_hypothesis() == {"FINISHED"}
    shown = hypotheses.stored(obj)[1]
    number = hypotheses.ranked(hyps).index(shown) + 1
    out = capfd.readouterr().out
    assert f"hypothesis {number} of {len(hyps)}: {hyps[shown]['label']}, score {hyps[shown]['score']:.2f}" in out


@pytest.mark.parametrize("kind,axis,origin,words", [
    ("revolute", (0, 0, 1), (0.0, -0.3, 0.0), "hinge on its left edge"),
    ("revolute", (0, 0, -1), (0.5, -0.3, 0.0), "hinge on its right edge"),
    ("revolute", (1, 0, 0), (0.0, -0.3, 0.0), "hinge on its bottom edge"),
    ("revolute", (1, 0, 0), (0.0, -0.3, 1.0), "hinge on its top edge"),
    ("revolute", (0, 0, 1), (0.25, -0.3, 0.5), "turns about its centre"),
    ("prismatic", (0, -1, 0), (0, 0, 0), "slide out"),
    ("prismatic", (0, 1, 0), (0, 0, 0), "slide in"),
    ("prismatic", (-1, 0, 0), (0, 0, 0), "slide left"),
])
def test_motion_words_as_the_photo_shows_the_part(kind, axis, origin, words):
    """A door panel x 0..0.5, z 0..1 at the front (y -0.3), seen from the front (the camera's
    right +X, up +Z, towards the viewer -Y)."""
    from blender_addon import hypotheses
    points = np.array([[x, y, z] for x in (0.0, 0.5) for y in (-0.31, -0.29) for z in (0.0, 1.0)])
    camera = np.eye(4)
    camera[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]).T  # columns: right, up, back
    camera[:3, 3] = (0.25, -3.0, 0.5)
    motion = MotionParams(kind, np.array(axis, float), np.array(origin, float), 0.8)
    assert hypotheses.motion_words(points, motion, camera) == words
    assert hypotheses.part_words([1], ["", "Door"]) == "Door (part 2)"
    assert hypotheses.part_words([2]) == "Part 3" and hypotheses.part_words([0, 2]) == "Parts 1, 3"


def test_the_panel_says_how_likely_the_first_answer_is_right():
    """The Hypotheses panel's line of the stored ``confidence``: likely right from 0.5 on, else
    check the next hypotheses; nothing for a result without one (no calibration, Refine off, a
    result stored before the key)."""
    from types import SimpleNamespace

    from blender_addon import hypotheses

    def body(d):
        return SimpleNamespace(ca2t=SimpleNamespace(prediction_json=json.dumps(d)))
    assert hypotheses.confidence_text(body({"confidence": 0.72})) == "Answer 1: 72%, likely right"
    assert hypotheses.confidence_text(body({"confidence": 0.31})) == "Answer 1: 31%, check the next hypotheses"
    assert hypotheses.confidence_text(body({"confidence": None})) is None
    assert hypotheses.confidence_text(body({"format": "ca2t-prediction/1", "hypotheses": []})) is None
    assert hypotheses.confidence_text(SimpleNamespace(ca2t=SimpleNamespace(prediction_json=""))) is None
