"""MCAP files: run logs (every control cycle) and RP-1 controller stream recordings.

Every channel is JSON with a JSON Schema (schema encoding ``jsonschema``); log times are
nanoseconds of run time (0 at the first cycle or sample); chunks are zstd-compressed and
small, and the writer flushes every ``FLUSH_EVERY`` messages, so a writer killed mid-run
loses at most the last fraction of a second. Reading tolerates truncation: every complete
chunk before the damage is recovered and the file is reported as truncated.
"""

from __future__ import annotations

import json
import os
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import orjson
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from drfctl import __version__
from drfctl.errors import DrfctlError

PROFILE = "drfctl"
CHUNK_SIZE = 32 * 1024  # [bytes]: ~20 cycles of 2 ms per chunk
FLUSH_EVERY = 100  # messages between forced flushes: 0.2 s of a 2 ms run

CYCLE_TOPIC = "/drf/cycle"
TOOL_POSE_TOPIC = "/drf/tool_pose"
NOMINAL_PATH_TOPIC = "/drf/nominal_path"
SETPOINT_TOPIC = "/rp1/setpoint"
SETPOINT_POSE_TOPIC = "/rp1/pose"
OVERRIDE_TOPIC = "/rp1/override"

KIND_RUN = "run_log"
KIND_STREAM = "rp1_stream"


