"""The metadata records drfctl writes, checked on read before anything uses them.

MCAP metadata values are strings; drfctl's are plain text, numbers as text
(``repr(float)``), or JSON. :data:`RECORDS` says, per record and key, what the value must
be; :func:`check_metadata` applies it to a file's metadata and returns the first fault as
a :class:`~drfctl.errors.McapMetadataError` (the record and key named), or None. A key
not in the table is left alone (later versions may add keys); a required key missing is a
fault only where the readers have no default for it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

from drfctl.errors import McapMetadataError
from drfctl.mcapio.schema_check import MAX_STRING, compile_schema, decode_json, within_depth

ValueCheck = Callable[[str], str | None]  # the reason a value is refused, or None
MAX_DEPTH = 16  # JSON nesting allowed in a metadata value
MAX_METADATA_TEXT = 10_000_000  # [characters] e.g. an embedded profile


class Key(NamedTuple):
    check: ValueCheck
    required: bool = False


def json_value(schema: dict[str, Any] | None = None) -> ValueCheck:
    """A JSON text nested at most :data:`MAX_DEPTH` deep (and valid for ``schema``)."""
    check = compile_schema(schema or {})

    def run(text: str) -> str | None:
        try:
            value = decode_json(text)
        except ValueError as exc:
            return f"not JSON ({exc})"
        if not within_depth(value, MAX_DEPTH):
            return f"JSON nested more than {MAX_DEPTH} deep"
        return check(value)

    return run


def text(limit: int = MAX_STRING) -> ValueCheck:
    def run(value: str) -> str | None:
        return f"longer than {limit} characters" if len(value) > limit else None

    return run


def number_text(positive: bool = True) -> ValueCheck:
    """A finite number written as text (``repr(float)``), > 0 if ``positive``."""

    def run(value: str) -> str | None:
        try:
            x = float(value[:100])
        except ValueError:
            return f"must be a number, got {value[:60]!r}"
        if not math.isfinite(x) or (positive and x <= 0):
            return f"must be a finite number{' > 0' if positive else ''}, got {value[:60]!r}"
        return None

    return run


def whole_text(value: str) -> str | None:
    if not (value.isascii() and value.isdigit() and len(value) < 16):
        return f"must be a whole number >= 0, got {value[:60]!r}"
    return None


def one_of(*allowed: str) -> ValueCheck:
    def run(value: str) -> str | None:
        return (
            None if value in allowed else f"must be one of {', '.join(allowed)}, got {value[:60]!r}"
        )

    return run


def method_name(value: str) -> str | None:
    from drfctl.scaling import METHODS

    if value in METHODS:
        return None
    return f"unknown method {value[:60]!r}; methods are {', '.join(METHODS)}"


STRINGS = {"type": "array", "items": {"type": "string"}, "maxItems": 10_000}
NAMES = {"type": "array", "items": {"type": "string"}, "maxItems": 64}
POINTS = {
    "type": "array",
    "items": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
    "maxItems": 1_000_000,
}
PROFILE_TEXT = text(MAX_METADATA_TEXT)

RECORDS: dict[str, dict[str, Key]] = {
    "drfctl": {
        "kind": Key(one_of("run_log", "rp1_stream")),
        "version": Key(text(100)),
        "command_line": Key(json_value(STRINGS)),
        "method": Key(method_name),
        "t_end": Key(number_text()),
        "robot": Key(text(1000)),
        "task": Key(text(1000)),
        "stream": Key(text(1000)),
        "joint_names": Key(json_value(NAMES)),
    },
    "rp1_stream": {
        "robot": Key(text(1000)),
        "task": Key(text(1000)),
        "sample_period": Key(number_text()),
        "t_end": Key(number_text()),
        "samples": Key(whole_text),
        "joint_names": Key(json_value(NAMES)),
    },
    "robot_profile": {
        "name": Key(text(1000)),
        "toml": Key(PROFILE_TEXT),
        "urdf": Key(text(1000)),
    },
    "task_profile": {"name": Key(text(1000)), "toml": Key(PROFILE_TEXT)},
    "speed_override": {"name": Key(text(1000)), "points": Key(json_value(POINTS), True)},
}
# a run log's record, read only in a drfctl file (the name is a common one)
SUMMARY: dict[str, Key] = {
    "status": Key(one_of("completed", "interrupted", "failed"), True),
    "error": Key(text(100_000)),
}
SCALING_VALUE = json_value({})  # the values: checked by the scaling profile's loader
_JSON_VALUE = json_value({})


def text_or_json(value: str) -> str | None:
    """Plain text, or (starting like a JSON array or object) JSON nested at most
    :data:`MAX_DEPTH` deep: the summary's values (names as text, figures as JSON)."""
    if value.lstrip()[:1] in ("[", "{"):
        return _JSON_VALUE(value)
    return text(100_000)(value)


def check_metadata(
    path: str | Path, metadata: dict[str, dict[str, str]]
) -> McapMetadataError | None:
    """The first fault of a file's drfctl metadata records, or None."""
    tables = dict(RECORDS)
    if "drfctl" in metadata:
        tables["summary"] = SUMMARY
    for record, values in metadata.items():
        keys = tables.get(record)
        if record == "scaling" or (record == "summary" and keys is not None):
            loose = SCALING_VALUE if record == "scaling" else text_or_json
            extra = {k: Key(loose) for k in values if keys is None or k not in keys}
            keys = (keys or {}) | extra
        if keys is None:
            continue
        for key, spec in keys.items():
            if key not in values:
                if spec.required:
                    return McapMetadataError(path, record, key, "missing")
                continue
            reason = spec.check(values[key])
            if reason is not None:
                return McapMetadataError(path, record, key, reason)
    return None
