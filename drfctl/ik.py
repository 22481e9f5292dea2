"""Inverse kinematics: Gauss-Newton from the seed, then damped multi-start.

:func:`solve` first runs the plain damped Gauss-Newton of the SE(3) log error from the seed
(steps clipped into the position limits): fast where the seed is near, as along a path
sampled densely, and what every earlier run used, so their results are unchanged. Where
that does not converge (a far seed, a step stuck on a limit), it restarts with
Levenberg-Marquardt (adaptive damping, a step kept only if it lowers the error) from the
seed, the robot's own seed and :data:`RESTARTS` configurations drawn within the limits
(a fixed random generator: the same call gives the same answer), and returns, of the
converged solutions, the one closest to the seed, so a path solved pose after pose stays on
one branch. A pose is refused only if no start reaches it; the result then carries the
smallest residual found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from drfctl import linalg
from drfctl.rotations import pose_error

if TYPE_CHECKING:
    from drfctl.robot import Robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
RESTARTS = 24  # configurations drawn within the limits after the seed and the robot's seed
LM_ITER = 150  # Levenberg-Marquardt iterations per start
SEED = 20201  # of the generator that draws the restarts
_EYE6 = np.eye(6)
#: a joint with no position limit (continuous) is drawn in [-pi, pi] for a restart
UNBOUNDED_SPAN = np.pi


@dataclass(frozen=True)
class IKResult:
    """Outcome of an inverse kinematics solve.

    Attributes:
        q: configuration [rad]; position_error_m, angle_error_rad: final residuals;
        converged: residuals below tolerance and q inside the position limits;
        starts: how many starts were tried (1: the seed's Gauss-Newton was enough).
    """

    q: np.ndarray
    position_error_m: float
    angle_error_rad: float
    converged: bool
    starts: int = 1


class _Target(NamedTuple):
    """A target pose's position (3,) [m] and rotation (3, 3), taken out of its SE3 once."""

    position: np.ndarray
    rotation: np.ndarray

    @staticmethod
    def of(pose: pin.SE3) -> _Target:
        return _Target(pose.translation, pose.rotation)


def _pose_error(robot: Robot, q: np.ndarray, target: _Target) -> np.ndarray:
    """:meth:`Robot.pose_error` on the target's arrays, taken out of its SE3 once."""
    tool = robot.tool_placement(q)
    return pose_error(tool.translation, tool.rotation, target.position, target.rotation)


def _jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    return pin.computeFrameJacobian(robot.model, robot.data, q, robot.frame_id, _LWA)


def _clip(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """np.clip's numbers (NaN kept) at a third of its per-call cost."""
    return np.minimum(np.maximum(q, lo), hi)


def _norms(err: np.ndarray) -> tuple[float, float]:
    """|position error| [m], |angle error| [rad]: np.linalg.norm's sqrt(x . x), without its
    per-call cost (a dense IK of a path calls this thousands of times)."""
    p, a = err[:3], err[3:]
    return math.sqrt(p.dot(p)), math.sqrt(a.dot(a))


def _result(
    robot: Robot, q: np.ndarray, err: np.ndarray, tol_m: float, tol_rad: float, starts: int
) -> IKResult:
    pos, ang = _norms(err)
    ok = pos < max(tol_m, 1e-9) and ang < max(tol_rad, 1e-9) and robot.within_limits(q)
    return IKResult(q, pos, ang, ok, starts)


def gauss_newton(
    robot: Robot,
    target_pose: pin.SE3,
    q0: np.ndarray,
    tol_m: float,
    tol_rad: float,
    max_iter: int,
    damping: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Damped Gauss-Newton on the SE(3) log error from ``q0``, steps clipped into the
    limits: the configuration and its error [m, rad] after at most ``max_iter`` steps."""
    q = np.array(q0, dtype=float)
    lo, hi = robot.limits.q_min, robot.limits.q_max
    damped = damping * _EYE6
    target = _Target.of(target_pose)
    err = _pose_error(robot, q, target)
    for _ in range(max_iter):
        pos, ang = _norms(err)
        if pos < tol_m and ang < tol_rad:
            break
        J = _jacobian(robot, q)
        # numpy's LAPACK solve, called directly (NaN where singular: never converged)
        dq = J.T @ linalg.solve(J @ J.T + damped, err)
        q = _clip(q + dq, lo, hi)
        err = _pose_error(robot, q, target)
    return q, err


def levenberg_marquardt(
    robot: Robot, target_pose: pin.SE3, q0: np.ndarray, tol_m: float, tol_rad: float
) -> tuple[np.ndarray, np.ndarray]:
    """Levenberg-Marquardt from ``q0`` within the limits: a step is kept only if it lowers
    the squared error (then the damping falls), else the damping rises and it is retried."""
    lo, hi = robot.limits.q_min, robot.limits.q_max
    target = _Target.of(target_pose)
    q = _clip(np.array(q0, dtype=float), lo, hi)
    err = _pose_error(robot, q, target)
    cost = float(err @ err)
    lam = 1e-2
    n = robot.dof
    for _ in range(LM_ITER):
        if np.linalg.norm(err[:3]) < tol_m and np.linalg.norm(err[3:]) < tol_rad:
            break
        J = _jacobian(robot, q)
        H = J.T @ J
        g = J.T @ err
        while lam < 1e8:
            dq = np.linalg.solve(H + lam * (np.diag(np.diag(H)) + 1e-6 * np.eye(n)), g)
            q_new = _clip(q + dq, lo, hi)
            err_new = _pose_error(robot, q_new, target)
            cost_new = float(err_new @ err_new)
            if cost_new < cost:
                q, err, cost = q_new, err_new, cost_new
                lam = max(lam / 3.0, 1e-9)
                break
            lam *= 4.0
        else:
            break  # no step lowers the error: a local minimum (or a limit) holds it
    return q, err


def restarts(robot: Robot, count: int = RESTARTS) -> np.ndarray:
    """``count`` configurations (count, n) drawn uniformly within the position limits (a
    joint without one within [-pi, pi]), always the same ones for a robot's limits."""
    lo = np.maximum(robot.limits.q_min, -UNBOUNDED_SPAN)
    hi = np.minimum(robot.limits.q_max, UNBOUNDED_SPAN)
    rng = np.random.default_rng(SEED)
    return lo + rng.random((count, robot.dof)) * (hi - lo)


def solve(
    robot: Robot,
    target_pose: pin.SE3,
    q_seed: np.ndarray | None = None,
    tol_m: float = 1e-10,
    tol_rad: float = 1e-10,
    max_iter: int = 200,
    damping: float = 1e-10,
) -> IKResult:
    """A configuration within the limits that puts the tool at ``target`` (see the module
    docstring): ``target_pose`` of the tool frame; ``q_seed`` [rad] defaults to the robot's
    seed. Tolerances [m], [rad]."""
    seed = np.array(robot.q_seed if q_seed is None else q_seed, dtype=float)
    q, err = gauss_newton(robot, target_pose, seed, tol_m, tol_rad, max_iter, damping)
    first = _result(robot, q, err, tol_m, tol_rad, 1)
    if first.converged:
        return first
    # the LM solutions polished by Gauss-Newton to the tolerance asked for
    starts = [seed, np.asarray(robot.q_seed, dtype=float), *restarts(robot)]
    best, found = first, []
    for i, q0 in enumerate(starts, start=1):
        q, err = levenberg_marquardt(robot, target_pose, q0, max(tol_m, 1e-9), max(tol_rad, 1e-9))
        q, err = gauss_newton(robot, target_pose, q, tol_m, tol_rad, 20, damping)
        res = _result(robot, q, err, tol_m, tol_rad, i)
        if res.converged:
            found.append(res)
        elif res.position_error_m + res.angle_error_rad < (
            best.position_error_m + best.angle_error_rad
        ):
            best = res
    if not found:
        return IKResult(best.q, best.position_error_m, best.angle_error_rad, False, len(starts))
    closest = min(found, key=lambda r: float(np.linalg.norm(r.q - seed)))
    return IKResult(closest.q, closest.position_error_m, closest.angle_error_rad, True, len(starts))
