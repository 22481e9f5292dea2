"""A Foxglove layout for a run log: a 3D panel, a Plot panel and the joint states.

Foxglove's layout file (Layouts -> Import from file) is JSON: ``configById`` (panel id
``TYPE!SUFFIX`` -> panel config), ``layout`` (a split tree of panel ids: ``first``,
``second``, ``direction`` row|column, ``splitPercentage``), ``globalVariables``,
``userNodes`` and ``playbackConfig``. The panels name only the topics the log has:

* 3D: the URDF layer from ``/robot_description`` (``layerId`` ``foxglove.Urdf``,
  ``sourceType`` ``topic``), the frame tree ``/tf`` followed at the URDF's root link, the
  tool pose ``/drf/tool_pose`` and the nominal path ``/drf/nominal_path`` (desired poses);
* Plot: ``u``, ``gamma_dot`` and ``gamma_dot_cap`` of ``/drf/cycle`` over time;
* Plot of ``/joint_states.position[i]`` per joint and a Raw Messages panel on
  ``/joint_states``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from drfctl.errors import McapFileError
from drfctl.mcapio.cycles import CYCLE_TOPIC
from drfctl.mcapio.framing import KIND_RUN, McapContents
from drfctl.mcapio.runlog import (
    JOINT_STATES_TOPIC,
    NOMINAL_PATH_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    TF_TOPIC,
    TOOL_POSE_TOPIC,
)
from drfctl.outputs import atomic_path

PLOT_FIELDS = ("u", "gamma_dot", "gamma_dot_cap")  # of /drf/cycle
COLORS = ("#4e98e2", "#f5774d", "#61cbff", "#b5d96b", "#d861c3", "#e0c040", "#9a9a9a")


def _root_frame(contents: McapContents) -> str | None:
    """The parent frame of the first logged transform (the URDF's root link), if any."""
    for _, msg in contents.messages.get(TF_TOPIC, [])[:1]:
        transforms = msg.get("transforms") if isinstance(msg, dict) else None
        if isinstance(transforms, list) and transforms and isinstance(transforms[0], dict):
            frame = transforms[0].get("parent_frame_id")
            if isinstance(frame, str) and frame:
                return frame[:200]
    return None


def _joint_names(contents: McapContents) -> list[str]:
    for _, msg in contents.messages.get(JOINT_STATES_TOPIC, [])[:1]:
        names = msg.get("name") if isinstance(msg, dict) else None
        if isinstance(names, list) and all(isinstance(n, str) for n in names):
            return names[:64]
    return []


def _plot(title: str, paths: list[tuple[str, str]]) -> dict[str, Any]:
    return {
        "title": title,
        "paths": [
            {
                "value": value,
                "label": label,
                "enabled": True,
                "timestampMethod": "receiveTime",
                "color": COLORS[i % len(COLORS)],
            }
            for i, (value, label) in enumerate(paths)
        ],
        "showLegend": True,
        "legendDisplay": "floating",
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
    }


def _three_d(topics: set[str], root: str | None) -> dict[str, Any]:
    config: dict[str, Any] = {
        "cameraState": {
            "distance": 2.5,
            "perspective": True,
            "phi": 60,
            "thetaOffset": 45,
            "target": [0, 0, 0.3],
            "targetOffset": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.01,
            "far": 100,
        },
        "followMode": "follow-pose",
        "scene": {"transforms": {"showLabel": False, "axisScale": 0.5}},
        "transforms": {},
        "topics": {
            t: {"visible": True}
            for t in (TF_TOPIC, TOOL_POSE_TOPIC, NOMINAL_PATH_TOPIC)
            if t in topics
        },
        "layers": {
            "grid": {
                "layerId": "foxglove.Grid",
                "instanceId": "grid",
                "label": "Grid",
                "visible": True,
                "frameLocked": True,
                "size": 2,
                "divisions": 20,
                "order": 1,
            }
        },
    }
    if root:
        config["followTf"] = root
    if ROBOT_DESCRIPTION_TOPIC in topics:
        config["layers"]["urdf"] = {
            "layerId": "foxglove.Urdf",
            "instanceId": "urdf",
            "label": "Robot (URDF)",
            "visible": True,
            "sourceType": "topic",
            "topic": ROBOT_DESCRIPTION_TOPIC,
            "order": 2,
        }
    return config


def foxglove_layout(contents: McapContents) -> dict[str, Any]:
    """The layout for the run log read as ``contents``: panels for the topics it has."""
    if contents.kind != KIND_RUN:
        raise McapFileError(contents.path, "not a drfctl run log (a layout is for run logs)")
    topics = set(contents.messages)
    if CYCLE_TOPIC not in topics:
        raise McapFileError(contents.path, f"no {CYCLE_TOPIC} messages to plot")
    panels: dict[str, dict[str, Any]] = {
        "3D!drfctl": _three_d(topics, _root_frame(contents)),
        "Plot!scaling": _plot(
            "Scaling: u, gamma_dot, gamma_dot_cap",
            [(f"{CYCLE_TOPIC}.{f}", f) for f in PLOT_FIELDS],
        ),
    }
    side: Any = "Plot!scaling"
    if JOINT_STATES_TOPIC in topics:
        names = _joint_names(contents)
        panels["Plot!joints"] = _plot(
            "Joint positions [rad]",
            [(f"{JOINT_STATES_TOPIC}.position[{i}]", n) for i, n in enumerate(names)],
        )
        panels["RawMessages!joints"] = {
            "topicPath": JOINT_STATES_TOPIC,
            "diffEnabled": False,
            "diffMethod": "custom",
            "diffTopicPath": "",
            "showFullMessageForDiff": False,
        }
        side = {
            "first": "Plot!scaling",
            "second": {
                "first": "Plot!joints",
                "second": "RawMessages!joints",
                "direction": "row",
                "splitPercentage": 60,
            },
            "direction": "column",
            "splitPercentage": 50,
        }
    return {
        "configById": panels,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": {"first": "3D!drfctl", "second": side, "direction": "row", "splitPercentage": 50},
    }


def write_layout(contents: McapContents, path: Path, force: bool) -> dict[str, Any]:
    """Write the layout of a run log to ``path`` (JSON), atomically; returns it."""
    layout = foxglove_layout(contents)
    with atomic_path(path, force, "the layout writer") as tmp:
        tmp.write_text(json.dumps(layout, indent=2) + "\n")
    return layout
