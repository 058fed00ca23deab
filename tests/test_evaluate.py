"""``ca2t evaluate``'s image-use study: part_acc, the grey-image ablation, batched inference that
gives what per-sample inference gives, and the camera-noise option of pixel-aligned models."""
import json

import numpy as np
import pytest

from ca2t_core.data.dataset import RenderedDataset, load_split
from ca2t_core.model import evaluate as ev
from ca2t_core.model.predictor import Predictor

from synthetic_data import make_dataset


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny pixel-aligned model with mask heads trained a few steps on the synthetic set."""
    from ca2t_core.cli import main
    root = tmp_path_factory.mktemp("eval")
    data = make_dataset(root / "data", n_objects=6, views=4, resolution=32)
    out = root / "m.pt"
    assert main(["train", "--data", str(data), "--out", str(out), "--preset", "tiny", "--max-steps", "3",
                 "--no-progress", "--threads", "1", "--set", "pixel_aligned=true",
                 "--set", "lambda_mask=1.0"]) == 0
    return data, out


def test_table_has_part_acc_and_batches_agree_with_single_samples(trained):
    data_dir, ck = trained
    predictor = Predictor(ck, refine="raw")
    data = RenderedDataset(data_dir, predictor.config, load_split(data_dir, "all", "val"), images=False)
    one, _ = ev.evaluate(data, predictor, progress=False, batch_size=1)
    many, _ = ev.evaluate(data, predictor, progress=False, batch_size=7)
    for m in ev.METHODS:
        for key in ("part_acc", "axis_median_deg", "type_acc", "axis_err_deg", "seg_acc"):
            assert 0 <= one[m][key] <= (1 if key in ("part_acc", "type_acc", "seg_acc") else 180)
            assert one[m][key] == pytest.approx(many[m][key], abs=1e-4), (m, key)
    # part_acc counts exact sets: it never exceeds the share of samples with every point right
    grey, _ = ev.evaluate(data, predictor, progress=False, grey=True)
    assert grey["ca2t"]["n"] == one["ca2t"]["n"]


def test_grey_images_reach_the_network_as_flat_grey(trained, monkeypatch):
    data_dir, ck = trained
    predictor = Predictor(ck, refine="raw")
    data = RenderedDataset(data_dir, predictor.config, load_split(data_dir, "all", "val"), images=False)
    seen = []
    real = predictor.predict_points_batch

    def spy(images, *rest, **kw):
        seen.extend(np.asarray(im) for im in images)
        return real(images, *rest, **kw)

    monkeypatch.setattr(predictor, "predict_points_batch", spy)
    ev.evaluate(data, predictor, progress=False, grey=True)
    assert seen and all(im.min() == im.max() == ev.GREY for im in seen)


def test_pixel_aligned_predictions_carry_masks_and_follow_the_camera(trained):
    data_dir, ck = trained
    predictor = Predictor(ck, refine="raw")
    data = RenderedDataset(data_dir, predictor.config, load_split(data_dir, "all", "val"), images=False)
    exact, _ = ev.evaluate(data, predictor, progress=False, camera_noise=0.0)
    noisy, _ = ev.evaluate(data, predictor, progress=False, camera_noise=60.0)
    assert exact["ca2t"]["n"] == noisy["ca2t"]["n"]
    assert exact["ca2t"] != noisy["ca2t"], "the camera the photo is read with changes the answer"
    obj = data.objects[0]
    pp = predictor.predict_points(np.zeros((40, 40, 3), np.uint8), obj.shape_points[:128],
                                  obj.shape_labels[:128], obj.seg_points[:50], obj.seg_labels[:50])
    r = predictor.config.resolution
    assert pp.object_mask.shape == pp.part_mask.shape == (r, r)
    assert 0 <= pp.object_mask.min() and pp.part_mask.max() <= 1


def test_cli_writes_the_new_keys(trained, tmp_path):
    data_dir, ck = trained
    from ca2t_core.cli import main
    out = tmp_path / "t.json"
    assert main(["evaluate", "--data", str(data_dir), "--checkpoint", str(ck), "--split", "all", "--json",
                 str(out), "--no-refine", "--image-ablation", "grey", "--batch-size", "5", "--no-progress",
                 "--threads", "1"]) == 0
    table = json.loads(out.read_text())
    assert {"ca2t", "randmot", "freqmot"} <= set(table)
    assert "part_acc" in table["ca2t"] and table["settings"]["image_ablation"] == "grey"


def test_missing_samples_are_named_and_counted(trained, tmp_path, capsys):
    """A split that lists samples gone from samples/ says so (count and first ids) and carries
    the count into the JSON's settings; with every one gone it refuses."""
    import shutil

    from ca2t_core.cli import main
    data_dir, ck = trained
    data = tmp_path / "data"
    shutil.copytree(data_dir, data, ignore=shutil.ignore_patterns("cache"))
    val = json.loads((data / "splits.json").read_text())["o_split"]["val"]
    gone = val[1]
    (data / "samples" / f"{gone}.png").unlink()
    out = tmp_path / "t.json"
    argv = ["evaluate", "--data", str(data), "--checkpoint", str(ck), "--json", str(out), "--no-refine",
            "--no-progress", "--threads", "1"]
    capsys.readouterr()
    assert main(argv) == 0
    err = capsys.readouterr().err
    warning = [line for line in err.splitlines() if "warning" in line]
    assert len(warning) == 1
    assert f"1 of the {len(val)} o_split val samples" in warning[0] and gone in warning[0]
    table = json.loads(out.read_text())
    assert table["settings"]["missing_samples"] == 1
    assert table["ca2t"]["n"] == len(val) - 1
    for sid in val:
        (data / "samples" / f"{sid}.json").unlink(missing_ok=True)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert f"error: none of the {len(val)} o_split val samples" in err and val[0] in err
    assert "Traceback" not in err


