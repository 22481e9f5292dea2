"""Command line: parse, call, print. Errors become one line on stderr and exit code 2."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Annotated

# The per-cycle matrices are at most 8 x 8, too small for BLAS threads: OpenBLAS's pool only
# costs CPU (about 0.1 s of its start alone) and competes with a sweep's workers, which
# inherit this. Set before anything imports numpy; a user's own setting is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import typer

from drfctl.cli_cache import cache
from drfctl.cli_io import register as register_io
from drfctl.cli_options import (
    METHOD_DESCRIPTIONS,
    PROFILE,
    DebugOpt,
    ForceOpt,
    JsonOpt,
    MethodOpt,
    OutOpt,
    OverrideOpt,
    RecordOutOpt,
    ScalingOpt,
    SetOpt,
    TaskOpt,
    TaskRobotOpt,
    TEndOpt,
)
from drfctl.cli_paper import paper
from drfctl.cli_profiles import profiles_app
from drfctl.cli_sweep import sweep
from drfctl.errors import DrfctlError

app = typer.Typer(
    add_completion=True,  # --install-completion / --show-completion (bash, zsh, fish, pwsh)
    context_settings={"help_option_names": ["-h", "--help"]},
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
    robot: TaskRobotOpt = None,
    task: TaskOpt = "circle",
    scaling: ScalingOpt = "paper",
    method: MethodOpt = "drf",
    t_end: TEndOpt = None,
    set_: SetOpt = None,
    override: OverrideOpt = None,
    out: OutOpt = None,
    rerun: Annotated[
        str | None,
        typer.Option(metavar="FILE.rrd|DIR", help="Also write a Rerun recording of the run."),
    ] = None,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Run the scaling of a task on the simulated RP-1 controller and print the metrics."""
    from drfctl import strict_json
    from drfctl.outputs import distinct
    from drfctl.runner import Progress
    from drfctl.spec import RunSpec, output_path, resolve_out

    case = RunSpec.from_options(task, robot, scaling, set_, t_end, override, method).resolve()
    log_path = resolve_out(out, case.log_name) if out else None
    rrd_path = resolve_out(rerun, case.log_name[:-5] + ".rrd") if rerun else None
    if log_path and rrd_path and os.path.abspath(rrd_path.parent) == os.path.abspath(log_path):
        raise DrfctlError(
            f"--rerun: {rerun} does not end in .rrd, so it is a folder, and it is the --out "
            f"file {out}; give the recording a name ending in .rrd"
        )
    distinct(("--out", log_path), ("--rerun", rrd_path))
    log = output_path(out, case.log_name, force)
    rrd = output_path(rerun, case.log_name[:-5] + ".rrd", force)
    result = case.run(log, _argv, force, Progress(f"run {case.task.name}"))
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
            f"  envelope ready in {extra['envelope_build_s']:.2f} s; time-optimal bound t_opt "
            f"{extra['t_opt']:.3f} s, t_real/t_opt {m.t_real / extra['t_opt']:.3f}"
        )
    for label, path in (("log", log), ("rerun", rrd)):
        if path:
            typer.echo(f"  {label}: {path}")


