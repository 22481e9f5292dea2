"""The simulated RP-1 planner: nominal timing law of a task and its nominal joint trajectory.

Gamma is the nominal time [s]: x_d(gamma) is where the controller's own planner puts the
tool at time gamma, for gamma in [0, t_end]. Each move follows a trapezoidal speed profile
in arc length and ends at rest; the move times come from a Cartesian cruise speed and
acceleration and are then scaled together to last t_end, so that shrinking t_end by a
factor lambda multiplies speeds by 1/lambda and accelerations by 1/lambda^2 (eq. 9).
"""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from drfctl import linalg
from drfctl.errors import DrfctlError, UnreachablePoseError
from drfctl.path import CartesianPath
from drfctl.plan_kernel import flatten, planner_motion
from drfctl.robot import Robot


@dataclass(frozen=True)
class Trapezoid:
    """Trapezoidal (or triangular) speed profile over one move of ``length`` [m].

    Times [s], cruise speed [m/s] and acceleration [m/s^2] after the scaling to t_end.
    """

    length: float
    t_acc: float
    t_total: float
    v_peak: float
    accel: float

    @staticmethod
    def plan(length: float, v_max: float, a_max: float) -> Trapezoid:
        if length >= v_max**2 / a_max:
            t_acc = v_max / a_max
            return Trapezoid(length, t_acc, length / v_max + t_acc, v_max, a_max)
        t_acc = float(np.sqrt(length / a_max))
        return Trapezoid(length, t_acc, 2.0 * t_acc, a_max * t_acc, a_max)

    def scaled(self, lam: float) -> Trapezoid:
        """The same profile lasting ``lam`` times as long (eq. 9)."""
        return Trapezoid(
            self.length,
            self.t_acc * lam,
            self.t_total * lam,
            self.v_peak / lam,
            self.accel / lam**2,
        )

    def at(self, tau: float) -> tuple[float, float, float]:
        """Arc length [m], its rate [m/s] and acceleration [m/s^2] at time ``tau`` in the move."""
        ta, tt, v, a = self.t_acc, self.t_total, self.v_peak, self.accel
        if tau <= 0.0:
            return 0.0, 0.0, 0.0
        if tau >= tt:
            return self.length, 0.0, 0.0
        if tau < ta:
            return 0.5 * a * tau**2, a * tau, a
        if tau <= tt - ta:
            return 0.5 * a * ta**2 + v * (tau - ta), v, 0.0
        r = tt - tau
        return self.length - 0.5 * a * r**2, a * r, -a


class PathPoint(NamedTuple):
    """Where the timing law is at one gamma: move index, arc length and its derivatives.

    ell [m], ell_dot [m/s], ell_ddot [m/s^2] (derivatives w.r.t. gamma).
    """

    move: int
    ell: float
    ell_dot: float
    ell_ddot: float


class TimingLaw:
    """Nominal timing law of a path over [0, t_end] [s], one trapezoid per move."""

    def __init__(self, path: CartesianPath, t_end: float, v_max: float, a_max: float) -> None:
        base = [Trapezoid.plan(m.length, v_max, a_max) for m in path.moves]
        self.t_planner = sum(p.t_total for p in base)  # the planner's own time, lambda = 1
        lam = t_end / self.t_planner
        self.profiles = [p.scaled(lam) for p in base]
        self.starts = np.concatenate([[0.0], np.cumsum([p.t_total for p in self.profiles])])
        self.t_end = float(t_end)
        self.starts[-1] = self.t_end  # exact, whatever the round-off of the sum
        self._starts = self.starts.tolist()

    def at(self, gamma: float) -> PathPoint:
        m = bisect.bisect_right(self._starts, gamma) - 1
        m = min(max(m, 0), len(self.profiles) - 1)
        ell, ell_dot, ell_ddot = self.profiles[m].at(gamma - self._starts[m])
        return PathPoint(m, ell, ell_dot, ell_ddot)

    @property
    def stop_times(self) -> np.ndarray:
        """Nominal times [s] at which the timing law is at rest (ends of moves)."""
        return self.starts[1:].copy()


