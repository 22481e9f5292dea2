"""TOML text from plain values, for the profiles drfctl writes or shows (``profiles show``,
``profiles new``): strings, booleans, numbers, arrays of them, tables and arrays of tables.

Floats are written with ``repr`` (they read back bit for bit); non-finite floats have no
place in a profile and are refused.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

_BARE = set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-")


def _key(key: str) -> str:
    return key if key and set(key) <= _BARE else json.dumps(key)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML profile value must be finite, got {v}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a TOML basic string is JSON's
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, Sequence):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if hasattr(v, "tolist"):  # numpy arrays and scalars
        return _value(v.tolist())
    raise TypeError(f"no TOML form for {type(v).__name__}")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, Mapping) for x in v)


def dumps(doc: Mapping[str, Any], comments: Mapping[str, str] | None = None) -> str:
    """``doc`` as TOML: scalars and arrays first, then one ``[table]`` per nested mapping
    and ``[[table]]`` per array of mappings (one level deep, as drfctl's profiles are).
    ``comments``: a ``# line`` written above a key (or table) of that name."""
    comments = comments or {}
    lines: list[str] = []

    def note(key: str) -> None:
        if key in comments:
            lines.extend(f"# {c}" if c else "#" for c in comments[key].splitlines())

    for k, v in doc.items():
        if v is None or isinstance(v, Mapping) or _is_table_array(v):
            continue
        note(k)
        lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in doc.items():
        if isinstance(v, Mapping):
            lines.append("")
            note(k)
            lines.append(f"[{_key(k)}]")
            for kk, vv in v.items():
                if vv is None:
                    continue
                note(f"{k}.{kk}")
                lines.append(f"{_key(kk)} = {_value(vv)}")
        elif _is_table_array(v):
            note(k)
            for item in v:
                lines.append("")
                lines.append(f"[[{_key(k)}]]")
                lines.extend(
                    f"{_key(kk)} = {_value(vv)}" for kk, vv in item.items() if vv is not None
                )
    return "\n".join(lines) + "\n"
