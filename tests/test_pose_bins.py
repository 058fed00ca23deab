"""Pose bins: 24/12/24 bins with offsets around the bin centre, wrap-around, round trips."""
import numpy as np
import pytest

from ca2t_core.config import Config
from ca2t_core.geometry.pose_bins import bin_centers, bin_widths, decode_pose, decode_poses, encode_pose, encode_poses

CFG = Config()


def test_bin_layout_follows_config():
    np.testing.assert_allclose(bin_widths(CFG), [15.0, 15.0, 15.0])
    az, el, ip = bin_centers(CFG)
    assert (len(az), len(el), len(ip)) == (24, 12, 24)
    assert az[0] == -172.5 and el[0] == -82.5 and el[-1] == 82.5
    cfg = Config(azimuth_bins=8, elevation_bins=6, inplane_bins=4)
    np.testing.assert_allclose(bin_widths(cfg), [45.0, 30.0, 90.0])


def test_known_encodings():
    bins, offsets = encode_pose(0.0, 0.0, 0.0, CFG)
    np.testing.assert_array_equal(bins, [12, 6, 12])          # 0 is the start of the middle bin
    np.testing.assert_allclose(offsets, [-0.5, -0.5, -0.5])
    bins, offsets = encode_pose(7.5, -82.5, -180.0, CFG)
    np.testing.assert_array_equal(bins, [12, 0, 0])
    np.testing.assert_allclose(offsets, [0.0, 0.0, -0.5])
    assert bins.dtype == np.int64 and offsets.shape == (3,)


def test_wrap_around_at_180():
    b_pos, o_pos = encode_pose(180.0, 0, 180.0, CFG)
    b_neg, o_neg = encode_pose(-180.0, 0, -180.0, CFG)
    np.testing.assert_array_equal(b_pos, b_neg)
    np.testing.assert_allclose(o_pos, o_neg)
    bins, _ = encode_pose(179.9, 0, -179.9, CFG)
    assert bins[0] == 23 and bins[2] == 0
    bins, _ = encode_pose(190.0, 0, -190.0, CFG)                # past the seam
    assert bins[0] == 0 and bins[2] == 23
    az, _, ip = decode_pose(*encode_pose(190.0, 0, -190.0, CFG), CFG)
    assert az == pytest.approx(-170.0) and ip == pytest.approx(170.0)
    bins, offsets = encode_pose(-1e-17, 0, 0, CFG)              # rounding at the seam
    assert 0 <= bins[0] < 24 and -0.5 <= offsets[0] < 0.5


def test_elevation_ends():
    bins, offsets = encode_pose(0, 90.0, 0, CFG)
    assert bins[1] == 11 and offsets[1] == pytest.approx(0.5)
    assert decode_pose(bins, offsets, CFG)[1] == pytest.approx(90.0)
    bins, offsets = encode_pose(0, -90.0, 0, CFG)
    assert bins[1] == 0 and offsets[1] == pytest.approx(-0.5)
    bins, _ = encode_pose(0, 120.0, 0, CFG)                     # clipped, not wrapped
    assert bins[1] == 11


def test_round_trip_vectorised():
    rng = np.random.default_rng(0)
    n = 5000
    az, el, ip = rng.uniform(-180, 180, n), rng.uniform(-90, 90, n), rng.uniform(-180, 180, n)
    bins, offsets = encode_poses(az, el, ip, CFG)
    assert bins.shape == (n, 3) and offsets.shape == (n, 3)
    assert bins.min() >= 0 and bins[:, 0].max() < 24 and bins[:, 1].max() < 12 and bins[:, 2].max() < 24
    assert offsets.min() >= -0.5 and offsets.max() < 0.5
    out = decode_poses(bins, offsets, CFG)
    np.testing.assert_allclose(out, np.stack([az, el, ip], 1), atol=1e-9)
    # every angle lies within half a bin of its bin centre
    centers = decode_poses(bins, np.zeros_like(offsets), CFG)
    diff = (np.stack([az, el, ip], 1) - centers + 180) % 360 - 180
    assert np.abs(diff).max() <= 7.5 + 1e-9


def test_decode_accepts_regressed_offsets_outside_the_bin():
    az, el, ip = decode_pose([23, 6, 0], [0.9, 0.0, -0.9], CFG)
    assert az == pytest.approx(-180 + (23 + 1.4) * 15 - 360)   # wraps past +180
    assert el == pytest.approx(7.5)
    assert ip == pytest.approx(-180 + (0.5 - 0.9) * 15 + 360)
