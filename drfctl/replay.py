"""Replays: scaling against a recorded stream, and exact re-execution of a run log."""

from __future__ import annotations

import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drfctl.inputs import import_input, load_input
from drfctl.mcapio.cycles import CYCLE_TOPIC
from drfctl.mcapio.framing import read_mcap
from drfctl.mcapio.recording import LoadedStream
from drfctl.mcapio.runlog import STATUS_COMPLETED, LoggedRun, open_run_log
from drfctl.mcapio.source import STREAM_ATTACHMENT, RunSource
from drfctl.metrics import RunMetrics
from drfctl.outputs import default_log_name
from drfctl.override import SpeedOverride
from drfctl.profiles import (
    ScalingParams,
    check_scaling,
    load_override,
    load_robot,
    parse_set,
)
from drfctl.robot import Robot
from drfctl.runner import RunResult, run_logged, run_stream
from drfctl.simulate import ProgressHook
from drfctl.stream import ControllerStream, SimulatedStream

IGNORED_FIELDS = {"solve_time_us"}  # wall-clock timing, not part of the computation


def stream_params(loaded: LoadedStream, scaling: str, overrides: list[str]) -> ScalingParams:
    """Scaling parameters for a replay: the control period defaults to the stream's."""
    from drfctl.spec import robot_params

    params = robot_params(loaded.stream.robot, scaling, overrides)
    if not any(o.split("=", 1)[0].strip() == "T" for o in overrides):
        values = params.as_dict() | {"T": loaded.stream.sample_period}
        params = check_scaling(f"{loaded.contents.path} (sample period)", values)
    return params


def load_replay(
    path: Path, robot: Robot | str | None, speed_override: SpeedOverride | str | None = None
) -> LoadedStream:
    """The recorded stream in ``path``; ``robot`` (a robot, or a profile name or path)
    replaces the embedded one, ``speed_override`` (an override, or a CSV, TOML or bundled
    name) the recording's own, if given."""
    if isinstance(robot, str):
        robot = load_robot(robot)
    if isinstance(speed_override, str):
        speed_override = load_override(speed_override)
    return load_input(path, robot, speed_override)  # a recording, a CSV or a ROS 2 bag


def load_topic(
    path: Path,
    robot: Robot | str | None,
    speed_override: SpeedOverride | str | None,
    topic: str,
) -> tuple[LoadedStream, tuple[str, bytes]]:
    """The ``topic`` of the bag ``path`` imported in memory (what ``drfctl import`` writes)
    and loaded, with what a log of it embeds: that recording (``STEM.mcap``, its bytes), so
    the log re-runs without the topic."""
    if isinstance(robot, str):
        robot = load_robot(robot)
    if isinstance(speed_override, str):
        speed_override = load_override(speed_override)
    data = import_input(path, robot, topic)
    name = path.stem + ".mcap"
    return load_input(data, robot, speed_override, name=path, file_name=name), (name, data)


def replay_loaded(
    loaded: LoadedStream,
    method: str,
    scaling: str,
    overrides: list[str],
    out: Path | None,
    force: bool,
    command_line: list[str],
    progress: ProgressHook | None = None,
    embed: tuple[str, bytes] | None = None,
) -> RunResult:
    """Run ``method`` against a loaded recording, logged to ``out`` if given. The log
    embeds the loaded file, or ``embed`` (file name, bytes) where the stream was made from
    it (a bag's topic imported in memory)."""
    stream = loaded.stream
    params = stream_params(loaded, scaling, overrides)
    args = (stream.robot, stream, params, method, stream.name)
    if out is None:
        return run_stream(*args, progress=progress)
    path = Path(loaded.contents.path)
    name, data = embed or (path.name, path.read_bytes())
    source = RunSource.of_recording(stream.robot, stream.name, loaded.task_toml, name, data)
    return run_logged(*args, out, source, command_line, force, progress)


def replay_stream(
    path: Path,
    method: str,
    robot: Robot | str | None,
    scaling: str,
    overrides: list[str],
    out: Path | None,
    force: bool,
    command_line: list[str],
    speed_override: SpeedOverride | str | None = None,
) -> tuple[RunResult, LoadedStream]:
    """Run ``method`` against the recorded stream in ``path`` (see :func:`load_replay`)."""
    loaded = load_replay(path, robot, speed_override)
    return replay_loaded(loaded, method, scaling, overrides, out, force, command_line), loaded


#: a re-run whose every numeric field stays within this fraction of the field's largest
#: logged magnitude reproduces its log: the last bits another machine's libraries (or an
#: older drfctl's) may round differently, not a different run
REPRODUCED_REL = 1e-9


