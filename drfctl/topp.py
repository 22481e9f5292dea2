"""The physical limit: minimum time of a task's path within the joint limits (TOPP-RA).

Each move of the task is a joint-space path q(ell) (IK along the Cartesian path by
continuation), executed from rest to rest, as fast as the joint velocity and acceleration
limits allow; t_opt is the sum over the moves. Computed with toppra.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drfctl.errors import DrfctlError, UnreachablePoseError
from drfctl.path import CartesianPath
from drfctl.robot import Robot

SAMPLES_PER_MOVE = 200  # IK samples of each move's joint path
GRIDPOINTS_PER_MOVE = 400  # TOPP-RA discretisation of each move
T_OPT_ENTRY = "t-opt"  # the moves' minimum times in the disk cache


@dataclass(frozen=True)
class TimeOptimal:
    """t_opt [s] of the whole task and of each move."""

    t_opt: float
    per_move: tuple[float, ...]


def joint_path(
    robot: Robot, path: CartesianPath, q_start: np.ndarray, samples: int = SAMPLES_PER_MOVE
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per move: arc lengths (samples,) [m] and joint configurations (samples, n) [rad]."""
    out = []
    q = q_start
    for m, move in enumerate(path.moves):
        ells = np.linspace(0.0, move.length, samples)
        qs = np.empty((samples, robot.dof))
        for i, ell in enumerate(ells):
            res = robot.ik(move.pose(float(ell)), q)
            if not res.converged:
                raise UnreachablePoseError(
                    f"move {m} at {ell:.4f} m",
                    res.position_error_m,
                    res.angle_error_rad,
                    robot.name,
                )
            qs[i] = q = res.q
        out.append((ells, qs))
    return out


def min_time_rest_to_rest(
    ss: np.ndarray,
    qs: np.ndarray,
    qdot_max: np.ndarray,
    qddot_max: np.ndarray,
    gridpoints: int = GRIDPOINTS_PER_MOVE,
) -> float:
    """Minimum duration [s] of the joint path qs(ss) from rest to rest (TOPP-RA)."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    toppra.setup_logging("WARNING")
    spline = toppra.SplineInterpolator(ss, qs)
    vel = toppra.constraint.JointVelocityConstraint(np.column_stack([-qdot_max, qdot_max]))
    acc = toppra.constraint.JointAccelerationConstraint(np.column_stack([-qddot_max, qddot_max]))
    grid = np.linspace(ss[0], ss[-1], gridpoints)
    instance = toppra.algorithm.TOPPRA(
        [vel, acc], spline, gridpoints=grid, parametrizer="ParametrizeConstAccel"
    )
    traj = instance.compute_trajectory(0.0, 0.0)
    if traj is None:
        raise DrfctlError("TOPP-RA found no feasible parametrisation")
    return float(traj.duration)


def time_optimal(
    robot: Robot, path: CartesianPath, q_start: np.ndarray, digest: str | None = None
) -> TimeOptimal:
    """t_opt of the task: every move from rest to rest within qdot_max and qddot_max. Kept
    on disk under ``digest`` (the robot, its limits, the path and the start by content:
    :attr:`~drfctl.stream.SimulatedStream.plan_digest`; None: not kept), the same bits,
    so that a later run needs neither the IK nor toppra."""
    lim = robot.limits
    key = None
    if digest is not None:
        from drfctl import cache

        key = cache.digest(digest, cache.distribution("toppra"), cache.distribution("scipy"))
        stored = cache.load(T_OPT_ENTRY, key, len(path.moves))
        if stored is not None and (stored > 0).all():
            per_move = tuple(float(t) for t in stored)
            return TimeOptimal(sum(per_move), per_move)
    per_move = tuple(
        min_time_rest_to_rest(ss, qs, lim.qdot_max, lim.qddot_max)
        for ss, qs in joint_path(robot, path, q_start)
    )
    if key is not None:
        cache.store(T_OPT_ENTRY, key, np.array(per_move))
    return TimeOptimal(sum(per_move), per_move)
