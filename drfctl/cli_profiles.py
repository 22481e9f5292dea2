"""``drfctl profiles [show NAME]``: list the bundled profiles, or show one resolved."""

from __future__ import annotations

from typing import Annotated

import typer

from drfctl.cli_options import DebugOpt, JsonOpt

profiles_app = typer.Typer(
    help="List the bundled profiles, or show one resolved.", no_args_is_help=False
)


@profiles_app.callback(invoke_without_command=True)
def profiles_list(ctx: typer.Context, as_json: JsonOpt = False, debug: DebugOpt = False) -> None:
    """List the bundled robots, tasks and scaling profiles."""
    if ctx.invoked_subcommand is not None:
        return
    from drfctl import strict_json
    from drfctl.catalog import catalog

    cat = catalog()
    if as_json:
        typer.echo(strict_json.dumps(cat))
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
    typer.echo("sweeps:")
    for w in cat["sweeps"]:
        typer.echo(f"  {w['name']:<13} {w['description']}")


@profiles_app.command("show")
def profiles_show(
    name: Annotated[
        str, typer.Argument(metavar="NAME|FILE.toml", help="A bundled profile name or a TOML path.")
    ],
    as_json: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Print a profile as drfctl resolves it, as TOML (a valid profile of its kind): a
    robot's limits filled in from its URDF, a task's poses with their orientations."""
    from drfctl import strict_json
    from drfctl.catalog import show, show_toml

    typer.echo(strict_json.dumps(show(name), indent=2) if as_json else show_toml(name), nl=False)
    if as_json:
        typer.echo()


@profiles_app.command("new")
def profiles_new(
    urdf: Annotated[str, typer.Option(metavar="FILE.urdf", help="The robot's URDF.")],
    tool: Annotated[
        str | None,
        typer.Option(
            metavar="FRAME", help="Tool frame (default: the last frame of the deepest chain)."
        ),
    ] = None,
    out: Annotated[
        str | None,
        typer.Option(
            "--out",
            "-o",
            metavar="NAME.toml",
            help="Robot profile to write (default: <URDF name>.toml); the starter tasks "
            "NAME-circle.toml and NAME-pentagon.toml go beside it.",
        ),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing files.")] = False,
    debug: DebugOpt = False,
) -> None:
    """Write a robot profile from a URDF (joints and limits from it, default acceleration
    limits marked, a well-conditioned seed) and starter tasks sized to the arm."""
    from pathlib import Path

    from drfctl.errors import DrfctlError
    from drfctl.outputs import atomic_path, claim, release
    from drfctl.profiles.new import ACCEL_PER_VEL, new_robot

    src = Path(urdf)
    if not src.is_file():
        raise DrfctlError(f"--urdf: {urdf}: no such file")
    path = Path(out) if out else Path(f"{src.stem}.toml")
    if path.suffix != ".toml":
        raise DrfctlError(f"--out: {path}: a robot profile's name ends in .toml")
    claim(path, force)
    try:
        made = new_robot(src, tool, path)
    finally:
        release(path)
    for target, text in [(path, made.text), *made.tasks.items()]:
        with atomic_path(target, force, writer="profiles new") as partial:
            partial.write_text(text)
    r = made.robot
    x, e = made.tool_position, made.tool_euler_deg
    typer.echo(
        f"{path}: robot {r.name}, {r.dof} joints ({', '.join(r.joint_names)}), tool {r.tool_frame}"
    )
    typer.echo(
        f"  tool at the seed: x {x[0]:.3f} y {x[1]:.3f} z {x[2]:.3f} m, XYZ Euler "
        f"{e[0]:.1f} {e[1]:.1f} {e[2]:.1f} deg; reach about {made.reach_m:.2f} m"
    )
    typer.echo(
        f"  qddot_max: DEFAULT {ACCEL_PER_VEL:g} x qdot_max (the URDF has no acceleration "
        "limits): replace with the maker's figures"
    )
    if not made.tasks:
        typer.echo("  no starter task: no circle of 2 cm or more around the seed is in reach")
        return
    for target in made.tasks:
        typer.echo(f"  task: {target} (radius {made.radius_m:.3f} m)")
    circle = next(iter(made.tasks))
    typer.echo(f"  next: drfctl run --task {circle}")
