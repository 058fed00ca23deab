"""The room of ``ca2t render --clutter`` without Blender: where things stand, the label mask under
occlusion, the object box, and the seeds."""
import dataclasses
import json

import numpy as np
import pytest

from ca2t_core.config import Config
from ca2t_core.data import clutter as cl
from ca2t_core.data import render_plan as rp
from ca2t_core.data.procedural.generator import generate_object
from ca2t_core.geometry.camera import CameraPose

CLUTTER = dataclasses.replace(Config(), clutter_share=1.0)


@pytest.fixture(scope="module")
def objects():
    return [rp.PreparedObject.from_object(generate_object(c, np.random.default_rng(i), f"o{i}"), f"o{i}", 0.05)
            for i, c in enumerate(("StorageFurniture", "Refrigerator", "Laptop", "Table"))]


def surface_points(tris, per=60, seed=0):
    """(T * per, 3) points spread over triangles (T, 3, 3), corners and edges included."""
    rng = np.random.default_rng(seed)
    w = rng.dirichlet((0.5, 0.5, 0.5), size=(len(tris), per))
    w[:, :3] = np.eye(3)
    return np.einsum("tpk,tkd->tpd", w, tris).reshape(-1, 3)


def test_room_stays_clear_of_the_articulated_object(objects):
    occluders = 0
    for prepared in objects:
        for k in range(25):
            plan = rp.plan_sample(prepared, k, 4, CLUTTER, 64)
            room = plan.clutter
            v = prepared.articulated_vertices(set(plan.moving_links), plan.motion_matrix())
            lo, hi = v.min(0), v.max(0)
            for d in room["distractors"]:
                pts = surface_points(cl.occluder_triangles({"distractors": [d]}))
                inside = np.all((pts >= lo - 1e-9) & (pts <= hi + 1e-9), axis=1)
                assert not inside.any(), (plan.id, d["shape"])
                assert np.isclose(pts[:, 2].min(), d["z"]) and d["z"] < lo[2]  # on the floor, below the object
                occluders += d["occluder"]
            if room["floor"] is not None:
                assert room["floor"]["z"] < lo[2]
            for w in room["walls"]:
                coordinate = {"x": 0, "y": 1}[w["axis"]]
                assert w["at"] > hi[coordinate] or w["at"] < lo[coordinate]
                # on the far side of the object from the camera
                assert np.sign(w["at"]) != np.sign(plan.pose.location()[coordinate]) or w["at"] == 0
    assert occluders > 0


def test_distractor_in_front_is_background_in_the_mask(objects):
    prepared = objects[0]
    plan = rp.plan_sample(prepared, 0, 4, Config(), 96)
    plan = dataclasses.replace(plan, pose=CameraPose(0.0, 0.0, 0.0, 40.0, 3.0))  # Front view, from -Y
    v = prepared.articulated_vertices(set(plan.moving_links), plan.motion_matrix())
    floor = float(v[:, 2].min())
    post = {"shape": "box", "size": [0.25, 0.1, 0.6], "yaw": 0.0, "levels": 1, "colors": [[0.5, 0.5, 0.5]],
            "roughness": 0.5, "center": [-0.15, float(v[:, 1].min()) - 0.3], "z": floor, "occluder": True}
    room = {"floor": None, "walls": [], "distractors": [post], "occluded": True}
    alone = rp.label_mask(prepared, plan)
    mask = rp.label_mask(prepared, dataclasses.replace(plan, clutter=room))
    # where the post projects (it is nearer than all of the object), labels > 0 became 0
    uv, _ = plan.pose.project(cl.occluder_triangles(room).reshape(-1, 3), 96, 96)
    x0, y0 = np.floor(uv.min(0)).astype(int)
    x1, y1 = np.ceil(uv.max(0)).astype(int)
    covered = np.zeros_like(alone, bool)
    covered[max(y0, 0) + 1:y1 - 1, max(x0, 0) + 1:x1 - 1] = True
    hidden = (alone > 0) & (mask == 0)
    assert (covered & (alone > 0)).sum() > 100
    assert not (mask[covered] > 0).any()
    assert hidden.sum() >= (covered & (alone > 0)).sum()
    ring = np.zeros_like(covered)  # outside the post's box (and its edge pixels) nothing changes
    ring[max(y0, 0) - 1:y1 + 1, max(x0, 0) - 1:x1 + 1] = True
    assert np.array_equal(mask[~ring], alone[~ring])
    assert 0.0 < rp.visible_share(prepared, dataclasses.replace(plan, clutter=room)) < 1.0


def test_object_box_is_the_visible_objects_pixel_box():
    mask = np.zeros((20, 30), np.uint8)
    mask[4:9, 7:12] = 1
    mask[6, 20] = 2
    assert rp.object_box(mask) == [7, 4, 21, 9]
    assert rp.object_box(np.zeros((8, 8), np.uint8)) is None


def test_room_changes_nothing_else_and_follows_the_seed_and_share(objects):
    prepared = objects[1]
    plain = [rp.plan_sample(prepared, k, 4, Config(), 64) for k in range(40)]
    roomy = [rp.plan_sample(prepared, k, 4, CLUTTER, 64) for k in range(40)]
    some = [rp.plan_sample(prepared, k, 4, dataclasses.replace(Config(), clutter_share=0.3), 64) for k in range(40)]
    for a, b, c in zip(plain, roomy, some, strict=True):
        assert a.clutter is None and b.clutter is not None
        # the room changes nothing else about the sample: same camera, motion, look
        ga, gb = a.ground_truth({}), b.ground_truth({})
        assert gb.pop("clutter") == b.clutter and ga == gb
        assert c.clutter is None or c.clutter == b.clutter  # the same room when it has one
    assert 4 <= sum(c.clutter is not None for c in some) <= 20
    again = rp.plan_sample(prepared, 7, 4, CLUTTER, 64)
    assert rp.ground_truth_json(again, {}) == rp.ground_truth_json(roomy[7], {})
    assert json.loads(rp.ground_truth_json(again, {}))["clutter"]["walls"]
    assert [p.clutter for p in roomy[:5]] != [rp.plan_sample(prepared, k, 5, CLUTTER, 64).clutter for k in range(5)]


def test_room_pieces_hold_their_shades(objects):
    plan = rp.plan_sample(objects[2], 3, 4, CLUTTER, 64)
    for piece in cl.room_pieces(plan.clutter):
        faces, mats = np.asarray(piece["faces"]), np.asarray(piece["materials"])
        assert len(faces) == len(mats) and mats.min() >= 0 and mats.max() < len(piece["colors"])
        assert faces.max() < len(piece["vertices"])


@pytest.mark.parametrize("value", ["1.5", "-0.1", "nan"])
def test_clutter_share_outside_0_to_1_is_refused_in_one_line(tmp_path, value):
    import subprocess
    import sys
    from pathlib import Path
    (tmp_path / "objs").mkdir()
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "render", "--objects", str(tmp_path / "objs"),
                           "--out", str(tmp_path / "out"), "--per-object", "1", "--seed", "0", "--clutter", value],
                          cwd=Path(__file__).resolve().parent.parent, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and f"--clutter {float(value)}: must be a share" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()
