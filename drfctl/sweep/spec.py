"""Sweep specs: TOML text into a checked :class:`SweepSpec` (the cases as grids and samples).

A spec names its cases as blocks, each a product (``[[grid]]``) or a seeded random sample
(``[[sample]]``) over *axes*: ``robot``, ``task`` or ``stream`` (recorded streams, a glob),
``scaling`` (a profile), ``method``, ``t_end`` [s] or ``lambda`` (t_end / t_plan) with an
optional ``t_base`` [s] (t_end is then a duration for a model whose unscaled time is
t_base, run at t_end / t_base * t_plan), ``override`` (a speed override) and any scaling
parameter (``K``, ``T``, ``Ff``, ...; checked against its rule in :mod:`drfctl.params`).
``[fixed]`` holds values every case shares; a block's ``tags`` are string labels copied
into its rows. Every fault is a :class:`~drfctl.errors.ProfileError` naming the spec and
the key, e.g. ``s.toml: grid[1].Kf: values must be >= 0, got -1``.

Example::

    name = "gains"
    [fixed]
    task = "circle"
    method = "drf"
    [[grid]]
    lambda = [0.586, 0.448]
    K = [0.1, 1.0]
    Kf = [10, 100]
    [[sample]]
    n = 20
    seed = 1
    K = { min = 0.01, max = 10, log = true }
    [report]
    heatmaps = [["K", "Kf"]]
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drfctl.errors import ProfileError
from drfctl.params import SCALING_RULES, work_bound_error
from drfctl.profiles.table import Table, read_toml

Value = str | float | int

#: the most cases one spec may hold (a grid's product, a sample's n, streams x the rest)
MAX_CASES = 100_000
#: the most recorded streams one glob may name
MAX_STREAMS = 1000
#: the largest lambda = t_end / t_plan a case may ask for (a run budget bound besides)
LAMBDA_MAX = 100.0

PROFILE_AXES = ("robot", "task", "stream", "scaling", "override")
RUN_AXES = ("method", "t_end", "lambda", "t_base")
AXES = PROFILE_AXES + RUN_AXES + tuple(SCALING_RULES)
BLOCK_KEYS = ("name", "tags", "n", "seed")
REPORT_METRICS = (
    "e_max_m",
    "e_mean_m",
    "e_max_rad",
    "t_ratio",
    "t_real_over_t_opt",
    "max_delay_s",
)
DEFAULT_METRICS = ("e_max_m", "t_real_over_t_opt")


def _string(t: Table, key: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise t.error(key, f"must be a non-empty string, got {value!r}")
    return value


def _method(t: Table, key: str, value: Any) -> str:
    from drfctl.scaling import METHODS

    name = _string(t, key, value)
    if name not in METHODS:
        raise t.error(key, f"unknown method {name!r}; methods are {', '.join(METHODS)}")
    return name


def _number(t: Table, key: str, value: Any, *, positive: bool = True, most: float = math.inf):
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise t.error(key, f"values must be numbers, got {value!r}")
    if not math.isfinite(value) or (positive and value <= 0):
        raise t.error(key, f"values must be finite and > 0, got {value!r}")
    if value > most:
        raise t.error(key, f"values must be <= {most:g}, got {value!r}")
    return float(value)


def _scaling(t: Table, key: str, value: Any) -> float | int:
    rule = SCALING_RULES[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise t.error(key, f"values must be numbers, got {value!r}")
    if not math.isfinite(value):
        raise t.error(key, f"values must be finite, got {value!r}")
    if rule.integer and not float(value).is_integer():
        raise t.error(key, f"values must be whole numbers, got {value!r}")
    if rule.positive and value <= 0:
        raise t.error(key, f"values must be > 0, got {value!r}")
    if rule.nonnegative and value < 0:
        raise t.error(key, f"values must be >= 0, got {value!r}")
    if (why := work_bound_error(key, float(value))) is not None:
        raise t.error(key, why)
    return int(value) if rule.integer else float(value)


#: axis -> the check of one of its values (returns it normalised)
CHECKS: dict[str, Callable[[Table, str, Any], Value]] = {
    **{k: _string for k in PROFILE_AXES},
    "method": _method,
    "t_end": _number,
    "t_base": _number,
    "lambda": lambda t, k, v: _number(t, k, v, most=LAMBDA_MAX),
    **{k: _scaling for k in SCALING_RULES},
}


@dataclass(frozen=True)
class Range:
    """A sampled axis's interval [low, high], drawn uniformly (in log if ``log``)."""

    low: float
    high: float
    log: bool = False


