"""A spec's cases: every block expanded, every profile and stream read into the case.

A :class:`Case` carries the texts and bytes of what it runs (robot profile and URDF, task,
scaling and override profiles, the recorded stream), never a path that exists only on the
machine that submits it, so a worker anywhere can run it. Profiles are read and checked
here once per file; a profile that does not load makes its cases fail (one row each, with
the error) instead of the spec, whose own faults are errors naming the key.
"""

from __future__ import annotations

import glob as globlib
import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drfctl.errors import DrfctlError, ProfileError
from drfctl.params import SCALING_RULES
from drfctl.sweep.spec import MAX_CASES, MAX_STREAMS, Block, Range, SweepSpec, Value

#: the largest recorded stream a case may carry [bytes]
MAX_STREAM_BYTES = 256 * 1024 * 1024
NAME_CHARS = re.compile(r"[^A-Za-z0-9._-]+")
NAME_MAX = 120  # characters of a case name (its log's file name)


@dataclass(frozen=True)
class Text:
    """A file's content as a case carries it: ``source`` names it in errors."""

    source: str
    text: str = ""
    data: bytes = b""
    name: str = ""  # e.g. the URDF's file name, a stream's


@dataclass(frozen=True)
class Case:
    """One run of a sweep, self-contained.

    index: position in the spec's order; name: unique, file-name safe; key: a digest of
    everything the run depends on (parameters and the contents of its files), how
    ``--resume`` knows a case is done; group: the block's name; params: the case's axis
    values and tags (its row's parameter columns); robot/urdf/task/scaling/override/stream:
    the contents; error: why the case cannot run (a profile that did not load), or "".
    """

    index: int
    name: str
    key: str
    group: str
    params: tuple[tuple[str, Value], ...]
    method: str
    robot: Text | None
    urdf: Text | None
    task: Text | None
    scaling: Text
    scaling_values: tuple[tuple[str, float | int], ...]
    override: Text | None
    stream: Text | None
    t_end: float | None = None
    lam: float | None = None
    t_base: float | None = None
    error: str = ""

    def row_params(self) -> dict[str, Any]:
        """The identity and parameter columns of this case's row."""
        return {"case": self.name, "group": self.group, "key": self.key, **dict(self.params)}


def _draw(block: Block) -> list[dict[str, Value]]:
    """A sample block's cases: ``n`` draws with ``seed``, axis by axis in spec order."""
    rng = np.random.default_rng(block.seed)
    out = []
    for _ in range(block.n):
        case: dict[str, Value] = {}
        for key, values in block.axes:
            if isinstance(values, Range):
                if values.log:
                    v = float(np.exp(rng.uniform(np.log(values.low), np.log(values.high))))
                else:
                    v = float(rng.uniform(values.low, values.high))
                rule = SCALING_RULES.get(key)
                case[key] = round(v) if rule is not None and rule.integer else v
            else:
                case[key] = values[int(rng.integers(len(values)))]
        out.append(case)
    return out


def _combinations(block: Block) -> list[dict[str, Value]]:
    if block.kind == "sample":
        return _draw(block)
    keys = [k for k, _ in block.axes]
    lists = [v for _, v in block.axes]
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*lists)]


class _Files:
    """Reads each profile and stream once, resolving names against the spec."""

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self.cache: dict[tuple[str, str], tuple[Any, str]] = {}

    def path(self, kind: str, key: str, where: str, name: str) -> Path:
        """A profile's file: a bundled name, or a path inside the spec's folder (a value
        the command line gave: as for the other commands)."""
        from drfctl.profiles import bundled, resolve

        if key in self.spec.given and dict(self.spec.fixed).get(key) == name:
            return resolve(kind, name)
        base = self.spec.base_dir
        if base is not None and ("/" in name or name.endswith((".toml", ".csv", ".mcap"))):
            path = (base / name).resolve()
            if not path.is_relative_to(base):
                raise ProfileError(
                    self.spec.source, f"{where}.{key}", f"{name}: outside the spec's folder {base}"
                )
            if not path.is_file():
                raise ProfileError(self.spec.source, f"{where}.{key}", f"{name}: no such file")
            return path
        found = bundled(kind)
        if name not in found:
            what = "a bundled name" if base is None else "a bundled name or a file"
            raise ProfileError(
                self.spec.source,
                f"{where}.{key}",
                f"unknown {kind} {name!r}: not {what}; bundled: {', '.join(found)}",
            )
        return found[name]

    def robot(self, name: str, where: str) -> tuple[tuple[Text, Text] | None, str]:
        key = ("robot", name)
        if key not in self.cache:
            from drfctl.profiles import load_robot

            path = self.path("robot", "robot", where, name)
            try:
                r = load_robot(path)
                texts = (
                    Text(str(path), r.profile_text),
                    Text(r.urdf_name, data=r.urdf_bytes, name=r.urdf_name),
                )
                self.cache[key] = (texts, "")
            except DrfctlError as exc:
                self.cache[key] = (None, str(exc))
        return self.cache[key]

    def text(self, kind: str, name: str, where: str) -> tuple[Text | None, str]:
        key = (kind, name)
        if key not in self.cache:
            from drfctl.profiles import read_file

            path = self.path(kind, kind, where, name)
            try:
                self.cache[key] = (Text(str(path), read_file(path), name=path.name), "")
            except DrfctlError as exc:
                self.cache[key] = (None, str(exc))
        return self.cache[key]

    def stream(self, path: Path) -> Text:
        key = ("stream", str(path))
        if key not in self.cache:
            size = path.stat().st_size
            if size > MAX_STREAM_BYTES:
                raise ProfileError(
                    self.spec.source,
                    "stream",
                    f"{path}: {size} bytes; a case carries at most {MAX_STREAM_BYTES}",
                )
            self.cache[key] = (Text(str(path), data=path.read_bytes(), name=path.name), "")
        return self.cache[key][0]

    def globbed(self, pattern: str, where: str) -> list[Path]:
        base = self.spec.base_dir
        if base is None:
            raise ProfileError(
                self.spec.source, f"{where}.stream", "a bundled spec cannot name stream files"
            )
        if Path(pattern).is_absolute() or ".." in Path(pattern).parts:
            raise ProfileError(
                self.spec.source,
                f"{where}.stream",
                f"{pattern}: a glob relative to the spec's folder, without '..'",
            )
        paths = []
        for hit in globlib.iglob(str(base / pattern), recursive=True):
            p = Path(hit)
            if p.is_file():
                paths.append(p)
            if len(paths) > MAX_STREAMS:
                raise ProfileError(
                    self.spec.source,
                    f"{where}.stream",
                    f"{pattern}: more than {MAX_STREAMS} files; narrow the glob",
                )
        if not paths:
            raise ProfileError(self.spec.source, f"{where}.stream", f"{pattern}: no file matches")
        return sorted(paths)


