"""The numpy ball query (``ca2t_core.geometry.neighbours.within``): which points have another
point strictly closer than a radius, the same points a k-d tree's bounded nearest-neighbour
query gives, on clouds, lattices (distances exactly at the radius) and dense clumps, and however
the pairs are chunked or the cells looked up."""
import numpy as np
import pytest

from ca2t_core.geometry import neighbours
from ca2t_core.geometry.neighbours import within


def test_a_point_has_a_neighbour_only_strictly_inside_the_radius():
    others = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    points = np.array([[0.02, 0.0, 0.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.03], [1.0, 1.0, 0.98], [0.5, 0.5, 0.5]])
    assert within(points, others, 0.03).tolist() == [True, False, False, True, False]


def test_empty_inputs_and_a_zero_radius_find_nothing():
    p = np.zeros((4, 3))
    assert within(p, np.zeros((0, 3)), 0.1).tolist() == [False] * 4
    assert within(np.zeros((0, 3)), p, 0.1).shape == (0,)
    assert not within(p, p, 0.0).any()


def test_points_far_apart_along_an_axis_use_the_pairwise_fallback():
    others = np.array([[0.0, 0.0, 0.0], [1e17, 0.0, 0.0]])
    points = np.array([[0.01, 0.0, 0.0], [1e17, 0.5, 0.0], [1e17, 0.0, 0.001]])
    assert within(points, others, 0.03).tolist() == [True, False, True]


def _clouds(rng, kind, n, m):
    if kind == "uniform":
        return rng.random((n, 3)), rng.random((m, 3))
    if kind == "lattice":   # many distances exactly at the radius
        return rng.integers(0, 20, (n, 3)) * 0.01, rng.integers(0, 20, (m, 3)) * 0.01
    if kind == "clump":     # every point in a few cells
        return rng.normal(0, 0.01, (n, 3)), rng.normal(0, 0.01, (m, 3))
    return rng.random((n, 3)) * 3 - 1, rng.random((m, 3)) * 0.3   # boxes overlapping in part


@pytest.mark.parametrize("kind", ["uniform", "lattice", "clump", "offset"])
@pytest.mark.parametrize("lookup", ["dense", "sorted", "small chunks"])
def test_the_same_points_as_a_kd_tree(kind, lookup, monkeypatch):
    spatial = pytest.importorskip("scipy.spatial")
    if lookup != "dense":
        monkeypatch.setattr(neighbours, "DENSE_CELLS", 0)
    if lookup == "small chunks":
        monkeypatch.setattr(neighbours, "PAIRS_PER_CHUNK", 500)
    rng = np.random.default_rng(["uniform", "lattice", "clump", "offset"].index(kind))
    for radius in (0.03, 0.01, 0.05, 0.2):
        p, q = _clouds(rng, kind, int(rng.integers(1, 3000)), int(rng.integers(1, 3000)))
        dist, _ = spatial.cKDTree(q).query(p, distance_upper_bound=radius)
        assert np.array_equal(within(p, q, radius), np.isfinite(dist)), radius
