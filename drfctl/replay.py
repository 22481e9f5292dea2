"""Replays: scaling against a recorded stream, and exact re-execution of a run log."""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drfctl.mcaplog import CYCLE_TOPIC, KIND_RUN, McapFileError, read_mcap
from drfctl.override import SpeedOverride, check_samples
from drfctl.profiles import ScalingParams, check_scaling, load_scaling
from drfctl.recording import (
    LoadedStream,
    embedded_robot,
    embedded_scaling,
    embedded_task,
    load_stream,
)
from drfctl.robot import Robot
from drfctl.runlog import RunSource
from drfctl.runner import RunResult, run_logged, run_stream
from drfctl.stream import SimulatedStream

IGNORED_FIELDS = {"solve_time_us"}  # wall-clock timing, not part of the computation


def stream_source(loaded: LoadedStream, robot: Robot, path: Path) -> RunSource:
    """What a run log of a replay embeds: the recording itself and its robot profile."""
    meta = loaded.contents.metadata
    robot_meta = meta.get("robot_profile", {})
    urdf_name = robot_meta.get("urdf", robot.urdf_path.name)
    urdf = loaded.contents.attachments.get(urdf_name) or robot.urdf_path.read_bytes()
    return RunSource(
        robot_name=robot.name,
        robot_toml=robot_meta.get("toml", ""),
        urdf_name=urdf_name,
        urdf=urdf,
        task_name=loaded.stream.name,
        task_toml=meta.get("task_profile", {}).get("toml", ""),
        stream_name=path.name,
        stream_mcap=path.read_bytes(),
    )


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
    robot: Robot | None,
    scaling: str,
    overrides: list[str],
    out: Path | None,
    force: bool,
    command_line: list[str],
    speed_override: SpeedOverride | None = None,
) -> tuple[RunResult, LoadedStream]:
    """Run ``method`` against the recorded stream in ``path`` (``speed_override``, if
    given, replaces the recording's own)."""
    loaded = load_stream(path, robot, speed_override=speed_override)
    robot = loaded.stream.robot
    params = stream_params(loaded, scaling, overrides)
    if out is None:
        result = run_stream(robot, loaded.stream, params, method, loaded.stream.name)
    else:
        result = run_logged(
            robot,
            loaded.stream,
            params,
            method,
            loaded.stream.name,
            out,
            stream_source(loaded, robot, path),
            command_line,
            force,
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
    """Re-execute a run log from the profiles embedded in it; compare every cycle."""
    contents = read_mcap(path)
    if contents.kind != KIND_RUN:
        raise McapFileError(path, "not a drfctl run log")
    meta = contents.metadata.get("drfctl", {})
    try:
        method, t_end = meta["method"], float(meta["t_end"])
        command_line = json.loads(meta.get("command_line", "[]"))
    except (KeyError, ValueError) as exc:
        raise McapFileError(path, f"run metadata incomplete: {exc}") from None
    override = None
    if "speed_override" in contents.metadata:
        ov = contents.metadata["speed_override"]
        try:
            rows = [tuple(r) for r in json.loads(ov.get("points", "[]"))]
        except (ValueError, TypeError) as exc:
            raise McapFileError(path, f"speed_override metadata: {exc}") from None
        source = f"{path} (speed_override metadata)"
        override = check_samples(source, rows, name=ov.get("name", ""))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        robot = embedded_robot(contents, folder)
        params = embedded_scaling(contents)
        rerun_path = folder / "rerun.mcap"
        if "stream.mcap" in contents.attachments:
            stream_file = folder / "stream.mcap"
            stream_file.write_bytes(contents.attachments["stream.mcap"])
            loaded = load_stream(stream_file, robot, speed_override=override)
            source = stream_source(loaded, robot, stream_file)
            stream, name = loaded.stream, loaded.stream.name
        else:
            task = embedded_task(contents, folder)
            stream = SimulatedStream(robot, task, params, t_end, override)
            urdf_name = contents.metadata["robot_profile"]["urdf"]
            source = RunSource(
                robot.name,
                contents.metadata["robot_profile"]["toml"],
                urdf_name,
                contents.attachments[urdf_name],
                task.name,
                contents.metadata["task_profile"]["toml"],
            )
            name = task.name
        run_logged(robot, stream, params, method, name, rerun_path, source, command_line)
        again = read_mcap(rerun_path)
    logged = contents.messages.get(CYCLE_TOPIC, [])
    rerun = again.messages.get(CYCLE_TOPIC, [])
    diff = _first_difference(logged, rerun)
    return Reproduction(str(path), len(logged), len(rerun), diff is None, diff)
