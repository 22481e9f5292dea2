"""Run metrics of Section IV-A: path errors, slowdown and peak limit ratios."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from drfctl.nearest import SegmentTree
from drfctl.path import CartesianPath
from drfctl.record import PathErrors, RunRecord, ToolPoses, pose_errors
from drfctl.robot import Robot

__all__ = ["PathErrors", "RunMetrics", "path_errors", "pose_errors", "run_metrics"]


def median(values: np.ndarray) -> float:
    """np.median of a 1-D array, the same value (the middle of the sorted values, or the
    mean of the two middle ones; NaN where one is NaN or there are none) without its import
    of numpy.ma, 10 ms of every run's start."""
    ordered = np.sort(values)  # NaN sorts last
    n = len(ordered)
    if n == 0 or np.isnan(ordered[-1]):
        return float("nan")
    k = n // 2
    return float(ordered[k]) if n % 2 else float((ordered[k - 1] + ordered[k]) / 2.0)


def path_errors(robot: Robot, path: CartesianPath, q: np.ndarray) -> PathErrors:
    """Path errors of the tool at each configuration of ``q`` (N, n) [rad]; see
    :func:`~drfctl.record.pose_errors`."""
    return ToolPoses.of(robot, path, q).errors


@dataclass(frozen=True)
class RunMetrics:
    """Summary of one run, the keys of ``drfctl run --json``.

    t_end, t_real [s]; t_ratio = t_real / t_end (Table III); e_max_m, e_mean_m [m]
    (Table I); e_max_rad, e_mean_rad [rad] (Table II); peak_vel_ratio, peak_acc_ratio:
    max over cycles and joints of |qdot| / qdot_max and |qddot| / qddot_max; cycles;
    sample_period [s]; max_delay_s [s]: largest t - gamma; qp_solve_us_median [us];
    near_singular_cycles: cycles with sigma_min(J) below singular_sigma;
    peak_jerk_ratio: max |qdddot| / qdddot_max (None without jerk limits);
    override_cycles: cycles the speed override capped (value below 1);
    path_miss_m [m]: path progress as a distance, the largest distance from a point of the
    path (every :data:`MISS_SPACING_M` of arc length) to the nearest tool position of the run;
    about e_max_m or less for a run that traversed its path, about the path's size for
    one that ended without (e_max_m, the tool's distance to the path, cannot tell);
    traversed: path_miss_m <= 2 e_max_m + the tool's largest step between two cycles (a
    tool that follows the path within e_max_m from its start to its end passes within
    e_max_m of every point of it, 1.4 e_max_m of a right-angled corner it cuts).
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
    path_miss_m: float = 0.0
    traversed: bool = True

    def as_dict(self) -> dict[str, float | int | str]:
        return dataclasses.asdict(self)

    def summary(self) -> str:
        """The indented lines ``drfctl run`` and ``replay`` print."""
        lines = [
            f"  t_real {self.t_real:.3f} s   t_real/t_end {self.t_ratio:.3f}   {self.cycles} "
            f"cycles of {self.sample_period * 1e3:g} ms",
            f"  path error  translation max {self.e_max_m:.3e} m  mean {self.e_mean_m:.3e} m   "
            f"angle max {self.e_max_rad:.3e} rad  mean {self.e_mean_rad:.3e} rad",
            f"  peak |qdot|/qdot_max {self.peak_vel_ratio:.4f}   peak |qddot|/qddot_max "
            f"{self.peak_acc_ratio:.4f}"
            + (
                ""
                if self.peak_jerk_ratio is None
                else f"   peak |qdddot|/qdddot_max {self.peak_jerk_ratio:.4f}"
            )
            + ("" if self.method == "none" else f"   QP median {self.qp_solve_us_median:.0f} us"),
        ]
        if self.override_cycles:
            lines.append(
                f"  speed override: {self.override_cycles} cycles capped "
                f"({self.override_cycles * self.sample_period:.3f} s), largest delay t - gamma "
                f"{self.max_delay_s:.3f} s"
            )
        return "\n".join(lines)


#: arc length between the points of the path at which path_miss_m is measured [m]
MISS_SPACING_M = 0.005


def traversed(path_miss_m: float, e_max_m: float, tool: np.ndarray) -> bool:
    """Whether the tool positions ``tool`` (N, 3) traversed the path: see
    :class:`RunMetrics`."""
    step = float(np.linalg.norm(np.diff(tool, axis=0), axis=1).max()) if len(tool) > 1 else 0.0
    return bool(path_miss_m <= 2.0 * e_max_m + step)


def path_miss(path: CartesianPath, tool: np.ndarray) -> float:
    """Largest distance [m] from a point of ``path`` (one every :data:`MISS_SPACING_M`) to
    the nearest of the tool positions ``tool`` (N, 3): 0 if the tool passed every point."""
    points = np.concatenate(
        [
            m.curve.positions(
                np.linspace(0.0, m.length, max(2, int(np.ceil(m.length / MISS_SPACING_M))))
            )
            for m in path.moves
        ]
    )
    return float(SegmentTree.of_points(tool).nearest(points).distance.max())


def run_metrics(
    robot: Robot,
    record: RunRecord,
    task: str,
    method: str,
    singular_sigma: float = 0.02,
    path: CartesianPath | None = None,
) -> RunMetrics:
    """Metrics of a run over all its configurations q_0 .. q_N (``drfctl run`` and
    ``drfctl inspect`` alike); ``path``: the task's, for path_miss_m (NaN without)."""
    trace, err = record.trace, record.errors
    lim = robot.limits
    e_max_m = float(err.translation_m.max())
    miss = np.nan if path is None else path_miss(path, record.tool.positions)
    return RunMetrics(
        robot=robot.name,
        task=task,
        method=method,
        t_end=trace.t_end,
        t_real=trace.t_real,
        t_ratio=trace.t_real / trace.t_end,
        e_max_m=e_max_m,
        e_mean_m=float(err.translation_m.mean()),
        e_max_rad=float(err.angle_rad.max()),
        e_mean_rad=float(err.angle_rad.mean()),
        peak_vel_ratio=float(np.max(np.abs(trace.qdot) / lim.qdot_max)),
        peak_acc_ratio=float(np.max(np.abs(trace.qddot) / lim.qddot_max)),
        cycles=trace.cycles,
        sample_period=trace.T,
        max_delay_s=float(np.max(trace.e_gamma)),
        qp_solve_us_median=median(trace.solve_us),
        near_singular_cycles=int(np.sum(trace.sigma_min < singular_sigma)),
        peak_jerk_ratio=None
        if lim.qdddot_max is None
        else float(np.max(np.abs(trace.qdddot) / lim.qdddot_max)),
        override_cycles=int(np.sum(trace.override < 1.0)),
        path_miss_m=miss,
        traversed=path is None or traversed(miss, e_max_m, record.tool.positions),
    )
