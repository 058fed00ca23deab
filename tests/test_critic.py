"""The joint critic: it trains and resumes (``ca2t train-critic``), its shipped weights load,
and on the bundled rendered example it ranks the true joint above a hinge on the wrong edge
and a slide the wrong way."""
import json
from pathlib import Path

import numpy as np
import pytest

from ca2t_core.formats.image_io import load_image
from ca2t_core.geometry.camera import CameraPose
from ca2t_core.geometry.motion import PRISMATIC, REVOLUTE, MotionParams
from ca2t_core.model.critic import DEFAULT_CRITIC_WEIGHTS, PHOTO_CRITIC_WEIGHTS, Critic
from ca2t_core.model.metrics import line_distance
from ca2t_core.refinement.hypothesis_view import VIEW_CHANNELS, draw_hypothesis, object_window, photo_view
from ca2t_core.refinement.joint_candidates import joint_candidates

from synthetic_data import make_dataset

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def example_scene(n=4096):
    """The bundled example's photo, its cabinet's points in the normalized frame with the
    door's mask, the true joint and the true camera."""
    from ca2t_core.data.procedural import generate_object
    from ca2t_core.geometry.sampling import sample_labeled
    meta = json.loads((EXAMPLES / "example.json").read_text())
    obj = generate_object(meta["category"], np.random.default_rng(meta["seed"]), "cabinet")
    mesh = obj.mesh()
    names = [link.name for link in obj.links]
    face_link = np.concatenate([np.full(len(link.mesh.faces), i) for i, link in enumerate(obj.links)])
    norm = meta["normalization"]
    v = (np.asarray(mesh.vertices) - np.asarray(norm["center"])) * norm["scale"]
    pts, lab = sample_labeled(v, np.asarray(mesh.faces), face_link, n, np.random.default_rng(0))
    door = lab == names.index(meta["link"])
    image = load_image(str(EXAMPLES / meta["photo"]), 128)
    return image, pts, door, MotionParams.from_dict(meta["motion_normalized"]).canonical(), \
        CameraPose.from_dict(meta["pose"])


def best_over_magnitudes(critic, photo, pts, moving, joint, pose, values):
    """The critic's best score of ``joint`` over the magnitudes ``values``, drawn in the photo's
    window as refinement draws it."""
    window = object_window(pts, pose)
    views = [draw_hypothesis(pts, moving, MotionParams(joint.type, joint.axis, joint.origin, m), pose,
                             window=window) for m in values]
    return float(critic.score(photo, np.stack(views)).max())


def test_the_shipped_critic_ranks_the_true_joint_of_a_rendered_sample_first():
    assert DEFAULT_CRITIC_WEIGHTS.is_file(), "the joint critic's weights are not installed"
    from ca2t_core.model.part_mask import PartMaskEstimator
    critic = Critic.load()
    assert critic.config.mask_channels == ("moving", "vacated")     # it reads the estimator's maps too
    critic.estimator = PartMaskEstimator.load()
    image, pts, door, truth, pose = example_scene()
    photo = critic.photo(image, pts, door.astype(np.int64), pose, object_window(pts, pose))
    true_score = best_over_magnitudes(critic, photo, pts, door, truth, pose, [truth.magnitude])
    cands = [c.motion for c in joint_candidates(pts[door], pts[~door])]
    # the hinge on the door's other vertical edge, turned either way, at any opening
    wrong_edge = [m for m in cands if m.type == REVOLUTE and abs(m.axis[2]) > 0.99
                  and line_distance(truth.origin, m.origin, m.axis) > 0.2]
    # a slide into the cabinet (the door's normal, pointing in)
    wrong_slide = [m for m in cands if m.type == PRISMATIC and m.axis[1] > 0.99]
    assert wrong_edge and wrong_slide
    revolute = np.radians([20, 45, 65, 90, 120])
    for m in wrong_edge:
        assert true_score > best_over_magnitudes(critic, photo, pts, door, m, pose, revolute)
    for m in wrong_slide:
        assert true_score > best_over_magnitudes(critic, photo, pts, door, m, pose, [0.06, 0.15, 0.3])


def test_the_drawing_puts_the_moving_part_where_the_joint_takes_it():
    image, pts, door, truth, pose = example_scene(2048)
    rest = draw_hypothesis(pts, door, MotionParams(truth.type, truth.axis, truth.origin, 0.0), pose)
    opened = draw_hypothesis(pts, door, truth, pose)
    assert rest.shape == opened.shape == (len(VIEW_CHANNELS), 64, 64)
    # at rest the drawn part is where it was; opened it has left part of that place
    assert np.array_equal(rest[0] > 0, rest[3] > 0)
    assert (opened[0] * opened[3]).sum() < 0.8 * opened[3].sum()
    # the door's pixels project where the true camera sees the opened door
    from ca2t_core.geometry.motion import apply_motion
    moved = apply_motion(pts[door], truth)
    uv, _ = pose.project(moved, 64, 64)
    hits = opened[0][np.clip(uv[:, 1].astype(int), 0, 63), np.clip(uv[:, 0].astype(int), 0, 63)]
    assert hits.mean() > 0.5


