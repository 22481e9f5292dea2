"""ROS 2 messages (decoded by mcap-ros2-support or rosbags: objects with the ROS field
names) turned into checked joint or pose samples.

Supported (a bag with several topics of these types needs the topic named): a
``trajectory_msgs/msg/JointTrajectory`` (a MoveIt plan: its first message, times from
``time_from_start``), ``sensor_msgs/msg/JointState`` (every message, times from
``header.stamp``, or the log times where the stamps are all zero) and
``geometry_msgs/msg/PoseStamped`` (the tool pose in the robot's base frame, timed likewise).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from drfctl.inputs.samples import (
    MAX_SAMPLES,
    InputError,
    JointSamples,
    PoseSamples,
    check_finite,
    check_times,
)

JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
JOINT_STATE = "sensor_msgs/msg/JointState"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"


class BagMessage(NamedTuple):
    """One decoded message: its log time [ns] and the message object."""

    log_time_ns: int
    message: Any


def _stamp(value: Any) -> float:
    """A builtin_interfaces Time or Duration [s]."""
    return float(value.sec) + 1e-9 * float(value.nanosec)


def _numbers(path: Path, where: str, field: str, values: Any, n: int) -> np.ndarray:
    arr = np.asarray(list(values), dtype=float)
    if arr.shape != (n,):
        raise InputError(path, where, f"{field} has {arr.size} values, expected {n}")
    return arr


def _times(path: Path, topic: str, msgs: list[BagMessage]) -> np.ndarray:
    stamps = np.array([_stamp(m.message.header.stamp) for m in msgs])
    if not np.any(stamps):
        stamps = np.array([m.log_time_ns * 1e-9 for m in msgs])
    return check_times(path, topic, stamps)


def from_trajectory(path: Path, topic: str, msgs: list[BagMessage]) -> JointSamples:
    msg = msgs[0].message
    where = f"{topic} message 0"
    names = [str(n) for n in msg.joint_names]
    points = list(msg.points)
    if len(points) > MAX_SAMPLES:
        raise InputError(path, where, f"{len(points)} points; at most {MAX_SAMPLES} are read")
    n = len(names)
    q = np.array(
        [
            _numbers(path, where, f"points[{i}].positions", p.positions, n)
            for i, p in enumerate(points)
        ]
    ).reshape(len(points), n)
    t = check_times(path, where, np.array([_stamp(p.time_from_start) for p in points]))
    check_finite(path, where, "positions", q)
    qdot = None
    if points and all(len(p.velocities) == n for p in points):
        qdot = np.array([np.asarray(list(p.velocities), dtype=float) for p in points])
        check_finite(path, where, "velocities", qdot)
    return JointSamples(t, names, q, qdot)


def from_joint_states(path: Path, topic: str, msgs: list[BagMessage]) -> JointSamples:
    names = [str(n) for n in msgs[0].message.name]
    rows = []
    for i, m in enumerate(msgs):
        where = f"{topic} message {i}"
        if [str(n) for n in m.message.name] != names:
            raise InputError(path, where, f"name is {list(m.message.name)}, the first has {names}")
        rows.append(_numbers(path, where, "position", m.message.position, len(names)))
    q = np.array(rows)
    check_finite(path, topic, "position", q)
    return JointSamples(_times(path, topic, msgs), names, q)


def from_poses(path: Path, topic: str, msgs: list[BagMessage]) -> PoseSamples:
    pos = np.array(
        [
            [m.message.pose.position.x, m.message.pose.position.y, m.message.pose.position.z]
            for m in msgs
        ],
        dtype=float,
    )
    o = [m.message.pose.orientation for m in msgs]
    quat = np.array([[r.x, r.y, r.z, r.w] for r in o], dtype=float)
    check_finite(path, topic, "pose.position", pos)
    check_finite(path, topic, "pose.orientation", quat)
    norms = np.linalg.norm(quat, axis=1)
    if np.any(norms < 1e-9):
        i = int(np.flatnonzero(norms < 1e-9)[0])
        raise InputError(path, f"{topic} message {i}", "pose.orientation has zero norm")
    return PoseSamples(_times(path, topic, msgs), pos, quat / norms[:, None])


EXTRACTORS: dict[str, Callable[[Path, str, list[BagMessage]], JointSamples | PoseSamples]] = {
    JOINT_TRAJECTORY: from_trajectory,
    JOINT_STATE: from_joint_states,
    POSE_STAMPED: from_poses,
}


def choose_topic(path: Path, topics: dict[str, str], wanted: str | None = None) -> tuple[str, str]:
    """The topic to read of a bag's ``topics`` (name -> message type): ``wanted`` if given
    (it must be one of a supported type), else the one topic of a type in
    :data:`EXTRACTORS`; several such topics are refused with their names (give ``--topic``)."""
    listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(topics.items())) or "none"
    candidates = sorted(t for t, ty in topics.items() if ty in EXTRACTORS)
    if wanted is not None:
        if wanted not in topics:
            raise InputError(path, f"--topic {wanted}", f"no such topic; the bag has {listing}")
        if wanted not in candidates:
            raise InputError(
                path,
                f"--topic {wanted}",
                f"is a {topics[wanted]}, not one of {', '.join(EXTRACTORS)}",
            )
        return wanted, topics[wanted]
    if not candidates:
        raise InputError(path, "", f"no {', '.join(EXTRACTORS)} topic; the bag has {listing}")
    if len(candidates) > 1:
        named = ", ".join(f"{t} ({topics[t]})" for t in candidates)
        raise InputError(
            path, "", f"several topics could be the stream: {named}; choose one with --topic TOPIC"
        )
    return candidates[0], topics[candidates[0]]


def samples_of(path: Path, topic: str, msgtype: str, msgs: list[BagMessage]):
    """The samples of one topic's messages."""
    if not msgs:
        raise InputError(path, topic, "no messages")
    try:
        return EXTRACTORS[msgtype](path, topic, msgs)
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputError(path, topic, f"malformed {msgtype} message: {exc}") from None
