"""``ca2t render --clutter`` in real Blender: the label mask against what Blender draws, under
occlusion, and the same images for the same seed."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ca2t_core.data.procedural.generator import generate_object
from ca2t_core.formats.partnet import write_object

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def objects_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("objects")
    for i, category in enumerate(("StorageFurniture", "Microwave", "Table")):
        write_object(generate_object(category, np.random.default_rng(20 + i), f"c{i}"), root / f"c{i}")
    return root


@pytest.fixture(scope="module")
def drawn(objects_dir, tmp_path_factory):
    """What Blender drew as the object (flat ID colours) next to the label masks, 3 x 12 samples."""
    out = tmp_path_factory.mktemp("id") / "id.npz"
    proc = subprocess.run([sys.executable, str(ROOT / "tests" / "clutter_support.py"), str(objects_dir), str(out),
                           "9", "12"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return dict(np.load(out))


def test_mask_is_what_blender_draws_in_a_room(drawn):
    object_px, mask = drawn["drawn"], drawn["mask"] > 0
    # the pixels Blender drew as the object, pooled over every image: edges differ by a pixel
    iou = (object_px & mask).sum() / (object_px | mask).sum()
    assert iou > 0.93, iou
    assert np.all(object_px.reshape(len(mask), -1).any(1))


def test_pixels_behind_a_distractor_are_background(drawn):
    occluded = drawn["occluded"]
    assert occluded.sum() >= 2  # this seed puts a distractor in front in a few images
    object_px, mask, alone = drawn["drawn"][occluded], drawn["mask"][occluded] > 0, drawn["mask_alone"][occluded] > 0
    hidden = alone & ~mask
    assert hidden.sum() > 200
    # where the mask says a distractor hides the object, Blender drew something else there
    assert (~object_px[hidden]).mean() > 0.9
    # and without the distractors in the z-buffer the mask would be clearly worse there
    iou = (object_px & mask).sum() / (object_px | mask).sum()
    iou_alone = (object_px & alone).sum() / (object_px | alone).sum()
    assert iou > iou_alone + 0.05, (iou, iou_alone)
    assert np.all(drawn["visible"][occluded] < 1.0)


def render(objects, out, *extra):
    return subprocess.run([sys.executable, "-m", "ca2t_core", "render", "--objects", str(objects), "--out", str(out),
                           "--per-object", "2", "--seed", "9", "--resolution", "64", "--clutter", "--quiet",
                           *extra], cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_same_seed_same_clutter_images(objects_dir, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        proc = render(objects_dir, out)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    files = sorted(p.relative_to(a) for p in (a / "samples").iterdir())
    assert len(files) == 3 * 2 * 3  # png, json, mask
    for rel in files:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
    for p in sorted((a / "samples").glob("*.json")):
        gt = json.loads(p.read_text())
        assert gt["clutter"]["walls"] and gt["clutter"]["distractors"]
        mask = np.asarray(Image.open(p.with_name(p.stem + "_mask.png")))
        ys, xs = np.nonzero(mask)
        assert gt["object_box"] == [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]
        assert 0.0 < gt["visible_share"] <= 1.0