@dataclass(frozen=True)
class Reproduction:
    """Outcome of re-executing a run log: cycles compared, the first difference, and the
    largest (field, cycle, logged, rerun, difference [field units], relative: the
    difference over the field's largest logged magnitude)."""

    log: str
    cycles_logged: int
    cycles_rerun: int
    identical: bool
    first_mismatch: dict[str, Any] | None
    status: str = STATUS_COMPLETED
    largest: dict[str, Any] | None = None

    @property
    def reproduced(self) -> bool:
        """Bit for bit, or every cycle within :data:`REPRODUCED_REL` of its field's range."""
        if self.identical:
            return True
        return (
            self.cycles_logged == self.cycles_rerun
            and self.largest is not None
            and self.largest["relative"] <= REPRODUCED_REL
        )

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__) | {"reproduced": self.reproduced}

    def message(self) -> str:
        """One sentence: reproduced exactly or within round-off, or where it differs."""
        if self.identical:
            return f"{self.log}: all {self.cycles_logged} cycles reproduced exactly"
        diff = self.first_mismatch or {}
        if self.status != STATUS_COMPLETED and diff.get("field") == "(cycle count)":
            return (
                f"{self.log}: the log is {self.status} after {self.cycles_logged} cycles; "
                f"those {self.cycles_logged} cycles are reproduced exactly, and the re-run "
                f"goes on to the end of the run ({self.cycles_rerun} cycles)"
            )
        largest = self._largest()
        if self.reproduced:
            return (
                f"{self.log}: all {self.cycles_logged} cycles reproduced to round-off, not "
                f"bit for bit: {largest}"
            )
        if diff.get("field") == "(cycle count)" and not self.largest:
            return (
                f"{self.log}: NOT reproduced: the log has {self.cycles_logged} cycles, the "
                f"re-run {self.cycles_rerun} (every shared cycle is the same)"
            )
        counts = (
            ""
            if self.cycles_logged == self.cycles_rerun
            else f"; the log has {self.cycles_logged} cycles, the re-run {self.cycles_rerun}"
        )
        return (
            f"{self.log}: NOT reproduced: cycle {diff.get('cycle')} differs first, in field "
            f"{diff.get('field')!r}; {largest}{counts}"
        )

    def _largest(self) -> str:
        big = self.largest
        if not big:
            return "no shared cycle differs"
        return (
            f"largest difference {big['difference']:.3g} ({big['relative']:.1e} of the "
            f"field's range) in {big['field']!r} at cycle {big['cycle']}"
        )


def _numbers(value: Any) -> list[float] | None:
    """A logged field as a flat list of numbers (nested lists and objects in key order), or
    None where it holds anything else."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return None
    if isinstance(value, int | float):
        return [float(value)]
    if isinstance(value, dict):
        parts = [value[k] for k in sorted(value)]
    elif isinstance(value, list):
        parts = value
    else:
        return None
    out: list[float] = []
    for part in parts:
        numbers = _numbers(part)
        if numbers is None:
            return None
        out.extend(numbers)
    return out


def _largest_difference(a: list, b: list) -> dict[str, Any] | None:
    """The largest difference between the shared cycles of two cycle lists, relative to
    each field's largest logged magnitude (a non-numeric or reshaped field: relative inf)."""
    diffs: dict[str, tuple[float, int, Any, Any]] = {}
    scale: dict[str, float] = {}
    for i, ((_, ma), (_, mb)) in enumerate(zip(a, b, strict=False)):
        for key in set(ma) | set(mb):
            if key in IGNORED_FIELDS:
                continue
            va, vb = ma.get(key), mb.get(key)
            na, nb = _numbers(va), _numbers(vb)
            if na is not None:
                scale[key] = max(scale.get(key, 0.0), max((abs(x) for x in na), default=0.0))
            if na is None or nb is None or len(na) != len(nb):
                d = 0.0 if va == vb else math.inf
            else:
                d = max((abs(x - y) for x, y in zip(na, nb, strict=True)), default=0.0)
            if d > 0.0 and d > diffs.get(key, (0.0,))[0]:
                diffs[key] = (d, i, va, vb)
    best: dict[str, Any] | None = None
    for key, (d, i, va, vb) in diffs.items():
        rel = d / scale[key] if scale.get(key, 0.0) > 0.0 and math.isfinite(d) else math.inf
        if best is None or rel > best["relative"]:
            best = {"field": key, "cycle": i, "logged": va, "rerun": vb, "difference": d}
            best["relative"] = rel
    return best


def _first_difference(a: list, b: list) -> dict[str, Any] | None:
    for i, ((_, ma), (_, mb)) in enumerate(zip(a, b, strict=False)):
        for key in sorted(set(ma) | set(mb)):
            if key in IGNORED_FIELDS:
                continue
            if ma.get(key) != mb.get(key):
                return {"cycle": i, "field": key, "logged": ma.get(key), "rerun": mb.get(key)}
    if len(a) != len(b):
        return {
            "cycle": min(len(a), len(b)),
            "field": "(cycle count)",
            "logged": len(a),
            "rerun": len(b),
        }
    return None


