"""Speed override: the safety system's allowed fraction of nominal speed over run time.

A speed-and-separation monitor (ISO/TS 15066) lowers the allowed speed as a person comes
close. Here that signal is a step function of run time t [s]: samples (t_i, value_i) with
value in [0, 1], held constant from one sample to the next; 1 before the first sample.
A value below 1 caps gamma_dot at that value; 1 lifts the cap (see :func:`gamma_dot_cap`).
Only values here: the files it comes from (CSV, ``profiles/override/*.toml``) are read by
:mod:`drfctl.profiles.override`; a recorded stream's override channel and a run log's
override are checked with :func:`check_samples` by their readers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drfctl.errors import DrfctlError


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
        if t > 1e6:  # beyond any run (and a log time in ns): 11.6 days
            raise OverrideError(source, row, f"time must be <= 1e6 s, got {t:g} s")
        if t <= prev:
            raise OverrideError(source, row, f"times must increase, got {t} after {prev}")
        if not 0.0 <= v <= 1.0:
            raise OverrideError(source, row, f"value must be in [0, 1], got {v}")
        prev = t
    times, values = zip(*rows, strict=True)
    label = str(source) if name is None else name
    return SpeedOverride(np.array(times, float), np.array(values, float), label)
