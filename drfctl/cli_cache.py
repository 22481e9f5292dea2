"""``drfctl cache``: the disk cache's folder and entries shown, or cleared; parse, call, print."""

from __future__ import annotations

from typing import Annotated

import typer


def cache(
    clear: Annotated[
        bool, typer.Option("--clear", help="Remove every entry of the cache (nothing else).")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Show the disk cache (its folder, entries and size by kind), or clear it."""
    import json

    from drfctl import cache as disk

    folder = disk.cache_dir()
    removed = disk.clear(folder) if clear else 0
    found = disk.entries(folder)
    kinds: dict[str, list[int]] = {}
    for entry in found:
        count_bytes = kinds.setdefault(entry.kind, [0, 0])
        count_bytes[0] += 1
        count_bytes[1] += entry.size
    total = sum(e.size for e in found)
    if as_json:
        report = {
            "folder": None if folder is None else str(folder),
            "entries": len(found),
            "bytes": total,
            "kinds": {k: {"entries": n, "bytes": b} for k, (n, b) in sorted(kinds.items())},
            "removed": removed,
        }
        typer.echo(json.dumps(report))
        return
    if folder is None:
        typer.echo(f"disk cache: off ({disk.CACHE_ENV}={disk.OFF})")
        return
    if clear:
        typer.echo(f"removed {removed} entries from {folder}")
    typer.echo(f"disk cache: {folder}: {len(found)} entries, {total / 1e3:.1f} kB")
    for kind, (n, b) in sorted(kinds.items()):
        typer.echo(f"  {kind:<12} {n:4d} entries {b / 1e3:9.1f} kB")
