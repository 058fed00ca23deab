"""The moving-part mask estimator: its drawing of the rest state lands where the camera sees the
points, its window maps back onto the photo, and ``ca2t train-mask`` trains, resumes, exports and
loads (and refuses a checkpoint that would run code)."""
import json
import os
import pickle

import numpy as np
import pytest
from PIL import Image

from ca2t_core.errors import WeightsError
from ca2t_core.geometry.camera import CameraPose
from ca2t_core.model import part_mask
from ca2t_core.model.part_mask import PartMaskEstimator, draw_rest, estimator_inputs, from_window
from ca2t_core.model.part_mask_train import _crop_labels
from ca2t_core.refinement.hypothesis_view import Window

from synthetic_data import make_dataset


def _two_boxes(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    body = rng.uniform([-0.4, -0.3, -0.4], [0.4, 0.3, 0.4], (n, 3))
    door = rng.uniform([-0.35, -0.36, -0.3], [0.0, -0.32, 0.3], (n // 3, 3))
    return np.concatenate([body, door]), np.repeat([0, 1], [n, n // 3])


def test_the_drawing_lands_where_the_camera_projects_the_points():
    pts, lab = _two_boxes()
    pose = CameraPose(25.0, 15.0, 5.0, 40.0, 2.6)
    window = Window(0.1, 0.05, 0.8)
    maps = draw_rest(pts, lab, pose, 64, window)
    assert maps.shape == (len(part_mask.DRAWING_CHANNELS), 64, 64)
    uv, _ = pose.project(pts, 1, 1)
    px = ((uv - [window.u0, window.v0]) / window.side * 64).astype(int)
    inside = ((px >= 0) & (px < 64)).all(1)
    assert maps[0][px[inside, 1], px[inside, 0]].mean() == 1.0       # every point's pixel is on the object
    assert 0.05 < maps[0].mean() < 0.9
    assert (maps[1][maps[0] > 0] > 0).all() and (maps[1][maps[0] == 0] == 0).all()
    # part edges: only where the door's pixels meet the body's, none for one part alone
    assert maps[2].sum() > 0
    assert draw_rest(pts, np.zeros_like(lab), pose, 64, window)[2].sum() == 0


def test_a_window_pasted_back_covers_its_square_of_the_photo():
    window = Window(0.25, 0.5, 0.5)
    full = from_window(np.ones((1, 32, 32), np.float32), window, 64)[0]
    assert np.allclose(full[32:, 16:48], 1.0)            # rows 32..63, columns 16..47
    assert full[:31].max() == 0 and full[:, :15].max() == 0 and full[:, 49:].max() == 0
    # and a label mask cropped to a window then pasted back is the mask there
    labels = np.zeros((128, 128), np.uint8)
    labels[70:110, 40:80] = 2
    crop = _crop_labels(labels, window, 64)
    back = from_window((crop == 2)[None].astype(np.float32), window, 128)[0] > 0.5
    assert (back == (labels == 2)).mean() > 0.99
    assert (_crop_labels(labels, Window(-0.5, 0.0, 1.0), 64)[:, :30] == 255).all()   # off the photo: unknown


def _with_label_masks(root):
    for png in (root / "samples").glob("*.png"):
        img = np.asarray(Image.open(png))
        labels = np.where(img.min(2) > 200, 2, 1).astype(np.uint8)
        Image.fromarray(labels).save(png.with_name(png.stem + "_mask.png"))
    return root


def test_train_mask_trains_resumes_exports_and_loads(tmp_path):
    import torch

    from ca2t_core.cli import main
    data = _with_label_masks(make_dataset(tmp_path / "data", n_objects=4, views=3, resolution=64))
    out = tmp_path / "mask.pt"
    args = ["train-mask", "--data", str(data), "--out", str(out), "--no-progress", "--threads", "1"]
    assert main(args + ["--max-steps", "2"]) == 0
    first = torch.load(out, map_location="cpu", weights_only=True)
    assert first["state"]["step"] == 2
    rooms = _with_label_masks(make_dataset(tmp_path / "rooms", n_objects=3, views=2, resolution=64, seed=3))
    assert main(args + ["--data", str(rooms), "--max-steps", "4", "--resume", "--export-fp16",
                        str(tmp_path / "w.pt")]) == 0
    second = torch.load(out, map_location="cpu", weights_only=True)
    assert second["state"]["step"] == 4 and second["state"]["runs"] == 2
    assert any(not torch.equal(first["model"][k], second["model"][k]) for k in first["model"]
               if first["model"][k].is_floating_point())
    log = [json.loads(line) for line in (tmp_path / "mask.log.jsonl").read_text().splitlines()]
    assert [r["event"] for r in log if r["event"] in ("config", "resume")] == ["config", "resume"]
    resumed = [r for r in log if r["event"] == "resume"][0]
    assert log[0]["train_images"] == 6 and resumed["train_images"] == 8   # + one train object x 2 views
    assert any(r["event"] == "val" and 0.0 <= r["val_moving_iou"] <= 1.0 for r in log)
    estimator = PartMaskEstimator.load(tmp_path / "w.pt")
    pts, lab = _two_boxes()
    image = np.full((128, 128, 3), 90, np.uint8)
    maps = estimator.estimate(image, pts, lab, CameraPose(20.0, 10.0, 0.0, 40.0, 2.6))
    assert maps.image.shape == (len(part_mask.MASK_CHANNELS), 128, 128) and maps.in_window.shape == (3, 64, 64)
    assert ((maps.image >= 0) & (maps.image <= 1)).all()


def test_train_mask_resume_never_runs_code_from_the_checkpoint(tmp_path):
    from ca2t_core.cli import main
    data = _with_label_masks(make_dataset(tmp_path / "data", n_objects=4, views=2, resolution=64))
    marker = tmp_path / "ran"

    class Bomb:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))
    out = tmp_path / "mask.pt"
    out.write_bytes(pickle.dumps({"format": "x", "payload": Bomb()}))
    code = main(["train-mask", "--data", str(data), "--out", str(out), "--resume", "--max-steps", "1",
                 "--no-progress"])
    assert code != 0 and not marker.exists()


def test_inputs_use_the_object_window_of_the_camera():
    pts, lab = _two_boxes()
    pose = CameraPose(-30.0, 20.0, 0.0, 40.0, 2.6)
    image = np.zeros((128, 128, 3), np.uint8)
    window, photo, drawing = estimator_inputs(image, pts, lab, pose)
    assert photo.shape == (3, 64, 64) and drawing.shape == (3, 64, 64)
    # the window frames the object: its drawing touches neither border band of the window much
    assert drawing[0, :4].sum() == 0 and drawing[0, -4:].sum() == 0
    with pytest.raises(WeightsError):
        PartMaskEstimator.load(os.devnull)