def test_train_critic_trains_resumes_and_exports(tmp_path):
    from ca2t_core.cli import main
    data = make_dataset(tmp_path / "data", n_objects=6, views=3, resolution=64)
    out = tmp_path / "critic.pt"
    args = ["train-critic", "--data", str(data), "--out", str(out), "--no-progress", "--threads", "1"]
    assert main(args + ["--max-steps", "2"]) == 0
    import torch
    first = torch.load(out, map_location="cpu", weights_only=False)
    assert first["state"]["step"] == 2
    assert main(args + ["--max-steps", "4", "--resume", "--export-fp16", str(tmp_path / "w.pt")]) == 0
    second = torch.load(out, map_location="cpu", weights_only=False)
    assert second["state"]["step"] == 4
    assert any(not torch.equal(first["model"][k], second["model"][k]) for k in first["model"]
               if first["model"][k].is_floating_point())
    log = [json.loads(line) for line in (tmp_path / "critic.log.jsonl").read_text().splitlines()]
    assert [r["event"] for r in log if r["event"] in ("config", "resume")] == ["config", "resume"]
    assert any(r["event"] == "val" and 0.0 <= r["val_top1"] <= 1.0 for r in log)
    critic = Critic.load(tmp_path / "w.pt")
    assert all(v.dtype == torch.float16 for v in torch.load(tmp_path / "w.pt", weights_only=True)["model"].values()
               if v.is_floating_point())
    scores = critic.score(np.zeros((3, 64, 64), np.float32), np.zeros((5, 4, 64, 64), np.float32))
    assert scores.shape == (5,) and np.isfinite(scores).all()


