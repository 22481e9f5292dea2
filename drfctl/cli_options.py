"""The command line's shared options: types, defaults documented in their help."""

from __future__ import annotations

from typing import Annotated

import typer

from drfctl.scaling import METHODS

METHOD_HELP = "Scaling method: " + "; ".join(f"{k}: {d}" for k, (_, d) in METHODS.items()) + "."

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
MethodOpt = Annotated[str, typer.Option(help=METHOD_HELP)]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a scaling parameter, e.g. --set K=0.2 (repeatable)."),
]
OutOpt = Annotated[
    str | None,
    typer.Option("--out", "-o", help="Write every cycle to this MCAP file (or folder)."),
]
RecordOutOpt = Annotated[
    str | None,
    typer.Option("--out", "-o", help="Write the stream's setpoints to this MCAP file (or folder)."),
]
ForceOpt = Annotated[bool, typer.Option(help="Overwrite an existing output file.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object.")]
# every command takes --debug; main() reads it from the arguments, before parsing
DebugOpt = Annotated[bool, typer.Option(help="Show tracebacks on errors.")]
