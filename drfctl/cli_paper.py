"""``drfctl paper``: the sweep of the paper's experiments from the command line."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from drfctl.cli_options import DebugOpt, ForceOpt, RobotOpt, ScalingOpt
from drfctl.cli_sweep import AddressOpt, EngineOpt, check_workers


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
    engine: EngineOpt = "local",
    address: AddressOpt = None,
    force: ForceOpt = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON array.")] = False,
    debug: DebugOpt = False,
) -> None:
    """Reproduce Tables I-III and the pentagon experiment, with t_opt and figures."""
    from drfctl import strict_json  # numpy: not at import (drfctl --help)
    from drfctl.mcapio.framing import check_output
    from drfctl.paper import paper_figures, progress_bars, run_paper
    from drfctl.paper_tables import tables_markdown
    from drfctl.sweep.engine import check_engine
    from drfctl.sweep.signals import Stop, exit_code, stop_signals

    n = check_workers(workers)
    check_engine(engine, address)
    out = Path(out_dir)
    check_output(out / "results.csv", force)
    t0 = time.perf_counter()
    try:
        with stop_signals(), progress_bars() as report:
            results = run_paper(out, n, robot, scaling, report, rerun, engine, address)
    except Stop as stop:
        logs = len(list((out / "logs").glob("*.mcap")))
        print(
            f"drfctl: stopped by {signal.Signals(stop.signum).name}: workers stopped; "
            f"{logs} complete run logs in {out}/logs/, no tables written",
            file=sys.stderr,
        )
        raise typer.Exit(exit_code(stop.signum)) from None
    figures = paper_figures(results, out, robot, scaling)
    elapsed = time.perf_counter() - t0
    if as_json:
        typer.echo(strict_json.dumps([r.row() for r in results]))
        return
    typer.echo(tables_markdown(results))
    typer.echo(
        f"{len(results)} runs in {elapsed:.1f} s with {n} {engine} "
        f"workers; tables, CSV, {len(figures)} figures, logs"
        + (" and Rerun recordings" if rerun else "")
        + f" in {out}/"
    )