@app.command()
def record(
    robot: TaskRobotOpt = None,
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
    file: Annotated[
        str,
        typer.Argument(metavar="FILE.mcap", help="A controller stream recording or a run log."),
    ],
    method: Annotated[
        str | None,
        typer.Option(
            metavar="|".join(METHOD_DESCRIPTIONS),
            help="Scaling method (default: drf for a recording, the logged one for a run log).",
        ),
    ] = None,
    robot: Annotated[
        str | None,
        typer.Option(metavar=PROFILE, help="Robot profile (default: the one embedded)."),
    ] = None,
    scaling: Annotated[
        str | None,
        typer.Option(
            metavar=PROFILE,
            help="Scaling profile (default: paper for a recording, the logged parameters for a"
            " run log).",
        ),
    ] = None,
    set_: SetOpt = None,
    override: Annotated[
        str | None,
        typer.Option(
            metavar="FILE.csv|" + PROFILE,
            help="Speed override replacing the recording's or the log's own (as for run).",
        ),
    ] = None,
    topic: Annotated[
        str | None,
        typer.Option(
            metavar="TOPIC",
            help="A ROS 2 bag's topic to scale (as for import; the log embeds it imported).",
        ),
    ] = None,
    out: OutOpt = None,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Scale a recorded stream; or re-execute a run log and check every cycle; or, with
    --method, --scaling, --set, --override or --out, re-run a run log's stream with those
    changes and print the logged and the new figures side by side (a what-if)."""
    from drfctl import strict_json
    from drfctl.inputs import is_stream_input
    from drfctl.mcapio.framing import KIND_RUN, file_kind
    from drfctl.outputs import default_log_name
    from drfctl.replay import load_replay, load_topic, replay_loaded, rerun_log, what_if
    from drfctl.runner import Progress
    from drfctl.spec import check_method, output_path

    path = Path(file)
    sets = list(set_ or [])
    if method is not None:
        check_method(method)
    progress = Progress(f"replay {path.name}")
    if not is_stream_input(path) and file_kind(path) == KIND_RUN:
        if robot:
            raise DrfctlError("--robot: a run log is re-run on the robot it embeds")
        if topic:
            raise DrfctlError("--topic: a run log is re-run on the stream it embeds")
        if not (method or scaling or sets or override or out):
            rep = rerun_log(path)
            typer.echo(strict_json.dumps(rep.as_dict()) if as_json else rep.message())
            raise typer.Exit(0 if rep.reproduced else 1)
        w = what_if(
            path,
            method,
            scaling,
            sets,
            override,
            lambda name: output_path(out, name, force),
            _argv,
            force,
            progress,
        )
        _warn_untraversed(w.result.metrics)
        typer.echo(strict_json.dumps(w.as_dict()) if as_json else w.table())
        return
    if topic is not None and not is_stream_input(path):
        raise DrfctlError(f"--topic: {path} is not a ROS 2 bag (a topic is a bag's)")
    embed = None
    if topic is None:
        loaded = load_replay(path, robot, override)
    else:
        loaded, embed = load_topic(path, robot, override, topic)
    method = method or "drf"
    stream = loaded.stream
    log = output_path(out, default_log_name(stream.name, method, stream.t_end), force)
    result = replay_loaded(
        loaded, method, scaling or "paper", sets, log, force, _argv, progress, embed
    )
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
    files: Annotated[
        list[str], typer.Argument(metavar="FILE.mcap...", help="Run logs and/or stream recordings.")
    ],
    save: Annotated[
        str | None, typer.Option(metavar="FILE.rrd", help="Write the Rerun recording here.")
    ] = None,
    spawn: Annotated[
        bool,
        typer.Option("--spawn", help="Open the Rerun viewer (needs a display)."),
    ] = False,
    connect: Annotated[
        str | None,
        typer.Option(
            metavar="ADDR",
            help="Send to a running Rerun viewer: HOST:PORT or its rerun+http:// URL "
            "(e.g. 127.0.0.1:9876, the viewer's default).",
        ),
    ] = None,
    force: ForceOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Visualise run logs (overlaid) or a stream recording in Rerun."""
    if spawn:
        _check_display()
    url = _viewer_url(connect) if connect else None
    from drfctl.spec import output_path
    from drfctl.viz import view as write_view

    name = Path(files[0]).stem + ".rrd"
    live = spawn or url is not None
    out = None if live and not save else output_path(save or name, name, force)
    t0 = time.perf_counter()
    sources = write_view([Path(f) for f in files], out, spawn, url)
    elapsed = time.perf_counter() - t0
    cycles = sum(len(s.t) for s in sources)
    typer.echo(
        f"{out or url or 'viewer'}: {len(sources)} file(s), {cycles} cycles, written in "
        f"{elapsed:.2f} s"
    )


def _viewer_url(addr: str) -> str:
    """``--connect``: the gRPC URL of a running viewer (HOST:PORT, or a rerun+http:// URL
    as given), refused at once (one line) if nothing listens there."""
    import socket
    from urllib.parse import urlparse

    url = addr if "://" in addr else f"rerun+http://{addr}/proxy"
    parsed = urlparse(url)
    try:
        host, port = parsed.hostname, parsed.port
    except ValueError:
        host, port = None, None
    if not host or not port:
        raise DrfctlError(
            f"--connect: {addr!r}: expected HOST:PORT or rerun+http://HOST:PORT/proxy"
        )
    try:
        socket.create_connection((host, port), timeout=1.0).close()
    except OSError as exc:
        raise DrfctlError(
            f"--connect: no Rerun viewer at {host}:{port} ({exc.strerror or exc}); start one "
            f"with `rerun` (it listens on 9876), or use --save FILE.rrd"
        ) from None
    return url


def _check_display() -> None:
    """``view --spawn`` opens a window: refuse at once (one line) where there is no display,
    instead of waiting for a viewer that cannot start."""
    import os

    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise DrfctlError(
            "--spawn: no display to open the Rerun viewer on (DISPLAY and WAYLAND_DISPLAY are "
            "unset); write the recording with --save FILE.rrd and open it with `rerun "
            "FILE.rrd` where there is one"
        )


@app.command()
def inspect(
    file: Annotated[str, typer.Argument(metavar="FILE.mcap", help="An MCAP file.")],
    layout: Annotated[
        str | None,
        typer.Option(
            metavar="FILE.json",
            help="Also write a Foxglove layout for the run log (3D robot, scaling and joint "
            "plots): import it in Foxglove with Layouts -> Import from file.",
        ),
    ] = None,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Describe an MCAP run log or stream: channels, profiles, metrics, limit violations."""
    from drfctl import strict_json
    from drfctl.inspection import format_report, inspect_file

    if layout is not None:
        from drfctl.mcapio.framing import read_mcap
        from drfctl.mcapio.layout import write_layout

        panels = write_layout(read_mcap(file), Path(layout), force)["configById"]
    report = inspect_file(file)
    typer.echo(strict_json.dumps(report) if as_json else format_report(report))
    if layout is not None and not as_json:
        typer.echo(f"Foxglove layout: {layout} ({', '.join(panels)})")


app.command()(paper)
app.command()(sweep)
app.command()(cache)
register_io(app)  # import, export
app.add_typer(profiles_app, name="profiles")


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turn every error into one line and a non-zero exit code."""
    global _argv
    args = sys.argv[1:] if argv is None else argv
    if not args:
        args = ["--help"]
    _argv = ["drfctl", *args]
    try:
        return _main(args)
    finally:
        outputs = sys.modules.get("drfctl.outputs")  # imported by the commands that write
        if outputs is not None:
            outputs.release_all()  # the placeholders of outputs a failed command never wrote


def _main(args: list[str]) -> int:
    try:
        with _SigintWatch() as sigint:
            code = app(args=args, standalone_mode=False, prog_name="drfctl")
    except DrfctlError as exc:
        if "--debug" in args:
            raise
        print(f"drfctl: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except (typer.Abort, KeyboardInterrupt):
        return _interrupted()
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
    if code == 130 and sigint.seen:  # typer's exit code for a Ctrl-C inside a command
        return _interrupted()
    return code if isinstance(code, int) else 0


class _SigintWatch:
    """Notes whether a Ctrl-C reached the command (typer turns it into a silent exit 130,
    which ``paper`` and ``sweep`` also return, after their own line, from their own
    handlers): the default SIGINT handler, replaced for the command if it is in place."""

    def __init__(self) -> None:
        self.seen = False
        self._previous: object = None

    def _handler(self, signum: int, frame: object) -> None:
        self.seen = True
        raise KeyboardInterrupt

    def __enter__(self) -> _SigintWatch:
        import signal
        import threading

        if (
            threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler
        ):
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        import signal

        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def _interrupted() -> int:
    """Ctrl-C: exit 130 with one line, unless every output was already complete (the
    run's log says completed): then nothing was interrupted, exit 0."""
    from drfctl import outputs

    if done := outputs.all_complete():
        print(f"drfctl: interrupted after {done[-1]} was complete", file=sys.stderr)
        return 0
    print("drfctl: interrupted", file=sys.stderr)
    return 130


if __name__ == "__main__":
    sys.exit(main())
