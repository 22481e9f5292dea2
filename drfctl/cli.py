"""Command line: parse, call, print. Errors become one line on stderr and exit code 2."""

from __future__ import annotations

import json
import sys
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
_debug = False

RobotOpt = Annotated[str, typer.Option(help="Bundled robot profile name or TOML path.")]
TaskOpt = Annotated[str, typer.Option(help="Bundled task profile name or TOML path.")]
ScalingOpt = Annotated[str, typer.Option(help="Bundled scaling profile name or TOML path.")]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a scaling parameter, e.g. --set K=0.2 (repeatable)."),
]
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


@app.command()
def run(
    robot: RobotOpt = "er3a-c60",
    task: TaskOpt = "circle",
    scaling: ScalingOpt = "paper",
    method: Annotated[str, typer.Option(help="Scaling method: drf, fb or none.")] = "drf",
    t_end: Annotated[float, typer.Option(help="Nominal task duration [s].")] = 0.85,
    set_: SetOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    debug: DebugOpt = False,
) -> None:
    """Run the scaling of a task on the simulated RP-1 controller and print the metrics."""
    global _debug
    _debug = debug
    from drfctl.runner import run_profiles
    from drfctl.scaling import METHODS

    if method not in METHODS:
        _fail(f"--method: unknown method {method!r}; methods are {', '.join(METHODS)}")
    if not t_end > 0:
        _fail(f"--t-end: must be > 0, got {t_end}")
    result = run_profiles(robot, task, scaling, list(set_ or []), method, t_end)
    plan = result.stream.plan_check
    out = result.metrics.as_dict() | {
        "t_plan": plan.t_plan,
        "lambda": t_end / plan.t_plan,
        "nominal_peak_vel_ratio": plan.peak_vel_ratio,
        "nominal_peak_acc_ratio": plan.peak_acc_ratio,
    }
    if as_json:
        typer.echo(json.dumps(out))
        return
    m = result.metrics
    typer.echo(
        f"{m.robot} / {m.task} / {m.method}: t_end {m.t_end:.3f} s "
        f"(planner time t_plan {plan.t_plan:.3f} s, lambda {out['lambda']:.3f}; nominal peaks "
        f"{plan.peak_vel_ratio:.2f} x qdot_max, {plan.peak_acc_ratio:.2f} x qddot_max)"
    )
    typer.echo(
        f"  t_real {m.t_real:.3f} s   t_real/t_end {m.t_ratio:.3f}   {m.cycles} cycles "
        f"of {m.sample_period * 1e3:g} ms"
    )
    typer.echo(
        f"  path error  translation max {_fmt(m.e_max_m)} m  mean {_fmt(m.e_mean_m)} m   "
        f"angle max {_fmt(m.e_max_rad)} rad  mean {_fmt(m.e_mean_rad)} rad"
    )
    typer.echo(
        f"  peak |qdot|/qdot_max {m.peak_vel_ratio:.4f}   peak |qddot|/qddot_max "
        f"{m.peak_acc_ratio:.4f}   QP median {m.qp_solve_us_median:.0f} us"
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turn every error into one line and a non-zero exit code."""
    args = sys.argv[1:] if argv is None else argv
    if not args:
        args = ["--help"]
    try:
        code = app(args=args, standalone_mode=False, prog_name="drfctl")
    except DrfctlError as exc:
        if _debug:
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
