"""A run log's cycles as a table, one row per cycle, written as CSV or Parquet.

The columns follow the cycle message's field table (:data:`drfctl.mcapio.cycles.FIELDS`,
parsed by :func:`~drfctl.mcapio.runlog.open_run_log`): a number is one column (``t`` [s],
``gamma_dot``, ``u``, ...; empty in CSV / null in Parquet where the log has no value); a
joint quantity is one column per joint, named after the robot's joint (``q_joint_1`` [rad],
``qdot_joint_1`` [rad/s], ``qddot_...``, ``qdddot_...``); a pose is ``tool_pose_x, _y, _z``
[m] and ``tool_pose_qx, _qy, _qz, _qw``; the active-limit masks are
``active_velocity_joint_1`` (true/false); ``qp_status`` is text.

A new table format = a :class:`TableWriter` in :data:`WRITERS` under its file suffix.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from drfctl.errors import DrfctlError
from drfctl.mcapio.cycles import CycleColumns
from drfctl.outputs import atomic_path

POSE_PARTS = {"position": ("x", "y", "z"), "quaternion": ("qx", "qy", "qz", "qw")}

Column = np.ndarray | list[str]


class CycleTable(NamedTuple):
    """Columns in order: name -> values, one per cycle (floats, ints, bools or strings)."""

    columns: dict[str, Column]

    def __len__(self) -> int:
        return len(next(iter(self.columns.values())))


def _joint_columns(key: str, values: np.ndarray, joints: list[str]) -> dict[str, Column]:
    return {f"{key}_{name}": values[:, j] for j, name in enumerate(joints)}


def cycle_table(cycles: CycleColumns, joints: list[str]) -> CycleTable:
    """The table of a log's parsed cycles; ``joints``: the robot's joint names (columns)."""
    out: dict[str, Column] = {}
    for f in fields(CycleColumns):
        value = getattr(cycles, f.name)
        if isinstance(value, list):
            out[f.name] = value
        elif isinstance(value, dict) and value.keys() == POSE_PARTS.keys():  # a pose
            for part, names in POSE_PARTS.items():
                for i, name in enumerate(names):
                    out[f"{f.name}_{name}"] = value[part][:, i]
        elif isinstance(value, dict):  # per-joint masks by limit
            for limit, mask in value.items():
                out.update(_joint_columns(f"{f.name}_{limit}", mask, joints))
        elif value.ndim == 2:
            out.update(_joint_columns(f.name, value, joints))
        else:
            out[f.name] = value
    return CycleTable(out)


def _cell(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    x = float(value)
    return repr(x) if math.isfinite(x) else ""


def write_csv(table: CycleTable, path: Path) -> None:
    """A header of column names, then one row per cycle; floats as Python's shortest
    round-tripping repr, a missing value empty."""
    names = list(table.columns)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        cols = [table.columns[n] for n in names]
        for i in range(len(table)):
            w.writerow([_cell(c[i]) for c in cols])


def write_parquet(table: CycleTable, path: Path) -> None:
    """One Parquet column per table column (float64 with null for NaN, int64, bool,
    string), through pyarrow (imported here: an optional extra)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise DrfctlError(
            f"--out: {path.name}: writing Parquet needs pyarrow: pip install 'drfctl[parquet]'"
        ) from None
    arrays = {}
    for name, values in table.columns.items():
        if isinstance(values, list):
            arrays[name] = pa.array(values, type=pa.string())
        elif values.dtype.kind == "f":
            arrays[name] = pa.array(values, mask=np.isnan(values))
        else:
            arrays[name] = pa.array(values)
    pq.write_table(pa.table(arrays), path)


class TableWriter(NamedTuple):
    """A table format: its name and its writer (table, path to write)."""

    name: str
    write: Callable[[CycleTable, Path], None]


WRITERS: dict[str, TableWriter] = {
    ".csv": TableWriter("CSV", write_csv),
    ".parquet": TableWriter("Parquet", write_parquet),
}


def writer_for(path: Path) -> TableWriter:
    """The format of an output named ``path`` (by its suffix), or an error naming it."""
    writer = WRITERS.get(path.suffix.lower())
    if writer is None:
        raise DrfctlError(
            f"--out: {path}: give a file ending in {' or '.join(WRITERS)} (the table's format)"
        )
    return writer


def export_cycles(cycles: CycleColumns, joints: list[str], path: Path, force: bool) -> CycleTable:
    """Write the cycle table to ``path`` (format by suffix), atomically (:mod:`drfctl.outputs`)."""
    writer = writer_for(path)
    table = cycle_table(cycles, joints)
    with atomic_path(path, force, f"the {writer.name} writer") as tmp:
        writer.write(table, tmp)
    return table