class Pose(NamedTuple):
    """A pose of the nominal path x_d(gamma): position (3,) [m], rotation matrix (3, 3)."""

    position: np.ndarray
    rotation: np.ndarray


class Setpoint(NamedTuple):
    """Nominal setpoint x_d(gamma) and its derivatives with respect to gamma.

    position [m], rotation (3x3), dpos [m/s], omega [rad/s] (base frame; d/dgamma),
    ddpos [m/s^2], domega [rad/s^2] (second derivatives w.r.t. gamma).
    """

    gamma: float
    position: np.ndarray
    rotation: np.ndarray
    dpos: np.ndarray
    omega: np.ndarray
    ddpos: np.ndarray
    domega: np.ndarray

    @property
    def pose(self) -> pin.SE3:
        return pin.SE3(self.rotation, self.position)

    @property
    def velocity(self) -> np.ndarray:
        """Spatial derivative [dpos; omega] (6,)."""
        return np.concatenate([self.dpos, self.omega])

    @property
    def acceleration(self) -> np.ndarray:
        return np.concatenate([self.ddpos, self.domega])


class Planner:
    """The RP-1 planner of one task: path + timing law, queried at any gamma."""

    def __init__(self, path: CartesianPath, t_end: float, v_max: float, a_max: float) -> None:
        self.path = path
        self.v_max = v_max  # [m/s] Cartesian cruise speed before the scaling to t_end
        self.a_max = a_max  # [m/s^2]
        self.timing = TimingLaw(path, t_end, v_max, a_max)
        self._t_end = self.timing.t_end
        # the compiled setpoints (None: a path the kernel does not know, or no kernel)
        self.flat = flatten(path, self.timing._starts, self.timing.profiles)

    @property
    def t_end(self) -> float:
        return self._t_end

    def setpoint(self, gamma: float) -> Setpoint:
        g = min(max(gamma, 0.0), self._t_end)
        flat = self.flat
        if flat is None:
            return self.setpoint_of(g)
        e = np.empty
        position, arg, dpos, ddpos, omega, domega = e(3), e(3), e(3), e(3), e(3), e(3)
        p = planner_motion(flat.data, g, position, arg, dpos, ddpos, omega, domega)
        R = flat.rotations[p]
        rotation = R.dot(pin.exp3(arg)) if flat.turns[p] else R
        return Setpoint(g, position, rotation, dpos, omega, ddpos, domega)

    def setpoint_of(self, g: float) -> Setpoint:
        """:meth:`setpoint` at ``g`` in [0, t_end] [s] through the path's own objects: the
        reference of the compiled one, and what serves without it."""
        m, ell, ell_dot, ell_ddot = self.timing.at(g)
        move = self.path.moves[m]
        position, dpos, ddpos = move.curve.motion(ell, ell_dot, ell_ddot)
        rotation, omega, domega = move.orientation.motion(ell, ell_dot, ell_ddot)
        return Setpoint(g, position, rotation, dpos, omega, ddpos, domega)

    def pose(self, gamma: float) -> Pose:
        """The position and rotation of :meth:`setpoint` (the same numbers), alone."""
        g = min(max(gamma, 0.0), self._t_end)
        flat = self.flat
        if flat is None:
            return self.pose_of(g)
        position, arg = np.empty(3), np.empty(3)
        p = planner_motion(flat.data, g, position, arg)
        R = flat.rotations[p]
        return Pose(position, R.dot(pin.exp3(arg)) if flat.turns[p] else R)

    def pose_of(self, g: float) -> Pose:
        """:meth:`pose` at ``g`` in [0, t_end] [s] through the path's own objects."""
        m, ell, _, _ = self.timing.at(g)
        move = self.path.moves[m]
        position, _, _ = move.curve.evaluate(ell)
        return Pose(position, move.orientation.rotation(ell))


