"""Exact nearest segment of a polyline for many query points, in O(N log M).

A bounding-sphere hierarchy over the polyline's consecutive segments (paths and tool
traces are spatially coherent in their own order, so consecutive segments make tight
spheres): each level groups :data:`BRANCHING` nodes of the one below. A query walks the
hierarchy for all points at once, level by level, keeping per point only the nodes whose
nearest possible distance, |p - c| - r, is not beyond the farthest possible distance,
|p - c| + r, of some other node: those cannot hold the nearest segment. At the leaves the
exact point-segment distances decide; ties go to the lower segment index (as an argmin
over all segments would). Degenerate segments (a = b) make it a nearest-point query.

The walk is compiled (``nearest_segments`` in drfctl/_kernels.c: depth first, point by
point, each seeded with the previous point's segment); :meth:`SegmentTree._nearest_numpy`
is its reference and what runs without the compiled module. Both choose by the same
squared distances, so they find the same segments, and the positions along them and the
distances are computed from those by the same numpy code.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

try:
    from drfctl._kernels import nearest_segments as _nearest_segments
except ImportError:  # pragma: no cover - a source tree without the build step
    _nearest_segments = None

BRANCHING = 8  # children per node (the kernel's BRANCH)


def dot3(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row by row u . v of (N, 3) arrays, summed (u0 v0 + u2 v2) + u1 v1: the order numpy's
    einsum took on the x86-64 build drfctl was measured on (its two-lane loop; earlier
    versions used einsum, so their results stay the same to the bit there), written out so
    that the compiled walk and every numpy build sum alike."""
    return (u[:, 0] * v[:, 0] + u[:, 2] * v[:, 2]) + u[:, 1] * v[:, 1]


class Nearest(NamedTuple):
    """Per query point (N,): index of the nearest segment, position along it in [0, 1],
    and the distance [m] to it."""

    segment: np.ndarray
    tau: np.ndarray
    distance: np.ndarray


