"""Command line: parse, call, print. Errors become one line on stderr and exit code 2."""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path
from typing import Annotated

import typer

from drfctl.errors import DrfctlError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Online trajectory scaling (FB, DRF) of robot manipulators against an RP-1 stream.",
)

EXIT_ERROR = 2

RobotOpt = Annotated[
    str | None,
    typer.Option(
        help="Bundled robot profile name or TOML path (default: the task's robot, if bundled,"
        " else er3a-c60)."
    ),
]
TEndOpt = Annotated[
    float | None,
    typer.Option(help="Nominal task duration [s] (default: the task's t_end, else 0.85)."),
]
OverrideOpt = Annotated[
    str | None,
    typer.Option(
        help="Speed override of the safety system: a CSV file (header time,value; run time "
        "[s], allowed fraction of nominal speed in [0, 1], held until the next row), a TOML "
        "override profile, or a bundled one (step-0.3, stop-and-go)."
    ),
]
TaskOpt = Annotated[str, typer.Option(help="Bundled task profile name or TOML path.")]
ScalingOpt = Annotated[str, typer.Option(help="Bundled scaling profile name or TOML path.")]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a scaling parameter, e.g. --set K=0.2 (repeatable)."),
]
# every command takes --debug; main() reads it from the arguments, before parsing
DebugOpt = Annotated[bool, typer.Option(help="Show tracebacks on errors.")]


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


def _fail(message: str) -> None:
    raise DrfctlError(message)


def _fmt(value: float) -> str:
    return f"{value:.3e}"


OutOpt = Annotated[
    str | None,
    typer.Option("--out", "-o", help="Write every cycle to this MCAP file (or folder)."),
]
ForceOpt = Annotated[bool, typer.Option(help="Overwrite an existing output file.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object.")]
_argv: list[str] = []


def _check_method(method: str) -> None:
    from drfctl.scaling import METHODS

    if method not in METHODS:
        _fail(f"--method: unknown method {method!r}; methods are {', '.join(METHODS)}")


def _case(
    robot: str | None,
    task: str,
    scaling: str,
    set_: list[str] | None,
    t_end: float | None,
    override: str | None,
):
    """Profiles, t_end [s] and the simulated stream of a ``run`` or ``record``."""
    from drfctl.profiles import bundled, load_override, load_robot, load_scaling, load_task, resolve
    from drfctl.stream import SimulatedStream

    if t_end is not None and not t_end > 0:
        _fail(f"--t-end: must be > 0, got {t_end}")
    task_p = load_task(task)
    if robot is None:
        robot = task_p.robot if task_p.robot in bundled("robot") else "er3a-c60"
    t_end = t_end if t_end is not None else task_p.t_end or 0.85
    robot_path = resolve("robot", robot)
    robot_m = load_robot(robot_path)
    params = load_scaling(scaling, list(set_ or []))
    speed_override = load_override(override) if override else None
    stream = SimulatedStream(robot_m, task_p, params, t_end, speed_override)
    return robot_path, robot_m, task_p, params, t_end, stream


def _print_metrics(m, extra: str = "") -> None:
    typer.echo(
        f"  t_real {m.t_real:.3f} s   t_real/t_end {m.t_ratio:.3f}   {m.cycles} cycles "
        f"of {m.sample_period * 1e3:g} ms{extra}"
    )
    typer.echo(
        f"  path error  translation max {_fmt(m.e_max_m)} m  mean {_fmt(m.e_mean_m)} m   "
        f"angle max {_fmt(m.e_max_rad)} rad  mean {_fmt(m.e_mean_rad)} rad"
    )
    jerk = (
        f"   peak |qdddot|/qdddot_max {m.peak_jerk_ratio:.4f}"
        if m.peak_jerk_ratio is not None
        else ""
    )
    typer.echo(
        f"  peak |qdot|/qdot_max {m.peak_vel_ratio:.4f}   peak |qddot|/qddot_max "
        f"{m.peak_acc_ratio:.4f}{jerk}   QP median {m.qp_solve_us_median:.0f} us"
    )
    if m.override_cycles:
        typer.echo(
            f"  speed override: {m.override_cycles} cycles capped "
            f"({m.override_cycles * m.sample_period:.3f} s), largest delay t - gamma "
            f"{m.max_delay_s:.3f} s"
        )