@dataclass(frozen=True)
class JointTrajectory:
    """Nominal joint trajectory sampled at times ``gamma`` [s]: q [rad], qdot, qddot."""

    gamma: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray

    def scaled(self, t_end: float) -> JointTrajectory:
        """This trajectory of a t_end = 1 s timing law at ``t_end`` [s] (eq. 9): the same
        configurations at gamma t_end, velocities / t_end, accelerations / t_end^2."""
        return JointTrajectory(
            self.gamma * t_end, self.q, self.qdot / t_end, self.qddot / (t_end * t_end)
        )

    def peak_ratios(self, robot: Robot) -> tuple[float, float]:
        """max |qdot|/qdot_max and max |qddot|/qddot_max over the trajectory."""
        lim = robot.limits
        return (
            float(np.max(np.abs(self.qdot) / lim.qdot_max)),
            float(np.max(np.abs(self.qddot) / lim.qddot_max)),
        )


def nominal_joint_trajectory(
    robot: Robot, setpoint, gammas: np.ndarray, q_start: np.ndarray, gamma_scale: float = 1.0
) -> JointTrajectory:
    """IK of x_d(gamma) along ``gammas`` by continuation from ``q_start``.

    Velocities and accelerations are exact for the sampled gammas:
    qdot = J^-1 xdot_d, qddot = J^-1 (xddot_d - Jdot qdot).
    ``setpoint`` is any callable gamma -> :class:`Setpoint`; an unreachable pose is named
    at gamma x ``gamma_scale`` (a unit-duration path's caller's t_end).
    """
    n = robot.dof
    q = np.zeros((len(gammas), n))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    q_prev = q_start
    for k, g in enumerate(gammas):
        sp = setpoint(float(g))
        res = robot.ik(sp.pose, q_prev)
        if not res.converged:
            raise UnreachablePoseError(
                f"x_d(gamma = {g * gamma_scale:.4f} s)",
                res.position_error_m,
                res.angle_error_rad,
                robot.name,
            )
        J = robot.jacobian(res.q)
        # numpy's LAPACK solve called directly: the same numbers, without its per-call cost
        qd[k] = linalg.solve(J, sp.velocity) if n == 6 else np.linalg.pinv(J) @ sp.velocity
        Jd = robot.jacobian_dot(res.q, qd[k])
        rhs = sp.acceleration - Jd @ qd[k]
        qdd[k] = linalg.solve(J, rhs) if n == 6 else np.linalg.pinv(J) @ rhs
        q[k] = q_prev = res.q
    return JointTrajectory(np.asarray(gammas, dtype=float), q, qd, qdd)


def check_task_poses(robot: Robot, task) -> None:
    """Every pose of the task must be reachable inside the joint limits (names the pose).

    Poses are solved in task order, each seeded with the previous solution and, failing
    that, with the robot's seed, so the check follows the arm along the task.
    """
    q = robot.q_seed
    for name, pose in task.poses.items():
        target = pin.SE3(pose.rotation, pose.position)
        res = robot.ik(target, q)
        if not res.converged:
            res = robot.ik(target)
        if not res.converged:
            raise UnreachablePoseError(
                f"{name} of {task.source}", res.position_error_m, res.angle_error_rad, robot.name
            )
        q = res.q


def start_configuration(robot: Robot, planner: Planner, pose_name: str) -> np.ndarray:
    """Joint configuration at the task's start pose, from the robot's IK seed."""
    res = robot.ik(planner.setpoint(0.0).pose)
    if not res.converged:
        raise UnreachablePoseError(pose_name, res.position_error_m, res.angle_error_rad, robot.name)
    return res.q


@dataclass(frozen=True)
class PlanCheck:
    """Feasibility of the nominal trajectory: peak ratios at t_end and the planner time.

    t_plan [s]: the shortest t_end at which the nominal joint trajectory respects the
    velocity and acceleration limits (speeds scale with 1/lambda, accelerations with
    1/lambda^2, eq. 9).
    """

    t_plan: float
    peak_vel_ratio: float
    peak_acc_ratio: float


#: samples of the nominal joint path strictly inside each move (the plan check's and the
#: look-ahead envelope's grid)
SAMPLES_PER_MOVE = 400
#: unit-duration joint paths kept per process (a paper worker needs 2)
UNIT_CACHE_SIZE = 16
JOINT_PATH_ENTRY = "joint-path"  # the unit joint paths' kind in the disk cache
_UNIT_PATHS: dict[tuple, tuple[tuple[object, ...], JointTrajectory]] = {}