@dataclass(frozen=True)
class Block:
    """One ``[[grid]]`` (product of ``axes``) or ``[[sample]]`` (``n`` cases drawn with
    ``seed``: a list is a choice, a :class:`Range` an interval); ``where``: its key in the
    spec (``grid[0]``), for messages; ``tags``: string labels for its rows."""

    kind: str
    name: str
    where: str
    axes: tuple[tuple[str, tuple[Value, ...] | Range], ...]
    tags: tuple[tuple[str, str], ...] = ()
    n: int = 0
    seed: int = 0

    @property
    def size(self) -> int:
        """How many cases the block makes."""
        if self.kind == "sample":
            return self.n
        return math.prod(len(v) for _, v in self.axes if not isinstance(v, Range))

    def varying(self) -> tuple[str, ...]:
        """The axes that take more than one value in this block."""
        return tuple(k for k, v in self.axes if isinstance(v, Range) or len(v) > 1)


@dataclass(frozen=True)
class ReportSpec:
    """What the report draws: heat maps over pairs of axes, of ``metrics``."""

    heatmaps: tuple[tuple[str, str], ...] = ()
    metrics: tuple[str, ...] = DEFAULT_METRICS


@dataclass(frozen=True)
class SweepSpec:
    """A checked spec. ``base_dir``: where its relative paths and globs are resolved
    (None for a bundled spec, which may only name bundled profiles)."""

    name: str
    description: str
    source: str
    base_dir: Path | None
    fixed: tuple[tuple[str, Value], ...]
    blocks: tuple[Block, ...]
    report: ReportSpec
    text: str = ""
    given: tuple[str, ...] = ()  # fixed keys given by the command line (paths: its own)

    @property
    def size(self) -> int:
        return sum(b.size for b in self.blocks)

    def axis_names(self) -> tuple[str, ...]:
        """Every axis the spec sets, fixed or in a block, in the order of :data:`AXES`."""
        used = {k for k, _ in self.fixed} | {k for b in self.blocks for k, _ in b.axes}
        return tuple(k for k in AXES if k in used)


def _values(t: Table, key: str, raw: Any) -> tuple[Value, ...]:
    items = raw if isinstance(raw, list) else [raw]
    if not items:
        raise t.error(key, "must name at least one value")
    return tuple(CHECKS[key](t, key, v) for v in items)


def _range(t: Table, key: str, raw: dict[str, Any]) -> Range:
    r = Table(t.source, raw, f"{t.prefix}{key}.", ("min", "max", "log"))
    if key in PROFILE_AXES or key == "method":
        raise t.error(key, "a range needs a number axis; give a list of values to choose from")
    low = r.number("min")
    high = r.number("max")
    log = r.raw("log", False)
    if not isinstance(log, bool):
        raise r.error("log", f"must be true or false, got {log!r}")
    r.done()
    for v in (low, high):
        CHECKS[key](t, key, v)  # the axis's rule; the error names the axis
    if high < low:
        raise r.error("max", f"must be >= min ({low:g}), got {high:g}")
    if log and low <= 0:
        raise r.error("min", "must be > 0 for a log range")
    return Range(low, high, log)


