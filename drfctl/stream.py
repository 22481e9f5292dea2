"""Controller streams: what the RP-1 controller sends each cycle, behind one interface.

A stream gives the nominal setpoint x_d(gamma) (gamma = nominal time [s]) at any gamma in
[0, t_end], its sample period, where known the nominal joint setpoint, and the speed
override of the safety system at any run time t [s] (1 when it carries none).
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
import pinocchio as pin

from drfctl.errors import DrfctlError, UnreachablePoseError
from drfctl.override import SpeedOverride
from drfctl.params import ScalingParams
from drfctl.path import CartesianPath, Move, OrientationSpline, Polyline
from drfctl.planner import (
    JointTrajectory,
    PlanCheck,
    Planner,
    Pose,
    Setpoint,
    check_plan,
    check_task_poses,
    nominal_joint_trajectory,
    start_configuration,
)
from drfctl.robot import Robot
from drfctl.task import TaskProfile

try:  # the recorded spline's setpoint compiled (drfctl/_kernels.c: the same bits)
    from drfctl._kernels import hermite_motion as _hermite_motion
except ImportError:  # pragma: no cover - a source tree without the build step
    _hermite_motion = None


class ControllerStream(Protocol):
    """The interface every controller stream implements.

    Attributes:
        name: what the stream is (task name, file name).
        t_end: nominal duration of the task [s].
        sample_period: the controller's sample period [s].
        path: the geometric path, for the path-error metrics.
        q_start: joint configuration at the start of the task [rad].
        speed_override: the safety system's speed override, or None.
    """

    name: str
    t_end: float
    sample_period: float
    path: CartesianPath
    q_start: np.ndarray
    speed_override: SpeedOverride | None

    def setpoint(self, gamma: float) -> Setpoint:
        """Nominal setpoint at nominal time ``gamma`` [s] (clamped into [0, t_end])."""
        ...

    def pose(self, gamma: float) -> Pose:
        """The position and rotation of ``setpoint(gamma)`` (the same numbers), alone."""
        ...

    def joint_setpoint(self, gamma: float) -> np.ndarray:
        """Nominal joint configuration [rad] at nominal time ``gamma`` [s]."""
        ...

    def override(self, t: float) -> float:
        """Allowed fraction of nominal speed [-] at run time ``t`` [s]."""
        ...


class _Memo:
    """The last ``size`` setpoints by gamma [s]: the QP and the run logger ask for the same
    ones within a cycle and from one cycle to the next. A pose asked for is taken from a
    memoised setpoint where there is one, else computed alone (cheaper)."""

    def __init__(
        self, setpoint: Callable[[float], Setpoint], pose: Callable[[float], Pose], size: int = 8
    ) -> None:
        self._setpoint, self._pose, self.size = setpoint, pose, size
        self.memo: dict[float, Setpoint] = {}
        self.poses: dict[float, Pose] = {}

    def setpoint(self, gamma: float) -> Setpoint:
        sp = self.memo.get(gamma)
        if sp is None:
            sp = self._setpoint(gamma)
            _keep(self.memo, gamma, sp, self.size)
        return sp

    def pose(self, gamma: float) -> Pose:
        pose = self.poses.get(gamma)
        if pose is None:
            sp = self.memo.get(gamma)
            pose = self._pose(gamma) if sp is None else Pose(sp.position, sp.rotation)
            _keep(self.poses, gamma, pose, self.size)
        return pose


def _keep(memo: dict, key: float, value: object, size: int) -> None:
    if len(memo) >= size:
        del memo[next(iter(memo))]  # the oldest
    memo[key] = value


class _Override:
    """The speed-override part of a stream, shared by the implementations."""

    speed_override: SpeedOverride | None = None

    def override(self, t: float) -> float:
        return 1.0 if self.speed_override is None else self.speed_override.at(t)


def interp_rows(grid: np.ndarray, rows: np.ndarray, x: float) -> np.ndarray:
    """Linear interpolation of the rows of ``rows`` (len(grid), n) at ``x``, clamped."""
    i = int(np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 2))
    tau = min(max((x - grid[i]) / (grid[i + 1] - grid[i]), 0.0), 1.0)
    return rows[i] + tau * (rows[i + 1] - rows[i])


class SimulatedStream(_Override):
    """The simulated RP-1 controller: its planner's timing law for a task in ``t_end`` [s],
    with the safety system's ``speed_override`` if one is given."""

    def __init__(
        self,
        robot: Robot,
        task: TaskProfile,
        params: ScalingParams,
        t_end: float,
        speed_override: SpeedOverride | None = None,
    ) -> None:
        check_task_poses(robot, task)
        self.speed_override = speed_override
        self.robot = robot
        self.task = task
        self.name = task.name
        self.sample_period = params.T
        self.path = CartesianPath.from_task(task)
        self.planner = Planner(self.path, t_end, params.planner_v_max, params.planner_a_max)
        self.t_end = self.planner.t_end
        self.q_start = start_configuration(robot, self.planner, task.start)
        # setpoint() is pure: the QP and the run logger ask for the same gammas in a cycle
        memo = _Memo(self.planner.setpoint, self.planner.pose)
        self.setpoint, self.pose = memo.setpoint, memo.pose

    @property
    def n_samples(self) -> int:
        """Samples the controller emits: gamma = 0, T, ..., up to and including t_end."""
        return int(np.ceil(self.t_end / self.sample_period - 1e-9)) + 1

    @cached_property
    def joint_trajectory(self) -> JointTrajectory:
        """Nominal joint trajectory on the sample grid (IK of every setpoint)."""
        gammas = np.minimum(np.arange(self.n_samples) * self.sample_period, self.t_end)
        return nominal_joint_trajectory(self.robot, self.setpoint, gammas, self.q_start)

    def joint_setpoint(self, gamma: float) -> np.ndarray:
        traj = self.joint_trajectory
        return interp_rows(traj.gamma, traj.q, gamma)

    @property
    def plan_key(self) -> tuple:
        """What the unit-duration joint path depends on (robot and its position limits, task,
        planner limits, start): the key under which the plan check and the envelope share
        it."""
        p, lim = self.planner, self.robot.limits
        return (
            id(self.robot),
            lim.q_min.tobytes(),
            lim.q_max.tobytes(),
            id(self.task),
            p.v_max,
            p.a_max,
            self.q_start.tobytes(),
        )

    @cached_property
    def plan_digest(self) -> str | None:
        """What the unit-duration joint path depends on, by content (the robot's
        :attr:`~drfctl.robot.Robot.content_key`, the task's poses and moves, the planner's
        limits, the start): its key in the disk cache (:mod:`drfctl.cache`), shared by the
        envelope and the time-optimal bound; None for a robot built from a model alone."""
        robot = self.robot.content_key
        if robot is None:
            return None
        from drfctl.cache import digest

        task, p = self.task, self.planner
        poses = [
            (name, np.asarray(pose.position, dtype=float), np.asarray(pose.rotation, dtype=float))
            for name, pose in sorted(task.poses.items())
        ]
        moves = [(m.kind, m.to, m.via) for m in task.moves]
        limits = (float(p.v_max), float(p.a_max))
        return digest(robot, task.plane, task.start, poses, moves, limits, self.q_start)

    @cached_property
    def _plan(self) -> tuple[PlanCheck, JointTrajectory]:
        owners = (self.robot, self.task)
        return check_plan(
            self.robot, self.planner, self.q_start, self.plan_key, owners, self.plan_digest
        )

    @property
    def plan_check(self) -> PlanCheck:
        """Nominal peak limit ratios at this t_end and the planner time t_plan (eq. 9)."""
        return self._plan[0]

    @property
    def plan_trajectory(self) -> JointTrajectory:
        """The nominal joint trajectory at this t_end on the plan check's grid (inside each
        move, 400 samples a move): what a view draws (no IK of its own)."""
        return self._plan[1]