@app.command()
def run(
    robot: RobotOpt = None,
    task: TaskOpt = "circle",
    scaling: ScalingOpt = "paper",
    method: Annotated[str, typer.Option(help="Scaling method: drf, fb or none.")] = "drf",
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
    from drfctl.mcaplog import OutputExistsError, default_log_name, resolve_output
    from drfctl.runlog import source_from_profiles
    from drfctl.runner import run_logged, run_stream

    _check_method(method)
    robot_path, robot_m, task_p, params, t_end, stream = _case(
        robot, task, scaling, set_, t_end, override
    )
    log = resolve_output(out, default_log_name(task_p.name, method, t_end)) if out else None
    rrd = Path(rerun) if rerun else None
    for path in (log, rrd):
        if path is not None and path.exists() and not force:
            raise OutputExistsError(path)
    with tempfile.TemporaryDirectory() as tmp:
        if log is None and rrd is None:
            result = run_stream(robot_m, stream, params, method, task_p.name)
        else:
            source = source_from_profiles(robot_path, Path(task_p.source), robot_m, task_p.name)
            log_file = log or Path(tmp) / "run.mcap"
            result = run_logged(
                robot_m, stream, params, method, task_p.name, log_file, source, _argv, force
            )
            if rrd is not None:
                from drfctl.viz import view as write_view

                write_view([log_file], rrd)
    plan = stream.plan_check
    payload = result.metrics.as_dict() | {
        "t_plan": plan.t_plan,
        "lambda": t_end / plan.t_plan,
        "nominal_peak_vel_ratio": plan.peak_vel_ratio,
        "nominal_peak_acc_ratio": plan.peak_acc_ratio,
        "log": str(log) if log else None,
    }
    if as_json:
        typer.echo(json.dumps(payload))
        return
    m = result.metrics
    typer.echo(
        f"{m.robot} / {m.task} / {m.method}: t_end {m.t_end:.3f} s "
        f"(planner time t_plan {plan.t_plan:.3f} s, lambda {payload['lambda']:.3f}; nominal "
        f"peaks {plan.peak_vel_ratio:.2f} x qdot_max, {plan.peak_acc_ratio:.2f} x qddot_max)"
    )
    _print_metrics(m)
    if log:
        typer.echo(f"  log: {log}")
    if rrd:
        typer.echo(f"  rerun: {rrd}")


@app.command()
def record(
    robot: RobotOpt = None,
    task: TaskOpt = "circle",
    scaling: ScalingOpt = "paper",
    t_end: TEndOpt = None,
    set_: SetOpt = None,
    override: OverrideOpt = None,
    out: OutOpt = None,
    force: ForceOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Record the simulated RP-1 controller stream of a task to MCAP."""
    from drfctl.mcaplog import resolve_output
    from drfctl.recording import record_stream
    from drfctl.runlog import source_from_profiles

    if out is None:
        _fail("--out: give the file to write, e.g. -o recordings/circle_0.85.mcap")
    robot_path, robot_m, task_p, params, t_end, stream = _case(
        robot, task, scaling, set_, t_end, override
    )
    path = resolve_output(out, f"{task_p.name}_{t_end:.2f}.mcap")
    source = source_from_profiles(robot_path, Path(task_p.source), robot_m, task_p.name)
    n = record_stream(stream, source, params, path, force, _argv)
    typer.echo(
        f"{path}: {n} setpoints of {task_p.name} at t_end {t_end:g} s, "
        f"every {params.T * 1e3:g} ms ({path.stat().st_size} bytes)"
    )


@app.command()
def replay(
    file: Annotated[str, typer.Argument(help="A controller stream recording or a run log.")],
    method: Annotated[str, typer.Option(help="Scaling method for a stream: drf, fb, none.")] = (
        "drf"
    ),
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
    from drfctl.mcaplog import KIND_RUN, default_log_name, read_mcap, resolve_output
    from drfctl.profiles import load_robot
    from drfctl.replay import replay_stream, rerun_log

    path = Path(file)
    if read_mcap(path).kind == KIND_RUN:
        if override:
            _fail("--override: a run log is re-executed with the override it was run with")
        rep = rerun_log(path)
        if as_json:
            typer.echo(json.dumps(rep.as_dict()))
        elif rep.identical:
            typer.echo(f"{path}: all {rep.cycles_logged} cycles reproduced exactly")
        else:
            typer.echo(f"{path}: NOT reproduced: first difference {rep.first_mismatch}")
        if not rep.identical:
            raise typer.Exit(1)
        return
    _check_method(method)
    robot_m = load_robot(robot) if robot else None
    log = None
    if out is not None:
        log = resolve_output(
            out, default_log_name(path.stem, method, 0.0).replace("_0.00.mcap", ".mcap")
        )
    from drfctl.profiles import load_override

    speed_override = load_override(override) if override else None
    result, loaded = replay_stream(
        path, method, robot_m, scaling, list(set_ or []), log, force, _argv, speed_override
    )
    if loaded.contents.truncated:
        print(
            f"drfctl: warning: {path} is truncated; replayed the {loaded.messages} intact "
            "setpoints",
            file=sys.stderr,
        )
    payload = result.metrics.as_dict() | {"stream": str(path), "log": str(log) if log else None}
    if as_json:
        typer.echo(json.dumps(payload))
        return
    m = result.metrics
    typer.echo(
        f"{m.robot} / {path.name} / {m.method}: {loaded.messages} setpoints, t_end {m.t_end:.3f} s"
    )
    _print_metrics(m)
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
    import time

    from drfctl.mcaplog import OutputExistsError
    from drfctl.viz import view as write_view

    out = Path(save) if save else (None if spawn else Path(Path(files[0]).stem + ".rrd"))
    if out is not None and out.exists() and not force:
        raise OutputExistsError(out)
    t0 = time.perf_counter()
    sources = write_view([Path(f) for f in files], out, spawn)
    elapsed = time.perf_counter() - t0
    cycles = sum(len(s.t) for s in sources)
    typer.echo(
        f"{out or 'viewer'}: {len(sources)} file(s), {cycles} cycles, written in {elapsed:.2f} s"
    )


@app.command()
def paper(
    out_dir: Annotated[str, typer.Option(help="Folder for tables, figures, logs.")] = "paper",
    workers: Annotated[int, typer.Option(help="Parallel worker processes (0: auto).")] = 0,
    robot: RobotOpt = "er3a-c60",
    scaling: ScalingOpt = "paper",
    rerun: Annotated[bool, typer.Option(help="Write one Rerun recording per case.")] = True,
    force: ForceOpt = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON array.")] = False,
    debug: DebugOpt = False,
) -> None:
    """Reproduce Tables I-III and the pentagon experiment, with t_opt and figures."""
    import time

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from drfctl.figures import write_figures
    from drfctl.paper import T_BASE, default_workers, run_paper, tables_markdown
    from drfctl.profiles import load_robot, load_scaling, load_task
    from drfctl.stream import SimulatedStream

    if workers < 0:
        _fail(f"--workers: must be >= 0, got {workers}")
    out = Path(out_dir)
    if (out / "results.csv").exists() and not force:
        from drfctl.mcaplog import OutputExistsError

        raise OutputExistsError(out / "results.csv")
    t0 = time.perf_counter()
    bars: dict[str, int] = {}
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as progress:

        def report(stage: str, done: int, total: int) -> None:
            if stage not in bars:
                bars[stage] = progress.add_task(stage, total=total)
            progress.update(bars[stage], completed=done)

        results = run_paper(out, workers or default_workers(), robot, scaling, report, rerun)
    robot_m, params = load_robot(robot), load_scaling(scaling)
    streams = {}
    for task_name in T_BASE:
        task = load_task(task_name)
        for sweep in ("relative", "absolute"):
            r = next(
                x
                for x in results
                if x.case.task == task_name
                and x.case.sweep == sweep
                and x.case.paper_t_end in (0.85, 1.6)
            )
            streams[(task_name, sweep)] = SimulatedStream(robot_m, task, params, r.case.t_end)
    figures = write_figures(results, out, robot_m, streams)
    elapsed = time.perf_counter() - t0
    if as_json:
        typer.echo(json.dumps([r.row() for r in results]))
        return
    typer.echo(tables_markdown(results))
    typer.echo(
        f"{len(results)} runs in {elapsed:.1f} s with {workers or default_workers()} "
        f"workers; tables, CSV, {len(figures)} figures, logs"
        + (" and Rerun recordings" if rerun else "")
        + f" in {out}/"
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
    typer.echo(json.dumps(report) if as_json else format_report(report))


profiles_app = typer.Typer(
    help="List the bundled profiles, or show one resolved.", no_args_is_help=False
)
app.add_typer(profiles_app, name="profiles")


@profiles_app.callback(invoke_without_command=True)
def profiles_list(
    ctx: typer.Context,
    as_json: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """List the bundled robots, tasks and scaling profiles."""
    if ctx.invoked_subcommand is not None:
        return
    from drfctl.catalog import catalog

    cat = catalog()
    if as_json:
        typer.echo(json.dumps(cat))
        return
    typer.echo("robots:")
    for r in cat["robots"]:
        dof = f"{r['dof']} dof" if r["dof"] else "unavailable"
        typer.echo(f"  {r['name']:<13} {dof:<11}  {r['description']}")
        if r.get("error"):
            typer.echo(f"  {'':<13} {r['error']}")
    typer.echo("tasks:")
    for t in cat["tasks"]:
        typer.echo(f"  {t['name']:<13} for {t['robot'] or '-':<9} {t['description']}")
    typer.echo("scaling:")
    for c in cat["scaling"]:
        typer.echo(f"  {c['name']:<13} {c['path']}")
    typer.echo("overrides:")
    for o in cat["overrides"]:
        typer.echo(f"  {o['name']:<13} {o['description']}")


@profiles_app.command("show")
def profiles_show(
    name: Annotated[str, typer.Argument(help="A bundled profile name or a TOML path.")],
    as_json: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Print a profile as drfctl resolves it (robot, task or scaling)."""
    from drfctl.catalog import show

    resolved = show(name)
    typer.echo(json.dumps(resolved) if as_json else json.dumps(resolved, indent=2))


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turn every error into one line and a non-zero exit code."""
    global _argv
    args = sys.argv[1:] if argv is None else argv
    if not args:
        args = ["--help"]
    _argv = ["drfctl", *args]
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
