"""The command line's shared options: types, defaults documented in their help."""

from __future__ import annotations

from typing import Annotated

import typer

#: the methods' one-line descriptions for ``--help``, written out here so that the help does
#: not import the scaling package (numpy, pinocchio, piqp); tests/test_cli.py checks that
#: they are those of :data:`drfctl.scaling.METHODS`, in its order
METHOD_DESCRIPTIONS = {
    "drf": "delay-recovering loop + saturation fly-wheel around the QP (eqs. 6-7)",
    "fb": "feedback scaling QP (2)-(5) with u = gamma_dot_ref",
    "envelope": "DRF around the QP with the look-ahead speed envelope (TOPP-RA controllable set)",
    "none": "nominal joint trajectory, velocities clipped into the limits",
}
METHOD_HELP = (
    "Scaling method: " + "; ".join(f"{k}: {d}" for k, d in METHOD_DESCRIPTIONS.items()) + "."
)

PROFILE = "NAME|FILE.toml"  # metavar of the options that take a profile

RobotOpt = Annotated[
    str, typer.Option(metavar=PROFILE, help="Bundled robot profile name or TOML path.")
]
TaskRobotOpt = Annotated[
    str | None,
    typer.Option(
        metavar=PROFILE,
        help="Bundled robot profile name or TOML path (default: the task's robot, else er3a-c60).",
    ),
]
TEndOpt = Annotated[
    float | None,
    typer.Option(
        metavar="SECONDS",
        help="Nominal task duration [s] (default: the task's t_end, else 0.85).",
    ),
]
OverrideOpt = Annotated[
    str | None,
    typer.Option(
        metavar="FILE.csv|" + PROFILE,
        help="Speed override of the safety system: a CSV file (header time,value; run time "
        "[s], allowed fraction of nominal speed in [0, 1], held until the next row), a TOML "
        "override profile, or a bundled one (step-0.3, stop-and-go).",
    ),
]
TaskOpt = Annotated[
    str, typer.Option(metavar=PROFILE, help="Bundled task profile name or TOML path.")
]
ScalingOpt = Annotated[
    str, typer.Option(metavar=PROFILE, help="Bundled scaling profile name or TOML path.")
]
MethodOpt = Annotated[str, typer.Option(metavar="|".join(METHOD_DESCRIPTIONS), help=METHOD_HELP)]
SetOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="NAME=VALUE",
        help="Override a scaling parameter, e.g. --set K=0.2 (repeatable).",
    ),
]
OUT_HELP = (
    " A name ending in .mcap is a file; anything else is a folder (made if missing) that"
    " gets the default name <task>_<method>_<t_end>.mcap."
)
OutOpt = Annotated[
    str | None,
    typer.Option(
        "--out", "-o", metavar="FILE.mcap|DIR", help="Write every cycle to MCAP." + OUT_HELP
    ),
]
RecordOutOpt = Annotated[
    str | None,
    typer.Option(
        "--out",
        "-o",
        metavar="FILE.mcap|DIR",
        help="Write the stream's setpoints to MCAP. A name ending in .mcap is a file; anything"
        " else is a folder (made if missing) that gets <task>_<t_end>.mcap.",
    ),
]
ForceOpt = Annotated[bool, typer.Option("--force", help="Overwrite an existing output file.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object.")]
# every command takes --debug; main() reads it from the arguments, before parsing
DebugOpt = Annotated[bool, typer.Option("--debug", help="Show tracebacks on errors.")]
