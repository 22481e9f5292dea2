"""The controller stream's channels (``/rp1/...``): topics and JSON Schemas, and the checks
the reader applies to their messages as it reads them (:data:`READ_CHECKS`).

Kept free of heavy imports: :mod:`drfctl.mcapio.framing` uses it. The setpoint messages
are checked in full where a stream is loaded (:func:`drfctl.mcapio.recording.samples_from_messages`,
which names each fault its own way); the override messages, which ``inspect`` also shows,
are checked for their types here, their values where a stream is loaded.
"""

from __future__ import annotations

from typing import Any

from drfctl.mcapio.foxglove import JSON_SCHEMA, NUM, QUAT, VEC3, VECN
from drfctl.mcapio.schema_check import Check, compile_schema

SETPOINT_TOPIC = "/rp1/setpoint"
SETPOINT_POSE_TOPIC = "/rp1/pose"
OVERRIDE_TOPIC = "/rp1/override"

SETPOINT_SCHEMA: dict[str, Any] = {
    "$schema": JSON_SCHEMA,
    "title": "drfctl.RP1Setpoint",
    "description": "One sample of the RP-1 controller stream: the planner's nominal setpoint.",
    "type": "object",
    "properties": {
        "sample": {"type": "integer"},
        "gamma": {**NUM, "description": "nominal time [s]"},
        "position": {**VEC3, "description": "tool position setpoint [m]"},
        "quaternion": QUAT,
        "q": {**VECN, "description": "joint setpoint [rad], where known"},
    },
    "required": ["gamma", "position", "quaternion"],
}

OVERRIDE_SCHEMA: dict[str, Any] = {
    "$schema": JSON_SCHEMA,
    "title": "drfctl.SpeedOverride",
    "description": "The safety system's speed override from this run time on, held until the "
    "next message.",
    "type": "object",
    "properties": {
        "t": {**NUM, "description": "run time [s]"},
        "value": {**NUM, "description": "allowed fraction of nominal speed, in [0, 1]"},
    },
    "required": ["t", "value"],
}


READ_CHECKS: dict[str, Check] = {OVERRIDE_TOPIC: compile_schema(OVERRIDE_SCHEMA)}
