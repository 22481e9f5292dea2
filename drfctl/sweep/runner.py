"""Running a sweep: cases on an engine, outcomes into the results folder as they finish."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

from drfctl.errors import SweepStoppedError
from drfctl.outputs import atomic_path
from drfctl.sweep.cases import Case, expand
from drfctl.sweep.engine import CaseFunction, make_engine
from drfctl.sweep.results import Results
from drfctl.sweep.signals import Stop, stop_signals
from drfctl.sweep.spec import SweepSpec
from drfctl.sweep.worker import STATUS_FAILED, Outcome, run_case

LOGS = "logs"
Progress = Callable[[int, int, int], None]  # (done, total, failed)


def write_log(log_dir: Path, case_name: str, data: bytes) -> Path:
    """A run log the engine sent back, as ``log_dir/NAME.mcap`` (atomically)."""
    path = log_dir / f"{case_name}.mcap"
    with atomic_path(path, True) as tmp:
        tmp.write_bytes(data)
    return path


def execute(
    cases: Sequence[Case],
    fn: CaseFunction,
    engine: str = "local",
    workers: int = 1,
    address: str | None = None,
    log_dir: Path | None = None,
) -> Iterator[Outcome]:
    """The outcomes of ``fn`` over ``cases`` on ``engine``, as they finish; logs sent back
    are written under ``log_dir`` (their path in the row's ``log``). Ctrl-C or SIGTERM
    stops the workers at once and raises :class:`~drfctl.sweep.signals.Stop`."""
    if not cases:
        return
    with stop_signals():
        eng = make_engine(engine, workers, address)
        interrupted = True
        try:
            for outcome in eng.map(fn, cases):
                if outcome.log is not None and log_dir is not None:
                    name = outcome.row["case"]
                    outcome.row["log"] = str(write_log(log_dir, name, outcome.log))
                yield outcome
            interrupted = False
        finally:
            eng.close(interrupted)


@dataclass(frozen=True)
class SweepRun:
    """What a sweep did: the results, cases run now / skipped (already in the results) /
    failed, wall time [s], the engine and its workers."""

    results: Results
    ran: int
    skipped: int
    failed: int
    elapsed_s: float
    engine: str
    workers: int


@dataclass(frozen=True)
class SweepPlan:
    """A sweep ready to run: its cases, the results folder, the cases still to run."""

    spec: SweepSpec
    cases: list[Case]
    results: Results
    todo: list[Case]


def plan_sweep(
    spec: SweepSpec,
    out_dir: Path,
    resume: bool = False,
    force: bool = False,
    limit: int | None = None,
) -> SweepPlan:
    """The spec's cases (the first ``limit``) and the results folder ``out_dir``: with
    ``resume`` its rows are kept and only the cases not in them are to run; otherwise
    existing results are refused unless ``force``. Every fault of the spec is raised here,
    before anything runs."""
    cases = expand(spec, limit)
    results = Results.open(out_dir, {c.key: c.index for c in cases}, resume, force)
    done = results.keys
    return SweepPlan(spec, cases, results, [c for c in cases if c.key not in done])


def run_sweep(
    plan: SweepPlan,
    engine: str = "local",
    workers: int = 1,
    address: str | None = None,
    logs: bool = False,
    progress: Progress | None = None,
) -> SweepRun:
    """Run the plan's cases: rows in results.parquet and results.csv, written as cases
    finish; with ``logs`` every run's log in ``OUT/logs``. A signal stops it with
    :class:`~drfctl.errors.SweepStoppedError`, the rows so far written."""
    results, todo = plan.results, plan.todo
    report = progress or (lambda done, total, failed: None)
    fn = functools.partial(run_case, log=logs)
    t0 = time.perf_counter()
    failed = 0
    try:
        log_dir = results.out_dir / LOGS if logs else None
        with closing(execute(todo, fn, engine, workers, address, log_dir)) as outcomes:
            for i, outcome in enumerate(outcomes):
                failed += outcome.row.get("status") == STATUS_FAILED
                results.add(outcome.row)
                report(i + 1, len(todo), failed)
    except Stop as stop:
        results.flush()
        raise SweepStoppedError(
            stop.signum, len(results.rows), len(plan.cases), results.paths[0]
        ) from None
    except BaseException:
        results.flush()
        raise
    results.flush()
    elapsed = time.perf_counter() - t0
    skipped = len(plan.cases) - len(todo)
    return SweepRun(results, len(todo), skipped, failed, elapsed, engine, workers)
