"""Cartesian path geometry: lines, circular arcs through three points, orientation, closest point.

Each move is parametrised by its arc length ``ell`` [m] in [0, length].
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
import pinocchio as pin

from drfctl.errors import ProfileError
from drfctl.nearest import SegmentTree
from drfctl.profiles import Pose, TaskProfile

_EPS_LEN_M = 1e-9


class Curve(Protocol):
    """Geometry of one move, arc-length parametrised."""

    length: float

    def position(self, ell: float) -> np.ndarray: ...

    def positions(self, ells: np.ndarray) -> np.ndarray:
        """:meth:`position` at each of ``ells`` (N,) [m], (N, 3): the same numbers."""
        ...

    def tangent(self, ell: float) -> np.ndarray:
        """dp/dell (unit vector)."""
        ...

    def curvature_vector(self, ell: float) -> np.ndarray:
        """d^2p/dell^2 [1/m]."""
        ...

    def evaluate(self, ell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], tangent and curvature vector [1/m] at ``ell`` in one pass."""
        ...

    def motion(
        self, ell: float, ell_dot: float, ell_ddot: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A point at ``ell`` [m] moving along the curve at ``ell_dot`` [m/s] and
        ``ell_ddot`` [m/s^2]: position [m], velocity [m/s] and acceleration [m/s^2]."""
        ...

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For points (N, 3): arc length of the closest curve point (N,) and distance (N,) [m]."""
        ...


def motion_of(
    evaluated: tuple[np.ndarray, np.ndarray, np.ndarray], ell_dot: float, ell_ddot: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`Curve.motion` from :meth:`Curve.evaluate`'s position, tangent t and
    curvature k: (p, t ell_dot, k ell_dot^2 + t ell_ddot)."""
    position, tangent, curvature = evaluated
    return position, tangent * ell_dot, curvature * ell_dot**2 + tangent * ell_ddot


@dataclass(frozen=True)
class Line:
    """Straight segment from ``p0`` to ``p1`` [m]."""

    p0: np.ndarray
    p1: np.ndarray

    @cached_property
    def length(self) -> float:
        return float(np.linalg.norm(self.p1 - self.p0))

    @cached_property
    def _dir(self) -> np.ndarray:
        return (self.p1 - self.p0) / self.length

    def evaluate(self, ell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.p0 + ell * self._dir, self._dir, np.zeros(3)

    def motion(
        self, ell: float, ell_dot: float, ell_ddot: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return motion_of(self.evaluate(ell), ell_dot, ell_ddot)

    def position(self, ell: float) -> np.ndarray:
        return self.p0 + ell * self._dir

    def positions(self, ells: np.ndarray) -> np.ndarray:
        return self.p0 + ells[:, None] * self._dir

    def tangent(self, ell: float) -> np.ndarray:
        return self._dir

    def curvature_vector(self, ell: float) -> np.ndarray:
        return np.zeros(3)

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ell = np.clip((points - self.p0) @ self._dir, 0.0, self.length)
        foot = self.p0 + ell[:, None] * self._dir
        return ell, np.linalg.norm(points - foot, axis=1)


@dataclass(frozen=True)
class Arc:
    """Circular arc from ``start`` through ``via`` to ``end`` [m].

    Attributes (derived): center [m], radius [m], unit vectors u (center->start) and
    w (in plane, 90 deg ahead of u in the direction of motion), total angle [rad] and
    the angle at which the arc passes ``via``.
    """

    center: np.ndarray
    radius: float
    u: np.ndarray
    w: np.ndarray
    angle: float
    via_angle: float

    @staticmethod
    def through(start: np.ndarray, via: np.ndarray, end: np.ndarray) -> Arc:
        a, b = via - start, end - start
        n = np.cross(a, b)
        nn = float(n @ n)
        if nn < 1e-18:
            raise ValueError("the three points are collinear or coincide")
        # circumcentre of the triangle (start, via, end)
        center = start + (np.cross(n, a) * (b @ b) + np.cross(b, n) * (a @ a)) / (2.0 * nn)
        radius = float(np.linalg.norm(start - center))
        u = (start - center) / radius
        normal = n / np.sqrt(nn)  # right-handed with the motion start -> via -> end
        w = np.cross(normal, u)

        def phase(p: np.ndarray) -> float:
            d = p - center
            return float(np.arctan2(d @ w, d @ u) % (2.0 * np.pi))

        return Arc(center, radius, u, w, phase(end) or 2.0 * np.pi, phase(via))

    @property
    def length(self) -> float:
        return self.radius * self.angle

    @cached_property
    def _frame(self) -> tuple[tuple[float, ...], ...]:
        """center, u, w as Python floats: :meth:`evaluate` runs every control cycle."""
        return tuple(self.center.tolist()), tuple(self.u.tolist()), tuple(self.w.tolist())

    def _scalars(self, ell: float) -> tuple[tuple[float, float, float], ...]:
        """Position, tangent and curvature vector at ``ell`` as Python floats, with the
        operations of the vector form center + r (c u + s w), -s u + c w, -(c u + s w) / r."""
        r = self.radius
        phi = ell / r
        c, s = math.cos(phi), math.sin(phi)
        (cx, cy, cz), (ux, uy, uz), (wx, wy, wz) = self._frame
        rx, ry, rz = c * ux + s * wx, c * uy + s * wy, c * uz + s * wz
        ns = -s
        return (
            (cx + r * rx, cy + r * ry, cz + r * rz),
            (ns * ux + c * wx, ns * uy + c * wy, ns * uz + c * wz),
            (-rx / r, -ry / r, -rz / r),
        )

    def evaluate(self, ell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        position, tangent, curvature = self._scalars(ell)
        return np.array(position), np.array(tangent), np.array(curvature)

    def motion(
        self, ell: float, ell_dot: float, ell_ddot: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # motion_of(evaluate(ell)) in scalars: the same operations, without six small arrays
        position, (tx, ty, tz), (kx, ky, kz) = self._scalars(ell)
        ed2 = ell_dot**2
        return (
            np.array(position),
            np.array((tx * ell_dot, ty * ell_dot, tz * ell_dot)),
            np.array(
                (kx * ed2 + tx * ell_ddot, ky * ed2 + ty * ell_ddot, kz * ed2 + tz * ell_ddot)
            ),
        )

    def position(self, ell: float) -> np.ndarray:
        phi = ell / self.radius
        return self.center + self.radius * (np.cos(phi) * self.u + np.sin(phi) * self.w)

    def positions(self, ells: np.ndarray) -> np.ndarray:
        # one at a time: numpy's cos and sin of an array may take other bits than of one value
        return np.array([self.position(e) for e in ells.tolist()]).reshape(-1, 3)

    def tangent(self, ell: float) -> np.ndarray:
        phi = ell / self.radius
        return -np.sin(phi) * self.u + np.cos(phi) * self.w

    def curvature_vector(self, ell: float) -> np.ndarray:
        phi = ell / self.radius
        return -(np.cos(phi) * self.u + np.sin(phi) * self.w) / self.radius

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = points - self.center
        x, y = d @ self.u, d @ self.w
        normal = np.cross(self.u, self.w)
        z = d @ normal
        phi = np.arctan2(y, x) % (2.0 * np.pi)
        inside = phi <= self.angle
        rho = np.hypot(x, y)
        dist_inside = np.hypot(rho - self.radius, z)
        # outside the arc's angular range the closest point is one of its ends
        d0 = np.linalg.norm(points - self.position(0.0), axis=1)
        d1 = np.linalg.norm(points - self.position(self.length), axis=1)
        ell = np.where(inside, phi * self.radius, np.where(d0 <= d1, 0.0, self.length))
        dist = np.where(inside, dist_inside, np.minimum(d0, d1))
        return ell, dist


@dataclass(frozen=True)
class OrientationSpline:
    """Piecewise geodesic orientation along a move: knots at arc lengths ``ells`` [m]."""

    ells: tuple[float, ...]
    rotations: tuple[np.ndarray, ...]

    @classmethod
    def of_stack(cls, ells: tuple[float, ...], rotations: np.ndarray) -> OrientationSpline:
        """The spline of knots' rotations held as one array (K, 3, 3) (a recorded path's
        thousands): its rows are the knots, and the array is kept as :attr:`_held`."""
        stack = np.ascontiguousarray(rotations, dtype=float)
        spline = cls(ells, tuple(stack))
        spline.__dict__["_held"] = stack  # the cached property, set once at construction
        return spline

    def _piece(self, ell: float) -> int:
        i = bisect.bisect_right(self.ells, ell) - 1
        return min(max(i, 0), len(self.ells) - 2)

    @cached_property
    def _piece_logs(self) -> dict[int, tuple[np.ndarray, bool]]:
        """The logs computed so far, by piece: a recorded path has thousands of pieces,
        and its path errors need only those its closest points fall on."""
        return {}

    @cached_property
    def _relative(self) -> np.ndarray:
        """R_i^T R_i+1 of every piece (K - 1, 3, 3), in one stacked product: numpy's matmul
        calls BLAS for each matrix of a stack as for one alone (the same bits), without
        a call's cost per piece (tested)."""
        held = self._held
        return np.swapaxes(held[:-1], 1, 2) @ held[1:]

    def piece_log(self, i: int) -> tuple[np.ndarray, bool]:
        """log3(R_i^T R_i+1) [rad], the rotation vector of piece i (between knots i and
        i + 1), and whether it turns (computed once)."""
        logs = self._piece_logs
        found = logs.get(i)
        if found is None:
            log = pin.log3(self._relative[i])
            found = logs[i] = (log, any(log.tolist()))  # numpy's any, without its call cost
        return found

    @cached_property
    def _logs(self) -> list[np.ndarray]:
        return [self.piece_log(i)[0] for i in range(len(self.rotations) - 1)]

    @cached_property
    def _turns(self) -> list[bool]:
        return [self.piece_log(i)[1] for i in range(len(self.rotations) - 1)]

    @cached_property
    def _rates(self) -> list[np.ndarray]:
        return [
            R0 @ xi / (l1 - l0)
            for R0, xi, l0, l1 in zip(
                self.rotations[:-1], self._logs, self.ells[:-1], self.ells[1:], strict=True
            )
        ]

    def rotation(self, ell: float) -> np.ndarray:
        return self._rotation(self._piece(ell), ell)

    def rotations_at(self, ells: np.ndarray) -> np.ndarray:
        """:meth:`rotation` at each of ``ells`` (N,) [m], (N, 3, 3): the same numbers, the
        pieces and their fractions found for all at once."""
        knots = np.asarray(self.ells)
        pieces = np.clip(np.searchsorted(knots, ells, side="right") - 1, 0, len(knots) - 2)
        l0, l1 = knots[pieces], knots[pieces + 1]
        with np.errstate(divide="ignore", invalid="ignore"):  # a piece that does not turn
            taus = np.minimum(np.maximum((ells - l0) / (l1 - l0), 0.0), 1.0)
        if not len(pieces):
            return np.empty((0, 3, 3))
        logs, turns = zip(*map(self.piece_log, pieces.tolist()), strict=True)
        # tau log3 of each point at once (the same products), exp3 of each, and R_i exp3 in
        # one stacked product (numpy's matmul: BLAS per matrix, as .dot of one alone)
        exps = np.array([pin.exp3(arg) for arg in taus[:, None] * np.array(logs)])
        held = self._held[pieces]
        out = held @ exps
        still = ~np.array(turns)
        out[still] = held[still]  # a piece that does not turn: R_i itself
        return out

    @cached_property
    def _held(self) -> np.ndarray:
        """The knots' rotations as one array (K, 3, 3)."""
        return np.array(self.rotations)

    def _rotation(self, i: int, ell: float) -> np.ndarray:
        if not self._turns[i]:
            return self.rotations[i]
        l0, l1 = self.ells[i], self.ells[i + 1]
        tau = min(max((ell - l0) / (l1 - l0), 0.0), 1.0)
        return self.rotations[i].dot(pin.exp3(tau * self._logs[i]))

    def angular_rate(self, ell: float) -> np.ndarray:
        """d(omega)/d(ell) in the base frame [rad/m]; constant on each geodesic piece."""
        return self._rates[self._piece(ell)]

    @cached_property
    def _rate_floats(self) -> list[tuple[float, float, float]]:
        return [tuple(rate.tolist()) for rate in self._rates]

    def piece_rate(self, i: int) -> tuple[float, float, float]:
        """:meth:`angular_rate` on piece i [rad/m], as Python floats."""
        return self._rate_floats[i]

    def motion(
        self, ell: float, ell_dot: float, ell_ddot: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At ``ell`` [m] moving at ``ell_dot`` [m/s], ``ell_ddot`` [m/s^2]: the rotation,
        the angular velocity [rad/s] and acceleration [rad/s^2] (rate ell_dot, rate
        ell_ddot, in scalars: the same numbers as on :meth:`angular_rate`'s array)."""
        i = self._piece(ell)
        x, y, z = self._rate_floats[i]
        return (
            self._rotation(i, ell),
            np.array((x * ell_dot, y * ell_dot, z * ell_dot)),
            np.array((x * ell_ddot, y * ell_ddot, z * ell_ddot)),
        )


@dataclass(frozen=True)
class Move:
    """One move of the task: geometry, orientation and the names of its end poses."""

    curve: Line | Arc | Polyline
    orientation: OrientationSpline
    start: str
    end: str

    @cached_property
    def length(self) -> float:
        return self.curve.length

    def pose(self, ell: float) -> pin.SE3:
        return pin.SE3(self.orientation.rotation(ell), self.curve.position(ell))


class CartesianPath:
    """A task's path: moves executed in order, each ending at rest."""

    def __init__(self, moves: list[Move], name: str = "path", plane: str = "xy") -> None:
        self.moves = moves
        self.name = name
        self.plane = plane

    @staticmethod
    def from_task(task: TaskProfile) -> CartesianPath:
        moves: list[Move] = []
        current: Pose = task.poses[task.start]
        for i, spec in enumerate(task.moves):
            end = task.poses[spec.to]
            if spec.kind == "line":
                curve: Line | Arc = Line(current.position, end.position)
                orient = OrientationSpline((0.0, curve.length), (current.rotation, end.rotation))
            else:
                via = task.poses[spec.via]
                try:
                    curve = Arc.through(current.position, via.position, end.position)
                except ValueError as exc:
                    raise ProfileError(task.source, f"moves[{i}]", f"arc: {exc}") from None
                orient = OrientationSpline(
                    (0.0, curve.via_angle * curve.radius, curve.length),
                    (current.rotation, via.rotation, end.rotation),
                )
            if curve.length < _EPS_LEN_M:
                raise ProfileError(
                    task.source, f"moves[{i}]", f"zero-length move from {current.name}"
                )
            moves.append(Move(curve, orient, current.name, end.name))
            current = end
        return CartesianPath(moves, task.name, task.plane)

    @property
    def length(self) -> float:
        return sum(m.length for m in self.moves)

    def distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest point of the whole path to each of ``points`` (N, 3).

        Returns the distance [m] (N,), the move index (N,) and the arc length within
        that move [m] (N,).
        """
        best = np.full(len(points), np.inf)
        move = np.zeros(len(points), dtype=int)
        ell = np.zeros(len(points))
        for i, m in enumerate(self.moves):
            e, d = m.curve.closest(points)
            better = d < best
            best = np.where(better, d, best)
            move = np.where(better, i, move)
            ell = np.where(better, e, ell)
        return best, move, ell

    def sample_positions(self, per_move: int = 200) -> np.ndarray:
        """Positions along the path (for plots and checks), ``per_move`` points per move."""
        return np.concatenate(
            [m.curve.positions(np.linspace(0.0, m.length, per_move)) for m in self.moves]
        )


@dataclass(frozen=True)
class Polyline:
    """Piecewise-linear curve through ``points`` (N, 3) [m], consecutive points distinct."""

    points: np.ndarray

    @cached_property
    def _seg(self) -> np.ndarray:
        return np.diff(self.points, axis=0)

    @cached_property
    def knots(self) -> np.ndarray:
        """Arc length [m] at each point."""
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(self._seg, axis=1))])

    @property
    def length(self) -> float:
        return float(self.knots[-1])

    def _index(self, ell: float) -> int:
        knots = self.knots
        return int(np.clip(np.searchsorted(knots, ell, side="right") - 1, 0, len(knots) - 2))

    def position(self, ell: float) -> np.ndarray:
        i = self._index(ell)
        k = self.knots
        return self.points[i] + (ell - k[i]) / (k[i + 1] - k[i]) * self._seg[i]

    def positions(self, ells: np.ndarray) -> np.ndarray:
        k = self.knots
        i = np.clip(np.searchsorted(k, ells, side="right") - 1, 0, len(k) - 2)
        return self.points[i] + ((ells - k[i]) / (k[i + 1] - k[i]))[:, None] * self._seg[i]

    def tangent(self, ell: float) -> np.ndarray:
        seg = self._seg[self._index(ell)]
        return seg / np.linalg.norm(seg)

    def curvature_vector(self, ell: float) -> np.ndarray:
        return np.zeros(3)

    def evaluate(self, ell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.position(ell), self.tangent(ell), np.zeros(3)

    def motion(
        self, ell: float, ell_dot: float, ell_ddot: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return motion_of(self.evaluate(ell), ell_dot, ell_ddot)

    @cached_property
    def _tree(self) -> SegmentTree:
        return SegmentTree(self.points[:-1], self._seg)

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact closest points, in O(N log M) for N points and M segments."""
        nearest = self._tree.nearest(points)
        seg_len = np.sqrt(self._tree.len2[nearest.segment])
        return self.knots[nearest.segment] + nearest.tau * seg_len, nearest.distance
