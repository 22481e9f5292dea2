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


def run_sweep(
    spec: SweepSpec,
    out_dir: Path,
    engine: str = "local",
    workers: int = 1,
    address: str | None = None,
    resume: bool = False,
    force: bool = False,
    logs: bool = False,
    limit: int | None = None,
    progress: Progress | None = None,
) -> SweepRun:
    """Run the spec's cases (the first ``limit``) into ``out_dir``: rows in
    results.parquet and results.csv, written as cases finish; with ``resume`` only the
    cases not in the results yet; with ``logs`` every run's log in ``out_dir/logs``.
    A signal stops it with :class:`~drfctl.errors.SweepStoppedError`, the rows so far
    written."""
    cases = expand(spec, limit)
    results = Results.open(out_dir, {c.key: c.index for c in cases}, resume, force)
    done = results.keys
    todo = [c for c in cases if c.key not in done]
    report = progress or (lambda done, total, failed: None)
    fn = functools.partial(run_case, log=logs)
    t0 = time.perf_counter()
    failed = 0
    try:
        log_dir = out_dir / LOGS if logs else None
        with closing(execute(todo, fn, engine, workers, address, log_dir)) as outcomes:
            for i, outcome in enumerate(outcomes):
                failed += outcome.row.get("status") == STATUS_FAILED
                results.add(outcome.row)
                report(i + 1, len(todo), failed)
    except Stop as stop:
        results.flush()
        raise SweepStoppedError(
            stop.signum, len(results.rows), len(cases), results.paths[0]
        ) from None
    except BaseException:
        results.flush()
        raise
    results.flush()
    elapsed = time.perf_counter() - t0
    return SweepRun(results, len(todo), len(cases) - len(todo), failed, elapsed, engine, workers)
