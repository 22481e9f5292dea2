"""``drfctl paper``: the paper's experiments on this model, with the paper's values beside.

Circle task (10) at the t_end of Tables I-III and pentagon task (11) at the t_end of Fig. 7,
DRF and FB, in two sweeps: ``absolute`` (the paper's t_end in seconds) and ``relative``
(the same demand ratios lambda = t_end / t_base of eq. (9), applied to this model's own
planner time t_plan, with t_base = 1.45 s for the circle and 2.2 s for the pentagon, the
paper's cases that do not activate the scaling).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drfctl.mcapio.source import RunSource
from drfctl.paper_tables import (
    METHODS,
    PAPER_T_END,
    PAPER_TABLE_I,
    PAPER_TABLE_II,
    PAPER_TABLE_III,
    SWEEPS,
    T_BASE,
    tables_markdown,
    write_tables,
)
from drfctl.profiles import load_robot, load_scaling, load_task
from drfctl.runner import run_logged
from drfctl.stream import SimulatedStream

__all__ = [
    "METHODS",
    "PAPER_TABLE_I",
    "PAPER_TABLE_II",
    "PAPER_TABLE_III",
    "PAPER_T_END",
    "SWEEPS",
    "T_BASE",
    "Case",
    "CaseResult",
    "cases",
    "run_paper",
    "tables_markdown",
]


@dataclass(frozen=True)
class Case:
    """One run of the sweep. paper_t_end [s] names the paper's case; t_end [s] is what runs."""

    task: str
    sweep: str
    paper_t_end: float
    t_end: float
    method: str

    @property
    def name(self) -> str:
        return f"{self.task}_{self.sweep}_{self.paper_t_end:.2f}"


@dataclass(frozen=True)
class CaseResult:
    """Metrics of one case and the signals the figures need."""

    case: Case
    metrics: dict[str, Any]
    t_plan: float
    t_opt: float
    log: str
    t: np.ndarray
    speed_ratio: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    tool: np.ndarray

    def row(self) -> dict[str, Any]:
        m = self.metrics
        return {
            "task": self.case.task,
            "method": self.case.method,
            "sweep": self.case.sweep,
            "paper_t_end": self.case.paper_t_end,
            "t_end": self.case.t_end,
            "lambda": self.case.t_end / self.t_plan,
            "t_plan": self.t_plan,
            "e_max_m": m["e_max_m"],
            "e_mean_m": m["e_mean_m"],
            "e_max_rad": m["e_max_rad"],
            "e_mean_rad": m["e_mean_rad"],
            "t_real": m["t_real"],
            "t_ratio": m["t_ratio"],
            "t_opt": self.t_opt,
            "t_real_over_t_opt": m["t_real"] / self.t_opt,
            "peak_vel_ratio": m["peak_vel_ratio"],
            "peak_acc_ratio": m["peak_acc_ratio"],
            "cycles": m["cycles"],
            "log": self.log,
        }


# ------------------------------------------------------------------ workers

_WORKER: dict[str, Any] = {}


def _init_worker(robot: str, scaling: str) -> None:
    _WORKER["robot"] = load_robot(robot)
    _WORKER["params"] = load_scaling(scaling)
    _WORKER["tasks"] = {name: load_task(name) for name in PAPER_T_END}


def _plan_times(task_name: str) -> tuple[str, float, float]:
    from drfctl.topp import time_optimal

    robot, params = _WORKER["robot"], _WORKER["params"]
    stream = SimulatedStream(robot, _WORKER["tasks"][task_name], params, T_BASE[task_name])
    t_opt = time_optimal(robot, stream.path, stream.q_start).t_opt
    return task_name, stream.plan_check.t_plan, t_opt


def _run_case(case: Case, log_dir: str) -> tuple[Case, dict[str, Any], str, dict[str, Any]]:
    robot, params = _WORKER["robot"], _WORKER["params"]
    task = _WORKER["tasks"][case.task]
    stream = SimulatedStream(robot, task, params, case.t_end)
    log = Path(log_dir) / f"{case.name}_{case.method}.mcap"
    source = RunSource.of(robot, task)
    argv = ["drfctl", "paper"]
    result = run_logged(robot, stream, params, case.method, task.name, log, source, argv, True)
    tr = result.trace
    signals = {
        "t": tr.t,
        "speed_ratio": tr.gamma_dot,
        "q": tr.q,
        "qdot": tr.qdot,
        "qddot": tr.qddot,
        "tool": result.record.tool.positions,
    }
    return case, result.metrics.as_dict(), str(log), signals


