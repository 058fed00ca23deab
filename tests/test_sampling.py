"""Surface sampling: area weighting, points on their faces, labels, per-part rows, objects."""
import numpy as np
import pytest

from ca2t_core.errors import InputError
from ca2t_core.geometry.articulated import ArticulatedObject, Joint, Link, Mesh
from ca2t_core.geometry.sampling import face_areas, sample_labeled, sample_object, sample_per_part, sample_surface


def two_squares(size_b=2.0):
    """A unit square at z=0 (faces 0, 1) and a size_b square at z=1 (faces 2, 3)."""
    sq = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    v = np.concatenate([sq, sq * [size_b, size_b, 0] + [0, 0, 1]])
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    return v, f


def test_points_lie_on_their_faces():
    v, f = two_squares()
    pts, idx = sample_surface(v, f, 2000, np.random.default_rng(0))
    assert pts.shape == (2000, 3) and pts.dtype == np.float64 and idx.dtype == np.int64
    np.testing.assert_allclose(pts[:, 2], np.where(idx >= 2, 1.0, 0.0))
    # faces 0 and 2 are the lower-right triangles (x >= y), 1 and 3 the upper-left
    lower = np.isin(idx, [0, 2])
    assert np.all(pts[lower, 0] >= pts[lower, 1] - 1e-12)
    assert np.all(pts[~lower, 0] <= pts[~lower, 1] + 1e-12)


def test_sampling_is_area_weighted_and_uniform():
    v, f = two_squares(size_b=2.0)   # areas 1 and 4
    pts, idx = sample_surface(v, f, 20000, np.random.default_rng(1))
    share_big = np.mean(idx >= 2)
    assert share_big == pytest.approx(0.8, abs=0.015)
    small = pts[idx < 2]
    # uniform over the unit square: mean 0.5, quarter of points in each quadrant
    np.testing.assert_allclose(small[:, :2].mean(0), [0.5, 0.5], atol=0.02)
    assert np.mean((small[:, 0] < 0.5) & (small[:, 1] < 0.5)) == pytest.approx(0.25, abs=0.02)


def test_deterministic_given_rng():
    v, f = two_squares()
    a = sample_surface(v, f, 100, np.random.default_rng(5))
    b = sample_surface(v, f, 100, np.random.default_rng(5))
    np.testing.assert_array_equal(a[0], b[0])
    c = sample_surface(v, f, 100, np.random.default_rng(6))
    assert not np.array_equal(a[0], c[0])


def test_labels_follow_faces():
    v, f = two_squares()
    pts, labels = sample_labeled(v, f, np.array([7, 7, 3, 3], np.int16), 500, np.random.default_rng(2))
    assert labels.dtype == np.int16
    np.testing.assert_array_equal(labels, np.where(pts[:, 2] > 0.5, 3, 7))


def test_degenerate_and_empty_meshes():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)   # collinear: zero area
    pts, idx = sample_surface(v, [[0, 1, 2]], 10, np.random.default_rng(0))
    assert np.all(np.isfinite(pts)) and np.allclose(pts[:, 1:], 0)
    with pytest.raises(InputError):
        sample_surface(np.zeros((0, 3)), np.zeros((0, 3), int), 10, np.random.default_rng(0))
    with pytest.raises(InputError):
        sample_surface(v, [[0, 1, 5]], 10, np.random.default_rng(0))


def test_per_part_rows():
    v, f = two_squares()
    # part 1 = the small square, part 0 = the big one, part 2 a collinear sliver (zero area)
    v = np.concatenate([v, [[5, 5, 5], [6, 5, 5], [7, 5, 5]]])
    f = np.concatenate([f, [[8, 9, 10]]])
    parts = np.array([1, 1, 0, 0, 2])
    out = sample_per_part(v, f, parts, per_part=50, rng=np.random.default_rng(0))
    assert out.shape == (3, 50, 3)
    np.testing.assert_allclose(out[0, :, 2], 1.0)
    np.testing.assert_allclose(out[1, :, 2], 0.0)
    assert out[1, :, :2].max() <= 1.0 and out[0, :, :2].max() > 1.0
    np.testing.assert_allclose(out[2, :, 1:], 5.0)              # on the sliver, no crash
    assert np.all((out[2, :, 0] >= 5) & (out[2, :, 0] <= 7))
    # a gap in the ids still gives a row, and the rows are deterministic
    out2 = sample_per_part(v, f, np.array([3, 3, 0, 0, 0]), per_part=10, rng=np.random.default_rng(0))
    assert out2.shape == (4, 10, 3) and np.all(np.isfinite(out2))
    np.testing.assert_allclose(out2[3, :, 2], 0.0)
    again = sample_per_part(v, f, np.array([3, 3, 0, 0, 0]), per_part=10, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(out2, again)


def test_per_part_is_area_weighted_within_a_part():
    v, f = two_squares(size_b=2.0)
    out = sample_per_part(v, f, np.zeros(4, int), per_part=5000, rng=np.random.default_rng(3))
    assert np.mean(out[0, :, 2] > 0.5) == pytest.approx(0.8, abs=0.02)


def _box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    v = lo + c * (hi - lo)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return Mesh(v, f, np.zeros(len(f), np.int32))


def test_sample_object_labels_links_and_applies_motions():
    base = _box([-1, -1, 0], [1, 1, 2])
    door = _box([-1, -1.1, 0], [1, -1, 2])
    obj = ArticulatedObject("cab", "cabinet", [Link("base", base), Link("link_0", door, parent="base")],
                            [Joint("joint_0", "revolute", "base", "link_0", np.array([0, 0, 1.0]),
                                   np.array([-1, -1, 0.0]), 0.0, 1.5)])
    pts, link = sample_object(obj, 4000, np.random.default_rng(0))
    assert pts.shape == (4000, 3) and link.dtype == np.int64
    share = np.mean(link == 1)
    expected = door.area() / (door.area() + base.area())
    assert share == pytest.approx(expected, abs=0.02)
    assert np.all(pts[link == 1, 1] <= -1 + 1e-9)
    # opened outwards by -90 degrees about the hinge (x=-1, y=-1, along +Z): the door now sticks
    # out to the front at x in [-1.1, -1], y in [-3, -1]
    moved, link2 = sample_object(obj, 4000, np.random.default_rng(0),
                                 motions={"link_0": obj.joints[0].motion(-np.pi / 2)})
    np.testing.assert_array_equal(link, link2)
    door_pts = moved[link2 == 1]
    assert np.all((door_pts[:, 0] <= -1 + 1e-9) & (door_pts[:, 0] >= -1.1 - 1e-9))
    assert np.all(door_pts[:, 1] <= -1 + 1e-9) and door_pts[:, 1].min() < -2.9
    np.testing.assert_allclose(moved[link2 == 0], pts[link == 0])


def test_face_areas_are_the_cross_product_formula_bit_for_bit():
    # the per-component form is faster on a million faces; the sampled points (and so every
    # prediction) depend on these bits staying those of np.linalg.norm(np.cross(...))
    rng = np.random.default_rng(1)
    v = rng.normal(size=(5000, 3)) * rng.uniform(0.01, 100.0)
    f = rng.integers(0, 5000, (20000, 3))
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    assert np.array_equal(face_areas(v, f), 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1))
