"""The non-Blender half of the renderer: per-sample plans, ground truth, object points, splits."""
import json

import numpy as np
import pytest

from ca2t_core.config import Config
from ca2t_core.data import render_plan as rp
from ca2t_core.errors import InputError
from ca2t_core.geometry.articulated import ArticulatedObject, Joint, Link, Material, Mesh
from ca2t_core.geometry.camera import UNIT_BOX_RADIUS
from ca2t_core.geometry.motion import apply_motion


def box(lo, hi, mat=None):
    """A closed axis-aligned box mesh (12 triangles)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return Mesh(v, f, np.zeros(len(f), np.int32), [mat or Material("m", (0.5, 0.5, 0.5))])


def cabinet(name="cab"):
    """A 2 x 1.2 x 2.4 raw-unit cabinet: a door (revolute, 0..1.8 rad) and a drawer (0..0.9)."""
    base = Link("base", box([-1, -0.6, 0], [1, 0.6, 2.4]))
    door = Link("link_0", box([-1, -0.68, 1.0], [0, -0.6, 2.4]), parent="base", label="door")
    drawer = Link("link_1", box([0, -0.68, 1.0], [1, 0.4, 1.6]), parent="base", label="drawer")
    joints = [Joint("joint_0", "revolute", "base", "link_0", np.array([0, 0, -1.0]),
                    np.array([-1, -0.68, 0]), 0.0, 1.8),
              Joint("joint_1", "prismatic", "base", "link_1", np.array([0, -1.0, 0]), np.zeros(3), 0.0, 0.9)]
    return ArticulatedObject(name, "StorageFurniture", [base, door, drawer], joints)


@pytest.fixture(scope="module")
def prepared():
    return rp.PreparedObject.from_object(cabinet(), "cab")


def test_sample_seed_depends_on_object_and_index_not_order():
    a = rp.sample_seed(7, "cab", 3)
    assert a == rp.sample_seed(7, "cab", 3)
    assert len({a, rp.sample_seed(7, "cab", 4), rp.sample_seed(7, "cab2", 3), rp.sample_seed(8, "cab", 3)}) == 4
    assert a < 2 ** 53


def test_plan_is_a_function_of_seed_object_and_index(prepared):
    cfg = Config()
    later = [rp.ground_truth_json(rp.plan_sample(prepared, k, 5, cfg), {}) for k in (3, 0, 1)]
    first = [rp.ground_truth_json(rp.plan_sample(prepared, k, 5, cfg), {}) for k in (0, 1, 3)]
    assert later == [first[2], first[0], first[1]]
    assert rp.ground_truth_json(rp.plan_sample(prepared, 0, 6, cfg), {}) != first[0]


def test_plan_ranges_and_ground_truth_fields(prepared):
    cfg = Config()
    types = set()
    for k in range(60):
        plan = rp.plan_sample(prepared, k, 1, cfg)
        gt = json.loads(rp.ground_truth_json(plan, {"engine": "workbench"}))
        p = gt["pose"]
        assert -90 <= p["azimuth"] <= 90 and -45 <= p["elevation"] <= 45
        assert -20 <= p["inplane"] <= 20 and 20 <= p["fov"] <= 60
        assert 0.1 <= gt["magnitude_share"] <= 1.0
        assert gt["link"] in ("link_0", "link_1") and gt["moving_links"] == [gt["link"]]
        assert gt["object"] == "cab" and gt["id"] == f"cab_{k:04d}" and gt["category"] == "StorageFurniture"
        joint = prepared.obj.joints_of(gt["link"])[0]
        types.add(gt["motion"]["type"])
        if gt["motion"]["type"] == "prismatic":
            # normalized magnitude = raw joint value * scale; raw value within the joint's limits
            assert gt["motion"]["magnitude"] == pytest.approx(gt["joint_value"] * gt["normalization"]["scale"],
                                                              abs=1e-5)
            assert joint.lower <= gt["joint_value"] <= joint.upper
        else:
            assert gt["motion"]["magnitude"] == pytest.approx(gt["joint_value"], abs=1e-6)
        for key in ("background", "lights", "materials", "exposure", "blur", "noise"):
            assert key in gt["look"]
    assert types == {"revolute", "prismatic"}


def test_camera_distance_keeps_the_articulated_object_in_frame(prepared):
    cfg = Config()
    for k in range(30):
        plan = rp.plan_sample(prepared, k, 2, cfg)
        pts = prepared.articulated_vertices(set(plan.moving_links), plan.motion_matrix())
        uv, depth = plan.pose.project(pts, 224, 224)
        assert np.all(depth > 0)
        assert np.all((uv >= 0) & (uv <= 224)), f"sample {k} leaves the frame"
        # and not absurdly far: the fit is to the articulated shape, not a fixed radius
        assert plan.pose.distance < 3 * UNIT_BOX_RADIUS / np.sin(np.radians(plan.pose.fov / 2))


def test_magnitude_range_option_is_respected(prepared):
    from dataclasses import replace
    cfg = replace(Config(), magnitude_range=(0.9, 1.0))
    for k in range(20):
        plan = rp.plan_sample(prepared, k, 3, cfg)
        assert 0.9 <= plan.magnitude_share <= 1.0


def test_joint_value_sides():
    rng = np.random.default_rng(0)
    one_sided = Joint("j", "revolute", "a", "b", np.array([0, 0, 1.0]), np.zeros(3), 0.0, 2.0)
    both = Joint("j", "revolute", "a", "b", np.array([0, 0, 1.0]), np.zeros(3), -1.0, 3.0)
    vals = [rp.sample_joint_value(one_sided, rng, (0.1, 1.0))[0] for _ in range(200)]
    assert min(vals) >= 0.2 - 1e-9 and max(vals) <= 2.0
    vals = np.array([rp.sample_joint_value(both, rng, (0.1, 1.0))[0] for _ in range(400)])
    assert vals.min() >= -1.0 and vals.max() <= 3.0 and np.all(np.abs(vals) >= 0.1 - 1e-9)
    assert 0.1 < np.mean(vals < 0) < 0.4  # the lower side is a quarter of the range


def test_json_is_byte_stable_and_rounded(prepared):
    plan = rp.plan_sample(prepared, 4, 9, Config())
    text = rp.ground_truth_json(plan, {"engine": "workbench"})
    assert text == rp.ground_truth_json(rp.plan_sample(prepared, 4, 9, Config()), {"engine": "workbench"})
    assert text.endswith("\n") and "-0.0," not in text
    d = json.loads(text)
    assert list(d) == sorted(d)
    assert all(len(repr(v).split(".")[-1]) <= rp.JSON_DECIMALS for v in d["motion"]["axis"])


def test_ground_truth_motion_matches_rendered_motion(prepared):
    """The motion in the JSON (normalized frame) moves normalized rest points where the raw joint
    motion moves raw points."""
    plan = rp.plan_sample(prepared, 2, 4, Config())
    gt = json.loads(rp.ground_truth_json(plan, {}))
    from ca2t_core.geometry.frame import Normalization
    from ca2t_core.geometry.motion import MotionParams
    norm = Normalization.from_dict(gt["normalization"])
    link = prepared.obj.link(gt["link"])
    raw = link.mesh.vertices
    joint = prepared.obj.joints_of(gt["link"])[0]
    moved_raw = apply_motion(raw, joint.motion(gt["joint_value"]))
    moved_norm = apply_motion(norm.apply(raw), MotionParams.from_dict(gt["motion"]))
    assert np.allclose(norm.apply(moved_raw), moved_norm, atol=1e-5)


def test_object_points(prepared):
    d = rp.object_points(prepared, 0)
    assert d["shape_points"].shape == (2500, 3) and d["shape_points"].dtype == np.float32
    assert d["seg_points"].shape == (4096, 3) and d["seg_labels"].dtype == np.int16
    assert d["part_points"].shape == (3, 100, 3)
    assert list(d["link_names"]) == ["base", "link_0", "link_1"]
    assert list(d["link_parents"]) == [-1, 0, 0]
    # normalized: the rest state fills the unit box
    assert np.abs(d["shape_points"]).max() <= 0.5 + 1e-5
    assert np.ptp(d["shape_points"], axis=0).max() == pytest.approx(1.0, abs=0.02)
    # per-link rows lie on their link: the drawer's 100 points are inside its normalized box
    lo, hi = prepared.vertices[2].min(0), prepared.vertices[2].max(0)
    assert np.all((d["part_points"][2] >= lo - 1e-6) & (d["part_points"][2] <= hi + 1e-6))
    # labels agree with geometry for seg points of the door
    door = d["seg_points"][d["seg_labels"] == 1]
    lo, hi = prepared.vertices[1].min(0), prepared.vertices[1].max(0)
    assert len(door) > 50 and np.all((door >= lo - 1e-6) & (door <= hi + 1e-6))
    assert np.isclose(d["link_areas"].sum(),
                      sum(link.mesh.area() for link in prepared.obj.links) * prepared.normalization.scale ** 2)


def test_object_without_joints_is_refused():
    obj = ArticulatedObject("rock", "Rock", [Link("base", box([0, 0, 0], [1, 1, 1]))], [])
    with pytest.raises(rp.NoMovablePartError):
        rp.PreparedObject.from_object(obj)


def test_shards_are_disjoint_and_cover():
    names = [f"obj{i}" for i in range(11)]
    parts = [rp.shard_objects(names, i, 3) for i in range(3)]
    assert sorted(sum(parts, [])) == sorted(names)
    assert not set(parts[0]) & set(parts[1])
    assert rp.parse_shard("2/3") == (2, 3)
    for bad in ("3/3", "1", "a/b", "-1/2"):
        with pytest.raises(InputError):
            rp.parse_shard(bad)


def test_splits():
    ids = [rp.sample_id(f"o{i}", k) for i in range(20) for k in range(10)]
    s = rp.make_splits(ids, 0)
    assert sorted(s["i_split"]["train"] + s["i_split"]["val"]) == sorted(ids)
    assert len(s["i_split"]["val"]) == 20
    val_objects = {rp.object_of_sample(i) for i in s["o_split"]["val"]}
    assert len(val_objects) == 2
    assert not val_objects & {rp.object_of_sample(i) for i in s["o_split"]["train"]}
    assert s == rp.make_splits(list(reversed(ids)), 0)
    assert s != rp.make_splits(ids, 1)


def test_composite_uses_alpha_and_background():
    rgba = np.zeros((32, 32, 4), np.uint8)
    rgba[8:24, 8:24] = (200, 10, 10, 255)
    look = {"background": {"kind": "solid", "colors": [[0, 0.2, 0], [0, 0, 0]], "cells": 4, "grain": 0.0,
                           "seed": 1}, "exposure": 1.0, "blur": 0.0, "noise": 0.0}
    img = rp.composite(rgba, look, 0)
    assert tuple(img[16, 16]) == (200, 10, 10)
    assert img[0, 0, 1] > 100 and img[0, 0, 0] == 0  # linear 0.2 green is ~124 in sRGB
    for kind in rp.BACKGROUND_KINDS:
        look["background"]["kind"] = kind
        bg = rp.background_image(look["background"], 20, 30)
        assert bg.shape == (20, 30, 3) and 0 <= bg.min() and bg.max() <= 1


def test_render_shows_each_objects_own_joints_unless_asked(prepared):
    """``ca2t render`` without ``--joint-swap`` renders the authored joints (a real download is
    shown moving as it was modelled); ``--joint-swap 1`` gives other allowed joints."""
    import argparse
    import dataclasses
    p = argparse.ArgumentParser()
    rp.add_render_arguments(p)
    args = p.parse_args(["--objects", "o", "--out", "d", "--per-object", "1", "--seed", "1"])
    assert args.joint_swap == 0.0

    def authored(cfg, k):
        gt = json.loads(rp.ground_truth_json(rp.plan_sample(prepared, k, 1, cfg), {}))
        joint = prepared.obj.joints_of(gt["link"])[0]
        axis = np.asarray(gt["motion"]["axis"])
        return gt["motion"]["type"] == joint.type and abs(abs(axis @ np.asarray(joint.axis)) - 1) < 1e-6
    default = dataclasses.replace(Config(), joint_swap_share=args.joint_swap)
    assert all(authored(default, k) for k in range(40))
    swapped = dataclasses.replace(Config(), joint_swap_share=1.0)
    assert not all(authored(swapped, k) for k in range(40))
