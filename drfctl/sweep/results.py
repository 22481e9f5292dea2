"""A sweep's rows on disk: ``results.parquet`` and ``results.csv``, rewritten as cases finish.

Both files are always complete: each write goes to a partial file renamed into place
(:func:`drfctl.outputs.atomic_path`), at most every :data:`FLUSH_EVERY_S` (or ten times
the last write's duration, for large sweeps) and at the end
(also on Ctrl-C or SIGTERM), so an interrupted sweep leaves readable results and
``--resume`` runs only the cases whose key is not in them. Rows are in the spec's case
order. pyarrow (a dependency of rerun-sdk, so always installed) is imported only here.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import Any

from drfctl.errors import DrfctlError, OutputExistsError
from drfctl.outputs import atomic_path

PARQUET = "results.parquet"
CSV = "results.csv"
HEAD = ("case", "group", "key", "status", "error")
FLUSH_EVERY_S = 1.0
MAX_ROWS = 1_000_000  # rows a results file read back for --resume may hold


def _uniform(rows: list[dict[str, Any]], columns: list[str]) -> list[dict[str, Any]]:
    """Rows with every column; a column holding both text and numbers becomes text."""
    out = [{c: r.get(c) for c in columns} for r in rows]
    for c in columns:
        kinds = {type(r[c]) for r in out if r[c] is not None}
        if str in kinds and len(kinds) > 1:
            for r in out:
                r[c] = None if r[c] is None else str(r[c])
        elif float in kinds and int in kinds:
            for r in out:
                r[c] = None if r[c] is None else float(r[c])
    return out


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a results.parquet; a file that is not one is an error naming it."""
    import pyarrow.parquet as pq

    try:
        meta = pq.read_metadata(path)
        if meta.num_rows > MAX_ROWS:
            raise DrfctlError(f"{path}: {meta.num_rows} rows; at most {MAX_ROWS}")
        table = pq.read_table(path)
    except DrfctlError:
        raise
    except Exception as exc:  # pyarrow's errors for a file that is not Parquet
        raise DrfctlError(f"{path}: not a readable results file: {exc}") from None
    if "key" not in table.column_names:
        raise DrfctlError(f"{path}: not a sweep's results (no 'key' column)")
    return table.to_pylist()


class Results:
    """The rows of one results folder, kept in memory and on disk.

    ``order``: case key -> index in the spec (rows are written in that order; rows of
    keys the spec no longer has come last).
    """

    def __init__(self, out_dir: Path, order: dict[str, int], rows: list[dict[str, Any]]):
        self.out_dir = out_dir
        self.order = order
        self.rows = rows
        self.added = 0
        self._last = 0.0
        self._cost = 0.0  # [s] the last write's duration: writes take at most 10 % of the time

    @classmethod
    def open(cls, out_dir: Path, order: dict[str, int], resume: bool, force: bool) -> Results:
        """Start a results folder: with ``resume`` the rows already there are kept;
        otherwise an existing results file is refused unless ``force``."""
        path = out_dir / PARQUET
        rows: list[dict[str, Any]] = []
        if path.exists():
            if resume:
                rows = read_rows(path)
            elif not force:
                raise OutputExistsError(path)
        out_dir.mkdir(parents=True, exist_ok=True)
        return cls(out_dir, order, rows)

    @property
    def keys(self) -> set[str]:
        """Keys of the cases with a row."""
        return {r["key"] for r in self.rows}

    @property
    def paths(self) -> tuple[Path, Path]:
        return self.out_dir / PARQUET, self.out_dir / CSV

    def add(self, row: dict[str, Any]) -> None:
        """One finished case's row; written with the next flush."""
        self.rows.append(row)
        self.added += 1
        if time.monotonic() - self._last >= max(FLUSH_EVERY_S, 10 * self._cost):
            self.flush()

    def sorted_rows(self) -> list[dict[str, Any]]:
        last = len(self.order)
        return sorted(self.rows, key=lambda r: self.order.get(r["key"], last))

    def columns(self) -> list[str]:
        """The columns: identity and status first, then as the rows bring them."""
        columns = list(HEAD)
        for r in self.rows:
            columns += [c for c in r if c not in columns]
        return columns

    def table(self) -> list[dict[str, Any]]:
        """The rows as written: case order, every column in each (None where not set)."""
        return _uniform(self.sorted_rows(), self.columns())

    def flush(self) -> None:
        """Write both files (complete, atomically)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        t0 = time.monotonic()
        if not self.rows:
            return
        columns = self.columns()
        rows = _uniform(self.sorted_rows(), columns)
        parquet, csv_path = self.paths
        with atomic_path(parquet, True) as tmp:
            pq.write_table(pa.Table.from_pylist(rows), tmp)
        with atomic_path(csv_path, True) as tmp, tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
        self._last = time.monotonic()
        self._cost = self._last - t0
