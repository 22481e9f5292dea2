"""CSV input: a header ``time`` then either joint names (one column per joint, [rad]) or the
tool pose ``x, y, z, qx, qy, qz, qw`` ([m], quaternion); one row per sample, time in [s]."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from drfctl.inputs.samples import (
    MAX_SAMPLES,
    InputError,
    JointSamples,
    PoseSamples,
    check_times,
)

POSE_COLUMNS = ["x", "y", "z", "qx", "qy", "qz", "qw"]
TIME_COLUMNS = ("time", "t")


class CsvReader:
    """A ``.csv`` file of joint positions or tool poses over time."""

    name = "CSV file"

    def accepts(self, path: Path, head: bytes) -> bool:
        return path.suffix.lower() == ".csv"

    def read(self, path: Path, data: bytes, topic: str | None = None) -> JointSamples | PoseSamples:
        if topic is not None:
            raise InputError(path, f"--topic {topic}", "a CSV file has no topics")
        try:
            with io.StringIO(data.decode("utf-8"), newline="") as f:
                rows = csv.reader(f)
                header = [h.strip() for h in next(rows, [])]
                if not header or header[0].lower() not in TIME_COLUMNS:
                    raise InputError(
                        path, "header", f"the first column must be 'time', got {header[:1]}"
                    )
                columns = header[1:]
                if not columns or len(set(columns)) != len(columns) or any(not c for c in columns):
                    raise InputError(path, "header", f"needs distinct named columns, got {columns}")
                values = []
                for i, row in enumerate(rows, start=2):
                    if not row or all(not c.strip() for c in row):
                        continue
                    if len(values) >= MAX_SAMPLES:
                        raise InputError(path, f"row {i}", f"more than {MAX_SAMPLES} rows")
                    if len(row) != len(header):
                        raise InputError(
                            path, f"row {i}", f"{len(row)} values, the header has {len(header)}"
                        )
                    values.append(
                        [_number(path, i, name, v) for name, v in zip(header, row, strict=True)]
                    )
        except UnicodeDecodeError as exc:
            raise InputError(path, "", f"not a UTF-8 text file ({exc.reason})") from None
        except csv.Error as exc:
            raise InputError(path, "", f"not a CSV file ({exc})") from None
        data = np.array(values, dtype=float).reshape(len(values), len(header))
        t = check_times(path, "time", data[:, 0])
        if [c.lower() for c in columns] == POSE_COLUMNS:
            quat = data[:, 4:8]
            norms = np.linalg.norm(quat, axis=1)
            if np.any(norms < 1e-9):
                row = int(np.flatnonzero(norms < 1e-9)[0]) + 2
                raise InputError(path, f"row {row}", "the quaternion qx, qy, qz, qw has zero norm")
            return PoseSamples(t, data[:, 1:4], quat / norms[:, None])
        return JointSamples(t, columns, data[:, 1:])


def _number(path: Path, row: int, column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(path, f"row {row}", f"{column}: not a number: {text[:40]!r}") from None
    if not math.isfinite(value):
        raise InputError(path, f"row {row}", f"{column}: not a finite number: {text[:40]!r}")
    return value