def _view_case(logs: list[str], rrd: str) -> str:
    from drfctl.viz import view

    view([Path(p) for p in logs], Path(rrd))
    return rrd


# ------------------------------------------------------------------ the sweep


def cases(t_plan: dict[str, float]) -> list[Case]:
    out = []
    for task, t_ends in PAPER_T_END.items():
        for paper_t in t_ends:
            for sweep in SWEEPS:
                t_end = paper_t if sweep == "absolute" else paper_t / T_BASE[task] * t_plan[task]
                for method in METHODS:
                    out.append(Case(task, sweep, paper_t, round(t_end, 6), method))
    return out


def run_paper(
    out_dir: Path,
    workers: int,
    robot: str = "er3a-c60",
    scaling: str = "paper",
    progress: Callable[[str, int, int], None] | None = None,
    rerun: bool = True,
) -> list[CaseResult]:
    """Run every case in parallel, write logs, tables, recordings; return the results."""
    out_dir.mkdir(parents=True, exist_ok=True)
    log_dir = out_dir / "logs"
    log_dir.mkdir(exist_ok=True)
    report = progress or (lambda stage, done, total: None)
    with ProcessPoolExecutor(
        max_workers=workers, initializer=_init_worker, initargs=(robot, scaling)
    ) as pool:
        plans = {}
        for name, t_plan, t_opt in pool.map(_plan_times, list(PAPER_T_END)):
            plans[name] = (t_plan, t_opt)
        todo = cases({k: v[0] for k, v in plans.items()})
        futures = [pool.submit(_run_case, c, str(log_dir)) for c in todo]
        results = []
        for i, fut in enumerate(futures):
            case, metrics, log, sig = fut.result()
            t_plan, t_opt = plans[case.task]
            results.append(
                CaseResult(
                    case,
                    metrics,
                    t_plan,
                    t_opt,
                    log,
                    sig["t"],
                    sig["speed_ratio"],
                    sig["q"],
                    sig["qdot"],
                    sig["qddot"],
                    sig["tool"],
                )
            )
            report("runs", i + 1, len(futures))
        if rerun:
            (out_dir / "rerun").mkdir(exist_ok=True)
            pairs: dict[str, list[str]] = {}
            for r in results:
                pairs.setdefault(r.case.name, []).append(r.log)
            views = [
                pool.submit(_view_case, logs, str(out_dir / "rerun" / f"{name}.rrd"))
                for name, logs in pairs.items()
            ]
            for i, fut in enumerate(views):
                fut.result()
                report("recordings", i + 1, len(views))
    write_tables(results, out_dir)
    return results


def figure_streams(
    results: list[CaseResult], robot: str, scaling: str
) -> dict[tuple[str, str], SimulatedStream]:
    """The nominal streams the figures draw, per (task, sweep): the circle's 0.85 s and
    the pentagon's 1.6 s case of each sweep."""
    robot_m, params = load_robot(robot), load_scaling(scaling)
    streams = {}
    for task_name in T_BASE:
        task = load_task(task_name)
        for sweep in SWEEPS:
            r = next(
                x
                for x in results
                if (x.case.task, x.case.sweep) == (task_name, sweep)
                and x.case.paper_t_end in (0.85, 1.6)
            )
            streams[(task_name, sweep)] = SimulatedStream(robot_m, task, params, r.case.t_end)
    return streams


def paper_figures(results: list[CaseResult], out_dir: Path, robot: str, scaling: str) -> list[Path]:
    """Write the figures of the sweep (matplotlib); returns their paths."""
    from drfctl.figures import write_figures

    streams = figure_streams(results, robot, scaling)
    return write_figures(results, out_dir, load_robot(robot), streams)


@contextmanager
def progress_bars() -> Iterator[Callable[[str, int, int], None]]:
    """A progress reporter (stage, done, total) drawing one bar per stage on stderr."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    bars: dict[str, int] = {}
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn())
    with Progress(*columns, console=Console(stderr=True), transient=True) as progress:

        def report(stage: str, done: int, total: int) -> None:
            if stage not in bars:
                bars[stage] = progress.add_task(stage, total=total)
            progress.update(bars[stage], completed=done)

        yield report


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 4))