def test_mask_heads_are_scored_against_the_label_masks(tmp_path):
    """The 2D heads' IoU: a prediction equal to the label mask scores 1, the object's mask in
    place of the part's scores the part's share of it; no mask file: nothing to score (grey
    photos: see the label-mask test below)."""
    from types import SimpleNamespace

    from PIL import Image

    from ca2t_core.data.dataset import read_label_mask
    labels = np.zeros((128, 128), np.uint8)
    labels[32:96, 32:96] = 1
    labels[32:96, 32:48] = 2          # a quarter of the object moves
    (tmp_path / "samples").mkdir()
    Image.fromarray(labels).save(tmp_path / "samples" / "s_mask.png")
    read = read_label_mask(tmp_path, "s")
    assert np.array_equal(read, labels) and read_label_mask(tmp_path, "s", 32).shape == (32, 32)
    obj, part = (labels > 0).astype(np.float32), (labels == 2).astype(np.float32)
    ious = {"object": [], "part": []}
    ev._score_masks(ious, SimpleNamespace(object_mask=obj, part_mask=part), read)
    ev._score_masks(ious, SimpleNamespace(object_mask=obj, part_mask=obj), read)
    assert ious["object"] == [1.0, 1.0] and ious["part"][0] == 1.0
    assert ious["part"][1] == pytest.approx(0.25)
    assert read_label_mask(tmp_path, "none") is None


def test_refinement_can_score_against_the_label_masks(trained, tmp_path, monkeypatch):
    """--refine-masks labels hands each sample's label mask to render-and-compare (object and
    moving part); a sample without one is named in the error."""
    import shutil

    from PIL import Image

    from ca2t_core.errors import InputError
    data_dir, ck = trained
    data_copy = tmp_path / "data"
    shutil.copytree(data_dir, data_copy, ignore=shutil.ignore_patterns("cache"))
    predictor = Predictor(ck, refine="raw")
    ids = load_split(data_copy, "all", "val")[:2]
    data = RenderedDataset(data_copy, predictor.config, ids, images=False)
    with pytest.raises(InputError, match=ids[0]):
        ev.evaluate(data, predictor, progress=False, refine="full", label_masks=True)
    labels = np.zeros((40, 40), np.uint8)
    labels[10:30, 10:30] = 1
    labels[10:30, 10:15] = 2
    for sid in ids:
        Image.fromarray(labels).save(data_copy / "samples" / f"{sid}_mask.png")
    seen = []
    real = predictor.refine_points

    def spy(*args, **kw):
        seen.append(args[-2:])
        return real(*args, **kw)
    monkeypatch.setattr(predictor, "refine_points", spy)
    table, _ = ev.evaluate(data, predictor, progress=False, refine="full", label_masks=True)
    assert table["ca2t"]["n"] == 2 and len(seen) == 2
    obj, part = seen[0]
    assert obj.sum() == 400 and part.sum() == 100
    # the mask heads are scored where the samples have masks, never on grey photos
    assert 0 <= table["ca2t"]["object_mask_iou"] <= 1 and 0 <= table["ca2t"]["part_mask_iou"] <= 1
    grey, _ = ev.evaluate(data, predictor, progress=False, grey=True)
    assert grey["ca2t"]["object_mask_iou"] is None


