"""Regenerates the bad-input corpus in tests/data (run from the repository root).

python tests/data/make_corpus.py
Each file is one fault; tests/test_corpus.py holds the message each must produce.
"""

from __future__ import annotations

import json
from pathlib import Path

from mcap.writer import CompressionType, Writer

from drfctl.mcapio.framing import PROFILE, read_mcap
from drfctl.mcapio.recording import SETPOINT_SCHEMA, SETPOINT_TOPIC

HERE = Path(__file__).parent
ROOT = HERE.parent.parent
ROBOT = (ROOT / "profiles" / "er3a-c60.toml").read_text()
CIRCLE = (ROOT / "profiles" / "tasks" / "circle.toml").read_text()
URDF_REL = "../../../profiles/urdf/er3a-c60.urdf"


def robot(old: str, new: str) -> str:
    text = ROBOT.replace('urdf = "urdf/er3a-c60.urdf"', f'urdf = "{URDF_REL}"')
    assert old in text, old
    return text.replace(old, new, 1)


def task(old: str, new: str) -> str:
    assert old in CIRCLE, old
    return CIRCLE.replace(old, new, 1)


PROFILES = {
    "robot_malformed.toml": robot('name = "er3a-c60"', 'name = "er3a-c60'),
    "robot_unknown_key.toml": robot('tool_frame = "tool0"', 'tool_frame = "tool0"\ncolour = "red"'),
    "robot_misspelt_key.toml": robot("qdot_max =", "qdot_mx ="),
    "robot_missing_key.toml": robot('tool_frame = "tool0"\n', ""),
    "robot_wrong_type.toml": robot('joints = ["joint_1"', 'joints = "joint_1"\nx = ["joint_1"'),
    "robot_negative_limit.toml": robot("qdot_max = [4.0,", "qdot_max = [-4.0,"),
    "robot_zero_limit.toml": robot("qddot_max = [20.0,", "qddot_max = [0.0,"),
    "robot_lower_above_upper.toml": robot("q_min = [-2.91, -2.26,", "q_min = [-2.91, 1.6,"),
    "robot_urdf_missing.toml": robot(f'urdf = "{URDF_REL}"', 'urdf = "nowhere.urdf"'),
    "robot_urdf_broken.toml": robot(f'urdf = "{URDF_REL}"', 'urdf = "broken.urdf"'),
    "robot_joint_names.toml": robot('"joint_6"]', '"wrist_roll"]'),
    "task_malformed.toml": task('name = "circle"', "name = circle"),
    "task_unknown_pose.toml": task('to = "X3"', 'to = "X9"'),
    "task_unknown_key.toml": task('plane = "xy"', 'plane = "xy"\nspeed = 3'),
    "task_short_pose.toml": task("X2 = [0.4, 0.2, 0.5, 5.0, -175.0, 5.0]", "X2 = [0.4, 0.2, 0.5]"),
    "task_outside_workspace.toml": task("X2 = [0.4, 0.2, 0.5,", "X2 = [2.0, 0.2, 0.5,"),
    "task_outside_joint_limits.toml": task("X4 = [0.4, -0.2, 0.5,", "X4 = [-0.4, 0.0, 0.5,"),
    "task_collinear_arc.toml": task("X2 = [0.4, 0.2, 0.5,", "X2 = [0.4, 0.0, 0.5,"),
}


def stream_file(path: Path, edit=None, topic: str = SETPOINT_TOPIC) -> None:
    """A copy of the shipped circle_1.45 recording with one fault, written like a foreign
    tool would (Python's json: NaN tokens; the mcap library's writer, attachment times 0 so
    that the file is the same every time it is made)."""
    src = read_mcap(ROOT / "recordings" / "circle_1.45.mcap")
    msgs = [m for _, m in src.messages[SETPOINT_TOPIC]][:60]
    if edit:
        edit(msgs)
    with path.open("wb") as f:
        w = Writer(f, chunk_size=32 * 1024, compression=CompressionType.ZSTD)
        w.start(profile=PROFILE, library="tests/data/make_corpus.py")
        schema = w.register_schema(
            name=SETPOINT_SCHEMA["title"],
            encoding="jsonschema",
            data=json.dumps(SETPOINT_SCHEMA).encode(),
        )
        channel = w.register_channel(topic=topic, message_encoding="json", schema_id=schema)
        for name, values in src.metadata.items():
            w.add_metadata(
                name, {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}
            )
        for name, data in src.attachments.items():
            w.add_attachment(0, 0, name, "application/xml", data)
        for i, m in enumerate(msgs):
            t = i * 2_000_000
            w.add_message(channel, log_time=t, publish_time=t, data=json.dumps(m).encode())
        w.finish()


def main(out: Path = HERE) -> None:
    """Write the corpus under ``out`` (default: this folder): ``profiles/``, ``streams/``."""
    prof = out / "profiles"
    streams = out / "streams"
    prof.mkdir(parents=True, exist_ok=True)
    streams.mkdir(parents=True, exist_ok=True)
    for name, text in PROFILES.items():
        (prof / name).write_text(text)
    (prof / "broken.urdf").write_text("<robot name='x'><link name='a'><joint></robot>\n")
    (streams / "not_mcap.mcap").write_text("this is a text file, not MCAP\n" * 20)
    (streams / "empty.mcap").write_bytes(b"")
    full = (ROOT / "recordings" / "circle_1.45.mcap").read_bytes()
    (streams / "truncated.mcap").write_bytes(full[: len(full) // 2])
    stream_file(streams / "nan.mcap", lambda ms: ms[3]["position"].__setitem__(0, float("nan")))
    stream_file(streams / "infinite.mcap", lambda ms: ms[8]["q"].__setitem__(2, float("inf")))
    stream_file(
        streams / "non_monotonic.mcap", lambda ms: ms[7].__setitem__("gamma", ms[5]["gamma"])
    )
    stream_file(streams / "duplicated.mcap", lambda ms: ms[9].__setitem__("gamma", ms[8]["gamma"]))
    stream_file(streams / "wrong_joints.mcap", lambda ms: ms[4].__setitem__("q", ms[4]["q"][:5]))
    stream_file(streams / "missing_channel.mcap", topic="/camera/image")


if __name__ == "__main__":
    main()
