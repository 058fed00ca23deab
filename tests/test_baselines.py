"""RandMot and FreqMot (paper Sec. 4.2) from training-set statistics."""
import numpy as np
import pytest

from ca2t_core.config import preset
from ca2t_core.data.dataset import RenderedDataset, load_split
from ca2t_core.model.baselines import (
    FreqMot,
    RandMot,
    baseline_statistics,
    kmeans,
    most_frequent_cluster_mean,
    moving_area_shares,
)

from synthetic_data import make_dataset


@pytest.fixture(scope="module")
def train_data(tmp_path_factory):
    d = tmp_path_factory.mktemp("base")
    root = make_dataset(d / "data", n_objects=6, views=10, resolution=24, seed=5)
    return RenderedDataset(root, preset("tiny"), load_split(root, "o_split", "train"), images=False)


def test_most_frequent_cluster_mean_finds_the_big_cluster():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal([0, 0, 1], 0.02, (70, 3)), rng.normal([1, 0, 0], 0.02, (30, 3)),
                        rng.normal([0, 1, 0], 0.02, (20, 3))])
    assert np.allclose(most_frequent_cluster_mean(x, 3), [0, 0, 1], atol=0.02)
    centers, labels = kmeans(x, 3)
    assert sorted(np.bincount(labels).tolist()) == [20, 30, 70]


def test_freqmot_statistics_follow_the_training_set(train_data):
    s = baseline_statistics(train_data, preset("tiny"))
    f = s["freqmot"]
    top = np.bincount(train_data.motion_type).argmax()
    assert f["type"] == ("revolute", "prismatic")[top]
    of_top = train_data.motion_type == top
    # the synthetic axes per type are all one direction, so the cluster mean is that direction
    assert np.allclose(f["axis"], train_data.axis[of_top][0], atol=1e-6)
    mags = train_data.magnitude[of_top]
    assert mags.min() <= f["magnitude"] <= mags.max()
    shares = moving_area_shares(train_data)
    assert shares.min() <= f["part_share"] <= shares.max()
    assert s["train_samples"] == len(train_data)


def test_freqmot_picks_the_part_of_the_usual_size(train_data):
    s = baseline_statistics(train_data, preset("tiny"))
    fm = FreqMot(s)
    shares = np.array([0.7, s["freqmot"]["part_share"] + 0.01, 0.05, 0.9])
    p = fm.predict(shares, np.random.default_rng(0))
    assert p.moving_parts.tolist() == [False, True, False, False]
    assert p.motion.type == s["freqmot"]["type"]
    # a random pose: different draws differ
    poses = {tuple(fm.predict(shares, np.random.default_rng(i)).angles) for i in range(10)}
    assert len(poses) > 1


def test_randmot_draws_training_labels_and_random_parts(train_data):
    s = baseline_statistics(train_data, preset("tiny"))
    rm = RandMot(s)
    rng = np.random.default_rng(0)
    chosen = set()
    train_mags = np.round(train_data.magnitude, 5)
    for _ in range(60):
        p = rm.predict(np.ones(3) / 3, rng)
        assert p.moving_parts.sum() == 1
        chosen.add(int(np.flatnonzero(p.moving_parts)[0]))
        assert np.isclose(train_mags, p.motion.magnitude, atol=1e-5).any()
    assert chosen == {0, 1, 2}