def test_success_keys_and_the_oracle_rungs(trained, tmp_path):
    """``success`` / ``@3`` / ``@10`` and ``candidate_recall`` are in the JSON for every method
    where they apply; ``--oracle part`` makes the true moving parts the only set tried (Part =
    100%), ``--oracle camera`` the true camera (pose right in every sample)."""
    data_dir, ck = trained
    from ca2t_core.cli import main
    out = tmp_path / "o.json"
    assert main(["evaluate", "--data", str(data_dir), "--checkpoint", str(ck), "--split", "all", "--json",
                 str(out), "--max-samples", "4", "--no-progress", "--threads", "1", "--oracle", "part",
                 "--oracle", "camera", "--critic", "none"]) == 0
    table = json.loads(out.read_text())
    row = table["ca2t"]
    for key in ev.SUCCESS_KEYS:
        assert 0.0 <= row[key] <= 1.0
    assert row["success"] <= row["success_top3"] <= row["success_top10"]
    assert 0.0 <= table["freqmot"]["success"] <= 1.0
    assert row["part_acc"] == 1.0 and row["pose_acc30"] == 1.0
    assert table["settings"]["oracle"] == ["camera", "part"] and table["settings"]["critic"] is None
    # the network alone has one answer: its @3 and @10 are its @1
    out2 = tmp_path / "raw.json"
    assert main(["evaluate", "--data", str(data_dir), "--checkpoint", str(ck), "--split", "all", "--json",
                 str(out2), "--max-samples", "4", "--no-progress", "--threads", "1", "--no-refine"]) == 0
    raw = json.loads(out2.read_text())["ca2t"]
    assert raw["success"] == raw["success_top3"] == raw["success_top10"]


def test_grid_png_has_a_row_per_kept_sample_and_three_panels(trained, tmp_path):
    """``--grid PNG``: a picture 3 panels wide (input, ground truth, prediction; 192 px each)
    with one 192 px row per kept sample (up to 8, evenly spaced) under a 20 px title band, the
    input photo in the first panel and the moving points red; the folder is made, no temporary
    is left."""
    from PIL import Image

    from ca2t_core.cli import main
    data_dir, ck = trained
    grid = tmp_path / "new" / "grid.png"
    table = tmp_path / "t.json"
    assert main(["evaluate", "--data", str(data_dir), "--checkpoint", str(ck), "--split", "all", "--json",
                 str(table), "--max-samples", "3", "--no-refine", "--no-progress", "--threads", "1",
                 "--grid", str(grid)]) == 0
    n = json.loads(table.read_text())["ca2t"]["n"]
    assert n == 3
    picture = Image.open(grid)
    assert picture.format == "PNG" and picture.mode == "RGB"
    assert picture.size == (3 * 192, n * 192 + 20)
    assert sorted(p.name for p in grid.parent.iterdir()) == ["grid.png"]
    a = np.asarray(picture).astype(int)
    assert (a[:20] < 128).all(axis=2).any(), "the titles are drawn in the band on top"
    red = (a[..., 0] == 220) & (a[..., 1] == 40) & (a[..., 2] == 40)
    grey_points = (a == 140).all(axis=2)
    for r in range(n):
        row = slice(20 + r * 192, 20 + (r + 1) * 192)
        photo = a[row, :192]
        assert photo.std() > 1 and not (photo == 255).all(), f"row {r}: the input photo is pasted"
        truth, prediction = (slice(192 * j, 192 * (j + 1)) for j in (1, 2))
        assert red[row, truth].any() and grey_points[row, truth].any(), f"row {r}: moving red, static grey"
        assert (red[row, prediction] | grey_points[row, prediction]).any(), f"row {r}: the prediction is drawn"
