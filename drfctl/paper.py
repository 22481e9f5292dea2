"""``drfctl paper``: the paper's experiments on this model, with the paper's values beside.

Circle task (10) at the t_end of Tables I-III and pentagon task (11) at the t_end of Fig. 7,
DRF, FB and the envelope method, in two sweeps: ``absolute`` (the paper's t_end in seconds)
and ``relative`` (the same demand ratios lambda = t_end / t_base of eq. (9), applied to this
model's own planner time t_plan, with t_base = 1.45 s for the circle and 2.2 s for the
pentagon, the paper's cases that do not activate the scaling). The cases are the bundled
sweep spec ``paper``, run on the sweep engine (local pool or Ray).
"""

from __future__ import annotations

import dataclasses
import functools
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drfctl.errors import DrfctlError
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
from drfctl.profiles import load_robot, load_scaling, load_task, read_file, resolve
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


# ------------------------------------------------------------------ on the sweep engine

SPEC = "paper"  # the bundled sweep spec of these cases (profiles/sweep/paper.toml)


def _signals(result: Any) -> dict[str, Any]:
    """What the figures draw of a run and its view for the Rerun recording (sent back from
    the worker with its row, so the recordings need not read the logs back)."""
    from drfctl.viz.sources import run_view

    tr, stream = result.trace, result.stream
    return {
        "view": run_view("", stream, result.method, stream.task.plane, result.record),
        "t": tr.t,
        "speed_ratio": tr.gamma_dot,
        "q": tr.q,
        "qdot": tr.qdot,
        "qddot": tr.qddot,
        "tool": result.record.tool.positions,
    }


def _view_case(sources: list[Any], rrd: str) -> str:
    """One Rerun recording overlaying the views of a case's runs."""
    from drfctl.viz import write_recording

    write_recording(sources, Path(rrd))
    return rrd


def cases(t_plan: dict[str, float]) -> list[Case]:
    """The sweep's cases in the tables' order, for planner times ``t_plan`` [s] by task
    (the bundled spec ``paper`` names the same cases; tested)."""
    out = []
    for task, t_ends in PAPER_T_END.items():
        for paper_t in t_ends:
            for sweep in SWEEPS:
                t_end = paper_t if sweep == "absolute" else paper_t / T_BASE[task] * t_plan[task]
                for method in METHODS:
                    out.append(Case(task, sweep, paper_t, round(t_end, 6), method))
    return out


def _paper_case(case: Any, row: dict[str, Any]) -> Case:
    """This module's Case of a sweep case and its row (the run's t_end)."""
    p = dict(case.params)
    return Case(row["task"], p["sweep"], p["t_end"], row["t_end"], row["method"])


def _case_results(finished: list[tuple[Case, Any, Path]]) -> list[CaseResult]:
    """CaseResults from (case, outcome, log) triples, in the tables' order; t_plan and t_opt
    per task from its relative sweep (measured at t_base, as eq. (9) has it)."""
    from drfctl.metrics import RunMetrics

    keys = [f.name for f in dataclasses.fields(RunMetrics)]
    plans = {
        c.task: (out.row["t_plan"], out.row["t_opt"])
        for c, out, _ in finished
        if c.sweep == "relative"
    }
    order = {
        (c.task, c.sweep, c.paper_t_end, c.method): i
        for i, c in enumerate(cases({task: plan[0] for task, plan in plans.items()}))
    }
    results = []
    for c, out, log in sorted(
        finished, key=lambda f: order[(f[0].task, f[0].sweep, f[0].paper_t_end, f[0].method)]
    ):
        t_plan, t_opt = plans[c.task]
        sig = out.extra
        results.append(
            CaseResult(
                c,
                {k: out.row[k] for k in keys},
                t_plan,
                t_opt,
                str(log),
                sig["t"],
                sig["speed_ratio"],
                sig["q"],
                sig["qdot"],
                sig["qddot"],
                sig["tool"],
            )
        )
    return results


def run_paper(
    out_dir: Path,
    workers: int,
    robot: str = "er3a-c60",
    scaling: str = "paper",
    progress: Callable[[str, int, int], None] | None = None,
    rerun: bool = True,
    engine: str = "local",
    address: str | None = None,
) -> list[CaseResult]:
    """Run every case of the bundled spec on ``engine``, write logs, tables, recordings;
    return the results. A failed case is an error naming it; Ctrl-C or SIGTERM stops the
    workers (:class:`~drfctl.sweep.signals.Stop`), the logs written so far complete."""
    from drfctl.sweep.cases import expand
    from drfctl.sweep.runner import execute, write_log
    from drfctl.sweep.spec import load_spec_text
    from drfctl.sweep.worker import STATUS_OK, run_case

    path = resolve("sweep", SPEC)
    spec = load_spec_text(read_file(path), str(path), None, {"robot": robot, "scaling": scaling})
    todo = expand(spec)
    by_key = {c.key: c for c in todo}
    log_dir = out_dir / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    report = progress or (lambda stage, done, total: None)
    fn = functools.partial(run_case, log=True, extras=_signals)
    finished = []
    with closing(execute(todo, fn, engine, workers, address)) as outcomes:
        for i, out in enumerate(outcomes):
            if out.row["status"] != STATUS_OK:
                raise DrfctlError(f"paper: case {out.row['case']} failed: {out.row['error']}")
            c = _paper_case(by_key[out.row["key"]], out.row)
            log = write_log(log_dir, f"{c.name}_{c.method}", out.log)
            finished.append((c, out, log))
            report("runs", i + 1, len(todo))
    results = _case_results(finished)
    views = {str(log): out.extra["view"] for _, out, log in finished}
    if rerun:
        (out_dir / "rerun").mkdir(exist_ok=True)
        pairs: dict[str, list[Any]] = {}
        for r in results:  # each labelled with its log's name, as `drfctl view LOGS` does
            view = dataclasses.replace(views[r.log], label=Path(r.log).stem)
            pairs.setdefault(r.case.name, []).append(view)
        context = multiprocessing.get_context("forkserver")  # no fork of a threaded parent
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            jobs = [
                pool.submit(_view_case, sources, str(out_dir / "rerun" / f"{name}.rrd"))
                for name, sources in pairs.items()
            ]
            for i, fut in enumerate(jobs):
                fut.result()
                report("recordings", i + 1, len(jobs))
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


def progress_bars():
    """Progress bars on stderr (see :mod:`drfctl.sweep.progress`)."""
    from drfctl.sweep.progress import progress_bars as bars

    return bars()


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 4))