def test_a_missing_or_broken_critic_file_is_a_weights_error(tmp_path):
    from ca2t_core.errors import WeightsError
    with pytest.raises(WeightsError, match="train-critic"):
        Critic.load(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(WeightsError, match="not a joint-critic file"):
        Critic.load(bad)


def test_critic_rank_adds_the_weighted_mask_score_and_takes_off_the_weighted_prior():
    """The combined score of a re-ranked hypothesis is its best critic logit + render_weight *
    mask score - prior_weight * prior, the order follows it, and hypotheses past
    ``critic_hypotheses`` keep render-and-compare's order after the checked ones."""
    import dataclasses
    from types import SimpleNamespace

    from ca2t_core.refinement.refine import DEFAULT_SETTINGS, Hypothesis, critic_rank

    class Counting:    # the k-th drawing scores -k / 100: each hypothesis' best is its first drawing
        config = SimpleNamespace(size=32)

        def photo(self, image, points, labels, pose, window):
            return photo_view(image, 32, window)

        def score(self, photo, views):
            assert photo.shape == (3, 32, 32) and views.shape[1:] == (4, 32, 32)
            return -0.01 * np.arange(len(views), dtype=np.float64)

    rng = np.random.default_rng(0)
    points = rng.uniform(-0.5, 0.5, (600, 3))
    labels = (points[:, 0] > 0.2).astype(np.int64)       # link 1: a slab on the right
    pose = CameraPose(20.0, 15.0, 0.0, 40.0, 2.5)
    door = np.array([False, True])
    joint = MotionParams(REVOLUTE, (0, 0, 1), (0.5, -0.5, 0), 0.8)

    def hyp(render, prior):
        return Hypothesis(door.copy(), joint, pose, score=0.0, render_score=render, prior=prior)
    # render-and-compare's order (the critic alone would keep it); the mask and prior terms
    # (weights 7 and 0.5) decide the new one
    hyps = [hyp(0.1, 0.0), hyp(0.5, 8.0), hyp(2.0, 0.0), hyp(3.0, 0.0)]
    settings = dataclasses.replace(DEFAULT_SETTINGS, critic_hypotheses=3)
    image = np.full((64, 64, 3), 128, np.uint8)
    ranked = critic_rank(Counting(), image, points, labels, list(hyps), render_weight=7.0, prior_weight=0.5,
                         settings=settings)
    checked = ranked[:3]
    for h in checked:
        assert h.score == pytest.approx(h.extra["critic"] + 7.0 * h.render_score - 0.5 * h.prior)
    assert [h.score for h in checked] == sorted((h.score for h in checked), reverse=True)
    assert ranked[3] is hyps[3] and "critic" not in hyps[3].extra      # past the checked ones: not re-scored
    # the mask term lifts the third above the first two, the prior term drops the second below the first
    assert checked[0] is hyps[2] and checked[1] is hyps[0] and checked[2] is hyps[1]


def _random_estimator(seed=0):
    import torch

    from ca2t_core.model.part_mask import MaskNetConfig, PartMaskEstimator, build_mask_net
    torch.manual_seed(seed)
    return PartMaskEstimator(build_mask_net(MaskNetConfig()), MaskNetConfig())


def test_a_critic_widened_for_mask_channels_scores_as_before_until_trained():
    """``widened_state`` gives the new mask inputs zero weights: on the example, the widened
    critic reading the photo and an estimator's maps scores every hypothesis exactly as the
    shipped critic reading the photo alone; the maps it reads are the estimator's, in the
    critic's window."""
    import dataclasses

    from ca2t_core.model.critic import _build, critic_photo, widened_state
    from ca2t_core.model.part_mask import estimator_inputs
    shipped = Critic.load(PHOTO_CRITIC_WEIGHTS)
    wide_config = dataclasses.replace(shipped.config, mask_channels=("moving", "vacated"))
    model = _build(wide_config)
    model.load_state_dict(widened_state(shipped.model.state_dict(), shipped.config, wide_config))
    wide = Critic(model, wide_config)
    wide.estimator = _random_estimator()
    image, pts, door, truth, pose = example_scene()
    labels = door.astype(np.int64)
    window = object_window(pts, pose)
    photo = wide.photo(image, pts, labels, pose, window)
    assert photo.shape == (5, 64, 64)
    assert np.array_equal(photo[:3], photo_view(image, window=window))
    _, p, d = estimator_inputs(image, pts, labels, pose, 64, window)
    expected = 1 / (1 + np.exp(-wide.estimator.logits(p[None], d[None])[0]))
    assert np.allclose(photo[3:], expected[[1, 2]], atol=1e-6)
    assert np.array_equal(photo, critic_photo(image, pts, labels, pose, window, wide_config, wide.estimator))
    views = np.stack([draw_hypothesis(pts, door, MotionParams(truth.type, truth.axis, truth.origin, m), pose,
                                      window=window) for m in (0.3, 0.9, 1.4)])
    assert np.allclose(wide.score(photo, views), shipped.score(photo[:3], views), atol=1e-5)
    wide.estimator = None     # a critic that reads masks, without an estimator: refused with the reason
    from ca2t_core.errors import WeightsError
    with pytest.raises(WeightsError, match="estimator"):
        wide.photo(image, pts, labels, pose, window)


def test_train_critic_with_mask_channels_starts_from_a_critic_and_resumes_only_with_them(tmp_path):
    import torch

    from ca2t_core.cli import main
    from ca2t_core.model.part_mask_train import export_fp16
    data = make_dataset(tmp_path / "data", n_objects=6, views=3, resolution=64)
    est = _random_estimator(1)
    masks = tmp_path / "masks.pt"
    export_fp16({"model": est.model.state_dict(), "config": est.config.to_dict()}, masks)
    out = tmp_path / "critic.pt"
    base = ["train-critic", "--data", str(data), "--out", str(out), "--no-progress", "--threads", "1"]
    args = base + ["--mask-estimator", str(masks), "--mask-channels", "moving", "vacated"]
    assert main(args + ["--max-steps", "2", "--init", str(PHOTO_CRITIC_WEIGHTS), "--lr", "0.0003"]) == 0
    ck = torch.load(out, map_location="cpu", weights_only=False)
    assert ck["config"]["mask_channels"] == ["moving", "vacated"]
    assert ck["model"]["features.0.weight"].shape[1] == 3 + 2 + 4
    shipped = Critic.load(PHOTO_CRITIC_WEIGHTS)
    w, w0 = ck["model"]["features.0.weight"], shipped.model.state_dict()["features.0.weight"]
    assert torch.allclose(w[:, :3], w0[:, :3], atol=0.02) and torch.allclose(w[:, 5:], w0[:, 3:], atol=0.02)
    log = [json.loads(line) for line in (tmp_path / "critic.log.jsonl").read_text().splitlines()]
    assert log[0]["lr"] == 0.0003 and log[0]["mask_estimator"] == str(masks)
    assert main(base + ["--max-steps", "3", "--resume"]) == 1       # resumed without its estimator: refused
    assert torch.load(out, map_location="cpu", weights_only=False)["state"]["step"] == 2
    assert main(args + ["--max-steps", "3", "--resume"]) == 0
    assert main(base + ["--mask-channels", "moving"]) == 1          # channels without an estimator


def test_the_predictor_pairs_the_shipped_critic_with_the_estimator_and_falls_back_without_it():
    """The shipped critic reads the shipped estimator's maps; with the estimator off the default
    is the shipped critic that reads the photo alone, and a critic named by path that needs an
    estimator gets none and says so when it is used."""
    from ca2t_core.errors import WeightsError
    from ca2t_core.model.predictor import Predictor
    paired = Predictor()
    assert paired.critic.config.mask_channels and paired.critic.estimator is paired.mask_estimator is not None
    alone = Predictor(mask_estimator=False)
    assert alone.critic.config.mask_channels == () and alone.critic.path == PHOTO_CRITIC_WEIGHTS
    named = Predictor(critic=DEFAULT_CRITIC_WEIGHTS, mask_estimator=False)
    image, pts, door, truth, pose = example_scene()
    with pytest.raises(WeightsError, match="estimator"):
        named.critic.photo(image, pts, door.astype(np.int64), pose, object_window(pts, pose))
