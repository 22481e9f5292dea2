"""Scaling profiles and ``--set KEY=VALUE``: checked into :class:`~drfctl.params.ScalingParams`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from drfctl.errors import ProfileError
from drfctl.params import SCALING_RULES, Rule, ScalingParams, work_bound_error
from drfctl.profiles.registry import read_file, resolve
from drfctl.profiles.table import Table, read_toml

SET_SOURCE = "--set"  # the source errors name for a command-line value


def check_scaling(source: Path | str, values: dict[str, Any]) -> ScalingParams:
    """Scaling parameters from ``values`` (keys left out: the defaults), every key checked
    against its rule; errors name ``source``."""
    t = Table(source, values, keys=tuple(SCALING_RULES))
    kwargs: dict[str, Any] = {}
    for key, rule in SCALING_RULES.items():
        if key in values:
            v = t.number(
                key, positive=rule.positive, nonnegative=rule.nonnegative, integer=rule.integer
            )
            if (why := work_bound_error(key, v)) is not None:
                raise ProfileError(source, key, why)
            kwargs[key] = int(v) if rule.integer else v
    t.done()
    params = ScalingParams(**kwargs)
    if params.gamma_dot_max < 1.0:
        raise ProfileError(source, "gamma_dot_max", "must be >= 1 (the nominal speed ratio)")
    if params.gamma_dot_min >= 1.0:
        raise ProfileError(source, "gamma_dot_min", "must be < 1")
    if params.gamma_dot_below_u not in (0, 1):
        raise ProfileError(source, "gamma_dot_below_u", "must be 0 or 1")
    for key in ("envelope_override_decel", "second_order"):
        if getattr(params, key) not in (0, 1):
            raise ProfileError(source, key, "must be 0 or 1")
    if not params.envelope_margin < 0.5:
        raise ProfileError(source, "envelope_margin", "must be < 0.5")
    if params.timeout_factor < 1.0:
        raise ProfileError(source, "timeout_factor", "must be >= 1")
    return params


def parse_set(text: str) -> tuple[str, float]:
    """One ``--set KEY=VALUE`` item as (key, value); the key must be a scaling parameter."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ProfileError(SET_SOURCE, text, "expected key=value")
    if key not in SCALING_RULES:
        raise ProfileError(SET_SOURCE, key, f"unknown key; keys are {', '.join(SCALING_RULES)}")
    rule = SCALING_RULES[key]
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not _allowed(rule, number):
        raise ProfileError(SET_SOURCE, key, f"must be {_rule_text(rule)}, got {value.strip()!r}")
    return key, number


def _allowed(rule: Rule, x: float) -> bool:
    """Whether the number ``x`` meets ``rule`` (NaN, inf never do)."""
    if not math.isfinite(x):
        return False
    if rule.integer and x != int(x):
        return False
    return not ((rule.positive and x <= 0) or (rule.nonnegative and x < 0))


def _rule_text(rule: Rule) -> str:
    """What ``rule`` allows, in words: 'a number > 0', 'a whole number >= 0', ..."""
    kind = "a whole number" if rule.integer else "a finite number"
    if rule.positive:
        return f"{kind} {'>= 1' if rule.integer else '> 0'}"
    if rule.nonnegative:
        return f"{kind} >= 0"
    return kind


def load_scaling_text(
    text: str, source: str = "<scaling profile>", sets: list[str] = ()
) -> ScalingParams:
    """Scaling parameters from a profile's TOML ``text``, then ``KEY=VALUE`` items ``sets``
    applied (the text alone must be valid; the result is checked again, as ``--set``)."""
    values = read_toml(text, source)
    params = check_scaling(source, values)
    if sets:
        merged = dict(values)
        merged.update(parse_set(s) for s in sets)
        params = check_scaling(SET_SOURCE, merged)
    return params


def load_scaling(name_or_path: str | Path = "paper", sets: list[str] = ()) -> ScalingParams:
    """Scaling parameters from a bundled profile's name or a TOML path, and ``sets``."""
    path = resolve("scaling", name_or_path)
    return load_scaling_text(read_file(path), str(path), sets)
