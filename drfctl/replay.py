"""Replays: scaling against a recorded stream, and exact re-execution of a run log."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drfctl.mcapio.cycles import CYCLE_TOPIC
from drfctl.mcapio.framing import read_mcap
from drfctl.mcapio.recording import LoadedStream, load_stream
from drfctl.mcapio.runlog import open_run_log
from drfctl.mcapio.source import RunSource
from drfctl.override import SpeedOverride
from drfctl.profiles import ScalingParams, check_scaling, load_override, load_robot, load_scaling
from drfctl.robot import Robot
from drfctl.runner import RunResult, run_logged, run_stream

IGNORED_FIELDS = {"solve_time_us"}  # wall-clock timing, not part of the computation


def stream_params(loaded: LoadedStream, scaling: str, overrides: list[str]) -> ScalingParams:
    """Scaling parameters for a replay: the control period defaults to the stream's."""
    params = load_scaling(scaling, overrides)
    if not any(o.split("=", 1)[0].strip() == "T" for o in overrides):
        values = params.as_dict() | {"T": loaded.stream.sample_period}
        params = check_scaling(f"{loaded.contents.path} (sample period)", values)
    return params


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
    """Run ``method`` against the recorded stream in ``path``. ``robot`` (a robot, or a
    profile name or path) replaces the embedded one, ``speed_override`` (an override, or a
    CSV, TOML or bundled name) the recording's own, if given."""
    if isinstance(robot, str):
        robot = load_robot(robot)
    if isinstance(speed_override, str):
        speed_override = load_override(speed_override)
    loaded = load_stream(path, robot, speed_override=speed_override)
    stream = loaded.stream
    params = stream_params(loaded, scaling, overrides)
    if out is None:
        return run_stream(stream.robot, stream, params, method, stream.name), loaded
    source = RunSource.of_recording(
        stream.robot, stream.name, loaded.task_toml, Path(path).name, Path(path).read_bytes()
    )
    result = run_logged(
        stream.robot, stream, params, method, stream.name, out, source, command_line, force
    )
    return result, loaded


@dataclass(frozen=True)
class Reproduction:
    """Outcome of re-executing a run log: cycles compared and the first difference."""

    log: str
    cycles_logged: int
    cycles_rerun: int
    identical: bool
    first_mismatch: dict[str, Any] | None

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)

    def message(self) -> str:
        """One line: reproduced exactly, or the first difference."""
        if self.identical:
            return f"{self.log}: all {self.cycles_logged} cycles reproduced exactly"
        return f"{self.log}: NOT reproduced: first difference {self.first_mismatch}"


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
    return Reproduction(str(path), len(logged), len(rerun), diff is None, diff)
