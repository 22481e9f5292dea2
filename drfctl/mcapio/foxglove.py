"""Foxglove and JSON Schema helpers: schema pieces, ``foxglove.PoseInFrame(s)`` messages."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
NUM: dict[str, Any] = {"type": "number"}
VEC3: dict[str, Any] = {"type": "array", "items": NUM, "minItems": 3, "maxItems": 3}
QUAT: dict[str, Any] = {
    "type": "array",
    "items": NUM,
    "minItems": 4,
    "maxItems": 4,
    "description": "quaternion x, y, z, w",
}
VECN: dict[str, Any] = {"type": "array", "items": NUM}
POSE: dict[str, Any] = {
    "type": "object",
    "properties": {"position": VEC3, "quaternion": QUAT},
    "required": ["position", "quaternion"],
}
BOOLS: dict[str, Any] = {"type": "array", "items": {"type": "boolean"}}

# foxglove.PoseInFrame, JSON encoding: shows in Foxglove's 3D panel without custom code
FOXGLOVE_POSE_SCHEMA: dict[str, Any] = {
    "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose for an object or reference frame in 3D space",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
        },
        "frame_id": {"type": "string"},
        "pose": {
            "type": "object",
            "properties": {
                "position": {"type": "object", "properties": {"x": NUM, "y": NUM, "z": NUM}},
                "orientation": {
                    "type": "object",
                    "properties": {"x": NUM, "y": NUM, "z": NUM, "w": NUM},
                },
            },
        },
    },
}

# foxglove.PosesInFrame, JSON encoding: an array of poses, here the whole nominal path
FOXGLOVE_POSES_SCHEMA: dict[str, Any] = {
    "title": "foxglove.PosesInFrame",
    "description": "An array of timestamped poses for an object or reference frame in 3D space",
    "type": "object",
    "properties": {
        "timestamp": FOXGLOVE_POSE_SCHEMA["properties"]["timestamp"],
        "frame_id": {"type": "string"},
        "poses": {"type": "array", "items": FOXGLOVE_POSE_SCHEMA["properties"]["pose"]},
    },
}


def _fox_pose(position: Sequence[float], quaternion: Sequence[float]) -> dict[str, Any]:
    """A Foxglove pose from a position [m] and a quaternion x, y, z, w."""
    x, y, z, w = quaternion
    return {
        "position": {"x": position[0], "y": position[1], "z": position[2]},
        "orientation": {"x": x, "y": y, "z": z, "w": w},
    }


def _fox_stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def foxglove_poses(t_ns: int, frame: str, positions, quaternions) -> dict[str, Any]:
    """A ``foxglove.PosesInFrame`` message at ``t_ns`` [ns]."""
    return {
        "timestamp": _fox_stamp(t_ns),
        "frame_id": frame,
        "poses": [_fox_pose(p, q) for p, q in zip(positions, quaternions, strict=True)],
    }


def foxglove_pose(t_ns: int, frame: str, position, quaternion) -> dict[str, Any]:
    """A ``foxglove.PoseInFrame`` message at ``t_ns`` [ns]."""
    return {
        "timestamp": _fox_stamp(t_ns),
        "frame_id": frame,
        "pose": _fox_pose(position, quaternion),
    }


def seconds_to_ns(t: float) -> int:
    """A time [s] as the integer nanoseconds of an MCAP log time."""
    return round(t * 1e9)


_STAMP: dict[str, Any] = FOXGLOVE_POSE_SCHEMA["properties"]["timestamp"]
_XYZ: dict[str, Any] = {"type": "object", "properties": {"x": NUM, "y": NUM, "z": NUM}}
_XYZW: dict[str, Any] = {"type": "object", "properties": {"x": NUM, "y": NUM, "z": NUM, "w": NUM}}

# foxglove.FrameTransform, JSON encoding: one edge of the frame tree
FOXGLOVE_TRANSFORM_SCHEMA: dict[str, Any] = {
    "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space",
    "type": "object",
    "properties": {
        "timestamp": _STAMP,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _XYZ,
        "rotation": _XYZW,
    },
}

# foxglove.FrameTransforms, JSON encoding: the whole tree at one time
FOXGLOVE_TRANSFORMS_SCHEMA: dict[str, Any] = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {"transforms": {"type": "array", "items": FOXGLOVE_TRANSFORM_SCHEMA}},
}

# the URDF text, shaped like std_msgs/String for Foxglove's URDF layer (source: topic)
ROBOT_DESCRIPTION_SCHEMA: dict[str, Any] = {
    "title": "std_msgs/String",
    "description": "The robot's URDF text",
    "type": "object",
    "properties": {"data": {"type": "string"}},
}

# joint states, shaped like sensor_msgs/JointState (name, position [rad], velocity [rad/s])
JOINT_STATE_SCHEMA: dict[str, Any] = {
    "title": "sensor_msgs/JointState",
    "description": "Joint positions [rad] and commanded velocities [rad/s] of one cycle",
    "type": "object",
    "properties": {
        "header": {
            "type": "object",
            "properties": {"stamp": _STAMP, "frame_id": {"type": "string"}},
        },
        "name": {"type": "array", "items": {"type": "string"}},
        "position": VECN,
        "velocity": VECN,
        "effort": VECN,
    },
}


def foxglove_transforms(
    t_ns: int,
    edges: Sequence[Any],
    translations: Sequence[Sequence[float]],
    quaternions: Sequence[Sequence[float]],
) -> dict[str, Any]:
    """A ``foxglove.FrameTransforms`` message at ``t_ns`` [ns]: per edge (its ``parent``
    and ``child`` frame names) its translation [m] and quaternion x, y, z, w, as floats
    (see :meth:`~drfctl.mcapio.frametree.FrameTree.transforms`, ``tolist()`` of one
    configuration's)."""
    stamp = _fox_stamp(t_ns)
    return {
        "transforms": [
            {
                "timestamp": stamp,
                "parent_frame_id": edge.parent,
                "child_frame_id": edge.child,
                "translation": {"x": tx, "y": ty, "z": tz},
                "rotation": {"x": x, "y": y, "z": z, "w": w},
            }
            for edge, (tx, ty, tz), (x, y, z, w) in zip(
                edges, translations, quaternions, strict=True
            )
        ]
    }


def joint_state(t_ns: int, names: Sequence[str], position, velocity) -> dict[str, Any]:
    """A ``sensor_msgs/JointState``-shaped message at ``t_ns`` [ns]."""
    return {
        "header": {"stamp": _fox_stamp(t_ns), "frame_id": ""},
        "name": list(names),
        "position": position,
        "velocity": velocity,
        "effort": [],
    }
