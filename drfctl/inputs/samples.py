"""What an input reader produces, checked, and its conversion to a drfctl stream recording.

A reader gives either joint samples (times [s], the robot's joint positions [rad]; from a
JointTrajectory, JointState messages or a CSV of joints) or pose samples (times, tool
positions [m] and quaternions x, y, z, w in the robot's base frame; from PoseStamped messages
or a CSV of poses). Both become a drfctl controller stream recording (``/rp1/setpoint``) in
memory, the recording that ``replay`` scales and that a run log embeds, so that a log of a
replayed bag re-runs exactly from the log alone. Joint samples are resampled onto the RP-1's
period (cubic Hermite where the input gives velocities, else linear in joints) and their tool
poses are the robot's forward kinematics; pose samples are kept as they are.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drfctl import __version__
from drfctl.errors import DrfctlError
from drfctl.mcapio.foxglove import FOXGLOVE_POSE_SCHEMA, foxglove_pose, seconds_to_ns
from drfctl.mcapio.framing import KIND_STREAM, PROFILE, McapWriter
from drfctl.mcapio.recording import SETPOINT_POSE_TOPIC, SETPOINT_SCHEMA, SETPOINT_TOPIC
from drfctl.mcapio.source import RunSource
from drfctl.robot import Robot
from drfctl.rotations import quaternions_xyzw

PERIOD = 0.002  # [s]: joint inputs are resampled at the RP-1's sample period
MAX_DURATION = 3600.0  # [s]: an input longer than an hour is refused (work bound)
MAX_SAMPLES = 1_000_000  # samples read from one input at most (work bound)


class InputError(DrfctlError):
    """An input file (CSV, ROS 2 bag) that cannot be a stream: the file and the field, row or
    message at fault. Attributes: path, where (e.g. ``row 3``, ``/plan message 0``), reason."""

    def __init__(self, path: str | Path, where: str, reason: str) -> None:
        self.path = Path(path)
        self.where = where
        self.reason = reason
        super().__init__(f"{path}: {where}: {reason}" if where else f"{path}: {reason}")


@dataclass(frozen=True)
class JointSamples:
    """Joint positions q (N, n) [rad] at times t (N,) [s], columns in ``names`` order;
    qdot (N, n) [rad/s] where the input gives velocities, else None."""

    t: np.ndarray
    names: list[str]
    q: np.ndarray
    qdot: np.ndarray | None = None


@dataclass(frozen=True)
class PoseSamples:
    """Tool positions (N, 3) [m] and unit quaternions (N, 4) x, y, z, w at times t (N,) [s]."""

    t: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray


def check_times(path: Path, where: str, t: np.ndarray) -> np.ndarray:
    """Times [s] finite, strictly increasing, at least two, within the work bound; from 0."""
    if len(t) < 2:
        raise InputError(path, where, f"{len(t)} sample(s); at least 2 are needed")
    if len(t) > MAX_SAMPLES:
        raise InputError(path, where, f"{len(t)} samples; at most {MAX_SAMPLES} are read")
    bad = np.flatnonzero(~np.isfinite(t))
    if len(bad):
        i = int(bad[0])
        raise InputError(path, f"{where} sample {i}", f"time is not finite: {float(t[i])}")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        now, before = float(t[i]), float(t[i - 1])
        raise InputError(path, f"{where} sample {i}", f"time {now!r} s is not after {before!r} s")
    if t[-1] - t[0] > MAX_DURATION:
        raise InputError(
            path, where, f"lasts {t[-1] - t[0]:.1f} s; at most {MAX_DURATION:.0f} s are read"
        )
    return t - t[0]


def check_finite(path: Path, where: str, field: str, values: np.ndarray) -> None:
    bad = np.argwhere(~np.isfinite(values))
    if len(bad):
        raise InputError(path, f"{where} sample {bad[0][0]}", f"{field}: not a finite number")


def to_robot_joints(path: Path, where: str, samples: JointSamples, robot: Robot) -> JointSamples:
    """The samples' columns mapped to the robot's joints by name (extra joints dropped);
    the error names a robot joint the input lacks."""
    index = {name: i for i, name in enumerate(samples.names)}
    missing = [name for name in robot.joint_names if name not in index]
    if missing:
        raise InputError(
            path,
            where,
            f"joint {missing[0]!r} of robot {robot.name} is missing "
            f"(the input has {', '.join(samples.names) or 'none'})",
        )
    cols = [index[name] for name in robot.joint_names]
    qdot = None if samples.qdot is None else samples.qdot[:, cols]
    return JointSamples(samples.t, list(robot.joint_names), samples.q[:, cols], qdot)


def resample(samples: JointSamples, period: float = PERIOD) -> JointSamples:
    """Joint samples on a uniform grid of ``period`` [s] from 0 to the last time (included)."""
    t = samples.t
    grid = np.append(np.arange(0.0, t[-1], period), t[-1])
    if grid[-1] - grid[-2] < 1e-9:
        grid = grid[:-1]
    if samples.qdot is not None:
        from scipy.interpolate import CubicHermiteSpline

        q = CubicHermiteSpline(t, samples.q, samples.qdot, axis=0)(grid)
    else:
        q = np.column_stack([np.interp(grid, t, col) for col in samples.q.T])
    return JointSamples(grid, samples.names, q)


def recording_bytes(
    samples: JointSamples | PoseSamples, robot: Robot, name: str, reader: str
) -> bytes:
    """A drfctl stream recording (MCAP bytes) of the checked samples on ``robot``."""
    if isinstance(samples, JointSamples):
        joints = resample(samples)
        positions, rotations = robot.tool_poses(joints.q)
        t, quats, q = joints.t, quaternions_xyzw(rotations), joints.q
        period = PERIOD
    else:
        t, positions, quats, q = samples.t, samples.position, samples.quaternion, None
        period = float(np.median(np.diff(t)))
    buffer = io.BytesIO()
    with McapWriter(buffer) as w:
        w.channel(SETPOINT_TOPIC, SETPOINT_SCHEMA)
        w.channel(SETPOINT_POSE_TOPIC, FOXGLOVE_POSE_SCHEMA)  # as `record` writes it
        w.metadata(
            PROFILE,
            {
                "kind": KIND_STREAM,
                "version": __version__,
                "command_line": "[]",
                "reader": reader,
            },
        )
        w.metadata(
            "rp1_stream",
            {
                "robot": robot.name,
                "task": name,
                "sample_period": repr(period),
                "t_end": repr(float(t[-1])),
                "samples": str(len(t)),
                "joint_names": json.dumps(robot.joint_names),
                "planner": f"imported from {name} ({reader})",
            },
        )
        RunSource.of_recording(robot, name, "", "", b"").write(w)
        for k in range(len(t)):
            message = {
                "sample": k,
                "gamma": float(t[k]),
                "position": positions[k].tolist(),
                "quaternion": quats[k].tolist(),
            }
            if q is not None:
                message["q"] = q[k].tolist()
            t_ns = seconds_to_ns(float(t[k]))
            w.write(SETPOINT_TOPIC, t_ns, message, sequence=k)
            pose = foxglove_pose(t_ns, "base", message["position"], message["quaternion"])
            w.write(SETPOINT_POSE_TOPIC, t_ns, pose, sequence=k)
    return buffer.getvalue()