class McapFileError(DrfctlError):
    """An MCAP file that cannot be used, with the file and what is wrong."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{path}: {reason}")


class OutputExistsError(DrfctlError):
    def __init__(self, path: Path) -> None:
        self.path = path
        super().__init__(f"{path}: exists; use --force to overwrite it")


# ------------------------------------------------------------------ JSON schemas

_NUM = {"type": "number"}
_VEC3 = {"type": "array", "items": _NUM, "minItems": 3, "maxItems": 3}
_QUAT = {
    "type": "array",
    "items": _NUM,
    "minItems": 4,
    "maxItems": 4,
    "description": "quaternion x, y, z, w",
}
_VECN = {"type": "array", "items": _NUM}
_POSE = {
    "type": "object",
    "properties": {"position": _VEC3, "quaternion": _QUAT},
    "required": ["position", "quaternion"],
}
_BOOLS = {"type": "array", "items": {"type": "boolean"}}

CYCLE_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "drfctl.Cycle",
    "description": "One control cycle of a drfctl run; state at the start of the cycle and "
    "the command of the cycle.",
    "type": "object",
    "properties": {
        "cycle": {"type": "integer"},
        "t": {**_NUM, "description": "run time [s]"},
        "gamma": {**_NUM, "description": "path parameter, nominal time [s]"},
        "gamma_ref": {**_NUM, "description": "reference of gamma [s]"},
        "gamma_dot": {**_NUM, "description": "commanded scaling variable [-]"},
        "gamma_dot_ref": _NUM,
        "u": {**_NUM, "description": "input to the scaler, eq. (6)"},
        "u_f": {**_NUM, "description": "saturation fly-wheel term, eq. (7)"},
        "e_gamma": {**_NUM, "description": "gamma_ref - gamma [s]"},
        "q": {**_VECN, "description": "joint positions [rad]"},
        "qdot": {**_VECN, "description": "commanded joint velocities [rad/s]"},
        "qddot": {**_VECN, "description": "joint accelerations of the cycle [rad/s^2]"},
        "qdddot": {**_VECN, "description": "joint jerks of the cycle [rad/s^3]"},
        "override": {
            **_NUM,
            "description": "speed override of the safety system: allowed fraction of nominal "
            "speed [-]",
        },
        "gamma_dot_cap": {
            "type": ["number", "null"],
            "description": "upper bound on gamma_dot the scaler applied (override, u, "
            "gamma_dot_max, end of path) [-]",
        },
        "tool_pose": _POSE,
        "desired_pose": {**_POSE, "description": "x_d(gamma)"},
        "e_translation_m": {**_NUM, "description": "distance to the closest path point [m]"},
        "e_angle_rad": {**_NUM, "description": "angle to the path frame there [rad]"},
        "active": {
            "type": "object",
            "description": "per limit, the joints whose command is on one of its bounds",
            "properties": {
                "position": _BOOLS,
                "velocity": _BOOLS,
                "acceleration": _BOOLS,
                "jerk": _BOOLS,
            },
        },
        "qp_status": {"type": "string"},
        "solve_time_us": {**_NUM, "description": "QP solve time [us]"},
        "sigma_min": {
            "type": ["number", "null"],
            "description": "smallest singular value of the tool Jacobian",
        },
        "near_singular": {
            "type": "boolean",
            "description": "sigma_min below singular_sigma: extra damping",
        },
    },
    "required": ["cycle", "t", "gamma", "gamma_dot", "u", "q", "qdot", "qddot"],
}

SETPOINT_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "drfctl.RP1Setpoint",
    "description": "One sample of the RP-1 controller stream: the planner's nominal setpoint.",
    "type": "object",
    "properties": {
        "sample": {"type": "integer"},
        "gamma": {**_NUM, "description": "nominal time [s]"},
        "position": {**_VEC3, "description": "tool position setpoint [m]"},
        "quaternion": _QUAT,
        "q": {**_VECN, "description": "joint setpoint [rad], where known"},
    },
    "required": ["gamma", "position", "quaternion"],
}

OVERRIDE_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "drfctl.SpeedOverride",
    "description": "The safety system's speed override from this run time on, held until the "
    "next message.",
    "type": "object",
    "properties": {
        "t": {**_NUM, "description": "run time [s]"},
        "value": {**_NUM, "description": "allowed fraction of nominal speed, in [0, 1]"},
    },
    "required": ["t", "value"],
}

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
                "position": {
                    "type": "object",
                    "properties": {"x": _NUM, "y": _NUM, "z": _NUM},
                },
                "orientation": {
                    "type": "object",
                    "properties": {"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM},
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


def _fox_pose(position, quaternion) -> dict[str, Any]:
    return {
        "position": {"x": position[0], "y": position[1], "z": position[2]},
        "orientation": {
            "x": quaternion[0],
            "y": quaternion[1],
            "z": quaternion[2],
            "w": quaternion[3],
        },
    }


def _fox_stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def foxglove_poses(t_ns: int, frame: str, positions, quaternions) -> dict[str, Any]:
    return {
        "timestamp": _fox_stamp(t_ns),
        "frame_id": frame,
        "poses": [_fox_pose(p, q) for p, q in zip(positions, quaternions, strict=True)],
    }


def foxglove_pose(t_ns: int, frame: str, position, quaternion) -> dict[str, Any]:
    return {
        "timestamp": _fox_stamp(t_ns),
        "frame_id": frame,
        "pose": _fox_pose(position, quaternion),
    }


def seconds_to_ns(t: float) -> int:
    return round(t * 1e9)


# ------------------------------------------------------------------ writing


class McapWriter:
    """An MCAP file being written: JSON channels with JSON Schemas, metadata, attachments.

    Use as a context manager; :meth:`close` finishes the file (summary, footer) whatever
    happened, so an interrupted or failed run still leaves a readable file.
    """

    def __init__(self, path: Path, force: bool = False) -> None:
        path = Path(path)
        if path.exists() and not force:
            raise OutputExistsError(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file: IO[bytes] = path.open("wb")
        self._writer = Writer(self._file, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=f"drfctl {__version__}")
        self._channels: dict[str, int] = {}
        self._count = 0
        self._closed = False

    def channel(self, topic: str, schema: dict[str, Any]) -> int:
        schema_id = self._writer.register_schema(
            name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode()
        )
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding="json", schema_id=schema_id
        )
        self._channels[topic] = channel_id
        return channel_id

    def write(self, topic: str, t_ns: int, message: dict[str, Any], sequence: int = 0) -> None:
        """Write one JSON message (numpy arrays allowed) at log time ``t_ns`` [ns]."""
        data = orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY)
        self.write_encoded(topic, t_ns, data, sequence)

    def write_encoded(self, topic: str, t_ns: int, data: bytes, sequence: int = 0) -> None:
        """Write one message already encoded for its channel."""
        self._writer.add_message(
            self._channels[topic],
            log_time=t_ns,
            publish_time=t_ns,
            data=data,
            sequence=sequence,
        )
        self._count += 1
        if self._count % FLUSH_EVERY == 0:
            self._writer.flush()

    def metadata(self, name: str, values: dict[str, Any]) -> None:
        """Metadata record; values that are not strings are stored as JSON."""
        self._writer.add_metadata(
            name, {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}
        )

    def attachment(self, name: str, media_type: str, data: bytes) -> None:
        now = time.time_ns()
        self._writer.add_attachment(now, now, name, media_type, data)

    def flush(self) -> None:
        self._writer.flush()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._writer.finish()
            self._file.close()

    def __enter__(self) -> McapWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ------------------------------------------------------------------ reading


@dataclass
class McapContents:
    """Everything read from an MCAP file.

    messages: per topic, the list of (log_time [ns], decoded JSON message).
    truncated: the file ended before its footer (the writer was killed); ``error`` says how.
    """

    path: Path
    profile: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    truncated: bool = False
    error: str | None = None

    @property
    def kind(self) -> str:
        meta = self.metadata.get("drfctl", {})
        if "kind" in meta:
            return meta["kind"]
        if CYCLE_TOPIC in self.messages:
            return KIND_RUN
        if SETPOINT_TOPIC in self.messages:
            return KIND_STREAM
        return "unknown"

    def topic_schema(self, topic: str) -> str:
        for ch in self.channels.values():
            if ch.topic == topic:
                schema = self.schemas.get(ch.schema_id)
                return schema.name if schema else ""
        return ""

    def meta_json(self, name: str, key: str, default: Any = None) -> Any:
        value = self.metadata.get(name, {}).get(key)
        return default if value is None else json.loads(value)

    @property
    def message_count(self) -> int:
        return sum(len(v) for v in self.messages.values())


def _records(path: Path) -> Iterator[Any]:
    with path.open("rb") as f:
        yield from StreamReader(f, record_size_limit=1 << 30).records


def read_mcap(path: str | Path) -> McapContents:
    """Read an MCAP file written by drfctl or another tool, as far as it is intact."""
    path = Path(path)
    if not path.is_file():
        raise McapFileError(path, "no such file")
    if path.stat().st_size == 0:
        raise McapFileError(path, "empty file")
    out = McapContents(path)
    decoded_topics: dict[int, str] = {}
    try:
        for rec in _records(path):
            if isinstance(rec, Header):
                out.profile = rec.profile
            elif isinstance(rec, Schema):
                out.schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                out.channels[rec.id] = rec
                out.messages.setdefault(rec.topic, [])
                if rec.message_encoding == "json":
                    decoded_topics[rec.id] = rec.topic
            elif isinstance(rec, Message):
                topic = decoded_topics.get(rec.channel_id)
                if topic is not None:
                    out.messages[topic].append((rec.log_time, json.loads(rec.data)))
                else:
                    ch = out.channels.get(rec.channel_id)
                    if ch is not None:
                        out.messages[ch.topic].append((rec.log_time, rec.data))
            elif isinstance(rec, Metadata):
                out.metadata[rec.name] = dict(rec.metadata)
            elif isinstance(rec, Attachment):
                out.attachments[rec.name] = bytes(rec.data)
            elif isinstance(rec, Footer):
                break
    except McapError as exc:
        if not out.schemas and not out.channels and not out.profile:
            raise McapFileError(path, f"not an MCAP file ({exc})") from None
        out.truncated, out.error = True, f"{type(exc).__name__}: {exc}"
    except (ValueError, EOFError, OSError, struct.error) as exc:  # a record cut short
        if not out.profile and not out.channels:
            raise McapFileError(path, f"not an MCAP file ({exc})") from None
        out.truncated, out.error = True, f"{type(exc).__name__}: {exc}"
    return out


def default_log_name(task: str, method: str, t_end: float) -> str:
    return f"{task}_{method}_{t_end:.2f}.mcap"


def resolve_output(out: str | Path, default_name: str) -> Path:
    """``--out`` as a file path; a folder (existing, or given with a trailing /) gets
    ``default_name`` inside it."""
    path = Path(out)
    if path.is_dir() or str(out).endswith(os.sep):
        return path / default_name
    return path
