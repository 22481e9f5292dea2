"""Command line: parse, call, print. Errors become one line on stderr and exit code 2."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from drfctl import strict_json
from drfctl.cli_options import (
    DebugOpt,
    ForceOpt,
    JsonOpt,
    MethodOpt,
    OutOpt,
    OverrideOpt,
    RecordOutOpt,
    RobotOpt,
    ScalingOpt,
    SetOpt,
    TaskOpt,
    TEndOpt,
)
from drfctl.cli_paper import paper
from drfctl.cli_profiles import profiles_app
from drfctl.cli_sweep import sweep
from drfctl.errors import DrfctlError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Online trajectory scaling (FB, DRF) of robot manipulators against an RP-1 stream.",
)

EXIT_ERROR = 2
_argv: list[str] = []


def _print_version(value: bool) -> None:
    if value:
        from drfctl import __version__

        typer.echo(f"drfctl {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """drfctl: FB and DRF trajectory scaling (Faroni et al., UR 2020)."""


def _warn_untraversed(m) -> None:
    """Method none only (a scaler that does not traverse its path fails): say so."""
    if not m.traversed:
        print(
            f"drfctl: warning: the tool did not traverse the path: it stayed "
            f"{m.path_miss_m:.3f} m from a point of it (path_miss_m; e_max_m "
            f"{m.e_max_m:.3g} m is only its distance to the path)",
            file=sys.stderr,
        )


@app.command()
def run(
    robot: RobotOpt = None,
    task: TaskOpt = "circle",
    scaling: ScalingOpt = "paper",
    method: MethodOpt = "drf",
    t_end: TEndOpt = None,
    set_: SetOpt = None,
    override: OverrideOpt = None,
    out: OutOpt = None,
    rerun: Annotated[
        str | None, typer.Option(help="Also write a Rerun recording (.rrd) of the run.")
    ] = None,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Run the scaling of a task on the simulated RP-1 controller and print the metrics."""
    from drfctl.mcapio.framing import resolve_output
    from drfctl.outputs import distinct
    from drfctl.spec import RunSpec, output_path

    case = RunSpec.from_options(task, robot, scaling, set_, t_end, override, method).resolve()
    distinct(
        ("--out", resolve_output(out, case.log_name) if out else None),
        ("--rerun", resolve_output(rerun, "run.rrd") if rerun else None),
    )
    log = output_path(out, case.log_name, force)
    rrd = output_path(rerun, "run.rrd", force)
    result = case.run(log, _argv, force)
    if rrd is not None:
        case.render(result, rrd)
    _warn_untraversed(result.metrics)
    plan = case.stream.plan_check
    extra = case.method_summary(result)
    payload = result.metrics.as_dict() | case.plan_summary() | extra
    payload["log"] = str(log) if log else None
    if as_json:
        typer.echo(strict_json.dumps(payload))
        return
    m = result.metrics
    typer.echo(
        f"{m.robot} / {m.task} / {m.method}: t_end {m.t_end:.3f} s "
        f"(planner time t_plan {plan.t_plan:.3f} s, lambda {payload['lambda']:.3f}; nominal "
        f"peaks {plan.peak_vel_ratio:.2f} x qdot_max, {plan.peak_acc_ratio:.2f} x qddot_max)"
    )
    typer.echo(m.summary())
    if extra:
        typer.echo(
            f"  envelope built in {extra['envelope_build_s']:.2f} s; time-optimal bound t_opt "
            f"{extra['t_opt']:.3f} s, t_real/t_opt {m.t_real / extra['t_opt']:.3f}"
        )
    for label, path in (("log", log), ("rerun", rrd)):
        if path:
            typer.echo(f"  {label}: {path}")


