"""Run metrics of Section IV-A: path errors, slowdown and peak limit ratios."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from drfctl.path import Path
from drfctl.robot import Robot
from drfctl.rotations import angles_between
from drfctl.simulate import Trace


@dataclass(frozen=True)
class PathErrors:
    """Per-sample path errors of the tool: translation [m] and angle [rad]."""

    translation_m: np.ndarray
    angle_rad: np.ndarray


def path_errors(robot: Robot, path: Path, q: np.ndarray) -> PathErrors:
    """Errors of the tool at each configuration of ``q`` (N, n) with respect to ``path``.

    Translation: distance from the tool position to the closest point of the path (not to
    the time-indexed setpoint). Angle: between the tool frame and the path's frame at that
    closest point.
    """
    positions, rotations = robot.tool_poses(q)
    return pose_errors(path, positions, rotations)


def pose_errors(path: Path, positions: np.ndarray, rotations: np.ndarray) -> PathErrors:
    """:func:`path_errors` for tool positions (N, 3) [m] and rotation matrices."""
    dist, move, ell = path.distance(positions)
    on_path = np.array(
        [path.moves[m].orientation.rotation(e) for m, e in zip(move, ell, strict=True)]
    )
    return PathErrors(dist, angles_between(on_path, np.asarray(rotations)))


@dataclass(frozen=True)
class RunMetrics:
    """Summary of one run, the keys of ``drfctl run --json``.

    t_end, t_real [s]; t_ratio = t_real / t_end (Table III); e_max_m, e_mean_m [m]
    (Table I); e_max_rad, e_mean_rad [rad] (Table II); peak_vel_ratio, peak_acc_ratio:
    max over cycles and joints of |qdot| / qdot_max and |qddot| / qddot_max; cycles;
    sample_period [s]; max_delay_s [s]: largest t - gamma; qp_solve_us_median [us];
    near_singular_cycles: cycles with sigma_min(J) below singular_sigma;
    peak_jerk_ratio: max |qdddot| / qdddot_max (None without jerk limits);
    override_cycles: cycles the speed override capped (value below 1).
    """

    robot: str
    task: str
    method: str
    t_end: float
    t_real: float
    t_ratio: float
    e_max_m: float
    e_mean_m: float
    e_max_rad: float
    e_mean_rad: float
    peak_vel_ratio: float
    peak_acc_ratio: float
    cycles: int
    sample_period: float
    max_delay_s: float
    qp_solve_us_median: float
    near_singular_cycles: int
    peak_jerk_ratio: float | None = None
    override_cycles: int = 0

    def as_dict(self) -> dict[str, float | int | str]:
        return dataclasses.asdict(self)


def run_metrics(
    robot: Robot, path: Path, trace: Trace, task: str, method: str, singular_sigma: float = 0.02
) -> RunMetrics:
    """Metrics of a run over all its configurations q_0 .. q_N."""
    err = path_errors(robot, path, trace.q_all)
    lim = robot.limits
    return RunMetrics(
        robot=robot.name,
        task=task,
        method=method,
        t_end=trace.t_end,
        t_real=trace.t_real,
        t_ratio=trace.t_real / trace.t_end,
        e_max_m=float(err.translation_m.max()),
        e_mean_m=float(err.translation_m.mean()),
        e_max_rad=float(err.angle_rad.max()),
        e_mean_rad=float(err.angle_rad.mean()),
        peak_vel_ratio=float(np.max(np.abs(trace.qdot) / lim.qdot_max)),
        peak_acc_ratio=float(np.max(np.abs(trace.qddot) / lim.qddot_max)),
        cycles=trace.cycles,
        sample_period=trace.T,
        max_delay_s=float(np.max(trace.e_gamma)),
        qp_solve_us_median=float(np.median(trace.solve_us)),
        near_singular_cycles=int(np.sum(trace.sigma_min < singular_sigma)),
        peak_jerk_ratio=None
        if lim.qdddot_max is None
        else float(np.max(np.abs(trace.qdddot) / lim.qdddot_max)),
        override_cycles=int(np.sum(trace.override < 1.0)),
    )
