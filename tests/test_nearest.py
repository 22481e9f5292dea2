"""The segment tree's nearest-segment queries against brute force over every segment."""

import numpy as np
import pytest

from drfctl.nearest import SegmentTree


def brute_force(a, seg, points):
    rel = points[:, None, :] - a[None, :, :]
    len2 = np.einsum("ij,ij->i", seg, seg)
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where(len2 > 0, np.einsum("bsj,sj->bs", rel, seg) / len2, 0.0)
    tau = np.clip(tau, 0.0, 1.0)
    d2 = np.sum((rel - tau[..., None] * seg[None]) ** 2, axis=2)
    best = np.argmin(d2, axis=1)  # the first of equal distances
    rows = np.arange(len(points))
    return best, tau[rows, best], np.sqrt(d2[rows, best])


@pytest.mark.parametrize("seed", range(6))
def test_nearest_segment_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 700))
    # a wandering path (coherent, as paths are) and points near and far from it
    vertices = np.cumsum(rng.normal(scale=0.01, size=(m + 1, 3)), axis=0)
    a, seg = vertices[:-1], np.diff(vertices, axis=0)
    near = vertices[rng.integers(0, m + 1, 300)] + rng.normal(scale=0.003, size=(300, 3))
    far = rng.normal(scale=0.5, size=(100, 3))
    points = np.vstack([near, far])
    got = SegmentTree(a, seg).nearest(points, chunk=128)
    best, tau, dist = brute_force(a, seg, points)
    np.testing.assert_array_equal(got.segment, best)
    np.testing.assert_array_equal(got.tau, tau)
    np.testing.assert_array_equal(got.distance, dist)


def test_nearest_point_mode_and_ties():
    rng = np.random.default_rng(11)
    cloud = rng.normal(size=(2000, 3))
    queries = rng.normal(size=(500, 3))
    got = SegmentTree.of_points(cloud).nearest(queries)
    d = np.linalg.norm(queries[:, None] - cloud[None], axis=2)
    np.testing.assert_array_equal(got.segment, d.argmin(axis=1))
    np.testing.assert_array_equal(got.distance, d.min(axis=1))
    # two copies of the same point: the lower index wins, as an argmin over all would
    twice = np.vstack([cloud[:5], cloud[:5]])
    assert SegmentTree.of_points(twice).nearest(cloud[:5]).segment.tolist() == [0, 1, 2, 3, 4]


def test_a_tree_needs_a_segment():
    with pytest.raises(ValueError, match="at least one segment"):
        SegmentTree(np.zeros((0, 3)), np.zeros((0, 3)))
