"""RP-1 controller stream recordings: write them, and load them back with every check.

A recording holds one ``/rp1/setpoint`` message per controller sample (nominal time gamma,
tool pose setpoint, joint setpoint where known), a ``foxglove.PoseInFrame`` copy of the
pose, and metadata naming the robot, the task and the sample period, with the robot profile
and its URDF embedded so that the stream can be replayed without any other file. A stream
with a speed override also has an ``/rp1/override`` channel: one message per change of the
safety system's allowed speed fraction, at its run time, held until the next.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from drfctl import __version__
from drfctl.errors import McapFileError, StreamError
from drfctl.mcapio.channels import (
    OVERRIDE_SCHEMA,
    OVERRIDE_TOPIC,
    SETPOINT_POSE_TOPIC,
    SETPOINT_SCHEMA,
    SETPOINT_TOPIC,
)
from drfctl.mcapio.cycles import MAX_JOINTS
from drfctl.mcapio.foxglove import (
    FOXGLOVE_POSE_SCHEMA,
    foxglove_pose,
    seconds_to_ns,
)
from drfctl.mcapio.framing import (
    KIND_RUN,
    KIND_STREAM,
    PROFILE,
    McapContents,
    McapWriter,
    Source,
    read_mcap,
)
from drfctl.mcapio.schema_check import MAX_INT
from drfctl.mcapio.source import RunSource, embedded_robot
from drfctl.override import OverrideError, SpeedOverride, check_samples
from drfctl.profiles import ScalingParams
from drfctl.robot import Robot
from drfctl.rotations import quaternions_xyzw
from drfctl.stream import RecordedStream, SimulatedStream, StreamSamples


def record_stream(
    stream: SimulatedStream,
    source: RunSource,
    params: ScalingParams,
    path: Path,
    force: bool,
    command_line: list[str],
) -> int:
    """Write the stream of ``stream`` sample by sample; returns the number of samples."""
    traj = stream.joint_trajectory
    with McapWriter(path, force) as w:
        w.channel(SETPOINT_TOPIC, SETPOINT_SCHEMA)
        w.channel(SETPOINT_POSE_TOPIC, FOXGLOVE_POSE_SCHEMA)
        w.metadata(
            PROFILE,
            {"kind": KIND_STREAM, "version": __version__, "command_line": json.dumps(command_line)},
        )
        w.metadata(
            "rp1_stream",
            {
                "robot": source.robot_name,
                "task": source.task_name,
                "sample_period": repr(params.T),
                "t_end": repr(stream.t_end),
                "samples": str(len(traj.gamma)),
                "joint_names": json.dumps(stream.robot.joint_names),
                "planner": f"trapezoidal, v_max {params.planner_v_max} m/s, "
                f"a_max {params.planner_a_max} m/s^2, scaled to t_end",
            },
        )
        source.write(w)
        if stream.speed_override is not None:
            w.channel(OVERRIDE_TOPIC, OVERRIDE_SCHEMA)
            for t, value in stream.speed_override.as_rows():
                w.write(OVERRIDE_TOPIC, seconds_to_ns(t), {"t": t, "value": value})
        sps = [stream.setpoint(float(g)) for g in traj.gamma]
        quats = quaternions_xyzw(np.array([sp.rotation for sp in sps])).tolist()
        for k, (gamma, q, sp, quat) in enumerate(zip(traj.gamma, traj.q, sps, quats, strict=True)):
            t_ns = seconds_to_ns(float(gamma))
            pos = sp.position.tolist()
            message = {"sample": k, "gamma": float(gamma), "position": pos, "quaternion": quat}
            w.write(SETPOINT_TOPIC, t_ns, message | {"q": q.tolist()}, sequence=k)
            w.write(SETPOINT_POSE_TOPIC, t_ns, foxglove_pose(t_ns, "base", pos, quat), sequence=k)
    return len(traj.gamma)


# ------------------------------------------------------------------ loading


@dataclass(frozen=True)
class LoadedStream:
    """A recording read back: the stream, what the file said, and how much was intact."""

    stream: RecordedStream
    contents: McapContents
    messages: int

    @property
    def task_toml(self) -> str:
        """The text of the task profile the stream was recorded from ("" if not embedded)."""
        return self.contents.metadata.get("task_profile", {}).get("toml", "")

    @property
    def plane(self) -> str | None:
        """The working plane of the task the stream was recorded from, if embedded."""
        from drfctl.mcapio.source import task_plane

        return task_plane(self.contents)


def _vector(path: Path, index: int, msg: dict, key: str, n: int | None) -> np.ndarray:
    value = msg.get(key)
    if not isinstance(value, list) or not all(_is_number(v) for v in value):
        raise StreamError(path, f"{key} must be a list of numbers, got {value!r}"[:160], index)
    if n is not None and len(value) != n:
        raise StreamError(path, f"{key} has {len(value)} values, expected {n}", index)
    if len(value) > MAX_JOINTS:
        raise StreamError(path, f"{key} has {len(value)} values, at most {MAX_JOINTS}", index)
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise StreamError(path, f"non-finite value in {key}: {value}"[:160], index)
    return arr


def _is_number(v: Any) -> bool:
    """A JSON number that is a finite or non-finite float (huge integers are not)."""
    return type(v) is float or (type(v) is int and abs(v) < MAX_INT)


def samples_from_messages(path: Path, messages: list[tuple[int, Any]], dof: int) -> StreamSamples:
    """Check every setpoint message and turn them into :class:`StreamSamples`."""
    if len(messages) < 2:
        raise StreamError(path, f"{len(messages)} setpoint message(s); at least 2 are needed")
    gammas, positions, rotations, joints = [], [], [], []
    has_q = isinstance(messages[0][1], dict) and "q" in messages[0][1]
    first = messages[0][1].get("sample", 0) if isinstance(messages[0][1], dict) else 0
    first_sample = first if type(first) is int and 0 <= first < MAX_INT else 0
    for i, (_, msg) in enumerate(messages):
        if not isinstance(msg, dict):
            raise StreamError(path, "not a JSON object", i)
        g = msg.get("gamma")
        if not _is_number(g):
            raise StreamError(path, f"gamma must be a number, got {g!r}"[:160], i)
        if not math.isfinite(g):
            raise StreamError(path, f"non-finite gamma: {g}", i)
        if gammas and g <= gammas[-1]:
            how = "duplicated" if g == gammas[-1] else "non-monotonic"
            raise StreamError(
                path, f"gamma {g!r} s is not after the previous {gammas[-1]!r} s ({how} time)", i
            )
        if "sample" in msg:
            k = msg["sample"]
            if type(k) is not int or k != i + first_sample:
                raise StreamError(
                    path,
                    f"sample {k!r}"[:60] + f" where {i + first_sample} belongs (samples missing "
                    "or out of order)",
                    i,
                )
        quat = _vector(path, i, msg, "quaternion", 4)
        norm = float(np.linalg.norm(quat))
        if norm < 1e-9:
            raise StreamError(path, "quaternion has zero norm", i)
        x, y, z, w = quat / norm
        gammas.append(float(g))
        positions.append(_vector(path, i, msg, "position", 3))
        rotations.append(pin.Quaternion(w, x, y, z).toRotationMatrix())
        if has_q:
            if "q" not in msg:
                raise StreamError(path, "q missing (the first message has it)", i)
            joints.append(_vector(path, i, msg, "q", None))
            if len(joints[-1]) != dof:
                raise StreamError(
                    path, f"q has {len(joints[-1])} values, the robot has {dof} joints", i
                )
    g = np.array(gammas)
    return StreamSamples(
        g - g[0], np.array(positions), np.array(rotations), np.array(joints) if has_q else None
    )


def override_from_messages(path: Path, messages: list[tuple[int, Any]]) -> SpeedOverride:
    """Check every ``/rp1/override`` message and turn them into a :class:`SpeedOverride`."""
    rows = []
    for i, (_, msg) in enumerate(messages):
        values = [msg.get(k) if isinstance(msg, dict) else None for k in ("t", "value")]
        if not all(_is_number(v) for v in values):
            raise McapFileError(
                path, f"{OVERRIDE_TOPIC} message {i}: needs numbers t and value, got {msg!r}"[:200]
            )
        rows.append((float(values[0]), float(values[1])))
    try:
        return check_samples(f"{path} {OVERRIDE_TOPIC}", rows, first_row=0)
    except OverrideError as exc:
        raise McapFileError(path, f"{OVERRIDE_TOPIC} message {exc.row}: {exc.reason}") from None


def load_stream(
    source: Source,
    robot: Robot | None = None,
    speed_override: SpeedOverride | None = None,
    name: str | Path | None = None,
    contents: McapContents | None = None,
) -> LoadedStream:
    """Load a controller stream recording (a path, or its bytes named ``name``; its
    ``contents`` if already read); the robot defaults to the embedded profile.
    ``speed_override`` replaces the recording's own override channel, if it has one."""
    contents = contents or read_mcap(source, name)
    path = contents.path
    if contents.kind == KIND_RUN:
        raise StreamError(path, "this is a run log, not a controller stream")
    if SETPOINT_TOPIC not in contents.messages:
        topics = sorted(contents.messages) or ["(none)"]
        raise StreamError(path, f"no {SETPOINT_TOPIC} channel; channels are {', '.join(topics)}")
    if robot is None:
        robot = embedded_robot(contents)
    messages = contents.messages[SETPOINT_TOPIC]
    samples = samples_from_messages(path, messages, robot.dof)
    meta = contents.metadata.get("rp1_stream", {})
    # checked on read (drfctl.mcapio.metadata): a finite number > 0 where given
    if "sample_period" in meta:
        period = float(meta["sample_period"])
    else:
        period = float(np.median(np.diff(samples.gamma)))
    task_name = meta.get("task") or path.stem
    override = speed_override
    if override is None and contents.messages.get(OVERRIDE_TOPIC):
        override = override_from_messages(path, contents.messages[OVERRIDE_TOPIC])
    stream = RecordedStream(robot, samples, period, task_name, override)
    return LoadedStream(stream, contents, len(messages))
