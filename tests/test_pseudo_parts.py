"""Pseudo-parts: connected components with vertex welding, tiny-part merging, ordering, speed."""

import numpy as np
import pytest

from ca2t_core.errors import InputError
from ca2t_core.geometry.pseudo_parts import connected_labels, pseudo_parts


def box(lo, hi, split=False):
    """Closed box as 12 triangles; ``split`` gives every triangle its own vertices (seams)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    v = lo + c * (hi - lo)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    if split:
        v, f = v[f].reshape(-1, 3), np.arange(36).reshape(12, 3)
    return v, f


def merge(*meshes):
    vs, fs, off = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def test_separate_boxes_are_parts_ordered_by_area():
    small = box([2, 0, 0], [2.5, 0.5, 0.5])
    big = box([0, 0, 0], [1, 1, 1])
    v, f = merge(small, big)
    parts = pseudo_parts(v, f)
    assert parts.dtype == np.int64 and parts.shape == (24,)
    np.testing.assert_array_equal(parts, [1] * 12 + [0] * 12)   # largest first


def test_split_vertices_at_seams_are_welded():
    v, f = box([0, 0, 0], [1, 1, 1], split=True)
    v = v + np.random.default_rng(0).normal(0, 1e-9, v.shape)   # float noise of an exporter
    np.testing.assert_array_equal(pseudo_parts(v, f), np.zeros(12))
    # two split boxes that only touch nothing stay apart
    v2, f2 = merge(box([0, 0, 0], [1, 1, 1], split=True), box([3, 0, 0], [4, 1, 1], split=True))
    assert len(np.unique(pseudo_parts(v2, f2))) == 2


def test_shared_vertex_joins_components():
    # two triangles sharing one corner position are one part
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0], [-1, 0, 0], [0, -1, 0]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    np.testing.assert_array_equal(pseudo_parts(v, f), [0, 0])


def test_tiny_components_merge_into_the_nearest_larger_one():
    left = box([0, 0, 0], [1, 1, 1])
    right = box([5, 0, 0], [6, 1, 1])
    screw_right = box([6.01, 0.5, 0.5], [6.02, 0.51, 0.51])      # next to the right box
    screw_left_inside = box([0.4, 0.4, 0.4], [0.41, 0.41, 0.41])  # inside the left box
    v, f = merge(left, right, screw_right, screw_left_inside)
    parts = pseudo_parts(v, f, min_area_share=0.01)
    assert len(np.unique(parts)) == 2
    assert np.all(parts[24:36] == parts[12]) and np.all(parts[36:] == parts[0])
    assert parts[0] != parts[12]
    # ids are 0..P-1; left box holds the first face on equal areas
    assert parts[0] == 0 and parts[12] == 1
    # without merging they are four parts
    assert len(np.unique(pseudo_parts(v, f, min_area_share=0.0))) == 4


def test_single_piece_is_all_zeros_and_empty_mesh_raises():
    v, f = box([0, 0, 0], [1, 2, 3])
    np.testing.assert_array_equal(pseudo_parts(v, f), np.zeros(12, np.int64))
    with pytest.raises(InputError):
        pseudo_parts(np.zeros((0, 3)), np.zeros((0, 3), int))
    with pytest.raises(InputError):
        pseudo_parts(v, f + 100)


def test_deterministic_and_independent_of_vertex_order():
    rng = np.random.default_rng(1)
    v, f = merge(box([0, 0, 0], [1, 1, 1]), box([2, 0, 0], [2.6, 0.6, 0.6]), box([4, 0, 0], [4.3, 0.3, 0.3]))
    a = pseudo_parts(v, f)
    perm = rng.permutation(len(v))
    inv = np.argsort(perm)
    b = pseudo_parts(v[perm], inv[f])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, np.repeat([0, 1, 2], 12))


def test_connected_labels_long_chain():
    n = 10000
    rng = np.random.default_rng(0)
    perm = rng.permutation(n)
    labels = connected_labels(n, perm[:-1], perm[1:])
    assert np.all(labels == 0)
    labels = connected_labels(6, np.array([0, 2, 4]), np.array([1, 3, 5]))
    np.testing.assert_array_equal(labels, [0, 0, 2, 2, 4, 4])


def test_connected_labels_are_the_smallest_node_of_each_component():
    """Against label propagation (each node takes the smallest label among itself and its
    neighbours until nothing changes), on random graphs dense and sparse, with loops and repeats."""
    def propagated(n, a, b):
        label = np.arange(n)
        while True:
            new = label.copy()
            np.minimum.at(new, a, label[b])
            np.minimum.at(new, b, label[a])
            if np.array_equal(new, label):
                return label
            label = new
    rng = np.random.default_rng(5)
    for n in (1, 7, 300, 5000):
        for trial in range(6):
            m = int(rng.integers(0, 2 * n))
            a = rng.integers(0, n, m)
            b = np.minimum(a + rng.integers(0, 4, m), n - 1) if trial % 2 else rng.integers(0, n, m)
            np.testing.assert_array_equal(connected_labels(n, a, b), propagated(n, a, b))


def test_one_million_faces_are_grouped_box_by_box():
    # 83,334 separate split-vertex boxes of 12 faces: 1M faces, 3M vertices (its time is
    # benchmarks/pseudo_parts.py's, not a test's).
    n = 1_000_000 // 12 + 1
    offsets = np.random.default_rng(0).uniform(0, 100, (n, 3))
    v0, f0 = box([0, 0, 0], [0.1, 0.1, 0.1], split=True)
    v = (v0[None] + offsets[:, None]).reshape(-1, 3)
    f = (f0[None] + 36 * np.arange(n)[:, None, None]).reshape(-1, 3)
    parts = pseudo_parts(v, f, min_area_share=0.0)
    assert len(f) >= 1_000_000
    assert parts.max() + 1 == n and np.all(parts.reshape(n, 12) == parts.reshape(n, 12)[:, :1])
    assert len(np.unique(parts.reshape(n, 12)[:, 0])) == n   # no two boxes share a part


def test_renumbered_is_np_unique_without_the_sort():
    from ca2t_core.geometry.pseudo_parts import renumbered
    ids = np.random.default_rng(2).choice([3, 7, 8, 20, 41], size=1000)
    values, inverse = renumbered(ids, 50)
    expected_values, expected_inverse = np.unique(ids, return_inverse=True)
    np.testing.assert_array_equal(values, expected_values)
    np.testing.assert_array_equal(inverse, expected_inverse)
    values32, inverse32 = renumbered(ids, 50, np.int32)
    assert inverse32.dtype == np.int32
    np.testing.assert_array_equal(values32, expected_values)
    np.testing.assert_array_equal(inverse32, expected_inverse)


def test_areas_given_by_the_caller_are_used_and_checked():
    from ca2t_core.errors import InputError
    from ca2t_core.geometry.pseudo_parts import pseudo_parts
    from ca2t_core.geometry.sampling import face_areas
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 0, 0], [6, 0, 0], [5, 1, 0]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    np.testing.assert_array_equal(pseudo_parts(v, f, areas=face_areas(v, f)), pseudo_parts(v, f))
    with pytest.raises(InputError, match="1 face areas for 2 faces"):
        pseudo_parts(v, f, areas=[1.0])