def _check_axis(t: Table, key: str) -> None:
    if key not in AXES:
        import difflib

        close = difflib.get_close_matches(key, AXES, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise t.error(key, f"unknown axis{hint}; axes are {', '.join(AXES)}")


def _tags(t: Table) -> tuple[tuple[str, str], ...]:
    if "tags" not in t.table:
        return ()
    tt = t.sub("tags")
    out = []
    for k in list(tt.table):
        if k in AXES or not k.isidentifier():
            raise tt.error(k, "a tag must be a name that is not an axis")
        out.append((k, tt.str(k)))
    return tuple(out)


def _block(source: str, raw: Any, kind: str, i: int) -> Block:
    where = f"{kind}[{i}]"
    t = Table(source, raw, f"{where}.", BLOCK_KEYS + AXES)
    name = t.str("name", f"{kind}{i}")
    tags = _tags(t)
    n = seed = 0
    if kind == "sample":
        n = int(t.number("n", positive=True, integer=True))
        seed = int(t.number("seed", 0, nonnegative=True, integer=True))
        if n > MAX_CASES:
            raise t.error("n", f"{n} cases; at most {MAX_CASES} per spec")
    elif "n" in t.table or "seed" in t.table:
        raise t.error("n" if "n" in t.table else "seed", "only a [[sample]] block draws cases")
    axes: list[tuple[str, tuple[Value, ...] | Range]] = []
    for key in t.table:
        if key in BLOCK_KEYS:
            continue
        _check_axis(t, key)
        raw_v = t.raw(key)
        if kind == "sample" and isinstance(raw_v, dict):
            axes.append((key, _range(t, key, raw_v)))
        else:
            axes.append((key, _values(t, key, raw_v)))
    t.done()
    if not axes:
        raise ProfileError(source, where, "names no axis")
    block = Block(kind, name, where, tuple(axes), tags, n, seed)
    if block.size > MAX_CASES:
        raise ProfileError(source, where, f"{block.size} cases; at most {MAX_CASES} per spec")
    return block


def _report(source: str, raw: Any, axes: tuple[str, ...]) -> ReportSpec:
    t = Table(source, raw, "report.", ("heatmaps", "metrics"))
    pairs = t.raw("heatmaps", [])
    if not isinstance(pairs, list) or not all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(a, str) for a in p) for p in pairs
    ):
        raise t.error("heatmaps", 'must be a list of [x, y] axis pairs, e.g. [["K", "Kf"]]')
    for x, y in pairs:
        for a in (x, y):
            if a not in axes:
                raise t.error("heatmaps", f"{a!r} is not an axis of this spec; axes: {axes}")
    metrics = t.raw("metrics", list(DEFAULT_METRICS))
    if (
        not isinstance(metrics, list)
        or not metrics
        or not all(m in REPORT_METRICS for m in metrics)
    ):
        raise t.error("metrics", f"must be a list of figures among {', '.join(REPORT_METRICS)}")
    t.done()
    return ReportSpec(tuple((x, y) for x, y in pairs), tuple(metrics))


def load_spec_text(
    text: str,
    source: str = "<sweep spec>",
    base_dir: Path | None = None,
    fixed: dict[str, Value] | None = None,
) -> SweepSpec:
    """A spec from its TOML ``text``; errors name ``source``. ``fixed`` values replace
    the spec's own ``[fixed]`` ones (e.g. ``paper --robot``): names or paths of the
    command line, resolved as the other commands do (against the current folder)."""
    doc = read_toml(text, source)
    t = Table(source, doc, keys=("name", "description", "fixed", "grid", "sample", "report"))
    name = t.str("name")
    description = t.str("description", "")
    ft = t.sub("fixed") if "fixed" in doc else Table(source, {}, "fixed.")
    fixed_values: dict[str, Value] = {}
    for key in list(ft.table):
        _check_axis(ft, key)
        value = ft.raw(key)
        if isinstance(value, list):
            raise ft.error(key, "a fixed axis has one value; put lists in a [[grid]]")
        fixed_values[key] = CHECKS[key](ft, key, value)
    ft.done()
    for key, value in (fixed or {}).items():
        _check_axis(ft, key)
        fixed_values[key] = CHECKS[key](ft, key, value)
    blocks: list[Block] = []
    for kind in ("grid", "sample"):
        raw = t.raw(kind, [])
        if not isinstance(raw, list):
            raise t.error(kind, f"must be an array of tables [[{kind}]]")
        blocks += [_block(source, b, kind, i) for i, b in enumerate(raw)]
    if not blocks:
        raise ProfileError(source, None, "no cases: give at least one [[grid]] or [[sample]]")
    spec = SweepSpec(
        name,
        description,
        source,
        base_dir,
        tuple(fixed_values.items()),
        tuple(blocks),
        ReportSpec(),
        text,
    )
    if spec.size > MAX_CASES:
        raise ProfileError(source, None, f"{spec.size} cases; at most {MAX_CASES} per spec")
    report = _report(source, t.raw("report", {}), spec.axis_names())
    t.done()
    return dataclasses.replace(spec, report=report, given=tuple(fixed or ()))


def load_spec(name_or_path: str | Path) -> SweepSpec:
    """A spec from a bundled spec's name or a TOML path (relative paths and globs in it
    are resolved against its folder)."""
    from drfctl.profiles import bundled, read_file, resolve

    path = resolve("sweep", name_or_path)
    is_bundled = path in bundled("sweep").values()
    base = None if is_bundled else path.resolve().parent
    return load_spec_text(read_file(path), str(path), base)