def rerun_log(path: Path) -> Reproduction:
    """Re-execute a run log from the profiles embedded in it, in memory; compare every
    cycle with the logged one."""
    run = open_run_log(path)
    buffer = io.BytesIO()
    task_name = run.header.task or run.stream.name
    run_logged(
        run.robot,
        run.stream,
        run.params,
        run.method,
        task_name,
        buffer,
        run.source,
        run.header.command_line,
    )
    again = read_mcap(buffer.getvalue(), name=f"{path} (re-run)")
    logged = run.contents.messages.get(CYCLE_TOPIC, [])
    rerun = again.messages.get(CYCLE_TOPIC, [])
    diff = _first_difference(logged, rerun)
    largest = None if diff is None else _largest_difference(logged, rerun)
    return Reproduction(str(path), len(logged), len(rerun), diff is None, diff, run.status, largest)


# ------------------------------------------------------------------ what-if on a run log
@dataclass(frozen=True)
class WhatIf:
    """A run log's stream re-run with other settings: the logged run's figures (None
    where the log has no summary, e.g. an interrupted run) and the new run's."""

    log: str
    logged_method: str
    logged: dict[str, Any] | None
    result: RunResult
    changes: tuple[str, ...]
    written: Path | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "log": self.log,
            "changes": list(self.changes),
            "logged": self.logged,
            "what_if": self.result.metrics.as_dict(),
            "log_written": str(self.written) if self.written else None,
        }

    def table(self) -> str:
        """The logged and the new figures side by side, one line each."""
        new = self.result.metrics.as_dict()
        old = self.logged or {}
        rows = [
            ("method", "method", "{}"),
            ("t_real [s]", "t_real", "{:.3f}"),
            ("t_real/t_end", "t_ratio", "{:.3f}"),
            ("e_max [m]", "e_max_m", "{:.3e}"),
            ("e_mean [m]", "e_mean_m", "{:.3e}"),
            ("e_max [rad]", "e_max_rad", "{:.3e}"),
            ("peak vel ratio", "peak_vel_ratio", "{:.4f}"),
            ("peak acc ratio", "peak_acc_ratio", "{:.4f}"),
            ("max delay [s]", "max_delay_s", "{:.3f}"),
            ("cycles", "cycles", "{}"),
        ]
        old_method = old.get("method", self.logged_method)
        lines = [
            f"{self.log}: what if {', '.join(self.changes)}",
            f"  {'':<16}{'logged':>12}{'what-if':>12}",
        ]
        for label, key, fmt in rows:
            a = old_method if key == "method" else old.get(key)
            b = new.get(key)
            cell_a = "-" if a is None else fmt.format(a)
            cell_b = "-" if b is None else fmt.format(b)
            lines.append(f"  {label:<16}{cell_a:>12}{cell_b:>12}")
        if self.written:
            lines.append(f"  log: {self.written}")
        return "\n".join(lines)


def _logged_metrics(run: LoggedRun) -> dict[str, Any] | None:
    """The figures the log's summary holds (a completed run's), as numbers; else None."""
    summary = run.contents.metadata.get("summary") or {}
    if summary.get("status") != STATUS_COMPLETED:
        return None
    out: dict[str, Any] = {}
    for key in RunMetrics.__dataclass_fields__:
        if key in summary:
            raw = summary[key]
            try:
                out[key] = json.loads(raw) if isinstance(raw, str) else raw
            except ValueError:
                out[key] = raw
    return out


def what_if(
    path: Path,
    method: str | None,
    scaling: str | None,
    sets: list[str],
    speed_override: SpeedOverride | str | None,
    out_for: Callable[[str], Path | None],
    command_line: list[str],
    force: bool,
    progress: ProgressHook | None = None,
) -> WhatIf:
    """Re-run the stream of the run log ``path`` with another ``method``, scaling profile,
    ``--set`` items or speed override (None / empty: the logged one), logged to the path
    ``out_for(default_name)`` gives (None: not logged)."""
    run = open_run_log(path)
    changes: list[str] = []
    new_method = method or run.method
    if method:
        changes.append(f"--method {method}")
    if scaling:
        from drfctl.spec import robot_params

        values = robot_params(run.robot, scaling, []).as_dict()
        changes.append(f"--scaling {scaling}")
    else:
        values = run.params.as_dict()
    for item in sets:
        key, value = parse_set(item)
        values[key] = value
        changes.append(f"--set {item}")
    params = check_scaling("--set", values)
    if isinstance(speed_override, str):
        changes.append(f"--override {speed_override}")
        speed_override = load_override(speed_override)
    override = speed_override if speed_override is not None else run.override
    stream: ControllerStream
    if run.loaded is not None:
        stream = load_input(
            run.contents.attachments[STREAM_ATTACHMENT],
            run.robot,
            speed_override=override,
            name=f"{path} ({STREAM_ATTACHMENT} attachment)",
            file_name=run.header.stream,
        ).stream
    else:
        task = run.stream.task
        stream = SimulatedStream(run.robot, task, params, run.t_end, override)
    task_name = run.header.task or stream.name
    if not changes:
        changes.append("nothing changed")
    log = out_for(default_log_name(task_name, new_method, run.t_end))
    args = (run.robot, stream, params, new_method, task_name)
    if log is None:
        result = run_stream(*args, progress=progress)
    else:
        result = run_logged(*args, log, run.source, command_line, force, progress)
    return WhatIf(str(path), run.method, _logged_metrics(run), result, tuple(changes), log)
