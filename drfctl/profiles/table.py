"""TOML text to checked tables: typed access, every fault a ProfileError naming the key."""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from drfctl.errors import ProfileError


def read_toml(text: str, source: str | Path) -> dict[str, Any]:
    """The TOML document ``text``; a syntax error names ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(source, None, f"malformed TOML: {exc}") from None
    except RecursionError:  # arrays or inline tables nested hundreds deep
        raise ProfileError(source, None, "malformed TOML: nested too deep") from None


class Table:
    """Typed, checked access to one TOML table; :meth:`done` rejects unknown keys."""

    def __init__(
        self, source: Path | str, table: Any, prefix: str = "", keys: tuple[str, ...] = ()
    ) -> None:
        self.source = source
        self.prefix = prefix
        self.keys = set(keys)  # the keys this table may hold, when known up front
        if not isinstance(table, dict):
            raise ProfileError(source, prefix.rstrip(".") or None, "must be a table")
        self.table = table
        self.used: set[str] = set()

    def _key(self, key: str) -> str:
        return f"{self.prefix}{key}"

    def error(self, key: str, reason: str) -> ProfileError:
        return ProfileError(self.source, self._key(key), reason)

    def raw(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                # a misspelt key is the fault to report, not the key it hides
                strangers = [k for k in self.table if k not in self.used | self.keys]
                close = difflib.get_close_matches(key, strangers, n=1)
                if close:
                    raise self.error(close[0], f"unknown key (did you mean {key!r}?)")
                raise self.error(key, "missing")
            return default
        return self.table[key]

    def str(self, key: str, default: Any = ...) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {value!r}")
        return value

    def number(
        self,
        key: str,
        default: Any = ...,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        integer: bool = False,
    ) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f"must be a number, got {value!r}")
        if integer and (not float(value).is_integer()):
            raise self.error(key, f"must be a whole number, got {value!r}")
        if not math.isfinite(value):
            raise self.error(key, f"must be finite, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"must be > 0, got {value!r}")
        if nonnegative and value < 0:
            raise self.error(key, f"must be >= 0, got {value!r}")
        return float(value)

    def vector(self, key: str, n: int | None = None, *, positive: bool = False) -> np.ndarray:
        value = self.raw(key)
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise self.error(key, f"must be a list of numbers, got {value!r}")
        if n is not None and len(value) != n:
            raise self.error(key, f"must have {n} values, got {len(value)}")
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise self.error(key, "values must be finite")
        if positive and np.any(arr <= 0):
            raise self.error(key, f"values must be > 0, got {value!r}")
        return arr

    def sub(self, key: str, keys: tuple[str, ...] = ()) -> Table:
        return Table(self.source, self.raw(key), f"{self._key(key)}.", keys)

    def done(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            close = difflib.get_close_matches(unknown[0], sorted(self.used | self.keys), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise self.error(unknown[0], f"unknown key{hint}")
