"""The segment tree's nearest-segment queries against brute force over every segment."""

import numpy as np
import pytest

from drfctl.nearest import SegmentTree


def brute_force(a, seg, points):
    """Every point against every segment, with the tree's arithmetic: (x0 y0 + x2 y2) + x1 y1
    for the dot products, (e0^2 + e1^2) + e2^2 for the squares."""
    rel = points[:, None, :] - a[None, :, :]
    len2 = (seg[:, 0] ** 2 + seg[:, 2] ** 2) + seg[:, 1] ** 2
    dot = (rel[..., 0] * seg[:, 0] + rel[..., 2] * seg[:, 2]) + rel[..., 1] * seg[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where(len2 > 0, dot / len2, 0.0)
    tau = np.clip(tau, 0.0, 1.0)
    e = rel - tau[..., None] * seg[None]
    d2 = (e[..., 0] ** 2 + e[..., 1] ** 2) + e[..., 2] ** 2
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


def _trees_and_queries(seed):
    """A path of one of four kinds and points on, near and far from it."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 2500))
    kind = seed % 4
    if kind == 0:  # a wandering path
        vertices = np.cumsum(rng.normal(scale=0.01, size=(m + 1, 3)), axis=0)
    elif kind == 1:  # a densely sampled circle, as a recording's polyline
        t = np.linspace(0.0, 2.0 * np.pi, m + 1)
        vertices = 0.3 * np.c_[np.cos(t), np.sin(t), np.zeros_like(t)]
    elif kind == 2:  # a random scatter: incoherent queries, large spheres
        vertices = rng.random((m + 1, 3))
    else:  # a lattice: many exact ties between segments
        vertices = np.round(rng.random((m + 1, 3)) * 4.0) / 4.0
    queries = np.vstack(
        [
            vertices[rng.integers(0, m + 1, 60)],  # on the vertices (ties of neighbours)
            vertices[rng.integers(0, m + 1, 60)] + rng.normal(scale=1e-3, size=(60, 3)),
            rng.normal(scale=0.5, size=(40, 3)),
            np.round(rng.random((40, 3)) * 8.0) / 8.0,
        ]
    )
    return SegmentTree(vertices[:-1], np.diff(vertices, axis=0)), queries


@pytest.mark.parametrize("seed", range(40))
def test_the_compiled_walk_finds_the_references_segments_to_the_bit(seed):
    from drfctl import nearest

    assert nearest._nearest_segments is not None, "drfctl/_kernels.c was not compiled"
    tree, queries = _trees_and_queries(seed)
    got, ref = tree.nearest(queries), tree._nearest_numpy(queries)
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a, b)
    # and in the points' reverse order (the walk seeds each point with the last one's)
    back = tree.nearest(queries[::-1])
    np.testing.assert_array_equal(back.segment, ref.segment[::-1])


def test_a_non_finite_point_gets_no_finite_distance_and_leaves_the_others_alone():
    tree, queries = _trees_and_queries(3)
    bad = queries.copy()
    bad[5] = np.nan
    bad[7, 1] = np.inf
    got, ref = tree.nearest(bad), tree._nearest_numpy(queries)
    others = np.ones(len(queries), dtype=bool)
    others[[5, 7]] = False
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a[others], b[others])
    assert not np.isfinite(got.distance[[5, 7]]).any() and got.segment[[5, 7]].tolist() == [0, 0]


def test_the_walk_refuses_a_hierarchy_that_does_not_fit():
    from drfctl import _kernels

    tree, queries = _trees_and_queries(4)
    args = [tree.a, tree.seg, tree.len2, tree._centers, tree._radii]
    out = np.empty(len(queries))
    with pytest.raises(ValueError, match="sizes"):
        _kernels.nearest_segments(*args, tree._sizes + 1.0, queries, out)
    with pytest.raises(ValueError, match="out"):
        _kernels.nearest_segments(*args, tree._sizes, queries, np.empty(3))
    with pytest.raises(ValueError, match="seg"):
        _kernels.nearest_segments(tree.a, tree.seg[:-1], *args[2:], tree._sizes, queries, out)
    with pytest.raises(ValueError, match="float64"):
        _kernels.nearest_segments(*args, tree._sizes, queries.astype(np.float32), out)


@pytest.mark.parametrize("wild", [np.nan, np.inf, -1.0, 1e300, 2.5])
def test_the_walk_refuses_wild_level_sizes(wild):
    from drfctl import _kernels

    tree, queries = _trees_and_queries(4)
    sizes = tree._sizes.copy()
    sizes[1] = wild
    with pytest.raises(ValueError, match="sizes: level 1"):
        _kernels.nearest_segments(
            tree.a,
            tree.seg,
            tree.len2,
            tree._centers,
            tree._radii,
            sizes,
            queries,
            np.empty(len(queries)),
        )


def test_a_tree_needs_finite_segments():
    # (the numpy walk failed on one with an IndexError at its first query)
    vertices = np.cumsum(np.ones((6, 3)), axis=0)
    a, seg = vertices[:-1].copy(), np.diff(vertices, axis=0)
    a[2, 1] = np.nan
    with pytest.raises(ValueError, match="finite segments"):
        SegmentTree(a, seg)
    seg[0, 0] = np.inf
    with pytest.raises(ValueError, match="finite segments"):
        SegmentTree(vertices[:-1], seg)