@app.command()
def record(
    robot: RobotOpt = None,
    task: TaskOpt = "circle",
    scaling: ScalingOpt = "paper",
    t_end: TEndOpt = None,
    set_: SetOpt = None,
    override: OverrideOpt = None,
    out: RecordOutOpt = None,
    force: ForceOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Record the simulated RP-1 controller stream of a task to MCAP."""
    from drfctl.mcapio.recording import record_stream
    from drfctl.spec import RunSpec, output_path

    if out is None:
        raise DrfctlError("--out: give the file to write, e.g. -o runs/circle_0.85.mcap")
    case = RunSpec.from_options(task, robot, scaling, set_, t_end, override).resolve()
    path = output_path(out, case.recording_name, force)
    n = record_stream(case.stream, case.source, case.params, path, force, _argv)
    typer.echo(
        f"{path}: {n} setpoints of {case.task.name} at t_end {case.t_end:g} s, "
        f"every {case.params.T * 1e3:g} ms ({path.stat().st_size} bytes)"
    )


@app.command()
def replay(
    file: Annotated[str, typer.Argument(help="A controller stream recording or a run log.")],
    method: MethodOpt = "drf",
    robot: Annotated[
        str | None, typer.Option(help="Robot profile (default: the one embedded).")
    ] = None,
    scaling: ScalingOpt = "paper",
    set_: SetOpt = None,
    override: Annotated[
        str | None,
        typer.Option(help="Speed override replacing the recording's own (as for run)."),
    ] = None,
    out: OutOpt = None,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Scale a recorded stream, or re-execute a run log and check every cycle."""
    from drfctl.mcapio.framing import KIND_RUN, file_kind
    from drfctl.replay import replay_stream, rerun_log
    from drfctl.spec import check_method, output_path

    path = Path(file)
    if file_kind(path) == KIND_RUN:
        if override:
            raise DrfctlError("--override: a run log is re-executed with its own override")
        rep = rerun_log(path)
        typer.echo(strict_json.dumps(rep.as_dict()) if as_json else rep.message())
        raise typer.Exit(0 if rep.identical else 1)
    log = output_path(out, f"{path.stem}_{check_method(method)}.mcap", force)
    sets = list(set_ or [])
    result, loaded = replay_stream(path, method, robot, scaling, sets, log, force, _argv, override)
    _warn_untraversed(result.metrics)
    if loaded.contents.truncated:
        print(
            f"drfctl: warning: {path} is truncated; replayed the {loaded.messages} intact "
            "setpoints",
            file=sys.stderr,
        )
    payload = result.metrics.as_dict() | {"stream": str(path), "log": str(log) if log else None}
    if as_json:
        typer.echo(strict_json.dumps(payload))
        return
    m = result.metrics
    typer.echo(
        f"{m.robot} / {path.name} / {m.method}: {loaded.messages} setpoints, t_end {m.t_end:.3f} s"
    )
    typer.echo(m.summary())
    if log:
        typer.echo(f"  log: {log}")


@app.command()
def view(
    files: Annotated[list[str], typer.Argument(help="Run logs and/or stream recordings.")],
    save: Annotated[str | None, typer.Option(help="Write the Rerun recording (.rrd) here.")] = None,
    spawn: Annotated[bool, typer.Option(help="Open the Rerun viewer.")] = False,
    force: ForceOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Visualise run logs (overlaid) or a stream recording in Rerun."""
    from drfctl.spec import output_path
    from drfctl.viz import view as write_view

    default = None if spawn else Path(files[0]).stem + ".rrd"
    out = output_path(save or default, "view.rrd", force) if save or default else None
    t0 = time.perf_counter()
    sources = write_view([Path(f) for f in files], out, spawn)
    elapsed = time.perf_counter() - t0
    cycles = sum(len(s.t) for s in sources)
    typer.echo(
        f"{out or 'viewer'}: {len(sources)} file(s), {cycles} cycles, written in {elapsed:.2f} s"
    )


@app.command()
def inspect(
    file: Annotated[str, typer.Argument(help="An MCAP file.")],
    as_json: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Describe an MCAP run log or stream: channels, profiles, metrics, limit violations."""
    from drfctl.inspection import format_report, inspect_file

    report = inspect_file(file)
    typer.echo(strict_json.dumps(report) if as_json else format_report(report))


app.command()(paper)
app.command()(sweep)
app.add_typer(profiles_app, name="profiles")


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turn every error into one line and a non-zero exit code."""
    global _argv
    from drfctl import outputs

    args = sys.argv[1:] if argv is None else argv
    if not args:
        args = ["--help"]
    _argv = ["drfctl", *args]
    try:
        return _main(args)
    finally:
        outputs.release_all()  # the placeholders of outputs a failed command never wrote


def _main(args: list[str]) -> int:
    try:
        code = app(args=args, standalone_mode=False, prog_name="drfctl")
    except DrfctlError as exc:
        if "--debug" in args:
            raise
        print(f"drfctl: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except (typer.Abort, KeyboardInterrupt):
        print("drfctl: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            # a usage error of the command line parser (unknown option, bad value)
            print(f"drfctl: error: {exc.format_message()}", file=sys.stderr)
            return EXIT_ERROR
        if "--debug" in args:
            raise
        print(
            f"drfctl: internal error: {type(exc).__name__}: {exc} (rerun with --debug)",
            file=sys.stderr,
        )
        return 1
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
