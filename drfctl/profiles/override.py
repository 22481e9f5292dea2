"""Speed-override files: ``time,value`` CSV text and TOML override profiles.

Both give a checked :class:`~drfctl.override.SpeedOverride` (times [s], values [-] in
[0, 1]); a bad row or key is an error naming the source and the row or key.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from drfctl.errors import ProfileError
from drfctl.override import OverrideError, SpeedOverride, check_samples
from drfctl.profiles.registry import bundled, read_file, resolve
from drfctl.profiles.table import Table, read_toml

CSV_SUFFIX = ".csv"

__all__ = [
    "bundled_overrides",
    "check_samples",
    "load_override",
    "override_from_csv_text",
    "override_from_toml_text",
]


def override_from_csv_text(text: str, source: str = "<override csv>") -> SpeedOverride:
    """A ``time,value`` CSV: header line, then run time [s] and allowed fraction per row.

    Blank rows are skipped; errors name ``source`` and the row (1-based, header = 1).
    """
    lines = list(csv.reader(io.StringIO(text, newline="")))
    if not lines or [c.strip().lower() for c in lines[0]] != ["time", "value"]:
        raise OverrideError(source, 1, "the header must be 'time,value'")
    rows: list[tuple[float, float]] = []
    for i, line in enumerate(lines[1:], start=2):
        if not line or all(not c.strip() for c in line):
            continue
        if len(line) != 2:
            raise OverrideError(source, i, f"expected 2 columns (time,value), got {len(line)}")
        try:
            rows.append((float(line[0]), float(line[1])))
        except ValueError:
            raise OverrideError(source, i, f"not a number: {','.join(line)!r}") from None
    return check_samples(source, rows, first_row=2)


def override_from_toml_text(text: str, source: str = "<override profile>") -> SpeedOverride:
    """An override profile: ``points = [[t_s, value], ...]`` (and name, description)."""
    t = Table(source, read_toml(text, source), keys=("name", "description", "points"))
    name = t.str("name")
    t.str("description", "")
    points = t.raw("points")
    if not isinstance(points, list) or not all(
        isinstance(p, list)
        and len(p) == 2
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in p)
        for p in points
    ):
        raise ProfileError(source, "points", "must be a list of [time_s, value] pairs")
    t.done()
    rows = [(float(a), float(b)) for a, b in points]
    return check_samples(f"{source}: points", rows, name=name)


def bundled_overrides() -> dict[str, Path]:
    """The bundled override profiles by name."""
    return bundled("override")


def load_override(name_or_path: str | Path) -> SpeedOverride:
    """``--override``: a CSV file, a TOML override profile, or a bundled profile's name."""
    path = resolve("override", name_or_path)
    text, source = read_file(path), str(path)
    if path.suffix.lower() == CSV_SUFFIX:
        return override_from_csv_text(text, source)
    return override_from_toml_text(text, source)
