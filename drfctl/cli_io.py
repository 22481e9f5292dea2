"""``drfctl import`` and ``drfctl export``: files in and tables out; parse, call, print."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from drfctl.cli_options import PROFILE, DebugOpt, ForceOpt
from drfctl.errors import DrfctlError


def import_(
    file: Annotated[
        str,
        typer.Argument(
            metavar="FILE", help="A CSV file, a ROS 2 MCAP bag (.mcap) or a sqlite3 bag (.db3)."
        ),
    ],
    out: Annotated[
        str | None,
        typer.Option("--out", "-o", metavar="FILE.mcap", help="The stream recording to write."),
    ] = None,
    robot: Annotated[
        str | None,
        typer.Option(
            metavar=PROFILE,
            help="Robot profile the input's joint names map to (required: an input names none).",
        ),
    ] = None,
    topic: Annotated[
        str | None,
        typer.Option(
            metavar="TOPIC",
            help="The bag topic to read (needed where a bag has several JointTrajectory, "
            "JointState or PoseStamped topics).",
        ),
    ] = None,
    force: ForceOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Convert a CSV file or a ROS 2 bag into a drfctl controller stream recording (what
    `record` writes and `replay` scales)."""
    from drfctl.inputs import import_input
    from drfctl.mcapio.recording import load_stream
    from drfctl.outputs import atomic_path
    from drfctl.profiles import load_robot
    from drfctl.spec import output_path

    if out is None:
        raise DrfctlError("--out: give the recording to write, e.g. -o plan.mcap")
    source = Path(file)
    path = output_path(out, source.stem + ".mcap", force)
    data = import_input(source, load_robot(robot) if robot else None, topic)
    stream = load_stream(data, name=source).stream  # read back as replay will read it
    with atomic_path(path, force, "the import") as tmp:
        tmp.write_bytes(data)
    typer.echo(
        f"{path}: {len(stream.samples.gamma)} setpoints of {source.name} on {stream.robot.name},"
        f" t_end {stream.t_end:g} s, every {stream.sample_period * 1e3:g} ms"
        f" ({path.stat().st_size} bytes)"
    )


def export(
    file: Annotated[str, typer.Argument(metavar="LOG.mcap", help="A drfctl run log.")],
    out: Annotated[
        str | None,
        typer.Option(
            "--out",
            "-o",
            metavar="FILE.csv|FILE.parquet",
            help="The table to write: one row per cycle (Parquet needs pyarrow).",
        ),
    ] = None,
    force: ForceOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Write a run log's cycles as a table: one row per cycle, one column per number and per
    joint of each joint quantity (q_JOINT, qdot_JOINT, ...)."""
    from drfctl.errors import McapFileError
    from drfctl.export import export_cycles, writer_for
    from drfctl.mcapio.framing import check_output
    from drfctl.mcapio.runlog import open_run_log

    if out is None:
        raise DrfctlError("--out: give the table to write, e.g. -o cycles.csv")
    path = Path(out)
    writer_for(path)
    check_output(path, force)
    run = open_run_log(Path(file))
    if run.cycles is None:
        raise McapFileError(run.path, "the run log holds no cycles")
    table = export_cycles(run.cycles, list(run.robot.joint_names), path, force)
    typer.echo(f"{path}: {len(table)} cycles, {len(table.columns)} columns")


def register(app: typer.Typer) -> None:
    """Add ``import`` and ``export`` to the command line ``app``."""
    app.command("import")(import_)
    app.command()(export)