class SegmentTree:
    """The segments a[i] -> a[i] + seg[i] (M, 3) [m], ready for :meth:`nearest` queries."""

    def __init__(self, a: np.ndarray, seg: np.ndarray) -> None:
        if len(a) == 0:
            raise ValueError("a segment tree needs at least one segment")
        self.a = np.ascontiguousarray(a, dtype=float)
        self.seg = np.ascontiguousarray(seg, dtype=float)
        if not (np.isfinite(self.a).all() and np.isfinite(self.seg).all()):
            raise ValueError("a segment tree needs finite segments")
        self.len2 = dot3(self.seg, self.seg)
        self.m = len(self.a)
        centers = self.a + 0.5 * self.seg
        radii = 0.5 * np.sqrt(self.len2)
        built = [(centers, radii)]  # leaves first
        while len(centers) > 1:
            centers, radii = _group(centers, radii)
            built.append((centers, radii))
        # the levels held once, flat for the compiled walk; self.levels are views of them
        self._centers = np.concatenate([c for c, _ in built])
        self._radii = np.concatenate([r for _, r in built])
        sizes = [len(r) for _, r in built]
        self._sizes = np.array(sizes, dtype=float)
        cuts = np.cumsum(sizes)[:-1]
        self.levels: list[tuple[np.ndarray, np.ndarray]] = list(
            zip(np.split(self._centers, cuts), np.split(self._radii, cuts), strict=True)
        )

    @staticmethod
    def of_points(points: np.ndarray) -> SegmentTree:
        """Points as zero-length segments: :meth:`nearest` finds the nearest point."""
        points = np.asarray(points, dtype=float)
        return SegmentTree(points, np.zeros_like(points))

    def nearest(self, points: np.ndarray, chunk: int = 65536) -> Nearest:
        """The nearest segment of each of ``points`` (N, 3) [m] (bounded memory: the
        points are processed ``chunk`` at a time); a point with a NaN or infinite
        coordinate gets segment 0 at a distance that is not finite."""
        points = np.asarray(points, dtype=float)
        parts = [self._nearest(points[s : s + chunk]) for s in range(0, len(points), chunk)]
        if not parts:
            return Nearest(np.zeros(0, dtype=int), np.zeros(0), np.zeros(0))
        return Nearest(*(np.concatenate(x) for x in zip(*parts, strict=True)))

    def _nearest(self, points: np.ndarray) -> Nearest:
        finite = np.isfinite(points).all(axis=1)
        if not finite.all():  # segment 0 for them (no finite distance); the others as always
            segment = np.zeros(len(points), dtype=np.intp)
            segment[finite] = self._nearest(points[finite]).segment
            tau, d2 = self._leaf_distances(points, np.arange(len(points)), segment)
            return Nearest(segment, tau, np.sqrt(d2))
        if _nearest_segments is None:
            return self._nearest_numpy(points)
        points = np.ascontiguousarray(points)
        found = np.empty(len(points))
        _nearest_segments(
            self.a, self.seg, self.len2, self._centers, self._radii, self._sizes, points, found
        )
        segment = found.astype(np.intp)
        tau, d2 = self._leaf_distances(points, np.arange(len(points)), segment)
        return Nearest(segment, tau, np.sqrt(d2))

    def _nearest_numpy(self, points: np.ndarray) -> Nearest:
        """:meth:`_nearest` level by level in numpy, all points at once: the reference."""
        n = len(points)
        top_c, _ = self.levels[-1]
        # (point, node) pairs still in the running, from the top level down
        pi = np.repeat(np.arange(n), len(top_c))
        ni = np.tile(np.arange(len(top_c)), n)
        for level in range(len(self.levels) - 1, 0, -1):
            centers, radii = self.levels[level]
            d = np.linalg.norm(points[pi] - centers[ni], axis=1)
            # a vertex of each node is a point of the polyline: its distance bounds the
            # nearest distance from above
            upper = np.full(n, np.inf)
            vertex = self.a[np.minimum(ni * BRANCHING**level + BRANCHING**level // 2, self.m - 1)]
            np.minimum.at(upper, pi, np.linalg.norm(points[pi] - vertex, axis=1))
            keep = d - radii[ni] <= upper[pi] * (1.0 + 1e-9) + 1e-12  # margin: round-off
            pi, ni = self._children(pi[keep], ni[keep], level)
        tau, d2 = self._leaf_distances(points, pi, ni)
        order = np.lexsort((ni, d2, pi))  # per point: nearest first, then lowest index
        first = order[np.searchsorted(pi[order], np.arange(n))]
        return Nearest(ni[first], tau[first], np.sqrt(d2[first]))

    def _children(
        self, pi: np.ndarray, ni: np.ndarray, level: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """The (point, child) pairs of (point, node) pairs of ``level``."""
        below = len(self.levels[level - 1][0])
        child = ni[:, None] * BRANCHING + np.arange(BRANCHING)
        valid = child < below
        return np.broadcast_to(pi[:, None], child.shape)[valid], child[valid]

    def _leaf_distances(
        self, points: np.ndarray, pi: np.ndarray, ni: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """tau in [0, 1] and squared distance [m^2] of points[pi] to segments ni."""
        rel = points[pi] - self.a[ni]
        seg = self.seg[ni]
        len2 = self.len2[ni]
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = np.where(len2 > 0.0, dot3(rel, seg) / len2, 0.0)
        tau = np.clip(tau, 0.0, 1.0)
        e = rel - tau[:, None] * seg
        return tau, (e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1]) + e[:, 2] * e[:, 2]


def _group(centers: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spheres enclosing each run of BRANCHING consecutive spheres: centred on the middle of
    the runs' bounding boxes."""
    m = len(centers)
    groups = -(-m // BRANCHING)
    pad = groups * BRANCHING - m
    c = np.concatenate([centers, np.repeat(centers[-1:], pad, axis=0)])
    r = np.concatenate([radii, np.repeat(radii[-1:], pad)])
    c = c.reshape(groups, BRANCHING, 3)
    r = r.reshape(groups, BRANCHING)
    lo = (c - r[..., None]).min(axis=1)
    hi = (c + r[..., None]).max(axis=1)
    mid = 0.5 * (lo + hi)
    radius = (np.linalg.norm(c - mid[:, None, :], axis=2) + r).max(axis=1)
    return mid, radius
