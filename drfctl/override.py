"""Speed override: the safety system's allowed fraction of nominal speed over run time.

A speed-and-separation monitor (ISO/TS 15066) lowers the allowed speed as a person comes
close. Here that signal is a step function of run time t [s]: samples (t_i, value_i) with
value in [0, 1], held constant from one sample to the next; 1 before the first sample.
A value below 1 caps gamma_dot at that value; 1 lifts the cap (see :func:`gamma_dot_cap`).
It comes from a CSV file (``time,value``), a named profile (``profiles/override/*.toml``)
or a recorded controller stream's override channel.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drfctl.errors import DrfctlError, ProfileError
from drfctl.profiles import _Table, profiles_dir, read_toml

OVERRIDE_DIR = "override"


def gamma_dot_cap(value: float) -> float:
    """The cap an override value puts on gamma_dot [-]: the value itself below 1; none at 1.

    1 means the override is lifted: the scaler may then run above nominal speed again
    (gamma_dot up to gamma_dot_max), which is how DRF recovers the delay the override caused.
    """
    return value if value < 1.0 else math.inf


class OverrideError(DrfctlError):
    """An override file or profile is malformed: the file, the row (1-based) and why."""

    def __init__(self, source: str | Path, row: int | None, reason: str) -> None:
        self.source = str(source)
        self.row = row
        self.reason = reason
        where = f"{self.source}: row {row}" if row is not None else self.source
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class SpeedOverride:
    """Allowed speed fraction over run time: value[i] from times[i] [s] to times[i + 1].

    times [s] strictly increasing and >= 0; values [-] in [0, 1]; 1 before times[0].
    """

    times: np.ndarray
    values: np.ndarray
    name: str = ""

    def at(self, t: float) -> float:
        """The allowed fraction of nominal speed at run time ``t`` [s]."""
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        return 1.0 if i < 0 else float(self.values[i])

    def as_rows(self) -> list[tuple[float, float]]:
        return [(float(t), float(v)) for t, v in zip(self.times, self.values, strict=True)]


def check_samples(
    source: str | Path,
    rows: list[tuple[float, float]],
    first_row: int = 1,
    name: str | None = None,
) -> SpeedOverride:
    """Validate (time, value) samples into an override named ``name`` (default: the
    source); errors name the row (counted from ``first_row``)."""
    if not rows:
        raise OverrideError(source, None, "no samples")
    prev = -math.inf
    for i, (t, v) in enumerate(rows):
        row = first_row + i
        if not (math.isfinite(t) and math.isfinite(v)):
            raise OverrideError(source, row, f"time and value must be finite, got {t}, {v}")
        if t < 0.0:
            raise OverrideError(source, row, f"time must be >= 0 s, got {t}")
        if t <= prev:
            raise OverrideError(source, row, f"times must increase, got {t} after {prev}")
        if not 0.0 <= v <= 1.0:
            raise OverrideError(source, row, f"value must be in [0, 1], got {v}")
        prev = t
    times, values = zip(*rows, strict=True)
    label = str(source) if name is None else name
    return SpeedOverride(np.array(times, float), np.array(values, float), label)


def read_csv(path: Path) -> SpeedOverride:
    """A ``time,value`` CSV file: header line, then run time [s] and allowed fraction."""
    try:
        with path.open(newline="") as f:
            lines = list(csv.reader(f))
    except OSError as exc:
        raise OverrideError(path, None, f"cannot read: {exc.strerror}") from None
    if not lines or [c.strip().lower() for c in lines[0]] != ["time", "value"]:
        raise OverrideError(path, 1, "the header must be 'time,value'")
    rows: list[tuple[float, float]] = []
    for i, line in enumerate(lines[1:], start=2):
        if not line or all(not c.strip() for c in line):
            continue
        if len(line) != 2:
            raise OverrideError(path, i, f"expected 2 columns (time,value), got {len(line)}")
        try:
            rows.append((float(line[0]), float(line[1])))
        except ValueError:
            raise OverrideError(path, i, f"not a number: {','.join(line)!r}") from None
    return check_samples(path, rows, first_row=2)


def bundled_overrides() -> dict[str, Path]:
    return {p.stem: p for p in sorted((profiles_dir() / OVERRIDE_DIR).glob("*.toml"))}


def read_profile(path: Path) -> SpeedOverride:
    """A named override profile: ``points = [[t, value], ...]`` (and name, description)."""
    t = _Table(path, read_toml(path), keys=("name", "description", "points"))
    name = t.str("name")
    t.str("description", "")
    points = t.raw("points")
    if not isinstance(points, list) or not all(
        isinstance(p, list)
        and len(p) == 2
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in p)
        for p in points
    ):
        raise ProfileError(path, "points", "must be a list of [time_s, value] pairs")
    t.done()
    return check_samples(f"{path}: points", [(float(a), float(b)) for a, b in points], name=name)


def load_override(name_or_path: str) -> SpeedOverride:
    """``--override``: a CSV file, a TOML override profile, or a bundled profile's name."""
    path = Path(name_or_path)
    if path.suffix.lower() == ".csv":
        return read_csv(path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise OverrideError(path, None, "no such file")
        return read_profile(path)
    found = bundled_overrides()
    if name_or_path in found:
        return read_profile(found[name_or_path])
    raise OverrideError(
        name_or_path,
        None,
        "not a file, and bundled overrides are " + (", ".join(found) or "(none)"),
    )
