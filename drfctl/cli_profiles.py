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
