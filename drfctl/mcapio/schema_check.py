"""Checking decoded JSON against the JSON Schemas drfctl writes, before the values are used.

:func:`compile_schema` turns one of drfctl's schemas (the subset it uses: ``type`` number,
integer, string, boolean, array with ``items``/``minItems``/``maxItems``, object with
``properties``/``required``) into a check that returns None for a valid value or the
reason it is not, with the path inside the value (``position[2]: must be ...``). Numbers
must be finite (JSON has no NaN; the NaN/Infinity tokens some writers emit are refused)
and integers whole and below 2**53, so that nothing later overflows or goes NaN.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import orjson

Check = Callable[[Any], str | None]
MAX_INT = 2**53  # integers beyond are not exact as floats
MAX_STRING = 10_000  # [characters] a longer string in a message is refused


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_num(x: Any) -> bool:
    return type(x) is float or (type(x) is int and -MAX_INT < x < MAX_INT)


def check_number(value: Any) -> str | None:
    if not _is_num(value):
        return f"must be a number, got {_show(value)}"
    if not math.isfinite(value):
        return f"must be finite, got {value!r}"
    return None


def check_integer(value: Any) -> str | None:
    if type(value) is not int:
        return f"must be a whole number, got {_show(value)}"
    if not -MAX_INT < value < MAX_INT:
        return f"must be below 2**53 in size, got {_show(value)}"
    return None


def check_string(value: Any) -> str | None:
    if not isinstance(value, str):
        return f"must be a string, got {_show(value)}"
    if len(value) > MAX_STRING:
        return f"must be at most {MAX_STRING} characters, got {len(value)}"
    return None


def check_boolean(value: Any) -> str | None:
    return None if isinstance(value, bool) else f"must be true or false, got {_show(value)}"


def _array(schema: dict[str, Any]) -> Check:
    lo, hi = schema.get("minItems", 0), schema.get("maxItems")
    item_schema = schema.get("items", {})
    fast = {"number": {float}, "boolean": {bool}}.get(item_schema.get("type"))
    item = compile_schema(item_schema)

    def check(value: Any) -> str | None:
        if not isinstance(value, list):
            return f"must be an array, got {_show(value)}"
        if len(value) < lo or (hi is not None and len(value) > hi):
            want = f"{lo}" if lo == hi else f"{lo} to {hi if hi is not None else 'any'}"
            return f"must have {want} values, got {len(value)}"
        # floats with a finite sum (hence all finite), or booleans: no check per item
        if (
            fast is not None
            and {*map(type, value)} <= fast
            and (bool in fast or math.isfinite(sum(value)))
        ):
            return None
        for i, x in enumerate(value):
            reason = item(x)
            if reason is not None:
                return f"[{i}]: {reason}"
        return None

    return check


def _object(schema: dict[str, Any]) -> Check:
    props = {k: compile_schema(s) for k, s in schema.get("properties", {}).items()}
    required = schema.get("required", [])

    def check(value: Any) -> str | None:
        if not isinstance(value, dict):
            return f"must be an object, got {_show(value)}"
        for key in required:
            if key not in value:
                return f"no {key!r}"
        for key, sub in props.items():
            if key in value:
                reason = sub(value[key])
                if reason is not None:
                    return f"{key}: {reason}" if reason[0] != "[" else f"{key}{reason}"
        return None

    return check


def _any(value: Any) -> str | None:
    return None


COMPILERS: dict[str, Callable[[dict[str, Any]], Check]] = {
    "number": lambda s: check_number,
    "integer": lambda s: check_integer,
    "string": lambda s: check_string,
    "boolean": lambda s: check_boolean,
    "array": _array,
    "object": _object,
}


def compile_schema(schema: dict[str, Any]) -> Check:
    """The check of values against ``schema`` (no ``type``: anything is accepted)."""
    kind = schema.get("type")
    return COMPILERS[kind](schema) if kind in COMPILERS else _any


def decode_json(data: bytes | str) -> Any:
    """One JSON document. orjson first (strict, nested at most 1024 deep); what it refuses
    is tried with Python's json, so that the NaN/Infinity tokens and integers beyond 64 bits
    other tools write decode, for the schema checks to name the field. ValueError (with
    orjson's reason) if neither decodes it."""
    try:
        return orjson.loads(data)
    except orjson.JSONDecodeError as exc:
        reason = str(exc)
    try:
        return json.loads(data)
    except (ValueError, RecursionError):
        raise ValueError(reason) from None


def within_depth(value: Any, limit: int) -> bool:
    """``value`` nests at most ``limit`` deep (arrays and objects)."""
    if limit < 0:
        return False
    if isinstance(value, list):
        return all(within_depth(v, limit - 1) for v in value)
    if isinstance(value, dict):
        return all(within_depth(v, limit - 1) for v in value.values())
    return True
