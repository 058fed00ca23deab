"""The rendered-dataset reader: image cache, targets, view groups."""
import json

import numpy as np
import pytest

from ca2t_core.config import preset
from ca2t_core.data.dataset import RenderedDataset, ViewGroups, collate_groups, load_split
from ca2t_core.errors import InputError
from ca2t_core.geometry.pose_bins import decode_poses

from synthetic_data import make_dataset


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("ds"), n_objects=4, views=3, resolution=40)


def test_image_cache_built_once_and_rebuilt_when_samples_change(data_dir, tmp_path):
    cfg = preset("tiny")
    ids = load_split(data_dir, "o_split", "train")
    d = RenderedDataset(data_dir, cfg, ids, cache_dir=tmp_path, progress=False)
    cache = tmp_path / f"images_{cfg.resolution}.npy"
    assert np.load(cache, mmap_mode="r").shape == (12, cfg.resolution, cfg.resolution, 3)
    assert d.image(0).dtype == np.uint8 and d.image(0).shape == (cfg.resolution, cfg.resolution, 3)
    mtime = cache.stat().st_mtime_ns
    RenderedDataset(data_dir, cfg, ids, cache_dir=tmp_path, progress=False)
    assert cache.stat().st_mtime_ns == mtime            # valid cache is reused
    # remove one sample: the cache no longer matches the sample list and is rebuilt
    victim = sorted((data_dir / "samples").glob("*.json"))[-1]
    png = victim.with_suffix(".png")
    saved = victim.read_text(), png.read_bytes()
    victim.unlink(), png.unlink()
    try:
        RenderedDataset(data_dir, cfg, ids[:3], cache_dir=tmp_path, progress=False)
        assert np.load(cache, mmap_mode="r").shape[0] == 11
    finally:
        victim.write_text(saved[0]), png.write_bytes(saved[1])


def test_targets_follow_the_sample_json(data_dir, tmp_path):
    cfg = preset("tiny")
    ids = load_split(data_dir, "i_split", "train")
    d = RenderedDataset(data_dir, cfg, ids, cache_dir=tmp_path, progress=False)
    # pose bins decode back to the angles
    assert np.allclose(decode_poses(d.pose_bins, d.pose_offsets, cfg), d.angles, atol=1e-6)
    for i, sid in enumerate(ids):
        meta = json.loads((data_dir / "samples" / f"{sid}.json").read_text())
        obj = d.objects[d.object_index[i]]
        moving = d.seg_target(i, obj.seg_labels)
        expected = np.array([obj.link_names[label] in meta["moving_links"] for label in obj.seg_labels])
        assert np.array_equal(moving.astype(bool), expected)
        assert 0 < moving.mean() < 1
    prism = d.motion_type == 1
    assert np.allclose(d.magnitude_target[prism], d.magnitude[prism] * cfg.prismatic_magnitude_scale)


def test_negative_magnitude_becomes_canonical(data_dir, tmp_path):
    cfg = preset("tiny")
    sid = load_split(data_dir, "o_split", "val")[0]
    p = data_dir / "samples" / f"{sid}.json"
    original = p.read_text()
    meta = json.loads(original)
    meta["motion"]["magnitude"] = -abs(meta["motion"]["magnitude"])
    axis = np.array(meta["motion"]["axis"])
    p.write_text(json.dumps(meta))
    try:
        d = RenderedDataset(data_dir, cfg, [sid], cache_dir=tmp_path, progress=False)
        assert d.magnitude[0] > 0 and np.allclose(d.axis[0], -axis)
    finally:
        p.write_text(original)


def test_view_groups_hold_one_object_and_are_reproducible(data_dir, tmp_path):
    cfg = preset("tiny")
    d = RenderedDataset(data_dir, cfg, None, cache_dir=tmp_path, progress=False)
    g = ViewGroups(d, seed=3)
    g.set_epoch(1)
    for item in (g[j] for j in range(len(g))):
        assert len(set(d.object_index[item["index"]])) == 1
        assert len(item["index"]) <= cfg.views_per_object
    batch = collate_groups([g[0], g[1]])
    assert batch["shape_points"].shape == (2, cfg.shape_points, 3)
    assert batch["query_points"].shape == (len(batch["index"]), cfg.seg_points, 3)
    assert np.array_equal(batch["image_object"], np.repeat([0, 1], [len(g[0]["index"]), len(g[1]["index"])]))
    again = ViewGroups(d, seed=3)
    again.set_epoch(1)
    assert np.array_equal(again[2]["query_points"], g[2]["query_points"])
    again.set_epoch(2)
    assert not all(np.array_equal(a, b) for a, b in zip(again.groups, g.groups, strict=True)) or \
        not np.array_equal(again[0]["query_points"], g[0]["query_points"])


def test_bad_split_and_missing_folder_raise_input_errors(data_dir, tmp_path):
    with pytest.raises(InputError, match="split"):
        load_split(data_dir, "x_split", "train")
    with pytest.raises(InputError, match="samples"):
        RenderedDataset(tmp_path, preset("tiny"))