def _key(params: dict[str, Value], texts: list[Text | None]) -> str:
    digest = hashlib.sha256(json.dumps(params, sort_keys=True).encode())
    for t in texts:
        if t is not None:
            digest.update(t.text.encode())
            digest.update(hashlib.sha256(t.data).digest())
    return digest.hexdigest()[:20]


def _name(block: str, values: list[Value]) -> str:
    """A case's name: its block's, then the values it varies (file-name safe)."""
    parts = [block] + [f"{v:.4g}" if isinstance(v, float) else Path(str(v)).stem for v in values]
    name = NAME_CHARS.sub("-", "_".join(parts)).lstrip(".-") or "case"
    return name[:NAME_MAX]


def _check_case(spec: SweepSpec, where: str, values: dict[str, Value]) -> None:
    """The spec's faults that only a whole case shows (exclusive axes)."""
    if "stream" in values:
        for other in ("task", "t_end", "lambda", "t_base"):
            if other in values:
                raise ProfileError(
                    spec.source,
                    f"{where}.{other}",
                    "a recorded stream has its own path and timing; give task/t_end/lambda "
                    "or stream, not both",
                )
    if "t_end" in values and "lambda" in values:
        raise ProfileError(spec.source, f"{where}.lambda", "give t_end or lambda, not both")
    if "t_base" in values and "t_end" not in values:
        raise ProfileError(spec.source, f"{where}.t_base", "t_base scales a t_end: give t_end")


def expand(spec: SweepSpec, limit: int | None = None) -> list[Case]:
    """Every case of ``spec`` in order (the first ``limit`` only, if given)."""
    from drfctl.profiles import check_scaling, read_toml

    files = _Files(spec)
    fixed = dict(spec.fixed)
    cases: list[Case] = []
    names: set[str] = set()
    for block in spec.blocks:
        pick = np.random.default_rng([block.seed, 1])  # a sample's stream of each case
        for combo in _combinations(block):
            if limit is not None and len(cases) >= limit:
                return cases
            values = fixed | combo
            _check_case(spec, block.where, values)
            streams = [None]
            if "stream" in values:
                streams = files.globbed(str(values["stream"]), block.where)
                if block.kind == "sample":  # one of the files, drawn; a grid runs them all
                    streams = [streams[int(pick.integers(len(streams)))]]
                if len(cases) + len(streams) > MAX_CASES:
                    raise ProfileError(spec.source, None, f"more than {MAX_CASES} cases")
            for stream_path in streams:
                if limit is not None and len(cases) >= limit:
                    return cases
                v = dict(values)
                errors: list[str] = []
                stream = None
                if stream_path is not None:
                    stream = files.stream(stream_path)
                    v["stream"] = str(stream_path.relative_to(spec.base_dir))
                robot = urdf = task = override = None
                if "robot" in v or stream is None:
                    pair, err = files.robot(str(v.get("robot", "er3a-c60")), block.where)
                    robot, urdf = pair if pair else (None, None)
                    errors.append(err)
                if stream is None:
                    task, err = files.text("task", str(v.get("task", "circle")), block.where)
                    errors.append(err)
                scaling, err = files.text("scaling", str(v.get("scaling", "paper")), block.where)
                if scaling is None:
                    raise ProfileError(spec.source, f"{block.where}.scaling", err)
                if "override" in v:
                    override, err = files.text("override", str(v["override"]), block.where)
                    errors.append(err)
                sv = {k: x for k, x in v.items() if k in SCALING_RULES}
                merged = read_toml(scaling.text, scaling.source) | sv
                check_scaling(f"{spec.source}: {block.where}", merged)  # the spec's fault
                params = dict(v) | dict(block.tags)
                shown = [k for k in params if k in block.varying() or k == "stream"]
                name = base = _name(block.name, [params[k] for k in shown])
                n = 2
                while name in names:
                    name, n = f"{base}-{n}", n + 1
                names.add(name)
                method = str(v.get("method", "drf"))
                cases.append(
                    Case(
                        index=len(cases),
                        name=name,
                        key=_key(params, [robot, urdf, task, scaling, override, stream]),
                        group=block.name,
                        params=tuple(params.items()),
                        method=method,
                        robot=robot,
                        urdf=urdf,
                        task=task,
                        scaling=scaling,
                        scaling_values=tuple(sv.items()),
                        override=override,
                        stream=stream,
                        t_end=_float(v.get("t_end")),
                        lam=_float(v.get("lambda")),
                        t_base=_float(v.get("t_base")),
                        error=next((e for e in errors if e), ""),
                    )
                )
    return cases


def _float(v: Value | None) -> float | None:
    return None if v is None else float(v)
