"""``drfctl sweep``: many cases of a spec on a local pool or Ray; parse, call, print."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from drfctl.cli_options import DebugOpt, ForceOpt
from drfctl.errors import DrfctlError, SweepStoppedError

WORKERS_PER_CPU = 4  # more local worker processes than this per CPU is refused

EngineOpt = Annotated[
    str,
    typer.Option(
        metavar="local|ray",
        help="Where the cases run: local (process pool) or ray (pip install 'drfctl[ray]').",
    ),
]
AddressOpt = Annotated[
    str | None,
    typer.Option(
        metavar="ADDRESS",
        help="Ray cluster address (e.g. ray://head:10001, auto); default: a local Ray.",
    ),
]
WorkersOpt = Annotated[
    int,
    typer.Option(metavar="N", help="Parallel workers (0: one per CPU, at most 4); Ray: its CPUs."),
]


def check_workers(workers: int) -> int:
    """``--workers`` as a count: 0 is one per CPU (at most 4); bounded per CPU."""
    cpus = os.cpu_count() or 1
    if workers < 0:
        raise DrfctlError(f"--workers: must be >= 0, got {workers}")
    if workers > WORKERS_PER_CPU * cpus:
        raise DrfctlError(
            f"--workers: {workers} worker processes asked (one robot model each); at most "
            f"{WORKERS_PER_CPU} per CPU, {WORKERS_PER_CPU * cpus} on this machine's {cpus}"
        )
    return workers or max(1, min(cpus, 4))


def sweep(
    spec: Annotated[
        str,
        typer.Argument(metavar="SPEC.toml|NAME", help="A sweep spec or a bundled spec's name."),
    ],
    out: Annotated[str, typer.Option("--out", "-o", metavar="DIR", help="Results folder.")],
    engine: EngineOpt = "local",
    address: AddressOpt = None,
    workers: WorkersOpt = 0,
    resume: Annotated[
        bool, typer.Option(help="Keep the results there and run only the missing cases.")
    ] = False,
    logs: Annotated[bool, typer.Option(help="Write every run's MCAP log to OUT/logs/.")] = False,
    limit: Annotated[
        int | None, typer.Option(metavar="N", help="Run only the first N cases of the spec.")
    ] = None,
    force: ForceOpt = False,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the rows as one JSON array.")
    ] = False,
    debug: DebugOpt = False,
) -> None:
    """Run a sweep: a grid or sample of cases, rows in OUT/results.parquet and .csv."""
    from drfctl import strict_json
    from drfctl.sweep.engine import check_engine
    from drfctl.sweep.progress import progress_bar
    from drfctl.sweep.report import summary_markdown, write_report
    from drfctl.sweep.runner import plan_sweep, run_sweep
    from drfctl.sweep.signals import exit_code
    from drfctl.sweep.spec import load_spec

    if limit is not None and limit < 1:
        raise DrfctlError(f"--limit: must be >= 1, got {limit}")
    if resume and force:
        raise DrfctlError("--resume and --force: give one (keep the results, or replace them)")
    n = check_workers(workers)
    check_engine(engine, address)
    the_spec = load_spec(spec)
    out_dir = Path(out)
    plan = plan_sweep(the_spec, out_dir, resume, force, limit)
    try:
        with progress_bar(the_spec.name) as report:
            run = run_sweep(plan, engine, n, address, logs, report)
    except SweepStoppedError as exc:
        print(f"drfctl: {exc}", file=sys.stderr)
        raise typer.Exit(exit_code(exc.signum)) from None
    rows = run.results.table()
    files = write_report(the_spec, rows, out_dir)
    if as_json:
        typer.echo(strict_json.dumps(rows))
        return
    typer.echo(summary_markdown(the_spec, rows))
    rate = run.ran / run.elapsed_s if run.elapsed_s > 0 else 0.0
    skipped = f", {run.skipped} already there" if run.skipped else ""
    typer.echo(
        f"{run.ran} runs ({run.failed} failed{skipped}) in {run.elapsed_s:.1f} s, "
        f"{rate:.2f} runs/s, {run.workers} {run.engine} workers; results.parquet, results.csv, "
        f"{len(files)} report files" + (" and logs" if logs else "") + f" in {out_dir}/"
    )