def plan_grid(planner: Planner, samples_per_move: int = SAMPLES_PER_MOVE) -> np.ndarray:
    """Nominal times [s] strictly inside each move, where the trapezoid's derivatives are
    defined (the exact move boundaries, where q'' jumps, are avoided)."""
    starts = planner.timing.starts
    return np.concatenate(
        [np.linspace(a, b, samples_per_move + 2)[1:-1] for a, b in itertools.pairwise(starts)]
    )


def unit_joint_path(
    robot: Robot,
    planner: Planner,
    q_start: np.ndarray,
    key: tuple | None = None,
    owners: tuple[object, ...] = (),
    digest: str | None = None,
) -> JointTrajectory:
    """The nominal joint trajectory of ``planner``'s path and planner limits at t_end = 1 s
    on :func:`plan_grid`: the IK along the path, one for every t_end (eq. 9 scales it, see
    :meth:`JointTrajectory.scaled`), so a sweep's cases of one task share it. Kept per
    ``key`` (robot, task, planner limits, start; None: not kept) in the process; ``owners``:
    the objects whose ids the key holds, kept alive with it so no id is reused. Kept on
    disk too under ``digest`` (the same inputs by content, see
    :attr:`~drfctl.stream.SimulatedStream.plan_digest`; None: not kept there), the same
    bits. The same computation whichever case asks first: results do not depend on the
    order of a sweep."""
    hit = _UNIT_PATHS.get(key) if key is not None else None
    if hit is not None:
        return hit[1]
    unit = Planner(planner.path, 1.0, planner.v_max, planner.a_max)
    grid = plan_grid(unit)
    traj = _stored_joint_path(grid, robot.dof, digest)
    if traj is None:
        traj = nominal_joint_trajectory(robot, unit.setpoint, grid, q_start, planner.t_end)
        if digest is not None:
            from drfctl import cache

            cache.store(JOINT_PATH_ENTRY, digest, np.concatenate([traj.q, traj.qdot, traj.qddot]))
    if key is not None:
        if len(_UNIT_PATHS) >= UNIT_CACHE_SIZE:
            del _UNIT_PATHS[next(iter(_UNIT_PATHS))]  # the oldest
        _UNIT_PATHS[key] = (owners, traj)
    return traj


def _stored_joint_path(grid: np.ndarray, n: int, digest: str | None) -> JointTrajectory | None:
    """The unit joint path on ``grid`` of ``n`` joints kept on disk under ``digest`` (q,
    q', q'' stacked, (3 N, n)), or None."""
    if digest is None:
        return None
    from drfctl import cache

    rows = len(grid)
    stored = cache.load(JOINT_PATH_ENTRY, digest, 3 * rows * n)
    if stored is None:
        return None
    q, qd, qdd = stored.reshape(3, rows, n).copy()
    return JointTrajectory(grid, q, qd, qdd)


def check_plan(
    robot: Robot,
    planner: Planner,
    q_start: np.ndarray,
    key: tuple | None = None,
    owners: tuple[object, ...] = (),
    digest: str | None = None,
) -> tuple[PlanCheck, JointTrajectory]:
    """The nominal joint trajectory at the planner's t_end (from :func:`unit_joint_path`,
    kept per ``key`` and on disk per ``digest``), its position limits checked, and t_plan."""
    t_end = planner.t_end
    traj = unit_joint_path(robot, planner, q_start, key, owners, digest).scaled(t_end)
    if not robot.within_limits(traj.q):  # every sample at once; then the first outside
        for k in np.flatnonzero([not robot.within_limits(q) for q in traj.q])[:1]:
            at = f"nominal trajectory at gamma = {traj.gamma[k]:.4f} s"
            robot.check_within_limits(traj.q[k], at)
    vr, ar = traj.peak_ratios(robot)
    t_plan = t_end * max(vr, float(np.sqrt(ar)))
    if not np.isfinite(t_plan):
        raise DrfctlError("nominal joint trajectory is not finite (singular configuration?)")
    return PlanCheck(t_plan, vr, ar), traj
