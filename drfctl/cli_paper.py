"""``drfctl paper``: the sweep of the paper's experiments from the command line."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated

import typer

from drfctl.cli_options import DebugOpt, ForceOpt, RobotOpt, ScalingOpt
from drfctl.errors import DrfctlError

WORKERS_PER_CPU = 4  # more worker processes than this per CPU is refused (one model each)


def paper(
    out_dir: Annotated[
        str, typer.Option(metavar="DIR", help="Folder for tables, figures, logs.")
    ] = "paper",
    workers: Annotated[
        int, typer.Option(metavar="N", help="Parallel worker processes (0: auto).")
    ] = 0,
    robot: RobotOpt = "er3a-c60",
    scaling: ScalingOpt = "paper",
    rerun: Annotated[bool, typer.Option(help="Write one Rerun recording per case.")] = True,
    force: ForceOpt = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON array.")] = False,
    debug: DebugOpt = False,
) -> None:
    """Reproduce Tables I-III and the pentagon experiment, with t_opt and figures."""
    from drfctl import strict_json  # numpy: not at import (drfctl --help)
    from drfctl.mcapio.framing import check_output
    from drfctl.paper import default_workers, paper_figures, progress_bars, run_paper
    from drfctl.paper_tables import tables_markdown

    if workers < 0:
        raise DrfctlError(f"--workers: must be >= 0, got {workers}")
    cpus = os.cpu_count() or 1
    if workers > WORKERS_PER_CPU * cpus:
        raise DrfctlError(
            f"--workers: {workers} worker processes asked (one robot model each); at most "
            f"{WORKERS_PER_CPU} per CPU, {WORKERS_PER_CPU * cpus} on this machine's {cpus}"
        )
    out = Path(out_dir)
    check_output(out / "results.csv", force)
    t0 = time.perf_counter()
    with progress_bars() as report:
        results = run_paper(out, workers or default_workers(), robot, scaling, report, rerun)
    figures = paper_figures(results, out, robot, scaling)
    elapsed = time.perf_counter() - t0
    if as_json:
        typer.echo(strict_json.dumps([r.row() for r in results]))
        return
    typer.echo(tables_markdown(results))
    typer.echo(
        f"{len(results)} runs in {elapsed:.1f} s with {workers or default_workers()} "
        f"workers; tables, CSV, {len(figures)} figures, logs"
        + (" and Rerun recordings" if rerun else "")
        + f" in {out}/"
    )