_XYZ = (0, 1, 2)
#: a recorded path's domega [rad/s^2] (piecewise-constant rates): one array for every
#: setpoint, read-only as the memoised setpoints' arrays are shared by their readers
_NO_DOMEGA = np.zeros(3)
_NO_DOMEGA.flags.writeable = False


@dataclass(frozen=True)
class StreamSamples:
    """Samples of a controller stream: nominal times gamma (N,) [s] from 0, strictly
    increasing; tool positions (N, 3) [m]; rotations (N, 3, 3); joint setpoints (N, n)
    [rad] or None."""

    gamma: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    q: np.ndarray | None


class RecordedStream(_Override):
    """A recorded (or external) controller stream, interpolated between its samples.

    Positions follow a cubic Hermite spline through the samples with central-difference
    tangents (continuous velocity); orientations are interpolated by slerp. The geometric
    path used by the metrics is the spline sampled 8 times per interval, as a polyline.
    """

    SUBSAMPLES = 8

    def __init__(
        self,
        robot: Robot,
        samples: StreamSamples,
        sample_period: float,
        name: str,
        speed_override: SpeedOverride | None = None,
    ) -> None:
        self.speed_override = speed_override
        self.robot = robot
        self.samples = samples
        self.name = name
        self.sample_period = sample_period
        self.t_end = float(samples.gamma[-1])
        g, p = samples.gamma, samples.position
        tangents = np.zeros_like(p)
        tangents[1:-1] = (p[2:] - p[:-2]) / (g[2:] - g[:-2])[:, None]
        tangents[0] = (p[1] - p[0]) / (g[1] - g[0])
        tangents[-1] = (p[-1] - p[-2]) / (g[-1] - g[-2])
        self._tangents = tangents
        self._log_rot = np.array(
            [
                pin.log3(R0.T @ R1)
                for R0, R1 in zip(samples.rotation[:-1], samples.rotation[1:], strict=True)
            ]
        )
        # per interval, for _setpoint: the knots as Python floats and the angular rate
        self._grid = g.tolist()
        pl, ml = p.tolist(), tangents.tolist()
        self._knots = list(zip(pl[:-1], ml[:-1], pl[1:], ml[1:], strict=True))
        self._omega = [
            R0 @ xi / (g1 - g0)
            for R0, xi, g0, g1 in zip(
                samples.rotation[:-1], self._log_rot, g[:-1], g[1:], strict=True
            )
        ]
        for omega in self._omega:  # handed out by the compiled setpoints as they are
            omega.flags.writeable = False
        # the spline as hermite_motion reads it (C-contiguous float64), and the rotations
        self._spline = (
            np.ascontiguousarray(g, dtype=float),
            np.ascontiguousarray(p, dtype=float),
            np.ascontiguousarray(tangents, dtype=float),
            np.ascontiguousarray(self._log_rot, dtype=float),
        )
        self._rotations = list(samples.rotation)
        # setpoint() is pure: the QP and the run logger ask for the same gammas in a cycle
        compiled = _hermite_motion is not None
        memo = _Memo(
            self._setpoint_compiled if compiled else self._setpoint,
            self._pose_compiled if compiled else self._pose,
        )
        self.setpoint, self.pose = memo.setpoint, memo.pose
        self.path = self._polyline_path()
        seed = samples.q[0] if samples.q is not None else robot.q_seed
        res = robot.ik(pin.SE3(samples.rotation[0], samples.position[0]), seed)
        if not res.converged:
            raise UnreachablePoseError(
                f"{name}: first setpoint", res.position_error_m, res.angle_error_rad, robot.name
            )
        self.q_start = res.q

    def _interval(self, gamma: float) -> tuple[int, float, float]:
        """Sample interval i of ``gamma`` [s], the position s in [0, 1] in it, its length
        h [s]."""
        grid = self._grid
        i = min(max(bisect.bisect_right(grid, gamma) - 1, 0), len(grid) - 2)
        g0 = grid[i]
        h = grid[i + 1] - g0
        return i, min(max((gamma - g0) / h, 0.0), 1.0), h

    @staticmethod
    def _hermite(s: float, h: float) -> tuple[tuple[float, ...], ...]:
        """Weights of (p_i, m_i, p_i+1, m_i+1) for the position, its first and its second
        derivative in s (the tangent weights times h)."""
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
        e00, e10, e01, e11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
        return (
            (h00, h10 * h, h01, h11 * h),
            (d00, d10 * h, d01, d11 * h),
            (e00, e10 * h, e01, e11 * h),
        )

    def _setpoint(self, gamma: float) -> Setpoint:
        g = min(max(gamma, 0.0), self.t_end)
        i, s, h = self._interval(g)
        # scalar arithmetic in the order of the vector form w0 p_i + w1 m_i + w2 p_i+1 + ...
        p0, m0, p1, m1 = self._knots[i]
        weights, (b0, b1, b2, b3), (c0, c1, c2, c3) = self._hermite(s, h)
        h2 = h**2
        position = self._position(i, weights)
        dpos = np.array([(b0 * p0[j] + b1 * m0[j] + b2 * p1[j] + b3 * m1[j]) / h for j in _XYZ])
        ddpos = np.array([(c0 * p0[j] + c1 * m0[j] + c2 * p1[j] + c3 * m1[j]) / h2 for j in _XYZ])
        return Setpoint(
            gamma=g,
            position=position,
            rotation=self.samples.rotation[i].dot(pin.exp3(s * self._log_rot[i])),
            dpos=dpos,
            omega=self._omega[i].copy(),
            ddpos=ddpos,
            domega=np.zeros(3),
        )

    def _pose(self, gamma: float) -> Pose:
        g = min(max(gamma, 0.0), self.t_end)
        i, s, h = self._interval(g)
        position = self._position(i, self._hermite(s, h)[0])
        return Pose(position, self.samples.rotation[i].dot(pin.exp3(s * self._log_rot[i])))

    def _setpoint_compiled(self, gamma: float) -> Setpoint:
        """:meth:`_setpoint` in one compiled call (``hermite_motion``, the same bits)."""
        g = min(max(gamma, 0.0), self.t_end)
        e = np.empty
        position, arg, dpos, ddpos = e(3), e(3), e(3), e(3)
        i = _hermite_motion(*self._spline, g, position, arg, dpos, ddpos)
        return Setpoint(
            g,
            position,
            self._rotations[i].dot(pin.exp3(arg)),
            dpos,
            self._omega[i],  # read-only, the interval's own
            ddpos,
            _NO_DOMEGA,
        )

    def _pose_compiled(self, gamma: float) -> Pose:
        """:meth:`_pose` in one compiled call."""
        g = min(max(gamma, 0.0), self.t_end)
        position, arg = np.empty(3), np.empty(3)
        i = _hermite_motion(*self._spline, g, position, arg)
        return Pose(position, self._rotations[i].dot(pin.exp3(arg)))

    def _position(self, i: int, weights: tuple[float, ...]) -> np.ndarray:
        """The spline's position [m] in interval i from its position weights."""
        p0, m0, p1, m1 = self._knots[i]
        a0, a1, a2, a3 = weights
        return np.array([a0 * p0[j] + a1 * m0[j] + a2 * p1[j] + a3 * m1[j] for j in _XYZ])

    def _polyline_path(self) -> CartesianPath:
        g = self.samples.gamma
        # np.linspace(g[i], g[i + 1], SUBSAMPLES, endpoint=False) for every i at once (the
        # same arithmetic: start + k (stop - start) / SUBSAMPLES)
        k = np.arange(self.SUBSAMPLES)
        step = (g[1:] - g[:-1]) / self.SUBSAMPLES
        fine = np.concatenate([(k[None, :] * step[:, None] + g[:-1, None]).ravel(), g[-1:]])
        # the spline at every subsample at once, with the operations of _setpoint
        i = np.clip(np.searchsorted(g, fine, side="right") - 1, 0, len(g) - 2)
        h = g[i + 1] - g[i]
        s = np.clip((fine - g[i]) / h, 0.0, 1.0)
        s2, s3 = s * s, s * s * s
        weights = (2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * h, -2 * s3 + 3 * s2, (s3 - s2) * h)
        p, m = self.samples.position, self._tangents
        terms = (p[i], m[i], p[i + 1], m[i + 1])
        pts = weights[0][:, None] * terms[0]
        for w, t in zip(weights[1:], terms[1:], strict=True):
            pts = pts + w[:, None] * t
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-12])
        pts = pts[keep]
        if len(pts) < 2:
            raise DrfctlError(f"{self.name}: the stream does not move")
        # R_k exp3(s log_k) of every subsample: the products s log_k at once, exp3 of each,
        # R_k exp3 in one stacked product (BLAS per matrix: the bits of R_k.dot(...) alone)
        ks = i[keep]
        args = s[keep][:, None] * self._log_rot[ks]
        rots = self.samples.rotation[ks] @ np.array([pin.exp3(a) for a in args])
        curve = Polyline(pts)
        orient = OrientationSpline.of_stack(tuple(curve.knots), rots)
        return CartesianPath([Move(curve, orient, "start", "end")], self.name)

    @cached_property
    def joint_trajectory(self) -> JointTrajectory:
        if self.samples.q is not None:
            # recorded joint setpoints: velocities and accelerations by finite differences
            g, q = self.samples.gamma, self.samples.q
            qdot = np.gradient(q, g, axis=0)
            return JointTrajectory(g, q, qdot, np.gradient(qdot, g, axis=0))
        return nominal_joint_trajectory(self.robot, self.setpoint, self.samples.gamma, self.q_start)

    def joint_setpoint(self, gamma: float) -> np.ndarray:
        traj = self.joint_trajectory
        return interp_rows(traj.gamma, traj.q, gamma)
